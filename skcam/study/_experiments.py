"""The study's built-in experiments, each registered once (see :mod:`._registry`)."""

import json
import time

import numpy as np
from sklearn.base import clone
from sklearn.dummy import DummyClassifier
from sklearn.ensemble import HistGradientBoostingClassifier
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import GroupKFold
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.preprocessing import StandardScaler

from .. import camera_model_names, make_camera_pipeline
from ..baselines import TrackingRule, WindowFeatures
from ..ensemble import BalancedEnsembleClassifier
from ..metrics import true_negative_rate, true_positive_rate
from ..model_selection import PaperSplit
from ..nn import PAPER_PARAMS, LSTMClassifier
from ..preprocessing import FEATURES, KinematicFilter, Windower, ZScore
from ._data import held_out_ceiling, held_out_ceiling_scores
from ._figures import label, plot_comparison, plot_metrics
from ._registry import Experiment, register
from ._report import ceiling_note, has_ceiling, metric_table, msd, stats_block

ALL = "+".join(FEATURES)
#: The baselines experiment's models: the preset's LSTM ensemble, a stratified guess, the
#: tracking rule and the factory's classical models (:func:`skcam.make_camera_pipeline`).
BASELINES = ("lstm", "dummy", "tracking", "features-logreg", "geometry-logreg", "features-hgb",
             "minirocket")
#: The study's own models, beside the factory's: the LSTM ensemble of the preset's network
#: (varied by the LSTM experiments) and the summary-feature models of the protocol and leak
#: experiments, which also run on windows filtered over whole recordings.
OWN_MODELS = ("lstm", "dummy", "tracking", "logreg", "logreg_ensemble", "hgb", "hgb_ensemble")

# Cost model of the dry run: the LSTM layers' floating-point operations, forward and
# backward (x3), at 100 GFLOP/s per core: calibrated on the measured 13.6 s per epoch of
# 682 one-second windows for LSTMClassifier.paper() on one thread of the development
# machine (docs/user_guide/choosing.rst; benchmarks/bench_training.py).
_FLOPS_PER_SECOND = 1e11


# -- models --------------------------------------------------------------------------------
def lstm_params(config, network):
    """Constructor parameters of a named network: an architecture, "paper" or "search"."""
    if network == "paper":
        return dict(PAPER_PARAMS)
    if network not in config.architectures:
        raise ValueError(f"Unknown network {network!r}: not in the preset's architectures"
                         + (" (the search has not run)" if network == "search" else "") + ".")
    return {**config.lstm, **config.architectures[network]}


def network_text(config, network):
    p = lstm_params(config, network)
    sizes = "-".join(str(h) for h in p.get("hidden_sizes", (32,)))
    source = {"paper": "LSTMClassifier.paper()", "search": "the search's best"}.get(
        network, network)
    return (f"LSTM {sizes} ({source}; lr {p.get('lr', 1e-3):g}, up to "
            f"{p.get('max_epochs', 100)} epochs"
            + (", early stopping" if p.get("early_stopping", True) else "") + ")")


def factory_models():
    """The model names of :func:`skcam.make_camera_pipeline`, "best" included."""
    return list(camera_model_names())


def _on_device(pipe, config):
    """``pipe`` with the study's device, precision and member training wherever its steps
    take them (the factory's LSTM models), through ``get_params``/``set_params``."""
    wanted = {"device": config.device, "precision": config.precision}
    keys = pipe.get_params(deep=True)
    params = {key: wanted[key.rsplit("__", 1)[-1]] for key in keys
              if key.rsplit("__", 1)[-1] in wanted}
    # Batched training stacks LSTM members: only an ensemble whose members take a device.
    params.update({key: config.member_training for key in keys
                   if key.endswith("member_training")
                   and f"{key[:-len('member_training')]}estimator__device" in keys})
    return pipe.set_params(**params)


