"""`StreamingPredictor`: a fitted skcam pipeline, run sample by sample as a controller would."""

import math
from numbers import Integral, Real

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from sklearn.pipeline import Pipeline
from sklearn.utils import Bunch
from sklearn.utils.validation import check_is_fitted

from ..datasets import Recording
from ..metrics import movement_mask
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
    """The sampling rates the pipeline's steps were configured with (their ``fs``)."""
    steps = pipeline.steps if isinstance(pipeline, Pipeline) else [("", pipeline)]
    rates = {}
    for name, est in steps:
        params = est.get_params(deep=False) if hasattr(est, "get_params") else {}
        if isinstance(params.get("fs"), Real):
            rates[name or type(est).__name__] = float(params["fs"])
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
    calibration : fitted BaseRateCalibrator or None, default=None
        Applied to the emitted probability (:class:`BaseRateCalibrator`: the
        probability at the stream's base rate).
    policy : fitted AlarmPolicy or None, default=None
        Turns the emitted probabilities into alarms: :meth:`update` and
        :meth:`predict_recording` then also return ``alarm``.

    Attributes
    ----------
    n_history_ : int
        Samples per history (the pipeline's ``n_features_in_``: time steps).
    n_channels_ : int
        Raw channels per sample.
    fs_ : float
        Sampling rate in Hz.
    compiled_ : CompiledClassifier
        The classifier on its runtime; ``compiled_.backend`` is the one in use.
    preprocessing_ : {"affine", "pipeline", "none"}
        How the preprocessing runs ("none": the pipeline is a bare classifier).
    n_samples_seen_ : int
        Samples received since construction or :meth:`reset`.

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
                 n_threads=1, batch_size=256, dtype="float32", pos_label=1, calibration=None,
                 policy=None):
        self.pipeline = pipeline
        self.hop = hop
        self.fs = fs
        self.backend = backend
        self.preprocessing = preprocessing
        self.n_threads = n_threads
        self.batch_size = batch_size
        self.dtype = dtype
        self.pos_label = pos_label
        self.calibration = calibration
        self.policy = policy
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
        self._setup_preprocessing(preprocessing)
        self.compiled_ = compile_classifier(classifier, self.backend, n_threads=self.n_threads,
                                            batch_size=self.batch_size)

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
        self.n_samples_seen_ = 0
        if self.policy is not None:
            self.policy.reset()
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
            Probability of ``pos_label`` (hard-voting ensembles: the fraction of
            members voting for it).
        """
        histories = np.asarray(histories)
        if histories.ndim != 3 or histories.shape[1:] != (self.n_history_, self.n_channels_):
            raise ValueError(
                f"Expected raw histories of shape (n, {self.n_history_}, {self.n_channels_}); "
                f"got shape {histories.shape}."
            )
        out = np.empty(histories.shape[0])
        for start in range(0, histories.shape[0], self.batch_size):
            block = histories[start:start + self.batch_size].astype(self.dtype)
            if self._transform is not None:
                block = self._transform(block)
            out[start:start + block.shape[0]] = self.compiled_.predict_proba(block)[
                :, self._pos_index]
        if self.calibration is not None and out.size:
            out = self.calibration.transform(out)
        return out

    def _check_samples(self, samples, first_index):
        x = np.asarray(samples, dtype=np.float64)
        if x.ndim == 1:
            x = x[np.newaxis]
        if x.ndim != 2 or x.shape[1] != self.n_channels_:
            raise ValueError(
                f"Expected samples of {self.n_channels_} channels (one sample of shape "
                f"({self.n_channels_},) or a chunk of shape (n, {self.n_channels_}), channels "
                f"as Recording.raw_channels()); got shape {np.shape(samples)}."
            )
        finite = np.isfinite(x).all(axis=1)
        if not finite.all():
            bad = int(np.flatnonzero(~finite)[0])
            raise ValueError(
                f"Sample {first_index + bad} (row {bad} of this chunk) contains NaN or "
                "infinite values; interpolate or hold the last value before streaming it."
            )
        return x

    def _anchors(self, first, last):
        """Emitted anchors ``a`` with ``first <= a <= last``."""
        k0 = max(0, -(-(first - self.n_history_) // self.hop))
        k1 = (last - self.n_history_) // self.hop
        return self.n_history_ + self.hop * np.arange(k0, k1 + 1) if k1 >= k0 else \
            np.empty(0, dtype=int)

    def _result(self, anchors, proba):
        return Bunch(anchor_index=anchors, time=anchors / self.fs_, proba=proba)

    def update(self, samples, *, moving=None):
        """Feed the next sample(s); get the probabilities of the anchors they complete.

        Parameters
        ----------
        samples : array-like of shape (n_channels_,) or (n, n_channels_)
            One raw sample, or a chunk of consecutive samples.
        moving : bool or array-like of bool of shape (n,), default=None
            Whether the camera moves at each sample (the controller knows); the
            policy raises no alarm while it does (and for its ``movement_refractory``
            after). None: not moving.

        Returns
        -------
        result : Bunch
            ``anchor_index`` (int array: samples seen when each prediction is made, one
            past the last sample of its history), ``time`` (``anchor_index / fs_``, s)
            and ``proba`` (probability of ``pos_label``), one entry per anchor the
            samples complete; empty until the first full history. With a ``policy``,
            also ``alarm`` (bool per anchor).
        """
        start = self.n_samples_seen_
        x = self._check_samples(samples, start)
        stop = start + x.shape[0]
        anchors = self._anchors(start + 1, stop)
        buffer = np.concatenate([self._tail, x]) if self._tail.shape[0] else x
        base = start - self._tail.shape[0]  # stream index of buffer[0]
        if anchors.size:
            windows = sliding_window_view(buffer, self.n_history_, axis=0)
            histories = windows[anchors - self.n_history_ - base].transpose(0, 2, 1)
            proba = self.predict_histories(histories)
        else:
            proba = np.empty(0)
        keep = min(self.n_history_ - 1, buffer.shape[0])
        self._tail = buffer[buffer.shape[0] - keep:].copy()
        self.n_samples_seen_ = stop
        result = self._result(anchors, proba)
        if self.policy is not None:
            flags = np.zeros(x.shape[0], dtype=bool) if moving is None else \
                np.broadcast_to(np.asarray(moving, dtype=bool).ravel(), (x.shape[0],))
            # the camera state known at anchor a is that of its last sample, a - 1
            result.alarm = self.policy.update(result.time, proba, flags[anchors - 1 - start])
        return result

    def predict_recording(self, recording, movements=None):
        """The probability trace over a whole recording, in batches (fast).

        Equal to streaming the recording through :meth:`update` from a fresh state;
        the stream's own state is not touched.

        Parameters
        ----------
        recording : Recording or array-like of shape (n_samples, n_channels_)
            A recording sampled at ``fs_``, or its raw channels.
        movements : array-like of shape (n_movements, 2), default=None
            ``[onset, end)`` of its camera movements in seconds
            (``labeller.movements_[name] / fs``): kept in the trace, so that it can be
            scored (:func:`skcam.metrics.event_curve`), and given to the policy.

        Returns
        -------
        trace : Bunch
            ``anchor_index``, ``time`` (s) and ``proba`` of every anchor
            ``n_history_, n_history_ + hop, ...`` of the recording; ``movements`` when
            given; ``alarm`` (bool per anchor) with a ``policy``.
        """
        if isinstance(recording, Recording):
            if recording.fs != self.fs_:
                raise ValueError(
                    f"Recording {recording.name!r} is sampled at {recording.fs} Hz, but the "
                    f"pipeline was fitted at {self.fs_} Hz. Resample it first."
                )
            raw = recording.raw_channels()
        else:
            raw = recording
        raw = self._check_samples(raw, 0)
        anchors = self._anchors(1, raw.shape[0])
        proba = np.empty(anchors.size)
        if anchors.size:
            windows = sliding_window_view(raw, self.n_history_, axis=0)  # a view: no copy
            for start in range(0, anchors.size, self.batch_size):
                chosen = anchors[start:start + self.batch_size] - self.n_history_
                proba[start:start + chosen.size] = self.predict_histories(
                    windows[chosen].transpose(0, 2, 1))
        trace = self._result(anchors, proba)
        if movements is not None:
            trace.movements = np.asarray(movements, dtype=np.float64).reshape(-1, 2)
        if self.policy is not None:
            moving = None if movements is None else movement_mask(trace.time, movements)
            trace.alarm = np.isin(trace.time, self.policy.alarms(trace.time, proba,
                                                                 moving=moving)) \
                if proba.size >= 1 else np.zeros(0, dtype=bool)
        return trace
