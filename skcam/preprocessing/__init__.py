"""scikit-learn transformers for windows of instrument kinematics.

The pipeline order is ``KinematicFilter -> Windower -> ZScore -> classifier``: the
filter runs on the full history of each window, the windower then crops it to the
last ``duration`` seconds (dropping the filter's start-up transient), and the
z-score standardises each channel.

All three take ``(n_windows, n_timesteps, n_channels)`` arrays and return 3-D arrays;
a 2-D ``X`` is read as one channel (see :func:`skcam.utils.validate_sequences`).
:class:`CameraGeometry` adds where the working instruments are in the view: per time
step for sequence models, or as window summaries for classical ones;
:class:`DwellFeatures` how long the work has stayed off-centre or near the edge;
:class:`ContextUnion` joins the recording's causal context (:mod:`skcam.context`) to them.
"""

from ._context_union import ContextUnion, pipeline_context
from ._dwell import DwellFeatures
from ._geometry import SUMMARIES, CameraGeometry
from ._kinematic_filter import FEATURES, KinematicFilter
from ._windower import Windower
from ._zscore import ZScore

__all__ = ["FEATURES", "SUMMARIES", "CameraGeometry", "ContextUnion", "DwellFeatures",
           "KinematicFilter", "Windower", "ZScore", "pipeline_context"]