def pipeline(model, config, seed, *, network=None, duration=None, features=ALL,
             filtering="window", derivative="central", n_estimators=None, undersampling=1.0,
             fs=50.0):
    """The pipeline of one cell; ``filtering != "window"`` expects pre-filtered windows.

    A name of :func:`skcam.make_camera_pipeline` (``model`` in :func:`factory_models`) is
    built by the factory (its own filter, window, features and classifier); the others
    (:data:`OWN_MODELS`) here, where the LSTM experiments vary network, duration and
    features, and the protocol and leak experiments feed windows filtered beforehand.
    """
    if model in factory_models() and model not in OWN_MODELS:
        if filtering != "window":
            raise ValueError(f"The factory's model {model!r} filters each window itself; "
                             f"filtering={filtering!r} needs one of {OWN_MODELS}.")
        return _on_device(make_camera_pipeline(model, fs=fs, duration=duration,
                                               random_state=seed), config)
    feats = tuple(features.split("+"))
    pre = [] if filtering != "window" else [("kinematicfilter", KinematicFilter(
        features=feats, derivative=derivative))]
    pre.append(("windower", Windower(duration=duration or config.duration)))
    maj = "auto" if float(undersampling) == 1.0 else float(undersampling)

    def ensemble(est, validation="member"):
        return BalancedEnsembleClassifier(est, n_estimators=n_estimators or config.n_estimators,
                                          majority_per_member=maj, random_state=seed,
                                          validation=validation)

    if model == "lstm":
        params = {**lstm_params(config, network or config.network_name), "n_threads": 1,
                  "random_state": seed, "device": config.device,
                  "precision": config.precision}
        # Early stopping on one fixed balanced validation set drawn per recording from the
        # training data, shared by all members (the paper); without early stopping every
        # training window trains.
        validation = "shared" if params.get("early_stopping", True) else "member"
        clf = ensemble(LSTMClassifier(**params), validation)
        if clf.n_estimators > 1:  # one member (the search's fits) has nothing to batch with
            clf.set_params(member_training=config.member_training)
        steps = [("zscore", ZScore()), ("clf", clf)]
    elif model == "dummy":
        steps = [("clf", DummyClassifier(strategy="stratified", random_state=seed))]
    elif model == "tracking":
        # Positions in metres (no ZScore), found by name in the filter's default output.
        if feats != FEATURES:
            raise ValueError("The tracking rule reads positions: it needs all features.")
        steps = [("clf", TrackingRule())]
    elif model in ("logreg", "logreg_ensemble"):
        clf = ensemble(make_pipeline(StandardScaler(), LogisticRegression(max_iter=1000))) \
            if model == "logreg_ensemble" else make_pipeline(
                StandardScaler(), LogisticRegression(max_iter=1000, class_weight="balanced"))
        steps = [("features", WindowFeatures()), ("clf", clf)]
    elif model in ("hgb", "hgb_ensemble"):
        hgb = HistGradientBoostingClassifier(max_iter=100, random_state=seed)
        clf = ensemble(hgb) if model == "hgb_ensemble" else HistGradientBoostingClassifier(
            max_iter=100, class_weight="balanced", random_state=seed)
        steps = [("features", WindowFeatures()), ("clf", clf)]
    else:
        raise ValueError(f"Unknown model {model!r}; choose from {OWN_MODELS} or "
                         f"{factory_models()}.")
    return Pipeline(pre + steps)


def grouped_splits(data, config):
    return list(GroupKFold(n_splits=config.n_splits).split(data.y, data.y, data.groups))


def paper_splits(data, seed):
    return list(PaperSplit(n_splits=1, random_state=seed).split(data.y, data.y,
                                                                data.recording))


def scores(y, pred):
    """The paper's scores with the package's scorers: TPR, TNR and their mean."""
    tpr, tnr = true_positive_rate(y, pred), true_negative_rate(y, pred)
    return {"accuracy": (tpr + tnr) / 2, "tpr": tpr, "tnr": tnr,
            "n_test_pos": int((y == 1).sum()), "n_test_neg": int((y == 0).sum())}


def evaluate(pipe, data, splits, cell, *, staged=False, n_members=None):
    """Fit ``pipe`` on each split's training windows; one row per (voting, members)."""
    start = time.perf_counter()
    pred = {}
    test_all = np.concatenate([te for _, te in splits])
    for train, test in splits:
        fitted = clone(pipe).fit(data.X[train], data.y[train], **fit_params(pipe, data, train))
        if staged:
            # One fit gives the whole ensemble-size curve (first k members), and soft
            # voting with the same members.
            pre, ens = fitted[:-1], fitted[-1]
            Xt = pre.transform(data.X[test])
            for k, p in enumerate(ens.staged_predict(Xt), start=1):
                pred.setdefault(("hard", k), []).append(p)
            ens.set_params(voting="soft")
            pred.setdefault(("soft", n_members), []).append(ens.predict(Xt))
        else:
            pred.setdefault(("hard", n_members), []).append(fitted.predict(data.X[test]))
    seconds = round(time.perf_counter() - start, 2)
    y_test = data.y[test_all]
    ceil = held_out_ceiling(data, test_all)
    rows = []
    for (voting, k), parts in pred.items():
        rows.append({**cell, "voting": voting, "n_members": k, "fit_seconds": seconds,
                     "ceiling": ceil, **scores(y_test, np.concatenate(parts))})
    return rows


def fit_params(pipe, data, train):
    """``fit`` parameters of a pipeline ending in an ensemble with a shared validation set:
    the set takes its share of each training recording (the paper's)."""
    name, clf = pipe.steps[-1]
    shared = isinstance(clf, BalancedEnsembleClassifier) and clf.validation == "shared"
    return {f"{name}__groups": data.recording[train]} if shared else {}


def fold_rows(pipe, data, splits, cell):
    """Fit ``pipe`` on each split's training windows; one row per fold, with the ROC AUC
    of ``predict_proba``, fit and predict seconds and the fold's Bayes ceiling."""
    from sklearn.metrics import roc_auc_score

    rows = []
    for fold, (train, test) in enumerate(splits):
        t0 = time.perf_counter()
        fitted = clone(pipe).fit(data.X[train], data.y[train], **fit_params(pipe, data, train))
        t1 = time.perf_counter()
        proba = fitted.predict_proba(data.X[test])[:, 1]
        t2 = time.perf_counter()
        y_test = data.y[test]
        ceil, ceil_auc = held_out_ceiling_scores(data, test)
        detail = {"fold": fold, "auc": float(roc_auc_score(y_test, proba)),
                  "predict_seconds": round(t2 - t1, 3), "ceiling_auc": ceil_auc}
        rows.append({**cell, "voting": "", "n_members": "", "fit_seconds": round(t1 - t0, 2),
                     "ceiling": ceil, **scores(y_test, fitted.predict(data.X[test])),
                     "detail": json.dumps(detail)})
    return rows


