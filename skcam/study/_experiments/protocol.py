"""The paper's protocol against the leak-free one."""

from .._figures import label, plot_metrics
from .._report import ceiling_note, msd
from ._common import (
    LSTMExperiment,
    evaluate,
    grouped_splits,
    matched,
    n_windows,
    paper_splits,
    pipeline,
    seeded,
)
from ._cost import scenario_seconds


class Protocol(LSTMExperiment):
    name = "protocol"
    title = "Protocol"
    help = ("the paper's protocol (whole-recording filtering, random split) against the "
            "leak-free one (per-window filtering, surgeon-grouped folds) on simulated data, "
            "at matched training sizes")

    def cells(self, config):
        cells = []
        for coupling in config.couplings:
            for onsets in ("detected", "exact"):
                models = ("lstm", "logreg_ensemble") if (
                    onsets in config.protocol_lstm_onsets) else ("logreg_ensemble",)
                for filtering in ("window", "recording"):
                    for split in ("grouped", "paper"):
                        for model in models:
                            cells.append({"model": model, "arch": config.network_name,
                                          "duration": config.duration, "coupling": coupling,
                                          "onsets": onsets, "filtering": filtering,
                                          "split": split})
        return seeded(config, cells)

    def describe(self, cell, config, sizes=None):
        # and the cell's share of simulating, labelling and filtering its scenario
        network, seconds = super().describe(cell, config, sizes)
        return network, seconds + scenario_seconds(n_windows(sizes))

    def data(self, cell, store):
        return store.get(coupling=cell["coupling"], onsets=cell["onsets"],
                         filtering=cell["filtering"])

    def run(self, cell, data, config):
        seed = cell["seed"]
        grouped, paper = grouped_splits(data, config), paper_splits(data, seed)
        splits = grouped if cell["split"] == "grouped" else paper
        other = paper if cell["split"] == "grouped" else grouped
        pipe = pipeline(cell["model"], config, seed, network=cell["arch"],
                        filtering=cell["filtering"])
        return evaluate(pipe, data, matched(splits, other, data.y, seed), cell,
                        n_members=config.n_estimators)

    def report(self, frame, ctx):
        frame = frame.assign(
            protocol=frame.filtering.map(label) + ", " + frame.split.map(label),
            scenario=frame.apply(lambda r: f"coupling {r.coupling:g}, {label(r.onsets)}, "
                                           f"{label(r.model)}", axis=1))
        fig = plot_metrics(frame, "scenario", ctx.out, "protocol", series="protocol",
                           xlabel="", metrics=("accuracy",), categorical=True)
        keys = [("window", "grouped"), ("recording", "grouped"), ("window", "paper"),
                ("recording", "paper")]
        head = " | ".join(f"{label(f)}, {label(s)}" for f, s in keys)
        lines = [f"| coupling | onsets | model | {head} | Bayes ceiling | inflation |",
                 "|---" * 9 + "|"]
        for (coupling, onsets, model), g in frame.groupby(["coupling", "onsets", "model"]):
            cells = []
            means = {}
            for f, s in keys:
                v = g[(g.filtering == f) & (g.split == s)]["accuracy"]
                means[(f, s)] = v.mean()
                cells.append(msd(v))
            lines.append(f"| {coupling:g} | {label(onsets)} | {label(model)} | "
                         + " | ".join(cells) + f" | {msd(g['ceiling'])} | "
                         f"{means[('recording', 'paper')] - means[('window', 'grouped')]:+.3f} |")
        return [("The paper's protocol against the leak-free one (simulated data)", [
            "Per-window zero-phase filtering is skcam's default; whole-recording zero-phase "
            "filtering before cutting windows is the paper's. *grouped by surgeon*: "
            f"{ctx.config.n_splits} folds; *paper's random split*: a random 15 % balanced "
            "test set per recording. Both splits train on the same numbers of windows "
            "(each fold's training set is sub-sampled to the smallest of both schemes). "
            "Detected onsets come from the camera trajectory (with smooth camera starts); "
            "exact onsets are the true ones (as from camera-pedal events), with abrupt "
            "starts. *Inflation*: the paper's protocol minus the leak-free one. The leak "
            "experiment below crosses these factors.", f"![protocol]({fig})",
            "\n".join(lines), ceiling_note(frame)])]
