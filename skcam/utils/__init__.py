"""Shared helpers: input validation for sequence arrays."""

from ._validation import check_finite_in_dtype, validate_sequences

__all__ = ["check_finite_in_dtype", "validate_sequences"]
