"""Declared fitted attributes: what an estimator's state must look like after ``fit``.

Each skcam estimator declares its fitted attributes next to its
``_parameter_constraints``, in a class attribute ``_fitted_attributes``: a dict from
attribute name to :class:`Fitted`. :func:`check_fitted_state` checks a state against
the declaration — a state that did not come from ``fit`` (a model file, a fitted state
given to ``from_fitted_state``) must be complete, of the declared types, dtypes and
shapes, finite where declared, and hold nothing undeclared. The loader of
:mod:`skcam.persistence` and the ``from_fitted_state`` of the torch estimators use the
same declaration, so the two cannot drift apart.
"""

from numbers import Integral, Real

import numpy as np
from sklearn.base import BaseEstimator

__all__ = ["FEATURE_NAMES_IN", "SEQUENCE_INPUT", "Fitted", "check_fitted_state",
           "fitted_declaration"]

#: Private attributes scikit-learn itself may set on any estimator.
_SKLEARN_PRIVATE = frozenset({"_sklearn_output_config", "_metadata_request"})

_KINDS = ("int", "float", "bool", "array", "labels", "label", "names", "strings",
          "estimator", "estimators", "index_arrays", "object")


class Fitted:
    """The declared type of one fitted attribute.

    Parameters
    ----------
    kind : str
        ``"int"``, ``"float"``, ``"bool"`` (Python or numpy scalars);
        ``"array"`` (an ndarray of ``dtype`` kinds and ``shape``); ``"labels"`` (a
        1-D array of at least 2 distinct class labels); ``"label"`` (one element of
        ``classes_``); ``"names"`` (a 1-D array of str, e.g. ``feature_names_in_``);
        ``"strings"`` (a tuple of str from ``choices``); ``"estimator"``;
        ``"estimators"`` (a list of estimators); ``"index_arrays"`` (a list of 1-D
        non-negative int arrays); ``"object"`` (built by the estimator itself, e.g. a
        torch network: only its presence is checked).
    dtype : str, default="f"
        numpy dtype kinds an ``"array"`` may have (``"f"``, ``"iu"``...), or one exact
        dtype (``"float64"``).
    shape : tuple, default=None
        Shape of an ``"array"`` (or length of ``"names"``, ``"labels"``): ints, names
        of int attributes of the same estimator, or None for any length.
    minimum : float, default=None
        Smallest value (of an int, float or every array element).
    positive : bool, default=False
        Values must be > 0.
    finite : bool, default=True
        Float values must be finite (NaN and infinities refused).
    none : bool, default=False
        The attribute may be None.
    optional : bool, default=False
        The attribute may be absent from a fitted state (e.g. set only for
        DataFrame input).
    stored : bool, default=True
        False for what ``from_fitted_state`` builds rather than reads (a network).
    choices : collection, default=None
        Allowed values (of a ``"strings"`` tuple's items, or of an int).
    check : callable, default=None
        ``check(value, state) -> str or None``: a further invariant (``state``: the
        estimator's attributes, parameters included); a string says what the value
        must be.

    See Also
    --------
    check_fitted_state : Check a state against the declarations.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.base import BaseEstimator
    >>> from skcam.utils import Fitted, check_fitted_state
    >>> class Scaler(BaseEstimator):
    ...     _fitted_attributes = {
    ...         "n_features_in_": Fitted("int", minimum=1),
    ...         "scale_": Fitted("array", shape=("n_features_in_",), positive=True),
    ...     }
    >>> check_fitted_state(Scaler, {"n_features_in_": 2, "scale_": np.ones(2)})
    True
    >>> check_fitted_state(Scaler, {"n_features_in_": 2, "scale_": np.zeros(2)})
    Traceback (most recent call last):
    ...
    ValueError: Scaler.scale_ must be positive everywhere; got an array of dtype float64 ...
    """

    def __init__(self, kind, *, dtype="f", shape=None, minimum=None, positive=False,
                 finite=True, none=False, optional=False, stored=True, choices=None,
                 check=None):
        if kind not in _KINDS:
            raise ValueError(f"Unknown fitted-attribute kind {kind!r}; one of {_KINDS}.")
        self.kind = kind
        self.dtype = dtype
        self.shape = shape
        self.minimum = minimum
        self.positive = positive
        self.finite = finite
        self.none = none
        self.optional = optional
        self.stored = stored
        self.choices = choices
        self.check = check

    def __repr__(self):
        return f"Fitted({self.kind!r})"