def matched(splits, other, y, seed):
    """Sub-sample each split's training set to the smallest class counts of both schemes.

    The paper's random split trains on more windows than three surgeon-grouped folds;
    comparing them at matched training sizes separates the split from the sample size.
    """
    folds = splits + other
    n_pos = min(int((y[tr] == 1).sum()) for tr, _ in folds)
    n_neg = min(int((y[tr] == 0).sum()) for tr, _ in folds)
    rng = np.random.default_rng(seed)
    out = []
    for train, test in splits:
        pos, neg = train[y[train] == 1], train[y[train] == 0]
        keep = np.sort(np.concatenate([rng.choice(pos, n_pos, replace=False),
                                       rng.choice(neg, n_neg, replace=False)]))
        out.append((keep, test))
    return out


#: The study's LSTMs see every channel of the kinematic filter (sin/cos angles included).
N_CHANNELS = 21


def forward_flops(hidden_sizes, n_steps, n_channels=N_CHANNELS):
    """Multiply-add FLOPs of one window's forward pass through the LSTM layers.

    The dry run's cost model (the head and the gates' nonlinearities are negligible):
    ``2 * 4 * h * (width + h)`` per step and layer of ``h`` units on ``width`` inputs.

    Parameters
    ----------
    hidden_sizes : tuple of int
    n_steps : int
        Time steps per window.
    n_channels : int, default=21

    Returns
    -------
    flops : float

    Examples
    --------
    >>> from skcam.study import forward_flops
    >>> forward_flops((32,), 50) == 8 * 32 * (21 + 32) * 50
    True
    """
    flops, width = 0.0, n_channels
    for h in hidden_sizes:
        flops += 8.0 * h * (width + h)
        width = h
    return flops * n_steps


def lstm_cost(config, network, n_train, duration, members, n_folds, throughput=None, *,
              hidden_sizes=None, epochs=None):
    """Estimated seconds to fit an LSTM ensemble (upper bound: every epoch runs) at
    ``throughput`` (a :class:`~skcam.study.Throughput`; None: the fixed rate)."""
    p = lstm_params(config, network)
    steps = int(round(duration * 50))
    flops = forward_flops(hidden_sizes or p.get("hidden_sizes", (32,)), 1)  # per step
    epochs = epochs or p.get("max_epochs", 100)
    work = 3 * flops * steps * n_train * epochs * members * n_folds
    if throughput is None:
        return work / _FLOPS_PER_SECOND
    return throughput.cost(work, flops, members=members)


class _LSTMExperiment(Experiment):
    """Shared by the experiments whose cells fit the preset's single network."""

    model_key = "model"

    def network(self, cell, config):
        return cell.get("arch", config.network_name)

    def describe(self, cell, config, sizes=None):
        model = cell.get(self.model_key, "lstm")
        if model != "lstm":
            return camera_model_names().get(model, label(model)), 1.0
        net = self.network(cell, config)
        # Each member trains on every training positive and `undersampling` times as
        # many negatives.
        n_pos = (sizes or {}).get("n_pos", 0) * (config.n_splits - 1) / config.n_splits
        members = cell.get("n_members_fit", config.n_estimators)
        cost = lstm_cost(config, net, n_pos * (1 + float(cell.get("undersampling", 1.0))),
                         cell.get("duration", config.duration), members, config.n_splits,
                         (sizes or {}).get("throughput"))
        return f"{members} x {network_text(config, net)}", cost


def _seeded(config, conditions):
    return [{**c, "seed": s} for s in config.seeds for c in conditions]


