"""Simulator v3's population calibration: base rates per mechanism per (level, task).

Placeholder until ``benchmarks/calibrate_population.py --write-module`` writes it.
"""

#: The normalised scenario weights the base rates were calibrated for (the default).
SCENARIO_WEIGHTS = {"recentre": 0.35, "edge": 0.2, "reframe": 0.4, "unprompted": 0.05}
BASE_RATES = {
    (level, task): {"recentre": 0.05, "edge": 0.05, "reframe": 0.05, "unprompted": 0.005}
    for level in ("expert", "novice")
    for task in ("uterine_horn_dissection", "simulated_cuff_closure")
}
MEAN_DRIVE = {
    key: {"recentre": 1.0, "edge": 0.1, "reframe": 0.05, "unprompted": 1.0}
    for key in BASE_RATES
}
