"""ONNX export of fitted networks (torch's dynamo exporter) and their ONNX Runtime sessions."""

import contextlib
import logging
import os
import tempfile
import warnings

import numpy as np
import torch

__all__ = ["export_members_onnx", "export_step_onnx", "onnx_available"]


def onnx_available():
    """Whether the ``onnx`` extra (onnx, onnxruntime, onnxscript) is installed.

    Returns
    -------
    available : bool

    Examples
    --------
    >>> from skcam.online import onnx_available
    >>> isinstance(onnx_available(), bool)
    True
    """
    try:
        import onnx  # noqa: F401
        import onnxruntime  # noqa: F401
        import onnxscript  # noqa: F401
    except ImportError:
        return False
    return True


class _DropMessage(logging.Filter):
    """Drop the log records whose message starts with ``prefix``."""

    def __init__(self, prefix):
        super().__init__()
        self.prefix = prefix

    def filter(self, record):
        return not str(record.msg).startswith(self.prefix)


@contextlib.contextmanager
def _quiet_export():
    """Hide the notices torch.export raises about code skcam does not own, and only those.

    * ``FutureWarning: _check_is_size will be removed``: torch's own deprecation,
      raised from its tracing of ``nn.LSTM``;
    * ``UserWarning: The tensor attributes ..._flat_weights... were assigned during
      export``: ``nn.LSTM`` re-assigns its flat weight list, harmlessly;
    * ``FutureWarning: isinstance(treespec, LeafSpec) is deprecated``: torch internal;
    * ``UserWarning: # The axis name: n_streams will not be used``: a step's sample and
      state share one batch axis, on purpose;
    * the exporter's log line "torchvision is not installed. Skipping ..." (skcam has
      no vision operators).
    """
    registry = logging.getLogger("torch.onnx._internal.exporter._registration")
    no_vision = _DropMessage("torchvision is not installed")
    registry.addFilter(no_vision)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="_check_is_size", category=FutureWarning)
            warnings.filterwarnings("ignore", message=r"The tensor attributes .*_flat_weights",
                                    category=UserWarning)
            warnings.filterwarnings("ignore", message=r".*LeafSpec", category=FutureWarning)
            # one batch axis shared by a step's sample and state: named once, as intended
            warnings.filterwarnings("ignore", message=r"# The axis name: .* will not be used",
                                    category=UserWarning)
            yield
    finally:
        registry.removeFilter(no_vision)


def _export(module, example, input_names, output_names, dynamic_shapes):
    """``module`` in eval mode (then restored) as ONNX: ``torch.onnx.export(dynamo=True)``."""
    modes = [m.training for m in module.modules()]
    module.eval()
    try:
        with _quiet_export(), torch.no_grad():
            program = torch.onnx.export(
                module, example, dynamo=True, input_names=input_names,
                output_names=output_names, dynamic_shapes=dynamic_shapes, verbose=False,
            )
    finally:
        for m, mode in zip(module.modules(), modes, strict=True):
            m.training = mode
    return program.model_proto.SerializeToString()


class _StackedMembers(torch.nn.Module):
    """All members in one module: ``x -> (n_members, n_windows, n_classes)`` softmax."""

    def __init__(self, modules):
        super().__init__()
        self.members = torch.nn.ModuleList(modules)

    def forward(self, x):
        return torch.stack([torch.softmax(member(x), dim=-1) for member in self.members])


def export_members_onnx(modules, n_timesteps, n_channels):
    """Window networks as one ONNX graph: windows in, every member's softmax out.

    Parameters
    ----------
    modules : list of torch.nn.Module
        Each maps float32 ``(n, n_timesteps, n_channels)`` to logits ``(n, n_classes)``
        (e.g. ``LSTMClassifier.module_``).
    n_timesteps, n_channels : int
        Window shape.

    Returns
    -------
    model : bytes
        ONNX model with input ``windows`` (batch axis dynamic) and output ``proba`` of
        shape ``(n_members, n_windows, n_classes)``.

    Examples
    --------
    >>> import numpy as np
    >>> import onnxruntime
    >>> from skcam.nn import LSTMNetwork
    >>> from skcam.online import export_members_onnx
    >>> net = LSTMNetwork(n_channels=3, hidden_sizes=(4,), dropout=0.0, n_batchnorm=0,
    ...                   n_classes=2)
    >>> session = onnxruntime.InferenceSession(export_members_onnx([net], 10, 3))
    >>> session.run(None, {"windows": np.zeros((5, 10, 3), np.float32)})[0].shape
    (1, 5, 2)
    """
    # a batch of 2 in the example: torch.export specialises a dynamic axis of size 1
    example = (torch.zeros(2, int(n_timesteps), int(n_channels)),)
    return _export(_StackedMembers(list(modules)), example, ["windows"], ["proba"],
                   ({0: torch.export.Dim("n_windows")},))


