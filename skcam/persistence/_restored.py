"""Checks on the state skops restored from a model file, before the model is handed out.

skops builds every allowlisted object from whatever the file declares. Nothing it
builds is trusted until checked here:

* **Parameters** of every estimator against its ``_parameter_constraints`` (scikit-learn's
  own validation, as ``fit`` runs it): ``fs=nan`` is refused at load.
* **Fitted attributes** of every skcam estimator against its declaration
  (``_fitted_attributes``, see :func:`skcam.utils.check_fitted_state`): complete, of the
  declared dtype and shape, finite, nothing undeclared.
* **HistGradientBoosting trees**, whose node arrays compiled code indexes without bounds
  checks (a child index out of range reads outside the array and crashes the process; a
  node pointing to itself loops forever): every :class:`TreePredictor` must be a tree
  rooted at node 0 whose every internal node has two children in range, each node has
  one parent, feature indices below the model's feature count, numeric thresholds not
  NaN, leaf values finite, categorical splits pointing into their bitsets.
* **Attributes shadowing methods**, dunder names, and (for estimators without a
  declaration) non-finite float arrays.
"""

from numbers import Integral

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.ensemble import HistGradientBoostingClassifier, HistGradientBoostingRegressor

from ..utils import check_fitted_state, fitted_declaration

_MAX_DEPTH = 100


def _tree_predictor_type():
    from sklearn.ensemble._hist_gradient_boosting.predictor import TreePredictor

    return TreePredictor


def _record_dtype():
    from sklearn.ensemble._hist_gradient_boosting.common import PREDICTOR_RECORD_DTYPE

    return PREDICTOR_RECORD_DTYPE


def restored_params(est, where):
    """``est.get_params(deep=False)`` of a restored estimator, as a ValueError naming
    ``where`` when the file left a constructor parameter out (``get_params``, which
    validation, ``clone`` and ``repr`` call, reads every one)."""
    try:
        return est.get_params(deep=False)
    except AttributeError as exc:
        raise ValueError(f"{where} ({type(est).__name__}) lacks a constructor parameter: "
                         f"{exc}") from exc


def check_params(est, where):
    """scikit-learn's parameter validation, as ``fit`` runs it, as a ValueError naming ``where``."""
    restored_params(est, where)
    if not getattr(type(est), "_parameter_constraints", None):
        return
    try:
        est._validate_params()
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{where} ({type(est).__name__}) has invalid parameters: {exc}") from exc


# -- HistGradientBoosting ---------------------------------------------------------------------
def _fail(where, what):
    raise ValueError(f"{where}: {what}")


def check_tree_predictor(pred, where, n_features, categorical):
    """A :class:`TreePredictor` whose nodes the compiled predictor can walk safely.

    ``categorical``: boolean mask of the model's (bin mapper's) categorical features.
    """
    attrs = vars(pred)
    expected = {"nodes", "binned_left_cat_bitsets", "raw_left_cat_bitsets"}
    if set(attrs) != expected:
        _fail(where, f"a TreePredictor has the attributes {sorted(attrs)}; expected "
                     f"{sorted(expected)}.")
    nodes = attrs["nodes"]
    if not isinstance(nodes, np.ndarray) or nodes.dtype != _record_dtype() or nodes.ndim != 1 \
            or len(nodes) == 0:
        _fail(where, "tree nodes must be a non-empty 1-D array of scikit-learn's node "
                     f"records; got {getattr(nodes, 'dtype', type(nodes).__name__)}.")
    n_bitsets = []
    for name in ("binned_left_cat_bitsets", "raw_left_cat_bitsets"):
        bits = attrs[name]
        if not (isinstance(bits, np.ndarray) and bits.dtype == np.uint32 and bits.ndim == 2
                and bits.shape[1] == 8 and bits.flags.c_contiguous):
            _fail(where, f"{name} must be a C-contiguous uint32 array of shape (n, 8); got "
                         f"{getattr(bits, 'shape', type(bits).__name__)}.")
        n_bitsets.append(bits.shape[0])
    n = len(nodes)
    for flag in ("is_leaf", "is_categorical", "missing_go_to_left"):
        if not np.isin(nodes[flag], (0, 1)).all():
            _fail(where, f"tree node field {flag} must be 0 or 1.")
    internal = nodes["is_leaf"] == 0
    children = np.concatenate([nodes["left"][internal], nodes["right"][internal]])
    # Every node but the root has exactly one parent: the nodes reachable from the root
    # form a tree, so each prediction stops at a leaf after at most n steps.
    if not np.array_equal(np.sort(children), np.arange(1, n)):
        _fail(where, f"the tree's child indices are not a tree over its {n} nodes (an index "
                     "out of range, a node reached twice, or a cycle): refused, as the "
                     "compiled predictor would read outside the array or never stop.")
    features = nodes["feature_idx"][internal]
    if features.size and (features.min() < 0 or features.max() >= n_features):
        _fail(where, f"a tree splits on feature {int(features.max())}, but the model has "
                     f"{n_features} features.")
    numeric = internal & (nodes["is_categorical"] == 0)
    if np.isnan(nodes["num_threshold"][numeric]).any():  # +inf: scikit-learn's split on NaNs
        _fail(where, "a tree has a NaN split threshold.")
    if not np.isfinite(nodes["value"][~internal]).all():
        _fail(where, "a tree has non-finite leaf values.")
    cat = internal & (nodes["is_categorical"] == 1)
    if cat.any():
        if (nodes["bitset_idx"][cat] >= min(n_bitsets)).any():
            _fail(where, "a categorical split points past the tree's category bitsets.")
        if not categorical[nodes["feature_idx"][cat]].all():
            _fail(where, "a categorical split is on a feature the model does not treat as "
                         "categorical.")