#: ``feature_names_in_``, which scikit-learn sets when ``fit`` is given a DataFrame.
FEATURE_NAMES_IN = Fitted("names", shape=("n_features_in_",), optional=True)
#: What :func:`~skcam.utils.validate_sequences` sets in ``fit``: time steps and channels.
SEQUENCE_INPUT = {
    "n_features_in_": Fitted("int", minimum=1),
    "n_channels_in_": Fitted("int", minimum=1),
    "feature_names_in_": FEATURE_NAMES_IN,
}


def fitted_declaration(estimator):
    """The ``_fitted_attributes`` declaration of an estimator class (or instance), or None.

    Parameters
    ----------
    estimator : class or estimator instance
        The estimator (class).

    Returns
    -------
    declaration : dict or None
        Attribute name to :class:`Fitted`, a copy; None when it declares none.

    Examples
    --------
    >>> from skcam.preprocessing import ZScore
    >>> from skcam.utils import fitted_declaration
    >>> sorted(fitted_declaration(ZScore))[:3]
    ['feature_names_in_', 'mean_', 'n_channels_in_']
    """
    cls = estimator if isinstance(estimator, type) else type(estimator)
    declared = getattr(cls, "_fitted_attributes", None)
    return dict(declared) if isinstance(declared, dict) else None


def _describe(value):
    if isinstance(value, np.ndarray):
        return f"an array of dtype {value.dtype} and shape {value.shape}"
    text = repr(value)
    return f"{type(value).__name__} {text[:60]}{'...' if len(text) > 60 else ''}"


def _is_int(value):
    return isinstance(value, (Integral, np.integer)) and not isinstance(value, (bool, np.bool_))


def _is_real(value):
    return isinstance(value, (Real, np.floating, np.integer)) and not isinstance(
        value, (bool, np.bool_))


def _shape(spec, state):
    """The declared shape with attribute names resolved (None: any length there)."""
    out = []
    for dim in spec.shape:
        if isinstance(dim, str):
            dim = state.get(dim)
            dim = int(dim) if _is_int(dim) else None
        out.append(dim)
    return tuple(out)


def _numbers_ok(values, spec):
    """None if the numbers satisfy finite / minimum / positive, else what is wrong."""
    values = np.asarray(values)
    if values.dtype.kind == "f" and spec.finite and not np.isfinite(values).all():
        return "finite"
    with np.errstate(invalid="ignore"):
        if spec.positive and not (values > 0).all():
            return "positive"
        if spec.minimum is not None and not (values >= spec.minimum).all():
            return f">= {spec.minimum}"
    return None


def _problem(spec, value, state):
    """What is wrong with ``value`` for ``spec`` (a phrase), or None."""
    if value is None:
        return None if spec.none else "not None"
    kind = spec.kind
    if kind == "object":
        return None
    if kind == "int":
        if not _is_int(value):
            return "an int"
        if spec.choices is not None and int(value) not in spec.choices:
            return f"one of {sorted(spec.choices)}"
        bad = _numbers_ok(value, spec)
        return f"an int {bad}" if bad else None
    if kind == "float":
        if not _is_real(value):
            return "a number"
        bad = _numbers_ok(float(value), spec)
        return f"a {bad} number" if bad else None
    if kind == "bool":
        return None if isinstance(value, (bool, np.bool_)) else "a bool"
    if kind == "strings":
        if not (isinstance(value, tuple) and all(isinstance(v, str) for v in value)):
            return "a tuple of str"
        if spec.choices is not None and not set(value) <= set(spec.choices):
            return f"a tuple of {sorted(spec.choices)}"
        return None
    if kind == "estimator":
        return None if isinstance(value, BaseEstimator) else "an estimator"
    if kind == "estimators":
        if not (isinstance(value, list) and all(isinstance(v, BaseEstimator) for v in value)):
            return "a list of estimators"
        return None
    if kind == "index_arrays":
        if not (isinstance(value, list) and all(
                isinstance(v, np.ndarray) and v.ndim == 1 and v.dtype.kind in "iu"
                and (v.size == 0 or v.min() >= 0) for v in value)):
            return "a list of 1-D arrays of non-negative ints"
        return None
    if kind == "label":
        classes = state.get("classes_")
        if not (isinstance(classes, np.ndarray) and _is_scalar_label(value)
                and np.asarray(value).dtype.kind == classes.dtype.kind
                and value in classes.tolist()):
            return "one of classes_"
        return None
    if not isinstance(value, np.ndarray):
        return "an ndarray"
    if kind == "names":
        if value.ndim != 1 or not all(isinstance(v, str) for v in value.tolist()):
            return "a 1-D array of str"
    elif kind == "labels":
        if (value.ndim != 1 or len(value) < 2 or value.dtype.kind not in "biuUO"
                and not (value.dtype.kind == "f" and np.isfinite(value).all())
                or not all(_is_scalar_label(v) for v in value.tolist())):
            return "a 1-D array of at least 2 class labels (numbers or str)"
        if len(set(value.tolist())) != len(value):
            return "distinct class labels (it has repeated labels)"
    elif any(c.isdigit() for c in spec.dtype):
        if value.dtype != np.dtype(spec.dtype):
            return f"an array of dtype {spec.dtype}"
    elif value.dtype.kind not in spec.dtype or value.dtype.hasobject:
        return f"an array of dtype kind {spec.dtype!r} (not object or str)"
    if spec.shape is not None:
        expected = _shape(spec, state)
        if value.ndim != len(expected) or any(
                e is not None and e != n for e, n in zip(expected, value.shape, strict=True)):
            names = tuple(d if isinstance(d, str) else d for d in spec.shape)
            return f"of shape {expected} {names}"
    if kind == "array":
        bad = _numbers_ok(value, spec)
        if bad:
            return f"{bad} everywhere"
    return None


