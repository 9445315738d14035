"""Tests for skcam.nn: the paper's LSTM module and LSTMClassifier."""

import math
import pickle
import warnings

import numpy as np
import pytest
import torch
from sklearn.base import clone
from sklearn.utils.estimator_checks import estimator_checks_generator, parametrize_with_checks
from skorch.callbacks import Callback
from skorch.dataset import ValidSplit

from skcam.nn import PAPER_PARAMS, LSTMClassifier, LSTMNetwork, batchnorm_slots

# Tiny and single-threaded: the estimator checks fit dozens of times, and 2-thread torch
# crawls when another process holds a core (DESIGN.md, known traps).
TINY = dict(hidden_sizes=(4,), lr=0.05, max_epochs=3, batch_size=32, n_threads=1, random_state=0)
TINY_DEEP = dict(TINY, hidden_sizes=(4, 3), n_batchnorm=2, l2=1e-3, lr_decay=0.9)


def _separable(n=300, T=12, C=3, seed=0):
    """Class = sign of the mean of channel 0 over the last 4 steps, with a margin."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, T, C))
    y = (X[:, -4:, 0].mean(axis=1) > 0).astype(int)
    X[:, -4:, 0] += 0.5 * (2 * y[:, np.newaxis] - 1)  # push the means away from 0: same sign
    return X, y


class _Probe(Callback):
    """Records, per training batch, the optimizer's real lr and torch's thread count."""

    def initialize(self):
        self.lrs, self.threads, self.states = [], [], []
        return self

    def on_batch_begin(self, net, batch=None, training=False, **kwargs):
        if training:
            self.lrs.append((len(net.history) - 1, net.optimizer_.param_groups[0]["lr"]))
            self.threads.append(torch.get_num_threads())

    def on_epoch_end(self, net, **kwargs):
        self.states.append({k: v.clone() for k, v in net.module_.state_dict().items()})


def _probe(clf):
    return dict(clf.net_.callbacks_)["probe"]


# --- sklearn's estimator checks ------------------------------------------------------------


@pytest.mark.filterwarnings("ignore:Too few windows")  # the checks' 10-20 sample fits
@parametrize_with_checks(
    [LSTMClassifier(**TINY), LSTMClassifier(**TINY_DEEP)],
    # the check demands > 87 % accuracy from class weights on a problem that the tiny,
    # 3-epoch nets (kept tiny so the checks stay fast) cannot learn; class weights are
    # tested in test_balanced_class_weight_weighs_the_training_loss_only
    expected_failed_checks=lambda e: {"check_class_weight_classifiers": "3-epoch tiny net"},
)
def test_sklearn_compatible(estimator, check):
    check(estimator)


def test_estimator_checks_really_run():
    # An estimator whose tags refuse 2-D input gets only the clone check; ours gets them all.
    names = {
        getattr(check, "func", check).__name__
        for _, check in estimator_checks_generator(LSTMClassifier(**TINY), mark="skip")
    }
    assert len(names) > 40
    assert {"check_classifiers_train", "check_fit_idempotent", "check_estimators_pickle",
            "check_methods_subset_invariance"} <= names


# --- the module ----------------------------------------------------------------------------


@pytest.mark.parametrize("n_layers, n_bn, slots", [
    (1, 0, ()), (1, 1, (1,)), (1, 2, (0, 1)), (2, 0, ()), (2, 1, (1,)), (2, 2, (1, 2)),
])
def test_batchnorm_slots(n_layers, n_bn, slots):
    assert batchnorm_slots(n_layers, n_bn) == slots
    net = LSTMNetwork(n_channels=5, hidden_sizes=(6, 4)[:n_layers], n_batchnorm=n_bn)
    widths = (5, 6, 4)  # width entering each slot: input, after block 1, after block 2
    assert {k: bn.num_features for k, bn in net.batchnorms.items()} == {
        str(s): widths[s] for s in slots
    }


def test_paper_network_places_one_batchnorm_between_the_blocks():
    net = LSTMNetwork(n_channels=21, **{k: PAPER_PARAMS[k] for k in
                                        ("hidden_sizes", "dropout", "n_batchnorm")})
    assert [lstm.hidden_size for lstm in net.lstms] == [1100, 300]
    assert list(net.batchnorms) == ["1"] and net.batchnorms["1"].num_features == 1100
    assert net.dropout.p == 0.2 and net.head.out_features == 2


def test_batchnorm_survives_a_single_window_batch_in_training():
    net = LSTMNetwork(n_channels=2, hidden_sizes=(3,), n_batchnorm=2).train()
    assert net(torch.randn(1, 1, 2)).shape == (1, 2)


def test_init_std_matches_paper():
    torch.manual_seed(0)
    net = LSTMNetwork(n_channels=21, hidden_sizes=(64, 32))
    for lstm in net.lstms:
        sigma = math.sqrt(2 / lstm.hidden_size)
        for name, w in lstm.named_parameters():
            w = w.detach().double().ravel()
            if name.startswith("weight"):
                n = w.numel()
                # sample std of n normals: standard error sigma / sqrt(2 (n - 1)); allow 5 of them
                assert abs(w.std().item() - sigma) < 5 * sigma / math.sqrt(2 * (n - 1))
                assert abs(w.mean().item()) < 5 * sigma / math.sqrt(n)
            else:
                h = lstm.hidden_size
                expected = torch.zeros(4 * h, dtype=torch.float64)
                if name.startswith("bias_ih"):
                    expected[h:2 * h] = 1.0  # forget gate
                assert torch.equal(w, expected)


def test_bad_hidden_sizes():
    with pytest.raises(ValueError, match="1 or 2"):
        LSTMNetwork(n_channels=2, hidden_sizes=(4, 4, 4))
    X, y = _separable(n=40)
    for bad in [(), (4, 0), (1.5,), (4, 4, 4)]:
        with pytest.raises(ValueError, match="hidden_sizes"):
            LSTMClassifier(**dict(TINY, hidden_sizes=bad)).fit(X, y)


# --- learning, reproducibility, persistence ------------------------------------------------


def test_learns_a_separable_3d_problem():
    X, y = _separable(n=700, seed=0)
    X_test, y_test = _separable(n=300, seed=1)
    clf = LSTMClassifier(hidden_sizes=(16,), lr=1e-2, max_epochs=15, n_threads=1,
                         random_state=0).fit(X, y)
    assert clf.score(X_test, y_test) > 0.9
    assert clf.n_features_in_ == 12 and clf.n_channels_in_ == 3
    assert clf.net_.module_.lstms[0].input_size == 3


def test_decision_function_and_log_proba_come_from_the_logits():
    X, y = _separable(n=80)
    clf = LSTMClassifier(**TINY).fit(X, y)
    with torch.no_grad():
        logits = clf.net_.module_.eval()(torch.as_tensor(X, dtype=torch.float32)).double()
    np.testing.assert_allclose(clf.decision_function(X), (logits[:, 1] - logits[:, 0]).numpy(),
                               rtol=1e-6, atol=1e-6)
    log_proba = clf.predict_log_proba(X)
    np.testing.assert_allclose(np.exp(log_proba), clf.predict_proba(X), atol=1e-6)
    np.testing.assert_array_equal(clf.decision_function(X) > 0, clf.predict(X) == 1)


def test_decision_function_multiclass_gives_one_logit_per_class():
    X, y = _separable(n=90)
    y3 = y + (X[:, -1, 1] > 1).astype(int)  # classes 0, 1, 2
    clf = LSTMClassifier(**TINY).fit(X, y3)
    scores = clf.decision_function(X)
    assert scores.shape == (90, 3)
    np.testing.assert_array_equal(clf.classes_[np.argmax(scores, axis=1)], clf.predict(X))


def test_2d_input_is_one_channel():
    X, y = _separable(n=60)
    clf = LSTMClassifier(**TINY).fit(X[:, :, 0], y)
    assert (clf.n_features_in_, clf.n_channels_in_) == (12, 1)
    with pytest.raises(ValueError, match="channels"):
        clf.predict(X)


def test_same_random_state_same_predictions():
    X, y = _separable(n=120)
    params = dict(TINY, hidden_sizes=(8, 4), n_batchnorm=1, dropout=0.3, max_epochs=4)
    p1 = LSTMClassifier(**params).fit(X, y).predict_proba(X)
    p2 = LSTMClassifier(**params).fit(X, y).predict_proba(X)
    p3 = LSTMClassifier(**dict(params, random_state=1)).fit(X, y).predict_proba(X)
    np.testing.assert_array_equal(p1, p2)
    assert not np.allclose(p1, p3)


def test_fit_leaves_global_torch_rng_alone():
    X, y = _separable(n=60)
    state = torch.random.get_rng_state()
    LSTMClassifier(**TINY).fit(X, y)
    assert torch.equal(torch.random.get_rng_state(), state)


def test_pickle_round_trip():
    X, y = _separable(n=80)
    clf = LSTMClassifier(**dict(TINY, n_batchnorm=1)).fit(X, y)
    clone_ = pickle.loads(pickle.dumps(clf))
    np.testing.assert_array_equal(clone_.predict_proba(X), clf.predict_proba(X))


def test_string_labels_and_multiclass():
    X, _ = _separable(n=90)
    y = np.array(["a", "b", "c"])[np.arange(90) % 3]
    clf = LSTMClassifier(**TINY).fit(X, y)
    np.testing.assert_array_equal(clf.classes_, ["a", "b", "c"])
    assert clf.predict_proba(X).shape == (90, 3)
    assert set(clf.predict(X)) <= {"a", "b", "c"}


# --- training recipe -----------------------------------------------------------------------


def test_optimizer_lr_really_decays_per_epoch():
    X, y = _separable(n=100)
    lr, decay = 0.01, 0.8
    clf = LSTMClassifier(**dict(TINY, lr=lr, lr_decay=decay, max_epochs=5, early_stopping=False,
                                callbacks=[("probe", _Probe())])).fit(X, y)
    seen = _probe(clf).lrs
    assert {epoch for epoch, _ in seen} == set(range(5))
    for epoch, real_lr in seen:  # every batch of epoch k trains with lr * decay**k
        assert real_lr == pytest.approx(lr * decay**epoch, rel=1e-12)
    np.testing.assert_allclose(clf.net_.history[:, "event_lr"], lr * decay ** np.arange(5))


def test_no_scheduler_without_decay():
    X, y = _separable(n=60)
    clf = LSTMClassifier(**dict(TINY, callbacks=[("probe", _Probe())])).fit(X, y)
    assert "lr_scheduler" not in dict(clf.net_.callbacks_)
    assert {real_lr for _, real_lr in _probe(clf).lrs} == {TINY["lr"]}


def test_l2_penalty_adds_l2_times_squared_lstm_weights():
    X, y = _separable(n=64)
    l2 = 0.01
    clf = LSTMClassifier(**dict(TINY, hidden_sizes=(6, 5), n_batchnorm=2, l2=l2)).fit(X, y)
    net = clf.net_
    Xb = torch.as_tensor(X[:16], dtype=torch.float32)
    yb = torch.as_tensor(y[:16])
    with torch.no_grad():
        y_pred = net.module_.eval()(Xb)
        cross_entropy = torch.nn.functional.cross_entropy(y_pred, yb)
        train_loss = net.get_loss(y_pred, yb, X=Xb, training=True)
        valid_loss = net.get_loss(y_pred, yb, X=Xb, training=False)
    # Only LSTM weight matrices: not the biases, the batch norms or the head.
    squares = sum(
        (p.detach().double() ** 2).sum().item()
        for name, p in net.module_.named_parameters()
        if name.startswith("lstms.") and ".weight_" in name
    )
    assert len([n for n, _ in net.module_.named_parameters() if ".weight_" in n]) == 4
    assert train_loss.item() - cross_entropy.item() == pytest.approx(l2 * squares, rel=1e-5)
    assert valid_loss.item() == pytest.approx(cross_entropy.item(), rel=1e-6)


def test_early_stopping_stops_and_restores_best_weights():
    # Random labels and a large lr: the validation loss soon rises.
    rng = np.random.default_rng(0)
    X = rng.normal(size=(200, 8, 2))
    y = rng.integers(0, 2, size=200)
    patience, max_epochs = 3, 40
    clf = LSTMClassifier(hidden_sizes=(16,), lr=0.05, max_epochs=max_epochs, patience=patience,
                         validation_fraction=0.25, n_threads=1, random_state=0,
                         callbacks=[("probe", _Probe())]).fit(X, y)
    valid_loss = np.array(clf.net_.history[:, "valid_loss"])
    best = int(np.argmin(valid_loss))
    assert clf.n_iter_ < max_epochs
    assert clf.n_iter_ == best + 1 + patience  # stopped after `patience` epochs without gain
    assert np.all(valid_loss[best + 1:] >= valid_loss[best])
    restored = clf.net_.module_.state_dict()
    best_state = _probe(clf).states[best]
    last_state = _probe(clf).states[-1]
    assert all(torch.equal(restored[k], best_state[k]) for k in restored)
    assert not all(torch.equal(restored[k], last_state[k]) for k in restored)
    split = clf.net_.train_split
    assert isinstance(split, ValidSplit) and split.stratified and split.cv == 0.25


def test_without_early_stopping_trains_all_epochs_on_all_data():
    X, y = _separable(n=60)
    clf = LSTMClassifier(**dict(TINY, early_stopping=False, max_epochs=4)).fit(X, y)
    assert clf.n_iter_ == 4 and clf.net_.train_split is None
    assert clf.net_.history[-1, "batches", 0, "train_batch_size"] == 32


def test_too_small_for_a_stratified_split_warns_and_trains_on_everything():
    X, y = _separable(n=8)
    y[:] = [0, 0, 0, 0, 0, 0, 0, 1]
    with pytest.warns(UserWarning, match="stratified"):
        clf = LSTMClassifier(**TINY).fit(X, y)
    assert clf.n_iter_ == TINY["max_epochs"] and clf.net_.train_split is None


def test_threads_set_during_fit_and_restored():
    X, y = _separable(n=60)
    before = torch.get_num_threads()
    clf = LSTMClassifier(**dict(TINY, n_threads=1, callbacks=[("probe", _Probe())])).fit(X, y)
    assert set(_probe(clf).threads) == {1}
    assert torch.get_num_threads() == before
    clf.predict(X)
    assert torch.get_num_threads() == before


def test_user_callbacks_are_not_mutated():
    X, y = _separable(n=60)
    probe = _Probe()
    clf = LSTMClassifier(**dict(TINY, callbacks=[("probe", probe)])).fit(X, y)
    assert not hasattr(probe, "lrs") and clf.callbacks[0][1] is probe


# --- bad input, presets --------------------------------------------------------------------


def test_single_class_is_rejected():
    X, y = _separable(n=30)
    with pytest.raises(ValueError, match="at least 2 classes; got 1 class"):
        LSTMClassifier(**TINY).fit(X, np.zeros(30))


def test_nan_is_rejected():
    X, y = _separable(n=30)
    X[3, 2, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        LSTMClassifier(**TINY).fit(X, y)


def test_4d_input_is_rejected():
    with pytest.raises(ValueError, match="dimensions"):
        LSTMClassifier(**TINY).fit(np.zeros((10, 3, 2, 2)), np.arange(10) % 2)


@pytest.mark.parametrize("param, value", [
    ("n_batchnorm", 3), ("dropout", 1.0), ("lr_decay", 1.5), ("validation_fraction", 1.0),
])
def test_invalid_parameters(param, value):
    X, y = _separable(n=30)
    with pytest.raises(ValueError, match=param):
        LSTMClassifier(**{**TINY, param: value}).fit(X, y)


def test_paper_preset():
    clf = LSTMClassifier.paper(random_state=3)
    params = clf.get_params()
    assert {k: params[k] for k in PAPER_PARAMS} == PAPER_PARAMS
    assert params["random_state"] == 3
    assert PAPER_PARAMS["hidden_sizes"] == (1100, 300) and PAPER_PARAMS["lr_decay"] == 0.99
    assert clone(clf).get_params() == params


def test_default_is_small():
    params = LSTMClassifier().get_params()
    assert params["hidden_sizes"] == (32,) and params["max_epochs"] == 20
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        LSTMClassifier(**TINY).fit(*_separable(n=60))


def test_fixed_validation_set_is_used_for_early_stopping():
    X, y = _separable(n=120)
    clf = LSTMClassifier(**TINY).fit(X[:100], y[:100], X_valid=X[100:], y_valid=y[100:])
    assert clf.net_.history[0, "batches", -1, "valid_batch_size"] == 20
    assert sum(b.get("train_batch_size", 0) for b in clf.net_.history[0, "batches"]) == 100
    with pytest.raises(ValueError, match="both"):
        LSTMClassifier(**TINY).fit(X, y, X_valid=X)


def test_balanced_class_weight_weighs_the_training_loss_only():
    X, y = _separable(n=120)
    y[:90] = 0  # imbalanced: 30 % positives or fewer
    clf = LSTMClassifier(**TINY, class_weight="balanced").fit(X, y)
    counts = np.bincount(y)
    expected = len(y) / (2 * counts)
    np.testing.assert_allclose(clf.net_.criterion_.weight.numpy(), expected, rtol=1e-6)
    logits = torch.randn(6, 2)
    target = torch.tensor([0, 1, 1, 0, 1, 0])
    plain = torch.nn.functional.cross_entropy(logits, target)
    assert float(clf.net_.get_loss(logits, target, training=False)) == pytest.approx(float(plain))
    assert float(clf.net_.get_loss(logits, target, training=True)) != pytest.approx(float(plain))
    with pytest.raises(ValueError, match="absent from y"):
        LSTMClassifier(**TINY, class_weight={7: 2.0}).fit(X, y)


# --- fitted state as plain data (module_, get_fitted_state, from_fitted_state) ------------


@pytest.fixture(scope="module")
def fitted_deep():
    X, y = _separable(n=80)
    labels = np.where(y == 1, "move", "still")  # string classes survive the round trip
    return X, LSTMClassifier(**TINY_DEEP).fit(X, labels)


def test_fitted_state_is_plain_data_and_rebuilds_identical_predictions(fitted_deep):
    import json

    X, clf = fitted_deep
    state = clf.get_fitted_state()
    text = json.dumps({"params": state["params"], "attributes": state["attributes"]})
    assert all(isinstance(a, np.ndarray) for a in state["arrays"].values())
    # through JSON text, as a file would carry it
    plain = json.loads(text)
    rebuilt = LSTMClassifier.from_fitted_state({**plain, "arrays": state["arrays"]})
    np.testing.assert_array_equal(rebuilt.predict_proba(X), clf.predict_proba(X))
    np.testing.assert_array_equal(rebuilt.predict(X), clf.predict(X))
    assert rebuilt.get_params() == clf.get_params()
    assert rebuilt.classes_.tolist() == ["move", "still"] and rebuilt.n_iter_ == clf.n_iter_


def test_module_is_the_fitted_torch_network(fitted_deep):
    X, clf = fitted_deep
    assert isinstance(clf.module_, torch.nn.Module) and clf.module_ is clf.net_.module_
    clf.module_.eval()
    with torch.no_grad():
        logits = clf.module_(torch.from_numpy(X[:5].astype(np.float32)))
    np.testing.assert_allclose(torch.softmax(logits, 1).numpy(), clf.predict_proba(X[:5]),
                               rtol=1e-5, atol=1e-6)


def test_unfitted_classifier_has_no_module_or_state():
    from sklearn.exceptions import NotFittedError

    with pytest.raises(NotFittedError):
        _ = LSTMClassifier().module_
    with pytest.raises(NotFittedError):
        LSTMClassifier().get_fitted_state()


def test_fitted_state_refuses_parameters_that_are_not_plain_data():
    X, y = _separable(n=60)
    clf = LSTMClassifier(**dict(TINY, callbacks=[("probe", _Probe())])).fit(X, y)
    with pytest.raises(ValueError, match="callbacks"):
        clf.get_fitted_state()
    clf = LSTMClassifier(**dict(TINY, random_state=np.random.RandomState(0))).fit(X, y)
    with pytest.raises(ValueError, match="random_state"):
        clf.get_fitted_state()


def _tamper(state, *, params=None, attributes=None, arrays=None):
    return {"params": {**state["params"], **(params or {})},
            "attributes": {**state["attributes"], **(attributes or {})},
            "arrays": {**state["arrays"], **(arrays or {})}}


@pytest.mark.parametrize("change, match", [
    # a 20000-unit layer would make torch allocate GBs: refused from the shapes alone
    (dict(params={"hidden_sizes": [20000, 3]}), "shape"),
    (dict(params={"no_such": 1}), "unknown parameters"),
    (dict(params={"dropout": 2.0}), "dropout"),
    (dict(attributes={"n_channels_in_": 10**9}), "shape"),
    (dict(attributes={"n_channels_in_": True}), "n_channels_in_"),
    (dict(attributes={"classes_": ["a"]}), "classes_"),
    (dict(attributes={"classes_": ["a", "a"]}), "repeated"),
    (dict(arrays={"head.weight": np.zeros((2, 2), np.float32)}), "head.weight"),
    (dict(arrays={"head.bias": np.array([np.nan, 0], np.float32)}), "finite"),
    (dict(arrays={"extra": np.zeros(1)}), "not the parameters"),
])
def test_malformed_fitted_state_is_refused_before_allocating(fitted_deep, change, match):
    _, clf = fitted_deep
    with pytest.raises(ValueError, match=match):
        LSTMClassifier.from_fitted_state(_tamper(clf.get_fitted_state(), **change))


def test_rebuilding_leaves_torch_random_state_alone(fitted_deep):
    _, clf = fitted_deep
    state = clf.get_fitted_state()
    before = torch.random.get_rng_state()
    LSTMClassifier.from_fitted_state(state)
    assert torch.equal(torch.random.get_rng_state(), before)


@pytest.mark.parametrize("method", ["predict_proba", "predict", "predict_log_proba",
                                    "decision_function"])
def test_values_beyond_float32_are_refused_not_nan(fitted_deep, method):
    # 1e39 is finite in float64 but inf in float32, the network's dtype: before, NaN / class 0
    X, clf = fitted_deep
    X = X[:5].copy()
    X[3, 2, 1] = 1e39
    with pytest.raises(ValueError, match=r"window 3 holds 1e\+39, which is not finite in "
                                         "float32"):
        getattr(clf, method)(X)


def test_values_beyond_float32_are_refused_at_fit():
    X, y = _separable(n=60)
    X[7, 0, 0] = -1e300
    with pytest.raises(ValueError, match="window 7 holds -1e\\+300"):
        LSTMClassifier(**TINY).fit(X, y)


def test_a_changed_window_length_is_named_as_such(fitted_deep):
    # before: only "X has 10 features, but ... expecting 12 features": they are time steps
    X, clf = fitted_deep
    with pytest.raises(ValueError, match=r"window length changed: windows of 10 time steps "
                                         r"were given, 12 were seen in fit"):
        clf.predict(X[:, :10])
