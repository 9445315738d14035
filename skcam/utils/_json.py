"""Plain JSON data from numpy-laden results: the one cleaner every writer of JSON uses."""

import math
from numbers import Integral, Real

import numpy as np


def json_plain(value):
    """A copy of nested data that :func:`json.dumps` writes as strict JSON.

    Dicts (keys as strings), lists, tuples and arrays become dicts and lists; numpy
    scalars become Python numbers and booleans; NaN and infinity become None (strict
    JSON has no NaN); strings and None stay; anything else becomes its ``repr``.

    Parameters
    ----------
    value : object
        Nested dicts, lists, tuples, arrays, numbers, strings and None.

    Returns
    -------
    plain : object
        The same structure, of ``dict``, ``list``, ``str``, ``int``, ``float``,
        ``bool`` and None only.

    Examples
    --------
    >>> import json
    >>> import numpy as np
    >>> from skcam.utils import json_plain
    >>> json.dumps(json_plain({"n": np.int64(3), "auc": np.float32(0.5),
    ...                        "se": float("nan"), "ok": np.bool_(True),
    ...                        "x": np.arange(2), 1: (2, 3)}), allow_nan=False)
    '{"n": 3, "auc": 0.5, "se": null, "ok": true, "x": [0, 1], "1": [2, 3]}'
    """
    if isinstance(value, dict):
        return {str(k): json_plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_plain(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (Integral, np.integer)):
        return int(value)
    if isinstance(value, (Real, np.floating)):
        value = float(value)
        return value if math.isfinite(value) else None
    if value is None or isinstance(value, str):
        return value
    return repr(value)
