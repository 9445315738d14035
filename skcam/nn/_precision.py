"""Devices and mixed precision for the LSTM estimators: ``device="auto"``, autocast, scaling.

Which precisions a device computes natively is decided here, once, for every LSTM
estimator, the batched member training, the study and its dry run: oneDNN's CPU LSTM
has a bfloat16 kernel only where the CPU has native bfloat16 (AVX-512 or AMX
bfloat16, AVX2-VNNI-2), none for float16, and no emulation; without it a bfloat16
autocast LSTM dies inside oneDNN ("could not create a primitive descriptor"), and
with oneDNN switched off it silently computes in float32.
"""

import warnings

import torch
from skorch.dataset import unpack_data

__all__ = ["PRECISIONS", "PRECISION_OPTIONS", "AutocastMixin", "autocast",
           "native_precisions", "resolve_device", "resolve_precision"]

#: ``precision`` names and the autocast dtype of each (None: plain float32).
PRECISIONS = {"float32": None, "bfloat16": torch.bfloat16, "float16": torch.float16}

#: What a ``precision`` parameter accepts: a name of :data:`PRECISIONS` or ``"auto"``.
PRECISION_OPTIONS = (*PRECISIONS, "auto")


def _cpu_has_native_bfloat16():
    """Whether oneDNN has bfloat16 kernels on this CPU (honours ``ONEDNN_MAX_CPU_ISA``).

    The same check torch's own tests and inductor use (oneDNN's ``mayiuse`` of an
    ISA with bfloat16 support, capped by ``ONEDNN_MAX_CPU_ISA``).
    """
    if not torch.backends.mkldnn.is_available():
        return False
    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):  # a build without the op: no oneDNN bfloat16
        return False


def _cuda_has_native_bfloat16(device):
    """Whether the CUDA ``device`` computes bfloat16 natively (compute capability >= 8)."""
    with torch.cuda.device(torch.device(device)):
        return bool(torch.cuda.is_bf16_supported(including_emulation=False))


def native_precisions(device):
    """The precisions that ``device`` trains and predicts the LSTMs in natively.

    Parameters
    ----------
    device : str or torch.device
        ``"auto"`` or a torch device.

    Returns
    -------
    precisions : tuple of str
        ``"float32"`` always; ``"bfloat16"`` on a CPU whose oneDNN reports native
        bfloat16 and on a CUDA device of compute capability 8 or more;
        ``"float16"`` on CUDA (cuDNN's LSTM; oneDNN's CPU LSTM has no float16
        kernel).

    Examples
    --------
    >>> from skcam.nn import native_precisions
    >>> native_precisions("cpu")[0]
    'float32'
    >>> "float16" in native_precisions("cpu")
    False
    """
    kind = torch.device(resolve_device(device)).type
    if kind == "cuda":
        return (("float32", "bfloat16", "float16") if _cuda_has_native_bfloat16(
            resolve_device(device)) else ("float32", "float16"))
    if kind == "cpu" and _cpu_has_native_bfloat16():
        return ("float32", "bfloat16")
    return ("float32",)


def _unsupported(precision, device):
    """The message for ``precision`` on a ``device`` without it: why, and what instead."""
    kind = torch.device(device).type
    if kind == "cpu" and precision == "float16":
        reason = (f"precision='float16' needs a CUDA device (oneDNN's CPU LSTM has no "
                  f"float16 kernel); got device {device!r}")
    elif kind == "cpu":
        reason = (f"precision={precision!r} is not supported on device {device!r}: this CPU "
                  f"lacks native bfloat16 (torch reports CPU capability "
                  f"{torch.backends.cpu.get_cpu_capability()} and no oneDNN bfloat16 "
                  "support), and oneDNN's LSTM has no emulated bfloat16 kernel")
    elif kind == "cuda":
        reason = (f"precision={precision!r} is not supported on device {device!r}: "
                  f"{torch.cuda.get_device_name(torch.device(device))} has no native bfloat16")
    else:
        reason = (f"precision={precision!r} is not supported on device {device!r}: mixed "
                  "precision runs on CPU and CUDA devices only")
    supported = ", ".join(repr(p) for p in native_precisions(device))
    return f"{reason}. Supported there: {supported}; precision='auto' picks the best of them."


