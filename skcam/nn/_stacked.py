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


def _stack(tensors):
    return torch.stack([t.detach() for t in tensors]).clone()


class StackedLSTMNetwork(nn.Module):
    """k :class:`LSTMNetwork` members of one architecture as one batched module.

    Maps ``(k, n, T, C)`` windows (member ``m`` reads ``X[m]``) to ``(k, n,
    n_classes)`` logits, computing exactly what each member's own
    :class:`LSTMNetwork` computes on its slice, up to float rounding: the
    input-to-hidden products of all time steps are one ``baddbmm`` per layer, the
    recurrence one ``baddbmm`` per step (``unbind`` over time, never ``x[:, t]``,
    which makes backward build a full-size zero gradient per step), batch
    normalisation per member (members as channels of one ``batch_norm`` call) and
    the head one ``baddbmm``.

    Dropout draws each member's mask from that member's own
    :class:`torch.Generator` with the shape, memory layout and dtype the
    member's network draws (``bernoulli_(1 - p)`` on a tensor like the member's
    LSTM output, as ``torch.nn.functional.dropout`` does), so a generator
    carrying a member's random state replays that member's dropout masks
    exactly.

    Parameters
    ----------
    networks : list of LSTMNetwork
        The members, all of the same architecture (layer sizes, batch-norm slots,
        dropout, classes, channels). Their parameters and buffers are copied.

    Attributes
    ----------
    n_members : int
        Number of stacked members.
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
        # nn.LSTM(batch_first=True) returns a time-major (T, n, H) buffer seen as (n, T, H),
        # and dropout fills its mask in memory order: draw (T, n, H) and transpose.
        shape = x.shape[1:] if x.dim() == 3 else (x.shape[2], x.shape[1], x.shape[3])
        masks = torch.stack([
            torch.empty(shape, dtype=x.dtype, device=x.device).bernoulli_(
                1.0 - self.p, generator=g
            )
            for g in self.generators
        ])
        if x.dim() == 4:
            masks = masks.transpose(1, 2)
        return x * masks * (1.0 / (1.0 - self.p))  # native_dropout's arithmetic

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
        m, n, t, c = x.shape
        hidden = w_hh.shape[2]
        bias = (b_ih + b_hh).unsqueeze(1)
        gates_x = torch.baddbmm(bias, x.reshape(m, n * t, c), w_ih.transpose(1, 2))
        w_hh_t = w_hh.transpose(1, 2)
        h = torch.zeros(m, n, hidden, dtype=gates_x.dtype, device=x.device)
        cell = torch.zeros(m, n, hidden, dtype=torch.float32, device=x.device)
        outputs = []
        for gx in gates_x.reshape(m, n, t, 4 * hidden).unbind(2):
            # float32 gates and cell state under autocast: only the products are low precision
            gates = torch.baddbmm(gx, h, w_hh_t).float()
            i_g, f_g, g_g, o_g = gates.chunk(4, dim=2)
            cell = torch.sigmoid(f_g) * cell + torch.sigmoid(i_g) * torch.tanh(g_g)
            h = torch.sigmoid(o_g) * torch.tanh(cell)
            if not last_only:
                outputs.append(h)
        return h if last_only else torch.stack(outputs, dim=2)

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