def export_step_onnx(module, n_channels):
    """A recurrent network's single step as ONNX, its state entering and leaving the graph.

    Parameters
    ----------
    module : torch.nn.Module
        With ``initial_state(n)`` (a tuple of tensors) and ``step(x, *state) ->
        (logits, *state)``, ``x`` of shape ``(n, n_channels)`` (e.g.
        ``StreamingLSTMClassifier.module_``).
    n_channels : int
        Channels per sample.

    Returns
    -------
    model : bytes
        Inputs ``sample`` and ``state_0, state_1, ...``; outputs ``logits`` and
        ``next_state_0, ...`` (batch axis dynamic).

    Examples
    --------
    >>> import onnxruntime
    >>> from skcam.nn import StreamingLSTMNetwork
    >>> from skcam.online import export_step_onnx
    >>> net = StreamingLSTMNetwork(n_channels=3, hidden_sizes=(4,))
    >>> session = onnxruntime.InferenceSession(export_step_onnx(net, 3))
    >>> [i.name for i in session.get_inputs()]
    ['sample', 'state_0', 'state_1', 'state_2', 'state_3']
    """
    state = module.initial_state(2)
    example = (torch.zeros(2, int(n_channels)), *state)
    batch = torch.export.Dim("n_streams")
    names = [f"state_{i}" for i in range(len(state))]
    return _export(_Step(module), example, ["sample", *names],
                   ["logits", *[f"next_{n}" for n in names]],
                   ({0: batch}, tuple({0: batch} for _ in state)))


class _Step(torch.nn.Module):
    """``module.step`` as a module's forward, for export."""

    def __init__(self, module):
        super().__init__()
        self.module = module

    def forward(self, x, *state):
        return self.module.step(x, *state)


def quantize_onnx(model):
    """Dynamic int8 quantisation of the LSTM and MatMul weights (ONNX Runtime's tools).

    ONNX Runtime's recommended pre-processing (shape inference and graph
    optimisation, ``quant_pre_process``) runs first, then ``quantize_dynamic``.
    """
    import onnx
    from onnxruntime.quantization import QuantType, quantize_dynamic
    from onnxruntime.quantization.shape_inference import quant_pre_process

    with tempfile.TemporaryDirectory() as tmp:
        source, prepared, target = (os.path.join(tmp, name) for name in
                                    ("float.onnx", "prepared.onnx", "int8.onnx"))
        with open(source, "wb") as f:
            f.write(model)
        quant_pre_process(source, prepared)
        quantize_dynamic(prepared, target, weight_type=QuantType.QInt8)
        return onnx.load(target).SerializeToString()


def onnx_session(model, n_threads):
    """An ONNX Runtime CPU session on ``n_threads`` intra-op threads (None: all cores)."""
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = n_threads or 0
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    return ort.InferenceSession(model, options, providers=["CPUExecutionProvider"])


class OnnxRuntime:
    """One ONNX Runtime session holding every member (float32, or int8 weights)."""

    def __init__(self, modules, n_timesteps, n_channels, n_threads, quantize):
        self.name = "onnx-int8" if quantize else "onnx"
        model = export_members_onnx(modules, n_timesteps, n_channels)
        if quantize:
            model = quantize_onnx(model)
        self.session = onnx_session(model, n_threads)

    def __call__(self, X):
        return self.session.run(None, {"windows": np.ascontiguousarray(X, dtype=np.float32)})[0]
