"""`StreamingLSTMClassifier`: a recurrent net that carries its state from tick to tick.

A window network re-runs its whole window at every tick; this one does one step per
sample. It is trained on continuous stretches of recordings with a target at every
step ("a camera movement begins within the next ``horizon`` seconds", masked while the
camera moves), by truncated back-propagation through time over chunks of the
recordings, each opened by a burn-in that warms the state up without a loss.
"""

import warnings
from numbers import Integral, Real

import numpy as np
import torch
from sklearn.base import BaseEstimator, ClassifierMixin, _fit_context
from sklearn.exceptions import DataConversionWarning
from sklearn.preprocessing import LabelEncoder
from sklearn.utils import Bunch, check_random_state
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_array, check_is_fitted
from skorch import NeuralNet
from skorch.callbacks import GradientNormClipping
from skorch.dataset import unpack_data
from skorch.utils import TeeGenerator, to_tensor
from torch import nn

from ..labelling import movements_of
from ..metrics import onset_targets, recording_trace
from ..utils import (
    MAX_SEED,
    SEQUENCE_INPUT,
    Fitted,
    SampledArray,
    check_finite_in_dtype,
    torch_threads,
    validate_sequences,
)
from ._precision import PRECISION_OPTIONS, AutocastMixin, resolve_device, resolve_precision
from ._state import (
    export_state,
    split_state,
    state_attributes,
    state_weights,
)

__all__ = ["RecurrentStream", "StreamingLSTMClassifier", "StreamingLSTMNetwork",
           "make_step_sequences"]

MASKED = -1.0
"""Target value of a step that carries no loss (burn-in, camera moving, padding)."""


class StreamingLSTMNetwork(nn.Module):
    """LSTM layers and a per-step logit, on normalised samples and their differences.

    Each raw sample ``x_t`` becomes ``[(x_t - mean) / scale, (x_t - x_{t-1}) /
    diff_scale]`` (the first difference is 0 at a stream's first sample), goes through
    the LSTM layers, and a linear head gives the logit of "a movement begins within the
    horizon". The state is ``(previous sample, started flag, h_1, c_1, ...)``.

    Parameters
    ----------
    n_channels : int
        Raw channels per sample.
    hidden_sizes : tuple of int, default=(64,)
        Units of each LSTM layer.
    dropout : float, default=0.0
        Dropout between layers and before the head (training only).
    mean, scale, diff_scale : sequence of float or None, default=None
        Input normalisation per channel (None: 0, 1, 1); fitted by the classifier.

    Examples
    --------
    >>> import torch
    >>> from skcam.nn import StreamingLSTMNetwork
    >>> net = StreamingLSTMNetwork(n_channels=3, hidden_sizes=(4,)).eval()
    >>> x = torch.randn(2, 10, 3)
    >>> logits, state = net.forward_sequence(x)
    >>> step = net.step(x[:, 0], *net.initial_state(2))       # (logit, *next_state)
    >>> logits.shape, bool(torch.allclose(step[0], logits[:, 0], atol=1e-6))
    (torch.Size([2, 10]), True)
    """

    def __init__(self, n_channels, hidden_sizes=(64,), dropout=0.0, mean=None, scale=None,
                 diff_scale=None):
        super().__init__()
        c = int(n_channels)
        self.n_channels = c
        self.hidden_sizes = tuple(int(h) for h in hidden_sizes)

        def buffer(values, default):
            return torch.full((c,), default) if values is None else \
                torch.as_tensor(np.asarray(values, dtype=np.float32).reshape(c))

        self.register_buffer("mean", buffer(mean, 0.0))
        self.register_buffer("scale", buffer(scale, 1.0))
        self.register_buffer("diff_scale", buffer(diff_scale, 1.0))
        sizes = (2 * c, *self.hidden_sizes)
        self.lstms = nn.ModuleList(nn.LSTM(i, o, batch_first=True)
                                   for i, o in zip(sizes[:-1], sizes[1:], strict=True))
        self.dropout = nn.Dropout(dropout)
        self.head = nn.Linear(sizes[-1], 1)

    def initial_state(self, n):
        """The state before a stream's first sample, for ``n`` streams.

        Returns
        -------
        state : tuple of tensors
            ``(previous sample (n, C), started (n, 1), h_1 (n, H_1), c_1, ...)``.
        """
        zeros = [torch.zeros(n, self.n_channels), torch.zeros(n, 1)]
        for h in self.hidden_sizes:
            zeros += [torch.zeros(n, h), torch.zeros(n, h)]
        return tuple(t.to(self.mean.device) for t in zeros)

    def _features(self, x, previous, started):
        shifted = torch.cat([previous.unsqueeze(1), x[:, :-1]], dim=1)
        # no difference at the stream's first sample (nothing came before it)
        first = torch.cat([started, torch.ones_like(x[:, 1:, 0])], dim=1).unsqueeze(-1)
        diff = (x - shifted) * first
        return torch.cat([(x - self.mean) / self.scale, diff / self.diff_scale], dim=-1)

    def forward_sequence(self, x, state=None):
        """Per-step logits of sequences, and the state after their last step.

        Parameters
        ----------
        x : tensor of shape (n, T, C)
        state : tuple of tensors, default=None
            From :meth:`initial_state` or a previous call; None: a fresh stream.

        Returns
        -------
        logits : tensor of shape (n, T)
        state : tuple of tensors
        """
        if state is None:
            state = self.initial_state(x.shape[0])
        previous, started, *hc = state
        out = self._features(x, previous, started)
        new_hc = []
        for i, lstm in enumerate(self.lstms):
            h, c = hc[2 * i], hc[2 * i + 1]
            out, (h, c) = lstm(out, (h.unsqueeze(0), c.unsqueeze(0)))
            out = self.dropout(out)
            new_hc += [h.squeeze(0), c.squeeze(0)]
        logits = self.head(out).squeeze(-1)
        return logits, (x[:, -1], torch.ones_like(started), *new_hc)

    def step(self, x, *state):
        """One sample of each stream: ``(logit (n,), *next_state)``.

        The LSTM cell equations on the layers' own weights (``nn.LSTM``'s gate order
        i, f, g, o): equal to :meth:`forward_sequence` to float rounding, and ~5x
        faster at one sample than calling ``nn.LSTM`` (which re-packs its weights for
        the CPU kernel on every call: 20 ms per step at 1100 units).

        Parameters
        ----------
        x : tensor of shape (n, C)
        *state : tensors
            As :meth:`initial_state` returns.
        """
        previous, started, *hc = state
        first = started  # no difference at the stream's first sample
        out = torch.cat([(x - self.mean) / self.scale,
                         (x - previous) * first / self.diff_scale], dim=-1)
        new_hc = []
        for i, lstm in enumerate(self.lstms):
            h, c = hc[2 * i], hc[2 * i + 1]
            gates = (nn.functional.linear(out, lstm.weight_ih_l0, lstm.bias_ih_l0)
                     + nn.functional.linear(h, lstm.weight_hh_l0, lstm.bias_hh_l0))
            gi, gf, gg, go = gates.chunk(4, dim=-1)
            c = torch.sigmoid(gf) * c + torch.sigmoid(gi) * torch.tanh(gg)
            h = torch.sigmoid(go) * torch.tanh(c)
            out = self.dropout(h)
            new_hc += [h, c]
        logit = self.head(out).squeeze(-1)
        return (logit, x, torch.ones_like(started), *new_hc)

    def forward(self, x):
        """The window API: logits of the two classes at each sequence's last step.

        Parameters
        ----------
        x : tensor of shape (n, T, C)

        Returns
        -------
        logits : tensor of shape (n, 2)
            ``[0, z]``: their softmax is ``[1 - sigmoid(z), sigmoid(z)]``.
        """
        z = self.forward_sequence(x)[0][:, -1]
        return torch.stack([torch.zeros_like(z), z], dim=-1)


