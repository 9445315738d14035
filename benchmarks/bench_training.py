"""Training cost: LSTM members against the matmul peak, skorch against a bare PyTorch loop.

Run: ``python benchmarks/bench_training.py --quick`` (about 2 minutes on 2 cores) or
``python benchmarks/bench_training.py`` (more epochs, members and rounds).

Measured in the same run, on the same member data (all positives of the default data
set and as many negatives, 1 s windows of ``KinematicFilter -> Windower -> ZScore``):

* the float32 ``torch.matmul`` 2048x2048 peak at 1 and 2 threads;
* per member-epoch time of the default :class:`~skcam.nn.LSTMClassifier` (32 units)
  and of ``LSTMClassifier.paper()`` (1100 -> 300 units), and the GFLOP/s they achieve
  (training ~ 3x the forward FLOPs: forward, and backward through inputs and weights);
* skorch's overhead: ``LSTMClassifier.fit`` against a bare PyTorch loop (same module,
  optimiser, loss, batch size, shuffling), alternated, as a ratio;
* ensemble fits of the default member: sequential at 1 and 2 torch threads, and
  members in 2 processes (``n_jobs=2``);
* the per-member data preparation (slicing, validation, float32 conversion);
* a batched-ensemble LSTM (all members' weights stacked, one ``bmm`` per step for
  all, ``unbind`` over time) against sequential ``nn.LSTM`` members.

Timings on a shared machine are noisy: implementations are alternated and medians of
rounds reported; compare ratios, not absolute times, across runs.
"""

import argparse
import math
import time

import numpy as np
import torch
from _common import (  # benchmarks/ is on sys.path
    LongTable,
    add_out_argument,
    forward_flops,
    matmul_peak,
)
from sklearn.pipeline import make_pipeline
from torch import nn

from skcam.datasets import simulate_recordings
from skcam.ensemble import BalancedEnsembleClassifier
from skcam.labelling import HorizonLabeller
from skcam.nn import LSTMClassifier, LSTMNetwork
from skcam.preprocessing import KinematicFilter, Windower, ZScore
from skcam.utils import validate_sequences

#: The figures of this run, written to the results file at the end.
TABLE = LongTable()


def member_data(quick):
    """One member's windows: all positives and as many negatives, preprocessed."""
    sim = {"n_experts": 2, "n_novices": 2} if quick else {}
    recordings = simulate_recordings(random_state=0, **sim)
    X, y, _ = HorizonLabeller(horizon=0.0, history=2.0, random_state=0).fit_resample(recordings)
    Xt = make_pipeline(KinematicFilter(), Windower(duration=1.0), ZScore()).fit_transform(X)
    rng = np.random.default_rng(0)
    pos = np.flatnonzero(y == 1)
    neg = rng.choice(np.flatnonzero(y == 0), size=pos.size, replace=False)
    idx = np.sort(np.concatenate([pos, neg]))
    return Xt.astype(np.float32), y, idx


def skorch_fit(params, X, y, epochs, n_threads):
    clf = LSTMClassifier(**{**params, "max_epochs": epochs, "early_stopping": False,
                            "n_threads": n_threads, "random_state": 0})
    start = time.perf_counter()
    clf.fit(X, y)
    return (time.perf_counter() - start) / epochs


def bare_fit(params, X, y, epochs, n_threads):
    """LSTMClassifier's training, written as a plain PyTorch loop."""
    previous = torch.get_num_threads()
    torch.set_num_threads(n_threads)
    try:
        torch.manual_seed(0)
        net = LSTMNetwork(X.shape[2], params["hidden_sizes"], dropout=params["dropout"],
                          n_batchnorm=params["n_batchnorm"])
        opt = torch.optim.Adam(net.parameters(), lr=params["lr"])
        sched = torch.optim.lr_scheduler.ExponentialLR(opt, gamma=params["lr_decay"])
        loss_fn = nn.CrossEntropyLoss()
        Xt, yt = torch.from_numpy(X), torch.from_numpy(y.astype(np.int64))
        start = time.perf_counter()
        net.train()
        for _ in range(epochs):
            perm = torch.randperm(len(Xt))
            for b in range(0, len(perm), params["batch_size"]):
                i = perm[b:b + params["batch_size"]]
                opt.zero_grad()
                loss = loss_fn(net(Xt[i]), yt[i])
                if params["l2"]:
                    loss = loss + params["l2"] * sum(w.pow(2).sum() for w in net.lstm_weights())
                loss.backward()
                opt.step()
            sched.step()
        return (time.perf_counter() - start) / epochs
    finally:
        torch.set_num_threads(previous)