def _is_scalar_label(value):
    return isinstance(value, (str, Integral, np.integer, np.str_)) or (
        _is_real(value) and np.isfinite(float(value)))


def check_fitted_state(estimator, state=None, *, declaration=None):
    """Refuse a fitted state that is incomplete, holds unknown attributes or ill-typed ones.

    Parameters
    ----------
    estimator : estimator class or instance
        Whose declaration (``_fitted_attributes``) applies; an instance's attributes
        other than its parameters are the state when ``state`` is None.
    state : dict, default=None
        Attribute name to value, e.g. a fitted state's ``"attributes"`` (then the
        attributes the estimator builds itself, ``stored=False``, are not expected).
    declaration : dict, default=None
        Use this instead of the class's ``_fitted_attributes``.

    Returns
    -------
    fitted : bool
        False for an unfitted estimator (no declared attribute present at all),
        True for a complete, checked state.

    Raises
    ------
    ValueError
        Naming the estimator, the attribute and what was expected: for a declared
        attribute missing (while others are present), an attribute that is neither a
        parameter nor declared, or one of the wrong type, dtype, shape or range.

    Examples
    --------
    >>> import numpy as np
    >>> from skcam.preprocessing import ZScore
    >>> from skcam.utils import check_fitted_state
    >>> z = ZScore().fit(np.random.default_rng(0).normal(size=(4, 5, 2)))
    >>> check_fitted_state(z)
    True
    >>> z.scale_ = z.scale_.astype(str)
    >>> check_fitted_state(z)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: ZScore.scale_ must be an array of dtype float64; got an array of dtype <U32 ...
    """
    cls = estimator if isinstance(estimator, type) else type(estimator)
    declared = declaration if declaration is not None else fitted_declaration(cls)
    if declared is None:
        raise ValueError(f"{cls.__name__} declares no fitted attributes.")
    from_instance = state is None
    context = state
    if from_instance:
        params = set(cls._get_param_names()) if hasattr(cls, "_get_param_names") else set()
        context = vars(estimator)  # parameters too, for the checks that need them
        state = {k: v for k, v in context.items() if k not in params}
    expected = {name: spec for name, spec in declared.items()
                if from_instance or spec.stored}
    unknown = sorted(set(state) - set(expected) - _SKLEARN_PRIVATE)
    if unknown:
        raise ValueError(
            f"{cls.__name__} has the attributes {unknown}, which this version of skcam "
            f"does not know (its fitted attributes are {sorted(expected)}): refused, as "
            "predictions could differ from the model that was saved.")
    present = [name for name in expected if name in state]
    if not present:
        return False
    missing = sorted(name for name, spec in expected.items()
                     if name not in state and not spec.optional)
    if missing:
        raise ValueError(f"{cls.__name__} is fitted but lacks the attributes {missing}.")
    for name in present:
        spec = expected[name]
        value = state[name]
        problem = _problem(spec, value, context)
        if problem is None and spec.check is not None and value is not None:
            problem = spec.check(value, context)
        if problem is not None:
            raise ValueError(f"{cls.__name__}.{name} must be {problem}; got "
                             f"{_describe(value)}.")
    return True
