"""The paper's protocol: filtering whole recordings before cutting windows."""

import numpy as np
from sklearn.utils.validation import check_is_fitted

from ..labelling import HorizonLabeller
from ..preprocessing import KinematicFilter


def whole_recording_windows(recordings, labeller, kinematic_filter=None):
    """Windows of features filtered over *whole recordings*, at the labeller's anchors.

    The paper differentiated and zero-phase filtered each recording as a whole, then
    cut segments. Both steps can reach past a window's end: a zero-phase filter runs
    backwards in time, and central differences use the next sample. At a camera
    movement the camera-frame instrument positions jump, so with whole-recording
    processing the last samples of the window just before a movement can carry a trace
    of it. skcam's default processes each window on its own
    (:class:`~skcam.preprocessing.KinematicFilter` in the pipeline), which uses no sample
    after the window's end. This function builds the paper's version of the same
    windows, at the same anchors, so the two protocols compare paired; pass
    ``KinematicFilter(mode="causal", derivative="backward")`` for whole-recording
    processing that never looks ahead. How much the paper's version leaks depends on
    the camera start, the onsets and the differences; the study's ``leak`` experiment
    measures it (see :ref:`protocol`).

    Parameters
    ----------
    recordings : list of Recording
        The recordings the labeller was fitted on, by name.
    labeller : HorizonLabeller
        Fitted with ``fit_resample``; its ``anchors_`` give the windows.
    kinematic_filter : KinematicFilter, default=None
        The filter to run over each whole recording; ``KinematicFilter(fs=labeller.fs_)``
        (zero-phase, the paper's cut-offs) when None.

    Returns
    -------
    X : ndarray of shape (n_anchors, n_history, n_features)
        Filtered features, in the order of the labeller's samples, dtype of the
        labeller. A pipeline on them starts with ``Windower`` (no ``KinematicFilter``).

    Examples
    --------
    >>> from skcam.datasets import simulate_recordings
    >>> from skcam.labelling import HorizonLabeller
    >>> from skcam.study import whole_recording_windows
    >>> recs = simulate_recordings(n_experts=1, n_novices=0, duration=120.0, random_state=0)
    >>> lab = HorizonLabeller(history=1.0, negatives_per_positive=2, random_state=0)
    >>> X, y, groups = lab.fit_resample(recs)
    >>> whole_recording_windows(recs, lab).shape == X.shape[:2] + (21,)
    True
    """
    if not isinstance(labeller, HorizonLabeller):
        raise ValueError(f"labeller must be a HorizonLabeller; got {type(labeller).__name__}.")
    check_is_fitted(labeller, "anchors_")
    by_name = {rec.name: rec for rec in recordings}
    missing = sorted(set(labeller.anchors_.recording) - set(by_name))
    if missing:
        raise ValueError(f"The labeller's anchors come from recordings not given: {missing}.")
    kf = kinematic_filter if kinematic_filter is not None else KinematicFilter(fs=labeller.fs_)
    n_hist = labeller.n_history_
    anchors = labeller.anchors_
    out = None
    for name in np.unique(anchors.recording):
        rows = np.flatnonzero(anchors.recording == name)
        raw = by_name[name].raw_channels()[np.newaxis]
        features = kf.fit_transform(raw)[0]
        idx = anchors.anchor_index[rows][:, None] + np.arange(-n_hist, 0)[None, :]
        windows = features[idx]
        if out is None:
            out = np.empty((anchors.anchor_index.size, n_hist, features.shape[1]),
                           dtype=labeller.dtype)
        out[rows] = windows
    return out
