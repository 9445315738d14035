"""`StreamingPredictor`: a fitted skcam pipeline, run sample by sample as a controller would."""

import math
from numbers import Integral, Real

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from sklearn.pipeline import Pipeline
from sklearn.utils import Bunch
from sklearn.utils.validation import check_is_fitted

from ..datasets import Recording
from ..metrics import movement_mask, recording_trace
from ..preprocessing import pipeline_context
from ._affine import AffinePreprocessing
from ._compile import compile_classifier

__all__ = ["StreamingPredictor"]


def _split_pipeline(pipeline):
    """``(preprocessing or None, classifier)`` of a fitted pipeline or bare classifier."""
    if isinstance(pipeline, Pipeline):
        steps = [est for _, est in pipeline.steps if est not in (None, "passthrough")]
        if not steps:
            raise ValueError("The pipeline has no steps.")
        preprocessing = pipeline[:-1] if len(pipeline.steps) > 1 else None
        return preprocessing, pipeline.steps[-1][1]
    return None, pipeline


def _training_fs(pipeline):
    """The rates the pipeline's steps were configured with (``fs``) or fitted at (``fs_``)."""
    steps = pipeline.steps if isinstance(pipeline, Pipeline) else [("", pipeline)]
    rates = {}
    for name, est in steps:
        # nested steps too (a ContextUnion's kinematic pipeline): ``fs`` or ``...__fs``
        params = est.get_params(deep=True) if hasattr(est, "get_params") else {}
        for key, value in params.items():
            if (key == "fs" or key.endswith("__fs")) and isinstance(value, Real) \
                    and not isinstance(value, bool):
                label = name or type(est).__name__
                rates[label if key == "fs" else f"{label}__{key[:-4]}"] = float(value)
        if isinstance(getattr(est, "fs_", None), Real):  # a net that learnt its rate
            rates.setdefault(name or type(est).__name__, float(est.fs_))
    return rates


