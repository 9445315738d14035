"""The research workflow: the paper's study as a registry of experiments, its statistics,
the protocol comparison and the leak study.

Needs the ``study`` extra (pandas, statsmodels, matplotlib, tqdm):
``pip install 'skcam[study]'``.
"""

from ._calibration import Throughput, calibrate, forward_flops
from ._experiments import online_split
from ._presets import PAPER_ARCHITECTURES, PAPER_GRID, PRESETS, StudyConfig
from ._protocol import whole_recording_windows
from ._registry import EXPERIMENTS, Experiment, register
from ._report import write_report
from ._runner import COLUMNS, dry_run, format_plan, plan_seconds, run_study, study_cells
from ._stats import anova_posthoc, format_anova_table

__all__ = [
    "COLUMNS",
    "EXPERIMENTS",
    "PAPER_ARCHITECTURES",
    "PAPER_GRID",
    "PRESETS",
    "Experiment",
    "StudyConfig",
    "Throughput",
    "anova_posthoc",
    "calibrate",
    "dry_run",
    "format_anova_table",
    "format_plan",
    "forward_flops",
    "online_split",
    "plan_seconds",
    "register",
    "run_study",
    "study_cells",
    "whole_recording_windows",
    "write_report",
]
