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

Live: :func:`run_stream` runs a source (:class:`UdpSource`: the dVRK console's socket
streamer; :class:`TableSource`: CSV lines on stdin, a growing CSV or Parquet file)
through a :class:`TickAligner` onto the model's clock and the predictor, and sends each
tick (:func:`tick_message`) to sinks (:class:`UdpSink`, :class:`JsonLinesSink`,
:class:`AlarmPrinter`); :class:`CameraMotion` says causally whether the camera moves.
"""

from ._affine import AffinePreprocessing
from ._align import TickAligner
from ._calibration import BaseRateCalibrator, trace_targets
from ._compile import BACKENDS, compile_classifier, networks_of
from ._dvrk import (
    DatagramError,
    decode_streamer_datagram,
    encode_streamer_datagram,
    replay_streamer,
)
from ._live import run_stream
from ._motion import CameraMotion
from ._onnx import export_members_onnx, export_step_onnx, onnx_available
from ._policy import AlarmPolicy
from ._runtimes import CompiledClassifier
from ._scoring import EventScorer, make_event_scorer, recording_traces
from ._sinks import AlarmPrinter, JsonLinesSink, UdpSink, tick_message
from ._sources import TableSource, UdpSource, parse_address
from ._streaming import StreamingPredictor

__all__ = ["BACKENDS", "AffinePreprocessing", "AlarmPolicy", "AlarmPrinter",
           "BaseRateCalibrator", "CameraMotion", "CompiledClassifier", "DatagramError",
           "EventScorer", "JsonLinesSink", "StreamingPredictor", "TableSource", "TickAligner",
           "UdpSink", "UdpSource", "compile_classifier", "decode_streamer_datagram",
           "encode_streamer_datagram", "export_members_onnx", "export_step_onnx",
           "make_event_scorer", "networks_of", "onnx_available", "parse_address",
           "recording_traces", "replay_streamer", "run_stream", "tick_message",
           "trace_targets"]
