"""Why a simulated surgeon moves the camera: named, documented camera-timing mechanisms.

A *decision mechanism* turns what the surgeon sees (the instruments in the camera
frame, the sub-task in progress) into a non-negative *drive*; the simulator scales each
mechanism's drive by a rate calibrated so that the mechanism causes its share
(``weight``) of the published number of camera movements, and the surgeon decides to
move the camera as a point process whose intensity is the sum. A *preparatory
mechanism* changes the instruments' kinematics between a decision and the camera's
start; the paper saw none ("the instruments were not idle before camera movements"),
so these are opt-in, for sensitivity studies.

Every mechanism draws its surgeon-specific parameters (thresholds, time constants) with
:meth:`CameraMechanism.surgeon_parameters`, so surgeons differ in how they use the
camera, as Jarc & Curet (2017) measured.
"""

from numbers import Real

import numpy as np
from scipy import signal

#: Half-angles (rad) of the simulated endoscope's view, horizontal and vertical: a
#: 70 x 55 degree field, typical of 0-degree da Vinci endoscopes (Pandya et al. 2014
#: review field-of-view constraints). Image coordinates are normalised so that the edge
#: of the view is at +-1.
VIEW_HALF_ANGLES = (np.deg2rad(35.0), np.deg2rad(27.5))
# Time constants (s) over which a surgeon integrates an off-centre or near-edge view.
_DWELL_S = (2.0, 4.0)


def view_coordinates(position):
    """Normalised image coordinates of camera-frame positions: the view's edge is at +-1.

    Parameters
    ----------
    position : ndarray of shape (..., 3)
        Camera-frame x, y, z (z is the depth along the optical axis), metres.

    Returns
    -------
    uv : ndarray of shape (..., 2)
        ``x / (z tan(h))`` and ``y / (z tan(v))`` with the half-angles of
        :data:`VIEW_HALF_ANGLES`; depths below 1 cm are clipped to 1 cm.

    Examples
    --------
    >>> import numpy as np
    >>> view_coordinates(np.array([0.0, 0.0, 0.1])).tolist()
    [0.0, 0.0]
    """
    position = np.asarray(position, dtype=float)
    depth = np.maximum(position[..., 2], 0.01)
    scale = np.tan(np.asarray(VIEW_HALF_ANGLES))
    return position[..., :2] / (depth[..., None] * scale)


def edge_distance(position):
    """Distance of camera-frame positions to the nearest edge of the view (1 = centre).

    Parameters
    ----------
    position : ndarray of shape (..., 3)
        Camera-frame positions, metres.

    Returns
    -------
    distance : ndarray of shape (...)
        ``1 - max(|u|, |v|)`` in normalised image coordinates: 0 on the edge, negative
        outside the view.

    Examples
    --------
    >>> import numpy as np
    >>> float(edge_distance(np.array([0.0, 0.0, 0.1])))
    1.0
    """
    return 1.0 - np.abs(view_coordinates(position)).max(axis=-1)


def _dwell(drive, fs, time_constant):
    """Leaky integration (first order, causal) of a drive from its first sample on.

    A surgeon reacts to a view that has *stayed* off-centre, not to a brief excursion:
    the drive of a position is integrated with a surgeon-specific time constant. It
    restarts at each camera movement (the view is new), with the first value held.
    """
    if time_constant <= 0 or drive.size == 0:
        return drive
    a = 1.0 - np.exp(-1.0 / (fs * time_constant))
    zi = np.array([(1.0 - a) * drive[0]])
    return signal.lfilter([a], [1.0, -(1.0 - a)], drive, zi=zi)[0]