class _MaskedBCE(nn.Module):
    """Binary cross-entropy over the steps whose target is not :data:`MASKED`."""

    def __init__(self, pos_weight=1.0):
        super().__init__()
        self.pos_weight = float(pos_weight)

    def forward(self, logits, target):
        keep = target != MASKED
        if not keep.any():
            return logits.sum() * 0.0
        weight = torch.where(target[keep] > 0.5, self.pos_weight, 1.0)
        loss = nn.functional.binary_cross_entropy_with_logits(
            logits[keep], target[keep], weight=weight, reduction="sum")
        return loss / weight.sum()


class _SequenceNet(NeuralNet):
    """skorch net whose module's forward is the per-step ``forward_sequence``.

    With ``tbptt`` (steps), stateful truncated back-propagation through time: each
    batch of long sequences is run in consecutive chunks of ``tbptt`` steps, one
    optimizer step per chunk, the state carried from chunk to chunk detached (the
    gradient stops at the chunk's start, the memory does not).
    """

    def __init__(self, *args, tbptt=None, **kwargs):
        super().__init__(*args, **kwargs)
        self.tbptt = tbptt

    def infer(self, x, **fit_params):
        return self.module_.forward_sequence(to_tensor(x, device=self.device))[0]

    def train_step(self, batch, **fit_params):
        if self.tbptt is None:
            return super().train_step(batch, **fit_params)
        self._set_training(True)
        Xi, yi = unpack_data(batch)
        x, y = to_tensor(Xi, device=self.device), to_tensor(yi, device=self.device)
        state, losses, logits = None, [], []
        for start in range(0, x.shape[1], self.tbptt):
            xs, ys = x[:, start:start + self.tbptt], y[:, start:start + self.tbptt]
            out = {}

            def step_fn(xs=xs, ys=ys, out=out, state=state):
                self._zero_grad_optimizer()
                z, out["state"] = self.module_.forward_sequence(xs, state)
                loss = self.get_loss(z, ys, X=xs, training=True)
                loss.backward()
                self.notify("on_grad_computed",
                            named_parameters=TeeGenerator(self.get_all_learnable_params()),
                            batch=(xs, ys), training=True)
                out["loss"], out["z"] = loss, z
                return loss

            if bool((ys != MASKED).any()):
                self._step_optimizer(step_fn)
                losses.append(out["loss"].detach())
                logits.append(out["z"].detach())
                state = out["state"]
            else:  # nothing to learn here: carry the state on
                with torch.no_grad():
                    z, state = self.module_.forward_sequence(xs, state)
                logits.append(z)
            state = tuple(t.detach() for t in state)
        loss = torch.stack(losses).mean() if losses else torch.zeros(())
        return {"loss": loss, "y_pred": torch.cat(logits, dim=1)}


class _MixedPrecisionSequenceNet(AutocastMixin, _SequenceNet):
    """:class:`_SequenceNet` under autocast (``StreamingLSTMClassifier(precision=...)``)."""


