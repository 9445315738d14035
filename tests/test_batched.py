"""Batched ensemble training (skcam.nn.fit_batched, StackedLSTMNetwork), devices and precision.

Tolerances: every comparison of batched against sequential training is float32 on the
CPU. The two differ only in float rounding (the hand-written batched LSTM sums in another
order than nn.LSTM's fused kernel): measured at most 2.1e-6 on weights (validation="member")
and 2.8e-6 on probabilities (class weights) over the CASES below (/tmp/b2_meas.py in
notes/batched2.md). ``ATOL = 1e-5`` leaves >= 3.5x headroom, while a member that drew any
random stream differently (another seed, another shuffle or dropout mask) or dropped its
class weights differs by more than 1e-3 after one epoch (asserted by the negative controls).
"""

import copy

import numpy as np
import pytest
import torch
from conftest import cpu_has_native_bfloat16
from sklearn.base import clone
from sklearn.tree import DecisionTreeClassifier
from sklearn.utils.estimator_checks import parametrize_with_checks
from skorch.callbacks import EpochTimer

from skcam.ensemble import BalancedEnsembleClassifier
from skcam.nn import LSTMClassifier, LSTMNetwork, StackedLSTMNetwork, fit_batched
from skcam.nn import _stacked as stacked_module
from skcam.nn._precision import resolve_device
from skcam.nn._stacked import _lstm_autograd, _StackedLSTMLayer
from skcam.persistence import load_model, save_model

ATOL = 1e-5
CUDA = torch.cuda.is_available()
needs_cuda = pytest.mark.skipif(not CUDA, reason="needs a CUDA device")


def _windows(n=150, n_pos=40, T=10, C=3, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, T, C))
    y = np.zeros(n, dtype=int)
    y[rng.choice(n, n_pos, replace=False)] = 1
    X[y == 1, -3:, 0] += 1.0
    return X, y


BASE = dict(lr=1e-2, batch_size=16, max_epochs=5, n_threads=1)
CONFIGS = {
    # one layer, early stopping on a validation split
    "lstm8": dict(hidden_sizes=(8,)),
    # the paper's layout: 2 layers, batch norm between them, L2, lr decay; patience 1 makes
    # members stop at different epochs, so the batch shrinks while others train on
    "paper-like": dict(hidden_sizes=(8, 6), n_batchnorm=1, dropout=0.3, l2=1e-3,
                       lr_decay=0.9, patience=1),
    # batch norm on the input and before the head, no early stopping; 68 windows per member
    # (40 positives less the 6 of the shared validation set, twice) in batches of 67 leave a
    # last batch of one window (batch norm falls back to running statistics)
    "bn2-no-es": dict(hidden_sizes=(6,), n_batchnorm=2, early_stopping=False, batch_size=67),
}
# name -> (member parameters, ensemble parameters, whether fit gets groups). The ensemble's
# default validation="shared" gives every member one fixed validation set (the CONFIGS
# cases); "member" lets each member split its own; class weights with members of twice as
# many negatives as positives (weights 0.75 and 1.5, so the weighting is not a no-op)
CASES = {
    **{name: (params, {}, False) for name, params in CONFIGS.items()},
    "shared-groups": (CONFIGS["paper-like"], {}, True),
    "member-split": (CONFIGS["paper-like"], {"validation": "member"}, False),
    "class-weight": ({**CONFIGS["paper-like"], "class_weight": "balanced"},
                     {"majority_per_member": 2.0}, False),
}


def _ensemble(member_training, params, **kwargs):
    return BalancedEnsembleClassifier(
        LSTMClassifier(**{**BASE, **params}), n_estimators=4, random_state=0,
        member_training=member_training, **kwargs,
    )


def _max_weight_diff(a, b):
    sa, sb = a.net_.module_.state_dict(), b.net_.module_.state_dict()
    assert sa.keys() == sb.keys()
    return max((sa[k].double() - sb[k].double()).abs().max().item() for k in sa)


