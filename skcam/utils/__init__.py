"""Shared helpers: input validation for sequence arrays, the sampling rate they carry."""

from ._validation import (
    SampledArray,
    check_finite_in_dtype,
    check_sampling_rate,
    validate_sequences,
)

__all__ = ["SampledArray", "check_finite_in_dtype", "check_sampling_rate",
           "validate_sequences"]