def make_step_sequences(recordings, *, horizon=1.0, length=500, burn_in=100, stride=None,
                        movements=None, group_by="surgeon", dtype=np.float32):
    """Continuous training sequences with a target at every step.

    Each recording is cut into chunks of ``burn_in + length`` samples (starting every
    ``stride`` samples). The target of step ``i`` (made after seeing samples up to
    ``i``) is "a camera movement begins within the next ``horizon`` s"
    (:func:`skcam.metrics.onset_targets` at time ``(i + 1) / fs``); it is
    :data:`MASKED` (-1) during the burn-in and while the camera moves.

    Parameters
    ----------
    recordings : list of Recording
    horizon : float, default=1.0
        Seconds ahead.
    length : int, default=500
        Steps with a loss per chunk: the truncation of back-propagation through time.
    burn_in : int, default=100
        Steps before them that only warm the state up.
    stride : int or None, default=None
        Samples between chunk starts; None: ``length`` (each step is scored once).
    movements : None, HorizonLabeller or dict of str to array, default=None
        Where the movements come from (:func:`skcam.labelling.movements_of`): None, as
        a default labeller finds them; a labeller, as it finds them; or ``[onset, end)``
        sample intervals per recording name (a fitted labeller's ``movements_``).
    group_by : {"surgeon", "recording"}, default="surgeon"
        What the returned ``groups`` identify, as
        :class:`~skcam.labelling.HorizonLabeller`'s ``group_by``: a split grouped by
        surgeon holds out all of a surgeon's recordings; grouped by recording, a
        surgeon's other recordings stay in training (an easier, optimistic test).
    dtype : dtype, default=np.float32

    Returns
    -------
    X : SampledArray of shape (n_chunks, burn_in + length, n_channels)
        Raw channels (:meth:`Recording.raw_channels`), carrying the recordings' rate
        (one rate for all; mixed rates are refused).
    y : ndarray of shape (n_chunks, burn_in + length)
        Targets 0/1, or -1 where masked.
    groups : ndarray of shape (n_chunks,), dtype object
        The surgeon (or recording name, ``group_by``) of each chunk, for grouped splits.

    Examples
    --------
    >>> from skcam import simulate_recordings
    >>> from skcam.nn import make_step_sequences
    >>> recs = simulate_recordings(n_experts=1, n_novices=1, duration=60.0, random_state=0)
    >>> X, y, groups = make_step_sequences(recs, length=200, burn_in=50)
    >>> X.shape[1:], y.shape[1], bool((y[:, :50] == -1).all())
    ((250, 12), 250, True)
    >>> sorted(set(groups))  # surgeons: a grouped split holds out all their recordings
    ['E1', 'N1']
    """
    if group_by not in ("surgeon", "recording"):
        raise ValueError(f"group_by must be 'surgeon' or 'recording'; got {group_by!r}.")
    for name, value in (("length", length), ("burn_in", burn_in)):
        if not isinstance(value, Integral) or value < (1 if name == "length" else 0):
            kind = "positive" if name == "length" else "non-negative"
            raise ValueError(f"{name} must be a {kind} int (samples); got {value!r}.")
    stride = length if stride is None else stride
    if not isinstance(stride, Integral) or stride < 1:
        raise ValueError(f"stride must be a positive int (samples); got {stride!r}.")
    total = burn_in + length
    Xs, ys, groups = [], [], []
    recordings = list(recordings)
    rates = sorted({float(rec.fs) for rec in recordings})
    if len(rates) > 1:
        raise ValueError(f"All recordings must share one sampling rate; found {rates} Hz. "
                         "Resample them to a common rate first.")
    found = movements_of(recordings, movements)
    for rec in recordings:
        seconds = np.asarray(found[rec.name], dtype=np.float64).reshape(-1, 2) / rec.fs
        times = np.arange(1, rec.n_samples + 1) / rec.fs
        target, valid = onset_targets(times, seconds, horizon=horizon)
        target = np.where(valid, target, MASKED).astype(dtype)
        raw = rec.raw_channels().astype(dtype)
        for start in range(0, rec.n_samples - total + 1, stride):
            Xs.append(raw[start:start + total])
            y = target[start:start + total].copy()
            y[:burn_in] = MASKED
            ys.append(y)
            groups.append(rec.surgeon if group_by == "surgeon" else rec.name)
    if not Xs:
        raise ValueError(f"No recording is long enough for one chunk of burn_in + length = "
                         f"{total} samples.")
    # X carries the rate: the net records it (fs_) and refuses streams at another
    return SampledArray(np.stack(Xs), rates[0]), np.stack(ys), np.asarray(groups, dtype=object)