@pytest.fixture(scope="module")
def fitted_pairs():
    X, y = _windows()
    groups = np.arange(len(y)) % 3  # e.g. three recordings
    pairs = {}
    for name, (params, kwargs, with_groups) in CASES.items():
        fit_kwargs = {"groups": groups} if with_groups else {}
        seq = _ensemble("sequential", params, **kwargs).fit(X, y, **fit_kwargs)
        bat = _ensemble("batched", params, **kwargs).fit(X, y, **fit_kwargs)
        pairs[name] = (seq, bat)
    return X, pairs


# --- equal to sequential training -----------------------------------------------------------


@pytest.mark.parametrize("name", list(CASES))
def test_batched_members_equal_sequential_members(fitted_pairs, name):
    X, pairs = fitted_pairs
    seq, bat = pairs[name]
    for a, b in zip(seq.estimators_, bat.estimators_, strict=True):
        assert a.n_iter_ == b.n_iter_
        assert _max_weight_diff(a, b) < ATOL
        np.testing.assert_allclose(b.predict_proba(X), a.predict_proba(X), rtol=0, atol=ATOL)
    np.testing.assert_array_equal(bat.predict(X), seq.predict(X))


@pytest.mark.parametrize("name", list(CASES))
def test_batched_history_equals_sequential_history(fitted_pairs, name):
    _, pairs = fitted_pairs
    seq, bat = pairs[name]
    for a, b in zip(seq.estimators_, bat.estimators_, strict=True):
        ha, hb = a.net_.history, b.net_.history
        assert [set(row) for row in ha] == [set(row) for row in hb]
        for key in ("train_loss", "valid_loss", "valid_acc"):
            if key in ha[0]:
                np.testing.assert_allclose(hb[:, key], ha[:, key], rtol=0, atol=ATOL)
        for key in ("epoch", "train_batch_count", "valid_loss_best", "event_lr"):
            if key in ha[0]:
                assert hb[:, key] == ha[:, key]


def test_batched_members_early_stop_on_the_shared_validation_set(fitted_pairs):
    # every member validates on the ensemble's one set and trains on all of its own samples
    _, pairs = fitted_pairs
    for name in ("lstm8", "shared-groups"):
        _, bat = pairs[name]
        n_valid = bat.validation_samples_.size
        assert n_valid > 0
        for member, samples in zip(bat.estimators_, bat.estimators_samples_, strict=True):
            assert np.intersect1d(samples, bat.validation_samples_).size == 0
            first = member.net_.history[0]
            assert sum(b["valid_batch_size"] for b in first["batches"]
                       if "valid_batch_size" in b) == n_valid
            assert sum(b["train_batch_size"] for b in first["batches"]
                       if "train_batch_size" in b) == samples.size
    _, member_split = pairs["member-split"]
    assert member_split.validation_samples_.size == 0


def test_batched_members_use_the_class_weights(fitted_pairs):
    _, pairs = fitted_pairs
    seq, bat = pairs["class-weight"]
    for a, b in zip(seq.estimators_, bat.estimators_, strict=True):
        weight = b.net_.criterion_.weight
        torch.testing.assert_close(weight, a.net_.criterion_.weight, rtol=0, atol=0)
        # n / (2 n_c) with twice as many negatives as positives: 0.75 and 1.5
        torch.testing.assert_close(weight, torch.tensor([0.75, 1.5]))
    # negative control: the same members trained unweighted differ
    params, kwargs, _ = CASES["class-weight"]
    plain = _ensemble("batched", {**params, "class_weight": None}, **kwargs).fit(*_windows())
    members = zip(plain.estimators_, bat.estimators_, strict=True)
    assert min(_max_weight_diff(m, n) for m, n in members) > 1e-3


