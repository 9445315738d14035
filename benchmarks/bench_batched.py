"""Batched ensemble training against sequential members, mixed precision, the paper preset's cost.

Run: ``python benchmarks/bench_batched.py`` on the device to measure (CUDA when
available, else the CPU; ``--device`` forces one). On the CPU the default sizes are
small (few windows per member, one or two epochs) so that the run takes minutes, not
hours; on CUDA they are the study's (all member windows, more epochs). Everything is
measured in this run, on this device:

* the device's matmul peak (float32 and, on CUDA, bfloat16 / float16 as TF32 is off);
* member-epoch time of a k = 15 :class:`~skcam.ensemble.BalancedEnsembleClassifier`
  trained sequentially (``member_training="sequential"``, skorch, one member after the
  other) and batched (``"batched"``, :func:`skcam.nn.fit_batched`), for the default
  :class:`~skcam.nn.LSTMClassifier` (32 units) and ``LSTMClassifier.paper()`` (1100 ->
  300 units), with the achieved training GFLOP/s (3x the forward FLOPs) against the peak;
* one LSTM layer of 15 members, forward + backward, by implementation: ``nn.LSTM``
  members in turn, the stacked ``bmm`` layer through autograd and with its hand-written
  backward, ``torch.func.vmap`` over a matmul LSTM cell, and ``vmap`` over ``nn.LSTM``
  with ``stack_module_state`` (no batching rule for ``aten::lstm``: reported, not timed);
* mixed precision (bfloat16, and float16 on CUDA): speed-up over float32 and the change
  in held-out balanced accuracy and in probabilities;
* the projected wall time of the study's ``paper`` preset on this device: the same
  estimate as ``skcam study --preset paper --dry-run --device DEVICE
  --member-training MODE`` (:func:`skcam.study.calibrate` times the preset's networks
  on this device, :func:`skcam.study.dry_run` costs every cell, the search by its
  halving schedule). Epochs of early-stopped fits are unknown before the run, so the
  projection is an upper bound (every epoch of ``max_epochs``), also shown at 30
  epochs per cell fit; the search's epochs are its halving resources.

Timings on a shared machine are noisy: the compared implementations are alternated and the
best of ``--rounds`` is reported; compare ratios within one run.
"""

import argparse
import math
import time

import numpy as np
import torch
from _common import LongTable, add_out_argument, forward_flops  # benchmarks/ is on sys.path
from sklearn.metrics import balanced_accuracy_score
from sklearn.pipeline import make_pipeline

from skcam.datasets import simulate_recordings
from skcam.ensemble import BalancedEnsembleClassifier
from skcam.labelling import HorizonLabeller
from skcam.nn import PAPER_PARAMS, LSTMClassifier
from skcam.preprocessing import KinematicFilter, Windower, ZScore
from skcam.study import PRESETS, calibrate, dry_run

K = 15  # members, as the paper
FS = 50.0


#: The figures of this run, written to the results file at the end.
TABLE = LongTable()


def device_peak(device, dtype=torch.float32, n=4096, repeat=10):
    """Best GFLOP/s of an n x n matmul on ``device``."""
    if not device.startswith("cuda"):
        n, repeat = 2048, 5
    a = torch.randn(n, n, device=device, dtype=dtype)
    b = torch.randn(n, n, device=device, dtype=dtype)
    best = math.inf
    for _ in range(repeat + 1):
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        start = time.perf_counter()
        a @ b
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        best = min(best, time.perf_counter() - start)
    return 2 * n**3 / best / 1e9


def study_data():
    """Windows of the default data set as the study's LSTM sees them (1 s, all channels)."""
    recordings = simulate_recordings(random_state=0)
    X, y, _ = HorizonLabeller(horizon=0.0, history=4.0, random_state=0).fit_resample(recordings)
    Xt = make_pipeline(KinematicFilter(), Windower(duration=1.0), ZScore()).fit_transform(X)
    return Xt.astype(np.float32), y


def subset(X, y, n_pos, n_neg, seed=0):
    """``n_pos`` positives and ``n_neg`` negatives (each member then gets 2 * n_pos)."""
    rng = np.random.default_rng(seed)
    pos = rng.choice(np.flatnonzero(y == 1), size=min(n_pos, int(y.sum())), replace=False)
    neg = rng.choice(np.flatnonzero(y == 0), size=n_neg, replace=False)
    idx = np.sort(np.concatenate([pos, neg]))
    return X[idx], y[idx]


def fit_ensemble(params, X, y, mode, epochs, precision="float32"):
    ens = BalancedEnsembleClassifier(
        LSTMClassifier(**{**params, "max_epochs": epochs, "early_stopping": False,
                          "precision": precision}),
        n_estimators=K, random_state=0, member_training=mode,
    )
    start = time.perf_counter()
    ens.fit(X, y)
    return ens, time.perf_counter() - start


