"""Shared helpers: input validation for sequence arrays and layout conversion."""

from ._validation import check_layout, from_aeon, to_aeon, validate_sequences

__all__ = ["check_layout", "from_aeon", "to_aeon", "validate_sequences"]