def test_fit_batched_with_a_fixed_validation_set_equals_fit():
    X, y = _windows(n=90, n_pos=30)
    Xv, yv = _windows(n=24, n_pos=8, seed=1)
    params = {**BASE, **CONFIGS["paper-like"], "class_weight": {1: 2.0}}
    members = [LSTMClassifier(**params, random_state=s) for s in range(2)]
    fit_batched(members, [X, X[::-1]], [y, y[::-1]], X_valid=Xv, y_valid=yv)
    for member, (Xm, ym), s in zip(members, [(X, y), (X[::-1], y[::-1])], range(2),
                                   strict=True):
        alone = LSTMClassifier(**params, random_state=s).fit(Xm, ym, X_valid=Xv, y_valid=yv)
        assert member.n_iter_ == alone.n_iter_
        assert _max_weight_diff(member, alone) < ATOL
        np.testing.assert_allclose(member.net_.history[:, "valid_loss"],
                                   alone.net_.history[:, "valid_loss"], rtol=0, atol=ATOL)


def test_members_stop_at_different_epochs_and_keep_their_best(fitted_pairs):
    # the configuration is only a test of freezing if members really stopped apart
    _, pairs = fitted_pairs
    seq, bat = pairs["paper-like"]
    n_iters = [m.n_iter_ for m in bat.estimators_]
    assert len(set(n_iters)) > 1 and min(n_iters) < BASE["max_epochs"]
    for member in bat.estimators_:
        if member.n_iter_ < BASE["max_epochs"]:  # stopped: `patience` epochs after its best
            best = int(np.argmin(member.net_.history[:, "valid_loss"]))
            assert member.n_iter_ - 1 - best == CONFIGS["paper-like"]["patience"]
    # frozen at the best epoch: the weights equal the sequential members' (which load their
    # best), tested in test_batched_members_equal_sequential_members


def test_learning_rate_really_decays_in_the_batched_path():
    X, y = _windows(n=60, n_pos=20)
    params = {**BASE, "hidden_sizes": (4,), "lr_decay": 0.5, "early_stopping": False,
              "max_epochs": 3, "batch_size": 64}
    fast, slow = LSTMClassifier(**params, random_state=0), LSTMClassifier(
        **{**params, "lr_decay": 1.0}, random_state=0)
    fit_batched([fast], [X], [y])
    fit_batched([slow], [X], [y])
    assert fast.net_.history[:, "event_lr"] == [1e-2, 5e-3, 2.5e-3]
    # after identical first epochs, a halved learning rate changes the weights
    assert _max_weight_diff(fast, slow) > 1e-4


def test_negative_control_other_seed_differs():
    X, y = _windows()
    a = _ensemble("sequential", CONFIGS["lstm8"]).fit(X, y)
    b = _ensemble("batched", CONFIGS["lstm8"]).set_params(random_state=1).fit(X, y)
    pairs = zip(a.estimators_, b.estimators_, strict=True)
    assert min(_max_weight_diff(m, n) for m, n in pairs) > 1e-3


# --- members are ordinary fitted LSTMClassifiers -----------------------------------------


def test_batched_members_are_ordinary_fitted_classifiers(fitted_pairs):
    X, pairs = fitted_pairs
    seq, bat = pairs["lstm8"]
    for a, b in zip(seq.estimators_, bat.estimators_, strict=True):
        assert type(b) is LSTMClassifier
        assert b.get_params() == a.get_params()
        np.testing.assert_array_equal(b.classes_, a.classes_)
        assert (b.n_features_in_, b.n_channels_in_) == (a.n_features_in_, a.n_channels_in_)
        assert b.predict(X[:5]).shape == (5,)
    refit = clone(bat.estimators_[0]).fit(X, (X[:, -1, 0] > 0).astype(int))
    assert refit.n_iter_ >= 1


def test_batched_ensemble_round_trips_through_persistence(fitted_pairs, tmp_path):
    X, pairs = fitted_pairs
    _, bat = pairs["paper-like"]
    save_model(bat, tmp_path / "model")
    loaded = load_model(tmp_path / "model")
    np.testing.assert_array_equal(loaded.predict_proba(X), bat.predict_proba(X))
    assert loaded.member_training == "batched"