def member_epoch(name, params, X, y, epochs, peak, rounds):
    """Sequential vs batched member-epoch time of a k = 15 ensemble (alternated, best of
    ``rounds``), and GFLOP/s."""
    windows = 2 * int(y.sum())
    gflop = 3 * forward_flops(X.shape[2], params["hidden_sizes"], X.shape[1]) * windows / 1e9
    times = {"sequential": math.inf, "batched": math.inf}
    for _ in range(rounds):
        for mode in times:
            _, seconds = fit_ensemble(params, X, y, mode, epochs)
            times[mode] = min(times[mode], seconds / (K * epochs))
    print(f"{name}: k = {K} members x {windows} windows x {X.shape[1]} steps x "
          f"{X.shape[2]} channels, {epochs} epoch(s), float32, best of {rounds}")
    for mode, t in times.items():
        print(f"  {mode:10s} {t * 1e3:9.1f} ms per member-epoch  {gflop / t:8.1f} GFLOP/s = "
              f"{gflop / t / peak:6.1%} of the float32 matmul peak")
    print(f"  batched / sequential speed: {times['sequential'] / times['batched']:.2f}x  "
          f"({gflop:.3f} GFLOP per member-epoch)")
    part = f"{name}, k = {K}, {windows} windows per member"
    for mode, t in times.items():
        TABLE.add(part, f"{mode}, per member-epoch", t * 1e3, "ms", 1)
        TABLE.add(part, f"{mode}, share of the float32 matmul peak", gflop / t / peak,
                  "fraction")
    TABLE.add(part, "batched / sequential speed", times["sequential"] / times["batched"],
              "ratio", 2)
    return times


def mixed_precision(params, X, y, X_test, y_test, epochs, precisions, rounds):
    """Speed-up and accuracy change of mixed precision, sequential and batched (precisions
    alternated, best time of ``rounds``)."""
    print(f"Mixed precision, default network, k = {K}, {epochs} epoch(s), "
          f"{2 * int(y.sum())} windows per member, {len(y_test)} held-out windows, "
          f"best of {rounds}:")
    for mode in ("sequential", "batched"):
        fits, best = {}, {}
        for _ in range(rounds):
            for precision in ["float32", *precisions]:
                fits[precision], t = fit_ensemble(params, X, y, mode, epochs, precision)
                best[precision] = min(best.get(precision, math.inf), t)
        ref, t_ref = fits["float32"], best["float32"]
        p_ref = ref.predict_proba(X_test)[:, 1]
        acc_ref = balanced_accuracy_score(y_test, ref.predict(X_test))
        print(f"  {mode:10s} float32   {t_ref:7.2f} s  balanced accuracy {acc_ref:.3f}")
        part = f"mixed precision, default network, {mode} members"
        TABLE.add(part, "float32 fit", t_ref, "s", 2)
        TABLE.add(part, "float32 balanced accuracy", acc_ref)
        for precision in precisions:
            ens, t = fits[precision], best[precision]
            acc = balanced_accuracy_score(y_test, ens.predict(X_test))
            member_p = np.mean([np.abs(a.predict_proba(X_test)[:, 1]
                                       - b.predict_proba(X_test)[:, 1]).max()
                                for a, b in zip(ref.estimators_, ens.estimators_,
                                                strict=True)])
            votes = np.abs(ens.predict_proba(X_test)[:, 1] - p_ref).max()
            print(f"  {mode:10s} {precision:9s} {t:7.2f} s  speed-up {t_ref / t:5.2f}x  "
                  f"balanced accuracy {acc:.3f} ({acc - acc_ref:+.3f})  "
                  f"member max|dp| {member_p:.4f}  vote-fraction max|d| {votes:.3f}")
            TABLE.add(part, f"{precision} speed-up over float32", t_ref / t, "ratio", 2)
            TABLE.add(part, f"{precision} balanced accuracy change", acc - acc_ref)


def _cell_loop(x, w_ih, w_hh, b_ih, b_hh):
    """One member's LSTM layer written with plain matrix products (for ``vmap``)."""
    n, t, _ = x.shape
    hidden = w_hh.shape[1]
    gates_x = (x.reshape(n * t, -1) @ w_ih.T + b_ih + b_hh).reshape(n, t, 4 * hidden)
    h = x.new_zeros(n, hidden)
    c = x.new_zeros(n, hidden)
    for gx in gates_x.unbind(1):
        i, f, g, o = (gx + h @ w_hh.T).chunk(4, dim=1)
        c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
        h = torch.sigmoid(o) * torch.tanh(c)
    return h


