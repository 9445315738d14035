"""How long the work has stayed off-centre or near the edge, and where the tools travel."""

from numbers import Real

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin, _fit_context
from sklearn.utils._param_validation import Interval
from sklearn.utils.validation import check_is_fitted

from ..utils import SEQUENCE_INPUT, Fitted, validate_sequences
from ._geometry import CameraGeometry, _derived
from ._windower import _sequence_tags

_FLOOR = 1e-3  # the log of an integral: drives span orders of magnitude, 0 is common
_TRAVEL_FLOOR = 1e-4  # m: below the camera arm's jitter over a second


def _grid(name, values, *, upper=None):
    """A non-empty tuple of positive numbers (at most ``upper``)."""
    values = (values,) if isinstance(values, Real) else tuple(values)
    ok = values and all(isinstance(v, Real) and not isinstance(v, bool) and np.isfinite(v)
                        and v > 0 and (upper is None or v <= upper) for v in values)
    if not ok or len(set(values)) != len(values):
        bound = f" and at most {upper}" if upper is not None else ""
        raise ValueError(f"{name} must be distinct positive numbers{bound}; got {values!r}.")
    return tuple(float(v) for v in values)


def _grids(params):
    """The dead zones, margins, time constants and travel spans the parameters name."""
    return {"dead_zones": _grid("dead_zones", params["dead_zones"]),
            "margins": _grid("margins", params["margins"], upper=1.0),
            "time_constants": _grid("time_constants", params["time_constants"]),
            "travel": _grid("travel", params["travel"])}


def _feature_names(grids):
    """The summaries' names, in the order transform computes them."""
    names = []
    for r in grids["dead_zones"]:
        names += [f"offcentre_r{_label(r)}_tau{_label(t)}" for t in grids["time_constants"]]
        names.append(f"offcentre_r{_label(r)}_time")
    for m in grids["margins"]:
        names += [f"edge_m{_label(m)}_tau{_label(t)}" for t in grids["time_constants"]]
        names.append(f"edge_m{_label(m)}_time")
    for t in grids["travel"]:
        names += [f"wp_travel_{_label(t)}s", f"wp_straightness_{_label(t)}s"]
    names.append("tips_cosine")
    return names


def _lag_steps(seconds, fs, n_steps):
    """Steps back from a window's last sample to ``seconds`` before it, within the window."""
    return min(max(int(round(seconds * fs)), 1), n_steps - 1) if n_steps > 1 else 0


def _leaky_last(drive, fs, time_constant):
    """Last value of a first-order causal leaky integral along axis 1, first value held.

    ``y[0] = x[0]``, ``y[k] = (1 - a) y[k - 1] + a x[k]`` with ``a = 1 - exp(-1 / (fs
    T))``: a view that has *stayed* off-centre counts, a brief excursion hardly does.
    """
    n = drive.shape[1]
    a = 1.0 - np.exp(-1.0 / (fs * time_constant))
    w = a * (1.0 - a) ** np.arange(n - 1, -1, -1)
    w[0] = (1.0 - a) ** (n - 1)
    return drive @ w


def _trailing_run(flag):
    """Samples at the end of each row (axis 1) for which ``flag`` has held without a break."""
    n = flag.shape[1]
    last_false = np.where(~flag, np.arange(n), -1).max(axis=1)
    return n - 1 - last_false


def _label(x):
    return f"{x:g}"


