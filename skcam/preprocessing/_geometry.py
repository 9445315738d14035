"""Camera-frame geometry of the working instruments: where the work is in the view."""

from numbers import Real

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin, _fit_context
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_is_fitted

from ..datasets import raw_channel_names
from ..utils import SEQUENCE_INPUT, Fitted, validate_sequences
from ._kinematic_filter import KinematicFilter
from ._windower import _sequence_tags

#: Window summaries of each geometry channel (``output="summary"``), in output order.
SUMMARIES = ("last", "mean", "min", "max")

_MIN_DEPTH = 1e-3  # m: a tip at or behind the lens is projected as if 1 mm in front


def _geometry_names(arms):
    a, b = arms
    names = ["wp_x", "wp_y", "wp_z", "wp_centre_distance", "wp_view_x", "wp_view_y",
             "wp_view_radius"]
    for arm in arms:
        names += [f"{arm}_centre_distance", f"{arm}_view_radius", f"{arm}_edge_distance"]
    names += ["tool_distance", "wp_speed", "wp_centre_distance_rate", "wp_view_radius_rate",
              f"{a}_edge_distance_rate", f"{b}_edge_distance_rate", "tool_distance_rate"]
    return names


def _view_scale(fov):
    """tan(half the field of view), horizontal and vertical: the view's edge at depth 1."""
    angles = (fov, fov) if isinstance(fov, Real) else tuple(fov)
    if len(angles) != 2 or not all(isinstance(a, Real) and 0 < a < 180 for a in angles):
        raise ValueError(
            f"field_of_view must be an angle or (horizontal, vertical) angles in (0, 180) "
            f"degrees; got {fov!r}."
        )
    return np.tan(np.deg2rad(np.asarray(angles, dtype=np.float64)) / 2.0)


def _derived(value, expected, source):
    """None when a restored attribute equals what the parameters derive, else what it must be."""
    same = (np.array_equal(value, expected) if isinstance(expected, np.ndarray)
            else value == expected)
    return None if same else f"what the parameters derive ({source} {expected!r})"