def compare_skorch_bare(name, params, X, y, epochs, rounds, n_threads, peak):
    skorch_fit(params, X[:64], y[:64], 1, n_threads)  # warm-up: first-call costs
    bare_fit(params, X[:64], y[:64], 1, n_threads)
    sk, bare = [], []
    for _ in range(rounds):
        sk.append(skorch_fit(params, X, y, epochs, n_threads))
        bare.append(bare_fit(params, X, y, epochs, n_threads))
    sk, bare = float(np.median(sk)), float(np.median(bare))
    gflop = 3 * forward_flops(X.shape[2], params["hidden_sizes"], X.shape[1]) * len(X) / 1e9
    print(f"{name}: {len(X)} windows x {X.shape[1]} steps, {n_threads} thread(s), "
          f"{epochs} epochs x {rounds} rounds")
    print(f"  skorch LSTMClassifier.fit  {sk:8.3f} s per member-epoch  "
          f"{gflop / sk:6.1f} GFLOP/s = {gflop / sk / peak:5.1%} of the matmul peak")
    print(f"  bare PyTorch loop          {bare:8.3f} s per member-epoch  "
          f"{gflop / bare:6.1f} GFLOP/s = {gflop / bare / peak:5.1%}")
    print(f"  skorch / bare = {sk / bare:.2f}x   ({gflop:.2f} GFLOP per member-epoch)")
    part = f"{name}, {len(X)} windows, {n_threads} thread(s)"
    TABLE.add(part, "skorch LSTMClassifier.fit per member-epoch", sk, "s")
    TABLE.add(part, "bare PyTorch loop per member-epoch", bare, "s")
    TABLE.add(part, "skorch share of the matmul peak", gflop / sk / peak, "fraction")
    TABLE.add(part, "skorch / bare", sk / bare, "ratio", 2)
    return sk, bare


def ensemble_fits(X, y, idx_pool, n_members, epochs):
    """Default-member ensembles: sequential at 1 and 2 threads, and n_jobs=2."""
    Xm, ym = X[idx_pool], y[idx_pool]
    member = LSTMClassifier(max_epochs=epochs, early_stopping=False)
    configs = [("sequential, 1 thread", dict(n_jobs=None), 1),
               ("sequential, 2 threads", dict(n_jobs=None), 2),
               ("n_jobs=2 processes x 1 thread", dict(n_jobs=2), None)]
    # warm-up of the process pool (loky workers import torch once per session)
    BalancedEnsembleClassifier(member.set_params(max_epochs=1), n_estimators=2, n_jobs=2,
                               random_state=0).fit(Xm[:200], ym[:200])
    member.set_params(max_epochs=epochs)
    times = {}
    for name, kwargs, n_threads in configs:
        ens = BalancedEnsembleClassifier(member.set_params(n_threads=n_threads),
                                         n_estimators=n_members, random_state=0, **kwargs)
        start = time.perf_counter()
        ens.fit(Xm, ym)
        times[name] = (time.perf_counter() - start) / (n_members * epochs)
    base = times["sequential, 1 thread"]
    print(f"Default ensemble ({n_members} members x {epochs} epochs, "
          f"{len(ens.estimators_samples_[0])} windows per member):")
    for name, t in times.items():
        print(f"  {name:32s} {t * 1e3:7.1f} ms per member-epoch  ({base / t:.2f}x vs "
              "sequential 1 thread)")
        part = f"default ensemble, {n_members} members x {epochs} epochs"
        TABLE.add(part, f"{name}, per member-epoch", t * 1e3, "ms", 1)
        TABLE.add(part, f"{name}, speed vs sequential 1 thread", base / t, "ratio", 2)
    return times


