"""A network's fitted state as plain data: its export, and the checks of its import, shared
by the package's torch estimators.

A fitted state is hostile input (it may come from a file): every check here runs on the
plain data before a tensor is allocated, and the expected array shapes come from a
network built on torch's ``meta`` device, which allocates nothing.
"""


import numpy as np
import torch

from ..utils import check_fitted_state, json_plain


def export_state(estimator, **attributes):
    """``{"params", "attributes", "arrays"}`` of a fitted network estimator.

    ``params``: ``get_params()`` with tuples as lists and ``random_state`` as an int
    (the caller has refused one that is not plain data); ``attributes``: ``classes_``,
    ``n_features_in_``, ``n_channels_in_``, ``n_iter_``, then the estimator's own
    ``attributes``, then the training ``history``; ``arrays``: the module's
    ``state_dict`` as numpy arrays.
    """
    params = {k: (list(v) if isinstance(v, tuple) else v)
              for k, v in estimator.get_params(deep=False).items()}
    params["hidden_sizes"] = [int(h) for h in params["hidden_sizes"]]
    if params["random_state"] is not None:
        params["random_state"] = int(params["random_state"])
    attributes = {
        "classes_": json_plain(np.asarray(estimator.classes_).tolist()),
        "n_features_in_": int(estimator.n_features_in_),
        "n_channels_in_": int(estimator.n_channels_in_),
        "n_iter_": int(estimator.n_iter_),
        **attributes,
        "history": json_plain(list(estimator.net_.history)),
    }
    arrays = {k: v.detach().cpu().numpy().copy()
              for k, v in estimator.module_.state_dict().items()}
    return {"params": params, "attributes": attributes, "arrays": arrays}


def split_state(cls, state):
    """``(params, attributes, arrays)`` of a fitted state, checked for shape and parameters.

    ``params`` names only parameters of ``cls`` (lists of hidden sizes become tuples).
    """
    if not isinstance(state, dict) or not {"params", "attributes", "arrays"} <= set(state):
        raise ValueError("The fitted state must be a dict with 'params', 'attributes' and "
                         "'arrays'.")
    params, attributes, arrays = state["params"], state["attributes"], state["arrays"]
    if not (isinstance(params, dict) and isinstance(attributes, dict)
            and isinstance(arrays, dict)):
        raise ValueError("The fitted state's params, attributes and arrays must be dicts.")
    unknown = sorted(set(params) - set(cls._get_param_names()))
    if unknown:
        raise ValueError(f"The fitted state gives {cls.__name__} unknown parameters "
                         f"{unknown} (an incompatible version).")
    params = dict(params)
    if isinstance(params.get("hidden_sizes"), list):
        params["hidden_sizes"] = tuple(params["hidden_sizes"])
    return params, attributes, arrays


def state_attributes(cls, attributes):
    """The fitted state's ``attributes``, checked against ``cls``'s declared fitted attributes.

    ``classes_`` (a JSON list) must hold distinct labels and becomes an array, a missing
    ``n_iter_`` is 0, ``history`` must be a list of dicts; every other attribute must be
    one of ``cls._fitted_attributes`` (those it reads from a file), of its declared type.
    The same declaration checks a model file's restored estimators in
    :mod:`skcam.persistence`.
    """
    attributes = dict(attributes)
    history = attributes.pop("history", [])
    if not isinstance(history, list) or not all(isinstance(h, dict) for h in history):
        raise ValueError("The fitted state's history must be a list of dicts.")
    classes = attributes.get("classes_")
    if (not isinstance(classes, list) or len(classes) < 2
            or not all(isinstance(c, (int, float, str)) for c in classes)):
        raise ValueError("The fitted state's classes_ must be a list of at least 2 labels.")
    attributes["classes_"] = np.asarray(classes)
    attributes.setdefault("n_iter_", 0)
    try:
        check_fitted_state(cls, attributes)
    except ValueError as exc:
        raise ValueError(f"The fitted state's attributes: {exc}") from exc
    return {**attributes, "history": history}


def state_weights(arrays, expected):
    """The state's arrays as tensors, checked against ``expected`` (a meta ``state_dict``).

    Names, shapes and dtypes must match; floating arrays must be finite.
    """
    if set(arrays) != set(expected):
        raise ValueError(f"The fitted state's arrays {sorted(arrays)} are not the "
                         f"parameters of the network its params describe "
                         f"({sorted(expected)}).")
    weights = {}
    for name, ref in expected.items():
        arr = arrays[name]
        if not isinstance(arr, np.ndarray) or tuple(arr.shape) != tuple(ref.shape):
            shape = getattr(arr, "shape", type(arr).__name__)
            raise ValueError(f"The fitted state's array {name!r} has shape {shape}; the "
                             f"network needs {tuple(ref.shape)}.")
        if ref.dtype.is_floating_point:
            if arr.dtype.kind != "f" or not np.isfinite(arr).all():
                raise ValueError(f"The fitted state's array {name!r} must be finite floats; "
                                 f"got dtype {arr.dtype}.")
        elif arr.dtype.kind not in "iu":
            raise ValueError(f"The fitted state's array {name!r} must be integers; got "
                             f"dtype {arr.dtype}.")
        dtype = str(ref.dtype).removeprefix("torch.")  # e.g. "float32"
        weights[name] = torch.from_numpy(np.array(arr, dtype=dtype))
    return weights
