"""skcam: predict when the endoscopic camera of a surgical robot will move.

The data flow, one subpackage per step::

    datasets (Recording, simulate_recordings)      data in
    labelling (HorizonLabeller)                    task definition -> X, y, groups
    preprocessing (KinematicFilter, Windower, ZScore)   sklearn transformers
    nn (LSTMClassifier), ensemble (BalancedEnsembleClassifier)   estimators
    metrics (TPR / TNR scorers, confusion table, event-level scores)
    online (StreamingPredictor)                    deployment

``make_camera_pipeline(model)`` builds any named model, from raw histories to
probabilities, in one call.
"""

from ._factory import (
    camera_model_grid,
    camera_model_names,
    make_camera_pipeline,
    register_camera_model,
)
from .datasets import Recording, simulate_recordings
from .ensemble import BalancedEnsembleClassifier
from .labelling import HorizonLabeller, detect_camera_movements
from .metrics import (
    PAPER_SCORING,
    confusion_table,
    format_confusion_table,
    true_negative_rate,
    true_positive_rate,
)
from .nn import LSTMClassifier
from .online import StreamingPredictor
from .preprocessing import KinematicFilter, Windower, ZScore

__version__ = "0.1.0.dev0"

__all__ = [
    "PAPER_SCORING",
    "BalancedEnsembleClassifier",
    "HorizonLabeller",
    "KinematicFilter",
    "LSTMClassifier",
    "Recording",
    "StreamingPredictor",
    "Windower",
    "ZScore",
    "camera_model_grid",
    "camera_model_names",
    "confusion_table",
    "detect_camera_movements",
    "format_confusion_table",
    "make_camera_pipeline",
    "register_camera_model",
    "simulate_recordings",
    "true_negative_rate",
    "true_positive_rate",
]