def data_preparation(X, y, idx, repeat=5):
    """What a member pays before training: slicing, validation, float32 copy."""
    est = LSTMClassifier()
    best = math.inf
    for _ in range(repeat):
        start = time.perf_counter()
        Xm, ym = validate_sequences(est, X[idx], y[idx], reset=True)
        np.ascontiguousarray(Xm, dtype=np.float32)
        best = min(best, time.perf_counter() - start)
    return best


class BatchedLSTM(nn.Module):
    """All members of a one-layer ensemble in one module: weights stacked on axis 0."""

    def __init__(self, n_members, n_channels, hidden, n_classes=2, dropout=0.2):
        super().__init__()
        std = math.sqrt(2.0 / hidden)
        self.w_ih = nn.Parameter(torch.randn(n_members, n_channels, 4 * hidden) * std)
        self.w_hh = nn.Parameter(torch.randn(n_members, hidden, 4 * hidden) * std)
        bias = torch.zeros(n_members, 1, 4 * hidden)
        bias[:, :, hidden:2 * hidden] = 1.0
        self.bias = nn.Parameter(bias)
        self.w_out = nn.Parameter(torch.randn(n_members, hidden, n_classes) / math.sqrt(hidden))
        self.b_out = nn.Parameter(torch.zeros(n_members, 1, n_classes))
        self.hidden = hidden
        self.dropout = nn.Dropout(dropout)

    def forward(self, x):  # (members, batch, time, channels) -> (members, batch, classes)
        m, b, t, c = x.shape
        gates_x = torch.baddbmm(self.bias, x.reshape(m, b * t, c), self.w_ih)
        h = x.new_zeros(m, b, self.hidden)
        cell = x.new_zeros(m, b, self.hidden)
        for gx in gates_x.reshape(m, b, t, -1).unbind(2):  # unbind, not x[:, t] (DESIGN §4)
            i, f, g, o = (gx + torch.bmm(h, self.w_hh)).chunk(4, dim=2)
            cell = torch.sigmoid(f) * cell + torch.sigmoid(i) * torch.tanh(g)
            h = torch.sigmoid(o) * torch.tanh(cell)
        return torch.baddbmm(self.b_out, self.dropout(h), self.w_out)


