"""The engine of :func:`skcam.nn.fit_batched`: LSTMClassifier members of one architecture
trained as one batched network (it relies on the members' ``_prepare_fit`` and
``_build_net``, never on their class)."""

import math
import time

import numpy as np
import torch
from skorch.dataset import ValidSplit
from skorch.history import History
from torch.nn import functional as F

from ..utils import torch_threads
from ._precision import autocast, resolve_device, resolve_precision
from ._stacked import StackedLSTMNetwork

__all__ = ["train_batched"]

_PER_MEMBER = {"random_state"}  # the only parameter members may differ in


def _check_members(classifiers, Xs, ys):
    if not classifiers:
        raise ValueError("fit_batched needs at least one LSTMClassifier.")
    if len(Xs) != len(classifiers) or len(ys) != len(classifiers):
        raise ValueError(
            f"fit_batched needs one X and one y per classifier; got {len(classifiers)} "
            f"classifiers, {len(Xs)} X and {len(ys)} y."
        )
    first = classifiers[0]
    reference = first.get_params(deep=False)
    for i, clf in enumerate(classifiers[1:], start=1):
        params = clf.get_params(deep=False)
        differ = sorted(
            key for key in reference
            if key not in _PER_MEMBER and not _same(params[key], reference[key])
        )
        if differ:
            raise ValueError(
                f"Batched training needs members with identical parameters except "
                f"random_state; member {i} differs from member 0 in {differ}."
            )
    if reference["callbacks"]:
        raise ValueError(
            "Batched training does not run skorch callbacks; got callbacks="
            f"{reference['callbacks']!r}. Use member_training='sequential'."
        )


def _same(a, b):
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return tuple(a) == tuple(b)
    return type(a) is type(b) and a == b


def _prepare(clf, X, y, X_valid=None, y_valid=None):
    """What ``LSTMClassifier.fit`` computes before training (its own ``_prepare_fit``).

    Returns the member's windows, encoded labels, seeds, skorch ``train_split``,
    training data ``(X, y)``, validation data ``(X, y)`` or None, and the class
    weights of the training loss (None: unweighted).
    """
    clf._validate_params()  # fit's _fit_context does this
    X, y_enc, torch_seed, shuffle_seed, train_split, valid, weights = clf._prepare_fit(
        X, y, X_valid, y_valid)
    train = (X, y_enc)
    if isinstance(train_split, ValidSplit):  # the member's own random split
        subsets = train_split(X, y_enc)
        idx_train, idx_valid = (np.asarray(s.indices) for s in subsets)
        train, valid = (X[idx_train], y_enc[idx_train]), (X[idx_valid], y_enc[idx_valid])
    return X, y_enc, torch_seed, shuffle_seed, train_split, train, valid, weights


def _epoch_order(n, batch_size, generator):
    """The training order skorch's shuffled DataLoader draws from ``generator`` this epoch."""
    loader = torch.utils.data.DataLoader(
        range(n), batch_size=batch_size, shuffle=True, generator=generator
    )
    return torch.cat(list(loader))


def _replay_valid_loader(generator):
    """The validation DataLoader's iterator draws one seed from the global generator."""
    iter(torch.utils.data.DataLoader(range(1), generator=generator))


def _stack_data(arrays, device):
    stacked = np.stack(arrays)
    tensor = torch.from_numpy(stacked)
    if device.startswith("cuda"):
        tensor = tensor.pin_memory()
    return tensor.to(device, non_blocking=True)


def _weighted_mean(batch_values, sizes):
    """skorch's epoch score: batch values averaged with batch-size weights, in float64."""
    return np.average(batch_values, weights=sizes, axis=0)


