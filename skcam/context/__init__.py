"""Causal context of a recording: its past beyond the window, the same offline and live.

:class:`RecordingContext` computes, at every sample, leaky integrals of where the work
has been in the view, how near the tools came to its edge, their pace and pauses, and
the time since the camera last moved, from the kinematics and camera pose alone.
:class:`~skcam.labelling.HorizonLabeller` appends them to its windows (``context=``),
:class:`~skcam.preprocessing.ContextUnion` hands them to a model and
:class:`~skcam.online.StreamingPredictor` computes them live.
"""

from ._context import CAMERA_CHANNELS, QUANTITIES, ContextStream, RecordingContext

__all__ = ["CAMERA_CHANNELS", "QUANTITIES", "ContextStream", "RecordingContext"]