class StreamingLSTMClassifier(ClassifierMixin, BaseEstimator):
    """A recurrent camera-movement predictor that does one step per sample.

    Trained on continuous sequences with a target at every step
    (:func:`make_step_sequences`: fit with ``y`` of shape ``(n_sequences, T)``,
    targets 0/1 and -1 for steps without a loss), it predicts at every sample whether a
    camera movement begins within the horizon, carrying its LSTM state from sample to
    sample (:meth:`stream`, :meth:`predict_recording`): the per-tick cost is one
    step, not one window. Given window labels instead (``y`` of shape
    ``(n_windows,)``, e.g. from :class:`~skcam.labelling.HorizonLabeller`), only the
    last step of each window carries the loss, so it also trains and predicts through
    the window API (``predict_proba`` on windows = the last step's probability) and
    runs in :func:`skcam.make_camera_pipeline`.

    The input is raw channels (:meth:`Recording.raw_channels`); the network normalises
    them and their first differences with statistics fitted here.

    Parameters
    ----------
    hidden_sizes : tuple of int, default=(64,)
        Units of each LSTM layer (one or more). The paper's size is ``(1100, 300)``.
    dropout : float, default=0.0
        Dropout between layers and before the head.
    lr : float, default=3e-3
        Adam's learning rate.
    batch_size : int, default=16
        Sequences per mini-batch.
    max_epochs : int, default=10
        Training epochs.
    class_weight : {"balanced"} or None, default="balanced"
        ``"balanced"`` weighs positive steps by ``n_negative / n_positive`` (a 1:1
        prior, as the window members see; calibrate with
        :class:`~skcam.online.BaseRateCalibrator`).
    grad_clip : float, default=1.0
        Gradient norm clipping (recurrent nets on long sequences).
    tbptt : int or None, default=None
        Stateful truncated back-propagation through time: each training sequence is
        run in consecutive chunks of ``tbptt`` steps, an optimizer step per chunk, the
        state carried over detached, so a long sequence (e.g. a whole recording from
        :func:`make_step_sequences` with a large ``length`` and no burn-in) trains
        with its memory intact and a bounded gradient path. None: back-propagate
        through each whole sequence (truncation = the sequences'
        ``burn_in + length``).
    random_state : int, RandomState instance or None, default=None
        Seeds initialisation, dropout and shuffling (torch's global state untouched).
    n_threads : int or None, default=None
        torch threads during fit and predict (restored afterwards).
    device : str, default="cpu"
        torch device of training and prediction (``"cpu"``, ``"cuda"``, ``"cuda:1"``,
        ...); ``"auto"``: CUDA when available. The fitted module stays there; the
        stream and the predictions copy each call's samples to it and the
        probabilities back. See :ref:`gpu`.
    precision : {"float32", "bfloat16", "float16", "auto"}, default="float32"
        Training's forward passes under ``torch.autocast`` in that dtype (weights and
        optimizer in float32); "float16" scales the loss and needs CUDA. ``fit``
        refuses a precision the device lacks natively with a ``ValueError`` (a CPU
        without AVX-512/AMX bfloat16 has no bfloat16 LSTM; see
        :func:`skcam.nn.native_precisions`); "auto" is bfloat16 on a CUDA GPU that
        has it natively, else float32 (:func:`skcam.nn.resolve_precision`). Predictions
        run in float32, so that the live stream (one cell step at a time) equals the
        sequence (``nn.LSTM``) to float rounding; under bfloat16 autocast the two
        differed by ~1e-3.
    verbose : int, default=0
        skorch's per-epoch log when > 0.

    Attributes
    ----------
    classes_ : ndarray of shape (2,)
    n_features_in_ : int
        Time steps of the training sequences (the window length of the window API).
    n_channels_in_ : int
    net_ : skorch.NeuralNet
        The trained net.
    module_ : StreamingLSTMNetwork
        The fitted torch module; ``module_(x)`` gives window logits ``(n, 2)``,
        ``module_.step(x, *state)`` one step (see :class:`StreamingLSTMNetwork`).
    pos_weight_ : float
    n_iter_ : int
    sequence_targets_ : bool
        Whether it was fitted on per-step targets of continuous sequences (True) or on
        window labels (False: each window from a fresh state).
        :class:`~skcam.online.StreamingPredictor` carries its state over the stream
        by default only when True.
    fs_ : float or None
        Sampling rate (Hz) of the training data, from the rate ``X`` carries
        (:class:`~skcam.utils.SampledArray`: :func:`make_step_sequences`'s sequences, a
        labeller's windows through a ``Windower``); None when ``X`` carried none.
        :meth:`predict_recording` refuses another rate.

    See Also
    --------
    make_step_sequences : The training sequences.
    skcam.online.export_step_onnx : ONNX export of one step with its state.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam import simulate_recordings
    >>> from skcam.nn import StreamingLSTMClassifier, make_step_sequences
    >>> recs = simulate_recordings(n_experts=1, n_novices=1, duration=60.0, random_state=0)
    >>> X, y, _ = make_step_sequences(recs, length=200, burn_in=50)
    >>> net = StreamingLSTMClassifier(hidden_sizes=(8,), max_epochs=2,
    ...                               random_state=0).fit(X, y)
    >>> p = net.predict_sequence_proba(X[:1])                # every step
    >>> stream = net.stream()
    >>> live = np.concatenate([stream.update(s).proba for s in X[0]])  # one at a time
    >>> bool(np.allclose(live, p[0], atol=1e-5))
    True
    >>> net.predict_proba(X[:3]).shape                       # the window API
    (3, 2)
    """

    _parameter_constraints = {
        "hidden_sizes": [tuple, list],
        "dropout": [Interval(Real, 0, 1, closed="left")],
        "lr": [Interval(Real, 0, None, closed="neither")],
        "batch_size": [Interval(Integral, 1, None, closed="left")],
        "max_epochs": [Interval(Integral, 1, None, closed="left")],
        "class_weight": [StrOptions({"balanced"}), None],
        "grad_clip": [Interval(Real, 0, None, closed="neither")],
        "tbptt": [Interval(Integral, 1, None, closed="left"), None],
        "random_state": ["random_state"],
        "n_threads": [Interval(Integral, 1, None, closed="left"), None],
        "device": [str],
        "precision": [StrOptions(set(PRECISION_OPTIONS))],
        "verbose": ["verbose"],
    }

    #: Also what :meth:`from_fitted_state` reads (``net_`` it builds from the arrays).
    _fitted_attributes = {
        **SEQUENCE_INPUT,
        "classes_": Fitted("labels", shape=(2,)),
        "n_iter_": Fitted("int", minimum=0),
        "pos_weight_": Fitted("float", positive=True),
        "sequence_targets_": Fitted("bool"),
        # absent from states saved before it existed: the rate is then unknown
        "fs_": Fitted("float", positive=True, none=True, optional=True),
        "net_": Fitted("object", stored=False),
    }

    def __init__(self, hidden_sizes=(64,), dropout=0.0, lr=3e-3, batch_size=16, max_epochs=10,
                 class_weight="balanced", grad_clip=1.0, tbptt=None, random_state=None,
                 n_threads=None, device="cpu", precision="float32", verbose=0):
        self.hidden_sizes = hidden_sizes
        self.dropout = dropout
        self.lr = lr
        self.batch_size = batch_size
        self.max_epochs = max_epochs
        self.class_weight = class_weight
        self.grad_clip = grad_clip
        self.tbptt = tbptt
        self.random_state = random_state
        self.n_threads = n_threads
        self.device = device
        self.precision = precision
        self.verbose = verbose

    @classmethod
    def paper(cls, **overrides):
        """The paper's network size, ``hidden_sizes=(1100, 300)``, as a streaming net.

        Parameters
        ----------
        **overrides : dict
            Other constructor parameters.

        Returns
        -------
        clf : StreamingLSTMClassifier

        Examples
        --------
        >>> from skcam.nn import StreamingLSTMClassifier
        >>> StreamingLSTMClassifier.paper().hidden_sizes
        (1100, 300)
        """
        return cls(**{"hidden_sizes": (1100, 300), "dropout": 0.2, "lr": 1e-3, **overrides})

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.three_d_array = True
        tags.classifier_tags.multi_class = False
        return tags

    def _sizes(self):
        sizes = tuple(self.hidden_sizes)
        if not sizes or not all(isinstance(h, Integral) and not isinstance(h, bool) and h >= 1
                                for h in sizes):
            raise ValueError(f"hidden_sizes must be a non-empty tuple of positive ints; got "
                             f"{self.hidden_sizes!r}.")
        return tuple(int(h) for h in sizes)

    def _targets(self, y, X):
        """Per-step float targets (n, T) with MASKED, and the classes."""
        y = np.asarray(y)
        if y.ndim == 2:
            if y.shape != X.shape[:2]:
                raise ValueError(f"Per-step targets y must have shape (n_sequences, T) = "
                                 f"{X.shape[:2]}; got {y.shape}.")
            if not np.isin(y, (0, 1, MASKED)).all():
                raise ValueError("Per-step targets must be 0, 1 or -1 (masked).")
            kept = y[y != MASKED]
            if np.unique(kept).size != 2:
                raise ValueError("Per-step targets need both classes (0 and 1) on some "
                                 "unmasked step.")
            return y.astype(np.float32), np.array([0, 1])
        check_classification_targets(y)
        encoder = LabelEncoder().fit(y)
        if encoder.classes_.size != 2:
            raise ValueError(f"Only binary classification is supported: {type(self).__name__} "
                             f"predicts one event; y has {encoder.classes_.size} class(es).")
        steps = np.full(X.shape[:2], MASKED, dtype=np.float32)
        steps[:, -1] = encoder.transform(y)  # window labels: the last step only
        return steps, encoder.classes_

    def _build_net(self, n_channels, sizes, shuffle_seed, *, mean=None, scale=None,
                   diff_scale=None, net_class=None, device="cpu", **extra):
        return (net_class or _SequenceNet)(
            module=StreamingLSTMNetwork,
            module__n_channels=n_channels,
            module__hidden_sizes=sizes,
            module__dropout=self.dropout,
            module__mean=mean,
            module__scale=scale,
            module__diff_scale=diff_scale,
            criterion=_MaskedBCE,
            criterion__pos_weight=self.pos_weight_,
            optimizer=torch.optim.Adam,
            lr=self.lr,
            batch_size=self.batch_size,
            max_epochs=self.max_epochs,
            train_split=None,
            callbacks=[("clip", GradientNormClipping(self.grad_clip))],
            iterator_train__shuffle=True,
            iterator_train__generator=torch.Generator().manual_seed(shuffle_seed),
            verbose=self.verbose,
            tbptt=None if self.tbptt is None else int(self.tbptt),
            device=device,
            **extra,
        )

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y):
        """Train on sequences with per-step targets, or on labelled windows.

        Parameters
        ----------
        X : array-like of shape (n, T, n_channels) or (n, T)
            Raw sequences (:func:`make_step_sequences`) or windows.
        y : array-like of shape (n, T) or (n,)
            Per-step targets (0/1, -1 masked), or one label per window (last step).

        Returns
        -------
        self : StreamingLSTMClassifier
        """
        sizes = self._sizes()
        if y is None:
            raise ValueError(f"{type(self).__name__} requires y to be passed, but the target y "
                             "is None.")
        carried = X.fs if isinstance(X, SampledArray) else None
        X = validate_sequences(self, X, reset=True)
        self.fs_ = None if carried is None else float(carried)
        y_arr = np.asarray(y)
        if y_arr.ndim == 2 and y_arr.shape[1] == 1 and X.shape[1] > 1:
            warnings.warn("A column-vector y was passed when a 1d array was expected; read as "
                          "one label per window.", DataConversionWarning, stacklevel=3)
            y_arr = y_arr.ravel()
        if y_arr.shape[0] != X.shape[0]:
            raise ValueError(f"X and y have different numbers of samples: {X.shape[0]} and "
                             f"{y_arr.shape[0]}.")
        steps, self.classes_ = self._targets(y_arr, X)
        self.sequence_targets_ = bool(y_arr.ndim == 2)
        X = np.ascontiguousarray(X, dtype=np.float32)
        flat = X.reshape(-1, X.shape[2])
        diffs = np.diff(X, axis=1).reshape(-1, X.shape[2]) if X.shape[1] > 1 else flat * 0
        scale = flat.std(axis=0)
        diff_scale = diffs.std(axis=0)
        kept = steps[steps != MASKED]
        n_pos = float(kept.sum())
        self.pos_weight_ = float((kept.size - n_pos) / n_pos) \
            if self.class_weight == "balanced" else 1.0
        torch_seed, shuffle_seed = (
            int(s) for s in check_random_state(self.random_state).randint(MAX_SEED, size=2))
        device = resolve_device(self.device)
        cuda = device.startswith("cuda")
        if self.tbptt is not None and self.precision not in ("float32", "auto"):
            # the chunked training step does its own backward, outside autocast and the
            # float16 loss scaler
            raise ValueError(f"tbptt={self.tbptt!r} trains in float32 only; got precision="
                             f"{self.precision!r}. Use tbptt=None for mixed precision.")
        precision = "float32" if self.tbptt is not None else resolve_precision(
            self.precision, device)
        extra = {} if precision == "float32" else {"precision": precision}
        if cuda:  # page-locked batches: asynchronous host-to-device copies
            extra.update(iterator_train__pin_memory=True, iterator_valid__pin_memory=True)
        net_class = _SequenceNet if precision == "float32" else _MixedPrecisionSequenceNet
        with torch_threads(self.n_threads), torch.random.fork_rng(devices=None if cuda else []):
            torch.manual_seed(torch_seed)
            self.net_ = self._build_net(
                X.shape[2], sizes, shuffle_seed, mean=flat.mean(axis=0),
                scale=np.where(scale > 0, scale, 1.0),
                diff_scale=np.where(diff_scale > 0, diff_scale, 1.0),
                net_class=net_class, device=device, **extra)
            self.net_.fit(X, steps)
        self.n_iter_ = len(self.net_.history)
        return self

    @property
    def module_(self):
        """The fitted :class:`StreamingLSTMNetwork` (eval mode is the caller's choice)."""
        check_is_fitted(self, "net_")
        return self.net_.module_

    def get_fitted_state(self):
        """The fitted classifier as plain data: JSON-able values and numpy arrays.

        :meth:`from_fitted_state` rebuilds a classifier predicting identically from it;
        :func:`skcam.persistence.save_model` stores it without pickle.

        Returns
        -------
        state : dict
            ``"params"``: ``get_params()`` as JSON values (tuples become lists);
            ``"attributes"``: ``classes_``, ``n_features_in_``, ``n_channels_in_``,
            ``n_iter_``, ``pos_weight_``, ``sequence_targets_`` and the training
            ``history``; ``"arrays"``:
            the network's ``state_dict`` (weights and the input normalisation) as
            numpy arrays keyed by name.

        Raises
        ------
        ValueError
            When ``random_state`` is not an int or None (not plain data).

        Examples
        --------
        >>> import json
        >>> import numpy as np
        >>> from skcam.nn import StreamingLSTMClassifier
        >>> rng = np.random.default_rng(0)
        >>> X, y = rng.normal(size=(16, 20, 2)), np.arange(16) % 2
        >>> net = StreamingLSTMClassifier(hidden_sizes=(4,), max_epochs=1,
        ...                               random_state=0).fit(X, y)
        >>> state = net.get_fitted_state()
        >>> _ = json.dumps([state["params"], state["attributes"]])  # plain data
        >>> clone = StreamingLSTMClassifier.from_fitted_state(state)
        >>> bool(np.array_equal(clone.predict_proba(X), net.predict_proba(X)))
        True
        """
        check_is_fitted(self)
        rs = self.random_state
        if not (rs is None or (isinstance(rs, Integral) and not isinstance(rs, bool))):
            raise ValueError(f"Cannot export random_state={rs!r}: only an int or None is "
                             "plain data.")
        fs = getattr(self, "fs_", None)
        return export_state(self, pos_weight_=float(self.pos_weight_),
                            sequence_targets_=bool(self.sequence_targets_),
                            fs_=None if fs is None else float(fs))

    @classmethod
    def from_fitted_state(cls, state):
        """A fitted classifier rebuilt from :meth:`get_fitted_state`'s plain data.

        Parameters are checked against their constraints, attributes against their
        types, and every array's shape against the network the parameters describe
        (built on torch's ``meta`` device, which allocates nothing) before the network
        is allocated: a hostile state cannot make torch allocate more than the arrays
        it brings.

        Parameters
        ----------
        state : dict
            ``{"params": ..., "attributes": ..., "arrays": ...}``.

        Returns
        -------
        clf : StreamingLSTMClassifier
            Fitted, predicting identically to the classifier that gave ``state``.

        Raises
        ------
        ValueError
            For a malformed state: unknown or invalid parameters, missing or
            ill-typed attributes, missing, extra, mis-shaped or non-finite arrays.

        Examples
        --------
        >>> import numpy as np
        >>> from skcam.nn import StreamingLSTMClassifier
        >>> X, y = np.random.default_rng(0).normal(size=(8, 10, 3)), np.arange(8) % 2
        >>> net = StreamingLSTMClassifier(hidden_sizes=(4,), max_epochs=1).fit(X, y)
        >>> StreamingLSTMClassifier.from_fitted_state(net.get_fitted_state()).n_channels_in_
        3
        """
        from skorch.history import History

        params, attributes, arrays = split_state(cls, state)
        clf = cls(**params)
        try:
            clf._validate_params()
            sizes = clf._sizes()
        except (ValueError, TypeError) as exc:
            raise ValueError(f"Invalid parameters in the fitted state: {exc}") from exc
        attributes = state_attributes(cls, attributes)
        n_features, n_channels = attributes["n_features_in_"], attributes["n_channels_in_"]
        n_iter, classes, history = (attributes["n_iter_"], attributes["classes_"],
                                    attributes["history"])
        pos_weight = attributes["pos_weight_"]
        sequence_targets = bool(attributes["sequence_targets_"])
        with torch.device("meta"):  # the shapes the parameters imply, nothing allocated
            expected = StreamingLSTMNetwork(n_channels, sizes, clf.dropout).state_dict()
        weights = state_weights(arrays, expected)
        for name in ("scale", "diff_scale"):  # the normalisation divides by them
            if not (weights[name] > 0).all():
                raise ValueError(f"The fitted state's {name!r} must be positive.")

        clf.pos_weight_ = float(pos_weight)
        clf.sequence_targets_ = sequence_targets
        clf.fs_ = None if attributes.get("fs_") is None else float(attributes["fs_"])
        # fork_rng: initialize() draws random weights; leave the caller's torch RNG alone.
        with torch.random.fork_rng(devices=[]):
            net = clf._build_net(n_channels, sizes, shuffle_seed=0)
            net.initialize()
        net.module_.load_state_dict(weights, strict=True)
        net.history = History(history)
        clf.classes_ = np.asarray(classes)
        clf.n_features_in_ = n_features
        clf.n_channels_in_ = n_channels
        clf.n_iter_ = n_iter
        clf.net_ = net
        return clf

    def _check_X(self, X, *, window):
        check_is_fitted(self)
        if window:
            X = validate_sequences(self, X, reset=False)
        else:
            X = check_array(X, allow_nd=True, dtype=(np.float64, np.float32),
                            ensure_all_finite=True)
            X = X[:, :, np.newaxis] if X.ndim == 2 else X
            if X.ndim != 3 or X.shape[2] != self.n_channels_in_:
                raise ValueError(f"Expected sequences of shape (n, T, {self.n_channels_in_}); "
                                 f"got shape {X.shape}.")
        # finite in float32, the network's dtype (1e39 is finite only in float64)
        return check_finite_in_dtype(X, np.float32, axis_name="window" if window else "sequence")

    def _sequence_proba(self, X):
        module = self.module_
        was_training = module.training
        module.eval()
        try:
            with torch_threads(self.n_threads), torch.inference_mode():
                logits = module.forward_sequence(torch.from_numpy(X).to(module.mean.device))[0]
        finally:
            module.train(was_training)
        return torch.sigmoid(logits).cpu().numpy().astype(np.float64)

    def predict_sequence_proba(self, X):
        """Probability at every step of sequences, each from a fresh state.

        Parameters
        ----------
        X : array-like of shape (n, T, n_channels)
            Raw sequences, any length ``T``.

        Returns
        -------
        proba : ndarray of shape (n, T)
            "A movement begins within the horizon", after each step.
        """
        return self._sequence_proba(self._check_X(X, window=False))

    def predict_proba(self, X):
        """The window API: class probabilities at each window's last step.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_features_in_, n_channels)
            Raw windows, each from a fresh state.

        Returns
        -------
        proba : ndarray of shape (n_windows, 2)
        """
        p = self._sequence_proba(self._check_X(X, window=True))[:, -1]
        return np.stack([1.0 - p, p], axis=1)

    def predict(self, X):
        """Class at each window's last step (probability >= 0.5).

        Parameters
        ----------
        X : array-like of shape (n_windows, n_features_in_, n_channels)

        Returns
        -------
        y_pred : ndarray of shape (n_windows,)
        """
        positive = self.predict_proba(X)[:, 1] >= 0.5  # checks fitted before classes_ is read
        return self.classes_[positive.astype(int)]

    def stream(self):
        """A live stream: feed samples, get the probability after each.

        Returns
        -------
        stream : RecurrentStream
        """
        return RecurrentStream(self)

    def predict_recording(self, recording, movements=None, *, fs=None):
        """The probability after every sample of a recording (one pass, state carried).

        Parameters
        ----------
        recording : Recording or array-like of shape (n_samples, n_channels_in_)
            A recording, or its raw channels (:meth:`Recording.raw_channels
            <skcam.datasets.Recording.raw_channels>`: one row per sample, in that
            channel order), read from its first sample with a fresh state.
        movements : array-like of shape (n_movements, 2), default=None
            ``[onset, end)`` in seconds, kept in the trace for scoring.
        fs : float or None, default=None
            Sampling rate of an array (Hz); None: ``fs_``, the training rate. A
            Recording carries its own.

        Returns
        -------
        trace : Bunch
            :func:`skcam.metrics.recording_trace`, the shape every ``predict_recording``
            returns: ``anchor_index`` (samples seen: 1, 2, ...), ``time`` (s), ``proba``,
            ``calibrated`` (a copy: the net has no calibration), ``alarm`` (all False:
            no policy), ``moving`` and ``movements`` (None when not given).

        Raises
        ------
        ValueError
            When the rate (the recording's, or ``fs``) differs from ``fs_``: the net's
            state would run at another speed than it learnt (resample first); for an
            array without a known rate (no ``fs`` and ``fs_`` None); for an array that
            is not ``(n_samples, n_channels_in_)``.

        Examples
        --------
        >>> import numpy as np
        >>> from skcam import simulate_recordings
        >>> from skcam.nn import StreamingLSTMClassifier, make_step_sequences
        >>> recs = simulate_recordings(n_experts=1, n_novices=0, duration=60.0,
        ...                            random_state=0)
        >>> X, y, _ = make_step_sequences(recs, length=200, burn_in=50)
        >>> net = StreamingLSTMClassifier(hidden_sizes=(4,), max_epochs=1,
        ...                               random_state=0).fit(X, y)
        >>> net.fs_
        50.0
        >>> trace = net.predict_recording(recs[0])
        >>> bool(np.array_equal(trace.proba,
        ...                     net.predict_recording(recs[0].raw_channels()).proba))
        True
        """
        check_is_fitted(self)
        trained = getattr(self, "fs_", None)
        if hasattr(recording, "raw_channels"):
            name = getattr(recording, "name", "")
            rate = float(recording.fs)
            if fs is not None and float(fs) != rate:
                raise ValueError(f"fs={fs} Hz, but recording {name!r} is sampled at "
                                 f"{rate:g} Hz.")
            raw = recording.raw_channels()
            what = f"Recording {name!r}"
        else:
            rate = trained if fs is None else fs
            if rate is None:
                raise ValueError("predict_recording got an array, and the net does not know "
                                 "its training rate (fs_ is None: fitted on arrays that "
                                 "carried none); pass fs=... (Hz).")
            if not isinstance(rate, Real) or not np.isfinite(rate) or rate <= 0:
                raise ValueError(f"fs must be a positive sampling rate in Hz; got {fs!r}.")
            rate = float(rate)
            raw = np.asarray(recording)
            if raw.ndim != 2 or raw.shape[1] != self.n_channels_in_:
                raise ValueError(
                    f"predict_recording takes a Recording or its raw channels, of shape "
                    f"(n_samples, {self.n_channels_in_}); got shape {raw.shape}.")
            what = "The samples"
        if trained is not None and rate != trained:
            raise ValueError(
                f"{what} are sampled at {rate:g} Hz, but the net was trained at {trained:g} "
                f"Hz: its state would run at another speed. Resample to {trained:g} Hz.")
        proba = self.predict_sequence_proba(np.asarray(raw)[np.newaxis])[0]
        return recording_trace(np.arange(1, proba.size + 1), rate, proba,
                               movements=movements)


