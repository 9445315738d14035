"""The core LSTM experiment: ensemble size, window duration, voting."""

from .._figures import label, plot_metrics
from .._report import ceiling_note, has_ceiling, metric_table, msd, stats_block
from ._common import (
    LSTMExperiment,
    evaluate,
    grouped_splits,
    pipeline,
    seeded,
)


class LSTMCore(LSTMExperiment):
    name = "lstm_core"
    title = "Ensemble size"
    help = ("ensemble size (one fit of the largest ensemble, staged prediction), window "
            "duration across architectures, hard vs soft voting")

    def cells(self, config):
        return seeded(config, [{"model": "lstm", "arch": a, "duration": d}
                                for a in config.architectures for d in config.durations])

    def describe(self, cell, config, sizes=None):
        return super().describe({**cell, "n_members_fit": config.curve_members}, config, sizes)

    def run(self, cell, data, config):
        pipe = pipeline("lstm", config, cell["seed"], network=cell["arch"],
                        duration=cell["duration"], n_estimators=config.curve_members)
        return evaluate(pipe, data, grouped_splits(data, config), cell, staged=True,
                        n_members=config.curve_members)

    def report(self, frame, ctx):
        cfg, out = ctx.config, ctx.out
        arch = next(iter(cfg.architectures))
        hard = frame[frame.voting == "hard"]
        n = cfg.n_estimators
        sub = hard[hard.arch == arch].copy()
        sub["window"] = sub.duration.map(lambda d: f"{d:g} s window")
        fig1 = plot_metrics(sub, "n_members", out, "ensemble_size", series="window",
                            xlabel="ensemble size (members)", metrics=("accuracy",))
        ks = sorted(sub.n_members.dropna().unique())
        lines = ["| duration \\ members | " + " | ".join(str(int(k)) for k in ks) + " |",
                 "|---" * (len(ks) + 1) + "|"]
        for d, g in sub.groupby("duration"):
            lines.append(f"| {d:g} s | " + " | ".join(
                msd(g.loc[g.n_members == k, "accuracy"]) for k in ks) + " |")
        if has_ceiling(sub):
            lines.append("| Bayes ceiling | " + " | ".join(
                msd(sub.loc[sub.n_members == k, "ceiling"]) for k in ks) + " |")
        sections = [(f"Ensemble size ({label(arch)}, balanced accuracy)", [
            f"![accuracy vs ensemble size]({fig1})", "\n".join(lines), ceiling_note(sub)])]
        final = hard[hard.n_members == n]
        durations = sorted(final.duration.unique())
        fig2 = plot_metrics(final, "duration", out, "durations", series="arch",
                            xlabel="window duration (s)")
        blocks = [f"![metrics vs window duration]({fig2})"]
        for a, g in final.groupby("arch"):
            blocks += [f"**{a}** ({n} members)",
                       metric_table(g, "duration", durations, "metric \\ duration (s)")]
        nested = "arch" if final.arch.nunique() > 1 else None
        blocks += ["Effect of duration (ANOVA" + (", seeds nested in architecture" if nested
                                                   else ", seeds as blocks")
                   + "; Holm-corrected post-hoc t-tests):",
                   stats_block(final, "duration", "duration", nested)]
        sections.append(("Window duration", blocks))
        soft = frame[(frame.voting == "soft") & (frame.arch == arch)].assign(
            variant=f"soft vote ({cfg.curve_members} members)")
        rows = [hard[(hard.arch == arch) & (hard.n_members == n)].assign(
                    variant=f"hard vote ({n} members)"), soft,
                hard[(hard.arch == arch) & (hard.n_members == 1)].assign(
                    variant="single under-sampled network")]
        import pandas as pd

        both = pd.concat(rows, ignore_index=True)
        both["duration_s"] = both.duration.map(lambda d: f"{d:g} s")
        fig3 = plot_metrics(both, "variant", out, "voting", series="duration_s",
                            xlabel="", categorical=True)
        table = ["| variant | metric | " + " | ".join(f"{v:g} s" for v in durations) + " |",
                 "|---" * (len(durations) + 2) + "|"]
        for name, g in both.groupby("variant", sort=False):
            for m, lab in (("accuracy", "Accuracy"), ("tpr", "TPR"), ("tnr", "TNR")):
                table.append(f"| {name} | {lab} | " + " | ".join(
                    msd(g.loc[g.duration == v, m]) for v in durations) + " |")
        sections.append((f"Voting and the single network ({label(arch)})",
                         [f"![voting]({fig3})", "\n".join(table), ceiling_note(both)]))
        return sections
