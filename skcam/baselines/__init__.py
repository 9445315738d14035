"""Classical baselines: window summary features, the reactive tracking rule and MiniRocket."""

from ._features import STATISTICS, WindowFeatures
from ._rocket import MiniRocketClassifier, MiniRocketTransformer
from ._tracking import TrackingRule

__all__ = ["STATISTICS", "MiniRocketClassifier", "MiniRocketTransformer", "TrackingRule",
           "WindowFeatures"]
