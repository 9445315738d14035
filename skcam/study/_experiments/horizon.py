"""Advance prediction: the preset's network at each horizon."""

from .._figures import plot_metrics
from .._report import ceiling_note, metric_table, stats_block
from ._common import (
    LSTMExperiment,
    evaluate,
    grouped_splits,
    network_text,
    pipeline,
    seeded,
)


class Horizon(LSTMExperiment):
    name = "horizon"
    title = "Advance prediction"
    help = ("the preset's network at each horizon, on the movements predictable at every "
            "horizon (as the paper)")

    def cells(self, config):
        return seeded(config, [{"model": "lstm", "arch": config.network_name,
                                 "duration": config.duration, "horizon": h}
                                for h in config.horizons])

    def data(self, cell, store):
        return store.get(horizon=cell["horizon"],
                         common_onsets=store.common_onsets(store.config.horizons))

    def run(self, cell, data, config):
        pipe = pipeline("lstm", config, cell["seed"], network=cell["arch"])
        return evaluate(pipe, data, grouped_splits(data, config), cell,
                        n_members=config.n_estimators)

    def report(self, frame, ctx):
        levels = sorted(frame.horizon.unique())
        fig = plot_metrics(frame, "horizon", ctx.out, "horizon",
                           xlabel="prediction horizon (s)")
        ref = frame[frame.horizon == levels[0]]
        rel = ["| metric \\ horizon (s) | " + " | ".join(f"{v:g}" for v in levels[1:]) + " |",
               "|---" * len(levels) + "|"]
        for m, lab in (("accuracy", "Accuracy"), ("tpr", "TPR"), ("tnr", "TNR")):
            base = ref[m].mean()
            rel.append(f"| {lab} | " + " | ".join(
                f"{100 * frame.loc[frame.horizon == v, m].mean() / base:.0f}%"
                for v in levels[1:]) + " |")
        return [("Advance prediction (same movements at every horizon)", [
            f"Network: {network_text(ctx.config, frame.arch.iloc[0])}.",
            f"![metrics vs horizon]({fig})",
            metric_table(frame, "horizon", levels, "metric \\ horizon (s)"),
            ceiling_note(frame), "Relative to imminent prediction (horizon 0):",
            "\n".join(rel), stats_block(frame, "horizon", "horizon")])]
