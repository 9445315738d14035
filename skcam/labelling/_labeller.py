"""The task definition: anchors, their labels and their raw histories."""

import warnings
from numbers import Integral, Real

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from sklearn.base import BaseEstimator
from sklearn.utils import Bunch, check_random_state
from sklearn.utils._param_validation import HasMethods, Interval, StrOptions
from sklearn.utils.validation import check_is_fitted

from ..datasets import Recording
from ..utils import SampledArray
from ._movements import detect_camera_movements

#: Units of ``metadata["camera_movements"]``, named by ``metadata["camera_movements_unit"]``.
MOVEMENT_UNITS = ("samples", "seconds")


def _movements_from_metadata(rec):
    """``[onset, end)`` sample intervals from metadata, in explicit or unambiguous units.

    ``metadata["camera_movements_unit"]`` says "samples" or "seconds"; without it the
    values must be whole numbers (sample indices): fractional values are refused as
    ambiguous rather than truncated.
    """
    where = f"Recording {rec.name!r}: metadata['camera_movements']"
    movements = rec.metadata.get("camera_movements")
    if movements is None:
        raise ValueError(
            f"Recording {rec.name!r} has no metadata['camera_movements']; use "
            "movements='detect' to find them on the camera trajectory."
        )
    unit = rec.metadata.get("camera_movements_unit")
    if unit is not None and unit not in MOVEMENT_UNITS:
        raise ValueError(f"Recording {rec.name!r}: metadata['camera_movements_unit'] must be "
                         f"one of {MOVEMENT_UNITS}; got {unit!r}.")
    try:
        values = np.asarray(movements, dtype=np.float64).reshape(-1, 2)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where} must be an (n, 2) array of [onset, end) intervals: "
                         f"{exc}") from exc
    if not np.isfinite(values).all():
        raise ValueError(f"{where} holds NaN or infinite values; every movement needs a "
                         "finite onset and end.")
    if unit == "seconds":
        values = np.round(values * rec.fs)
    elif not np.array_equal(values, np.round(values)):
        example = float(values[values != np.round(values)][0])
        raise ValueError(
            f"{where} holds fractional values (e.g. {example:g}): sample indices are whole "
            "numbers. Set metadata['camera_movements_unit'] = 'seconds' if they are times, "
            "or 'samples' with whole numbers."
        )
    movements = values.astype(np.int64)
    if np.any(movements[:, 1] <= movements[:, 0]) or np.any(movements < 0) or np.any(
            movements[:, 1] > rec.n_samples) or np.any(np.diff(movements[:, 0]) <= 0):
        raise ValueError(
            f"{where} must hold sorted, non-empty [onset, end) sample intervals inside the "
            f"recording ({rec.n_samples} samples)."
        )
    return movements


