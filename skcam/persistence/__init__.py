"""Saving fitted models without pickle: loading a model file cannot run code.

:func:`save_model` writes the model with :mod:`skops.io` (a JSON schema plus ``.npy``
arrays; types audited against an allowlist, :data:`TRUSTED_CLASSES` beyond skops'
defaults) inside a zip with a manifest (format version, library versions, SHA-256
digests) and an optional HMAC signature. Networks are stored through their plain-data
``get_fitted_state()``. :func:`load_model` checks member counts, sizes, compression
ratios, JSON size, depth and keys, array headers and the signature within
:data:`LIMITS` before anything is parsed or allocated, then rebuilds the model and
checks that it is the model the manifest describes and that its state is complete and
typed (each estimator's declared fitted attributes; HistGradientBoosting trees walkable).

skops is an optional dependency (``pip install skcam[persist]``).
"""

from ._format import (
    FORMAT_NAME,
    FORMAT_VERSION,
    LIMITS,
    MIN_KEY_BYTES,
    TRUSTED_CLASSES,
    load_model,
    model_info,
    save_model,
)

__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "LIMITS", "MIN_KEY_BYTES", "TRUSTED_CLASSES",
           "load_model", "model_info", "save_model"]
