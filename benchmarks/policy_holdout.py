"""Does an alarm policy hold its false-alarm rate on surgeons it never saw?

For each data seed (new simulated surgeons each), ``skcam.workflow.compare_models``
evaluates a model by leave-one-surgeon-out and keeps every held-out trace (each from the
fold's model, which did not see that surgeon). For each target rate (0.5, 1 and 2 false
alarms per minute) and each fold, an ``AlarmPolicy`` is fitted

* on the held-out traces of **every other fold** (cross-fitted: what ``skcam fit``
  deploys, its policy fitted on all folds' traces), or
* on the held-out traces of **one other fold** only (one validation surgeon: the
  practice this replaces),

and scored on the fold's own traces. The false alarms and non-moving minutes are pooled
over folds and seeds; the per-seed rates give the spread. The target is met when the
pooled rate is within +-25 % of the rate asked for.

Writes ``benchmarks/results/policy_holdout.json`` (and ``.csv``) with the command,
versions, machine and date::

    python benchmarks/policy_holdout.py                    # 10 seeds, 5-min recordings
    python benchmarks/policy_holdout.py --seeds 0 1 --duration 180 --out /tmp/p.json
"""

import argparse
import csv
import datetime
import json
import os
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"


def header(argv):
    import sklearn

    import skcam

    return {"command": "python benchmarks/policy_holdout.py " + " ".join(argv),
            "versions": {"skcam": skcam.__version__, "scikit-learn": sklearn.__version__,
                         "numpy": np.__version__, "python": platform.python_version()},
            "machine": {"platform": platform.platform(), "processor": platform.machine(),
                        "cpus": os.cpu_count(),
                        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg")
                        else None},
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(10)))
    parser.add_argument("--model", default="geometry-logreg",
                        help="a model of make_camera_pipeline (default geometry-logreg: fast)")
    parser.add_argument("--duration", type=float, default=300.0,
                        help="seconds per simulated recording (default 300)")
    parser.add_argument("--rates", type=float, nargs="+", default=[0.5, 1.0, 2.0])
    parser.add_argument("--hop", type=int, default=5)
    parser.add_argument("--out", default=str(RESULTS / "policy_holdout.json"))
    args = parser.parse_args(argv)

    from skcam import simulate_recordings
    from skcam.labelling import HorizonLabeller
    from skcam.workflow import compare_models, cross_fitted_policy

    per_seed = []
    t0 = time.perf_counter()
    for seed in args.seeds:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            recs = simulate_recordings(duration=args.duration, random_state=seed)
            comparison = compare_models(
                recs, args.model, labeller=HorizonLabeller(history=2.0, random_state=seed),
                references=(), hop=args.hop, policy_rate=None, random_state=seed)
        folds = comparison.fold_traces[args.model]
        for rate in args.rates:
            for fit_on in ("other folds", "next fold"):
                r = cross_fitted_policy(folds, rate, fit_on=fit_on)
                per_seed.append({"seed": seed, "target_rate": rate, "fit_on": fit_on,
                                 "false_alarms_per_minute": r["false_alarms_per_minute"],
                                 "recall": r["recall"], "n_false_alarms": r["n_false_alarms"],
                                 "non_moving_minutes": r["non_moving_minutes"],
                                 "n_onsets": comparison.n_onsets})
        print(f"seed {seed}: {time.perf_counter() - t0:.0f} s", flush=True)

    rows = []
    for rate in args.rates:
        for fit_on in ("other folds", "next fold"):
            cell = [r for r in per_seed if r["target_rate"] == rate and r["fit_on"] == fit_on]
            pooled = (sum(r["n_false_alarms"] for r in cell)
                      / sum(r["non_moving_minutes"] for r in cell))
            seeds = np.array([r["false_alarms_per_minute"] for r in cell])
            rows.append({"target_rate": rate, "fit_on": fit_on,
                         "pooled_false_alarms_per_minute": round(float(pooled), 4),
                         "ratio_to_target": round(float(pooled / rate), 4),
                         "within_25_percent": bool(abs(pooled / rate - 1) <= 0.25),
                         "per_seed_mean": round(float(seeds.mean()), 4),
                         "per_seed_sd": round(float(seeds.std(ddof=1)), 4)
                         if seeds.size > 1 else None,
                         "per_seed_min": round(float(seeds.min()), 4),
                         "per_seed_max": round(float(seeds.max()), 4),
                         "recall_mean": round(float(np.mean([r["recall"] for r in cell])), 4),
                         "n_seeds": len(cell)})
    result = {**header(argv), "model": args.model, "seconds": round(time.perf_counter() - t0, 1),
              "settings": {"duration": args.duration, "hop": args.hop, "history": 2.0,
                           "horizon": 0.0, "refractory": 2.0, "movement_refractory": 1.0,
                           "lead_window": [0.25, 1.0], "folds": "leave one surgeon out"},
              "rows": rows, "per_seed": per_seed}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    with open(out.with_suffix(".csv"), "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print(f"{'target':>7} {'fitted on':<12} {'pooled FA/min':>14} {'ratio':>6} "
          f"{'per seed mean ± sd [min, max]':>32}")
    for r in rows:
        print(f"{r['target_rate']:>7g} {r['fit_on']:<12} "
              f"{r['pooled_false_alarms_per_minute']:>14.3f} {r['ratio_to_target']:>6.2f} "
              f"{r['per_seed_mean']:>12.2f} ± {r['per_seed_sd'] or 0:.2f} "
              f"[{r['per_seed_min']:.2f}, {r['per_seed_max']:.2f}]")
    print(f"Wrote {out} and {out.with_suffix('.csv')} ({result['seconds']:.0f} s).")
    return result


if __name__ == "__main__":
    main()
