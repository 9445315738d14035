"""Online prediction: a fitted pipeline run sample by sample, alarms, calibration, runtimes.

:class:`StreamingPredictor` keeps the history a fitted skcam pipeline needs and emits
a probability every ``hop`` samples, equal to the pipeline's offline prediction on the
same history; :class:`BaseRateCalibrator` makes that probability mean "a movement
begins within the horizon" at the stream's base rate; :class:`AlarmPolicy` turns it
into alarms at a fitted false-alarm rate. :func:`compile_classifier` runs the networks
without skorch's per-call overhead (torch, ONNX Runtime, int8);
:func:`make_event_scorer` scores a pipeline at the event level, for grouped CV, and
:class:`EventScorer` is that score as a scikit-learn scorer (``GridSearchCV``,
``cross_validate``).
"""

from ._affine import AffinePreprocessing
from ._calibration import BaseRateCalibrator, trace_targets
from ._compile import BACKENDS, compile_classifier, networks_of
from ._onnx import export_members_onnx, export_step_onnx, onnx_available
from ._policy import AlarmPolicy
from ._runtimes import CompiledClassifier
from ._scoring import EventScorer, make_event_scorer, recording_traces
from ._streaming import StreamingPredictor

__all__ = ["BACKENDS", "AffinePreprocessing", "AlarmPolicy", "BaseRateCalibrator",
           "CompiledClassifier", "EventScorer", "StreamingPredictor", "compile_classifier",
           "export_members_onnx", "export_step_onnx", "make_event_scorer", "networks_of",
           "onnx_available", "recording_traces", "trace_targets"]
