"""compile_classifier reaches estimators only through their public surface."""

import re
from pathlib import Path

import numpy as np
import pytest
import torch
from sklearn.base import BaseEstimator, ClassifierMixin

from skcam.online import compile_classifier, networks_of, onnx_available

ONLINE = Path(__file__).resolve().parents[1] / "skcam" / "online"


class _LastStep(torch.nn.Module):
    def __init__(self, n_channels, seed):
        super().__init__()
        torch.manual_seed(seed)
        self.linear = torch.nn.Linear(n_channels, 2)

    def forward(self, x):
        return self.linear(x[:, -1])


class TinyNet(ClassifierMixin, BaseEstimator):
    """Not an skcam class: a torch module_ on the last time step."""

    def __init__(self, seed=0):
        self.seed = seed

    def fit(self, X, y):
        self.classes_ = np.array([0, 1])
        self.n_features_in_, self.n_channels_in_ = X.shape[1], X.shape[2]
        self.module_ = _LastStep(X.shape[2], self.seed)
        return self

    def predict_proba(self, X):
        with torch.no_grad():
            logits = self.module_(torch.as_tensor(X, dtype=torch.float32))
        return torch.softmax(logits, -1).numpy().astype(np.float64)


class MedianEnsemble(ClassifierMixin, BaseEstimator):
    """Not an skcam class either: its own combine rule (the median member probability)."""

    def fit(self, X, y):
        self.estimators_ = [TinyNet(seed).fit(X, y) for seed in range(3)]
        self.classes_ = np.array([0, 1])
        return self

    def combine(self, member_proba, *, output="proba"):
        proba = np.median(member_proba, axis=0)
        return proba / proba.sum(axis=1, keepdims=True)

    def predict_proba(self, X):
        return self.combine(np.stack([m.predict_proba(X) for m in self.estimators_]))


@pytest.fixture(scope="module")
def data():
    X = np.random.default_rng(0).normal(size=(20, 6, 3)).astype(np.float32)
    return X, (X[:, -1, 0] > 0).astype(int)


@pytest.mark.parametrize("backend", ["torch", pytest.param("onnx", marks=pytest.mark.skipif(
    not onnx_available(), reason="needs the onnx extra"))])
def test_any_estimator_with_the_public_surface_compiles(data, backend):
    X, y = data
    for clf in (TinyNet().fit(X, y), MedianEnsemble().fit(X, y)):
        compiled = compile_classifier(clf, backend)
        np.testing.assert_allclose(compiled.predict_proba(X), clf.predict_proba(X), atol=1e-6)
    modules, combine = networks_of(MedianEnsemble().fit(X, y))
    assert len(modules) == 3 and combine.__name__ == "combine"


def test_online_names_no_concrete_skcam_class_and_no_private_name_elsewhere():
    for path in ONLINE.glob("*.py"):
        text = path.read_text()
        assert not re.search(r"isinstance\([^)]*(LSTMClassifier|BalancedEnsemble)", text), path
        assert not re.search(r"from \.\.\w+\._\w+ import|from \.\.\w+ import _", text), path
        assert "net_.module_" not in text and ".voting" not in text, path


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_torch_runtime_runs_a_gpu_trained_model_where_it_lives():
    from skcam.nn import LSTMClassifier

    rng = np.random.default_rng(0)
    X = rng.normal(size=(40, 10, 3)).astype(np.float32)
    y = (X[:, -3:, 0].mean(axis=1) > 0).astype(int)
    clf = LSTMClassifier(hidden_sizes=(4,), max_epochs=2, device="cuda", random_state=0)
    clf.fit(X, y)
    fast = compile_classifier(clf, backend="torch")
    np.testing.assert_allclose(fast.predict_proba(X), clf.predict_proba(X), atol=1e-5)