class CameraMechanism:
    """Base class of the simulator's camera-timing mechanisms.

    Subclasses set ``name`` and ``kind`` (``"decision"`` or ``"preparatory"``).
    Decision mechanisms implement :meth:`drive`; ``kinematic`` says whether the drive
    depends on the kinematics (only such mechanisms are scaled by ``coupling``).

    Parameters
    ----------
    weight : float, default=1.0
        For a decision mechanism, its relative share of the camera movements (the
        scenario's weights are normalised to sum to 1). For a preparatory mechanism,
        its strength (see the subclass).

    Examples
    --------
    A mechanism of your own: move the camera when the two tools come close together.

    >>> import numpy as np
    >>> from skcam.datasets import CameraMechanism, simulate_recordings
    >>> class ToolsMeet(CameraMechanism):
    ...     name = "tools_meet"
    ...     def drive(self, view, params):
    ...         gap = np.linalg.norm(view["tools"][:, 0] - view["tools"][:, 1], axis=-1)
    ...         return np.maximum(0.04 - gap, 0.0) / 0.04
    >>> # a new mechanism has no population base rate: simulator v2 calibrates it per recording
    >>> recs = simulate_recordings(n_experts=1, n_novices=0, duration=120.0, version=2,
    ...                            scenario=[ToolsMeet(0.5), Recentre(0.5)], random_state=0)
    >>> set(recs[0].metadata["movement_causes"]) <= {"tools_meet", "recentre", "unprompted"}
    True
    """

    name = "mechanism"
    kind = "decision"
    kinematic = True

    def __init__(self, weight=1.0):
        self.weight = weight

    def parameter_ranges(self, expertise):
        """The population distribution of this mechanism's surgeon-specific parameters.

        Each parameter is uniform on its range; :meth:`surgeon_parameters` draws from
        them in this order, and simulator v3 narrows them about their centres
        (``trait_spread``, :func:`~skcam.datasets.draw_surgeon_traits`).

        Parameters
        ----------
        expertise : {"expert", "novice"}
            The surgeon's level.

        Returns
        -------
        ranges : dict of str to (float, float)
            ``{name: (low, high)}``; empty for a mechanism without parameters.
        """
        return {}

    def surgeon_parameters(self, rng, expertise):
        """Draw this mechanism's parameters for one surgeon.

        Parameters
        ----------
        rng : numpy.random.RandomState
            The simulator's generator.
        expertise : {"expert", "novice"}
            The surgeon's level.

        Returns
        -------
        params : dict
            One uniform draw per range of :meth:`parameter_ranges`, in its order.
        """
        return {name: rng.uniform(lo, hi)
                for name, (lo, hi) in self.parameter_ranges(expertise).items()}

    def drive(self, view, params):
        """Non-negative drive per sample (decision mechanisms only).

        Parameters
        ----------
        view : dict
            ``"tools"``: (n, 2, 3) camera-frame positions of the two working tool tips;
            ``"working_point"``: (n, 3) their midpoint; ``"since_subtask"``: (n,)
            seconds since the current sub-task began; ``"fs"``: the sampling rate. The
            samples are consecutive, from the end of the last camera movement (or the
            recording's start), so a mechanism may filter them causally.
        params : dict
            This surgeon's parameters (:meth:`surgeon_parameters`).

        Returns
        -------
        drive : ndarray of shape (n,)
        """
        raise NotImplementedError

    def __repr__(self):
        return f"{type(self).__name__}(weight={self.weight!r})"

    def __eq__(self, other):
        return type(self) is type(other) and self.weight == other.weight

    __hash__ = None


class Recentre(CameraMechanism):
    """Re-centre the view when the working point drifts off-centre.

    The drive is zero while the working point (midpoint of the two working tool tips,
    camera frame) stays inside a central dead zone of radius ``r`` (normalised image
    coordinates) and grows as ``((d - r) / r) ** 2`` outside it, integrated over a
    surgeon-specific dwell time in [2, 4] s (a surgeon re-centres a view that has stayed
    off-centre, not one a tool crossed briefly). This is the rule of the
    autonomous endoscope controller of Gruijthuijsen et al. (2022, "Robotic endoscope
    control via autonomous instrument tracking", Front. Robot. AI 9:832208), which
    follows the instruments' centroid only once it leaves a central dead zone, and of
    the camera-viewpoint automation reviewed by Pandya et al. (2014, "A review of camera
    viewpoint automation in robotic and laparoscopic surgery", Robotics 3:310-329); the
    paper cites both lines of work. The dead zone is surgeon-specific: experts keep a
    tighter view and move the camera more often (Jarc & Curet 2017, "Viewpoint matters",
    Surg. Endosc. 31:1192-1202), ``r`` in [0.10, 0.25] for experts, [0.15, 0.35] for
    novices.

    Parameters
    ----------
    weight : float, default=0.35
        Relative share of the camera movements.

    Examples
    --------
    >>> import numpy as np
    >>> m = Recentre()
    >>> view = {"working_point": np.array([[0.0, 0.0, 0.1], [0.05, 0.0, 0.1]])}
    >>> m.drive(view, {"dead_zone": 0.2}).round(2).tolist()
    [0.0, 6.61]
    """

    name = "recentre"

    def __init__(self, weight=0.35):
        super().__init__(weight)

    def parameter_ranges(self, expertise):
        dead_zone = (0.10, 0.25) if expertise == "expert" else (0.15, 0.35)
        return {"dead_zone": dead_zone, "dwell_s": _DWELL_S}

    def drive(self, view, params):
        d = np.linalg.norm(view_coordinates(view["working_point"]), axis=-1)
        r = params["dead_zone"]
        raw = (np.maximum(d - r, 0.0) / r) ** 2
        return _dwell(raw, view.get("fs", 50.0), params.get("dwell_s", 0.0))