# --- sklearn's estimator checks, batched ----------------------------------------------------


# the sequential hard-vote LSTM ensemble's expected failures (tests/test_ensemble.py): a
# hard-vote predict follows the majority, which can disagree with the argmax of
# decision_function (the mean probability) on borderline samples. Batched members equal
# sequential ones, so the batched ensemble fails the same checks, by the same design.
_HARD_VOTE = "hard-vote predict is not argmax of decision_function"


@pytest.mark.filterwarnings("ignore:Too few windows")
@parametrize_with_checks([BalancedEnsembleClassifier(
    LSTMClassifier(hidden_sizes=(4,), lr=0.05, max_epochs=3, batch_size=32, n_threads=1),
    n_estimators=3, random_state=0, member_training="batched",
)], expected_failed_checks=lambda estimator: {
    "check_classifiers_train": _HARD_VOTE, "check_classifiers_classes": _HARD_VOTE,
})
def test_batched_ensemble_is_sklearn_compatible(estimator, check):
    check(estimator)


# --- validation ----------------------------------------------------------------------------


def test_member_training_is_validated():
    X, y = _windows(n=40, n_pos=10)
    with pytest.raises(ValueError, match="member_training"):
        _ensemble("together", CONFIGS["lstm8"]).fit(X, y)


def test_batched_needs_members_whose_class_fits_clones_together():
    X, y = _windows(n=40, n_pos=10)
    ens = BalancedEnsembleClassifier(DecisionTreeClassifier(), member_training="batched")
    with pytest.raises(ValueError, match="DecisionTreeClassifier has none"):
        ens.fit(X.reshape(len(X), -1), y)


class _TreesTogether(DecisionTreeClassifier):
    """Any estimator class may offer the batched-members protocol."""

    calls = []

    @classmethod
    def fit_batched(cls, members, Xs, ys):
        cls.calls.append(len(members))
        return [m.fit(X_, y_) for m, X_, y_ in zip(members, Xs, ys, strict=True)]


def test_batched_members_go_through_the_member_class_protocol():
    X, y = _windows(n=60, n_pos=15)
    flat = X.reshape(len(X), -1)
    _TreesTogether.calls.clear()
    together = BalancedEnsembleClassifier(_TreesTogether(random_state=0), n_estimators=3,
                                          member_training="batched",
                                          random_state=0).fit(flat, y)
    assert _TreesTogether.calls == [3]  # one call for all members
    alone = BalancedEnsembleClassifier(_TreesTogether(random_state=0), n_estimators=3,
                                       random_state=0).fit(flat, y)
    assert _TreesTogether.calls == [3]  # sequential members never call it
    np.testing.assert_array_equal(together.predict_proba(flat), alone.predict_proba(flat))


def test_fit_batched_rejects_members_that_differ():
    X, y = _windows(n=40, n_pos=10)
    members = [LSTMClassifier(hidden_sizes=(4,)), LSTMClassifier(hidden_sizes=(5,))]
    with pytest.raises(ValueError, match=r"member 1 differs from member 0 in \['hidden_sizes'\]"):
        fit_batched(members, [X, X], [y, y])
    callbacks = [EpochTimer()]
    with pytest.raises(ValueError, match="does not run skorch callbacks"):
        fit_batched([LSTMClassifier(callbacks=callbacks), LSTMClassifier(callbacks=callbacks)],
                    [X, X], [y, y])
    with pytest.raises(ValueError, match="LSTMClassifier members only"):
        fit_batched([DecisionTreeClassifier()], [X], [y])
    with pytest.raises(ValueError, match="equally shaped data"):
        fit_batched([LSTMClassifier(), LSTMClassifier()], [X, X[:30]], [y, y[:30]])
    with pytest.raises(ValueError, match="one X and one y per classifier"):
        fit_batched([LSTMClassifier()], [X, X], [y])
    with pytest.raises(ValueError, match="both X_valid and y_valid"):
        fit_batched([LSTMClassifier()], [X], [y], X_valid=X)
    with pytest.raises(ValueError, match=r"y_valid has classes \[7\]"):
        fit_batched([LSTMClassifier()], [X], [y], X_valid=X[:4], y_valid=[0, 1, 7, 0])
    with pytest.raises(ValueError, match="class_weight names classes"):
        fit_batched([LSTMClassifier(class_weight={3: 2.0})], [X], [y])