class DwellFeatures(TransformerMixin, BaseEstimator, auto_wrap_output_keys=None):
    """How long the work has stayed off-centre or near the view's edge: dwell summaries.

    Camera-control studies describe *when* a surgeon or an autonomous camera re-frames
    the view: an instrument-tracking endoscope keeps still while the working point
    (the midpoint of the two working tool tips) stays inside a central dead zone and
    follows it once it has left (Gruijthuijsen et al., 2022, robotic endoscope control
    via autonomous instrument tracking); surgeons keep the instruments in view and
    move the camera when a tool nears the edge (Pandya et al., 2014; Jarc & Curet,
    2017); and they re-frame the scene when the work moves to a new site (Ko et al.,
    2005). What matters is how far *and for how long*: a view that has stayed
    off-centre, not a tool that crossed it briefly. This transformer summarises each
    window by quantities a threshold-and-dwell rule reads, over a small grid of
    thresholds and time constants (the thresholds of a new surgeon are unknown, so
    the classifier after it weighs them). Positions are in the camera frame, in
    metres; image coordinates are normalised so that the edge of the view is at 1
    (see :class:`CameraGeometry`, whose ``wp_view_radius`` and edge distances these
    are computed from). Features, per window:

    ``offcentre_r{r}_tau{T}``
        ``log(1e-3 + I)``, ``I`` the causal leaky integral, with time constant ``T``
        seconds, of ``(max(d - r, 0) / r) ** 2`` (``d``: the working point's image
        radius, ``r`` a dead-zone radius), at the window's last sample; the
        integral starts at the window's first sample with that sample's value
        (a steady state: what came before the window is unknown).
    ``offcentre_r{r}_time``
        Seconds at the end of the window for which the working point has stayed
        outside the dead zone ``r`` (0 if inside at the last sample).
    ``edge_m{m}_tau{T}``, ``edge_m{m}_time``
        The same for the nearer tool tip's edge distance ``e`` (``1 - max(|u|,
        |v|)``, 0 on the edge): ``(clip(m - e, 0, m) / m) ** 2`` for a margin ``m``,
        and the seconds for which ``e < m``.
    ``wp_travel_{t}s``, ``wp_straightness_{t}s``
        ``log(1e-4 + |wp(end) - wp(end - t)|)`` (m), the working point's net
        displacement over the last ``t`` seconds (the whole window if shorter), and
        that displacement over the path length travelled (1: a straight move, near
        0: work in place). Travel to a new working site is the visible trace of a
        new sub-task.
    ``tips_cosine``
        Cosine of the angle between the two tips' displacements over the longest
        ``travel`` span: both tools moving the same way (to a new site) rather than
        against each other (working on one).

    Parameters
    ----------
    channel_names : {"raw", "filtered"} or list of str, default="filtered"
        Names of the input channels, as for :class:`CameraGeometry`.
    working_arms : tuple of 2 str, default=("psm1", "psm2")
        Name prefixes of the two working instruments.
    field_of_view : float or tuple of 2 float, default=(70.0, 55.0)
        Full opening angles of the image, degrees (see :class:`CameraGeometry`).
    fs : float, default=50.0
        Sampling rate in Hz.
    dead_zones : tuple of float, default=(0.1, 0.2, 0.3)
        Dead-zone radii ``r``, normalised image units (Gruijthuijsen et al. use a
        central zone of a fraction of the image).
    margins : tuple of float in (0, 1], default=(0.15, 0.3)
        Edge margins ``m``, normalised image units.
    time_constants : tuple of float, default=(1.0, 3.0)
        Dwell time constants ``T``, seconds.
    travel : tuple of float, default=(0.5, 1.0, 2.0)
        Spans ``t`` of the travel features, seconds.

    Attributes
    ----------
    n_features_in_ : int
        Time steps per window seen in ``fit``.
    n_channels_in_ : int
        Input channels.
    geometry_ : CameraGeometry
        The fitted per-step geometry the features are computed from.
    feature_names_ : list of str
        The output names, in order.

    See Also
    --------
    CameraGeometry : The per-step quantities and their window summaries.
    skcam.baselines.TrackingRule : The dead-zone rule with one fitted radius.

    Examples
    --------
    The working point sits 0.5 image units off-centre for a whole 1-s window:

    >>> import numpy as np
    >>> from skcam.preprocessing import DwellFeatures
    >>> X = np.zeros((1, 50, 8))  # raw channels of 2 arms, 50 steps at 50 Hz
    >>> X[0, :, [0, 1, 2]] = [[0.06], [0.0], [0.1]]  # psm1 at (6, 0, 10) cm
    >>> X[0, :, [4, 5, 6]] = [[0.04], [0.0], [0.1]]  # psm2 at (4, 0, 10) cm
    >>> dwell = DwellFeatures(channel_names="raw", field_of_view=90.0, dead_zones=(0.25,),
    ...                       margins=(0.3,), time_constants=(1.0,), travel=(1.0,)).fit(X)
    >>> row = dict(zip(dwell.get_feature_names_out(), dwell.transform(X)[0]))
    >>> round(float(np.exp(row["offcentre_r0.25_tau1"]) - 1e-3), 6)  # ((0.5 - 0.25) / 0.25) ** 2
    1.0
    >>> float(row["offcentre_r0.25_time"])  # seconds off-centre at the window's end
    1.0
    """

    _parameter_constraints = {
        "channel_names": [str, list, tuple, np.ndarray],
        "working_arms": [tuple, list],
        "field_of_view": [Interval(Real, 0, 180, closed="neither"), tuple, list],
        "fs": [Interval(Real, 0, None, closed="neither")],
        "dead_zones": [tuple, list, Real],
        "margins": [tuple, list, Real],
        "time_constants": [tuple, list, Real],
        "travel": [tuple, list, Real],
    }

    # What fit derives from the parameters must be what they derive (a model file could
    # say otherwise).
    _fitted_attributes = {
        **SEQUENCE_INPUT,
        "geometry_": Fitted("estimator", check=lambda v, s: None if type(v) is CameraGeometry
                            else "a CameraGeometry"),
        "grids_": Fitted("object", check=lambda v, s: _derived(v, _grids(s), "the grids")),
        "feature_names_": Fitted("object", check=lambda v, s: _derived(
            v, _feature_names(_grids(s)), "the grids'")),
    }

    def __init__(self, channel_names="filtered", working_arms=("psm1", "psm2"),
                 field_of_view=(70.0, 55.0), fs=50.0, dead_zones=(0.1, 0.2, 0.3),
                 margins=(0.15, 0.3), time_constants=(1.0, 3.0), travel=(0.5, 1.0, 2.0)):
        self.channel_names = channel_names
        self.working_arms = working_arms
        self.field_of_view = field_of_view
        self.fs = fs
        self.dead_zones = dead_zones
        self.margins = margins
        self.time_constants = time_constants
        self.travel = travel

    def __sklearn_tags__(self):
        tags = _sequence_tags(super().__sklearn_tags__())
        tags.transformer_tags.preserves_dtype = ["float64"]
        return tags

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Find the working arms' position channels by name and check the grids.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels)
            Windows of camera-frame positions (m).
        y : None
            Ignored.

        Returns
        -------
        self : DwellFeatures
        """
        grids = _grids(vars(self))
        if isinstance(self.channel_names, str) and self.channel_names not in ("raw", "filtered"):
            raise ValueError(f"channel_names must be 'raw', 'filtered' or a list of names; "
                             f"got {self.channel_names!r}.")
        X = validate_sequences(self, X, reset=True)
        self.geometry_ = CameraGeometry(
            output="channels", channel_names=self.channel_names,
            working_arms=self.working_arms, field_of_view=self.field_of_view, fs=self.fs,
            keep_input=False).fit(X)
        self.grids_ = grids
        names = _feature_names(grids)
        self.feature_names_ = names
        return self

    def transform(self, X):
        """Summarise each window.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels)
            Windows as long as those seen in ``fit``.

        Returns
        -------
        Xt : ndarray of shape (n_windows, n_output_features), float64
            In the order of :meth:`get_feature_names_out`.
        """
        check_is_fitted(self)
        X = validate_sequences(self, X, reset=False)
        geo = self.geometry_
        channels = geo._geometry(X)  # (n, T, 20)
        index = {name: j for j, name in enumerate(geo.geometry_names_)}
        a, b = geo.working_arms
        radius = channels[:, :, index["wp_view_radius"]]
        edge = np.minimum(channels[:, :, index[f"{a}_edge_distance"]],
                          channels[:, :, index[f"{b}_edge_distance"]])
        fs, n_steps = float(self.fs), X.shape[1]
        grids = self.grids_
        columns = []
        for r in grids["dead_zones"]:
            drive = (np.maximum(radius - r, 0.0) / r) ** 2
            columns += [np.log(_FLOOR + _leaky_last(drive, fs, t))
                        for t in grids["time_constants"]]
            columns.append(_trailing_run(radius > r) / fs)
        for m in grids["margins"]:
            drive = (np.clip(m - edge, 0.0, m) / m) ** 2
            columns += [np.log(_FLOOR + _leaky_last(drive, fs, t))
                        for t in grids["time_constants"]]
            columns.append(_trailing_run(edge < m) / fs)
        tips = X[:, :, geo.position_channels_].astype(np.float64)  # (n, T, 2, 3)
        wp = tips.mean(axis=2)
        step = np.linalg.norm(np.diff(wp, axis=1), axis=2)  # (n, T - 1)
        for t in grids["travel"]:
            k = _lag_steps(t, fs, n_steps)
            displacement = np.linalg.norm(wp[:, -1] - wp[:, -1 - k], axis=1)
            path = step[:, step.shape[1] - k:].sum(axis=1)
            columns.append(np.log(_TRAVEL_FLOOR + displacement))
            columns.append(np.where(path > 0, displacement / np.maximum(path, 1e-300), 0.0))
        k = _lag_steps(max(grids["travel"]), fs, n_steps)
        moved = tips[:, -1] - tips[:, -1 - k]  # (n, 2, 3)
        norms = np.linalg.norm(moved, axis=2).prod(axis=1)
        dot = np.einsum("ni,ni->n", moved[:, 0], moved[:, 1])
        columns.append(np.where(norms > 0, dot / np.maximum(norms, 1e-300), 0.0))
        return np.column_stack(columns)

    def get_feature_names_out(self, input_features=None):
        """Output names (see the class docstring).

        Parameters
        ----------
        input_features : array-like of str, default=None
            Ignored unless given: must equal the channel names seen in ``fit``.

        Returns
        -------
        names : ndarray of str
        """
        check_is_fitted(self)
        if input_features is not None and (
                list(input_features) != list(self.geometry_.channel_names_in_)):
            raise ValueError("input_features differ from the channel names seen in fit.")
        return np.asarray(self.feature_names_, dtype=object)
