"""Shared helpers: validation of sequence arrays, their layout and the sampling rate they carry,
optional dependencies, seeds and torch threads, the declarations of fitted state, and the
records every JSON writer shares (plain JSON data, library versions)."""

from ._fitted import (
    FEATURE_NAMES_IN,
    SEQUENCE_INPUT,
    Fitted,
    check_fitted_state,
    fitted_declaration,
)
from ._json import json_plain
from ._optional import import_optional
from ._runs import true_runs
from ._seeds import MAX_SEED
from ._torch import torch_threads
from ._validation import (
    SampledArray,
    check_finite_in_dtype,
    check_layout,
    check_sampling_rate,
    check_window_length,
    from_aeon,
    to_aeon,
    validate_sequences,
)
from ._versions import library_versions

__all__ = [
    "FEATURE_NAMES_IN",
    "SEQUENCE_INPUT",
    "Fitted",
    "check_fitted_state",
    "fitted_declaration",
    "MAX_SEED",
    "SampledArray",
    "check_finite_in_dtype",
    "check_layout",
    "check_window_length",
    "check_sampling_rate",
    "from_aeon",
    "import_optional",
    "json_plain",
    "library_versions",
    "to_aeon",
    "torch_threads",
    "true_runs",
    "validate_sequences",
]
