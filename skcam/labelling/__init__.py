"""The task definition: camera-movement detection, the horizon labeller, its difficulty."""

from ._difficulty import CUES, DifficultyCard, bayes_ceiling, difficulty_card, oracle_scores
from ._labeller import HorizonLabeller, movements_of
from ._movements import detect_camera_movements
from ._statistics import PUBLISHED_FIGURES, describe_recordings

__all__ = ["CUES", "PUBLISHED_FIGURES", "DifficultyCard", "HorizonLabeller", "bayes_ceiling",
           "describe_recordings", "detect_camera_movements", "difficulty_card",
           "movements_of", "oracle_scores"]
