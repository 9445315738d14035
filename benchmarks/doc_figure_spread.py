"""How far the quickstart page's trained figures move when training changes, not the data.

A CPU with other kernels (AVX2 instead of AVX-512, another oneDNN path) rounds the
LSTM's sums in another order; twenty epochs grow those last-bit differences into
another trained model, as a different seed does. So the spread of the page's figures
over training seeds, on the page's own data and held-out windows, bounds what another
CPU can print. This script refits the quickstart pipeline (docs/quickstart.rst) with
``BalancedEnsembleClassifier(random_state=s)`` for ``--seeds`` seeds and prints the mean
and standard deviation of accuracy, TPR, TNR and the confusion-matrix cells; the page's
doctest tolerance is derived from them (tests/test_docs.py, TRAINED_TOLERANCE).

    python benchmarks/doc_figure_spread.py --seeds 10

Writes ``benchmarks/results/doc_figure_spread.json``.
"""

import argparse
import json
import platform
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import sklearn
import torch
from sklearn.metrics import accuracy_score
from sklearn.model_selection import GroupShuffleSplit
from sklearn.pipeline import make_pipeline

import skcam
from skcam import (
    BalancedEnsembleClassifier,
    HorizonLabeller,
    KinematicFilter,
    LSTMClassifier,
    Windower,
    ZScore,
    confusion_table,
    simulate_recordings,
    true_negative_rate,
    true_positive_rate,
)
from skcam.model_selection import balanced_subset

RESULTS = Path(__file__).resolve().parent / "results" / "doc_figure_spread.json"


def quickstart_figures(seed, X, y, train, balanced):
    """The page's pipeline fitted with ensemble seed ``seed``: its printed figures."""
    lstm = LSTMClassifier(hidden_sizes=(32,), lr=1e-2, max_epochs=20, early_stopping=False,
                          n_threads=1)
    pipe = make_pipeline(KinematicFilter(fs=50.0), Windower(duration=1.0, fs=50.0), ZScore(),
                         BalancedEnsembleClassifier(lstm, n_estimators=5, random_state=seed))
    pipe.fit(X[train], y[train])
    y_true, y_pred = y[balanced], pipe.predict(X[balanced])
    return {"accuracy": accuracy_score(y_true, y_pred),
            "TPR": true_positive_rate(y_true, y_pred),
            "TNR": true_negative_rate(y_true, y_pred),
            "cells": confusion_table(y_true, y_pred).ravel().tolist()}


def machine():
    cpu = next((line.split(":", 1)[1].strip() for line in
                Path("/proc/cpuinfo").read_text().splitlines()
                if line.startswith("model name")), platform.processor())
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    return {"cpu": cpu, "cores": len(__import__("os").sched_getaffinity(0)),
            "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
            "load": load}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    args = parser.parse_args(argv)
    recordings = simulate_recordings(random_state=0)
    X, y, groups = HorizonLabeller(horizon=0.0, history=2.0, negatives_per_positive=10,
                                   random_state=0).fit_resample(recordings)
    train, test = next(GroupShuffleSplit(n_splits=1, test_size=2, random_state=0)
                       .split(X, y, groups))
    balanced = test[balanced_subset(y[test], random_state=0)]
    start = time.perf_counter()
    rows = []
    for seed in range(args.seeds):
        rows.append(quickstart_figures(seed, X, y, train, balanced))
        r = rows[-1]
        print(f"seed {seed}: accuracy {r['accuracy']:.3f}  TPR {r['TPR']:.3f}  "
              f"TNR {r['TNR']:.3f}  cells {r['cells']}", flush=True)
    summary = {}
    for key in ("accuracy", "TPR", "TNR"):
        v = np.array([r[key] for r in rows])
        summary[key] = {"mean": float(v.mean()), "sd": float(v.std(ddof=1)),
                        "min": float(v.min()), "max": float(v.max())}
    cells = np.array([r["cells"] for r in rows], dtype=float)
    summary["cells"] = {"mean": cells.mean(axis=0).tolist(),
                        "sd": cells.std(axis=0, ddof=1).tolist()}
    for key in ("accuracy", "TPR", "TNR"):
        s = summary[key]
        print(f"{key}: mean {s['mean']:.3f}  sd {s['sd']:.3f}  range {s['min']:.3f}-"
              f"{s['max']:.3f}")
    print(f"cells: mean {np.round(cells.mean(axis=0), 1).tolist()}  sd "
          f"{np.round(cells.std(axis=0, ddof=1), 1).tolist()}")
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps({
        "command": "python benchmarks/doc_figure_spread.py " + " ".join(
            argv if argv is not None else sys.argv[1:]),
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "versions": {"skcam": skcam.__version__, "torch": torch.__version__,
                     "sklearn": sklearn.__version__, "numpy": np.__version__},
        "machine": machine(), "n_test_windows": int(len(balanced)),
        "seconds": round(time.perf_counter() - start, 1),
        "seeds": rows, "summary": summary}, indent=1) + "\n")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
