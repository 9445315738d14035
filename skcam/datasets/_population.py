"""Simulator v3's population calibration: base rates per mechanism per (level, task).

Written by ``benchmarks/calibrate_population.py`` (its docstring says how); do not edit by
hand. Its measured counts are in ``benchmarks/results/calibrate_population.csv``.
"""

# Command: python benchmarks/calibrate_population.py --write-module
# Date: 2026-12-22
# Population: 400 surgeons per level, both tasks each, 8 passes.

#: The normalised scenario weights the base rates were calibrated for (the default).
SCENARIO_WEIGHTS = {'recentre': 0.35, 'edge': 0.2, 'reframe': 0.4, 'unprompted': 0.05}
#: Base rate b_m (per second per unit drive and unit sensitivity) per (level, task).
BASE_RATES = {
    ('expert', 'uterine_horn_dissection'): {'recentre': 0.568075445912784, 'edge': 0.8936384854398448, 'reframe': 0.5219630976436259, 'unprompted': 0.0032807875977425055},
    ('expert', 'simulated_cuff_closure'): {'recentre': 2.2166772240394295, 'edge': 3.501753636411278, 'reframe': 0.5789947002947332, 'unprompted': 0.005739993212698432},
    ('novice', 'uterine_horn_dissection'): {'recentre': 0.6840406146813013, 'edge': 0.28719306257054517, 'reframe': 0.12213342711630738, 'unprompted': 0.0008567887729613497},
    ('novice', 'simulated_cuff_closure'): {'recentre': 8.507676624652918, 'edge': 1.7451781607651005, 'reframe': 0.20238838335694764, 'unprompted': 0.0021439802245604785},
}
#: Population mean drive per unit sensitivity over decision-eligible time, per
#: (level, task): the rate per unit base rate at which the share coupling < 1 removes
#: from a kinematic mechanism fires as unprompted re-views.
MEAN_DRIVE = {
    ('expert', 'uterine_horn_dissection'): {'recentre': 0.04128972820222238, 'edge': 0.015270786459493056, 'reframe': 0.050584354805208925, 'unprompted': 1.0},
    ('expert', 'simulated_cuff_closure'): {'recentre': 0.018531837516802426, 'edge': 0.006809396851412989, 'reframe': 0.07981262972971356, 'unprompted': 1.0},
    ('novice', 'uterine_horn_dissection'): {'recentre': 0.008710371199848943, 'edge': 0.011865055556119176, 'reframe': 0.05725094904152883, 'unprompted': 1.0},
    ('novice', 'simulated_cuff_closure'): {'recentre': 0.0017511250020462194, 'edge': 0.00487831499784984, 'reframe': 0.08654533371412393, 'unprompted': 1.0},
}
