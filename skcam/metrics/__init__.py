"""Scores: the paper's window scores (TPR, TNR, confusion tables) and event-level scores.

Class 1 is "Before Camera Movement" (a camera movement begins ``horizon`` seconds
after the window's end), class 0 is "Not Before Camera Movement".
"""

from ._ceiling import (
    ceiling_alarms,
    ceiling_trace,
    event_ceiling,
    hull_recall,
    population_survival,
    upper_hull,
)
from ._events import (
    check_traces,
    default_thresholds,
    detect_alarms,
    event_curve,
    event_scores,
    movement_mask,
    onset_targets,
    oracle_trace,
    plot_event_curve,
    plot_probability_trace,
    pool_event_scores,
    random_alarm_recall,
    rate_matched_alarm_recall,
    recall_at,
    recording_trace,
    trace_event_scores,
)
from ._scores import (
    CLASS_NAMES,
    PAPER_SCORING,
    aggregate_confusion_tables,
    confusion_table,
    format_confusion_table,
    tnr_scorer,
    tpr_scorer,
    true_negative_rate,
    true_positive_rate,
)

__all__ = [
    "CLASS_NAMES",
    "PAPER_SCORING",
    "aggregate_confusion_tables",
    "ceiling_alarms",
    "ceiling_trace",
    "check_traces",
    "confusion_table",
    "default_thresholds",
    "detect_alarms",
    "event_ceiling",
    "event_curve",
    "event_scores",
    "format_confusion_table",
    "hull_recall",
    "movement_mask",
    "onset_targets",
    "oracle_trace",
    "plot_event_curve",
    "plot_probability_trace",
    "pool_event_scores",
    "population_survival",
    "random_alarm_recall",
    "rate_matched_alarm_recall",
    "recall_at",
    "recording_trace",
    "tnr_scorer",
    "tpr_scorer",
    "upper_hull",
    "trace_event_scores",
    "true_negative_rate",
    "true_positive_rate",
]
