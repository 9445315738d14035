"""The paper's LSTM network, its scikit-learn classifier, and the streaming-native net."""

from ._classifier import PAPER_PARAMS, LSTMClassifier
from ._module import LSTMNetwork, batchnorm_slots
from ._streaming import (
    RecurrentStream,
    StreamingLSTMClassifier,
    StreamingLSTMNetwork,
    make_step_sequences,
)

__all__ = ["PAPER_PARAMS", "LSTMClassifier", "LSTMNetwork", "RecurrentStream",
           "StreamingLSTMClassifier", "StreamingLSTMNetwork", "batchnorm_slots",
           "make_step_sequences"]
