"""The study's figure style: one look for every report figure, saved for a paper.

Every figure is written twice, as a 300-dpi PNG and as an SVG whose text stays text
(searchable, editable, and readable by the tests). Points are means over seeds with
error bars of one standard deviation over seeds; the chance line (0.5 balanced
accuracy) and, where known, the simulator's Bayes ceiling are drawn and labelled.
"""

import contextlib

import numpy as np

DPI = 300

#: Readable names of the study's code names, used in tables and figures.
LABELS = {
    "lstm": "LSTM ensemble",
    "lstm_ensemble": "LSTM ensemble",
    "dummy": "stratified guess",
    "tracking": "tracking rule",
    "logreg": "logistic regression (balanced)",
    "logreg_ensemble": "logistic-regression ensemble",
    "hgb": "gradient boosting (balanced)",
    "hgb_ensemble": "gradient-boosting ensemble",
    "window": "per-window zero-phase",
    "recording": "whole-recording zero-phase",
    "causal": "whole-recording causal",
    "grouped": "grouped by surgeon",
    "paper": "paper's random split",
    "exact": "exact onsets",
    "detected": "detected onsets",
    "abrupt": "abrupt start",
    "smooth": "smooth start",
    "central": "central differences",
    "backward": "backward differences",
    "accuracy": "balanced accuracy",
    "tpr": "TPR",
    "tnr": "TNR",
    "auc": "ROC AUC",
}


def label(code):
    """The readable name of a code name (the code name itself when none is known)."""
    return LABELS.get(str(code), str(code))


SD_NOTE = "Error bars: ± 1 sd over seeds."
_NO_SERIES = "_no_series"  # the one unlabelled series of a figure without ``series``


