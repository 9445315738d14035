"""`compile_classifier`: the entry point that picks a runtime for a fitted classifier.

It reaches the networks only through the estimators' public surface: a classifier
with a torch ``module_`` (e.g. :class:`~skcam.nn.LSTMClassifier`) is one network; one
with ``estimators_`` that all have a ``module_`` and a ``combine(member_proba,
output=...)`` rule (e.g. :class:`~skcam.ensemble.BalancedEnsembleClassifier`) is an
ensemble of them. Any estimator implementing that surface compiles.
"""

from numbers import Integral

import torch
from sklearn.utils._param_validation import Interval, StrOptions, validate_params
from sklearn.utils.validation import check_is_fitted

from ._onnx import OnnxRuntime, onnx_available
from ._runtimes import CompiledClassifier, TorchRuntime

__all__ = ["BACKENDS", "compile_classifier", "networks_of"]

BACKENDS = ("sklearn", "torch", "onnx", "onnx-int8")
"""Inference backends of :func:`compile_classifier` (``"auto"`` picks one of them)."""


def _module_of(estimator):
    module = getattr(estimator, "module_", None)
    return module if isinstance(module, torch.nn.Module) else None


def networks_of(classifier):
    """The torch networks of a fitted classifier and its combine rule, or None.

    Parameters
    ----------
    classifier : fitted estimator

    Returns
    -------
    networks : tuple (modules, combine) or None
        ``([classifier.module_], None)`` for a single network;
        ``([m.module_ for m in classifier.estimators_], classifier.combine)`` for an
        ensemble of networks; None otherwise.

    Examples
    --------
    >>> from sklearn.linear_model import LogisticRegression
    >>> from skcam.online import networks_of
    >>> networks_of(LogisticRegression().fit([[0.0], [1.0]], [0, 1])) is None
    True
    """
    module = _module_of(classifier)
    if module is not None:
        return [module], None
    members = getattr(classifier, "estimators_", None)
    combine = getattr(classifier, "combine", None)
    if members is None or not callable(combine) or len(members) == 0:
        return None
    modules = [_module_of(member) for member in members]
    if any(module is None for module in modules):
        return None
    return modules, combine


@validate_params(
    {"backend": [StrOptions({"auto", *BACKENDS})],
     "n_threads": [Interval(Integral, 1, None, closed="left"), None],
     "batch_size": [Interval(Integral, 1, None, closed="left")]},
    prefer_skip_nested_validation=True,
)
def compile_classifier(classifier, backend="auto", *, n_threads=1, batch_size=256):
    """Run a fitted classifier's ``predict_proba`` on a faster runtime.

    For a classifier with a torch network (``module_``, e.g. an
    :class:`~skcam.nn.LSTMClassifier`), or an ensemble of them (``estimators_`` and
    ``combine``, e.g. :class:`~skcam.ensemble.BalancedEnsembleClassifier`; see
    :func:`networks_of`), the networks are run without skorch: all windows of a call
    go through each member in batches of ``batch_size``, and the members'
    probabilities are combined by the ensemble's own ``combine`` rule. Any other
    classifier runs as it is (``backend="sklearn"``).

    Backends:

    * ``"sklearn"``: the classifier's own ``predict_proba`` (reference; any classifier).
    * ``"torch"``: the members' torch modules in eval mode under ``inference_mode``;
      the same float32 arithmetic as skorch, batched differently, so probabilities
      agree to float32 rounding (tested: ``max |dp| < 1e-5``).
    * ``"onnx"``: all members exported to one ONNX graph (torch's dynamo exporter,
      ``torch.onnx.export(..., dynamo=True)``) and run by ONNX Runtime (needs
      ``pip install skcam[onnx]``: onnx, onnxscript, onnxruntime), float32; agrees
      with torch to float32
      rounding (tested). Lower per-call overhead: the fastest at small batches.
    * ``"onnx-int8"``: the same graph with int8 weights (ONNX Runtime's dynamic
      quantisation of the LSTM and linear weights; activations quantised per call).
      An approximation: ``benchmarks/bench_online.py`` measures its agreement with
      float (fraction of windows with the same predicted class, ``max |dp|``).
    * ``"auto"``: ``"onnx"`` when onnxruntime is installed and the classifier is
      LSTM-based, else ``"torch"`` for LSTM-based classifiers, else ``"sklearn"``.

    Parameters
    ----------
    classifier : fitted classifier
        The final step of a skcam pipeline.
    backend : {"auto", "sklearn", "torch", "onnx", "onnx-int8"}, default="auto"
        The runtime, see above.
    n_threads : int or None, default=1
        Threads of the torch or ONNX Runtime computation (torch's previous count is
        restored after each call). None: torch's current setting, or all cores for
        ONNX Runtime. One thread is the right choice for a small network on a shared
        machine (DESIGN.md: oversubscribed cores slow small torch operations 5-50x).
    batch_size : int, default=256
        Windows per runtime call; bounds the memory of large calls.

    Returns
    -------
    compiled : CompiledClassifier
        With ``predict_proba(X)`` and ``predict_members_proba(X)``.

    See Also
    --------
    StreamingPredictor : Online prediction, which uses this.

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
    >>> fast
    CompiledClassifier(LSTMClassifier, backend='torch', n_members=1)
    >>> bool(np.allclose(fast.predict_proba(X), clf.predict_proba(X), atol=1e-6))
    True
    """
    check_is_fitted(classifier)
    members = networks_of(classifier)
    if backend == "auto":
        backend = "sklearn" if members is None else ("onnx" if onnx_available() else "torch")
    if backend == "sklearn":
        return CompiledClassifier(classifier, "sklearn", None, None, 1, batch_size)
    if members is None:
        raise ValueError(
            f"backend={backend!r} runs torch networks: a classifier with a module_ (e.g. "
            f"LSTMClassifier) or an ensemble of them with estimators_ and combine; "
            f"{type(classifier).__name__} is neither. Use backend='sklearn'."
        )
    modules, combine = members
    if backend == "torch":
        runtime = TorchRuntime(modules, n_threads)
    else:
        if not onnx_available():
            raise ValueError(f"backend={backend!r} needs onnx, onnxscript and onnxruntime: "
                             "pip install skcam[onnx].")
        first = classifier if combine is None else classifier.estimators_[0]
        runtime = OnnxRuntime(modules, int(first.n_features_in_), int(first.n_channels_in_),
                              n_threads, quantize=backend == "onnx-int8")
    return CompiledClassifier(classifier, backend, runtime, combine, len(modules), batch_size)
