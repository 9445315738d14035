"""Order of the gallery: sections and, within them, examples from simple to advanced."""

import os

SECTIONS = ["getting_started", "paper", "protocol"]

EXAMPLES = [
    "plot_quickstart.py",
    "plot_simulator.py",
    "plot_grid_search_durations.py",
    "plot_ensemble_size.py",
    "plot_horizons.py",
    "plot_feature_ablation.py",
    "plot_leakage.py",
    "plot_baselines.py",
    "plot_model_comparison.py",
    "plot_event_search.py",
    "plot_online_trace.py",
]


class ExampleOrder:
    """sphinx-gallery ``within_subsection_order``: the order of :data:`EXAMPLES`."""

    def __init__(self, src_dir):
        self.src_dir = src_dir

    def __call__(self, filename):
        name = os.path.basename(filename)
        return (EXAMPLES.index(name) if name in EXAMPLES else len(EXAMPLES), name)

    def __repr__(self):  # stable, so Sphinx's environment cache is not invalidated
        return f"<{type(self).__name__}>"