def train_batched(classifiers, Xs, ys, X_valid=None, y_valid=None):
    """Train checked members as one batched network: :func:`skcam.nn.fit_batched`'s engine.

    The members' class is checked by the caller (``fit_batched`` and
    ``LSTMClassifier.fit_batched``), so this module never imports the class it trains:
    the dependency points one way, ``_classifier`` -> ``_batched``. Everything else
    (equal parameters, no callbacks, one X and one y per member, equal shapes) is
    checked here.
    """
    classifiers = list(classifiers)
    _check_members(classifiers, Xs, ys)
    preps = [_prepare(clf, X, y, X_valid, y_valid)
             for clf, X, y in zip(classifiers, Xs, ys, strict=True)]
    shapes = {
        (p[0].shape, len(clf.classes_), len(p[5][1]), None if p[6] is None else len(p[6][1]))
        for clf, p in zip(classifiers, preps, strict=True)
    }
    if len(shapes) > 1:
        raise ValueError(
            "Batched training needs members with equally shaped data: (X shape, classes, "
            f"training windows, validation windows) differ: {sorted(shapes, key=str)}."
        )
    clf0 = classifiers[0]
    device = resolve_device(clf0.device)
    on_cuda = device.startswith("cuda")
    fork_devices = None if on_cuda else []
    with torch_threads(clf0.n_threads), torch.random.fork_rng(devices=fork_devices):
        nets, dropout_gens = [], []
        for clf, (X, _, torch_seed, shuffle_seed, train_split, _, _, weights) in zip(
            classifiers, preps, strict=True
        ):
            torch.manual_seed(torch_seed)  # as LSTMClassifier.fit: init under this seed
            net = clf._build_net(X.shape[2], len(clf.classes_), train_split, shuffle_seed,
                                 weights)
            net.initialize()
            if on_cuda:  # dropout draws from the CUDA generator, untouched by the CPU init
                gen = torch.Generator(device=device).manual_seed(torch_seed)
            else:
                gen = torch.Generator()
                gen.set_state(torch.get_rng_state())
            nets.append(net)
            dropout_gens.append(gen)
        histories = _train(classifiers, nets, preps, dropout_gens, device,
                           resolve_precision(clf0.precision, device))
    for clf, net, history in zip(classifiers, nets, histories, strict=True):
        net.history_ = History(history)
        clf.net_ = net
        clf.n_iter_ = len(history)
    return classifiers


