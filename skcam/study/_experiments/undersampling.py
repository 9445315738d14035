"""Under-sampling ratios of the ensemble's members."""

from .._figures import plot_metrics
from .._report import ceiling_note, metric_table
from ._common import (
    LSTMExperiment,
    evaluate,
    grouped_splits,
    network_text,
    pipeline,
    seeded,
)


class Undersampling(LSTMExperiment):
    name = "undersampling"
    title = "Under-sampling ratios"
    help = "majority samples per minority sample in each ensemble member"

    def cells(self, config):
        ratios = sorted({1.0, *map(float, config.undersampling)})
        return seeded(config, [{"model": "lstm", "arch": config.network_name,
                                 "duration": config.duration, "undersampling": r}
                                for r in ratios])

    def run(self, cell, data, config):
        pipe = pipeline("lstm", config, cell["seed"], network=cell["arch"],
                        undersampling=cell["undersampling"])
        return evaluate(pipe, data, grouped_splits(data, config), cell,
                        n_members=config.n_estimators)

    def report(self, frame, ctx):
        levels = sorted(frame.undersampling.unique())
        fig = plot_metrics(frame, "undersampling", ctx.out, "undersampling",
                           xlabel="majority windows per minority window in each member")
        return [("Under-sampling ratios", [
            f"Network: {network_text(ctx.config, frame.arch.iloc[0])}.",
            f"![under-sampling]({fig})",
            metric_table(frame, "undersampling", levels, "metric \\ ratio"),
            ceiling_note(frame)])]
