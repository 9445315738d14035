"""``skcam predict``: probability traces, alarms and plots of new recordings."""

from pathlib import Path

from ._common import (
    add_data_options,
    add_key,
    check_data,
    column_map,
    load_model,
    model_arms,
    read_data,
)


def add_parser(sub, parents):
    p_predict = sub.add_parser(
        "predict", help="probability traces, alarms and plots of new recordings",
        parents=parents,
        description="Run a model file over recordings: per recording a table (time, "
                    "probability, calibrated probability, alarm, camera moving) and a plot "
                    "of the trace; a summary of the event-level scores where the camera "
                    "movements are known.")
    p_predict.add_argument("model", metavar="MODEL.skcam", help="a file written by skcam fit")
    add_data_options(p_predict)
    p_predict.add_argument("--out", required=True, metavar="DIR", help="output folder")
    add_key(p_predict)
    p_predict.add_argument("--format", choices=("csv", "parquet"), default="csv",
                           help="table format (default csv)")
    p_predict.add_argument("--plot", choices=("png", "svg", "none"), default="png",
                           help="plot format (default png)")
    p_predict.add_argument("--quiet", action="store_true", help="no progress output")
    return p_predict


def _check_out_dir(out):
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} exists and is not a folder.")
    if not out.exists() and not out.parent.is_dir():
        raise ValueError(f"--out {str(out)!r}: the folder {str(out.parent)!r} does not exist.")
    return out


def _safe_stem(name):
    import re

    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "recording"


def run(args, argv):
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):  # a controller's core: no OpenMP/BLAS oversubscription
        return _predict(args)


def _predict(args):
    import numpy as np

    from ..metrics import event_scores, plot_probability_trace, pool_event_scores

    mapping = column_map(args.column_map)
    kinds = check_data(args, need_surgeons=False)
    out = _check_out_dir(args.out)
    model, _ = load_model(args)
    model_arms(args, model)
    recordings = read_data(args, kinds, mapping,
                            None if args.quiet else (lambda *a: print(*a, flush=True)))
    out.mkdir(exist_ok=True)
    if args.plot != "none":
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    import pandas as pd

    rows, scored = [], []
    lead = tuple(model.policy.lead_window) if model.policy is not None else (0.25, 1.0)
    for rec in recordings:
        trace = model.predict_recording(rec)
        table = {"time": trace.time, "probability": trace.proba,
                 "calibrated_probability": trace.calibrated, "alarm": trace.alarm}
        if trace.moving is not None:
            table["camera_moving"] = trace.moving
        stem = _safe_stem(rec.name)
        frame = pd.DataFrame(table)
        if args.format == "parquet":
            frame.to_parquet(out / f"{stem}.parquet", index=False)
        else:
            frame.to_csv(out / f"{stem}.csv", index=False)
        alarms = trace.time[trace.alarm]
        row = {"recording": rec.name, "surgeon": rec.surgeon, "minutes": rec.duration / 60,
               "ticks": int(trace.time.size), "alarms": int(alarms.size)}
        if trace.movements is not None and trace.time.size >= 2:
            s = event_scores(alarms, trace.movements, span=(trace.time[0], trace.time[-1]),
                             lead_window=lead)
            scored.append(s)
            row.update(movements=int(s.n_onsets), anticipated=int(s.n_detected),
                       recall=s.detection_rate, false_alarms=int(s.n_false_alarms),
                       false_alarms_per_minute=s.false_alarms_per_minute,
                       median_lead=s.get("lead_time_median", float("nan")))
        rows.append(row)
        if args.plot != "none" and trace.time.size >= 2:
            ax = plot_probability_trace(
                trace.time, trace.calibrated,
                trace.movements if trace.movements is not None else np.empty((0, 2)),
                threshold=model.policy.threshold_ if model.policy is not None else None,
                alarms=alarms)
            ax.set_title(f"{rec.name}: calibrated probability, camera movements shaded, "
                         "alarms marked", fontsize="small")
            ax.figure.savefig(out / f"{stem}.{args.plot}", dpi=150, bbox_inches="tight")
            plt.close(ax.figure)
    if scored:
        pooled = pool_event_scores(scored)
        rows.append({"recording": "all", "surgeon": "", "minutes": sum(
            r["minutes"] for r in rows), "ticks": sum(r["ticks"] for r in rows),
            "alarms": sum(r["alarms"] for r in rows), "movements": int(pooled.n_onsets),
            "anticipated": int(pooled.n_detected), "recall": pooled.detection_rate,
            "false_alarms": int(pooled.n_false_alarms),
            "false_alarms_per_minute": pooled.false_alarms_per_minute,
            "median_lead": pooled.get("lead_time_median", float("nan"))})
    summary = pd.DataFrame(rows)
    summary.to_csv(out / "summary.csv", index=False)
    with pd.option_context("display.width", 120, "display.max_columns", 20,
                           "display.float_format", "{:.3f}".format):
        print(summary.to_string(index=False))
    print(f"Wrote {len(recordings)} traces ({args.format}"
          + (f" + {args.plot}" if args.plot != "none" else "") + f") and summary.csv to {out}.")
    return summary