def _train(classifiers, nets, preps, dropout_gens, device, precision):
    """The epoch loop of all members at once; loads each member's final weights into its net."""
    clf0 = classifiers[0]
    k = len(classifiers)
    n_classes = len(clf0.classes_)
    bs = clf0.batch_size
    has_valid = preps[0][6] is not None
    x_train = _stack_data([p[5][0] for p in preps], device)
    y_train = _stack_data([p[5][1] for p in preps], device)
    if has_valid:
        x_valid = _stack_data([p[6][0] for p in preps], device)
        y_valid = _stack_data([p[6][1] for p in preps], device)
    weighted = preps[0][7] is not None
    if weighted:  # CrossEntropyLoss(weight=w): sum(w[y] * loss) / sum(w[y]) per batch
        class_weights = torch.as_tensor(
            np.stack([p[7] for p in preps]), dtype=torch.float32
        ).to(device)
    n_train = x_train.shape[1]
    n_valid = x_valid.shape[1] if has_valid else 0
    shuffle_gens = [net.iterator_train__generator for net in nets]

    model = StackedLSTMNetwork([net.module_ for net in nets]).to(device)
    model.generators = list(dropout_gens)
    optimizer = torch.optim.Adam(model.parameters(), lr=clf0.lr)
    scaler = torch.amp.GradScaler(
        torch.device(device).type, enabled=precision == "float16"
    )
    active = list(range(k))  # member id of each stacked position
    histories = [[] for _ in range(k)]
    best_loss = [math.inf] * k
    best_state = [None] * k
    misses = [0] * k
    best_so_far = [{"train_loss": math.inf, "valid_loss": math.inf, "valid_acc": -math.inf}
                   for _ in range(k)]
    lr = clf0.lr
    for epoch in range(1, clf0.max_epochs + 1):
        start = time.perf_counter()
        for group in optimizer.param_groups:
            group["lr"] = lr
        a = len(active)
        rows = torch.arange(a, device=device).unsqueeze(1)
        order = torch.stack([_epoch_order(n_train, bs, shuffle_gens[m]) for m in active])
        order = order.to(device, non_blocking=True)  # the epoch's one host-to-device copy
        model.train()
        train_losses, train_sizes = [], []
        for lo in range(0, n_train, bs):
            idx = order[:, lo:lo + bs]
            xb, yb = x_train[rows, idx], y_train[rows, idx]
            with autocast(device, precision):
                logits = model(xb).float()
            loss = F.cross_entropy(
                logits.reshape(-1, n_classes), yb.reshape(-1), reduction="none"
            ).view(a, -1)
            if weighted:
                w = class_weights[rows, yb]
                loss = (loss * w).sum(dim=1) / w.sum(dim=1)
            else:
                loss = loss.mean(dim=1)
            if clf0.l2 > 0:
                loss = loss + clf0.l2 * model.l2_terms()
            optimizer.zero_grad()
            scaler.scale(loss.sum()).backward()  # members' losses are independent
            scaler.step(optimizer)
            scaler.update()
            train_losses.append(loss.detach())
            train_sizes.append(idx.shape[1])
        outputs = [torch.stack(train_losses, dim=1)]
        valid_sizes = []
        if has_valid:
            model.eval()
            valid_losses, correct = [], []
            with torch.no_grad(), autocast(device, precision):
                for lo in range(0, n_valid, bs):
                    xb, yb = x_valid[:, lo:lo + bs], y_valid[:, lo:lo + bs]
                    logits = model(xb).float()
                    valid_losses.append(F.cross_entropy(
                        logits.reshape(-1, n_classes), yb.reshape(-1), reduction="none"
                    ).view(a, -1).mean(dim=1))
                    correct.append((logits.argmax(dim=2) == yb).sum(dim=1))
                    valid_sizes.append(xb.shape[1])
            outputs += [torch.stack(valid_losses, dim=1), torch.stack(correct, dim=1)]
            if not device.startswith("cuda"):
                for m in active:
                    _replay_valid_loader(dropout_gens[m])
        host = [t.cpu().numpy() for t in outputs]  # the epoch's one device-to-host copy
        duration = time.perf_counter() - start

        stopped = []
        for pos, m in enumerate(active):
            row = {
                "batches": [{"train_loss": float(v), "train_batch_size": s}
                            for v, s in zip(host[0][pos], train_sizes, strict=True)],
                "epoch": epoch,
                "train_batch_count": len(train_sizes),
                "dur": duration,
                "train_loss": _weighted_mean(host[0][pos].astype(np.float64), train_sizes),
            }
            if has_valid:
                row["batches"] += [
                    {"valid_loss": float(v), "valid_batch_size": s}
                    for v, s in zip(host[1][pos], valid_sizes, strict=True)
                ]
                row["valid_batch_count"] = len(valid_sizes)
                row["valid_loss"] = _weighted_mean(host[1][pos].astype(np.float64), valid_sizes)
                row["valid_acc"] = float(host[2][pos].sum()) / n_valid
            scores = [("train_loss", True)] + (
                [("valid_loss", True), ("valid_acc", False)] if has_valid else []
            )
            for name, lower in scores:
                value, best = row[name], best_so_far[m][name]
                row[f"{name}_best"] = bool(value < best if lower else value > best)
                if row[f"{name}_best"]:
                    best_so_far[m][name] = value
            if clf0.lr_decay != 1.0:
                row["event_lr"] = lr
            histories[m].append(row)
            if has_valid:  # skorch's EarlyStopping(threshold=0, load_best=True)
                if row["valid_loss"] < best_loss[m]:
                    best_loss[m], misses[m] = row["valid_loss"], 0
                    best_state[m] = model.member_state_dict(pos)
                else:
                    misses[m] += 1
                if misses[m] == clf0.patience:
                    stopped.append(pos)
        if clf0.lr_decay != 1.0:
            lr = lr * clf0.lr_decay  # ExponentialLR's recursive update
        if epoch == clf0.max_epochs:
            break
        if stopped:
            keep = [pos for pos in range(a) if pos not in stopped]
            if not keep:
                break
            model.keep_members(keep, optimizer)
            x_train, y_train = x_train[keep], y_train[keep]
            if has_valid:
                x_valid, y_valid = x_valid[keep], y_valid[keep]
            if weighted:
                class_weights = class_weights[keep]
            active = [active[pos] for pos in keep]

    for pos, m in enumerate(active):
        if best_state[m] is None:  # no early stopping: the last epoch's weights
            best_state[m] = model.member_state_dict(pos)
    for m, net in enumerate(nets):
        net.module_.load_state_dict(best_state[m])
    return histories