def check_hist_gradient_boosting(est, where):
    """Every tree and array that HistGradientBoosting's compiled predictor indexes."""
    if getattr(est, "_predictors", None) is None:
        return  # not fitted
    name = f"{where} ({type(est).__name__})"
    for attr in ("_in_fit", "_raw_predictions"):  # training-time state only
        if hasattr(est, attr):
            _fail(name, f"holds {attr}, which only exists during fit.")
    n_features = getattr(est, "n_features_in_", None)
    n_trees = getattr(est, "n_trees_per_iteration_", None)
    for value, what in ((n_features, "n_features_in_"), (n_trees, "n_trees_per_iteration_")):
        if not isinstance(value, Integral) or isinstance(value, bool) or value < 1:
            _fail(name, f"{what} must be a positive int; got {value!r}.")
    if getattr(est, "_preprocessor", None) is not None:
        _fail(name, "has categorical preprocessing (a ColumnTransformer), which model files "
                    "cannot hold: it needs a function (sklearn.utils.validation.check_array) "
                    "and trusted= takes classes only. Encode categories before the model.")
    classes = getattr(est, "classes_", None)
    if isinstance(est, HistGradientBoostingClassifier):
        if not isinstance(classes, np.ndarray) or classes.ndim != 1 or len(classes) < 2:
            _fail(name, "classes_ must be a 1-D array of at least 2 labels.")
        if n_trees != (1 if len(classes) == 2 else len(classes)):
            _fail(name, f"n_trees_per_iteration_={n_trees} does not match its "
                        f"{len(classes)} classes.")
    baseline = getattr(est, "_baseline_prediction", None)
    if not (isinstance(baseline, np.ndarray) and baseline.dtype.kind == "f"
            and baseline.shape == (1, n_trees) and np.isfinite(baseline).all()):
        _fail(name, f"its baseline prediction must be finite floats of shape (1, {n_trees}).")
    mapper = getattr(est, "_bin_mapper", None)
    mask = getattr(mapper, "is_categorical_", None)
    if not (isinstance(mask, np.ndarray) and mask.shape == (n_features,)
            and mask.dtype.kind in "biu"):
        _fail(name, f"its bin mapper's is_categorical_ must be a mask of {n_features} "
                    "features.")
    if np.any(mask):
        _fail(name, "has categorical features, which model files cannot hold (see above).")
    predictors = est._predictors
    if not isinstance(predictors, list) or not all(
            isinstance(it, list) and len(it) == n_trees for it in predictors):
        _fail(name, f"its trees must be a list of iterations of {n_trees} trees each.")
    tree_type = _tree_predictor_type()
    for i, iteration in enumerate(predictors):
        for k, pred in enumerate(iteration):
            if type(pred) is not tree_type:
                _fail(name, f"tree [{i}][{k}] is a {type(pred).__name__}, not a "
                            "TreePredictor.")
            check_tree_predictor(pred, f"{name}, tree [{i}][{k}]", n_features,
                                 mask.astype(bool))


# -- the whole model ------------------------------------------------------------------------
def check_restored(obj, where="model", depth=0, *, owner=None):
    """Refuse restored state that would crash, hang, fail later or hijack a method."""
    if depth > _MAX_DEPTH:
        raise ValueError("estimators nested more than 100 levels deep.")
    if type(obj) is _tree_predictor_type() and not isinstance(
            owner, (HistGradientBoostingClassifier, HistGradientBoostingRegressor)):
        raise ValueError(f"{where} is a TreePredictor outside a "
                         "HistGradientBoosting model, where it cannot be checked.")
    if isinstance(obj, BaseEstimator):
        cls = type(obj)
        for name in vars(obj):
            attr = getattr(cls, name, None)
            if name.startswith("__") or callable(attr) or isinstance(attr, property):
                raise ValueError(f"{where} ({cls.__name__}) has an "
                                 f"attribute {name!r}, which would shadow a method.")
        check_params(obj, where)
        if fitted_declaration(cls) is not None:
            try:
                check_fitted_state(obj)
            except ValueError as exc:
                raise ValueError(f"{where}: {exc}") from exc
        else:
            for name, value in vars(obj).items():
                if (cls.__module__.startswith("skcam.") and name.endswith("_")
                        and isinstance(value, (np.ndarray, float))
                        and np.asarray(value).dtype.kind == "f"
                        and not np.isfinite(value).all()):
                    raise ValueError(f"{where}.{name} holds non-finite "
                                     "values.")
        if isinstance(obj, (HistGradientBoostingClassifier, HistGradientBoostingRegressor)):
            check_hist_gradient_boosting(obj, where)
        for name, value in vars(obj).items():
            check_restored(value, f"{where}.{name}", depth + 1, owner=obj)
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            check_restored(v, f"{where}[{i}]", depth + 1, owner=owner)
    elif isinstance(obj, dict):
        for k, v in obj.items():
            check_restored(v, f"{where}[{k!r}]", depth + 1, owner=owner)
