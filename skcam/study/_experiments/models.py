"""The model comparison: every model of the factory, beside the Bayes ceiling."""

import json

import numpy as np

from ..._factory import camera_model_names, make_camera_pipeline
from ...preprocessing import pipeline_context
from .._figures import label, plot_comparison
from .._registry import Experiment
from .._report import POPULATION_NOTE, ceiling_note, msd
from ._common import (
    aliased,
    factory_models,
    fold_rows,
    grouped_splits,
    lstm_cost,
    n_windows,
    pipeline,
    scenario,
)
from ._cost import model_seconds


class Models(Experiment):
    name = "models"
    title = "Model comparison"
    help = ("every model of skcam.make_camera_pipeline (skcam.camera_model_names(), 'best' "
            "counted once) and the tracking rule on the same anchors and surgeon-grouped "
            "folds, mean +- sd over folds and seeds, ROC AUC, fit and predict seconds, beside "
            "the Bayes ceiling, on the study's data and on the negative control (coupling 0)")
    #: ``models``: the names to compare (None: every name of ``camera_model_names()``
    #: but "best", an alias, and those in ``slow``); ``references``: the study's own
    #: models added as reference rows; ``couplings``: None is the study's data, a number
    #: simulates recordings at that coupling (0: the negative control); ``onsets``:
    #: "auto" labels exact onsets where every recording carries them (the simulator's),
    #: so that the ceiling is that of the same anchors, else detected ones.
    defaults = {"models": None, "slow": ("paper",), "references": ("tracking",),
                "couplings": (None, 0.0), "onsets": "auto", "duration": None}

    def models(self, config):
        """The compared model names, in ``camera_model_names()`` order, then references."""
        p = self.params(config)
        names = factory_models()
        # the study labels its data without the recording context (issue 30: not yet), so
        # the models that read one are compared by benchmarks/compare_models.py
        context = [n for n in names if n != "best"
                   and pipeline_context(make_camera_pipeline(n)) is not None]
        chosen = list(p["models"]) if p["models"] is not None else [
            n for n in names if n != "best" and n not in p["slow"] and n not in context]
        unknown = [m for m in chosen if m not in names]
        if unknown:
            raise ValueError(f"Unknown models {unknown} for the model comparison; choose "
                             f"from {names}.")
        if set(chosen) & set(context):
            raise ValueError(f"The study labels without the recording context; "
                             f"{sorted(set(chosen) & set(context))} read one: compare them "
                             "with benchmarks/compare_models.py.")
        return chosen + [r for r in p["references"] if r not in chosen]

    def cells(self, config):
        p = self.params(config)
        return [{"model": m, "coupling": c, "onsets": p["onsets"], "duration": p["duration"],
                 "seed": s} for s in config.seeds for c in p["couplings"]
                for m in self.models(config)]

    def describe(self, cell, config, sizes=None):
        text = camera_model_names().get(cell["model"], label(cell["model"]))
        if cell["model"] != "paper":  # the others: as measured a fold
            return text, model_seconds(aliased(cell["model"]), n_windows(sizes),
                                       config.n_splits)
        n_pos = (sizes or {}).get("n_pos", 0) * (config.n_splits - 1) / config.n_splits
        return text, lstm_cost(config, "paper", 2 * n_pos, cell["duration"] or 1.0, 15,
                               config.n_splits, (sizes or {}).get("throughput"))

    def data(self, cell, store):
        onsets = cell["onsets"]
        if onsets == "auto":
            recs = store.recordings_for(cell["coupling"], camera_start="smooth")
            onsets = "exact" if all("camera_movements" in r.metadata for r in recs) \
                else "detected"
        return store.get(coupling=cell["coupling"], onsets=onsets, camera_start="smooth")

    def run(self, cell, data, config):
        pipe = pipeline(cell["model"], config, cell["seed"], duration=cell["duration"],
                        fs=data.labeller.fs_)
        # runs.csv says which onsets "auto" labelled
        onsets = "exact" if data.labeller.movements == "metadata" else "detected"
        return fold_rows(pipe, data, grouped_splits(data, config), {**cell, "onsets": onsets})

    def report(self, frame, ctx):
        import pandas as pd

        detail = frame.detail.map(json.loads)
        frame = frame.assign(
            fold=detail.map(lambda d: d["fold"]), auc=detail.map(lambda d: d["auc"]),
            predict_seconds=detail.map(lambda d: d["predict_seconds"]),
            ceiling_auc=detail.map(lambda d: d.get("ceiling_auc", np.nan)).astype(float),
            population_ceiling=detail.map(
                lambda d: d.get("population_ceiling", np.nan)).astype(float),
            population_ceiling_auc=detail.map(
                lambda d: d.get("population_ceiling_auc", np.nan)).astype(float),
            fit_seconds=pd.to_numeric(frame.fit_seconds, errors="coerce"),
            data=frame.coupling.map(scenario))
        scenarios = list(dict.fromkeys(frame.data))
        main = frame[frame.data == scenarios[0]]
        order = list(main.groupby("model", sort=False)["accuracy"].mean()
                     .sort_values(ascending=False).index)
        order += [m for m in dict.fromkeys(frame.model) if m not in order]
        folds = frame.drop_duplicates(["data", "fold"])
        ceilings = {d: {"accuracy": g.ceiling.mean(), "auc": g.ceiling_auc.mean()}
                    for d, g in folds.groupby("data", sort=False)}
        frame = frame.assign(model=pd.Categorical(frame.model, categories=order))
        fig = plot_comparison(frame.sort_values("model"), ctx.out, "models", x="model",
                              series="data", ceilings=ceilings, series_levels=scenarios)
        lines = ["| data | model | balanced accuracy | TPR | TNR | ROC AUC | fit s / fold | "
                 "predict s / fold |", "|---" * 8 + "|"]
        for d in scenarios:
            g = frame[frame.data == d]
            c = folds[folds.data == d]
            if np.isfinite(c.ceiling.astype(float)).any():
                lines.append(f"| {d} | **Bayes ceiling** | {msd(c.ceiling)} | | | "
                             f"{msd(c.ceiling_auc)} | | |")
            if np.isfinite(c.population_ceiling).any():  # simulator version 3 data
                lines.append(f"| {d} | **population ceiling** | {msd(c.population_ceiling)} "
                             f"| | | {msd(c.population_ceiling_auc)} | | |")
            for m in order:
                r = g[g.model == m]
                if r.empty:
                    continue
                lines.append(
                    f"| {d} | {label(m)} | {msd(r.accuracy)} | {msd(r.tpr)} | {msd(r.tnr)} | "
                    f"{msd(r.auc)} | {r.fit_seconds.mean():.2f} | "
                    f"{r.predict_seconds.mean():.2f} |")
        names = camera_model_names()
        described = "\n".join(f"- `{m}`: {names[m]}" for m in order if m in names)
        n_pos = frame.groupby("data", sort=False).n_test_pos.mean()
        n_neg = frame.groupby("data", sort=False).n_test_neg.mean()
        # balanced accuracy at chance: (TPR + TNR) / 2 of two binomial proportions at 0.5
        half = {d: 1.96 * np.sqrt(0.25 / n_pos[d] + 0.25 / n_neg[d]) / 2 for d in scenarios}
        chance = "; ".join(f"{d}: 0.5 ± {half[d]:.3f}" for d in scenarios)
        seeds = sorted(frame.seed.unique())
        return [("Model comparison (every factory model, same anchors and folds)", [
            f"Each model is `skcam.make_camera_pipeline(name, fs, duration, random_state=seed)` "
            f"refitted on each training fold ({ctx.config.n_splits} folds grouped by surgeon: "
            "leave-one-surgeon-out when there are as many folds as surgeons) and scored on "
            f"the held-out surgeons' anchors; cells are mean ± sd over folds and {len(seeds)} "
            "seed(s) (the seeds vary the models' randomness, not the data or the folds). "
            "*ROC AUC* is that of `predict_proba`; seconds are per fold on one thread, "
            "including the model's own filtering and features. *Coupling 0* is the negative "
            "control: simulated recordings whose camera timing is independent of the "
            "instruments, where every model should be within chance (95 % interval of one "
            f"fold's balanced accuracy: {chance}). The tracking rule (`TrackingRule`, the "
            "reactive dead-zone rule) is a reference row. Error bars: ± 1 sd over folds and "
            "seeds; dotted lines: the Bayes ceiling of each data set.",
            f"![model comparison]({fig})", "\n".join(lines),
            f"Models (`skcam.camera_model_names()`; \"best\" is {names['best']}):",
            described, ceiling_note(frame)]
            + ([POPULATION_NOTE] if np.isfinite(frame.population_ceiling).any() else []))]