class RecurrentStream:
    """A :class:`StreamingLSTMClassifier` run live: one step per sample, state carried.

    Parameters
    ----------
    classifier : fitted StreamingLSTMClassifier

    Attributes
    ----------
    n_samples_seen_ : int

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.nn import StreamingLSTMClassifier
    >>> rng = np.random.default_rng(0)
    >>> X = rng.normal(size=(8, 30, 2))
    >>> y = np.where(np.arange(30) < 5, -1, (X[:, :, 0] > 0).astype(int))  # burn-in masked
    >>> net = StreamingLSTMClassifier(hidden_sizes=(4,), max_epochs=1, random_state=0).fit(X, y)
    >>> stream = net.stream()
    >>> out = stream.update(X[0, :3])                  # three samples
    >>> out.anchor_index.tolist(), stream.n_samples_seen_
    ([1, 2, 3], 3)
    """

    def __init__(self, classifier):
        self.classifier = classifier
        self._module = classifier.module_
        self.reset()

    def reset(self):
        """Forget the stream.

        Returns
        -------
        self : RecurrentStream
        """
        self._state = self._module.initial_state(1)
        self.n_samples_seen_ = 0
        return self

    def get_state(self):
        """A copy of the stream's state, to restore with :meth:`set_state`.

        Returns
        -------
        state : tuple
            ``(n_samples_seen_, tensors)``: the previous sample, the started flag and
            each layer's ``(h, c)`` (see :meth:`StreamingLSTMNetwork.initial_state`).
        """
        return self.n_samples_seen_, tuple(t.clone() for t in self._state)

    def set_state(self, state):
        """Restore a state from :meth:`get_state` (of this stream's network).

        Parameters
        ----------
        state : tuple
            ``(n_samples_seen_, tensors)``.

        Returns
        -------
        self : RecurrentStream
        """
        try:
            n_seen, tensors = state
            tensors = tuple(tensors)
        except (TypeError, ValueError) as exc:
            raise ValueError("state must be (n_samples_seen_, tensors) from get_state().") \
                from exc
        reference = self._module.initial_state(1)
        if (not isinstance(n_seen, Integral) or n_seen < 0 or len(tensors) != len(reference)
                or any(not isinstance(t, torch.Tensor) or t.shape != r.shape
                       for t, r in zip(tensors, reference, strict=True))):
            raise ValueError("state does not fit this stream's network: expected "
                             f"(n_samples_seen_, {len(reference)} tensors of shapes "
                             f"{[tuple(r.shape) for r in reference]}).")
        self._state = tuple(t.clone() for t in tensors)
        self.n_samples_seen_ = int(n_seen)
        return self

    def update(self, samples):
        """Feed the next sample(s); get the probability after each.

        Parameters
        ----------
        samples : array-like of shape (n_channels,) or (n, n_channels)

        Returns
        -------
        result : Bunch
            ``anchor_index`` (samples seen), ``proba``.
        """
        x = np.asarray(samples, dtype=np.float32)
        x = x[np.newaxis] if x.ndim == 1 else x
        c = self.classifier.n_channels_in_
        if x.ndim != 2 or x.shape[1] != c:
            raise ValueError(f"Expected samples of {c} channels; got shape {np.shape(samples)}.")
        if not np.isfinite(x).all():
            raise ValueError("Samples must be finite (no NaN or infinite values).")
        module = self._module
        was_training = module.training
        module.eval()
        device = module.mean.device  # where the fitted module lives
        try:
            with torch_threads(self.classifier.n_threads), torch.inference_mode():
                x = torch.from_numpy(x).to(device)
                if x.shape[0] == 1:
                    logit, *self._state = module.step(x, *self._state)
                    logits = logit
                else:
                    out, self._state = module.forward_sequence(x[None], self._state)
                    logits = out[0]
        finally:
            module.train(was_training)
        start = self.n_samples_seen_
        self.n_samples_seen_ += x.shape[0]
        return Bunch(anchor_index=np.arange(start + 1, self.n_samples_seen_ + 1),
                     proba=torch.sigmoid(logits).cpu().numpy().astype(np.float64).ravel())