class HorizonLabeller(BaseEstimator):
    """Turn recordings into labelled windows: the sample unit of every skcam model.

    A sample is an *anchor*: one moment in one recording at which a window ends. Its
    window is the ``history`` seconds of raw instrument channels before the anchor. It
    is **positive** when a camera movement begins exactly ``horizon`` seconds after the
    anchor (``horizon=0``: the movement begins right after the window, the paper's
    "before camera movement" segment) and **negative** when no movement begins within
    ``guard`` seconds of that moment.

    Anchors are dropped when their history, or the ``horizon`` gap after it, touches a
    camera movement or the start of the recording. So every window duration up to
    ``history`` (see :class:`~skcam.preprocessing.Windower`) sees the same anchors, and
    durations are compared paired, on identical events.

    Every positive is kept. Negatives are drawn uniformly from the valid anchors of the
    same recording, ``negatives_per_positive`` times as many as that recording's
    positives (so every recording has the same class balance and recording identity
    does not predict the label), or all of them.

    Parameters
    ----------
    horizon : float, default=0.0
        Seconds between the anchor and the onset of the movement to predict. A task
        parameter (how far ahead a controller must know), not a hyperparameter.
    history : float, default=4.0
        Seconds of raw kinematics returned per anchor: the longest window duration a
        pipeline can then crop. The paper's longest segment is 4 s, so by default every
        duration it compared (0.5-4 s) is cropped from the same anchors. ``skcam fit``
        trains one model instead and labels with 2 s, the longest window of the
        factory's models (:func:`~skcam.make_camera_pipeline`): a longer history only
        drops positives whose history touches an earlier movement (358 of 416 kept
        with 2 s, 302 with 4 s on the built-in data:
        ``benchmarks/results/anchor_counts.csv``).
    negatives_per_positive : int or "all", default=20
        Negatives drawn per positive of each recording. The default leaves enough for a
        balanced test split and 15 disjoint majority subsets (the paper's ensemble).
        ``"all"`` keeps every valid negative (memory grows with recording length).
    guard : float, default=0.0
        Negatives may not have a movement onset within ``guard`` seconds of
        ``anchor + horizon``: a band that keeps near-duplicates of positive windows out
        of the negative class. 0 is the paper's definition.
    threshold, hysteresis, min_movement, merge_gap : float
        Camera-movement detection, see :func:`detect_camera_movements` (``threshold``
        in m/s, ``min_movement`` = its ``min_duration`` and ``merge_gap`` in seconds).
    margin : float, default=0.0
        Seconds by which each *detected* movement is widened on both sides
        (``movements="detect"`` only; ``movements_`` holds the widened intervals, and
        positives are anchored ``horizon`` before the widened onset). The detector
        locates each onset (:func:`detect_camera_movements`, ``onset="located"``), so no
        pad is needed: measured against true onsets (``benchmarks/onset_lateness.py``,
        three seeds), the 95th percentile of its lateness is 0 samples on minimum-jerk,
        abrupt and overlaid starts, and at most 0.6 % of onsets are found 1-3 samples
        late; a pad would turn horizon 0 (the movement begins right after the window,
        the paper's task) into a later horizon for every exactly-found onset. Widen for
        a camera whose starts the detector finds later (measure them first).
    movements : {"detect", "metadata"}, default="detect"
        Where camera movements come from: detected on the camera trajectory, or read
        from ``recording.metadata["camera_movements"]`` (an ``(n, 2)`` array of
        ``[onset, end)`` intervals: e.g. camera-pedal presses from a loader, or the
        simulator's true movements, to measure what detection itself changes). Their
        unit is ``metadata["camera_movements_unit"]``, ``"samples"`` or ``"seconds"``;
        without it they must be whole sample indices (fractional values are refused as
        ambiguous, not truncated).
    group_by : {"surgeon", "recording"}, default="surgeon"
        What the returned ``groups`` identify, for grouped cross-validation.
    fs : float or None, default=None
        Expected sampling rate in Hz. None accepts any rate shared by all recordings.
    dtype : {"float32", "float64"}, default="float32"
        Dtype of ``X``. torch networks need float32; float64 doubles the memory.
    random_state : int, RandomState instance or None, default=None
        Controls the draw of negatives.
    context : RecordingContext or None, default=None
        Causal context of each recording's past beyond the window
        (:class:`skcam.context.RecordingContext`, or any object with its
        ``transform(recording)`` and ``get_feature_names_out()``): its channels,
        computed over the whole recording from its kinematics and camera pose (each
        sample from the samples up to it), are appended to every window's samples, after
        the raw channels. The anchors are the same with or without it; models that use
        it start with :class:`skcam.preprocessing.ContextUnion`.

    Attributes
    ----------
    anchors_ : Bunch of arrays, one entry per returned sample
        ``recording``, ``surgeon``, ``expertise``, ``task`` (str), ``anchor_index`` (sample
        index one past the window's last sample), ``anchor_time`` (s), ``onset_time``
        (s, the onset the positive predicts; NaN for negatives) and ``label``.
    movements_ : dict of str to ndarray of shape (n_movements, 2)
        ``[onset, end)`` sample indices per recording name: detected and widened by
        ``margin``, or read from the metadata.
    summary_ : list of dict
        Per recording: movements detected, positives kept and dropped (and why),
        valid negative anchors, negatives kept, and whether it was skipped.
    fs_ : float
        Sampling rate of the recordings.
    channel_names_ : list of str
        Names of the channels of ``X``: the raw channels, then the context's.
    ground_truth_ : dict of str to dict
        For recordings that carry the simulator's ground truth
        (``metadata["onset_probability"]``), per recording name: its
        ``onset_probability``, ``true_onsets`` and, where the recording carries it
        (simulator version 3), ``population_onset_probability`` (references, not
        copies). Read by :func:`~skcam.labelling.oracle_scores`; empty for real
        recordings.

    See Also
    --------
    detect_camera_movements : The movement detector used on the camera trajectory.
    skcam.preprocessing.Windower : Crops the histories to a window duration.

    Examples
    --------
    >>> from skcam.datasets import simulate_recordings
    >>> from skcam.labelling import HorizonLabeller
    >>> recs = simulate_recordings(n_experts=1, n_novices=1, duration=180.0, random_state=0)
    >>> labeller = HorizonLabeller(horizon=0.5, history=2.0, negatives_per_positive=5,
    ...                            random_state=0)
    >>> X, y, groups = labeller.fit_resample(recs)
    >>> X.shape[1:], X.dtype
    ((100, 12), dtype('float32'))
    >>> int((y == 0).sum()) == 5 * int(y.sum())
    True
    >>> import numpy as np
    >>> pos = y == 1
    >>> bool(np.allclose(labeller.anchors_.onset_time[pos] - labeller.anchors_.anchor_time[pos],
    ...                  0.5))
    True
    """

    _parameter_constraints = {
        "horizon": [Interval(Real, 0.0, None, closed="left")],
        "history": [Interval(Real, 0.0, None, closed="neither")],
        "negatives_per_positive": [Interval(Integral, 0, None, closed="left"),
                                   StrOptions({"all"})],
        "guard": [Interval(Real, 0.0, None, closed="left")],
        "threshold": [Interval(Real, 0.0, None, closed="neither")],
        "hysteresis": [Interval(Real, 0.0, 1.0, closed="right")],
        "min_movement": [Interval(Real, 0.0, None, closed="left")],
        "merge_gap": [Interval(Real, 0.0, None, closed="left")],
        "margin": [Interval(Real, 0.0, None, closed="left")],
        "movements": [StrOptions({"detect", "metadata"})],
        "group_by": [StrOptions({"surgeon", "recording"})],
        "fs": [Interval(Real, 0.0, None, closed="neither"), None],
        "dtype": [StrOptions({"float32", "float64"})],
        "random_state": ["random_state"],
        "context": [None, HasMethods(["transform", "get_feature_names_out"])],
    }

    def __init__(self, horizon=0.0, history=4.0, *, negatives_per_positive=20, guard=0.0,
                 threshold=0.005, hysteresis=0.4, min_movement=0.2, merge_gap=0.3,
                 margin=0.0, movements="detect", group_by="surgeon", fs=None, dtype="float32",
                 random_state=None, context=None):
        self.horizon = horizon
        self.history = history
        self.negatives_per_positive = negatives_per_positive
        self.guard = guard
        self.threshold = threshold
        self.hysteresis = hysteresis
        self.min_movement = min_movement
        self.merge_gap = merge_gap
        self.margin = margin
        self.movements = movements
        self.group_by = group_by
        self.fs = fs
        self.dtype = dtype
        self.random_state = random_state
        self.context = context

    # -- validation -------------------------------------------------------------------
    def _check_recordings(self, recordings):
        if isinstance(recordings, Recording):
            recordings = [recordings]
        recordings = list(recordings)
        if not recordings:
            raise ValueError("HorizonLabeller needs at least one Recording; got none.")
        for i, rec in enumerate(recordings):
            if not isinstance(rec, Recording):
                raise ValueError(
                    f"HorizonLabeller takes skcam.datasets.Recording objects; item {i} is "
                    f"{type(rec).__name__}. Load files with skcam.io or build Recordings."
                )
        # Recordings without a camera trajectory (e.g. JIGSAWS, skcam.io) carry
        # metadata["labelled"] = False: there are no camera movements to label.
        unlabelled = [rec.name for rec in recordings if rec.metadata.get("labelled") is False]
        if unlabelled:
            raise ValueError(
                f"HorizonLabeller needs the camera arm's trajectory, but recordings "
                f"{unlabelled} are unlabelled (metadata['labelled'] is False: no camera data, "
                "e.g. JIGSAWS). Use them for streaming prediction or statistics, not labelling."
            )
        rates = sorted({rec.fs for rec in recordings})
        if self.fs is not None and rates != [float(self.fs)]:
            bad = [rec.name for rec in recordings if rec.fs != float(self.fs)]
            raise ValueError(
                f"HorizonLabeller expects recordings sampled at fs={self.fs} Hz; "
                f"{bad} are not (rates found: {rates}). Resample them first."
            )
        if len(rates) > 1:
            raise ValueError(
                f"All recordings must share one sampling rate; found {rates} Hz. Resample "
                "them to a common rate first."
            )
        arms = sorted({rec.n_arms for rec in recordings})
        if len(arms) > 1:
            raise ValueError(
                f"All recordings must have the same instrument arms (channel layout); found "
                f"{arms} arms."
            )
        names = [rec.name for rec in recordings]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"Recording names must be unique; repeated: {dup}.")
        return recordings

    # -- labelling ----------------------------------------------------------------------
    def find_movements(self, recording):
        """The camera movements of ``recording``, found as this labeller labels them.

        The one path to a recording's movements: the labels, the event-level scores
        (:func:`~skcam.online.recording_traces`), the streaming net's step targets
        (:func:`~skcam.nn.make_step_sequences`) and a saved model's streamed events
        (:meth:`~skcam.workflow.CameraModel.movements`) all call it. Needs no fit.

        Parameters
        ----------
        recording : Recording

        Returns
        -------
        movements : ndarray of shape (n_movements, 2), dtype int
            ``[onset, end)`` sample indices: detected with this labeller's settings
            (``threshold``, ``hysteresis``, ``min_movement``, ``merge_gap``, ``margin``)
            or read from ``metadata["camera_movements"]`` (``movements="metadata"``).

        Examples
        --------
        >>> from skcam import HorizonLabeller, simulate_recordings
        >>> rec = simulate_recordings(n_experts=1, n_novices=0, duration=60.0,
        ...                           random_state=0)[0]
        >>> found = HorizonLabeller().find_movements(rec)
        >>> found.shape[1], bool((found[:, 1] > found[:, 0]).all())
        (2, True)
        """
        self._validate_params()
        if not isinstance(recording, Recording):
            raise ValueError(f"find_movements takes a Recording; got "
                             f"{type(recording).__name__}.")
        if self.movements == "metadata":
            return _movements_from_metadata(recording)
        return detect_camera_movements(
            recording.camera, recording.fs, threshold=self.threshold,
            hysteresis=self.hysteresis, min_duration=self.min_movement,
            merge_gap=self.merge_gap, margin=self.margin,
        )

    def _label_one(self, rec, rng, n_hist, n_horizon, n_guard):
        """Positive and negative anchors (sample indices) of one recording."""
        movements = self.find_movements(rec)
        n = rec.n_samples
        info = {"recording": rec.name, "n_samples": n, "movements": len(movements),
                "positives": 0, "positives_dropped_overlap": 0, "valid_negative_anchors": 0,
                "negatives": 0, "skipped": ""}
        if n_hist + n_horizon > n:
            info["skipped"] = (f"history + horizon ({(n_hist + n_horizon) / rec.fs:g} s) is "
                               f"longer than the recording ({rec.duration:g} s)")
            return movements, np.empty(0, int), np.empty(0, int), info
        if len(movements) == 0:
            info["skipped"] = "no camera movement detected"
            return movements, np.empty(0, int), np.empty(0, int), info
        moving = np.zeros(n, dtype=bool)
        for start, end in movements:
            moving[start:end] = True
        busy = np.concatenate([[0], np.cumsum(moving)])
        # Anchor a (exclusive end of the window) is valid when [a - n_hist, a + n_horizon)
        # lies inside the recording and touches no movement sample.
        anchors = np.arange(n_hist, n - n_horizon + 1)
        valid = busy[anchors + n_horizon] - busy[anchors - n_hist] == 0
        onsets = movements[:, 0]
        pos = onsets - n_horizon
        pos_ok = (pos >= n_hist) & valid[np.clip(pos - n_hist, 0, valid.size - 1)]
        pos_ok &= pos <= n - n_horizon
        positives = pos[pos_ok]
        info["positives"] = int(positives.size)
        info["positives_dropped_overlap"] = int((~pos_ok).sum())
        # Negatives: valid anchors with no onset within the guard of anchor + horizon.
        target = anchors + n_horizon
        nearest = np.searchsorted(onsets, target - n_guard, side="left")
        has_onset = (nearest < onsets.size) & (
            onsets[np.minimum(nearest, onsets.size - 1)] <= target + n_guard
        )
        candidates = anchors[valid & ~has_onset]
        info["valid_negative_anchors"] = int(candidates.size)
        if self.negatives_per_positive == "all":
            negatives = candidates
        else:
            k = int(self.negatives_per_positive) * positives.size
            if k > candidates.size:
                warnings.warn(
                    f"Recording {rec.name!r}: {k} negatives requested but only "
                    f"{candidates.size} valid anchors exist; keeping them all.",
                    UserWarning, stacklevel=3,
                )
                k = candidates.size
            negatives = np.sort(rng.choice(candidates, size=k, replace=False))
        info["negatives"] = int(negatives.size)
        return movements, positives, negatives, info

    def fit(self, recordings, y=None):
        """Detect movements and choose the anchors of ``recordings``.

        Parameters
        ----------
        recordings : Recording or iterable of Recording
            The recordings to label.
        y : None
            Ignored; the labels come from the camera trajectory.

        Returns
        -------
        self : HorizonLabeller
        """
        self._fit(recordings)
        return self

    def _fit(self, recordings):
        self._validate_params()
        recordings = self._check_recordings(recordings)
        fs = recordings[0].fs
        n_hist = int(round(self.history * fs))
        n_horizon = int(round(self.horizon * fs))
        n_guard = int(round(self.guard * fs))
        if n_hist < 1:
            raise ValueError(f"history={self.history} s is shorter than one sample at {fs} Hz.")
        if abs(n_horizon - self.horizon * fs) > 1e-6 or abs(n_hist - self.history * fs) > 1e-6:
            warnings.warn(
                f"horizon={self.horizon} s and history={self.history} s are rounded to whole "
                f"samples at {fs} Hz ({n_horizon} and {n_hist} samples).",
                UserWarning, stacklevel=3,
            )
        rng = check_random_state(self.random_state)
        self.fs_ = fs
        self.n_history_ = n_hist
        self.n_horizon_ = n_horizon
        self.channel_names_ = recordings[0].channel_names + self._context_names()
        self.movements_, self.summary_, chosen = {}, [], []
        self.ground_truth_ = {
            rec.name: {"onset_probability": rec.metadata["onset_probability"],
                       "true_onsets": np.asarray(rec.metadata.get("true_onsets", []), int),
                       **({"population_onset_probability":
                           rec.metadata["population_onset_probability"]}
                          if "population_onset_probability" in rec.metadata else {})}
            for rec in recordings if "onset_probability" in rec.metadata
        }
        for rec in recordings:
            movements, positives, negatives, info = self._label_one(
                rec, rng, n_hist, n_horizon, n_guard
            )
            self.movements_[rec.name] = movements
            self.summary_.append(info)
            if info["skipped"]:
                warnings.warn(f"Recording {rec.name!r} skipped: {info['skipped']}.",
                              UserWarning, stacklevel=3)
            chosen.append((rec, positives, negatives))
        n_pos = sum(p.size for _, p, _ in chosen)
        n_neg = sum(q.size for _, _, q in chosen)
        if n_pos == 0:
            reasons = "; ".join(f"{s['recording']}: {s['skipped'] or 'no positive anchor'}"
                                for s in self.summary_)
            raise ValueError(
                "No positive anchor: no camera movement with a full, movement-free history "
                f"of {self.history} s before it (horizon {self.horizon} s). Per recording: "
                f"{reasons}."
            )
        if n_neg == 0:
            raise ValueError("No negative anchor could be drawn from the recordings.")
        return chosen

    def fit_resample(self, recordings, y=None):
        """Label ``recordings`` and return the windows, labels and groups.

        Named after imbalanced-learn's ``fit_resample`` (fit, then return the samples a
        model trains on) because it is the same step of a workflow, but it is not an
        imbalanced-learn sampler: it takes recordings, not ``X``, and returns a third
        value, the ``groups`` every grouped split of the windows needs. To label more
        recordings with the settings and layout a labeller was fitted on (e.g. a
        held-out set), use :meth:`label`.

        Parameters
        ----------
        recordings : Recording or iterable of Recording
            The recordings to label.
        y : None
            Ignored.

        Returns
        -------
        X : SampledArray of shape (n_anchors, history * fs, 4 * n_arms + n_context)
            Raw instrument channels (``channel_names_``; then the ``context`` channels,
            if any) of the window ending at each anchor:
            an ndarray carrying ``X.fs`` (Hz), checked by the steps with an ``fs``
            (:class:`skcam.utils.SampledArray`).
        y : ndarray of shape (n_anchors,), dtype int
            1 for "before camera movement", 0 otherwise.
        groups : ndarray of shape (n_anchors,), dtype object
            Surgeon or recording of each anchor (``group_by``), for grouped splits.
        """
        X, y, groups, self.anchors_ = self._windows(self._fit(recordings))
        return X, y, groups

    def label(self, recordings):
        """Label new recordings as this fitted labeller labelled its own.

        The task (``horizon``, ``history``, detection) and the layout the labeller was
        fitted on (sampling rate, channels) are kept; recordings of another rate or
        channel layout are refused. Negatives are drawn from ``random_state`` afresh, so
        the same call gives the same anchors. The fitted attributes are left as they
        were.

        Parameters
        ----------
        recordings : Recording or iterable of Recording

        Returns
        -------
        X, y, groups : as :meth:`fit_resample`
        anchors : Bunch
            The new anchors, as :attr:`anchors_` describes them.

        Examples
        --------
        >>> from skcam import HorizonLabeller, simulate_recordings
        >>> recs = simulate_recordings(n_experts=2, n_novices=0, duration=120.0,
        ...                            random_state=0)
        >>> lab = HorizonLabeller(history=1.0, negatives_per_positive=2, random_state=0)
        >>> X, y, groups = lab.fit_resample(recs[:2])
        >>> X_new, y_new, groups_new, anchors = lab.label(recs[2:])
        >>> X_new.shape[1:] == X.shape[1:], sorted(set(groups_new))
        (True, ['E2'])
        """
        check_is_fitted(self, "anchors_")
        recordings = self._check_recordings(recordings)
        fs = recordings[0].fs
        if fs != self.fs_:
            raise ValueError(f"The labeller was fitted on recordings at {self.fs_} Hz; these "
                             f"are at {fs} Hz. Resample them first.")
        channels = recordings[0].channel_names + self._context_names()
        if channels != list(self.channel_names_):
            raise ValueError(f"The labeller was fitted on channels {list(self.channel_names_)};"
                             f" these recordings (with the context) have {channels}.")
        rng = check_random_state(self.random_state)
        n_guard = int(round(self.guard * fs))
        chosen = []
        for rec in recordings:
            _, positives, negatives, info = self._label_one(
                rec, rng, self.n_history_, self.n_horizon_, n_guard)
            if info["skipped"]:
                warnings.warn(f"Recording {rec.name!r} skipped: {info['skipped']}.",
                              UserWarning, stacklevel=2)
            chosen.append((rec, positives, negatives))
        if sum(p.size + q.size for _, p, q in chosen) == 0:
            raise ValueError("No anchor could be drawn from these recordings.")
        return self._windows(chosen)

    def _context_names(self):
        if self.context is None:
            return []
        if not (callable(getattr(self.context, "transform", None))
                and callable(getattr(self.context, "get_feature_names_out", None))):
            raise ValueError(f"context must be a RecordingContext (transform(recording), "
                             f"get_feature_names_out()); got {type(self.context).__name__}.")
        return [str(n) for n in self.context.get_feature_names_out()]

    def _samples(self, rec):
        """Each sample's channels: raw, then the causal context of the recording so far."""
        if self.context is None:
            return rec.raw_channels()
        context = np.asarray(self.context.transform(rec))
        if context.shape != (rec.n_samples, len(self._context_names())):
            raise ValueError(f"context.transform gave shape {context.shape} for recording "
                             f"{rec.name!r}; expected one row per sample ({rec.n_samples}) "
                             "and one column per name of get_feature_names_out().")
        return np.concatenate([rec.raw_channels(), context], axis=1)

    def _windows(self, chosen):
        """X, y, groups and the anchors' Bunch of the chosen anchors of each recording."""
        n_hist = self.n_history_
        meta = {k: [] for k in ("recording", "surgeon", "expertise", "task", "anchor_index",
                                "label")}
        n_total = sum(p.size + q.size for _, p, q in chosen)
        n_channels = 4 * chosen[0][0].n_arms + len(self._context_names())
        # Filled in place: peak memory is X itself, not X plus per-recording copies.
        X = np.empty((n_total, n_hist, n_channels), dtype=self.dtype)
        row = 0
        for rec, positives, negatives in chosen:
            anchors = np.concatenate([positives, negatives])
            if anchors.size == 0:
                continue
            # A strided view over the recording: only the kept windows are copied.
            windows = sliding_window_view(self._samples(rec), n_hist, axis=0)
            X[row:row + anchors.size] = windows[anchors - n_hist].transpose(0, 2, 1)
            row += anchors.size
            labels = np.concatenate([np.ones(positives.size, int), np.zeros(negatives.size, int)])
            for key, value in (("recording", rec.name), ("surgeon", rec.surgeon),
                               ("expertise", rec.expertise), ("task", rec.task)):
                meta[key].append(np.full(anchors.size, value, dtype=object))
            meta["anchor_index"].append(anchors)
            meta["label"].append(labels)
        anchors_ = {k: np.concatenate(v) for k, v in meta.items()}
        anchors_["anchor_time"] = anchors_["anchor_index"] / self.fs_
        anchors_["onset_time"] = np.where(
            anchors_["label"] == 1, (anchors_["anchor_index"] + self.n_horizon_) / self.fs_,
            np.nan,
        )
        y = anchors_["label"].copy()
        groups = anchors_[self.group_by].copy()
        # X carries fs: the steps check it
        return SampledArray(X, self.fs_), y, groups, Bunch(**anchors_)

    def summary_table(self):
        """The per-recording counts of :attr:`summary_` as aligned text.

        Returns
        -------
        table : str
        """
        check_is_fitted(self, "summary_")
        cols = ["recording", "movements", "positives", "positives_dropped_overlap",
                "negatives", "skipped"]
        rows = [[str(s[c]) for c in cols] for s in self.summary_]
        widths = [max(len(c), *(len(r[i]) for r in rows)) for i, c in enumerate(cols)]
        fmt = "  ".join(f"{{:<{w}}}" for w in widths)
        return "\n".join([fmt.format(*cols)] + [fmt.format(*r) for r in rows])


