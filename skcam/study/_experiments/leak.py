"""The leak, crossed: camera start, onsets, differences and filtering."""

from .._figures import label, plot_metrics
from .._registry import Experiment
from .._report import ceiling_note, msd
from ._common import evaluate, grouped_splits, n_windows, pipeline
from ._cost import model_seconds, scenario_seconds


class Leak(Experiment):
    name = "leak"
    title = "The leak, crossed"
    help = ("camera start (abrupt/smooth) x onsets (exact/detected) x velocity "
            "(central/backward differences) x filtering (whole-recording zero-phase, "
            "per-window zero-phase, causal) at horizons 0 and 0.25 s, on the negative control "
            "and the default coupling, with a logistic-regression ensemble on window "
            "summaries; each seed simulates new recordings")
    defaults = {"seeds": (0, 1, 2), "horizons": (0.0, 0.25), "couplings": (0.0, 1.0),
                "model": "logreg_ensemble", "camera_starts": ("abrupt", "smooth"),
                "onsets": ("exact", "detected"), "derivatives": ("central", "backward"),
                "filterings": ("recording", "window", "causal")}

    def cells(self, config):
        p = self.params(config)
        return [{"model": p["model"], "duration": config.duration, "coupling": c,
                 "horizon": h, "camera_start": cs, "onsets": o, "derivative": dv,
                 "filtering": f, "seed": s}
                for s in p["seeds"] for c in p["couplings"] for h in p["horizons"]
                for cs in p["camera_starts"] for o in p["onsets"]
                for dv in p["derivatives"] for f in p["filterings"]]

    def describe(self, cell, config, sizes=None):
        # the model's folds, and the cell's share of simulating, labelling and filtering
        # its scenario (each seed simulates new recordings)
        n = n_windows(sizes)
        return label(cell["model"]), (model_seconds(cell["model"], n, config.n_splits)
                                      + scenario_seconds(n))

    def data(self, cell, store):
        return store.get(horizon=cell["horizon"], coupling=cell["coupling"],
                         onsets=cell["onsets"], camera_start=cell["camera_start"],
                         filtering=cell["filtering"], derivative=cell["derivative"],
                         data_seed=cell["seed"])

    def run(self, cell, data, config):
        pipe = pipeline(cell["model"], config, cell["seed"], filtering=cell["filtering"],
                        derivative=cell["derivative"])
        return evaluate(pipe, data, grouped_splits(data, config), cell,
                        n_members=config.n_estimators)

    def report(self, frame, ctx):
        frame = frame.assign(
            processing=frame.filtering.map(label) + ", " + frame.derivative.map(
                lambda d: f"{d} diff."),
            scenario=frame.camera_start.map(label) + ", " + frame.onsets.map(label))
        order = [(f, d) for f in ("recording", "window", "causal")
                 for d in ("central", "backward")
                 if ((frame.filtering == f) & (frame.derivative == d)).any()]
        figs, blocks = [], []
        for (coupling, horizon), g in frame.groupby(["coupling", "horizon"]):
            stem = f"leak_c{coupling:g}_h{horizon:g}".replace(".", "p")
            figs.append(plot_metrics(
                g, "scenario", ctx.out, stem, series="processing", xlabel="",
                metrics=("accuracy",), categorical=True,
                title=f"coupling {coupling:g}, horizon {horizon:g} s"))
        head = " | ".join(f"{label(f)}, {d} diff." for f, d in order)
        lines = [f"| coupling | horizon (s) | camera start | onsets | {head} | Bayes ceiling |",
                 "|---" * (len(order) + 5) + "|"]
        for (coupling, horizon, cs, o), g in frame.groupby(
                ["coupling", "horizon", "camera_start", "onsets"]):
            cells = [msd(g[(g.filtering == f) & (g.derivative == d)]["accuracy"])
                     for f, d in order]
            lines.append(f"| {coupling:g} | {horizon:g} | {cs} | {o} | " + " | ".join(cells)
                         + f" | {msd(g['ceiling'])} |")
        seeds = sorted(frame.seed.unique())
        blocks += [
            f"Balanced accuracy of a {ctx.config.n_estimators}-member "
            f"{label(frame.model.iloc[0])} on window summaries (surgeon-grouped "
            f"{ctx.config.n_splits}-fold cross-validation), mean ± sd over {len(seeds)} "
            "seeds, each a new simulated data set. At coupling 0 (the negative control) "
            "camera timing carries no information, so anything above chance there is a "
            "leak of the camera movement into the window before it. *Whole-recording* "
            "filtering runs over each recording before cutting windows (the paper's "
            "protocol); *per-window* filtering inside each window (skcam's default); "
            "*causal* runs a forward-only filter over the whole recording. Central "
            "differences use the next sample, backward differences do not.",
            *[f"![leak]({f})" for f in figs], "\n".join(lines), ceiling_note(frame)]
        return [("The leak, crossed (simulated data)", blocks)]
