"""Feature ablation: each feature group left out."""

from ...preprocessing import FEATURES
from .._figures import plot_metrics
from .._report import ceiling_note, metric_table, stats_block
from ._common import (
    ALL,
    LSTMExperiment,
    evaluate,
    grouped_splits,
    network_text,
    pipeline,
    seeded,
)


class Ablation(LSTMExperiment):
    name = "ablation"
    title = "Feature ablation"
    help = "the preset's network with all features and with each feature group left out"

    def cells(self, config):
        sets = [ALL] + ["+".join(f for f in FEATURES if f != drop) for drop in FEATURES]
        return seeded(config, [{"model": "lstm", "arch": config.network_name,
                                 "duration": config.duration, "features": s} for s in sets])

    def run(self, cell, data, config):
        pipe = pipeline("lstm", config, cell["seed"], network=cell["arch"],
                        features=cell["features"])
        return evaluate(pipe, data, grouped_splits(data, config), cell,
                        n_members=config.n_estimators)

    def report(self, frame, ctx):
        frame = frame.assign(kept=frame.features.map(
            lambda f: "all" if f == ALL else f.replace("+", " + ")))
        levels = list(dict.fromkeys(frame.kept))
        fig = plot_metrics(frame, "kept", ctx.out, "ablation", xlabel="features kept",
                           categorical=True)
        return [("Feature ablation (features kept)", [
            f"Network: {network_text(ctx.config, frame.arch.iloc[0])}.",
            f"![feature ablation]({fig})", metric_table(frame, "kept", levels,
                                                      "metric \\ features kept"),
            ceiling_note(frame), stats_block(frame, "kept", "features")])]