def movements_of(recordings, movements=None):
    """Each recording's camera movements, from one source: the labelling's own path.

    Parameters
    ----------
    recordings : iterable of Recording
    movements : None, HorizonLabeller or dict of str to array, default=None
        None: found as a default :class:`HorizonLabeller` labels them; a labeller (or
        any object with ``find_movements(recording)``): found as it labels them; a
        dict: ``[onset, end)`` sample intervals per recording name (e.g. a fitted
        labeller's ``movements_``), which must name every recording.

    Returns
    -------
    movements : dict of str to ndarray of shape (n_movements, 2)
        ``[onset, end)`` sample intervals per recording name.

    Examples
    --------
    >>> from skcam import HorizonLabeller, simulate_recordings
    >>> from skcam.labelling import movements_of
    >>> recs = simulate_recordings(n_experts=1, n_novices=0, duration=60.0, random_state=0)
    >>> found = movements_of(recs)
    >>> all((found[r.name] == HorizonLabeller().find_movements(r)).all() for r in recs)
    True
    """
    recordings = list(recordings)
    if movements is None:
        movements = HorizonLabeller()
    if hasattr(movements, "find_movements"):
        return {rec.name: movements.find_movements(rec) for rec in recordings}
    if not isinstance(movements, dict):
        raise ValueError(f"movements must be None, a HorizonLabeller or a dict of intervals "
                         f"per recording name; got {type(movements).__name__}.")
    missing = [rec.name for rec in recordings if rec.name not in movements]
    if missing:
        raise ValueError(f"movements has no intervals for recordings {missing}.")
    return {rec.name: np.asarray(movements[rec.name]).reshape(-1, 2) for rec in recordings}
