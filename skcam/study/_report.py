"""The study report: one section per registered experiment, tables in the paper's layout."""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._figures import SD_NOTE, label
from ._registry import selected
from ._stats import anova_posthoc, format_anova_table

METRICS = ("accuracy", "tpr", "tnr")
_LABEL = {"accuracy": "Accuracy", "tpr": "TPR", "tnr": "TNR"}
_NUMERIC = ("duration", "horizon", "coupling", "undersampling", "accuracy", "tpr", "tnr",
            "ceiling", "seed")


def load_runs(out):
    """``runs.csv`` of a study folder as a DataFrame (numeric columns parsed)."""
    import pandas as pd

    df = pd.read_csv(Path(out) / "runs.csv", keep_default_na=False, na_values=[""])
    for col in _NUMERIC:
        if col in df:
            df[col] = pd.to_numeric(df[col], errors="coerce")
    df["n_members"] = pd.to_numeric(df["n_members"], errors="coerce").astype("Int64")
    return df


def msd(values):
    """``mean ± sd`` over seeds (the mean alone for one value; — for none)."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return "—"
    sd = values.std(ddof=1) if values.size > 1 else float("nan")
    return f"{values.mean():.3f} ± {sd:.3f}" if np.isfinite(sd) else f"{values.mean():.3f}"


def has_ceiling(df):
    """Whether the rows carry the simulator's Bayes ceiling."""
    return "ceiling" in df and np.isfinite(df["ceiling"].astype(float)).any()


def metric_table(df, column, levels, header):
    """Rows = metrics (and the Bayes ceiling), columns = levels of ``column``."""
    lines = [f"| {header} | " + " | ".join(label(v) for v in levels) + " |",
             "|---" * (len(levels) + 1) + "|"]
    for m in METRICS:
        cells = [msd(df.loc[df[column] == v, m]) for v in levels]
        lines.append(f"| {_LABEL[m]} | " + " | ".join(cells) + " |")
    if has_ceiling(df):
        cells = [msd(df.loc[df[column] == v, "ceiling"]) for v in levels]
        lines.append("| Bayes ceiling (balanced accuracy) | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def stats_block(df, factor, name, nested=None):
    """The paper's ANOVA and Holm post-hoc tests of ``factor`` for each metric."""
    try:
        res = {_LABEL[m]: anova_posthoc(df, m, factor, nested=nested) for m in METRICS}
    except ValueError as exc:
        return f"_Statistics not computed: {exc}_"
    return format_anova_table(res, name)


#: The sentence defining the population ceiling, beside the oracle's (version 3 data).
POPULATION_NOTE = (
    "*Population ceiling*: the same, scored with the probability marginalised over the "
    "population's distribution of surgeon traits "
    "(`skcam.labelling.oracle_scores(..., ceiling=\"population\")`): the mechanisms and "
    "the population known, the held-out surgeon's own traits not — what the best model "
    "trained on other surgeons can reach in expectation. The *Bayes ceiling* above (the "
    "oracle) also knows the surgeon's traits; a model's share of what is reachable is "
    "read against the population ceiling.")


def ceiling_note(df):
    """The sentence stating the Bayes ceiling of the rows' data, or that it is unknown."""
    if has_ceiling(df):
        return ("*Bayes ceiling*: the balanced accuracy of the simulator's true "
                "probability that each anchor's movement happens "
                "(`skcam.labelling.oracle_scores`), on the same test windows — no model "
                "beats it in expectation. The oracle is defined for exact onsets: for "
                "detected onsets (the study's default) the ceiling is that of the same "
                "test recordings labelled with exact onsets.")
    return ("*Bayes ceiling*: not available for these data (real recordings, or a "
            "simulator without ground truth).")


@dataclass
class ReportContext:
    """What an experiment's report section gets: the folder, the config, all rows."""

    out: Path
    config: object
    runs: object


def write_report(out, config, experiments=None):
    """Write ``report.md`` and the figures from ``out/runs.csv``.

    Each registered experiment with rows in ``runs.csv`` writes its own section and
    figures (:meth:`Experiment.report`), in registry order.

    Parameters
    ----------
    out : str or Path
        The study folder.
    config : StudyConfig
        The study's configuration.
    experiments : list of str, default=None
        Sections to write (default: the preset's experiments).

    Returns
    -------
    path : Path
        The report.

    Examples
    --------
    >>> import tempfile
    >>> from skcam.datasets import simulate_recordings
    >>> from skcam.study import PRESETS, run_study, write_report
    >>> cfg = PRESETS["quick"].replace(seeds=(0,), n_estimators=1, durations=(1.0,),
    ...     architectures={"lstm4": {"hidden_sizes": (4,)}}, n_splits=2,
    ...     lstm={"max_epochs": 1, "early_stopping": False})
    >>> recs = simulate_recordings(n_experts=1, n_novices=1, duration=120.0, random_state=0)
    >>> with tempfile.TemporaryDirectory() as out:
    ...     _ = run_study(recs, config=cfg, out_dir=out, verbose=0, experiments=["lstm_core"])
    ...     text = write_report(out, cfg).read_text()
    >>> "## 1. Ensemble size" in text
    True
    """
    out = Path(out)
    df = load_runs(out)
    n = config.n_estimators
    parts = [f"# skcam study report ({config.name})",
             f"Seeds: {list(config.seeds)}; ensembles of {n} members; cross-validation "
             f"grouped by surgeon ({config.n_splits} folds) unless stated. *Accuracy* is "
             "(TPR + TNR) / 2, the expected accuracy on a balanced test set like the "
             f"paper's. Cells are mean ± sd over seeds. {SD_NOTE} Rows: `runs.csv`. "
             "Figures: PNG (300 dpi) and SVG. LSTMs trained on device "
             f"`{config.device}`, precision `{config.precision}`, members "
             f"{config.member_training}. Simulated data: simulator version "
             f"{config.simulator.get('version', 2)}."]
    if config.simplifications:
        parts += ["How this preset departs from the paper's study:",
                  "\n".join(f"- {s}" for s in config.simplifications)]
    ctx = ReportContext(out, config, df)
    number = 0
    for exp in selected(config, experiments):
        frame = df[df.experiment == exp.name]
        if frame.empty:
            continue
        for title, blocks in exp.report(frame, ctx):
            number += 1
            parts += [f"## {number}. {title}", *blocks]
    path = out / "report.md"
    path.write_text("\n\n".join(parts) + "\n")
    return path