# --- the stacked module ----------------------------------------------------------------


@pytest.mark.parametrize("hidden_sizes,n_batchnorm", [((8,), 2), ((8, 4), 1), ((8, 4), 2)])
def test_stacked_forward_replays_each_members_dropout(hidden_sizes, n_batchnorm):
    torch.manual_seed(0)
    nets = [LSTMNetwork(3, hidden_sizes, dropout=0.3, n_batchnorm=n_batchnorm)
            for _ in range(3)]
    stacked = StackedLSTMNetwork(nets)
    stacked.generators = [torch.Generator().manual_seed(s) for s in range(3)]
    x = torch.randn(3, 5, 7, 3)
    out = stacked(x)
    for m, net in enumerate(nets):
        torch.manual_seed(m)  # the member's own network draws from the global generator
        torch.testing.assert_close(out[m], net(x[m]), rtol=0, atol=ATOL)
        state = stacked.member_state_dict(m)  # running statistics updated alike
        for key, value in net.state_dict().items():
            torch.testing.assert_close(state[key], value, rtol=0, atol=ATOL)


def test_keep_members_slices_the_optimizer_state():
    torch.manual_seed(0)
    x, target = torch.randn(3, 6, 5, 2), torch.randint(0, 2, (3, 6))

    def step(model, optimizer, members):
        logits = model(x[members])
        loss = torch.nn.functional.cross_entropy(
            logits.reshape(-1, 2), target[members].reshape(-1), reduction="none"
        ).view(len(members), -1).mean(dim=1).sum()  # members' losses are independent
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    full = StackedLSTMNetwork([LSTMNetwork(2, (4,)) for _ in range(3)]).eval()
    optimizer = torch.optim.Adam(full.parameters(), lr=0.1)
    step(full, optimizer, [0, 1, 2])
    kept, kept_optimizer = copy.deepcopy((full, optimizer))  # one memo: shared params
    kept.keep_members([2, 0], kept_optimizer)
    step(full, optimizer, [0, 1, 2])
    step(kept, kept_optimizer, [2, 0])  # Adam's second step uses the sliced moments
    for pos, m in enumerate((2, 0)):
        for key, value in kept.member_state_dict(pos).items():
            torch.testing.assert_close(value, full.member_state_dict(m)[key])
    assert kept.n_members == 2 and kept.head_bias.shape[0] == 2


@pytest.mark.parametrize("last_only", [True, False])
def test_hand_written_lstm_backward_is_the_true_gradient(last_only):
    # float64 finite differences (gradcheck's own tolerances), and the autograd path
    torch.manual_seed(0)
    args = [torch.randn(2, 3, 4, 2, dtype=torch.float64, requires_grad=True),
            *(torch.randn(2, 12, w, dtype=torch.float64, requires_grad=True) for w in (2, 3)),
            *(torch.randn(2, 12, dtype=torch.float64, requires_grad=True) for _ in range(2))]
    assert torch.autograd.gradcheck(lambda *a: _StackedLSTMLayer.apply(*a, last_only), args)
    fused = torch.autograd.grad(_StackedLSTMLayer.apply(*args, last_only).sum(), args)
    plain = torch.autograd.grad(_lstm_autograd(*args, last_only).sum(), args)
    for a, b in zip(fused, plain, strict=True):
        torch.testing.assert_close(a, b)


