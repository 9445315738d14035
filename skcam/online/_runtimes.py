"""The compiled classifier: a fitted classifier's networks on a runtime without skorch.

skorch's ``predict_proba`` builds a dataset and a data loader on every call, and an
ensemble calls it once per member: at one window per call (an online controller) that
overhead dominates. :class:`CompiledClassifier` runs the member networks directly,
several windows at once, and combines them by the ensemble's own rule.
"""

import numpy as np
import torch

from ..utils import torch_threads

__all__ = ["CompiledClassifier", "TorchRuntime"]


def _device_of(module):
    """The device of a module's first parameter or buffer (CPU for one with neither)."""
    for tensor in (*module.parameters(), *module.buffers()):
        return tensor.device
    return torch.device("cpu")


class TorchRuntime:
    """The members' modules in eval mode, one after the other, under inference_mode."""

    name = "torch"

    def __init__(self, modules, n_threads):
        self.modules = modules
        self.n_threads = n_threads

    def __call__(self, X):
        probas = []
        with torch_threads(self.n_threads), torch.inference_mode():
            x = torch.from_numpy(X)
            for module in self.modules:
                was_training = module.training
                module.eval()
                try:  # each member where it lives (a model trained on a GPU stays there)
                    z = module(x.to(_device_of(module)))
                    probas.append(torch.softmax(z, dim=-1).float().cpu().numpy())
                finally:
                    module.train(was_training)
        return np.stack(probas)


class CompiledClassifier:
    """A fitted classifier's ``predict_proba`` on a faster runtime.

    Built by :func:`compile_classifier`, which checks its arguments; construct it
    through that function, not directly.

    Parameters
    ----------
    classifier : estimator
        The fitted classifier to reproduce.
    backend : str
        Name of the runtime, one of :data:`BACKENDS`.
    runtime : callable or None
        Maps a float32 batch of windows to the members' probabilities (None for the
        ``"sklearn"`` backend).
    combine : callable or None
        ``combine(member_proba, output="proba")``: the ensemble's combine rule
        (``BalancedEnsembleClassifier.combine``); None for a single network.
    n_members : int
        Networks run per window.
    batch_size : int
        Windows per runtime call.

    Attributes
    ----------
    classifier : estimator
        The fitted classifier it reproduces.
    backend : str
        The runtime used, one of :data:`BACKENDS`.
    classes_ : ndarray of shape (n_classes,)
        The classifier's classes.
    n_members : int
        Networks run per window (1 for a single LSTMClassifier, or for the
        ``"sklearn"`` backend).
    n_timesteps, n_channels : int or None
        Shape of the windows the member networks were fitted on (None for the
        ``"sklearn"`` backend, where the classifier validates its own input).
    batch_size : int
        Windows per runtime call.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.nn import LSTMClassifier
    >>> from skcam.online import compile_classifier
    >>> rng = np.random.default_rng(0)
    >>> X = rng.normal(size=(40, 10, 3))
    >>> y = (X[:, -3:, 0].mean(axis=1) > 0).astype(int)
    >>> clf = LSTMClassifier(hidden_sizes=(4,), max_epochs=2, random_state=0).fit(X, y)
    >>> fast = compile_classifier(clf, backend="torch")
    >>> bool(np.allclose(fast.predict_proba(X), clf.predict_proba(X), atol=1e-5))
    True
    """

    def __init__(self, classifier, backend, runtime, combine, n_members, batch_size):
        self.classifier = classifier
        self.backend = backend
        self.classes_ = classifier.classes_
        self.n_timesteps = self.n_channels = None
        if runtime is not None:
            first = classifier if combine is None else classifier.estimators_[0]
            self.n_timesteps = int(first.n_features_in_)
            self.n_channels = int(first.n_channels_in_)
        self.n_members = n_members
        self.batch_size = batch_size
        self._runtime = runtime
        self._combine = combine

    def __repr__(self):
        return (f"CompiledClassifier({type(self.classifier).__name__}, backend={self.backend!r}, "
                f"n_members={self.n_members})")

    def _check(self, X):
        X = np.asarray(X)
        if X.ndim != 3 or X.shape[1:] != (self.n_timesteps, self.n_channels):
            raise ValueError(
                f"Expected windows of shape (n_windows, {self.n_timesteps}, "
                f"{self.n_channels}) as in fit; got shape {X.shape}."
            )
        if not np.all(np.isfinite(X)):
            raise ValueError("The windows contain NaN or infinite values.")
        return X

    def predict_members_proba(self, X):
        """Each member network's class probabilities.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels)
            Preprocessed windows, as the classifier's ``predict_proba`` takes them.

        Returns
        -------
        proba : ndarray of shape (n_members, n_windows, n_classes)
            Softmax of each member's logits, float32 rounded as torch computes them,
            each row renormalised in float64 (what :meth:`LSTMClassifier.predict_proba`
            returns).
        """
        if self._runtime is None:
            raise ValueError("The 'sklearn' backend runs the classifier itself; it has no "
                             "member networks to run.")
        X = self._check(X)
        X = np.ascontiguousarray(X, dtype=np.float32)
        blocks = [self._runtime(X[start:start + self.batch_size])
                  for start in range(0, X.shape[0], self.batch_size)]
        if not blocks:
            return np.empty((self.n_members, 0, len(self.classes_)))
        proba = np.concatenate(blocks, axis=1).astype(np.float64)
        return proba / proba.sum(axis=2, keepdims=True)

    def predict_proba(self, X):
        """Class probabilities, as the classifier's ``predict_proba`` computes them.

        An ensemble's members are combined by its own ``combine`` rule (one definition
        of "the ensemble's probability"); a single network gives its probabilities.

        Parameters
        ----------
        X : array-like of shape (n_windows, n_timesteps, n_channels)
            Preprocessed windows.

        Returns
        -------
        proba : ndarray of shape (n_windows, n_classes)
        """
        if self._runtime is None:
            if np.shape(X)[0] == 0:
                return np.empty((0, len(self.classes_)))
            return np.asarray(self.classifier.predict_proba(X), dtype=np.float64)
        proba = self.predict_members_proba(X)
        if self._combine is None:
            return proba[0]
        return np.asarray(self._combine(proba, output="proba"), dtype=np.float64)


