"""Baselines: the LSTM ensemble against classical models and the tracking rule."""

from .._figures import plot_metrics
from .._report import ceiling_note, metric_table
from ._common import (
    BASELINES,
    LSTMExperiment,
    evaluate,
    grouped_splits,
    network_text,
    pipeline,
    seeded,
)


class Baselines(LSTMExperiment):
    name = "baselines"
    title = "Baselines"
    help = ("the LSTM ensemble against a stratified guess, the tracking rule and the "
            "factory's classical models (window statistics and camera-frame geometry with "
            "logistic regression or gradient boosting, MiniRocket), same anchors and folds")
    defaults = {"models": BASELINES}

    def cells(self, config):
        return seeded(config, [{"model": m, "arch": config.network_name,
                                 "duration": config.duration}
                                for m in self.params(config)["models"]])

    def run(self, cell, data, config):
        pipe = pipeline(cell["model"], config, cell["seed"], network=cell["arch"],
                        duration=cell["duration"], fs=data.labeller.fs_)
        return evaluate(pipe, data, grouped_splits(data, config), cell,
                        n_members=config.n_estimators)

    def report(self, frame, ctx):
        levels = list(dict.fromkeys(frame.model))
        fig = plot_metrics(frame, "model", ctx.out, "baselines", xlabel="model",
                           categorical=True)
        return [("Baselines (same anchors, same grouped splits)", [
            f"LSTM ensemble: {ctx.config.n_estimators} x "
            f"{network_text(ctx.config, frame.arch.iloc[0])}. The other models are "
            "`skcam.make_camera_pipeline`'s of the same name (see the model comparison), "
            "the tracking rule (`TrackingRule` on filtered windows) and a stratified guess.",
            f"![baselines]({fig})",
            metric_table(frame, "model", levels, "metric \\ model"), ceiling_note(frame)])]
