"""Simulator v3's surgeons: traits drawn once per surgeon from per-level population distributions.

A surgeon of simulator v3 is a set of *traits*, drawn once and kept across all of that
surgeon's tasks (a task changes the work, not the surgeon):

* **Sensitivity** ``s_m`` to each decision mechanism ``m`` (a multiplier of the
  mechanism's population base rate, :mod:`skcam.datasets._population`): lognormal with
  mean 1, ``log s_m = sigma (sqrt(rho) z_0 + sqrt(1 - rho) z_m) - sigma**2 / 2`` with
  ``z_0, z_m ~ N(0, 1)``: a factor ``z_0`` shared by the surgeon's mechanisms (how much
  this surgeon uses the camera at all) and one of each mechanism's own.
  ``sigma = 0.35`` for experts and ``0.45`` for novices, ``rho = 0.5``. **These are
  assumptions**, not published figures: Jarc & Curet (2017, "Viewpoint matters",
  Surg. Endosc. 31:1192-1202) validated camera-movement frequency as a skill metric
  on the da Vinci — frequency differs between surgeons, more between levels than
  within one — but no per-surgeon spread that could be quoted was at hand. What
  they imply: a sensitivity CV of ``sqrt(exp(sigma**2) - 1)`` = 0.36 (experts) /
  0.47 (novices), and for the weighted sum over the default mechanisms (shares 0.35 /
  0.2 / 0.4 / 0.05) a CV of about ``sigma sqrt(rho + (1 - rho) sum w**2)`` = 0.29 /
  0.37 before the Poisson noise of the counts and the variation of the work; the
  between-surgeon CV of the counts that results is measured by
  ``benchmarks/calibrate_population.py`` (its results file). Novices are assumed more
  heterogeneous than experts (habits not yet settled).
* **Thresholds and time constants** of each mechanism (dead zone, margin, dwell,
  re-framing time constant, pedal-press lag): uniform on the ranges of
  :meth:`CameraMechanism.parameter_ranges` (their sources are in each mechanism's
  docstring), as in simulator v2.
* **Reaction delay** ``R`` uniform on [0.3, 0.7] s (each movement then waits
  ``R U(0.7, 1.3)``) and **coupling gain** ``g`` uniform on [0.9, 1.0], as in v2.

``spread`` scales every distribution about its centre: the lognormal's ``sigma``, and
each uniform's half-width. ``spread=0`` makes every surgeon of a level the same (the
population ceiling then equals the oracle); ``spread=1`` is the simulator's default.
"""

from numbers import Real

import numpy as np
from sklearn.utils import check_random_state
from sklearn.utils._param_validation import Interval, StrOptions, validate_params

from ._mechanisms import CameraMechanism

#: Sigma of the log-sensitivity per expertise level (an assumption; module docstring).
SENSITIVITY_SIGMA = {"expert": 0.35, "novice": 0.45}
#: Share of the log-sensitivity's variance common to a surgeon's mechanisms (assumption).
SENSITIVITY_SHARED = 0.5
#: Reaction delay R (s) and coupling gain g: uniform ranges (simulator v2's).
REACTION_S = (0.3, 0.7)
COUPLING_GAIN = (0.9, 1.0)


def _narrowed(rng, low, high, spread):
    """A draw of U(low, high) narrowed about its centre by ``spread``."""
    centre = 0.5 * (low + high)
    return centre + spread * (rng.uniform(low, high) - centre)


@validate_params(
    {
        "rng": ["random_state"],
        "expertise": [StrOptions({"expert", "novice"})],
        "mechanisms": [list, tuple],
        "spread": [Interval(Real, 0.0, None, closed="left")],
    },
    prefer_skip_nested_validation=True,
)
def draw_surgeon_traits(rng, expertise, mechanisms, spread=1.0):
    """Draw one simulator-v3 surgeon's traits from the level's population distributions.

    The distributions and their sources (or the assumptions they stand for) are in
    the module docstring of ``skcam.datasets._traits``.

    Parameters
    ----------
    rng : int, RandomState instance or None
        The generator the traits are drawn from (an int seeds a new one).
    expertise : {"expert", "novice"}
        The surgeon's level.
    mechanisms : list of CameraMechanism
        The scenario's mechanisms (decision and preparatory), e.g.
        :func:`~skcam.datasets.default_scenario`. A mechanism without
        :meth:`~skcam.datasets.CameraMechanism.parameter_ranges` draws its parameters
        with its own ``surgeon_parameters``, which ``spread`` cannot narrow.
    spread : float >= 0, default=1.0
        Scale of the between-surgeon spread (0: every surgeon at the centre).

    Returns
    -------
    traits : dict
        ``expertise``; ``reaction_s`` (R); ``coupling_gain`` (g); ``sensitivity``
        (mechanism name to ``s_m``, decision mechanisms); ``parameters`` (mechanism
        name to its parameter dict, every mechanism); ``press_lag_s`` (0 without a
        pedal freeze); ``spread``.

    Examples
    --------
    >>> from skcam.datasets import default_scenario, draw_surgeon_traits
    >>> traits = draw_surgeon_traits(0, "expert", default_scenario())
    >>> sorted(traits["sensitivity"])
    ['edge', 'recentre', 'reframe', 'unprompted']
    >>> 0.3 <= traits["reaction_s"] <= 0.7
    True
    >>> flat = draw_surgeon_traits(1, "novice", default_scenario(), spread=0.0)
    >>> set(flat["sensitivity"].values()), flat["reaction_s"], flat["parameters"]["reframe"]
    ({1.0}, 0.5, {'time_constant': 2.5})
    """
    rng = check_random_state(rng)
    for m in mechanisms:
        if not isinstance(m, CameraMechanism):
            raise ValueError(f"mechanisms must be CameraMechanism objects; got "
                             f"{type(m).__name__}.")
    spread = float(spread)
    traits = {
        "expertise": expertise,
        "reaction_s": _narrowed(rng, *REACTION_S, spread),
        "coupling_gain": _narrowed(rng, *COUPLING_GAIN, spread),
    }
    parameters = {}
    for m in mechanisms:
        ranges = m.parameter_ranges(expertise)
        if ranges:
            parameters[m.name] = {name: _narrowed(rng, lo, hi, spread)
                                  for name, (lo, hi) in ranges.items()}
        else:
            parameters[m.name] = dict(m.surgeon_parameters(rng, expertise))
    decision = [m.name for m in mechanisms if m.kind == "decision"]
    sigma = SENSITIVITY_SIGMA[expertise] * spread
    z = (np.sqrt(SENSITIVITY_SHARED) * rng.standard_normal()
         + np.sqrt(1.0 - SENSITIVITY_SHARED) * rng.standard_normal(len(decision)))
    sensitivity = np.exp(sigma * z - 0.5 * sigma**2)
    traits["sensitivity"] = dict(zip(decision, sensitivity.tolist(), strict=True))
    traits["parameters"] = parameters
    traits["press_lag_s"] = parameters.get("pedal_freeze", {}).get("press_lag_s", 0.0)
    traits["spread"] = spread
    return traits
