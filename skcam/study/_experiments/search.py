"""The hyperparameter search: successive halving over the LSTM grid."""

import json
import time

import numpy as np
from sklearn.model_selection import GroupKFold

from .._data import held_out_ceiling
from .._figures import plot_metrics
from ._common import (
    LSTMExperiment,
    lstm_cost,
    pipeline,
)


class Search(LSTMExperiment):
    name = "search"
    title = "Hyperparameter search"
    help = ("successive-halving search over the LSTM grid with epochs as the resource "
            "(a random sample of the grid when the preset says so); with network='search' "
            "the other experiments use its best candidate")
    stage = 0

    def cells(self, config):
        return [{"model": "lstm", "arch": next(iter(config.architectures)),
                 "seed": config.seeds[0]}]

    def describe(self, cell, config, sizes=None):
        n = config.search_candidates or int(np.prod([len(v) for v in config.grid.values()]))
        lo, hi = config.halving_epochs
        text = f"{n} candidates of the grid, halving from {lo} to {hi} epochs"
        if not sizes:
            return text, float("nan")
        # Successive halving (factor 2): iteration i fits ceil(n / 2**i) candidates for
        # lo * 2**i epochs, for as many iterations as the candidates and the resources
        # both allow (sklearn's arithmetic); every grid size equally often (the
        # survivors are unknown in advance). One member per fit, on each fold.
        n_iter = min(n.bit_length(), (hi // lo).bit_length())
        n_train = 2 * sizes["n_pos"] * (config.n_splits - 1) / config.n_splits
        archs = config.grid.get("hidden_sizes") or [None]
        seconds = sum(
            -(-n // 2**i) / len(archs) * lstm_cost(
                config, cell["arch"], n_train, config.duration, 1, config.n_splits,
                sizes.get("throughput"), hidden_sizes=h, epochs=lo * 2**i)
            for i in range(n_iter) for h in archs)
        return text, seconds

    def run(self, cell, data, config):
        from sklearn.experimental import enable_halving_search_cv  # noqa: F401
        from sklearn.model_selection import HalvingGridSearchCV, HalvingRandomSearchCV

        t0 = time.perf_counter()
        pipe = pipeline("lstm", config, cell["seed"], network=cell["arch"], n_estimators=1)
        grid = {f"clf__estimator__{k}": v for k, v in config.grid.items()}
        lo, hi = config.halving_epochs
        common = dict(resource="clf__estimator__max_epochs", min_resources=lo,
                      max_resources=hi, factor=2, scoring="balanced_accuracy", refit=False,
                      cv=GroupKFold(n_splits=config.n_splits), random_state=0)
        if config.search_candidates:
            search = HalvingRandomSearchCV(pipe, grid, n_candidates=config.search_candidates,
                                           **common)
        else:
            search = HalvingGridSearchCV(pipe, grid, **common)
        search.fit(data.X, data.y, groups=data.groups)
        res = search.cv_results_

        def plain(params):
            return {k.replace("clf__estimator__", ""): (list(v) if isinstance(v, tuple) else v)
                    for k, v in params.items()}

        order = np.argsort(-np.nan_to_num(res["mean_test_score"], nan=-1))
        top = [{"params": plain(res["params"][i]), "epochs": int(res["n_resources"][i]),
                "balanced_accuracy": float(res["mean_test_score"][i]),
                "sd": float(res["std_test_score"][i])} for i in order[:10]]
        detail = {"best_params": plain(search.best_params_), "top": top,
                  "n_candidates": int(search.n_candidates_[0]),
                  "n_iterations": int(search.n_iterations_),
                  "sampled": bool(config.search_candidates)}
        return [{**cell, "voting": "", "n_members": 1, "accuracy": float(search.best_score_),
                 "ceiling": held_out_ceiling(data, np.arange(data.y.size)),
                 "fit_seconds": round(time.perf_counter() - t0, 1),
                 "detail": json.dumps(detail)}]

    def report(self, frame, ctx):
        import pandas as pd

        row = frame.iloc[-1]
        d = json.loads(row["detail"])
        lines = ["| rank | parameters | epochs | balanced accuracy |", "|---|---|---|---|"]
        for i, r in enumerate(d["top"], start=1):
            lines.append(f"| {i} | `{json.dumps(r['params'])}` | {r['epochs']} | "
                         f"{r['balanced_accuracy']:.3f} ± {r['sd']:.3f} |")
        if np.isfinite(row.get("ceiling", np.nan)):
            lines.append(f"| — | Bayes ceiling | — | {row['ceiling']:.3f} |")
        top = pd.DataFrame([{"candidate": f"#{i}", "accuracy": r["balanced_accuracy"],
                             "seed": 0, "ceiling": row.get("ceiling", np.nan)}
                            for i, r in enumerate(d["top"], start=1)])
        fig = plot_metrics(top, "candidate", ctx.out, "search", xlabel="candidate (rank)",
                           metrics=("accuracy",), categorical=True)
        how = ("a random sample of the grid" if d.get("sampled") else "the whole grid")
        return [("Hyperparameter search (successive halving, epochs as resource)", [
            f"{d['n_candidates']} candidates ({how}), {d['n_iterations']} halving rounds, "
            f"{row['fit_seconds']} s. Best: `{json.dumps(d['best_params'])}`. Scores are "
            "the grouped cross-validation's mean ± sd over folds (one seed).",
            f"![search]({fig})", "\n".join(lines)])]
