"""The paper's LSTM network, its scikit-learn classifier, batched member training, and the
streaming-native net."""

from ._classifier import PAPER_PARAMS, LSTMClassifier, fit_batched
from ._module import LSTMNetwork, batchnorm_slots
from ._precision import PRECISION_OPTIONS, native_precisions, resolve_device, resolve_precision
from ._stacked import StackedLSTMNetwork
from ._streaming import (
    RecurrentStream,
    StreamingLSTMClassifier,
    StreamingLSTMNetwork,
    make_step_sequences,
)

__all__ = [
    "PAPER_PARAMS",
    "PRECISION_OPTIONS",
    "LSTMClassifier",
    "LSTMNetwork",
    "RecurrentStream",
    "StackedLSTMNetwork",
    "StreamingLSTMClassifier",
    "StreamingLSTMNetwork",
    "batchnorm_slots",
    "fit_batched",
    "make_step_sequences",
    "native_precisions",
    "resolve_device",
    "resolve_precision",
]
