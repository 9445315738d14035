"""The paper's LSTM network: the torch module and its scikit-learn classifier."""

from ._batched import fit_batched
from ._classifier import PAPER_PARAMS, LSTMClassifier
from ._module import LSTMNetwork, batchnorm_slots
from ._stacked import StackedLSTMNetwork

__all__ = [
    "PAPER_PARAMS",
    "LSTMClassifier",
    "LSTMNetwork",
    "StackedLSTMNetwork",
    "batchnorm_slots",
    "fit_batched",
]