def _layer_candidates(lstms, x):
    """The implementations compared by :func:`implementations`, as callables."""
    from torch.func import functional_call, stack_module_state, vmap

    from skcam.nn import _stacked  # the two paths of StackedLSTMNetwork

    params, _ = stack_module_state(lstms)
    w = [params[f"{name}_l0"].detach().requires_grad_()
         for name in ("weight_ih", "weight_hh", "bias_ih", "bias_hh")]

    def sequential():
        for i, lstm in enumerate(lstms):
            lstm(x[i])[0][:, -1].sum().backward()

    def vmap_lstm():
        def one(p, xi):
            return functional_call(lstms[0], p, (xi,))[0]
        vmap(one)(params, x).sum().backward()

    return {
        "nn.LSTM, members in turn": sequential,
        "stacked bmm, autograd": lambda: _stacked._lstm_autograd(x, *w, True).sum().backward(),
        "stacked bmm, hand-written backward": lambda: _stacked._StackedLSTMLayer.apply(
            x, *w, True).sum().backward(),
        "vmap over a matmul cell": lambda: vmap(_cell_loop)(x, *w).sum().backward(),
        "vmap over nn.LSTM (stack_module_state)": vmap_lstm,
    }


def implementations(device, n=64, t=50, c=21, rounds=3):
    """Forward + backward of one LSTM layer for k = 15 members, by implementation."""
    print(f"One LSTM layer, k = {K} members x {n} windows x {t} steps x {c} channels, "
          f"forward + backward (best of {rounds}):")
    for hidden in (32, 300):
        lstms = [torch.nn.LSTM(c, hidden, batch_first=True).to(device) for _ in range(K)]
        candidates = _layer_candidates(lstms, torch.randn(K, n, t, c, device=device))
        best = {}
        for _ in range(rounds):
            for name, fn in candidates.items():
                if best.get(name) == "unsupported":
                    continue
                try:
                    start = time.perf_counter()
                    fn()
                    if device.startswith("cuda"):
                        torch.cuda.synchronize()
                    best[name] = min(best.get(name, math.inf), time.perf_counter() - start)
                except RuntimeError as exc:
                    best[name] = "unsupported"
                    print(f"  {hidden:4d} units  {name}: {str(exc).splitlines()[0]}")
        ref = best["nn.LSTM, members in turn"]
        for name, value in best.items():
            if value != "unsupported":
                print(f"  {hidden:4d} units  {name:38s} {value * 1e3:9.1f} ms  "
                      f"speed vs nn.LSTM in turn {ref / value:5.2f}x")


