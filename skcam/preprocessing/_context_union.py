"""Windows with context channels: the kinematics to their own steps, the context beside them."""

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin, _fit_context, clone
from sklearn.utils._param_validation import HasMethods, StrOptions
from sklearn.utils.validation import check_is_fitted

from ..context import RecordingContext
from ..utils import SEQUENCE_INPUT, Fitted, validate_sequences
from ._windower import _sequence_tags


def _context_names(context):
    return [str(n) for n in (RecordingContext() if context is None else context)
            .get_feature_names_out()]


class ContextUnion(TransformerMixin, BaseEstimator, auto_wrap_output_keys=None):
    """Run the kinematic steps on the instrument channels and join the context to their output.

    :class:`~skcam.labelling.HorizonLabeller` with a ``context``
    (:class:`skcam.context.RecordingContext`) appends the recording's causal context to
    the raw channels of every window sample. The steps written for raw channels
    (:class:`KinematicFilter`, :class:`Windower`, :class:`CameraGeometry`,
    :class:`DwellFeatures`, ...) read the instrument channels only, so this step splits
    each window: the first ``n_channels - n_context`` channels go through
    ``kinematics``; the last ``n_context`` (the context's, found by its channel count)
    are joined to their output:

    * ``output="last"``: the context at the window's last sample (the anchor: what the
      recording's past says when the prediction is made), appended as columns to a 2-D
      ``kinematics`` output (window features) -- for classical models;
    * ``output="window"``: the context channels over the last ``T`` samples, ``T``
      the time steps of a 3-D ``kinematics`` output (e.g. after a :class:`Windower`),
      appended as channels -- for sequence models;
    * ``output="drop"``: the context is left out (the same model without it, a control).

    It is the pipeline's first step: :class:`skcam.online.StreamingPredictor` finds the
    ``context`` here and computes the same channels live.

    Parameters
    ----------
    kinematics : transformer
        Fitted (a clone) on the instrument channels ``X[:, :, :n_channels_in_ -
        n_context]``, a :class:`skcam.utils.SampledArray` when ``X`` is one.
    context : RecordingContext or None, default=None
        The context the windows were labelled with (its channel count and names);
        None: ``RecordingContext()``.
    output : {"last", "window", "drop"}, default="last"
        How the context joins the kinematics' output, see above.

    Attributes
    ----------
    kinematics_ : transformer
        The fitted clone of ``kinematics``.
    n_context_ : int
        Context channels (the last ones of ``X``).
    context_names_ : list of str
        Their names.
    n_features_in_ : int
        Time steps per window seen in ``fit``.
    n_channels_in_ : int
        Input channels (instrument and context).

    See Also
    --------
    skcam.context.RecordingContext : What the context channels are.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.context import RecordingContext
    >>> from skcam.labelling import HorizonLabeller
    >>> from skcam.datasets import simulate_recordings
    >>> from skcam.preprocessing import ContextUnion, DwellFeatures, KinematicFilter, Windower
    >>> from sklearn.pipeline import make_pipeline
    >>> ctx = RecordingContext(time_constants=(10.0,))
    >>> recs = simulate_recordings(n_experts=1, n_novices=1, duration=180.0, random_state=0)
    >>> X, y, _ = HorizonLabeller(history=2.0, negatives_per_positive=5, context=ctx,
    ...                           random_state=0).fit_resample(recs)
    >>> X.shape[2]  # 12 raw channels, 7 context channels
    19
    >>> union = ContextUnion(make_pipeline(KinematicFilter(), Windower(duration=1.0),
    ...                                    DwellFeatures()), context=ctx).fit(X, y)
    >>> features = union.transform(X)
    >>> features.shape[1] == len(union.get_feature_names_out())
    True
    >>> union.get_feature_names_out()[-2:].tolist()
    ['ctx_since_camera_last', 'ctx_shift_since_camera_last']
    >>> bool(np.array_equal(features[:, -7:], X[:, -1, -7:]))
    True
    """

    _parameter_constraints = {
        "kinematics": [HasMethods(["fit", "transform"])],
        "context": [None, HasMethods(["get_feature_names_out"])],
        "output": [StrOptions({"last", "window", "drop"})],
    }

    _fitted_attributes = {
        **SEQUENCE_INPUT,
        "kinematics_": Fitted("estimator"),
        "n_context_": Fitted("int", minimum=1, check=lambda v, s: None if v == len(
            _context_names(s["context"])) else "the context's channel count"),
        "context_names_": Fitted("object", check=lambda v, s: None if list(v) == _context_names(
            s["context"]) else "the context's channel names"),
    }

    def __init__(self, kinematics, context=None, output="last"):
        self.kinematics = kinematics
        self.context = context
        self.output = output

    def __sklearn_tags__(self):
        return _sequence_tags(super().__sklearn_tags__())

    def _split(self, X, reset):
        """(instrument channels, context channels) of the windows, checked."""
        checked = validate_sequences(self, X, reset=reset)
        names = _context_names(self.context) if reset else self.context_names_
        n_context = len(names)
        if checked.shape[2] <= n_context:
            raise ValueError(
                f"X has {checked.shape[2]} channels, but the context has {n_context}: "
                f"ContextUnion needs windows labelled with HorizonLabeller(context=...), raw "
                "instrument channels followed by the context's channels.")
        # slice the input itself where it is an array, so a SampledArray keeps its rate
        source = X if isinstance(X, np.ndarray) and X.ndim == 3 else checked
        m = checked.shape[2] - n_context
        return names, source[:, :, :m], checked[:, :, m:]

    @_fit_context(prefer_skip_nested_validation=False)
    def fit(self, X, y=None, **fit_params):
        """Fit ``kinematics`` on the instrument channels.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels)
            Raw instrument channels then the context channels.
        y : array-like of shape (n_windows,), default=None
        **fit_params : dict
            Passed to ``kinematics.fit``.

        Returns
        -------
        self : ContextUnion
        """
        names, kinematic, _ = self._split(X, reset=True)
        self.kinematics_ = clone(self.kinematics).fit(kinematic, y, **fit_params)
        self.n_context_ = len(names)
        self.context_names_ = names
        return self

    def transform(self, X):
        """The kinematics' output with the context joined.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels)
            Windows as long as those seen in ``fit``.

        Returns
        -------
        Xt : ndarray
            ``(n_windows, n_kinematic_features + n_context)`` for ``output="last"``,
            ``(n_windows, T, n_kinematic_channels + n_context)`` for ``"window"``, the
            kinematics' output alone for ``"drop"``.
        """
        check_is_fitted(self)
        _, kinematic, context = self._split(X, reset=False)
        out = self.kinematics_.transform(kinematic)
        if self.output == "drop":
            return out
        if self.output == "last":
            if np.ndim(out) != 2:
                raise ValueError(f"output='last' appends columns to 2-D window features; the "
                                 f"kinematics give shape {np.shape(out)}. Use output='window' "
                                 "for sequences.")
            return np.concatenate([np.asarray(out), context[:, -1].astype(out.dtype)], axis=1)
        if np.ndim(out) != 3 or out.shape[1] > context.shape[1]:
            raise ValueError(f"output='window' appends channels to 3-D windows of at most "
                             f"{context.shape[1]} steps; the kinematics give shape "
                             f"{np.shape(out)}.")
        kept = context[:, context.shape[1] - out.shape[1]:].astype(out.dtype)
        return np.concatenate([np.asarray(out), kept], axis=2)

    def get_feature_names_out(self, input_features=None):
        """The kinematics' output names, then the context's (``_last`` for ``"last"``).

        Parameters
        ----------
        input_features : None
            Ignored.

        Returns
        -------
        names : ndarray of str
        """
        check_is_fitted(self)
        inner = getattr(self.kinematics_, "get_feature_names_out", None)
        names = list(inner()) if inner is not None else []
        suffix = {"last": "_last", "window": "", "drop": None}[self.output]
        if suffix is not None:
            names += [f"{n}{suffix}" for n in self.context_names_]
        return np.asarray(names, dtype=object)


def pipeline_context(pipeline):
    """The recording context a pipeline reads: its first step's, when that is a ContextUnion.

    What a labeller must append to the windows this pipeline takes
    (``HorizonLabeller(context=...)``), and what a stream must compute live
    (:class:`skcam.online.StreamingPredictor` calls it).

    Parameters
    ----------
    pipeline : Pipeline, estimator or None

    Returns
    -------
    context : RecordingContext or None
        None when the pipeline reads no context.

    Examples
    --------
    >>> from skcam import make_camera_pipeline
    >>> from skcam.preprocessing import pipeline_context
    >>> pipeline_context(make_camera_pipeline("context-hgb")).get_feature_names_out()[-1]
    'ctx_shift_since_camera'
    >>> pipeline_context(make_camera_pipeline("dwell-hgb")) is None
    True
    """
    steps = getattr(pipeline, "steps", None)
    first = steps[0][1] if steps else pipeline
    if not isinstance(first, ContextUnion):
        return None
    return RecordingContext() if first.context is None else first.context
