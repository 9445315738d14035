"""The study's built-in experiments, one module each, and their registration.

:data:`BUILT_IN` registers them (:func:`~skcam.study.register`) in its order, which is
the order of ``EXPERIMENTS``, of the report's sections and of the dry run's lines. Shared
code is in :mod:`._common` (pipelines, splits, scores, the LSTM experiments' base class)
and :mod:`._cost` (the dry run's cost model of LSTM training).
"""

from .._registry import register
from ._common import lstm_params, pipeline
from ._cost import N_CHANNELS, forward_flops
from .ablation import Ablation
from .baselines import Baselines
from .horizon import Horizon
from .leak import Leak
from .lstm_core import LSTMCore
from .models import Models
from .online import Online, online_split
from .protocol import Protocol
from .search import Search
from .undersampling import Undersampling

#: The built-in experiments in registration (report) order.
BUILT_IN = (LSTMCore(), Search(), Horizon(), Ablation(), Undersampling(), Baselines(),
            Models(), Protocol(), Leak(), Online())
for _experiment in BUILT_IN:
    register(_experiment)

__all__ = ["BUILT_IN", "N_CHANNELS", "forward_flops", "lstm_params", "online_split",
           "pipeline"]
