"""Devices and mixed precision for the LSTM estimators: ``device="auto"``, autocast, scaling."""

import torch
from skorch.dataset import unpack_data

__all__ = ["PRECISIONS", "AutocastMixin", "autocast", "resolve_device"]

#: ``precision`` names and the autocast dtype of each (None: plain float32).
PRECISIONS = {"float32": None, "bfloat16": torch.bfloat16, "float16": torch.float16}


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