def resolve_precision(precision, device, *, for_inference=False):
    """The precision a ``precision`` parameter means on ``device``, or a clear error.

    Parameters
    ----------
    precision : {"float32", "bfloat16", "float16", "auto"}
        The estimator's parameter. ``"auto"`` is bfloat16 where the device is a
        CUDA GPU with native bfloat16, else float32: on a CPU even native
        bfloat16 measured 0.8-1.3x float32's speed for these networks (see
        :ref:`gpu`), not worth results that differ from float32's.
    device : str
        A resolved torch device.
    for_inference : bool, default=False
        Restoring a fitted network for prediction: a precision the device lacks
        falls back to float32 with a warning (the weights are float32 either way;
        the probabilities then differ from the training machine's by bfloat16's
        rounding, ~1e-3) instead of refusing the model.

    Returns
    -------
    precision : {"float32", "bfloat16", "float16"}
        Natively supported on ``device``.

    Raises
    ------
    ValueError
        When ``device`` has no native kernels for ``precision`` (and not
        ``for_inference``), naming why and the alternatives.

    Examples
    --------
    >>> from skcam.nn import resolve_precision
    >>> resolve_precision("float32", "cpu")
    'float32'
    >>> resolve_precision("auto", "cpu")
    'float32'
    """
    if precision == "auto":
        return ("bfloat16" if torch.device(device).type == "cuda"
                and "bfloat16" in native_precisions(device) else "float32")
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {list(PRECISION_OPTIONS)}; got "
                         f"{precision!r}.")
    if precision in native_precisions(device):
        return precision
    message = _unsupported(precision, device)
    if not for_inference:
        raise ValueError(message)
    warnings.warn(f"{message} Predicting in float32 instead.", UserWarning, stacklevel=3)
    return "float32"


def resolve_device(device):
    """The torch device a ``device`` parameter names: ``"auto"`` is CUDA when available.

    Parameters
    ----------
    device : str or torch.device
        ``"auto"``, or any torch device (``"cpu"``, ``"cuda"``, ``"cuda:1"``...).

    Returns
    -------
    device : str
        ``"cuda"`` or ``"cpu"`` for ``"auto"``, else ``device`` as a string.

    Raises
    ------
    ValueError
        For a string that is no torch device, and for a CUDA device where CUDA is not
        available (a CPU-only build of torch, or no visible device).

    Examples
    --------
    >>> from skcam.nn import resolve_device
    >>> resolve_device("cpu")
    'cpu'
    >>> resolve_device("auto") in ("cpu", "cuda")
    True
    """
    if str(device) == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    try:
        parsed = torch.device(device)
    except (RuntimeError, TypeError, ValueError) as exc:
        raise ValueError(f"device={device!r} is not a torch device ('cpu', 'cuda', "
                         f"'cuda:1', ... or 'auto'): {exc}") from None
    if parsed.type == "cuda":
        # torch.cuda's own calls fail with a TypeError deep inside on a CPU-only build
        if not torch.cuda.is_available():
            build = ("this torch build has no CUDA" if torch.version.cuda is None
                     else "no CUDA device is visible")
            raise ValueError(f"device={device!r}: CUDA is not available ({build}; torch "
                             f"{torch.__version__}). Pass device='cpu', or 'auto' to use "
                             "CUDA where there is one.")
    return str(device)


def autocast(device, precision):
    """``torch.autocast`` for ``precision`` on ``device`` (disabled for ``"float32"``).

    Parameters
    ----------
    device : str
        A resolved torch device.
    precision : {"float32", "bfloat16", "float16"}
        Compute precision of the matrix products.

    Returns
    -------
    context : torch.autocast
        The autocast context manager.

    Examples
    --------
    >>> with autocast("cpu", "bfloat16"):
    ...     (torch.ones(2, 2) @ torch.ones(2, 2)).dtype
    torch.bfloat16
    """
    dtype = PRECISIONS[precision]
    return torch.autocast(
        torch.device(device).type, dtype=dtype or torch.float32, enabled=dtype is not None
    )


class AutocastMixin:
    """Mixin for a skorch net: autocast forward passes, float16 loss scaling.

    Every forward pass (training, validation, prediction) runs under
    ``torch.autocast`` with ``precision``'s dtype; the logits are returned in
    float32. With ``"float16"`` a :class:`torch.amp.GradScaler` scales the loss
    so that small gradients do not flush to zero (bfloat16 has float32's range
    and needs none).
    """

    def __init__(self, *args, precision="bfloat16", **kwargs):
        super().__init__(*args, **kwargs)
        self.precision = precision

    def initialize(self):
        super().initialize()
        self.scaler_ = torch.amp.GradScaler(
            torch.device(self.device).type, enabled=self.precision == "float16"
        )
        return self

    def infer(self, x, **fit_params):
        with autocast(self.device, self.precision):
            return super().infer(x, **fit_params).float()

    def train_step_single(self, batch, **fit_params):
        self._set_training(True)
        Xi, yi = unpack_data(batch)
        y_pred = self.infer(Xi, **fit_params)
        loss = self.get_loss(y_pred, yi, X=Xi, training=True)
        self.scaler_.scale(loss).backward()
        if self.scaler_.is_enabled():
            # true gradients for the on_grad_computed callbacks (gradient clipping);
            # scaler.step then skips its own unscaling
            for name in self._optimizers:
                self.scaler_.unscale_(getattr(self, name + "_"))
        return {"loss": loss, "y_pred": y_pred}

    def _step_optimizer(self, step_fn):
        step_fn()  # gradients, scaled
        for name in self._optimizers:
            self.scaler_.step(getattr(self, name + "_"))  # unscales; skips inf/nan steps
        self.scaler_.update()
