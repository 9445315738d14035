"""`StackedLSTMNetwork`: k equally shaped :class:`LSTMNetwork` members as one batched module.

Every parameter of the members is stacked along a leading member axis and each
layer is one batched matrix product over that axis (``torch.baddbmm``), so one
forward/backward trains all members at once; the members never interact (their
losses are summed, so each member's gradient is its own loss's gradient).
"""

import torch
from torch import nn
from torch.nn import functional as F

__all__ = ["StackedLSTMNetwork"]

#: Smallest hidden size whose layers use the hand-written backward when
#: ``fused_backward`` is None. Measured on the shared 2-core CPU, 1 thread (15 members,
#: 64 windows x 50 steps, forward + backward, hand-written vs autograd): 1100 units
#: 52-62 s vs 75-124 s; 300 units a tie within the load's noise (2.6-6.0 s vs 3.8-5.9 s);
#: 32 units 0.24-0.32 s vs 0.21-0.22 s (per-step elementwise kernels dominate).
_FUSED_MIN_HIDDEN = 128


def _stack(tensors):
    return torch.stack([t.detach() for t in tensors]).clone()


class StackedLSTMNetwork(nn.Module):
    """k :class:`LSTMNetwork` members of one architecture as one batched module.

    Maps ``(k, n, T, C)`` windows (member ``m`` reads ``X[m]``) to ``(k, n,
    n_classes)`` logits, computing exactly what each member's own
    :class:`LSTMNetwork` computes on its slice, up to float rounding: the
    input-to-hidden products of all time steps are one ``baddbmm`` per layer, the
    recurrence one ``baddbmm`` per step, batch normalisation per member (members as
    channels of one ``batch_norm`` call) and the head one ``baddbmm``.

    The LSTM layers have a hand-written backward pass (as fused LSTM kernels do):
    back-propagation through time computes the gate gradients step by step, then
    the weight gradients of all steps in one ``bmm`` each, instead of autograd's
    per-step weight-gradient products and accumulations (1.2-2.4x faster at 1100
    units on the CPU). Small layers (under 128 units) use plain autograd instead,
    which measured faster for them
    (``unbind`` over time; slicing ``x[:, t]`` would make backward build a
    full-size zero gradient per step).

    Dropout draws each member's mask from that member's own
    :class:`torch.Generator`, by the op the member's network uses
    (``torch.nn.functional.dropout``) on a tensor of the shape, memory layout and
    dtype of the member's LSTM output, with the member's generator installed as
    the device's default one for the call: a generator carrying a member's random
    state replays that member's dropout masks exactly.

    Parameters
    ----------
    networks : list of LSTMNetwork
        The members, all of the same architecture (layer sizes, batch-norm slots,
        dropout, classes, channels). Their parameters and buffers are copied.

    Attributes
    ----------
    n_members : int
        Number of stacked members.
    fused_backward : bool or None
        True: hand-written LSTM backward; False: plain autograd; None (default):
        hand-written for layers of at least 128 units.
    hidden_sizes : tuple of int
        Units of each LSTM layer.
    slots : tuple of int
        Batch-norm slots (see :func:`skcam.nn.batchnorm_slots`).

    See Also
    --------
    skcam.nn.fit_batched : Trains LSTMClassifier members through this module.

    Examples
    --------
    >>> import torch
    >>> from skcam.nn import LSTMNetwork, StackedLSTMNetwork
    >>> nets = [LSTMNetwork(3, (8, 4), n_batchnorm=1).eval() for _ in range(2)]
    >>> stacked = StackedLSTMNetwork(nets).eval()
    >>> x = torch.randn(2, 5, 10, 3)
    >>> out = stacked(x)
    >>> out.shape
    torch.Size([2, 5, 2])
    >>> torch.allclose(out[1], nets[1](x[1]), atol=1e-5)
    True
    """

    def __init__(self, networks):
        super().__init__()
        if not networks:
            raise ValueError("StackedLSTMNetwork needs at least one network.")
        first = networks[0]
        shape = [(n, t.shape) for n, t in first.state_dict().items()]
        for net in networks[1:]:
            if (
                [(n, t.shape) for n, t in net.state_dict().items()] != shape
                or net.slots != first.slots or net.dropout.p != first.dropout.p
            ):
                raise ValueError("StackedLSTMNetwork needs networks of one architecture.")
        self.n_members = len(networks)
        self.hidden_sizes = first.hidden_sizes
        self.slots = first.slots
        self.p = float(first.dropout.p)
        self.generators = None  # set by the trainer: one torch.Generator per member
        self.fused_backward = None
        self.layers = nn.ParameterList()
        for i, _ in enumerate(first.lstms):
            for name in ("weight_ih_l0", "weight_hh_l0", "bias_ih_l0", "bias_hh_l0"):
                self.layers.append(nn.Parameter(_stack(
                    [getattr(net.lstms[i], name) for net in networks]
                )))
        self.bn_weight = nn.ParameterDict()
        self.bn_bias = nn.ParameterDict()
        for k in self.slots:
            key = str(k)
            bns = [net.batchnorms[key] for net in networks]
            self.bn_weight[key] = nn.Parameter(_stack([b.weight for b in bns]))
            self.bn_bias[key] = nn.Parameter(_stack([b.bias for b in bns]))
            self.register_buffer(f"running_mean_{k}", _stack([b.running_mean for b in bns]))
            self.register_buffer(f"running_var_{k}", _stack([b.running_var for b in bns]))
            self.register_buffer(
                f"num_batches_tracked_{k}", _stack([b.num_batches_tracked for b in bns])
            )
        self.bn_eps = {k: first.batchnorms[str(k)].eps for k in self.slots}
        self.bn_momentum = {k: first.batchnorms[str(k)].momentum for k in self.slots}
        self.head_weight = nn.Parameter(_stack([net.head.weight for net in networks]))
        self.head_bias = nn.Parameter(_stack([net.head.bias for net in networks]))

    def lstm_weights(self):
        """Stacked LSTM weight matrices ``(k, 4H, in)`` and ``(k, 4H, H)`` (no biases)."""
        for i in range(len(self.hidden_sizes)):
            yield self.layers[4 * i]
            yield self.layers[4 * i + 1]

    def l2_terms(self):
        """Per-member sum of squared LSTM weights, shape ``(k,)``."""
        return sum(w.pow(2).sum(dim=(1, 2)) for w in self.lstm_weights())

    def _dropout(self, x):
        if not self.training or self.p == 0.0:
            return x
        if self.generators is None:
            raise RuntimeError("set `generators` (one per member) before training.")
        # The member's own network drops out nn.LSTM(batch_first=True)'s output: a time-major
        # (T, n, H) buffer seen as (n, T, H), or its last step. Each mask is drawn by the same
        # op (F.dropout) on a template with that layout, from the member's generator installed
        # as the device's default one: the kernel, its random stream and the mask's layout
        # are then those of the sequential fit, on the CPU and on CUDA alike.
        if x.dim() == 4:
            template = torch.ones(x.shape[2], x.shape[1], x.shape[3], dtype=x.dtype,
                                  device=x.device).transpose(0, 1)
        else:
            template = torch.ones(x.shape[1:], dtype=x.dtype, device=x.device)
        default = (torch.cuda.default_generators[x.device.index or 0] if x.is_cuda
                   else torch.default_generator)
        saved = default.get_state()
        masks = []
        try:
            for g in self.generators:
                default.set_state(g.get_state())
                masks.append(F.dropout(template, self.p, training=True))  # 0 or 1 / (1 - p)
                g.set_state(default.get_state())
        finally:
            default.set_state(saved)
        return x * torch.stack(masks)

    def _batchnorm(self, k, x):
        """Each member's batch norm over every axis but the last (``_FeatureBatchNorm``)."""
        key = str(k)
        m, features = x.shape[0], x.shape[-1]
        flat = x.reshape(m, -1, features)
        rows = flat.shape[1]
        # members become channels: (rows, m * F), normalised per channel in one call
        wide = flat.transpose(0, 1).reshape(rows, m * features)
        train = self.training and rows > 1  # one row has no batch variance: running stats
        out = F.batch_norm(
            wide,
            getattr(self, f"running_mean_{k}").view(-1),
            getattr(self, f"running_var_{k}").view(-1),
            self.bn_weight[key].reshape(-1),
            self.bn_bias[key].reshape(-1),
            training=train,
            momentum=self.bn_momentum[k],
            eps=self.bn_eps[k],
        )
        if train:
            getattr(self, f"num_batches_tracked_{k}").add_(1)
        return out.reshape(rows, m, features).transpose(0, 1).reshape(x.shape)

    def _lstm(self, i, x, last_only):
        w_ih, w_hh, b_ih, b_hh = (self.layers[4 * i + j] for j in range(4))
        fused = self.fused_backward
        if fused is None:
            fused = w_hh.shape[2] >= _FUSED_MIN_HIDDEN
        if fused:
            return _StackedLSTMLayer.apply(x, w_ih, w_hh, b_ih, b_hh, last_only)
        return _lstm_autograd(x, w_ih, w_hh, b_ih, b_hh, last_only)

    def forward(self, X):
        x = X
        n_layers = len(self.hidden_sizes)
        for k in range(n_layers):
            if k in self.slots:
                x = self._batchnorm(k, x)
            x = self._lstm(k, x, last_only=k == n_layers - 1)
            x = self._dropout(x)
        if n_layers in self.slots:
            x = self._batchnorm(n_layers, x)
        return torch.baddbmm(
            self.head_bias.unsqueeze(1), x, self.head_weight.transpose(1, 2)
        )

    def member_state_dict(self, m):
        """Member ``m``'s weights as an :class:`LSTMNetwork` ``state_dict`` (detached copies).

        Parameters
        ----------
        m : int
            Member index.

        Returns
        -------
        state : dict of str to torch.Tensor
            Loadable with ``LSTMNetwork.load_state_dict``.
        """
        state = {}
        for i in range(len(self.hidden_sizes)):
            for j, name in enumerate(("weight_ih_l0", "weight_hh_l0", "bias_ih_l0", "bias_hh_l0")):
                state[f"lstms.{i}.{name}"] = self.layers[4 * i + j][m].detach().clone()
        for k in self.slots:
            key = str(k)
            state[f"batchnorms.{key}.weight"] = self.bn_weight[key][m].detach().clone()
            state[f"batchnorms.{key}.bias"] = self.bn_bias[key][m].detach().clone()
            for buf in ("running_mean", "running_var", "num_batches_tracked"):
                state[f"batchnorms.{key}.{buf}"] = getattr(self, f"{buf}_{k}")[m].clone()
        state["head.weight"] = self.head_weight[m].detach().clone()
        state["head.bias"] = self.head_bias[m].detach().clone()
        return state

    @torch.no_grad()
    def keep_members(self, index, optimizer=None):
        """Drop every member not in ``index``; slice the optimizer's state to match.

        Used when members stop early: the remaining members train on, the stopped
        ones cost nothing more. Per-parameter optimizer state (Adam's moments)
        is sliced along the member axis, so the kept members continue exactly as
        before.

        Parameters
        ----------
        index : sequence of int
            Members to keep, in their new order.
        optimizer : torch.optim.Optimizer, optional
            Optimizer over this module's parameters, updated in place.
        """
        index = torch.as_tensor(list(index), dtype=torch.long, device=self.head_bias.device)
        for name, old in list(self.named_parameters()):
            new = nn.Parameter(old.detach()[index].clone())
            owner, _, attr = name.rpartition(".")
            setattr(self.get_submodule(owner) if owner else self, attr, new)
            if optimizer is None:
                continue
            for group in optimizer.param_groups:
                group["params"] = [new if p is old else p for p in group["params"]]
            if old in optimizer.state:
                optimizer.state[new] = {
                    key: value[index].clone() if torch.is_tensor(value) and value.dim() > 0
                    else value
                    for key, value in optimizer.state.pop(old).items()
                }
        for name, buf in list(self.named_buffers()):
            setattr(self, name, buf[index].clone())
        if self.generators is not None:
            self.generators = [self.generators[i] for i in index.tolist()]
        self.n_members = len(index)