class EdgeOfView(CameraMechanism):
    """Move the camera when an instrument approaches the edge of the view.

    Instruments must stay in the field of view, or the surgeon works blind and risks
    injuring tissue (the paper's Introduction, citing Mariani et al. 2020 and
    Eslamian et al. 2016; the instrument-tracking controllers reviewed by Pandya et al.
    2014 all keep the tools in view). The drive is zero while both working tool tips
    are further than a surgeon-specific margin ``m`` from the edge of the view
    (normalised image coordinates, :func:`edge_distance`) and grows as
    ``((m - e) / m) ** 2`` as the nearer one, at distance ``e``, closes in, integrated
    over a surgeon-specific dwell time in [2, 4] s. ``m`` in [0.15, 0.30].

    Parameters
    ----------
    weight : float, default=0.2
        Relative share of the camera movements.

    Examples
    --------
    >>> import numpy as np
    >>> tools = np.array([[[0.0, 0.0, 0.1], [0.06, 0.0, 0.1]]])
    >>> EdgeOfView().drive({"tools": tools}, {"margin": 0.2}).round(2).tolist()
    [0.08]
    """

    name = "edge"

    def __init__(self, weight=0.2):
        super().__init__(weight)

    def parameter_ranges(self, expertise):
        return {"margin": (0.15, 0.30), "dwell_s": _DWELL_S}

    def drive(self, view, params):
        e = edge_distance(view["tools"]).min(axis=-1)
        m = params["margin"]
        raw = (np.clip(m - e, 0.0, m) / m) ** 2
        return _dwell(raw, view.get("fs", 50.0), params.get("dwell_s", 0.0))


class Reframe(CameraMechanism):
    """Re-frame the view after a change of sub-task (a large change of workspace).

    Surgeons re-frame the scene between the steps of a procedure: a robotic camera that
    switches between tracking the instruments and showing the anatomical site of the
    current surgical stage (Ko et al. 2005, cited by the paper) and the viewpoint
    changes that Jarc & Curet (2017) counted both follow the task's structure. The
    simulator's tool tips move to a new working site about every 40 s (a new sub-task);
    the drive is ``exp(-t / T)``, ``t`` seconds after the sub-task began, with a
    surgeon-specific ``T`` in [1, 4] s. The tools' travel to the new site is visible in
    the kinematics, the moment the sub-task began is not.

    Parameters
    ----------
    weight : float, default=0.4
        Relative share of the camera movements.

    Examples
    --------
    >>> import numpy as np
    >>> view = {"since_subtask": np.array([0.0, 4.0])}
    >>> Reframe().drive(view, {"time_constant": 4.0}).round(3).tolist()
    [1.0, 0.368]
    """

    name = "reframe"

    def __init__(self, weight=0.4):
        super().__init__(weight)

    def parameter_ranges(self, expertise):
        return {"time_constant": (1.0, 4.0)}

    def drive(self, view, params):
        return np.exp(-np.asarray(view["since_subtask"], dtype=float) / params["time_constant"])


class Unprompted(CameraMechanism):
    """Unprompted re-views: camera movements with no cause in the instruments' kinematics.

    Surgeons also move the camera to look around, inspect tissue or check an instrument
    outside the working area (Pandya et al. 2014; Jarc & Curet 2017 count every
    viewpoint change, whatever prompted it). Modelled as a Poisson process: a constant
    drive. With ``coupling < 1`` it also takes the share the kinematic mechanisms lose,
    so ``coupling=0`` leaves only unprompted movements (the negative control).

    Parameters
    ----------
    weight : float, default=0.05
        Relative share of the camera movements.

    Examples
    --------
    >>> import numpy as np
    >>> Unprompted().drive({"since_subtask": np.zeros(3)}, {}).tolist()
    [1.0, 1.0, 1.0]
    """

    name = "unprompted"
    kinematic = False

    def __init__(self, weight=0.05):
        super().__init__(weight)

    def drive(self, view, params):
        return np.ones(np.shape(view["since_subtask"])[0])