class CameraGeometry(TransformerMixin, BaseEstimator, auto_wrap_output_keys=None):
    """Where the working instruments are in the endoscope's view, per time step or per window.

    Camera-control studies agree on what makes a surgeon (or an autonomous camera)
    move the endoscope: the work drifting away from the centre of the view, and the
    instruments approaching its edge. These are nonlinear functions of the
    camera-frame tool-tip positions that neither per-channel statistics nor a
    z-scored LSTM with few epochs easily learn, so this transformer computes them.
    Positions are in the camera frame, in metres: the view centre is the optical
    axis ``x = y = 0`` and ``z`` is the depth along it. The image is a rectangle of
    ``field_of_view = (horizontal, vertical)`` full angles (one number: a circular
    view). Image coordinates are normalised so that the edge of the view is at 1:
    ``u = x / (z tan(h / 2))``, ``v = y / (z tan(v / 2))``. Quantities, per time
    step (``a``, ``b`` are the two ``working_arms``):

    ``wp_x, wp_y, wp_z``
        The working point, the midpoint of the two working tool tips: the point
        instrument-tracking cameras keep centred (Pandya et al., 2014, a review of
        camera-assistance systems).
    ``wp_centre_distance``
        Its lateral distance from the optical axis, ``hypot(wp_x, wp_y)`` (m): the
        quantity a "dead-zone" tracker thresholds — the camera stays still while the
        working point is inside a central zone and re-centres when it leaves
        (Gruijthuijsen et al., 2022, robotic endoscope control via autonomous
        instrument tracking).
    ``wp_view_x, wp_view_y, wp_view_radius``
        Its offset in the image, ``(u, v)``, and its norm ``hypot(u, v)`` (0 at the
        centre, 1 on the edge along an axis). What the surgeon sees: the same
        lateral offset matters more at a small depth.
    ``{a,b}_centre_distance, {a,b}_view_radius``
        The same for each tool tip: one tool can leave the view while the midpoint
        stays central.
    ``{a,b}_edge_distance``
        Distance of each tip from the nearest edge of the image, ``1 - max(|u|,
        |v|)`` (``1 - hypot(u, v)`` for a circular view), normalised image units:
        1 at the centre, 0 on the edge, negative outside. Tools near the edge
        precede camera movements in recorded da Vinci cases (Jarc & Curet, 2017,
        camera-control metrics of expert surgeons, who keep the tools in view and
        move the camera more often).
    ``tool_distance``
        Distance between the two tips (m): spread-out tools need a wider view
        (zoom out), converging tools a closer one.
    ``wp_speed`` and the ``*_rate`` channels
        Speed of the working point (m/s) and the time derivatives (per second) of
        ``wp_centre_distance``, ``wp_view_radius``, the edge distances and
        ``tool_distance``: drifting away from the centre or towards the edge is the
        cue before the threshold is crossed. Central differences inside the window
        (``np.gradient``), one-sided at its ends.

    Channels are found by their names (``channel_names``), never by position:
    ``{arm}_pos_{x,y,z}`` (:class:`KinematicFilter`'s output) or ``{arm}_{x,y,z}``
    (raw channels, :func:`skcam.datasets.raw_channel_names`).

    Parameters
    ----------
    output : {"channels", "summary"}, default="channels"
        ``"channels"``: the input channels followed by the 20 geometry channels,
        per time step, ``(n, T, C + 20)``, for sequence models (``keep_input=False``
        drops the input channels). ``"summary"``: per geometry channel its last
        value, mean, minimum and maximum over the window (:data:`SUMMARIES`), a
        2-D ``(n, 80)`` table for classical models.
    channel_names : {"raw", "filtered"} or list of str, default="filtered"
        Names of the input channels. ``"raw"``: ``psm{i}_{x,y,z,gripper}`` per arm
        (the labeller's histories); ``"filtered"``: the default output of
        :class:`KinematicFilter` (``psm{i}_pos_x, ..., psm{i}_gripper``, 7 per arm).
        A list: one name per channel, e.g. ``KinematicFilter(...).
        get_feature_names_out()``.
    working_arms : tuple of 2 str, default=("psm1", "psm2")
        Name prefixes of the two working instruments.
    field_of_view : float or tuple of 2 float, default=(70.0, 55.0)
        Full opening angles of the image, degrees, (horizontal, vertical): a
        rectangular view, 70 x 55 degrees being typical of 0-degree da Vinci
        endoscopes (an assumption: set your endoscope's). One number: a circular
        view of that angle. Positions at a depth below 1 mm are projected as if at
        1 mm.
    fs : float, default=50.0
        Sampling rate in Hz, for the rates.
    keep_input : bool, default=True
        With ``output="channels"``, keep the input channels before the geometry.

    Attributes
    ----------
    n_features_in_ : int
        Time steps per window seen in ``fit``.
    n_channels_in_ : int
        Input channels.
    channel_names_in_ : ndarray of str
        The input channel names.
    position_channels_ : ndarray of shape (2, 3), dtype int
        Indices (found by name) of the x, y, z channels of each working arm.
    view_scale_ : ndarray of shape (2,)
        ``tan`` of the horizontal and vertical half-angles of ``field_of_view``.
    geometry_names_ : list of str
        The 20 geometry channel names.

    See Also
    --------
    skcam.baselines.TrackingRule : The dead-zone rule on ``wp_centre_distance``.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.preprocessing import CameraGeometry
    >>> X = np.zeros((1, 3, 8))  # 1 window, 3 time steps, raw channels of 2 arms
    >>> X[0, :, [0, 1, 2]] = [[0.03], [0.04], [0.1]]   # psm1 at (3, 4, 10) cm
    >>> X[0, :, [4, 5, 6]] = [[-0.01], [0.04], [0.1]]  # psm2 at (-1, 4, 10) cm
    >>> geo = CameraGeometry(output="summary", channel_names="raw").fit(X)
    >>> row = dict(zip(geo.get_feature_names_out(), geo.transform(X)[0]))
    >>> round(float(row["wp_centre_distance_last"]), 4), round(float(row["tool_distance_last"]), 4)
    (0.0412, 0.04)
    """

    _parameter_constraints = {
        "output": [StrOptions({"channels", "summary"})],
        "channel_names": [StrOptions({"raw", "filtered"}), list, tuple, np.ndarray],
        "working_arms": [tuple, list],
        "field_of_view": [Interval(Real, 0, 180, closed="neither"), tuple, list],
        "fs": [Interval(Real, 0, None, closed="neither")],
        "keep_input": ["boolean"],
    }

    # What fit derives from the parameters must be what they derive (a model file could
    # say otherwise); the channel indices must index the input.
    _fitted_attributes = {
        **SEQUENCE_INPUT,
        "view_scale_": Fitted("array", dtype="float64", shape=(2,), positive=True,
                              check=lambda v, s: _derived(v, _view_scale(s["field_of_view"]),
                                                          "field_of_view's")),
        "channel_names_in_": Fitted("names", shape=("n_channels_in_",)),
        "position_channels_": Fitted(
            "array", dtype="iu", shape=(2, 3), minimum=0,
            check=lambda v, s: None if (v < s["n_channels_in_"]).all()
            else "channel indices below n_channels_in_"),
        "geometry_names_": Fitted("object", check=lambda v, s: _derived(
            v, _geometry_names(tuple(s["working_arms"])), "working_arms'")),
    }

    def __init__(self, output="channels", channel_names="filtered", working_arms=("psm1", "psm2"),
                 field_of_view=(70.0, 55.0), fs=50.0, keep_input=True):
        self.output = output
        self.channel_names = channel_names
        self.working_arms = working_arms
        self.field_of_view = field_of_view
        self.fs = fs
        self.keep_input = keep_input

    def __sklearn_tags__(self):
        return _sequence_tags(super().__sklearn_tags__())

    def _resolve_names(self, n_channels):
        if isinstance(self.channel_names, str):
            if self.channel_names == "raw":
                if n_channels % 4:
                    raise ValueError(
                        f"channel_names='raw' expects 4 channels per arm (psm{{i}}_x, _y, _z, "
                        f"_gripper); X has {n_channels} channels. Pass the channel names."
                    )
                return np.asarray(raw_channel_names(n_channels // 4), dtype=object)
            if n_channels % 7:
                raise ValueError(
                    f"channel_names='filtered' expects KinematicFilter's default 7 channels per "
                    f"arm; X has {n_channels} channels. Pass the names from "
                    f"KinematicFilter(...).get_feature_names_out()."
                )
            kf = KinematicFilter().fit(np.zeros((1, 20, 4 * (n_channels // 7))))
            return kf.get_feature_names_out()
        names = np.asarray(self.channel_names, dtype=object)
        if names.ndim != 1 or len(names) != n_channels:
            raise ValueError(
                f"channel_names has {names.size} names; X has {n_channels} channels (the last "
                "axis). skcam's layout is (n_windows, n_timesteps, n_channels)."
            )
        return names

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Find the working arms' position channels by name.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels)
            Windows of camera-frame positions (m).
        y : None
            Ignored.

        Returns
        -------
        self : CameraGeometry
        """
        arms = tuple(self.working_arms)
        if len(arms) != 2 or not all(isinstance(a, str) for a in arms) or arms[0] == arms[1]:
            raise ValueError(
                f"working_arms must be two different arm names; got {self.working_arms!r}."
            )
        self.view_scale_ = self._view_scale()  # validated once, here
        X = validate_sequences(self, X, reset=True)
        names = self._resolve_names(X.shape[2])
        index = {name: i for i, name in enumerate(names)}
        channels, missing = [], []
        for arm in arms:
            row = []
            for axis in "xyz":
                found = [index[n] for n in (f"{arm}_pos_{axis}", f"{arm}_{axis}") if n in index]
                if not found:
                    missing.append(f"{arm}_pos_{axis} (or {arm}_{axis})")
                row.append(found[0] if found else -1)
            channels.append(row)
        if missing:
            raise ValueError(
                f"CameraGeometry needs the camera-frame positions of the working arms {arms}; "
                f"channels {missing} are absent from the {len(names)} channels "
                f"{[str(n) for n in names[:8]]}{' ...' if len(names) > 8 else ''}. Keep "
                "'position' in KinematicFilter's features, or set working_arms/channel_names."
            )
        self.channel_names_in_ = names
        self.position_channels_ = np.asarray(channels, dtype=int)
        self.geometry_names_ = _geometry_names(arms)
        return self

    def _view_scale(self):
        return _view_scale(self.field_of_view)

    def _geometry(self, X):
        """(n, T, C) -> (n, T, 20) geometry channels, float64."""
        tips = X[:, :, self.position_channels_].astype(np.float64)  # (n, T, 2, 3)
        scale = self.view_scale_
        circular = isinstance(self.field_of_view, Real)
        wp = tips.mean(axis=2)

        def view(p):  # normalised image coordinates: the edge is at 1
            depth = np.maximum(p[..., 2], _MIN_DEPTH)
            return p[..., 0] / (depth * scale[0]), p[..., 1] / (depth * scale[1])

        wp_u, wp_v = view(wp)
        columns = [wp[..., 0], wp[..., 1], wp[..., 2], np.hypot(wp[..., 0], wp[..., 1]),
                   wp_u, wp_v, np.hypot(wp_u, wp_v)]
        edges = []
        for k in range(2):
            u, v = view(tips[:, :, k])
            radius = np.hypot(u, v)
            edges.append(1.0 - (radius if circular else np.maximum(np.abs(u), np.abs(v))))
            columns += [np.hypot(tips[:, :, k, 0], tips[:, :, k, 1]), radius, edges[-1]]
        tool_distance = np.linalg.norm(tips[:, :, 0] - tips[:, :, 1], axis=-1)
        columns.append(tool_distance)

        def rate(x):
            if x.shape[1] < 2:
                return np.zeros_like(x)
            return np.gradient(x, axis=1) * self.fs

        wp_velocity = np.stack([rate(wp[..., j]) for j in range(3)], axis=-1)
        columns += [np.linalg.norm(wp_velocity, axis=-1), rate(columns[3]), rate(columns[6]),
                    rate(edges[0]), rate(edges[1]), rate(tool_distance)]
        return np.stack(columns, axis=-1)

    def transform(self, X):
        """Compute the geometry channels or their window summaries.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels)
            Windows as long as those seen in ``fit``.

        Returns
        -------
        Xt : ndarray of shape (n_windows, n_timesteps, n_channels + 20) or (n_windows, 80)
            See ``output`` and ``keep_input``; the input's dtype.
        """
        check_is_fitted(self)
        X = validate_sequences(self, X, reset=False)
        geometry = self._geometry(X)
        if self.output == "summary":
            stats = {"last": geometry[:, -1], "mean": geometry.mean(axis=1),
                     "min": geometry.min(axis=1), "max": geometry.max(axis=1)}
            return np.concatenate([stats[s] for s in SUMMARIES], axis=1).astype(X.dtype)
        geometry = geometry.astype(X.dtype)
        return np.concatenate([X, geometry], axis=2) if self.keep_input else geometry

    def get_feature_names_out(self, input_features=None):
        """Output names: channel names, or ``{geometry}_{summary}`` for summaries.

        Parameters
        ----------
        input_features : array-like of str, default=None
            Ignored unless given: must equal ``channel_names_in_``.

        Returns
        -------
        names : ndarray of str
        """
        check_is_fitted(self)
        if input_features is not None and list(input_features) != list(self.channel_names_in_):
            raise ValueError("input_features differ from the channel names seen in fit.")
        if self.output == "summary":
            return np.asarray([f"{g}_{s}" for s in SUMMARIES for g in self.geometry_names_],
                              dtype=object)
        names = list(self.channel_names_in_) if self.keep_input else []
        return np.asarray(names + self.geometry_names_, dtype=object)
