"""What the built-in experiments share: the cells' pipelines, splits, scores and
evaluation, the LSTM experiments' base class and the LSTM cost of a cell."""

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

from ..._factory import camera_model_names, make_camera_pipeline
from ...baselines import TrackingRule, WindowFeatures
from ...ensemble import BalancedEnsembleClassifier
from ...metrics import true_negative_rate, true_positive_rate
from ...model_selection import PaperSplit
from ...nn import PAPER_PARAMS, LSTMClassifier
from ...preprocessing import FEATURES, KinematicFilter, Windower, ZScore
from .._data import held_out_ceiling, held_out_ceiling_scores
from .._figures import label
from .._registry import Experiment
from ._cost import _FLOPS_PER_SECOND, forward_flops, model_seconds

ALL = "+".join(FEATURES)
#: The baselines experiment's models: the preset's LSTM ensemble, a stratified guess, the
#: tracking rule and the factory's classical models (:func:`skcam.make_camera_pipeline`).
BASELINES = ("lstm", "dummy", "tracking", "features-logreg", "geometry-logreg", "features-hgb",
             "minirocket")
#: The study's own models, beside the factory's: the LSTM ensemble of the preset's network
#: (varied by the LSTM experiments) and the summary-feature models of the protocol and leak
#: experiments, which also run on windows filtered over whole recordings.
OWN_MODELS = ("lstm", "dummy", "tracking", "logreg", "logreg_ensemble", "hgb", "hgb_ensemble")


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
    of ``predict_proba``, fit and predict seconds and the fold's Bayes ceiling (and its
    population ceiling, in ``detail``, where the data carry it)."""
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
        population = held_out_ceiling_scores(data, test, ceiling="population")
        if np.isfinite(population[0]):  # simulator version 3: both ceilings
            detail.update(population_ceiling=population[0],
                          population_ceiling_auc=population[1])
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


class LSTMExperiment(Experiment):
    """Shared by the experiments whose cells fit the preset's single network."""

    model_key = "model"

    def network(self, cell, config):
        return cell.get("arch", config.network_name)

    def describe(self, cell, config, sizes=None):
        model = cell.get(self.model_key, "lstm")
        if model != "lstm":
            return camera_model_names().get(model, label(model)), model_seconds(
                aliased(model), n_windows(sizes), config.n_splits)
        net = self.network(cell, config)
        # Each member trains on every training positive and `undersampling` times as
        # many negatives.
        n_pos = (sizes or {}).get("n_pos", 0) * (config.n_splits - 1) / config.n_splits
        members = cell.get("n_members_fit", config.n_estimators)
        cost = lstm_cost(config, net, n_pos * (1 + float(cell.get("undersampling", 1.0))),
                         cell.get("duration", config.duration), members, config.n_splits,
                         (sizes or {}).get("throughput"))
        return f"{members} x {network_text(config, net)}", cost


def n_windows(sizes):
    """Windows of the study's data set, from the dry run's ``sizes`` (0 without them)."""
    sizes = sizes or {}
    return sizes.get("n_pos", 0) + sizes.get("n_neg", 0)


def aliased(model):
    """The factory's name that an alias such as "best" stands for (else ``model``)."""
    import re

    if model == "best":
        found = re.search(r"'([^']+)'", camera_model_names()["best"])
        if found:
            return found.group(1)
    return model


def seeded(config, conditions):
    """Each cell of ``conditions`` once per seed of the preset (seed-major order)."""
    return [{**c, "seed": s} for s in config.seeds for c in conditions]



def scenario(coupling):
    """The report's name of a data set: the study's own (``None``) or a coupling."""
    if coupling is None or not np.isfinite(float(coupling)):
        return "study data"
    return "coupling 0 (negative control)" if float(coupling) == 0 else f"coupling {coupling:g}"