def test_hand_written_lstm_backward_under_bfloat16_autocast():
    # products in bfloat16 (8 mantissa bits: ~4e-3 relative error each), states in float32:
    # gradients stay within a few percent of float32's and come back in float32
    torch.manual_seed(0)
    args = [torch.randn(2, 6, 5, 3, requires_grad=True),
            *(torch.randn(2, 16, w).mul_(0.3).requires_grad_() for w in (3, 4)),
            *(torch.zeros(2, 16, requires_grad=True) for _ in range(2))]
    full = torch.autograd.grad(_StackedLSTMLayer.apply(*args, False).sum(), args)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        half = torch.autograd.grad(_StackedLSTMLayer.apply(*args, False).sum(), args)
    for a, b in zip(full, half, strict=True):
        assert b.dtype == torch.float32
        assert 0 < (a - b).abs().max() <= 0.05 * a.abs().max()


def test_batched_with_hand_written_backward_equals_sequential(monkeypatch):
    # the small test nets use autograd by default; force the large-layer path
    monkeypatch.setattr(stacked_module, "_FUSED_MIN_HIDDEN", 1)
    X, y = _windows()
    seq = _ensemble("sequential", CONFIGS["paper-like"]).fit(X, y)
    bat = _ensemble("batched", CONFIGS["paper-like"]).fit(X, y)
    for a, b in zip(seq.estimators_, bat.estimators_, strict=True):
        assert a.n_iter_ == b.n_iter_
        assert _max_weight_diff(a, b) < ATOL


def test_stacked_network_rejects_mixed_architectures():
    with pytest.raises(ValueError, match="one architecture"):
        StackedLSTMNetwork([LSTMNetwork(3, (4,)), LSTMNetwork(3, (5,))])


# --- devices and precision -----------------------------------------------------------------