# -- 1. the core LSTM experiment: ensemble size, window duration, voting --------------------
class LSTMCore(_LSTMExperiment):
    name = "lstm_core"
    title = "Ensemble size"
    help = ("ensemble size (one fit of the largest ensemble, staged prediction), window "
            "duration across architectures, hard vs soft voting")

    def cells(self, config):
        return _seeded(config, [{"model": "lstm", "arch": a, "duration": d}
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


register(LSTMCore())


# -- 2. the hyperparameter search -----------------------------------------------------------
class Search(_LSTMExperiment):
    name = "search"
    title = "Hyperparameter search"
    help = ("successive-halving search over the LSTM grid with epochs as the resource "
            "(a random sample of the grid when the preset says so); with network='search' "
            "the other experiments use its best candidate")
    stage = 0

    def cells(self, config):
        return [{"model": "lstm", "arch": next(iter(config.architectures)),
                 "seed": config.seeds[0]}]

    def describe(self, cell, config, sizes=None):
        n = config.search_candidates or int(np.prod([len(v) for v in config.grid.values()]))
        lo, hi = config.halving_epochs
        text = f"{n} candidates of the grid, halving from {lo} to {hi} epochs"
        if not sizes:
            return text, float("nan")
        # Successive halving (factor 2): iteration i fits ceil(n / 2**i) candidates for
        # lo * 2**i epochs, for as many iterations as the candidates and the resources
        # both allow (sklearn's arithmetic); every grid size equally often (the
        # survivors are unknown in advance). One member per fit, on each fold.
        n_iter = min(n.bit_length(), (hi // lo).bit_length())
        n_train = 2 * sizes["n_pos"] * (config.n_splits - 1) / config.n_splits
        archs = config.grid.get("hidden_sizes") or [None]
        seconds = sum(
            -(-n // 2**i) / len(archs) * lstm_cost(
                config, cell["arch"], n_train, config.duration, 1, config.n_splits,
                sizes.get("throughput"), hidden_sizes=h, epochs=lo * 2**i)
            for i in range(n_iter) for h in archs)
        return text, seconds

    def run(self, cell, data, config):
        from sklearn.experimental import enable_halving_search_cv  # noqa: F401
        from sklearn.model_selection import HalvingGridSearchCV, HalvingRandomSearchCV

        t0 = time.perf_counter()
        pipe = pipeline("lstm", config, cell["seed"], network=cell["arch"], n_estimators=1)
        grid = {f"clf__estimator__{k}": v for k, v in config.grid.items()}
        lo, hi = config.halving_epochs
        common = dict(resource="clf__estimator__max_epochs", min_resources=lo,
                      max_resources=hi, factor=2, scoring="balanced_accuracy", refit=False,
                      cv=GroupKFold(n_splits=config.n_splits), random_state=0)
        if config.search_candidates:
            search = HalvingRandomSearchCV(pipe, grid, n_candidates=config.search_candidates,
                                           **common)
        else:
            search = HalvingGridSearchCV(pipe, grid, **common)
        search.fit(data.X, data.y, groups=data.groups)
        res = search.cv_results_

        def plain(params):
            return {k.replace("clf__estimator__", ""): (list(v) if isinstance(v, tuple) else v)
                    for k, v in params.items()}

        order = np.argsort(-np.nan_to_num(res["mean_test_score"], nan=-1))
        top = [{"params": plain(res["params"][i]), "epochs": int(res["n_resources"][i]),
                "balanced_accuracy": float(res["mean_test_score"][i]),
                "sd": float(res["std_test_score"][i])} for i in order[:10]]
        detail = {"best_params": plain(search.best_params_), "top": top,
                  "n_candidates": int(search.n_candidates_[0]),
                  "n_iterations": int(search.n_iterations_),
                  "sampled": bool(config.search_candidates)}
        return [{**cell, "voting": "", "n_members": 1, "accuracy": float(search.best_score_),
                 "ceiling": held_out_ceiling(data, np.arange(data.y.size)),
                 "fit_seconds": round(time.perf_counter() - t0, 1),
                 "detail": json.dumps(detail)}]

    def report(self, frame, ctx):
        import pandas as pd

        row = frame.iloc[-1]
        d = json.loads(row["detail"])
        lines = ["| rank | parameters | epochs | balanced accuracy |", "|---|---|---|---|"]
        for i, r in enumerate(d["top"], start=1):
            lines.append(f"| {i} | `{json.dumps(r['params'])}` | {r['epochs']} | "
                         f"{r['balanced_accuracy']:.3f} ± {r['sd']:.3f} |")
        if np.isfinite(row.get("ceiling", np.nan)):
            lines.append(f"| — | Bayes ceiling | — | {row['ceiling']:.3f} |")
        top = pd.DataFrame([{"candidate": f"#{i}", "accuracy": r["balanced_accuracy"],
                             "seed": 0, "ceiling": row.get("ceiling", np.nan)}
                            for i, r in enumerate(d["top"], start=1)])
        fig = plot_metrics(top, "candidate", ctx.out, "search", xlabel="candidate (rank)",
                           metrics=("accuracy",), categorical=True)
        how = ("a random sample of the grid" if d.get("sampled") else "the whole grid")
        return [("Hyperparameter search (successive halving, epochs as resource)", [
            f"{d['n_candidates']} candidates ({how}), {d['n_iterations']} halving rounds, "
            f"{row['fit_seconds']} s. Best: `{json.dumps(d['best_params'])}`. Scores are "
            "the grouped cross-validation's mean ± sd over folds (one seed).",
            f"![search]({fig})", "\n".join(lines)])]


register(Search())


# -- 3. advance prediction ------------------------------------------------------------------
class Horizon(_LSTMExperiment):
    name = "horizon"
    title = "Advance prediction"
    help = ("the preset's network at each horizon, on the movements predictable at every "
            "horizon (as the paper)")

    def cells(self, config):
        return _seeded(config, [{"model": "lstm", "arch": config.network_name,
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


register(Horizon())


# -- 4. feature ablation --------------------------------------------------------------------
class Ablation(_LSTMExperiment):
    name = "ablation"
    title = "Feature ablation"
    help = "the preset's network with all features and with each feature group left out"

    def cells(self, config):
        sets = [ALL] + ["+".join(f for f in FEATURES if f != drop) for drop in FEATURES]
        return _seeded(config, [{"model": "lstm", "arch": config.network_name,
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


register(Ablation())


# -- 5. under-sampling ratios ---------------------------------------------------------------
class Undersampling(_LSTMExperiment):
    name = "undersampling"
    title = "Under-sampling ratios"
    help = "majority samples per minority sample in each ensemble member"

    def cells(self, config):
        ratios = sorted({1.0, *map(float, config.undersampling)})
        return _seeded(config, [{"model": "lstm", "arch": config.network_name,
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


register(Undersampling())


# -- 6. baselines ---------------------------------------------------------------------------
class Baselines(_LSTMExperiment):
    name = "baselines"
    title = "Baselines"
    help = ("the LSTM ensemble against a stratified guess, the tracking rule and the "
            "factory's classical models (window statistics and camera-frame geometry with "
            "logistic regression or gradient boosting, MiniRocket), same anchors and folds")
    defaults = {"models": BASELINES}

    def cells(self, config):
        return _seeded(config, [{"model": m, "arch": config.network_name,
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


register(Baselines())


# -- 6b. the model comparison: every factory model ---------------------------------------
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
        chosen = list(p["models"]) if p["models"] is not None else [
            n for n in names if n != "best" and n not in p["slow"]]
        unknown = [m for m in chosen if m not in names]
        if unknown:
            raise ValueError(f"Unknown models {unknown} for the model comparison; choose "
                             f"from {names}.")
        return chosen + [r for r in p["references"] if r not in chosen]

    def cells(self, config):
        p = self.params(config)
        return [{"model": m, "coupling": c, "onsets": p["onsets"], "duration": p["duration"],
                 "seed": s} for s in config.seeds for c in p["couplings"]
                for m in self.models(config)]

    def describe(self, cell, config, sizes=None):
        text = camera_model_names().get(cell["model"], label(cell["model"]))
        if cell["model"] != "paper":  # the others: seconds to minutes a fold
            return text, float(config.n_splits)
        n_pos = (sizes or {}).get("n_pos", 0) * (config.n_splits - 1) / config.n_splits
        return text, lstm_cost(config, "paper", 2 * n_pos, cell["duration"] or 1.0, 15,
                               config.n_splits)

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
            fit_seconds=pd.to_numeric(frame.fit_seconds, errors="coerce"),
            data=frame.coupling.map(_scenario))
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
            described, ceiling_note(frame)])]


def _scenario(coupling):
    if coupling is None or not np.isfinite(float(coupling)):
        return "study data"
    return "coupling 0 (negative control)" if float(coupling) == 0 else f"coupling {coupling:g}"


register(Models())


# -- 7. the paper's protocol against the leak-free one --------------------------------------
class Protocol(_LSTMExperiment):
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
        return _seeded(config, cells)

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


register(Protocol())


# -- 8. the leak, crossed -------------------------------------------------------------------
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
        return label(cell["model"]), 1.0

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


register(Leak())


# -- 9. the event level: alarms on held-out surgeons' whole recordings ---------------------
#: The online experiment's default models: the tracking rule (streamed) and two cheap
#: window models of the factory; the paper preset adds the LSTMs.
ONLINE_MODELS = ("tracking", "features-logreg", "best")
#: False alarms per minute of non-moving time at which recall is read.
ONLINE_RATES = (0.5, 1.0, 2.0)
# The operating curves are stored on this grid of false-alarm rates (per minute) for the
# figure (recall_at of the curve at each point: its envelope).
_RATE_GRID = np.round(np.arange(0.0, 2.0001, 0.05), 2)
# Measured seconds of one cell of the default data set (7 surgeons x 2 tasks x 10 min) on
# one core of the development machine (quick preset, 15 s a cell in all): simulation,
# labelling and the event-level ceiling, then each model's fit and streaming over the 6
# validation and held-out recordings (the paper preset's LSTMs: one cell beside other
# jobs, 90 s in all); scaled by the recorded minutes in the dry run, 60 s for a model not
# measured.
_ONLINE_SECONDS = {"data": 4.0, "tracking": 1.5, "features-logreg": 4.0, "best": 8.0,
                   "lstm-ensemble": 22.0, "streaming-lstm": 28.0}


def online_split(recordings):
    """Train / validation / held-out recordings by surgeon, for the event-level comparisons.

    The last two surgeons (sorted by name) are held out, the one before validates (an
    alarm policy is fitted there), the others train. Used by the study's ``online``
    experiment and ``benchmarks/bench_online.py``.

    Parameters
    ----------
    recordings : list of Recording
        From at least 4 surgeons.

    Returns
    -------
    train, validation, held_out : list of Recording

    Examples
    --------
    >>> from skcam.datasets import simulate_recordings
    >>> from skcam.study import online_split
    >>> recs = simulate_recordings(n_experts=2, n_novices=2, duration=60.0, random_state=0)
    >>> [sorted({r.surgeon for r in part}) for part in online_split(recs)]
    [['E1'], ['E2'], ['N1', 'N2']]
    """
    surgeons = sorted({r.surgeon for r in recordings})
    if len(surgeons) < 4:
        raise ValueError(f"The online experiment holds out 2 surgeons, validates on 1 and "
                         f"trains on the others: it needs at least 4 surgeons; the "
                         f"recordings have {len(surgeons)}.")
    held_out, validation = set(surgeons[-2:]), {surgeons[-3]}
    return ([r for r in recordings if r.surgeon not in held_out | validation],
            [r for r in recordings if r.surgeon in validation],
            [r for r in recordings if r.surgeon in held_out])


def _rate_key(rate):
    return f"{float(rate):g}"


def _model_label(model):
    """A model's readable name; "best" with the name it stands for."""
    import re

    if model == "best":
        found = re.search(r"'([^']+)'", camera_model_names()["best"])
        return f"best ({found.group(1)})" if found else "best"
    return label(model)


class Online(Experiment):
    name = "online"
    title = "Event level"
    help = ("event level on held-out surgeons' whole recordings: each model streamed (a "
            "tick every 5 samples), the share of camera movements anticipated 0.25-1 s ahead at "
            "0.5, 1 and 2 false alarms per minute, beside the event-level ceiling "
            "(skcam.metrics.event_ceiling) and random alarms, at coupling 1 and 0")
    #: ``models``: study pipeline names (the factory's or the study's own, see
    #: :func:`pipeline`); ``couplings``: None is the preset's; ``horizon``: the
    #: labeller's horizon the window models are trained at (s); ``hop``: samples between
    #: ticks; ``refractory`` / ``movement_refractory``: seconds without alarm after an
    #: alarm / a movement; ``policy_rate``: the false-alarm rate an ``AlarmPolicy`` is
    #: fitted to on the validation surgeon; ``new_data``: each seed simulates new
    #: recordings (else every seed shares seed 0's and varies only the models).
    defaults = {"models": ONLINE_MODELS, "couplings": None, "rates": ONLINE_RATES,
                "lead_window": (0.25, 1.0), "horizon": 0.5, "hop": 5, "refractory": 2.0,
                "movement_refractory": 1.0, "policy_rate": 1.0, "new_data": True}

    def cells(self, config):
        p = self.params(config)
        couplings = sorted(p["couplings"] if p["couplings"] is not None else config.couplings,
                           reverse=True)
        return [{"coupling": float(c), "seed": s} for s in config.seeds for c in couplings]

    def describe(self, cell, config, sizes=None):
        import inspect

        from ..datasets import simulate_recordings

        p = self.params(config)
        sim = {k: v.default for k, v in inspect.signature(
            simulate_recordings).parameters.items()}
        sim.update(config.simulator)
        share = (sim["n_experts"] + sim["n_novices"]) * len(sim["tasks"]) * sim[
            "duration"] / (7 * 2 * 600.0)
        seconds = share * (_ONLINE_SECONDS["data"] + sum(
            _ONLINE_SECONDS.get(m, 60.0) for m in p["models"]))
        return "streamed: " + ", ".join(_model_label(m) for m in p["models"]), seconds

    def data(self, cell, store):
        seed = cell["seed"] if self.params(store.config)["new_data"] else 0
        return store.recordings_for(cell["coupling"], data_seed=seed)

    def run(self, cell, data, config):  # the runner limits each cell to one thread
        from ..labelling import HorizonLabeller
        from ..metrics import (
            event_ceiling,
            event_curve,
            hull_recall,
            rate_matched_alarm_recall,
            recall_at,
        )
        from ..online import AlarmPolicy, StreamingPredictor, recording_traces

        p = self.params(config)
        rates, lead = tuple(p["rates"]), tuple(p["lead_window"])
        rules = dict(refractory=p["refractory"], movement_refractory=p["movement_refractory"])
        train, validation, held_out = online_split(list(data))
        fs = float(held_out[0].fs)
        moves = {r.name: np.asarray(r.metadata["camera_movements"]) for r in data}
        lab = HorizonLabeller(horizon=p["horizon"], history=config.history,
                              negatives_per_positive=config.negatives_per_positive,
                              movements="metadata", random_state=cell["seed"])
        X, y, _ = lab.fit_resample(train)

        def curve_detail(curve):
            return {"recall": {_rate_key(r): float(recall_at(curve, r)) for r in rates},
                    "area": float(curve.area), "n_onsets": int(curve.n_onsets),
                    "grid": [float(recall_at(curve, r)) for r in _RATE_GRID]}

        common = {**cell, "voting": "", "n_members": "", "accuracy": float("nan"),
                  "n_test_pos": None, "horizon": p["horizon"], "onsets": "exact"}
        rows, starts, ticks = [], set(), None
        for model in p["models"]:
            t0 = time.perf_counter()
            pipe = pipeline(model, config, cell["seed"], duration=config.duration,
                            fs=fs).fit(X, y)
            fit_seconds = time.perf_counter() - t0
            stream = StreamingPredictor(pipe, hop=p["hop"], n_threads=1)
            if stream.n_history_ % p["hop"]:
                raise ValueError(f"The history ({stream.n_history_} samples) must be a "
                                 f"multiple of hop={p['hop']} (the ceiling's ticks).")
            starts.add(stream.n_history_)
            t0 = time.perf_counter()
            test = recording_traces(stream, held_out, movements=moves)
            val = recording_traces(stream, validation, movements=moves)
            stream_seconds = time.perf_counter() - t0
            ticks = test  # every model on the same ticks (checked below)
            curve = event_curve(test, lead_window=lead, **rules)
            # the same rules, but a run above the threshold alarms again once the
            # refractory period is over; the upper hull of both rules' points is read on
            # the ceiling's terms (it is a hull over alarm plans)
            rearmed = event_curve(test, lead_window=lead, rearm="refractory", **rules)
            policy = AlarmPolicy(target_rate=p["policy_rate"], lead_window=lead,
                                 **rules).fit(val)
            deployed = policy.score(test)
            detail = {**curve_detail(curve), "stream_seconds": round(stream_seconds, 2),
                      "hull": {_rate_key(r): hull_recall([curve, rearmed], r) for r in rates},
                      "policy": {"target_rate": p["policy_rate"],
                                 "recall": float(deployed.detection_rate),
                                 "false_alarms_per_minute":
                                     float(deployed.false_alarms_per_minute)},
                      "non_moving_minutes": float(curve.non_moving_minutes)}
            rows.append({**common, "model": model, "duration": config.duration,
                         "n_test_pos": int(curve.n_onsets),
                         "fit_seconds": round(fit_seconds, 2),
                         "detail": json.dumps(detail)})
        if len(starts) != 1:  # all models must tick at the same anchors as the ceiling
            raise ValueError(f"The models' histories differ ({sorted(starts)} samples).")
        t0 = time.perf_counter()
        ceiling = event_ceiling([dict(r.metadata, fs=r.fs) for r in held_out],
                                lead_window=lead, start=starts.pop(), hop=p["hop"])
        # random alarms placed at each held-out recording's own movement rate: the
        # reference for coupling 0, where tasks and expertise keep different rates
        matched = {_rate_key(r): rate_matched_alarm_recall(ticks, r, lead) for r in rates}
        rows.append({**common, "model": "ceiling", "duration": "",
                     "n_test_pos": int(ceiling.n_onsets),
                     "fit_seconds": round(time.perf_counter() - t0, 2),
                     "detail": json.dumps({**curve_detail(ceiling),
                                           "rate_matched_random": matched})})
        return rows

    def report(self, frame, ctx):
        from ..metrics import random_alarm_recall

        p = self.params(ctx.config)
        rates, lead = tuple(p["rates"]), tuple(p["lead_window"])
        detail = frame.detail.map(json.loads)
        frame = frame.assign(data=frame.coupling.map(_scenario))
        for r in rates:
            frame[f"r{_rate_key(r)}"] = detail.map(lambda d, r=r: d["recall"][_rate_key(r)])
        frame["area"] = detail.map(lambda d: d["area"])
        scenarios = list(dict.fromkeys(frame.data))
        models = [m for m in dict.fromkeys(frame.model) if m != "ceiling"]
        random = {_rate_key(r): float(random_alarm_recall(r, lead)) for r in rates}
        random_at = float(random_alarm_recall(p["policy_rate"], lead))
        head = " | ".join(f"recall @ {r:g} FA/min" for r in rates)
        at = _rate_key(p["policy_rate"])
        lines = [f"| data | model | {head} | area ≤ {_RATE_GRID[-1]:g} FA/min | "
                 f"both rules (hull) @ {at} | "
                 f"policy @ {at}: recall, FA/min |", "|---" * (len(rates) + 5) + "|"]
        for d in scenarios:
            g = frame[frame.data == d]
            for m in ["ceiling", *models]:
                r = g[g.model == m]
                if r.empty:
                    continue
                name = "**event-level ceiling**" if m == "ceiling" else _model_label(m)
                pol, key = "", "recall" if m == "ceiling" else "hull"
                # the ceiling is its own hull; rows written before the models' hull was
                # recorded (or a policy rate off the table's rates) leave the cell empty
                found = detail[r.index].map(lambda x, k=key: x.get(k, {}).get(at))
                hull = msd(found.astype(float)) if found.notna().all() else ""
                if m != "ceiling":
                    pd_ = detail[r.index].map(lambda x: x["policy"])
                    pol = (f"{msd(pd_.map(lambda x: x['recall']))}, "
                           f"{msd(pd_.map(lambda x: x['false_alarms_per_minute']))}")
                lines.append(f"| {d} | {name} | " + " | ".join(
                    msd(r[f"r{_rate_key(x)}"]) for x in rates)
                    + f" | {msd(r.area)} | {hull} | {pol} |")
            lines.append(f"| {d} | random alarms | " + " | ".join(
                f"{random[_rate_key(x)]:.3f}" for x in rates) + f" | | {random_at:.3f} | |")
            # rows written before this reference was recorded have none
            ceil = detail[g[g.model == "ceiling"].index]
            if len(ceil) and ceil.map(lambda v: "rate_matched_random" in v).all():
                matched = {k: msd(ceil.map(lambda v, k=k: v["rate_matched_random"][k]))
                           for k in map(_rate_key, rates)}
                lines.append(f"| {d} | random alarms, rate-matched | " + " | ".join(
                    matched[_rate_key(x)] for x in rates) + f" | | {matched.get(at, '')} | |")
        fig = self._figure(frame, detail, scenarios, models, rates, lead, ctx.out)
        n_onsets = frame[frame.model == "ceiling"].groupby("data", sort=False).n_test_pos
        counts = "; ".join(f"{d}: {n.mean():.0f}" for d, n in n_onsets)
        seeds = sorted(frame.seed.unique())
        how = ("each seed simulates new recordings and refits the models" if p["new_data"]
               else "the seeds vary the models' randomness, not the data")
        return [("Event level: movements anticipated at a false-alarm rate (held-out "
                 "surgeons)", [
            "Simulated recordings (the default data set at each coupling), split by surgeon "
            "as `benchmarks/bench_online.py`: the last two surgeons are held out, the one "
            "before validates, the others train. Each model is fitted on the training "
            f"surgeons' labelled windows (horizon {p['horizon']:g} s) and streamed "
            f"(`skcam.online.StreamingPredictor`, a tick every {p['hop']} samples) over "
            "the held-out recordings; a movement counts as anticipated when an alarm "
            f"precedes its onset by {lead[0]:g}-{lead[1]:g} s. Alarms: the trace above a "
            f"threshold, then {p['refractory']:g} s without alarm after an alarm and "
            f"{p['movement_refractory']:g} s after a movement. *Both rules (hull)*: the "
            "same, or a run above the threshold alarming again once the refractory period "
            "is over, whichever is better: the upper concave hull of both rules' operating "
            "points, as the ceiling is a hull over alarm plans (so the two are read on "
            "equal terms). *Recall @ r FA/min*: the "
            "best recall over thresholds with at most r false alarms per minute of "
            "non-moving time (`skcam.metrics.event_curve`, `recall_at`: the held-out "
            "operating curve, read as a ROC curve); *area*: the normalised area under its "
            f"envelope up to {_RATE_GRID[-1]:g} FA/min. *Policy*: an `AlarmPolicy` fitted "
            f"on the validation surgeon to {p['policy_rate']:g} FA/min, applied to the "
            "held-out ones (deployable: no held-out threshold choice). The *event-level "
            "ceiling* (`skcam.metrics.event_ceiling`) is the best recall any alarm policy "
            "has in expectation given the simulator's true decision intensity, reaction "
            "delays and movement history: the share of movements predictable at all "
            "(models read at their best held-out threshold can exceed it by noise). "
            "*Random alarms*: Poisson alarms at the same rate "
            "(`random_alarm_recall`); *rate-matched*: the same pooled rate spread over the "
            "held-out recordings in proportion to each one's movement rate "
            "(`rate_matched_alarm_recall`: what knowing a recording's task and surgeon, "
            "and nothing of the timing, gets). "
            f"Mean ± sd over {len(seeds)} seed(s); {how}. "
            f"Held-out movements per seed: {counts}. Coupling 0 is the negative control: "
            "no model should beat rate-matched random alarms there.",
            f"![event level]({fig})",
            "\n".join(lines)])]

    @staticmethod
    def _figure(frame, detail, scenarios, models, rates, lead, out):
        """Recall against false alarms per minute, one panel per data set: each model's
        envelope (mean over seeds, ± 1 sd at the table's rates), the ceiling, random."""
        from ..metrics import random_alarm_recall
        from ._figures import save, style

        with style() as plt:
            fig, axes = plt.subplots(1, len(scenarios), figsize=(3.4 * len(scenarios), 3.0),
                                     sharey=True, squeeze=False)
            x = _RATE_GRID
            at = [i for i, v in enumerate(x) if any(np.isclose(v, r) for r in rates)]
            for ax, d in zip(axes[0], scenarios, strict=True):
                for m in [*models, "ceiling"]:
                    rows = detail[(frame.data == d) & (frame.model == m)]
                    if rows.empty:
                        continue
                    grid = np.array(list(rows.map(lambda v: v["grid"])), dtype=float)
                    mean = grid.mean(0)
                    sd = grid.std(0, ddof=1) if len(grid) > 1 else np.zeros_like(mean)
                    kw = dict(color="tab:red", ls=":", lw=1.2,
                              label="event-level ceiling") if m == "ceiling" else dict(
                        lw=1.0, label=_model_label(m))
                    (line,) = ax.plot(x, mean, **kw)
                    ax.errorbar(x[at], mean[at], yerr=sd[at], fmt="o", ms=2.5, lw=0.8,
                                color=line.get_color())
                ax.plot(x, random_alarm_recall(x, lead), color="0.4", ls="--", lw=0.8,
                        label="random alarms")
                ax.set_title(d)
                ax.set_xlabel("false alarms per minute\n(of non-moving time)")
                ax.set_xlim(0, x[-1])
                ax.tick_params(labelleft=True)
            axes[0][0].set_ylabel(f"movements anticipated\n({lead[0]:g}-{lead[1]:g} s "
                                  "ahead, fraction)")
            axes[0][0].set_ylim(0, None)
            fig.tight_layout()
            handles, labels_ = axes[0][0].get_legend_handles_labels()
            fig.legend(handles, labels_, loc="center left", frameon=False,
                       bbox_to_anchor=(1.0, 0.5))
            return save(fig, out, "online")


register(Online())