def _lstm_autograd(x, w_ih, w_hh, b_ih, b_hh, last_only):
    """One stacked LSTM layer through autograd: ``(k, n, T, C)`` -> ``(k, n, [T,] H)``."""
    m, n, t, c = x.shape
    hidden = w_hh.shape[2]
    bias = (b_ih + b_hh).unsqueeze(1)
    gates_x = torch.baddbmm(bias, x.reshape(m, n * t, c), w_ih.transpose(1, 2))
    w_hh_t = w_hh.transpose(1, 2)
    h = torch.zeros(m, n, hidden, dtype=gates_x.dtype, device=x.device)
    cell = torch.zeros(m, n, hidden, dtype=_state_dtype(x), device=x.device)
    outputs = []
    for gx in gates_x.reshape(m, n, t, 4 * hidden).unbind(2):
        # float32 gates and cell state under autocast: only the products are low precision
        gates = torch.baddbmm(gx, h, w_hh_t).to(cell.dtype)
        i_g, f_g, g_g, o_g = gates.chunk(4, dim=2)
        cell = torch.sigmoid(f_g) * cell + torch.sigmoid(i_g) * torch.tanh(g_g)
        h = torch.sigmoid(o_g) * torch.tanh(cell)
        if not last_only:
            outputs.append(h)
    return h if last_only else torch.stack(outputs, dim=2)


