"""Shared helpers: input validation for sequence arrays, the sampling rate they carry, and
layout conversion."""

from ._validation import (
    SampledArray,
    check_finite_in_dtype,
    check_layout,
    check_sampling_rate,
    from_aeon,
    to_aeon,
    validate_sequences,
)

__all__ = ["SampledArray", "check_finite_in_dtype", "check_layout", "check_sampling_rate",
           "from_aeon", "to_aeon", "validate_sequences"]
