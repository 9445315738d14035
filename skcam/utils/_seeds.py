"""The range of the seeds skcam draws for members, folds and torch."""

import numpy as np

__all__ = ["MAX_SEED"]

#: Exclusive upper bound of every seed skcam draws from a ``random_state`` (a 32-bit
#: signed int: what numpy's legacy RandomState and torch.manual_seed both accept).
MAX_SEED = int(np.iinfo(np.int32).max)