def projection(device, peaks, budget):
    """The paper preset's projected wall time on this device, by the package's own dry run:
    :func:`skcam.study.calibrate` times the preset's networks here (sequential members, and
    k = 15 batched), :func:`skcam.study.dry_run` costs every cell at those rates."""
    base = PRESETS["paper"].replace(device=device)
    nominal = dry_run(config=base)  # seconds at the fixed 100 GFLOP/s: FLOPs / 1e11
    lstm = [i for i, p in enumerate(nominal) if "LSTM" in p["network"]
            or "candidates" in p["network"]]
    flops = sum(nominal[i]["seconds"] for i in lstm) * 1e11
    search = sum(nominal[i]["seconds"] for i in lstm if nominal[i]["experiment"] == "search")
    print(f"Paper preset projection ({len(nominal)} cells, {len(lstm)} with LSTMs; upper "
          f"bound: every epoch of max_epochs = {PAPER_PARAMS['max_epochs']} runs, the "
          f"search's halving resources): {flops / 1e15:.0f} PFLOP of LSTM training, "
          f"{search * 1e11 / flops:.0%} of it the search")
    flops30 = search * 1e11 + (flops - search * 1e11) * 30 / PAPER_PARAMS["max_epochs"]
    print(f"  {flops30 / 1e15:.0f} PFLOP if early stopping ends the cells' fits at 30 epochs")
    for name, peak in peaks.items():
        print(f"  floor at 100 % of the {name} matmul peak ({peak:.0f} GFLOP/s): "
              f"{flops / (peak * 1e9) / 3600:.1f} h (upper bound), "
              f"{flops30 / (peak * 1e9) / 3600:.1f} h (30 epochs)")
    for mode in ("sequential", "batched"):
        config = base.replace(member_training=mode)
        throughput = calibrate(config, budget=budget)
        print("  " + str(throughput).replace("\n", "\n  "))
        plan = dry_run(config=config, throughput=throughput)
        total = sum(p["seconds"] for p in plan if math.isfinite(p["seconds"]))
        found = sum(p["seconds"] for p in plan if p["experiment"] == "search")
        at30 = found + (total - found) * 30 / PAPER_PARAMS["max_epochs"]
        by = {}
        for p in plan:
            by[p["experiment"]] = by.get(p["experiment"], 0.0) + p["seconds"]
        print(f"  {mode:10s} projected: " + ", ".join(f"{k} {v / 3600:.1f} h"
                                                    for k, v in by.items()))
        print(f"  {mode:10s} total {total / 3600:.1f} h = {total / 86400:.2f} days (upper "
              f"bound); {at30 / 3600:.1f} h if early stopping ends the cells' fits at 30 "
              "epochs")
        part = f"paper preset projection on {device}, {mode} members"
        TABLE.add(part, "all epochs run (upper bound)", total / 3600, "h", 1)
        TABLE.add(part, "fits end at 30 epochs", at30 / 3600, "h", 1)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="auto", help="auto, cpu or cuda")
    parser.add_argument("--threads", type=int, default=1, help="torch threads on the CPU")
    parser.add_argument("--positives", type=int, default=None,
                        help="positives per member (member windows = 2x); default all on "
                             "CUDA, 48 on the CPU")
    parser.add_argument("--paper-positives", type=int, default=None,
                        help="positives per member for the paper network (CPU: 8)")
    parser.add_argument("--epochs", type=int, default=None, help="default: 3 CUDA, 2 CPU")
    parser.add_argument("--rounds", type=int, default=2,
                        help="alternated repetitions of the default-network timings (best of)")
    parser.add_argument("--paper-rounds", type=int, default=None, help="default: 2 CUDA, 1 CPU")
    parser.add_argument("--no-projection", action="store_true")
    parser.add_argument("--calibration-seconds", type=float, default=None,
                        help="seconds of calibration per training mode for the projection "
                             "(default: 30 CUDA, 10 CPU)")
    add_out_argument(parser, "bench_batched")
    args = parser.parse_args(argv)
    device = "cuda" if args.device == "auto" and torch.cuda.is_available() else (
        "cpu" if args.device == "auto" else args.device)
    cuda = device.startswith("cuda")
    torch.set_num_threads(args.threads)
    if cuda:
        torch.backends.cuda.matmul.allow_tf32 = False  # float32 means float32
        torch.backends.cudnn.allow_tf32 = False
    epochs = args.epochs or (3 if cuda else 2)
    X, y = study_data()
    n_all = int(y.sum())
    n_pos = args.positives or (n_all // 2 if cuda else 48)  # the pool is half the windows
    n_paper = args.paper_positives or (n_all // 2 if cuda else 8)
    name = torch.cuda.get_device_name(device) if cuda else f"CPU, {args.threads} thread(s)"
    peak = device_peak(device)
    peaks = {"float32": peak}
    if cuda:
        peaks.update(bfloat16=device_peak(device, torch.bfloat16),
                     float16=device_peak(device, torch.float16))
    print(f"device: {device} ({name}); torch {torch.__version__}")
    print("matmul peak: " + ", ".join(f"{k} {v:.0f} GFLOP/s" for k, v in peaks.items()))
    print(f"data: {len(y)} windows of {X.shape[1]} steps x {X.shape[2]} channels, "
          f"{n_all} positives")
    base = {"device": device, "n_threads": None}
    rng = np.random.default_rng(0)
    train = rng.random(len(y)) < 0.5  # random halves: members' pool, held-out windows
    (X, y), (X_test, y_test) = (X[train], y[train]), (X[~train], y[~train])
    Xd, yd = subset(X, y, n_pos, 4 * n_pos)
    fit_ensemble({**LSTMClassifier().get_params(), **base}, Xd[:60], yd[:60], "batched", 1)
    fit_ensemble({**LSTMClassifier().get_params(), **base}, Xd[:60], yd[:60], "sequential", 1)
    member_epoch("Default LSTMClassifier (32 units)",
                 {**LSTMClassifier().get_params(), **base}, Xd, yd, epochs, peak, args.rounds)
    implementations(device)
    Xp, yp = subset(X, y, n_paper, 4 * n_paper)
    paper_epochs = epochs if cuda else 1
    member_epoch("LSTMClassifier.paper() (1100 -> 300 units)",
                 {**LSTMClassifier.paper().get_params(), **base}, Xp, yp, paper_epochs, peak,
                 args.paper_rounds or (2 if cuda else 1))
    Xt, yt = subset(X_test, y_test, 300, 300, seed=2)
    mixed_precision({**LSTMClassifier().get_params(), **base}, Xd, yd, Xt, yt,
                    max(epochs, 3), ["bfloat16", "float16"] if cuda else ["bfloat16"],
                    args.rounds)
    if not args.no_projection:
        projection(device, peaks, args.calibration_seconds or (30.0 if cuda else 10.0))
    TABLE.write(args.out, device=device, device_name=name, peaks_gflops=peaks,
                settings={k: v for k, v in vars(args).items() if k != "out"},
                notes="best of the alternated rounds; read ratios within the run")


if __name__ == "__main__":
    main()