def batched_vs_sequential(X, y, n_members, epochs, batch_size=64, hidden=32):
    torch.set_num_threads(1)
    Xt, yt = torch.from_numpy(X), torch.from_numpy(y.astype(np.int64))
    n = len(Xt)
    nets = [LSTMNetwork(X.shape[2], (hidden,), dropout=0.2) for _ in range(n_members)]
    opts = [torch.optim.Adam(net.parameters(), lr=1e-3) for net in nets]
    batched = BatchedLSTM(n_members, X.shape[2], hidden)
    opt_b = torch.optim.Adam(batched.parameters(), lr=1e-3)

    def sequential_epoch():
        for net, opt in zip(nets, opts, strict=True):
            perm = torch.randperm(n)
            for b in range(0, n, batch_size):
                i = perm[b:b + batch_size]
                opt.zero_grad()
                nn.functional.cross_entropy(net(Xt[i]), yt[i]).backward()
                opt.step()

    def batched_epoch():
        perms = torch.stack([torch.randperm(n) for _ in range(n_members)])
        for b in range(0, n, batch_size):
            i = perms[:, b:b + batch_size]
            opt_b.zero_grad()
            out = batched(Xt[i])
            loss = nn.functional.cross_entropy(out.reshape(-1, out.shape[-1]), yt[i].reshape(-1),
                                               reduction="none")
            loss.reshape(n_members, -1).mean(dim=1).sum().backward()  # each member its mean
            opt_b.step()

    sequential_epoch()
    batched_epoch()
    seq, bat = [], []
    for _ in range(epochs):
        start = time.perf_counter()
        sequential_epoch()
        seq.append((time.perf_counter() - start) / n_members)
        start = time.perf_counter()
        batched_epoch()
        bat.append((time.perf_counter() - start) / n_members)
    seq, bat = float(np.median(seq)), float(np.median(bat))
    print(f"Batched-ensemble LSTM ({n_members} members x {hidden} units, 1 thread): "
          f"sequential nn.LSTM {seq * 1e3:.1f} ms, batched bmm {bat * 1e3:.1f} ms per "
          f"member-epoch -> batched is {seq / bat:.2f}x the speed of sequential")
    part = f"batched-ensemble LSTM prototype, {n_members} members x {hidden} units, 1 thread"
    TABLE.add(part, "batched speed vs sequential nn.LSTM", seq / bat, "ratio", 2)
    return seq, bat


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small data, few epochs")
    parser.add_argument("--epochs", type=int, default=None, help="default-member epochs")
    parser.add_argument("--rounds", type=int, default=None, help="alternated repetitions")
    parser.add_argument("--members", type=int, default=None, help="ensemble members")
    parser.add_argument("--paper-epochs", type=int, default=None)
    parser.add_argument("--paper-threads", type=str, default="2",
                        help="torch threads of the paper network, e.g. 1,2 for both")
    parser.add_argument("--no-paper", action="store_true", help="skip the paper network")
    add_out_argument(parser, "bench_training")
    args = parser.parse_args(argv)
    quick = args.quick
    epochs = args.epochs or (3 if quick else 5)
    rounds = args.rounds or (3 if quick else 5)
    members = args.members or (4 if quick else 8)
    paper_epochs = args.paper_epochs or 1
    paper_rounds = 1 if quick else 2

    peak1, peak2 = matmul_peak(1), matmul_peak(2)
    print(f"matmul peak (float32 2048^2): {peak1:.0f} GFLOP/s at 1 thread, {peak2:.0f} at 2")
    TABLE.add("matmul peak, float32 2048^2", "1 thread", peak1, "GFLOP/s", 0)
    TABLE.add("matmul peak, float32 2048^2", "2 threads", peak2, "GFLOP/s", 0)
    X, y, idx = member_data(quick)
    Xm, ym = X[idx], y[idx]
    prep = data_preparation(X, y, idx)
    default = LSTMClassifier().get_params()
    sk1, _ = compare_skorch_bare("Default LSTMClassifier (32 units)", default, Xm, ym, epochs,
                                 rounds, 1, peak1)
    compare_skorch_bare("Default LSTMClassifier (32 units)", default, Xm, ym, epochs, rounds,
                        2, peak2)
    print(f"  per-member data preparation (slice, validate, float32): {prep * 1e3:.1f} ms = "
          f"{prep / (sk1 * epochs):.1%} of a {epochs}-epoch member fit")
    for n_threads in ([] if args.no_paper else [int(t) for t in args.paper_threads.split(",")]):
        peak = matmul_peak(n_threads)  # again: the load of the moment
        print(f"matmul peak at {n_threads} thread(s) just before: {peak:.0f} GFLOP/s")
        compare_skorch_bare("LSTMClassifier.paper() (1100 -> 300 units)",
                            LSTMClassifier.paper().get_params(), Xm, ym, paper_epochs,
                            paper_rounds, n_threads, peak)
    pool = np.flatnonzero(y == 0)[: 4 * int(ym.sum())]  # a majority pool for the members
    ensemble_fits(X, y, np.sort(np.concatenate([np.flatnonzero(y == 1), pool])), members,
                  epochs)
    batched_vs_sequential(Xm, ym, members, epochs)
    TABLE.write(args.out, notes="medians over alternated rounds; read ratios within the run",
                settings={"quick": quick, "epochs": epochs, "rounds": rounds,
                          "members": members, "paper_threads": args.paper_threads,
                          "paper": not args.no_paper})


if __name__ == "__main__":
    main()