@contextlib.contextmanager
def style():
    """Matplotlib settings of every study figure (Agg backend, text kept as SVG text)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    params = {"font.size": 9, "axes.titlesize": 9, "axes.labelsize": 9, "legend.fontsize": 8,
              "xtick.labelsize": 8, "ytick.labelsize": 8, "axes.spines.top": False,
              "axes.spines.right": False, "svg.fonttype": "none", "savefig.dpi": DPI,
              "figure.dpi": 100, "errorbar.capsize": 2}
    with plt.rc_context(params):
        yield plt


def y_range(*values, ceiling=None):
    """A shared y-range for balanced accuracies: chance, the data and the ceiling, in
    steps of 0.1 (so that 0.67 and 0.69 do not look far apart)."""
    vals = np.concatenate([np.ravel(np.asarray(v, dtype=float)) for v in values] + [[0.5]])
    if ceiling is not None and np.isfinite(ceiling):
        vals = np.append(vals, ceiling)
    vals = vals[np.isfinite(vals)]
    lo = max(0.0, np.floor(vals.min() * 10 - 0.5) / 10)
    hi = min(1.0, np.ceil(vals.max() * 10 + 0.5) / 10)
    return lo, hi


def reference_lines(ax, ceiling=None, *, horizontal=True):
    """Draw and label the chance line and (when known) the Bayes ceiling."""
    line = ax.axhline if horizontal else ax.axvline
    line(0.5, color="0.4", lw=0.8, ls="--", label="chance (0.5)")
    if ceiling is not None and np.isfinite(ceiling):
        line(ceiling, color="tab:red", lw=0.8, ls=":",
             label=f"Bayes ceiling ({ceiling:.2f})")


def mean_sd(frame, by, metric):
    """Means and sds of ``metric`` over seeds at each level of ``by`` (sd 0 for one seed)."""
    g = frame.groupby(by)[metric]
    return g.mean(), g.std(ddof=1).fillna(0.0)


def save(fig, out, stem):
    """Write ``stem.png`` (300 dpi) and ``stem.svg`` to ``out``; returns the PNG's name."""
    fig.savefig(out / f"{stem}.png", dpi=DPI, bbox_inches="tight")
    fig.savefig(out / f"{stem}.svg", bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return f"{stem}.png"


def bar_groups(ax, groups, series, values, errors, *, width=0.8):
    """Grouped bars: ``values[s][g]`` for series ``s`` at group ``g``, with error bars;
    the group labels slanted."""
    x = np.arange(len(groups))
    w = width / max(len(series), 1)
    for i, s in enumerate(series):
        ax.bar(x + (i - (len(series) - 1) / 2) * w, values[s], w, yerr=errors[s],
               label=None if s == _NO_SERIES else label(s), capsize=2,
               error_kw={"lw": 0.8})
    ax.set_xticks(x, [label(g) for g in groups])
    ax.tick_params(axis="x", labelrotation=30)
    for t in ax.get_xticklabels():
        t.set_ha("right")


def _finish(fig, first, allvals, out, stem, title=None):
    """The shared y-range, the title, one legend right of the panels; saved."""
    first.set_ylim(*y_range(*allvals))
    if title:
        first.set_title(title)
    fig.tight_layout()
    handles, labels_ = first.get_legend_handles_labels()
    fig.legend(handles, labels_, loc="center left", frameon=False, bbox_to_anchor=(1.0, 0.5))
    return save(fig, out, stem)


_METRIC_AXIS = {"accuracy": "balanced accuracy\n(TPR + TNR) / 2",
                "tpr": "TPR (recall of class 1)", "tnr": "TNR (recall of class 0)",
                "auc": "ROC AUC of predict_proba"}


def _ceiling_by(frame, by):
    if "ceiling" not in frame or not np.isfinite(frame["ceiling"].astype(float)).any():
        return None
    return frame.groupby(by)["ceiling"].mean()


def plot_metrics(frame, x, out, stem, *, xlabel, series=None, metrics=("accuracy", "tpr", "tnr"),
                 categorical=False, title=None):
    """One panel per metric (shared y-range): mean ± sd over seeds against ``x``, one line
    (or bar group) per ``series`` level, chance and the Bayes ceiling labelled.

    Returns the PNG's file name.
    """
    with style() as plt:
        levels = list(dict.fromkeys(frame[x])) if categorical else sorted(frame[x].unique())
        groups = [(None, frame)] if series is None else list(frame.groupby(series, sort=False))
        width = max(3.0, 0.22 * len(levels) * len(groups) + 1.2) if categorical else 3.1
        fig, axes = plt.subplots(1, len(metrics), figsize=(width * len(metrics), 2.9),
                                 sharey=True, squeeze=False)
        allvals = []
        ceil = _ceiling_by(frame, x)
        for ax, m in zip(axes[0], metrics, strict=True):
            values, errors = {}, {}
            for name, g in groups:
                mean, sd = mean_sd(g, x, m)
                mean, sd = mean.reindex(levels), sd.reindex(levels)
                allvals.append((mean - sd).values)
                allvals.append((mean + sd).values)
                key = _NO_SERIES if name is None else name
                values[key], errors[key] = mean.values, sd.values
                if not categorical:
                    ax.errorbar(levels, mean.values, yerr=sd.values, marker="o", ms=3,
                                lw=1, label=None if name is None else label(name))
            if categorical:
                bar_groups(ax, levels, list(values), values, errors)
            ax.axhline(0.5, color="0.4", lw=0.8, ls="--", label="chance (0.5)")
            if m == "accuracy" and ceil is not None:
                c = ceil.reindex(levels).values
                if categorical or np.allclose(c, c[0], equal_nan=True):
                    ax.axhline(np.nanmean(c), color="tab:red", lw=0.8, ls=":",
                               label=f"Bayes ceiling ({np.nanmean(c):.2f})")
                else:
                    ax.plot(levels, c, color="tab:red", lw=0.8, ls=":", marker="s", ms=3,
                            label="Bayes ceiling")
                allvals.append(c)
            ax.set_xlabel(xlabel)
            ax.set_ylabel(_METRIC_AXIS[m])
        return _finish(fig, axes[0][0], allvals, out, stem, title)


def plot_comparison(frame, out, stem, *, x, series, ceilings, metrics=("accuracy", "auc"),
                    xlabel="model", series_levels=None):
    """Grouped bars, one panel per metric (shared y-range): mean ± 1 sd over the rows
    (folds and seeds) at each ``x`` level, one bar per ``series`` level (in
    ``series_levels`` order, default: first appearance); the chance line and each
    series' Bayes ceiling (``ceilings[level][metric]``, dotted, in the series' colour)
    labelled.

    Returns the PNG's file name.
    """
    with style() as plt:
        levels = list(dict.fromkeys(frame[x]))
        names = list(series_levels or dict.fromkeys(frame[series]))
        colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        width = max(3.0, 0.22 * len(levels) * len(names) + 1.2)
        fig, axes = plt.subplots(1, len(metrics), figsize=(width * len(metrics), 3.1),
                                 sharey=True, squeeze=False)
        allvals = []
        for ax, m in zip(axes[0], metrics, strict=True):
            values, errors = {}, {}
            for name in names:
                mean, sd = mean_sd(frame[frame[series] == name], x, m)
                values[name] = mean.reindex(levels).values
                errors[name] = sd.reindex(levels).values
                allvals += [values[name] - errors[name], values[name] + errors[name]]
            bar_groups(ax, levels, names, values, errors)
            ax.axhline(0.5, color="0.4", lw=0.8, ls="--", label="chance (0.5)")
            for i, name in enumerate(names):
                c = ceilings.get(name, {}).get(m, np.nan)
                if np.isfinite(c):
                    ax.axhline(c, color=colours[i % len(colours)], lw=1.0, ls=":",
                               label=f"Bayes ceiling, {label(name)}")
                    allvals.append([c])
            ax.set_xlabel(xlabel)
            ax.set_ylabel(_METRIC_AXIS[m])
            ax.tick_params(labelleft=True)  # each panel its own scale labels
        return _finish(fig, axes[0][0], allvals, out, stem)