def _state_dtype(x):
    return torch.float64 if x.dtype == torch.float64 else torch.float32


class _StackedLSTMLayer(torch.autograd.Function):
    """One stacked LSTM layer with a hand-written backward pass through time.

    Forward keeps the activated gates, cell states and outputs of every step.
    Backward runs the recurrence backwards for the gate gradients (one ``bmm`` per
    step for the hidden-state gradient), then computes the weight, bias and input
    gradients of all steps at once (one ``bmm`` each over ``n * T`` rows). Autocast
    state is carried from forward into backward, as ``torch.amp.custom_bwd`` does.
    """

    @staticmethod
    def forward(ctx, x, w_ih, w_hh, b_ih, b_hh, last_only):
        device_type = x.device.type
        ctx.amp = (device_type, torch.is_autocast_enabled(device_type),
                   torch.get_autocast_dtype(device_type))
        m, n, t, c = x.shape
        hidden = w_hh.shape[2]
        dtype = _state_dtype(x)
        gates_x = torch.baddbmm((b_ih + b_hh).unsqueeze(1), x.reshape(m, n * t, c),
                                w_ih.transpose(1, 2)).view(m, n, t, 4 * hidden)
        w_hh_t = w_hh.transpose(1, 2)
        acts = torch.empty(t, m, n, 4 * hidden, dtype=dtype, device=x.device)
        cells = torch.empty(t, m, n, hidden, dtype=dtype, device=x.device)
        outs = torch.empty(t, m, n, hidden, dtype=dtype, device=x.device)
        h = torch.zeros(m, n, hidden, dtype=dtype, device=x.device)
        cell = torch.zeros(m, n, hidden, dtype=dtype, device=x.device)
        for s in range(t):
            a = acts[s]
            a.copy_(torch.baddbmm(gates_x[:, :, s], h, w_hh_t))
            a[..., :2 * hidden].sigmoid_()  # input, forget
            a[..., 2 * hidden:3 * hidden].tanh_()  # cell candidate
            a[..., 3 * hidden:].sigmoid_()  # output
            i_g, f_g, g_g, o_g = a.chunk(4, dim=2)
            cell = torch.addcmul(f_g * cell, i_g, g_g)
            cells[s] = cell
            h = torch.mul(o_g, torch.tanh(cell), out=outs[s])
        ctx.save_for_backward(x, w_ih, w_hh, acts, cells, outs)
        ctx.last_only = last_only
        return outs[-1].clone() if last_only else outs.permute(1, 2, 0, 3).contiguous()

    @staticmethod
    def backward(ctx, grad_out):
        x, w_ih, w_hh, acts, cells, outs = ctx.saved_tensors
        device_type, enabled, amp_dtype = ctx.amp
        with torch.autocast(device_type, dtype=amp_dtype, enabled=enabled):
            return _StackedLSTMLayer._backward(ctx, grad_out, x, w_ih, w_hh, acts, cells, outs)

    @staticmethod
    def _backward(ctx, grad_out, x, w_ih, w_hh, acts, cells, outs):
        t, m, n, _ = acts.shape
        hidden = w_hh.shape[2]
        dtype = acts.dtype
        grad_out = grad_out.to(dtype)
        grad_seq = None if ctx.last_only else grad_out.permute(2, 0, 1, 3)
        dgates = torch.empty_like(acts)
        dh_next = grad_out if ctx.last_only else torch.zeros_like(outs[0])
        dc_next = torch.zeros_like(cells[0])
        for s in range(t - 1, -1, -1):
            i_g, f_g, g_g, o_g = acts[s].chunk(4, dim=2)
            dh = dh_next if grad_seq is None else dh_next + grad_seq[s]
            tanh_c = torch.tanh(cells[s])
            dc = dc_next + dh * o_g * (1 - tanh_c * tanh_c)
            d = dgates[s]
            di, df, dg, do = d.chunk(4, dim=2)
            torch.mul(dc * g_g, i_g * (1 - i_g), out=di)
            if s > 0:
                torch.mul(dc * cells[s - 1], f_g * (1 - f_g), out=df)
            else:
                df.zero_()
            torch.mul(dc * i_g, 1 - g_g * g_g, out=dg)
            torch.mul(dh * tanh_c, o_g * (1 - o_g), out=do)
            dc_next = dc * f_g
            if s > 0:
                dh_next = torch.bmm(d, w_hh).to(dtype)
        # every step's weight gradient at once: rows are (step, window) pairs
        flat = dgates.transpose(0, 1).reshape(m, t * n, 4 * hidden)
        h_prev = torch.cat([torch.zeros_like(outs[:1]), outs[:-1]]).transpose(0, 1)
        d_w_hh = torch.bmm(flat.transpose(1, 2), h_prev.reshape(m, t * n, hidden))
        x_tm = x.permute(0, 2, 1, 3).reshape(m, t * n, x.shape[3])  # time-major rows
        d_w_ih = torch.bmm(flat.transpose(1, 2), x_tm)
        d_b = flat.sum(dim=1)
        d_x = None
        if ctx.needs_input_grad[0]:
            d_x = torch.bmm(flat, w_ih).view(m, t, n, x.shape[3]).transpose(1, 2)
            d_x = d_x.to(x.dtype)
        return (d_x, d_w_ih.to(w_ih.dtype), d_w_hh.to(w_hh.dtype), d_b.to(w_ih.dtype),
                d_b.to(w_ih.dtype), None)