class PreparatorySlowdown(CameraMechanism):
    """Opt-in: the instruments slow down during the reaction delay before the camera starts.

    The behaviour of skcam's first simulator: between the decision and the camera's
    start, the instruments decelerate smoothly to ``1 - weight * c`` of their speed
    (``c``: the surgeon's coupling). The paper saw no such preparation in its segments
    ("the instruments were not idle before camera movements, and did not appear to
    exhibit any visible patterns of preparation"), so it is off by default; use it to
    measure how much a preparatory tell inflates a model's score. The kinematics then
    reveal a pending decision, so the recorded onset probability is no longer the
    Bayes-optimal score (``metadata["ceiling_exact"]`` is False).

    Parameters
    ----------
    weight : float in [0, 1], default=1.0
        Strength: the fraction of the speed lost by the camera's start.

    Examples
    --------
    >>> PreparatorySlowdown(0.5)
    PreparatorySlowdown(weight=0.5)
    """

    name = "slowdown"
    kind = "preparatory"

    def __init__(self, weight=1.0):
        super().__init__(weight)


class PedalFreeze(CameraMechanism):
    """Opt-in: the instruments freeze as the camera pedal is pressed, just before the camera starts.

    On the da Vinci, pressing the camera pedal hands the masters over to the camera and
    holds the instruments still; the lag between the press and the camera's first
    motion is of unknown size. This mechanism holds the instruments still for the last
    ``weight * c * F`` seconds of the reaction delay (``F`` a surgeon-specific press
    lag in [0.1, 0.3] s, ``c`` the surgeon's coupling). Off by default; like
    :class:`PreparatorySlowdown` it makes the recorded onset probability a lower bound
    of what the kinematics reveal.

    Parameters
    ----------
    weight : float in [0, 1], default=1.0
        Strength: the fraction of the press lag during which the instruments are held.

    Examples
    --------
    >>> PedalFreeze()
    PedalFreeze(weight=1.0)
    """

    name = "pedal_freeze"
    kind = "preparatory"

    def __init__(self, weight=1.0):
        super().__init__(weight)

    def parameter_ranges(self, expertise):
        return {"press_lag_s": (0.1, 0.3)}


#: The mechanisms a scenario dict may name, by name.
MECHANISMS = {m.name: m for m in (Recentre, EdgeOfView, Reframe, Unprompted,
                                  PreparatorySlowdown, PedalFreeze)}


def default_scenario():
    """The default mechanisms: the four decision mechanisms, no preparation.

    Returns
    -------
    scenario : list of CameraMechanism

    Examples
    --------
    >>> [m.name for m in default_scenario()]
    ['recentre', 'edge', 'reframe', 'unprompted']
    """
    return [Recentre(), EdgeOfView(), Reframe(), Unprompted()]


def check_scenario(scenario):
    """Validate a scenario and return its mechanisms.

    Parameters
    ----------
    scenario : None, dict or sequence of CameraMechanism
        None: :func:`default_scenario`. A dict maps mechanism names (keys of
        :data:`MECHANISMS`) to weights. A sequence holds mechanism objects.

    Returns
    -------
    mechanisms : list of CameraMechanism
        Each name at most once, at least one decision mechanism with a positive weight.

    Examples
    --------
    >>> [repr(m) for m in check_scenario({"recentre": 2, "unprompted": 1})]
    ['Recentre(weight=2)', 'Unprompted(weight=1)']
    """
    if scenario is None:
        return default_scenario()
    if isinstance(scenario, dict):
        unknown = sorted(set(scenario) - set(MECHANISMS))
        if unknown:
            raise ValueError(
                f"scenario names unknown mechanisms {unknown}; known: {sorted(MECHANISMS)}."
            )
        mechanisms = [MECHANISMS[name](weight) for name, weight in scenario.items()]
    elif isinstance(scenario, CameraMechanism):
        mechanisms = [scenario]
    else:
        try:
            mechanisms = list(scenario)
        except TypeError:
            raise ValueError(
                "scenario must be None, a dict of mechanism weights or a list of "
                f"CameraMechanism objects; got {type(scenario).__name__}."
            ) from None
    names = []
    for m in mechanisms:
        if not isinstance(m, CameraMechanism):
            raise ValueError(
                f"scenario items must be CameraMechanism objects; got {type(m).__name__}."
            )
        w = m.weight
        if isinstance(w, bool) or not isinstance(w, Real) or not (
                np.isfinite(w) and w >= 0):
            raise ValueError(f"Mechanism {m.name!r} needs a finite weight >= 0; got {w!r}.")
        if m.kind == "preparatory" and w > 1:
            raise ValueError(f"Preparatory mechanism {m.name!r} needs a weight in [0, 1]; "
                             f"got {w!r}.")
        names.append(m.name)
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ValueError(f"scenario repeats mechanisms {repeated}; give each at most once.")
    if not any(m.kind == "decision" and m.weight > 0 for m in mechanisms):
        raise ValueError(
            "scenario needs at least one decision mechanism (recentre, edge, reframe, "
            "unprompted) with a positive weight."
        )
    return mechanisms