def test_device_auto_resolves_to_cuda_only_when_available(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_device("auto") == "cpu"
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert resolve_device("auto") == "cuda"
    assert resolve_device("cuda:1") == "cuda:1"


def test_device_auto_trains_on_the_cpu_here():
    if CUDA:
        pytest.skip("CUDA present: covered by the cuda tests")
    X, y = _windows(n=60, n_pos=20)
    clf = LSTMClassifier(hidden_sizes=(4,), max_epochs=2, device="auto", random_state=0)
    clf.fit(X, y)
    assert clf.net_.device == "cpu" and clf.device == "auto"
    ref = LSTMClassifier(hidden_sizes=(4,), max_epochs=2, random_state=0).fit(X, y)
    np.testing.assert_array_equal(clf.predict_proba(X), ref.predict_proba(X))


def test_bfloat16_autocast_changes_results_slightly_on_cpu():
    # bfloat16 keeps 8 mantissa bits (relative error 2**-9 per product): probabilities of
    # these small nets move by ~1e-3 (measured 0.8e-3 to 1.3e-3), never by 0.05.
    # A CPU without native bfloat16 has no bfloat16 LSTM in oneDNN: both paths refuse it
    # (the decision itself is tested on both branches in test_precision.py).
    X, y = _windows(n=60, n_pos=20)
    params = dict(hidden_sizes=(8, 4), n_batchnorm=1, max_epochs=2, random_state=0)
    if not cpu_has_native_bfloat16():
        with pytest.raises(ValueError, match="this CPU lacks native bfloat16"):
            LSTMClassifier(**params, precision="bfloat16").fit(X, y)
        with pytest.raises(ValueError, match="this CPU lacks native bfloat16"):
            fit_batched([LSTMClassifier(**params, precision="bfloat16")], [X], [y])
        return
    full = LSTMClassifier(**params).fit(X, y)
    half = LSTMClassifier(**params, precision="bfloat16").fit(X, y)
    assert half.net_.precision == "bfloat16"  # really under bfloat16 autocast
    diff = np.abs(full.predict_proba(X) - half.predict_proba(X)).max()
    assert 0 < diff < 0.05
    batched = fit_batched([LSTMClassifier(**params, precision="bfloat16")], [X], [y])[0]
    assert 0 < np.abs(batched.predict_proba(X) - full.predict_proba(X)).max() < 0.05


def test_float16_on_cpu_is_refused():
    X, y = _windows(n=40, n_pos=10)
    with pytest.raises(ValueError, match="float16' needs a CUDA device"):
        LSTMClassifier(precision="float16", device="cpu").fit(X, y)
    with pytest.raises(ValueError, match="precision"):
        LSTMClassifier(precision="half").fit(X, y)


@needs_cuda
def test_cuda_classifier_trains_with_pinned_batches():
    X, y = _windows(n=80, n_pos=30)
    clf = LSTMClassifier(hidden_sizes=(8,), max_epochs=2, device="cuda", random_state=0)
    clf.fit(X, y)
    assert next(clf.net_.module_.parameters()).is_cuda
    assert clf.net_.iterator_train__pin_memory is True
    assert clf.predict_proba(X).shape == (80, 2)


@needs_cuda
def test_cuda_batched_equals_sequential(monkeypatch):
    monkeypatch.setattr(torch.backends.cuda.matmul, "allow_tf32", False)
    monkeypatch.setattr(torch.backends.cudnn, "allow_tf32", False)
    X, y = _windows()
    params = {**CONFIGS["paper-like"], "device": "cuda"}
    seq = _ensemble("sequential", params).fit(X, y)
    bat = _ensemble("batched", params).fit(X, y)
    for a, b in zip(seq.estimators_, bat.estimators_, strict=True):
        assert a.n_iter_ == b.n_iter_
        np.testing.assert_allclose(b.predict_proba(X), a.predict_proba(X), rtol=0, atol=1e-4)


@needs_cuda
@pytest.mark.parametrize("precision", ["bfloat16", "float16"])
def test_cuda_mixed_precision_trains_close_to_float32(precision):
    X, y = _windows(n=80, n_pos=30)
    params = dict(hidden_sizes=(8,), max_epochs=3, device="cuda", random_state=0)
    full = LSTMClassifier(**params).fit(X, y)
    half = LSTMClassifier(**params, precision=precision).fit(X, y)
    assert np.abs(full.predict_proba(X) - half.predict_proba(X)).max() < 0.05
    ens = _ensemble("batched", {**CONFIGS["lstm8"], "device": "cuda", "precision": precision})
    assert ens.fit(X, y).predict_proba(X).shape == (len(X), 2)


def test_scaled_loss_gradients_are_unscaled_before_the_callbacks_see_them():
    """Gradient clipping (the streaming net's) must see true gradients under float16's
    loss scaling: the mixin unscales right after backward. A CPU scaler (enabled) stands
    in for CUDA's float16 one; without the unscaling the callback would see 2**16 x."""
    from skorch import NeuralNetClassifier
    from skorch.callbacks import Callback

    from skcam.nn._precision import AutocastMixin

    class Norms(Callback):
        def initialize(self):
            self.seen = []
            return self

        def on_grad_computed(self, net, named_parameters, **kwargs):
            self.seen.append(float(torch.cat([p.grad.flatten()
                                              for _, p in named_parameters]).norm()))

    class Scaled(AutocastMixin, NeuralNetClassifier):
        def initialize(self):
            super().initialize()
            self.scaler_ = torch.amp.GradScaler("cpu", init_scale=2.0**16, enabled=True)
            return self

    X = np.random.default_rng(0).standard_normal((32, 4)).astype(np.float32)
    y = np.arange(32) % 2
    norms = {}
    for name, cls, extra in (("scaled", Scaled, {"precision": "bfloat16"}),
                             ("plain", NeuralNetClassifier, {})):
        torch.manual_seed(0)
        net = cls(torch.nn.Linear, module__in_features=4, module__out_features=2,
                  criterion=torch.nn.CrossEntropyLoss, max_epochs=1, batch_size=32,
                  train_split=None, callbacks=[("norms", Norms())], **extra).fit(X, y)
        norms[name] = dict(net.callbacks_)["norms"].seen[0]
    # bfloat16 autocast rounds the products (relative 2**-9): the norms agree to ~1 %
    assert norms["scaled"] == pytest.approx(norms["plain"], rel=0.01)