class StreamingPredictor:
    """Predict online, sample by sample, with a fitted skcam pipeline.

    An autonomous camera controller must say, at every sample, whether a camera
    movement is coming. The pipeline (``KinematicFilter -> Windower -> ZScore ->
    classifier``, fitted on the ``n_history``-sample histories of
    :class:`~skcam.labelling.HorizonLabeller`) is run on the history that ends at the
    current sample: the predictor keeps the last ``n_history - 1`` raw samples, and
    every ``hop`` samples it emits the probability that the history ending there is
    "before a camera movement". Its output at anchor ``a`` (the number of samples seen,
    i.e. one past the last sample used) is exactly what
    ``pipeline.predict_proba(raw[a - n_history:a])`` gives offline — the labeller's
    layout ``X[i] == raw[a_i - n_history:a_i]`` — up to float32 rounding in the
    network when ``backend`` batches windows differently from skorch (tested, in both
    ``KinematicFilter`` modes: zero-phase filtering *inside* a history only uses
    samples of that history, so it is as leak-free online as causal filtering).

    Samples can come one at a time or in chunks (:meth:`update`); the histories of
    all anchors in a chunk are preprocessed and predicted in one batch. The network
    runs on a faster runtime than skorch (see :func:`compile_classifier`).

    The constructor validates the pipeline (unlike a scikit-learn estimator, this is
    not fitted: it wraps a fitted pipeline, and a deployment object should fail when
    built, not at its first sample).

    Parameters
    ----------
    pipeline : fitted Pipeline or classifier
        Fitted on raw histories of shape ``(n, n_history, n_channels)``, channels as
        :meth:`Recording.raw_channels <skcam.datasets.Recording.raw_channels>`. The last
        step must have ``predict_proba``.
    hop : int, default=1
        Samples between predictions: anchors are ``n_history, n_history + hop, ...``.
    fs : float or None, default=None
        Sampling rate of the stream in Hz. Must equal the ``fs`` the pipeline's steps
        were fitted with; None takes theirs (a pipeline with no ``fs`` parameter
        needs it).
    backend : {"auto", "sklearn", "torch", "onnx", "onnx-int8"}, default="auto"
        Runtime of the classifier, see :func:`compile_classifier`.
    preprocessing : {"auto", "affine", "pipeline"}, default="auto"
        How the steps before the classifier run. ``"pipeline"``: their own
        ``transform``. ``"affine"``: compiled to one matrix product per channel
        (:class:`AffinePreprocessing`; ``KinematicFilter``, ``Windower`` and ``ZScore``
        are affine in the history), checked against the steps when built, equal to
        them to float32 rounding and ~30x faster on one history. ``"auto"``:
        ``"affine"`` when the check passes, else ``"pipeline"``.
    n_threads : int or None, default=1
        Threads of the network runtime.
    batch_size : int, default=256
        Histories per preprocessing and network call.
    dtype : {"float32", "float64"}, default="float32"
        Dtype of the raw histories given to the pipeline: that of the labeller that
        made the training data (its default is float32), for identical preprocessing.
    pos_label : int, default=1
        The class whose probability is emitted (1 = "Before Camera Movement").
    glitch : {"reject", "hold"}, default="reject"
        What :meth:`update` does with a glitch. A glitch is a sample that is not finite
        in ``dtype`` (``1e39`` is finite in float64, not in float32) or whose magnitude
        exceeds ``max_abs``, and, when ``timestamps`` are given, a repeated sample, a
        gap or a clock jump. ``"reject"``: the chunk raises a ValueError naming the
        sample and the problem, and the state is left unchanged (nothing of the chunk is
        used; send it again repaired). ``"hold"``: a bad sample is replaced by the last
        good one, a repeated timestamp is skipped, a gap of up to ``n_history_`` samples
        is filled by holding the last sample, and a clock jump (backwards, or a gap
        longer than ``n_history_``) restarts the history; every repair is counted in
        ``glitches_``.
    max_abs : float, default=1e6
        Largest plausible magnitude of a raw value (positions in m, angles in rad): a
        larger one is a glitch. It keeps every value far from float32 overflow in the
        filters.
    calibration : fitted BaseRateCalibrator or None, default=None
        Applied to the emitted probability (:class:`BaseRateCalibrator`: the
        probability at the stream's base rate).
    policy : fitted AlarmPolicy or None, default=None
        Turns the emitted probabilities into alarms: :meth:`update` and
        :meth:`predict_recording` then also return ``alarm``.
    context : "auto", RecordingContext or None, default="auto"
        The recording's causal context (:class:`skcam.context.RecordingContext`) the
        pipeline was trained with (``HorizonLabeller(context=...)``), computed live from
        the stream, sample by sample, with the same recursions as the labeller's (so the
        same numbers). Each sample then holds the raw channels *and the camera pose*
        (``context.input_names(n_arms)``: the camera arm's x, y, z in m after the raw
        channels; :meth:`RecordingContext.inputs` lays a recording out so), and the
        context channels are appended before the pipeline. ``"auto"``: the context of
        the pipeline's first step (:func:`skcam.preprocessing.pipeline_context`), none
        when it reads none. A clock jump that restarts the history (``glitch="hold"``)
        restarts the context too, as a new recording would.
    mode : {"auto", "window", "recurrent"}, default="auto"
        ``"window"``: every anchor's history runs through the pipeline (above).
        ``"recurrent"``: the classifier carries a recurrent state from sample to sample
        (it has ``stream()``, e.g. :class:`skcam.nn.StreamingLSTMClassifier`): one
        step per sample, the state kept between calls (``stream_``), and anchors
        ``hop, 2 hop, ...`` (each sees the whole stream so far); the steps before
        it must act sample by sample (a crop such as ``Windower``, per-channel affine
        such as ``ZScore``), checked when built. Glitches are handled as in window
        mode: a rejected chunk leaves the recurrent state unchanged; a clock jump
        under ``"hold"`` restarts it. ``"auto"``: recurrent when the classifier has
        ``stream()``, was trained on continuous sequences (its ``sequence_targets_``
        is not False) and the steps before it act sample by sample, else window. A net
        fitted through the window API (``make_camera_pipeline("streaming-lstm")`` on
        labelled windows) learnt from a fresh state per window, so ``"auto"`` keeps it
        in window mode; ``mode="recurrent"`` runs it over the whole stream instead.

    Attributes
    ----------
    n_history_ : int
        Samples per history (the pipeline's ``n_features_in_``: time steps).
    n_channels_ : int
        Channels per history sample the pipeline takes (raw, then context).
    n_inputs_ : int
        Columns of a stream sample: ``n_channels_`` without a context, else the raw
        channels and the camera pose (3).
    context_ : RecordingContext or None
        The context computed live.
    fs_ : float
        Sampling rate in Hz.
    compiled_ : CompiledClassifier or None
        The classifier on its runtime; ``compiled_.backend`` is the one in use (None in
        recurrent mode: the net's own torch step runs).
    preprocessing_ : {"affine", "pipeline", "none", "pointwise"}
        How the preprocessing runs ("none": the pipeline is a bare classifier;
        "pointwise": recurrent mode, one affine map per sample).
    mode_ : {"window", "recurrent"}
        The mode in use.
    stream_ : RecurrentStream or None
        Recurrent mode: the classifier's live stream (its state: ``stream_.get_state()``).
    n_samples_seen_ : int
        Samples received since construction or :meth:`reset` (with ``glitch="hold"``,
        the samples of the repaired stream: filled gaps count, skipped repeats do not).
    glitches_ : dict
        Repairs made with ``glitch="hold"`` since :meth:`reset`: ``"held"`` (bad samples
        replaced by the last good one), ``"dropped"`` (bad samples before any good one:
        nothing to hold), ``"repeated"`` (repeated timestamps skipped), ``"filled"``
        (samples inserted into gaps), ``"restarts"`` (clock jumps that restarted the
        history).

    See Also
    --------
    compile_classifier : The runtimes.
    skcam.metrics.trace_event_scores : Event-level evaluation of a probability trace.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.pipeline import make_pipeline
    >>> from skcam import (HorizonLabeller, KinematicFilter, LSTMClassifier, Windower,
    ...                    ZScore, simulate_recordings)
    >>> from skcam.online import StreamingPredictor
    >>> recs = simulate_recordings(n_experts=1, n_novices=1, duration=120.0, random_state=0)
    >>> labeller = HorizonLabeller(history=1.0, negatives_per_positive=3, random_state=0)
    >>> X, y, _ = labeller.fit_resample(recs)
    >>> pipe = make_pipeline(KinematicFilter(mode="causal"), Windower(duration=0.5), ZScore(),
    ...                      LSTMClassifier(hidden_sizes=(4,), max_epochs=2, random_state=0))
    >>> pipe = pipe.fit(X, y)
    >>> stream = StreamingPredictor(pipe, hop=5, backend="torch")
    >>> stream.n_history_, stream.fs_
    (50, 50.0)
    >>> raw = recs[0].raw_channels()
    >>> out = stream.update(raw[:48])          # not a full history yet
    >>> out.proba.size
    0
    >>> out = stream.update(raw[48:61])        # anchors 50, 55 and 60
    >>> out.anchor_index.tolist()
    [50, 55, 60]
    >>> offline = pipe.predict_proba(np.stack([raw[a - 50:a] for a in (50, 55, 60)])
    ...                              .astype(np.float32))[:, 1]
    >>> bool(np.allclose(out.proba, offline, atol=1e-5))
    True
    >>> trace = stream.predict_recording(recs[0])
    >>> trace.proba.shape == trace.time.shape == ((recs[0].n_samples - 50) // 5 + 1,)
    True
    """

    def __init__(self, pipeline, *, hop=1, fs=None, backend="auto", preprocessing="auto",
                 n_threads=1, batch_size=256, dtype="float32", pos_label=1, glitch="reject",
                 max_abs=1e6, calibration=None, policy=None, mode="auto", context="auto"):
        self.pipeline = pipeline
        self.hop = hop
        self.fs = fs
        self.backend = backend
        self.preprocessing = preprocessing
        self.n_threads = n_threads
        self.batch_size = batch_size
        self.dtype = dtype
        self.pos_label = pos_label
        self.glitch = glitch
        self.max_abs = max_abs
        self.calibration = calibration
        self.policy = policy
        self.mode = mode
        self.context = context
        self._setup()
        self.reset()

    # -- construction ---------------------------------------------------------------------
    def _setup(self):
        if not isinstance(self.hop, Integral) or isinstance(self.hop, bool) or self.hop < 1:
            raise ValueError(f"hop must be a positive int (samples); got {self.hop!r}.")
        if not isinstance(self.batch_size, Integral) or self.batch_size < 1:
            raise ValueError(f"batch_size must be a positive int; got {self.batch_size!r}.")
        if self.dtype not in ("float32", "float64"):
            raise ValueError(f"dtype must be 'float32' or 'float64'; got {self.dtype!r}.")
        if self.glitch not in ("reject", "hold"):
            raise ValueError(f"glitch must be 'reject' or 'hold'; got {self.glitch!r}.")
        if (not isinstance(self.max_abs, Real) or isinstance(self.max_abs, bool)
                or not 0 < self.max_abs <= np.finfo(np.float32).max ** 0.5):
            raise ValueError(f"max_abs must be a positive float up to 1e19; got "
                             f"{self.max_abs!r}.")
        check_is_fitted(self.pipeline)
        preprocessing, classifier = _split_pipeline(self.pipeline)
        if not hasattr(classifier, "predict_proba"):
            raise ValueError(
                f"The pipeline's last step ({type(classifier).__name__}) has no predict_proba."
            )
        first = self.pipeline[0] if isinstance(self.pipeline, Pipeline) else self.pipeline
        if not hasattr(first, "n_channels_in_"):
            raise ValueError(
                f"The pipeline's first step ({type(first).__name__}) has no n_channels_in_: "
                "StreamingPredictor needs a pipeline fitted on skcam's 3-D histories "
                "(n, n_history, n_channels)."
            )
        self.n_history_ = int(first.n_features_in_)
        self.n_channels_ = int(first.n_channels_in_)
        self._setup_context()

        rates = _training_fs(self.pipeline)
        if len(set(rates.values())) > 1:
            raise ValueError(f"The pipeline's steps disagree on the sampling rate: {rates} Hz.")
        trained = next(iter(rates.values()), None)
        if self.fs is not None:
            if not isinstance(self.fs, Real) or not math.isfinite(self.fs) or self.fs <= 0:
                raise ValueError(f"fs must be a positive sampling rate in Hz; got {self.fs!r}.")
            if trained is not None and float(self.fs) != trained:
                raise ValueError(
                    f"The stream is sampled at fs={self.fs} Hz, but the pipeline was fitted at "
                    f"{trained} Hz ({rates}). Resample the stream to {trained} Hz, or refit."
                )
        elif trained is None:
            raise ValueError("The pipeline has no step with an fs parameter; pass fs=... (Hz).")
        self.fs_ = float(self.fs) if self.fs is not None else trained

        classes = np.asarray(classifier.classes_)
        matches = np.flatnonzero(classes == self.pos_label)
        if matches.size != 1:
            raise ValueError(
                f"pos_label={self.pos_label!r} is not one of the classifier's classes "
                f"{classes.tolist()}."
            )
        self._pos_index = int(matches[0])
        for name in ("calibration", "policy"):
            if getattr(self, name) is not None:
                check_is_fitted(getattr(self, name))
        self._classifier = classifier
        self.mode_ = self._resolve_mode(preprocessing, classifier)
        if self.mode_ == "recurrent":
            self._first_anchor = self.hop
            self.compiled_ = None
            return
        self._first_anchor = self.n_history_
        self._setup_preprocessing(preprocessing)
        self.compiled_ = compile_classifier(classifier, self.backend, n_threads=self.n_threads,
                                            batch_size=self.batch_size)

    def _setup_context(self):
        context = pipeline_context(self.pipeline) if isinstance(self.context, str) and \
            self.context == "auto" else self.context
        if isinstance(self.context, str) and self.context != "auto":
            raise ValueError(f"context must be 'auto', a RecordingContext or None; got "
                             f"{self.context!r}.")
        self.context_ = context
        self.n_inputs_ = self.n_channels_
        if context is None:
            return
        if not callable(getattr(context, "stream", None)):
            raise ValueError(f"context must be a RecordingContext (with stream()); got "
                             f"{type(context).__name__}.")
        n_raw = self.n_channels_ - context.n_channels
        if n_raw < 4 or n_raw % 4:
            raise ValueError(
                f"The pipeline takes {self.n_channels_} channels per sample; with the "
                f"context's {context.n_channels} that leaves {n_raw} raw channels, not 4 per "
                "arm. Was it trained on windows labelled with this context?")
        self._n_raw = n_raw
        self.n_inputs_ = n_raw + 3

    def _new_context(self):
        """A fresh live context (None without one); needs ``fs_``."""
        return None if self.context_ is None else self.context_.stream(self.fs_,
                                                                       self._n_raw // 4)

    def _with_context(self, x, stream):
        """Stream samples (raw + camera) -> history samples (raw + context); None: as is."""
        if stream is None:
            return x
        return np.concatenate([x[:, :self._n_raw], stream.update(x)], axis=1)

    def _resolve_mode(self, steps, classifier):
        """"window" or "recurrent"; in recurrent mode, the per-sample map before the net."""
        if self.mode not in ("auto", "window", "recurrent"):
            raise ValueError(f"mode must be 'auto', 'window' or 'recurrent'; got {self.mode!r}.")
        streams = callable(getattr(classifier, "stream", None))
        sequences = getattr(classifier, "sequence_targets_", True) is not False
        if self.mode == "window" or (self.mode == "auto" and not (streams and sequences)):
            return "window"
        if not streams:
            raise ValueError(f"mode='recurrent' needs a classifier that carries its state "
                             f"(a stream() method, e.g. skcam.nn.StreamingLSTMClassifier); "
                             f"{type(classifier).__name__} has none.")
        pointwise = None
        if steps is None:
            pointwise = (np.eye(self.n_channels_), np.zeros(self.n_channels_))
        else:
            try:
                pointwise = AffinePreprocessing(steps, self.n_history_,
                                                self.n_channels_).pointwise()
            except ValueError:
                pointwise = None
        if pointwise is None:
            if self.mode == "auto":
                return "window"
            raise ValueError("mode='recurrent' feeds the net one sample at a time, so the steps "
                             f"before it must act sample by sample (a crop or per-channel "
                             f"affine map, e.g. Windower, ZScore); {steps} do not. Use "
                             "mode='window'.")
        if pointwise[0].shape[1] != classifier.n_channels_in_:
            raise ValueError(f"The steps before the net give {pointwise[0].shape[1]} channels "
                             f"per sample; the net takes {classifier.n_channels_in_}.")
        if self.backend not in ("auto", "torch"):
            raise ValueError(f"mode='recurrent' runs the net's own torch step; backend must be "
                             f"'auto' or 'torch', got {self.backend!r} (for ONNX, export the "
                             "step with skcam.online.export_step_onnx).")
        self._pointwise = pointwise
        self.preprocessing_ = "pointwise"
        return "recurrent"

    def _setup_preprocessing(self, steps):
        if self.preprocessing not in ("auto", "affine", "pipeline"):
            raise ValueError(f"preprocessing must be 'auto', 'affine' or 'pipeline'; got "
                             f"{self.preprocessing!r}.")
        self._transform = None
        self.preprocessing_ = "none"
        if steps is None:
            return
        self.preprocessing_ = "pipeline"
        self._transform = steps.transform
        if self.preprocessing == "pipeline":
            return
        try:
            affine = AffinePreprocessing(steps, self.n_history_, self.n_channels_)
        except ValueError:
            if self.preprocessing == "affine":
                raise
            return
        dtype = np.dtype(self.dtype)
        self._transform = lambda X: affine.transform(X, dtype=dtype)
        self.preprocessing_ = "affine"

    def reset(self):
        """Forget the stream: the next sample is sample 0.

        Returns
        -------
        self : StreamingPredictor
        """
        self._tail = np.empty((0, self.n_channels_))
        self._context_stream = self._new_context()
        self.n_samples_seen_ = 0
        self._origin = 0  # stream index where the current contiguous history began
        self._last_time = None
        self._last_good = None
        self.glitches_ = dict.fromkeys(("held", "dropped", "repeated", "filled", "restarts"), 0)
        if self.policy is not None:
            self.policy.reset()
        self.stream_ = self._classifier.stream() if self.mode_ == "recurrent" else None
        return self

    # -- prediction -------------------------------------------------------------------------
    def predict_histories(self, histories):
        """The emitted probability of each raw history: preprocessing, then the network.

        Parameters
        ----------
        histories : array-like of shape (n, n_history_, n_channels_)
            Raw histories, as the labeller returns them.

        Returns
        -------
        proba : ndarray of shape (n,)
            Probability of ``pos_label`` (ensembles: their ``combine`` rule, the mean
            member probability), calibrated when ``calibration`` is set.
        """
        if self.mode_ == "recurrent":
            raise ValueError("In recurrent mode the net carries its state over the stream; "
                             "predict with update() or predict_recording(), or build the "
                             "predictor with mode='window' to predict histories.")
        histories = np.asarray(histories)
        if histories.ndim != 3 or histories.shape[1:] != (self.n_history_, self.n_channels_):
            raise ValueError(
                f"Expected raw histories of shape (n, {self.n_history_}, {self.n_channels_}); "
                f"got shape {histories.shape}."
            )
        return self._calibrate(self._predict_raw(histories))

    def _predict_raw(self, histories):
        """The pipeline's probability of each checked raw history (no calibration)."""
        out = np.empty(histories.shape[0])
        for start in range(0, histories.shape[0], self.batch_size):
            block = histories[start:start + self.batch_size].astype(self.dtype)
            if self._transform is not None:
                block = self._transform(block)
            out[start:start + block.shape[0]] = self.compiled_.predict_proba(block)[
                :, self._pos_index]
        return out

    def _calibrate(self, proba):
        if self.calibration is not None and proba.size:
            return self.calibration.transform(proba)
        return np.array(proba, dtype=np.float64)

    def _check_shape(self, samples):
        x = np.asarray(samples)
        if x.dtype.kind not in "biuf":
            raise ValueError(f"Expected real-valued samples; got dtype {x.dtype}.")
        x = x.astype(np.float64)
        if x.ndim == 1:
            x = x[np.newaxis]
        if x.ndim != 2 or x.shape[1] != self.n_inputs_:
            layout = ("as Recording.raw_channels()" if self.context_ is None else
                      "the raw channels then the camera pose, as RecordingContext.inputs()")
            raise ValueError(
                f"Expected samples of {self.n_inputs_} channels (one sample of shape "
                f"({self.n_inputs_},) or a chunk of shape (n, {self.n_inputs_}), channels "
                f"{layout}); got shape {np.shape(samples)}."
            )
        return x

    def _bad_rows(self, x):
        """Rows not finite in the model's dtype, or beyond ``max_abs``."""
        with np.errstate(over="ignore", invalid="ignore"):
            finite = np.isfinite(x.astype(self.dtype)).all(axis=1)
            return ~finite | ~(np.abs(np.where(np.isfinite(x), x, 0)) <= self.max_abs).all(
                axis=1)

    def _check_samples(self, samples, first_index):
        """The chunk as float64, or a ValueError naming its first bad sample."""
        x = self._check_shape(samples)
        bad = self._bad_rows(x)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            values = x[row]
            if not np.isfinite(values).all():
                what = "NaN or infinite values"
            else:
                value = float(values[np.argmax(np.abs(values))])
                with np.errstate(over="ignore"):
                    overflows = not np.isfinite(np.asarray(value, self.dtype))
                what = (f"{value:g}, which is not finite in {self.dtype}, the dtype the "
                        "pipeline runs in" if overflows
                        else f"{value:g}, beyond max_abs={self.max_abs:g}")
            raise ValueError(
                f"Sample {first_index + row} (row {row} of this chunk) holds {what}. The chunk "
                "was not used and the stream's state is unchanged; repair it (e.g. hold the "
                "last value) or use glitch='hold'."
            )
        return x

    def _check_times(self, timestamps, n):
        t = np.asarray(timestamps, dtype=np.float64).reshape(-1)
        if t.shape[0] != n or not np.isfinite(t).all():
            raise ValueError(f"timestamps must be {n} finite times in s, one per sample; got "
                             f"shape {np.shape(timestamps)}.")
        return t

    def _time_steps(self, t):
        """Each sample's time step from the previous one, in sampling periods."""
        previous = np.concatenate([[self._last_time if self._last_time is not None
                                    else t[0] - 1 / self.fs_], t[:-1]])
        return (t - previous) * self.fs_

    def _anchors(self, first, last, origin=0):
        """Emitted anchors ``a`` with ``first <= a <= last``, histories starting at ``origin``."""
        start = origin + self._first_anchor
        k0 = max(0, -(-(first - start) // self.hop))
        k1 = (last - start) // self.hop
        return start + self.hop * np.arange(k0, k1 + 1) if k1 >= k0 else \
            np.empty(0, dtype=int)

    def _result(self, anchors, proba):
        return Bunch(anchor_index=anchors, time=anchors / self.fs_, proba=proba,
                     calibrated=self._calibrate(proba))

    def update(self, samples, timestamps=None, *, moving=None):
        """Feed the next sample(s); get the probabilities of the anchors they complete.

        Glitches (see ``glitch``) never wedge the stream: with ``glitch="reject"`` a
        chunk holding one raises a ValueError and leaves the state unchanged, so the
        next chunk is used as if the bad one had not been sent; with ``"hold"`` they are
        repaired and counted in ``glitches_``.

        Parameters
        ----------
        samples : array-like of shape (n_inputs_,) or (n, n_inputs_)
            One raw sample, or a chunk of consecutive samples (with a ``context``: raw
            channels then the camera pose, :meth:`RecordingContext.inputs`).
        timestamps : array-like of shape (n,), default=None
            Time of each sample in s (any origin). When given, repeated samples, gaps
            and clock jumps are detected from them (a step more than half a sampling
            period away from ``1 / fs_``).
        moving : bool or array-like of bool of shape (n,), default=None
            Whether the camera moves at each sample (the controller knows); the
            policy raises no alarm while it does (and for its ``movement_refractory``
            after). None: not moving.

        Returns
        -------
        result : Bunch
            ``anchor_index`` (int array: samples seen when each prediction is made, one
            past the last sample of its history), ``time`` (``anchor_index / fs_``, s),
            ``proba`` (the pipeline's probability of ``pos_label``) and ``calibrated``
            (after ``calibration``; a copy of ``proba`` without one), one entry per
            anchor the samples complete; empty until the first full history. With a
            ``policy``, also ``alarm`` (bool per anchor, raised on ``calibrated``).
        """
        x = self._check_shape(samples)
        start = self.n_samples_seen_
        result = self._update(x, timestamps)
        if self.policy is not None:
            flags = np.zeros(x.shape[0], dtype=bool) if moving is None else \
                np.broadcast_to(np.asarray(moving, dtype=bool).ravel(), (x.shape[0],))
            # the camera state known at anchor a is that of its last sample, a - 1 (the
            # nearest row when glitch="hold" repaired the chunk)
            rows = np.clip(result.anchor_index - 1 - start, 0, max(x.shape[0] - 1, 0))
            result.alarm = self.policy.update(result.time, result.calibrated,
                                              flags[rows] if x.shape[0] else flags[:0])
        return result

    def _update(self, x, timestamps):
        t = None if timestamps is None else self._check_times(timestamps, x.shape[0])
        if self.glitch == "reject":
            x = self._check_samples(x, self.n_samples_seen_)
            if t is not None:
                steps = self._time_steps(t)
                irregular = np.flatnonzero(np.abs(steps - 1) > 0.5)
                if irregular.size:
                    row = int(irregular[0])
                    kind = ("a repeated sample" if abs(steps[row]) <= 0.5 else
                            "a clock jump backwards" if steps[row] < 0 else
                            f"a gap of {steps[row] - 1:.0f} missing samples")
                    raise ValueError(
                        f"Sample {self.n_samples_seen_ + row} (row {row} of this chunk) is "
                        f"{kind}: its time step is {steps[row] / self.fs_:.4g} s, expected "
                        f"{1 / self.fs_:.4g} s. The chunk was not used and the stream's state "
                        "is unchanged; use glitch='hold' to repair such streams."
                    )
            return self._push(x, None if t is None else t[-1])
        return self._update_hold(x, t)

    def _update_hold(self, x, t):
        """``glitch="hold"``: repair the chunk, splitting it at clock jumps."""
        bad = self._bad_rows(x)
        rows, results, counts = [], [], dict.fromkeys(self.glitches_, 0)
        last_good, last_time = self._last_good, self._last_time
        for i in range(x.shape[0]):
            if t is not None and last_time is not None:
                step = (t[i] - last_time) * self.fs_
                if abs(step) <= 0.5:
                    counts["repeated"] += 1
                    continue
                if step < -0.5 or step > self.n_history_ + 1.5:  # a clock jump: restart
                    results.append(self._push_rows(rows, last_time, counts))
                    rows, counts = [], dict.fromkeys(self.glitches_, 0)
                    self._restart()
                    self.glitches_["restarts"] += 1
                elif step > 1.5 and last_good is not None:
                    n_fill = round(step) - 1
                    rows.extend([last_good] * n_fill)
                    counts["filled"] += n_fill
            if bad[i]:
                if last_good is None:
                    counts["dropped"] += 1
                    last_time = t[i] if t is not None else last_time
                    continue
                rows.append(last_good)
                counts["held"] += 1
            else:
                last_good = x[i]
                rows.append(last_good)
            last_time = t[i] if t is not None else last_time
        results.append(self._push_rows(rows, last_time, counts))
        self._last_good = last_good
        anchors = np.concatenate([r.anchor_index for r in results])
        return self._result(anchors, np.concatenate([r.proba for r in results]))

    def _push_rows(self, rows, last_time, counts):
        x = np.array(rows, dtype=np.float64).reshape(-1, self.n_inputs_)
        result = self._push(x, last_time)
        for name, n in counts.items():
            self.glitches_[name] += n
        return result

    def _restart(self):
        """A clock jump: the next history starts at the next sample."""
        self._tail = np.empty((0, self.n_channels_))
        self._origin = self.n_samples_seen_
        self._context_stream = self._new_context()
        if self.stream_ is not None:
            self.stream_.reset()

    def _steps(self, x):
        """Recurrent mode: the probability after each sample of ``x``, state carried."""
        weights, bias = self._pointwise
        z = (x @ weights + bias).astype(np.float32)
        return self.stream_.update(z).proba

    def _push_recurrent(self, x, rows, last_time):
        """Step the net over checked samples; the state is restored if it fails."""
        start = self.n_samples_seen_
        stop = start + x.shape[0]
        anchors = self._anchors(start + 1, stop, self._origin)
        proba = np.empty(0)
        if x.shape[0]:
            saved = self.stream_.get_state()
            proba = self._steps(rows)[anchors - start - 1]
            if not np.isfinite(proba).all():
                self.stream_.set_state(saved)
                raise ValueError(
                    "The net gives non-finite probabilities at samples "
                    f"{anchors[~np.isfinite(proba)].tolist()}; the chunk was not used.")
            self._last_good = x[-1]
            self._last_time = last_time if last_time is not None else self._last_time
        self.n_samples_seen_ = stop
        return self._result(anchors, proba)

    def _push(self, x, last_time):
        """Append checked samples; predict the anchors they complete. State changes last
        (the live context's too: restored when the chunk fails)."""
        live = self._context_stream
        saved = None if live is None or not x.shape[0] else live.get_state()
        try:
            rows = self._with_context(x, live) if x.shape[0] else np.empty(
                (0, self.n_channels_))
            if self.mode_ == "recurrent":
                return self._push_recurrent(x, rows, last_time)
            return self._push_window(x, rows, last_time)
        except Exception:
            if saved is not None:
                live.set_state(saved)
            raise

    def _push_window(self, x, rows, last_time):
        start = self.n_samples_seen_
        stop = start + x.shape[0]
        anchors = self._anchors(start + 1, stop, self._origin)
        buffer = np.concatenate([self._tail, rows]) if self._tail.shape[0] else rows
        base = start - self._tail.shape[0]  # stream index of buffer[0]
        if anchors.size:
            windows = sliding_window_view(buffer, self.n_history_, axis=0)
            histories = windows[anchors - self.n_history_ - base].transpose(0, 2, 1)
            proba = self._predict_raw(histories)
            if not np.isfinite(proba).all():  # refuse rather than emit NaN; state unchanged
                raise ValueError(
                    "The pipeline gives non-finite probabilities for the histories ending at "
                    f"samples {anchors[~np.isfinite(proba)].tolist()}; the chunk was not used."
                )
        else:
            proba = np.empty(0)
        keep = min(self.n_history_ - 1, buffer.shape[0])
        self._tail = buffer[buffer.shape[0] - keep:].copy()
        self.n_samples_seen_ = stop
        if x.shape[0]:
            self._last_good = x[-1]
            self._last_time = last_time if last_time is not None else self._last_time
        return self._result(anchors, proba)

    def predict_recording(self, recording, movements=None):
        """The probability trace over a whole recording, in batches (fast).

        Equal to streaming the recording through :meth:`update` from a fresh state;
        the stream's own state is not touched.

        Parameters
        ----------
        recording : Recording or array-like of shape (n_samples, n_inputs_)
            A recording sampled at ``fs_``, or its stream samples (raw channels; with a
            context, then the camera pose).
        movements : array-like of shape (n_movements, 2), default=None
            ``[onset, end)`` of its camera movements in seconds
            (``labeller.movements_[name] / fs``): kept in the trace, so that it can be
            scored (:func:`skcam.metrics.event_curve`), and given to the policy.

        Returns
        -------
        trace : Bunch
            :func:`skcam.metrics.recording_trace`, the shape every ``predict_recording``
            returns, over every anchor ``n_history_, n_history_ + hop, ...`` (recurrent
            mode: ``hop, 2 hop, ...``): ``anchor_index``, ``time``, ``proba`` (the
            pipeline's), ``calibrated`` (after ``calibration``), ``alarm`` (the
            policy's, on ``calibrated``; all False without one), ``moving`` and
            ``movements`` (None when not given).
        """
        if isinstance(recording, Recording):
            if recording.fs != self.fs_:
                raise ValueError(
                    f"Recording {recording.name!r} is sampled at {recording.fs} Hz, but the "
                    f"pipeline was fitted at {self.fs_} Hz. Resample it first."
                )
            raw = recording.raw_channels() if self.context_ is None else \
                self.context_.inputs(recording)
        else:
            raw = recording
        raw = self._check_samples(raw, 0)
        raw = self._with_context(raw, self._new_context()) if raw.shape[0] else raw
        anchors = self._anchors(1, raw.shape[0])
        proba = np.empty(anchors.size)
        if self.mode_ == "recurrent":
            live = self.stream_
            try:  # a fresh stream over the whole recording: the live one is left alone
                self.stream_ = self._classifier.stream()
                if anchors.size:
                    proba = self._steps(raw)[anchors - 1]
            finally:
                self.stream_ = live
        elif anchors.size:
            windows = sliding_window_view(raw, self.n_history_, axis=0)  # a view: no copy
            for start in range(0, anchors.size, self.batch_size):
                chosen = anchors[start:start + self.batch_size] - self.n_history_
                proba[start:start + chosen.size] = self._predict_raw(
                    windows[chosen].transpose(0, 2, 1))
        time, calibrated = anchors / self.fs_, self._calibrate(proba)
        alarm = None
        if self.policy is not None and proba.size:
            moving = None if movements is None else movement_mask(time, movements)
            alarm = np.isin(time, self.policy.alarms(time, calibrated, moving=moving))
        return recording_trace(anchors, self.fs_, proba, calibrated=calibrated, alarm=alarm,
                               movements=movements)
