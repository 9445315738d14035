"""Save and load fitted models with ``skops.io``, bounded checks first, no pickle anywhere.

A model file is a zip archive of three members, stored uncompressed::

    manifest.json    format name and version, library versions, a summary of the model,
                     the SHA-256 of model.skops
    model.skops      the model in skops' format (itself a zip: schema.json + .npy arrays)
    signature.json   SHA-256 of manifest.json, optionally an HMAC-SHA256 with a key

``skops.io`` builds every object from a JSON schema after auditing its types against
an allowlist; arrays are ``.npy`` read with ``allow_pickle=False``. Estimators whose
fitted state is a torch network (``LSTMClassifier``) are stored through their public
``get_fitted_state()`` (JSON values and numpy arrays) and rebuilt with
``from_fitted_state()``: torch weights travel as plain ``.npy`` arrays.

skops reads whatever the file declares, so this module checks, *before* skops sees
a byte: the member count and names, duplicate entries, every member's declared and
actual decompressed size and compression ratio (while decompressing in chunks, so a
lying declaration costs at most one chunk), the HMAC (when a key is given) before the
manifest is parsed, the SHA-256 of ``model.skops`` before it is opened, the size and
nesting depth and keys of every JSON text, and the shape and dtype in every ``.npy``
header against the member's size. After skops built the model, it must be the model
the manifest describes, and its restored state is checked (``_restored.py``:
parameters, declared fitted attributes, HistGradientBoosting trees).
"""

import copy
import hashlib
import hmac
import importlib
import io
import json
import re
import warnings
import zipfile
import zlib
from numbers import Integral, Real
from pathlib import Path

import numpy as np
from sklearn.base import BaseEstimator

from ..utils import import_optional, library_versions
from ._restored import check_restored, restored_params

__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "LIMITS", "MIN_KEY_BYTES", "TRUSTED_CLASSES",
           "load_model", "model_info", "save_model"]

#: The ``format`` field of every skcam model file.
FORMAT_NAME = "skcam-model"
#: Version of the file layout this skcam writes and reads (2: skops inside; version 1,
#: skcam's own JSON tree, was never released and is refused with a clear message).
FORMAT_VERSION = 2

#: Types a model file may contain beyond those ``skops.io`` trusts by default (builtins,
#: numpy, scipy, every scikit-learn estimator and the internals of its gradient
#: boosting), by dotted name. Extend per call with ``trusted=``.
TRUSTED_CLASSES = frozenset({
    "skcam.preprocessing.KinematicFilter",
    "skcam.preprocessing.Windower",
    "skcam.preprocessing.ZScore",
    "skcam.preprocessing.CameraGeometry",
    "skcam.preprocessing.DwellFeatures",
    "skcam.baselines.WindowFeatures",
    "skcam.baselines.TrackingRule",
    "skcam.nn.LSTMClassifier",
    "skcam.nn.StreamingLSTMClassifier",
    "skcam.ensemble.BalancedEnsembleClassifier",
    "skcam.online.AlarmPolicy",
    "skcam.online.BaseRateCalibrator",
    "skcam.workflow.CameraModel",
    "skcam.persistence._format._FittedState",
    "sklearn.ensemble._hist_gradient_boosting.predictor.TreePredictor",
})

#: Classes left off the allowlist because compiled code indexes their restored state
#: without bounds checks and skcam does not check it: loadable with an explicit
#: ``trusted=``, for files from a trusted source only.
_UNCHECKED = {
    "aeon.transformations.collection.convolution_based._minirocket.MiniRocket":
        "aeon's MiniRocket (its numba kernels index the fitted parameters unchecked)",
    "sklearn.tree._tree.Tree":  # skops leaves it untrusted for the same reason
        "scikit-learn's Tree (its compiled code indexes the node arrays unchecked)",
}

#: Resource limits enforced before anything in a file is parsed or allocated. Override
#: per call with ``load_model(..., limits={...})``.
LIMITS = {
    "max_file_bytes": 4 * 2**30,      # the model file on disk
    "max_members": 100_000,           # entries of the inner skops archive
    "max_member_bytes": 2 * 2**30,    # decompressed size of one entry
    "max_total_bytes": 4 * 2**30,     # decompressed size of all entries together
    "max_ratio": 100.0,               # decompressed / compressed, for entries > 1 MiB
    "max_total_ratio": 100.0,         # the same for all entries together, above 1 MiB
    "max_json_bytes": 64 * 2**20,     # schema.json and manifest.json
    "max_json_depth": 200,            # nesting of [ and { in a JSON text
}

#: Shortest HMAC key ``save_model`` and ``load_model`` accept, in bytes (128 bits).
MIN_KEY_BYTES = 16

_OUTER = ("manifest.json", "model.skops", "signature.json")
_RATIO_FLOOR = 2**20  # small members may compress arbitrarily well (zeros): no ratio check
_CHUNK = 2**20


def _trusted_names(trusted):
    """The allowlist with the caller's ``trusted`` classes (names or classes) added.

    Each entry must name a class: a function, builtin function or module would let a
    file call it (skops calls what it is allowed to rebuild), so anything else is
    refused here, before the file is read. The caller's modules are imported (the
    file's never are).
    """
    if isinstance(trusted, (str, type)):
        trusted = [trusted]
    extra = set()
    for entry in trusted or ():
        if isinstance(entry, type):
            extra.add(f"{entry.__module__}.{entry.__qualname__}")
            continue
        if not isinstance(entry, str) or entry.count(".") < 1:
            raise ValueError(f"trusted takes classes or dotted class names like "
                             f"'package.Class'; got {entry!r}.")
        module, _, name = entry.rpartition(".")
        try:
            obj = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError, ValueError) as exc:
            raise ValueError(f"trusted entry {entry!r} names no importable class: {exc}") \
                from exc
        if not isinstance(obj, type):
            raise ValueError(f"trusted entry {entry!r} is a {type(obj).__name__}, not a class: "
                             "trusted takes classes only (a file allowed a function could "
                             "call it).")
        extra.add(entry)
    return TRUSTED_CLASSES | extra


def _type_paths(names):
    """skops' names (``module.qualname``) of the allowlisted classes that can be imported.

    Only allowlisted modules are imported, never one a file names.
    """
    paths = set()
    for dotted in names:
        paths.add(dotted)
        module, _, name = dotted.rpartition(".")
        try:
            cls = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError):
            continue
        if isinstance(cls, type):
            paths.add(f"{cls.__module__}.{cls.__qualname__}")
    return paths


def _public_name(cls):
    """``skcam.nn.LSTMClassifier`` rather than ``skcam.nn._classifier.LSTMClassifier``."""
    parts = cls.__module__.split(".")
    public = next((i for i, part in enumerate(parts) if part.startswith("_")), len(parts))
    for i in range(public, 0, -1):  # the deepest public package re-exporting it
        module = ".".join(parts[:i])
        try:
            if getattr(importlib.import_module(module), cls.__name__, None) is cls:
                return f"{module}.{cls.__name__}"
        except ImportError:  # pragma: no cover - a parent of an imported module
            continue
    return f"{cls.__module__}.{cls.__qualname__}"


# -- estimators with a plain-data fitted state (get_fitted_state / from_fitted_state) -------
class _FittedState(BaseEstimator):
    """Stand-in stored for an estimator that exports its fitted state as plain data.

    ``cls`` is the estimator's public dotted name; ``state`` its
    ``get_fitted_state()``. Only used inside model files.
    """

    def __init__(self, cls=None, state=None):
        self.cls = cls
        self.state = state


def _has_fitted_state(obj):
    return (isinstance(obj, BaseEstimator) and callable(getattr(obj, "get_fitted_state", None))
            and callable(getattr(type(obj), "from_fitted_state", None))
            and hasattr(obj, "n_features_in_"))


def _map(obj, fn, depth=0):
    """``obj`` with ``fn`` applied to every estimator inside it (shallow copies, arrays shared).

    ``fn`` returns a replacement or None to recurse into the estimator's attributes.
    """
    if depth > 100:
        raise ValueError("The model nests estimators more than 100 levels deep.")
    if isinstance(obj, BaseEstimator):
        replacement = fn(obj)
        if replacement is not None:
            return replacement
        changed = {k: _map(v, fn, depth + 1) for k, v in vars(obj).items()}
        if all(changed[k] is v for k, v in vars(obj).items()):
            return obj
        new = copy.copy(obj)
        new.__dict__.update(changed)
        return new
    if isinstance(obj, (list, tuple)):
        items = [_map(v, fn, depth + 1) for v in obj]
        if all(a is b for a, b in zip(items, obj, strict=True)):
            return obj
        return type(obj)(items) if isinstance(obj, list) else tuple(items)
    if isinstance(obj, dict):
        items = {k: _map(v, fn, depth + 1) for k, v in obj.items()}
        return obj if all(items[k] is v for k, v in obj.items()) else items
    return obj


def _to_stand_in(est):
    if _has_fitted_state(est):
        return _FittedState(cls=_public_name(type(est)), state=est.get_fitted_state())
    return None


def _from_stand_in(allowed):
    def rebuild(est):
        if not isinstance(est, _FittedState):
            return None
        if not isinstance(est.cls, str) or est.cls not in allowed:
            raise ValueError(f"The model file names the class {est.cls!r}, which is not on the "
                             "allowlist.")
        module, _, name = est.cls.rpartition(".")
        cls = getattr(importlib.import_module(module), name, None)
        if not callable(getattr(cls, "from_fitted_state", None)):
            raise ValueError(f"{est.cls!r} cannot be rebuilt from a fitted state.")
        return cls.from_fitted_state(est.state)
    return rebuild


# -- bounded reading ------------------------------------------------------------------------
def _limits(limits):
    merged = dict(LIMITS)
    for name, value in (limits or {}).items():
        if name not in LIMITS:
            raise ValueError(f"Unknown limit {name!r}; the limits are {sorted(LIMITS)}.")
        if not isinstance(value, Real) or isinstance(value, bool) or not value > 0:
            raise ValueError(f"Limit {name} must be a positive number; got {value!r}.")
        merged[name] = value
    return merged


def _check_members(archive, where, limits, *, expected=None):
    """Check an archive's directory: names, duplicates, declared sizes and ratios."""
    infos = archive.infolist()
    if len(infos) > limits["max_members"]:
        raise ValueError(f"{where} has {len(infos)} entries, more than the limit "
                         f"{limits['max_members']}.")
    names = [i.filename for i in infos]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})[:5]
        raise ValueError(f"{where} holds duplicate entries {dup}: refused, as it is ambiguous "
                         "which one counts.")
    if expected is not None and not (set(expected[:1]) <= set(names) <= set(expected)):
        raise ValueError(f"{where} is not a skcam model file: members {sorted(names)}.")
    total = compressed = 0
    for info in infos:
        if info.flag_bits & 0x1:
            raise ValueError(f"{where}: entry {info.filename!r} is encrypted; model files "
                             "never are (corrupted or hostile file).")
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise ValueError(f"{where}: entry {info.filename!r} uses compression method "
                             f"{info.compress_type}; model files are stored or deflated.")
        if info.file_size > limits["max_member_bytes"]:
            raise ValueError(f"{where}: entry {info.filename!r} declares {info.file_size} bytes, "
                             f"more than the limit {limits['max_member_bytes']}.")
        if info.file_size > _RATIO_FLOOR and (
                info.file_size > limits["max_ratio"] * max(info.compress_size, 1)):
            raise ValueError(
                f"{where}: entry {info.filename!r} declares a compression ratio of "
                f"{info.file_size / max(info.compress_size, 1):.0f}, more than the limit "
                f"{limits['max_ratio']:.0f} (a decompression bomb?)."
            )
        total += info.file_size
        compressed += info.compress_size
    if total > limits["max_total_bytes"]:
        raise ValueError(f"{where} declares {total} bytes in all, more than the limit "
                         f"{limits['max_total_bytes']}.")
    if total > _RATIO_FLOOR and total > limits["max_total_ratio"] * max(compressed, 1):
        # many entries, each small enough to escape max_ratio, inflating together
        raise ValueError(
            f"{where}: its {len(infos)} entries declare {total} bytes from {compressed} "
            f"compressed, a ratio of {total / max(compressed, 1):.0f}, more than the limit "
            f"{limits['max_total_ratio']:.0f} (a decompression bomb?)."
        )
    return infos


def _read_member(archive, info, where, limits, *, keep=True, max_bytes=None):
    """Decompress one entry in chunks, never past its declared size or the limits."""
    cap = min(info.file_size, max_bytes or info.file_size)
    if info.file_size > cap:
        raise ValueError(f"{where}: entry {info.filename!r} declares {info.file_size} bytes, "
                         f"more than the limit {cap} for it.")
    digest, kept, size = hashlib.sha256(), bytearray(), 0  # bytearray: no copy when joining
    with archive.open(info) as stream:
        while True:
            chunk = stream.read(min(_CHUNK, info.file_size - size + 1))
            if not chunk:
                break
            size += len(chunk)
            if size > info.file_size:
                raise ValueError(f"{where}: entry {info.filename!r} inflates beyond its "
                                 "declared size (corrupted or hostile file).")
            if size > _RATIO_FLOOR and size > limits["max_ratio"] * max(info.compress_size, 1):
                raise ValueError(f"{where}: entry {info.filename!r} exceeds the compression "
                                 f"ratio limit {limits['max_ratio']:.0f}.")
            digest.update(chunk)
            if keep:
                kept += chunk
    if size != info.file_size:
        raise ValueError(f"{where}: entry {info.filename!r} is truncated ({size} of "
                         f"{info.file_size} bytes).")
    return (kept if keep else None), digest.hexdigest()


_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"')


def _parse_json(data, what, where, limits):
    """``json.loads`` after checking size and nesting depth (no RecursionError, no blow-up)."""
    if len(data) > limits["max_json_bytes"]:
        raise ValueError(f"{where}: {what} has {len(data)} bytes, more than the limit "
                         f"{limits['max_json_bytes']}.")
    bare = np.frombuffer(_STRING.sub(b'""', data), dtype=np.uint8)
    steps = (np.isin(bare, (ord("["), ord("{"))).astype(np.int64)
             - np.isin(bare, (ord("]"), ord("}"))))
    depth = int(np.cumsum(steps).max()) if len(steps) else 0
    if depth > limits["max_json_depth"]:
        raise ValueError(f"{where}: {what} nests {depth} levels deep, more than the limit "
                         f"{limits['max_json_depth']}.")
    try:
        return json.loads(data, object_pairs_hook=_unique_keys)
    except _DuplicateKey as exc:
        raise ValueError(f"{where}: {what} has the key {exc.args[0]!r} twice in one object: "
                         "refused, as it is ambiguous which one counts.") from None
    except (ValueError, RecursionError) as exc:  # JSONDecodeError, UnicodeDecodeError,
        # Python's limit on the digits of an integer
        raise ValueError(f"{where}: {what} is not valid JSON (corrupted or tampered file): "
                         f"{exc}") from exc


class _DuplicateKey(Exception):
    pass


def _unique_keys(pairs):
    """``object_pairs_hook`` refusing an object with a repeated key (json keeps the last)."""
    out = dict(pairs)
    if len(out) != len(pairs):
        seen = set()
        raise _DuplicateKey(next(k for k, _ in pairs if k in seen or seen.add(k)))
    return out


def _check_json_values(schema, where, limits):
    """skops keeps scalars and plain containers as JSON text inside the schema: parse each
    with the same checks (duplicate keys, depth, integer digits) before skops does."""
    stack, n = [schema], 0
    while stack:
        node = stack.pop()
        if isinstance(node, dict):
            content = node.get("content")
            if node.get("is_json") is True and isinstance(content, str):
                n += 1
                _parse_json(content.encode("utf-8"), "a JSON value in schema.json", where,
                            limits)
            stack.extend(node.values())
        elif isinstance(node, list):
            stack.extend(node)


def _check_npy(archive, info, where):
    """An ``.npy`` entry's header: a plain dtype and a shape that fits the entry's size."""
    with archive.open(info) as stream:
        try:
            version = np.lib.format.read_magic(stream)
            reader = {(1, 0): np.lib.format.read_array_header_1_0,
                      (2, 0): np.lib.format.read_array_header_2_0}.get(version)
            if reader is None:
                raise ValueError(f"unsupported .npy version {version}")
            shape, _, dtype = reader(stream, max_header_size=10_000)
        except Exception as exc:  # ValueError, SyntaxError, tokenize.TokenError, EOFError...
            raise ValueError(f"{where}: array {info.filename!r} has a malformed header: "
                             f"{type(exc).__name__}: {exc}") from exc
        header = stream.tell()
    if not all(isinstance(d, Integral) and d >= 0 for d in shape):
        raise ValueError(f"{where}: array {info.filename!r} declares shape {shape}: "
                         "dimensions must be non-negative integers.")
    if dtype.hasobject:
        raise ValueError(f"{where}: array {info.filename!r} has dtype {dtype}, which would need "
                         "pickle: refused.")
    n_bytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
    if header + n_bytes != info.file_size:
        raise ValueError(
            f"{where}: array {info.filename!r} declares shape {shape} of {dtype} "
            f"({n_bytes} bytes) in an entry of {info.file_size - header} data bytes: refused "
            "before allocating."
        )


def _check_inner(data, where, limits):
    """Every bounded check on the skops archive, before skops opens it; its parsed schema."""
    where = f"{where} (model.skops)"
    tree = None
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            infos = _check_members(archive, where, limits)
            if "schema.json" not in {i.filename for i in infos}:
                raise ValueError(f"{where} has no schema.json.")
            for info in infos:
                if info.filename == "schema.json":
                    schema, _ = _read_member(archive, info, where, limits,
                                             max_bytes=limits["max_json_bytes"])
                    tree = _parse_json(schema, "schema.json", where, limits)
                    _check_json_values(tree, where, limits)
                elif info.filename.endswith(".npy"):
                    _read_member(archive, info, where, limits, keep=False)
                    _check_npy(archive, info, where)
                else:
                    _read_member(archive, info, where, limits, keep=False)
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, OSError,
            RuntimeError) as exc:
        raise ValueError(f"{where} is corrupted: {type(exc).__name__}: {exc}.") from exc
    except MemoryError as exc:
        raise ValueError(f"{where} needs more memory than is available to check; lower "
                         "the limits (LIMITS) to refuse such files sooner.") from exc
    return tree


def _check_calls(tree, caller_trusted, where):
    """Refuse a schema that would *call* a class only the caller trusted.

    skops rebuilds some objects by calling their class with arguments from the file
    (``ConstructorFromReduceNode``): harmless for the allowlist's classes, but a class
    passed in ``trusted=`` (``subprocess.Popen``) must only be rebuilt from its state.
    """
    for node in _nodes(tree):
        name = f"{node.get('__module__')}.{node.get('__class__')}"
        if name in caller_trusted and node.get("__loader__") not in ("ObjectNode", "TypeNode"):
            raise ValueError(f"{where}: the file would call {name} (a class given in trusted=) "
                             f"with arguments from the file ({node.get('__loader__')}): "
                             "refused; trusted classes are rebuilt from their state only.")


def _nodes(tree):
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, dict):
            if "__loader__" in node:
                yield node
            stack.extend(node.values())
        elif isinstance(node, list):
            stack.extend(node)


def _sha256(data):
    return hashlib.sha256(data).hexdigest()


def _same(digest, expected):
    """Constant-time comparison of a digest read from the file with the expected one."""
    return hmac.compare_digest(str(digest).encode("utf-8"), expected.encode("utf-8"))


def _key_bytes(key):
    if key is None:
        return None
    if isinstance(key, str):
        key = key.encode("utf-8")
    elif isinstance(key, (bytes, bytearray)):
        key = bytes(key)
    else:
        raise ValueError(f"key must be str or bytes; got {type(key).__name__}.")
    if len(key) < MIN_KEY_BYTES:
        raise ValueError(f"key has {len(key)} bytes; an HMAC key needs at least "
                         f"{MIN_KEY_BYTES} (e.g. secrets.token_hex(16)). An empty or short "
                         "key would let anyone who guesses it re-sign a modified file.")
    return key


def _summary(est, depth=0):
    """JSON summary of an estimator for :func:`model_info`: class and simple parameters."""
    node = {"class": _public_name(type(est)), "params": {}}
    for name, value in est.get_params(deep=False).items():
        if isinstance(value, BaseEstimator) and depth < 20:
            value = _summary(value, depth + 1)
        elif isinstance(value, (list, tuple)) and depth < 20 and all(
                isinstance(v, tuple) and len(v) == 2 and isinstance(v[1], BaseEstimator)
                for v in value) and value:
            value = [[n, _summary(e, depth + 1)] for n, e in value]  # Pipeline steps
        elif not (value is None or isinstance(value, (bool, int, float, str))):
            value = repr(value) if not isinstance(value, tuple) or len(value) > 10 else [
                v if isinstance(v, (bool, int, float, str)) or v is None else repr(v)
                for v in value]
        node["params"][name] = value
    return node


def _plain(value):
    return value is None or isinstance(value, (bool, int, float, str))


def _same_plain(a, b):
    if isinstance(a, bool) or isinstance(b, bool):
        return isinstance(a, bool) and isinstance(b, bool) and a == b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return a == b or (a != a and b != b)  # NaN is NaN
    if isinstance(a, str):
        return isinstance(b, str) and a == b
    return a is None and b is None


def _summary_mismatch(est, node, where="model", depth=0):
    """Where the manifest's summary (``model_info``) differs from the model the file
    holds: the class of every estimator and its plain parameters (those :func:`_summary`
    stores as values rather than as a repr), steps by name; or None."""
    actual = _public_name(type(est))
    if not isinstance(node, dict) or node.get("class") != actual:
        said = node.get("class") if isinstance(node, dict) else node
        return f"the manifest says {where} is {said!r}, the file holds {actual!r}"
    params, declared = restored_params(est, where), node.get("params")
    if not isinstance(declared, dict):
        return f"the manifest gives no parameters for {where} ({actual})"
    # parameters in both: a file from another scikit-learn may name others
    for name in [n for n in params if n in declared]:
        value, here, said = params[name], f"{where}.{name}", declared[name]
        if isinstance(value, BaseEstimator) and depth < 20:
            found = _summary_mismatch(value, said, here, depth + 1)
        elif (isinstance(value, (list, tuple)) and value and depth < 20 and all(
                isinstance(v, tuple) and len(v) == 2 and isinstance(v[1], BaseEstimator)
                for v in value)):
            if not (isinstance(said, list) and len(said) == len(value)
                    and all(isinstance(s, list) and len(s) == 2 for s in said)):
                return f"the manifest lists other steps for {here} than the file"
            found = None
            for (step, member), (said_step, said_member) in zip(value, said, strict=True):
                found = (f"the manifest names step {step!r} of {here} {said_step!r}"
                         if step != said_step else
                         _summary_mismatch(member, said_member, f"{here}[{step!r}]",
                                           depth + 1))
                if found:
                    break
        elif _plain(value) and not _same_plain(value, said):
            found = f"the manifest says {here} is {said!r}, the file holds {value!r}"
        else:
            found = None
        if found:
            return found
    return None


def save_model(model, path, *, key=None, trusted=(), metadata=None):
    """Save a fitted estimator or pipeline in a format whose loading runs no code.

    The model goes through :func:`skops.io.dumps`; estimators with a torch network
    (:class:`~skcam.nn.LSTMClassifier`) are stored through their plain-data
    ``get_fitted_state()``, so the weights are ``.npy`` arrays and nothing is
    pickled. The skops archive is wrapped with a manifest (format version, library
    versions, a summary of the model, the archive's SHA-256) and an optional HMAC.

    Parameters
    ----------
    model : estimator
        A (fitted) scikit-learn estimator or pipeline: skcam's transformers and
        classifiers, scikit-learn estimators (HistGradientBoosting included); aeon's
        MiniRocket with an explicit ``trusted``. An ``LSTMClassifier`` must have
        ``callbacks=None`` and an int or
        None ``random_state``.
    path : str or path-like
        Destination file (``.skcam`` by convention); overwritten if it exists.
    key : str or bytes, default=None
        Sign the file with an HMAC-SHA256 under this secret key (at least
        :data:`MIN_KEY_BYTES` bytes, e.g. ``secrets.token_hex(16)``), so that
        :func:`load_model` with the same key detects any modification, including a
        deliberate one with recomputed digests.
    trusted : iterable of class or str, default=()
        Extra classes (or dotted class names; never functions) the model may contain,
        besides skops' defaults and :data:`TRUSTED_CLASSES`; checked here so that a
        file that cannot be loaded with the same ``trusted`` is never written. The
        model's state is checked as :func:`load_model` checks it before anything is
        written.
    metadata : dict or None, default=None
        JSON data (str keys; str, numbers, bool, None, lists and dicts of them) stored
        in the manifest under ``"metadata"``, covered by its digest and signature, and
        returned by :func:`model_info` without building the model (e.g. a model card).

    Returns
    -------
    path : pathlib.Path
        The file written.

    See Also
    --------
    load_model : Rebuild the model from the file.
    model_info : Read a file's versions and structure without building the model.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> from sklearn.linear_model import LogisticRegression
    >>> from skcam.ensemble import BalancedEnsembleClassifier
    >>> from skcam.persistence import load_model, save_model
    >>> rng = np.random.default_rng(0)
    >>> X, y = rng.normal(size=(200, 3)), (rng.random(200) < 0.2).astype(int)
    >>> model = BalancedEnsembleClassifier(LogisticRegression(), n_estimators=3,
    ...                                    random_state=0).fit(X, y)
    >>> path = save_model(model, pathlib.Path(tempfile.mkdtemp()) / "model.skcam")
    >>> loaded = load_model(path)
    >>> bool(np.array_equal(loaded.predict_proba(X), model.predict_proba(X)))
    True
    """
    sio = import_optional("skops.io", "persist", purpose="Saving and loading skcam models")
    if not isinstance(model, BaseEstimator):
        raise ValueError(f"save_model saves estimators; got {type(model).__name__}.")
    allowed = _trusted_names(trusted)
    key = _key_bytes(key)
    try:  # the checks load_model will run: never write a file it would refuse
        check_restored(model)
    except ValueError as exc:
        raise ValueError(f"Cannot save this {type(model).__name__}: {exc}") from exc
    plain = _map(model, _to_stand_in)
    try:
        inner = sio.dumps(plain, compression=zipfile.ZIP_DEFLATED)
    except (TypeError, ValueError, NotImplementedError) as exc:
        raise ValueError(f"Cannot save this {type(model).__name__}: {exc}") from exc
    untrusted = sorted(set(sio.get_untrusted_types(data=inner)) - _type_paths(allowed))
    if untrusted:
        raise ValueError(
            f"Cannot save a model holding the types {untrusted}: they are not on the "
            "allowlist, so load_model would refuse the file. Pass trusted=[...] with their "
            "dotted names if their state is plain data."
        )
    if metadata is not None:
        if not isinstance(metadata, dict):
            raise ValueError(f"metadata must be a dict of JSON data; got "
                             f"{type(metadata).__name__}.")
        try:
            metadata = json.loads(json.dumps(metadata, allow_nan=False))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"metadata must be JSON data (no NaN or infinity): {exc}") from exc
    manifest = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "versions": library_versions(),
        "trusted": sorted(set(allowed) - TRUSTED_CLASSES),
        "files": {"model.skops": _sha256(inner)},
        "model": _summary(model),
        **({"metadata": metadata} if metadata is not None else {}),
    }
    manifest_bytes = json.dumps(manifest, indent=1, sort_keys=True).encode("utf-8")
    signature = {"manifest_sha256": _sha256(manifest_bytes),
                 "hmac_sha256": (hmac.new(key, manifest_bytes, hashlib.sha256).hexdigest()
                                 if key is not None else None)}
    path = Path(path)
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_STORED) as archive:
        archive.writestr("manifest.json", manifest_bytes)
        archive.writestr("model.skops", inner)
        archive.writestr("signature.json", json.dumps(signature, indent=1).encode("utf-8"))
    return path


def _open(path, key, limits):
    """The manifest and the checked skops bytes of a model file."""
    path = Path(path)
    where = repr(str(path))
    key = _key_bytes(key)  # a short key is refused before the file is read
    if not path.is_file():
        raise ValueError(f"No model file at {where}.")
    if path.stat().st_size > limits["max_file_bytes"]:
        raise ValueError(f"{where} has {path.stat().st_size} bytes, more than the limit "
                         f"{limits['max_file_bytes']}.")
    try:
        with zipfile.ZipFile(path) as archive:
            infos = {i.filename: i for i in _check_members(archive, where, limits,
                                                           expected=_OUTER)}
            if set(infos) != set(_OUTER):
                raise ValueError(f"{where} is not a skcam model file: members "
                                 f"{sorted(infos)}.")
            signature_bytes, _ = _read_member(archive, infos["signature.json"], where, limits,
                                              max_bytes=4096)
            manifest_bytes, manifest_sha = _read_member(
                archive, infos["manifest.json"], where, limits,
                max_bytes=limits["max_json_bytes"])
            signature = _parse_json(signature_bytes, "signature.json", where, limits)
            if not isinstance(signature, dict) or not _same(signature.get("manifest_sha256"),
                                                            manifest_sha):
                raise ValueError(f"{where}: the manifest does not match its SHA-256 digest; "
                                 "the file was modified or corrupted.")
            mac = signature.get("hmac_sha256")
            if key is not None:  # before the manifest is parsed
                if mac is None:
                    raise ValueError(f"{where} is not signed, but a key was given.")
                expected = hmac.new(key, manifest_bytes, hashlib.sha256).hexdigest()
                if not _same(mac, expected):
                    raise ValueError(f"{where}: the signature does not match this key; the "
                                     "file was modified or signed with another key.")
            elif mac is not None:
                warnings.warn(f"{where} is signed; pass its key to load_model to verify it.",
                              UserWarning, stacklevel=3)
            manifest = _parse_json(manifest_bytes, "manifest.json", where, limits)
            _check_manifest(manifest, where)
            files = manifest.get("files")
            digest = files.get("model.skops") if isinstance(files, dict) else None
            inner, inner_sha = _read_member(archive, infos["model.skops"], where, limits)
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, OSError,
            RuntimeError) as exc:
        raise ValueError(f"{where} is not a skcam model file or is corrupted: "
                         f"{type(exc).__name__}: {exc}.") from exc
    except MemoryError as exc:
        raise ValueError(f"{where} needs more memory than is available to read.") from exc
    if not _same(digest, inner_sha):
        raise ValueError(f"{where}: member model.skops does not match its SHA-256 digest; the "
                         "file was modified or corrupted.")
    return manifest, inner


def _check_manifest(manifest, where):
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT_NAME:
        raise ValueError(f"{where} is not a skcam model file (format "
                         f"{manifest.get('format') if isinstance(manifest, dict) else None!r}).")
    version = manifest.get("format_version")
    if not isinstance(version, Integral) or isinstance(version, bool) or version < 1:
        raise ValueError(f"{where}: invalid format version {version!r}.")
    if version > FORMAT_VERSION:
        versions = manifest.get("versions")
        written = versions.get("skcam", "unknown") if isinstance(versions, dict) else "unknown"
        raise ValueError(
            f"{where} uses model format version {version}, written by skcam {written}; "
            f"this skcam reads format version {FORMAT_VERSION}. Upgrade skcam to load it."
        )
    if version < FORMAT_VERSION:
        raise ValueError(f"{where} uses the pre-release model format version {version}, which "
                         f"this skcam no longer reads; refit and save the model again.")


def model_info(path, *, key=None, limits=None):
    """The manifest of a model file: format, versions and model summary.

    Integrity, version and limits are checked as by :func:`load_model`, but no
    estimator is built and the skops archive is not parsed.

    Parameters
    ----------
    path : str or path-like
        A file written by :func:`save_model`.
    key : str or bytes, default=None
        Verify the file's HMAC signature with this key.
    limits : dict, default=None
        Overrides of :data:`LIMITS`.

    Returns
    -------
    manifest : dict
        ``format``, ``format_version``, ``versions`` (of skcam, scikit-learn, numpy,
        torch, skorch, skops, python at save time), ``files`` (SHA-256 digests),
        ``model`` (class and parameters, nested for pipelines and ensembles) and, when
        :func:`save_model` was given it, ``metadata``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from skcam.preprocessing import ZScore
    >>> from skcam.persistence import model_info, save_model
    >>> path = save_model(ZScore(), pathlib.Path(tempfile.mkdtemp()) / "z.skcam")
    >>> info = model_info(path)
    >>> info["format"], info["format_version"], info["model"]["class"]
    ('skcam-model', 2, 'skcam.preprocessing.ZScore')
    """
    manifest, _ = _open(path, key, _limits(limits))
    return manifest


def load_model(path, *, key=None, trusted=(), limits=None):
    """Load a model saved by :func:`save_model`, without running code from the file.

    ``trusted`` entries that are not classes, and keys shorter than
    :data:`MIN_KEY_BYTES`, are refused before the file is opened. Then, in this order,
    each step before the next reads further: the archive's directory (member names,
    duplicates, encryption, declared sizes and compression ratios against
    :data:`LIMITS`), the manifest's SHA-256 and, when ``key`` is given, its HMAC —
    before the manifest is parsed; then the format version, the SHA-256 of the skops
    archive, that archive's directory (total declared size and ratio too), the actual
    decompressed size of every entry (decompressed in chunks, stopped at the declared
    size), the size, nesting depth and unique keys of its JSON schema and the JSON
    values inside it, the shape and dtype of every ``.npy`` header against its entry's
    size, and the types it names against skops' defaults plus :data:`TRUSTED_CLASSES`
    and ``trusted``. Only then does :func:`skops.io.loads` build the model; estimators
    stored as a fitted state are rebuilt by their ``from_fitted_state``, which checks
    network sizes against the arrays before allocating. The model must then be the one
    the manifest (:func:`model_info`) describes — classes and plain parameters — and
    its restored state is checked: every estimator's parameters against its
    constraints, skcam estimators' fitted attributes against their declaration
    (complete, typed, finite, nothing unknown; see
    :func:`skcam.utils.check_fitted_state`), HistGradientBoosting trees (child and
    feature indices, acyclic, finite leaves, bitsets), attributes shadowing methods.
    A warning is issued when the file was written with other versions of
    scikit-learn or torch.

    Parameters
    ----------
    path : str or path-like
        A file written by :func:`save_model`.
    key : str or bytes, default=None
        The key the file was signed with (at least :data:`MIN_KEY_BYTES` bytes); the
        signature is then verified.
    trusted : iterable of class or str, default=()
        Extra classes (or their dotted names) to allow, besides skops' defaults and
        :data:`TRUSTED_CLASSES`. Classes only: a function, builtin or module is
        refused, since a file allowed a function could call it.
    limits : dict, default=None
        Overrides of :data:`LIMITS` (e.g. ``{"max_total_bytes": 8 * 2**30}`` for a
        very large ensemble).

    Returns
    -------
    model : estimator
        The fitted model, with the same predictions as the saved one.

    Raises
    ------
    ValueError
        For a file that is not a model file, is corrupted, exceeds a limit, has
        another format version, fails a digest or signature check, names a type not on
        the allowlist, holds another model than its manifest says, or holds invalid
        parameters or fitted state; for a ``trusted`` entry that is not a class or a
        short ``key``. The message names the file (and the entry or estimator).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> from skcam.preprocessing import ZScore
    >>> from skcam.persistence import load_model, save_model
    >>> X = np.random.default_rng(0).normal(size=(10, 20, 2))
    >>> path = save_model(ZScore().fit(X), pathlib.Path(tempfile.mkdtemp()) / "z.skcam")
    >>> bool(np.array_equal(load_model(path).transform(X), ZScore().fit(X).transform(X)))
    True
    """
    sio = import_optional("skops.io", "persist", purpose="Saving and loading skcam models")
    limits = _limits(limits)
    allowed = _trusted_names(trusted)
    manifest, inner = _open(path, key, limits)
    where = repr(str(path))
    tree = _check_inner(inner, where, limits)
    try:
        untrusted = sio.get_untrusted_types(data=inner)
    except Exception as exc:  # skops' parser on a checked but malformed schema
        raise ValueError(f"{where}: the model schema is malformed: {exc}") from exc
    refused = sorted(set(untrusted) - _type_paths(allowed))
    if refused:
        unchecked = [_UNCHECKED[t] for t in refused if t in _UNCHECKED]
        raise ValueError(
            f"{where} names the types {refused}, which are not on the allowlist of types "
            "skcam loads. If you trust this file and the types hold only plain data, pass "
            "trusted=[...] with their dotted names."
            + (f" {'; '.join(unchecked)}: a crafted file could crash the process, so "
               "pass trusted= only for files from a source you trust (a signed file)."
               if unchecked else "")
        )
    caller = _type_paths(allowed - TRUSTED_CLASSES) - _type_paths(TRUSTED_CLASSES)
    _check_calls(tree, set(untrusted) & caller, where)
    saved = manifest.get("versions")
    saved = saved if isinstance(saved, dict) else {}
    current = library_versions()
    differ = [f"{lib} {saved[lib]} (now {current[lib]})" for lib in ("scikit-learn", "torch")
              if lib in saved and lib in current and saved[lib] != current[lib]]
    if differ:
        warnings.warn(
            f"{where} was saved with {', '.join(differ)}; fitted attributes may not be "
            "compatible across versions. Check the predictions, or refit.",
            UserWarning, stacklevel=2,
        )
    try:
        with warnings.catch_warnings():
            # the version mismatch is reported once, above, not once per estimator
            warnings.filterwarnings("ignore", message=".*Trying to unpickle estimator")
            model = sio.loads(inner, trusted=untrusted)
        model = _map(model, _from_stand_in(allowed))
    except ValueError as exc:
        raise ValueError(f"{where} (model.skops): {exc}") from exc
    except MemoryError as exc:
        raise ValueError(f"{where} needs more memory than is available to rebuild its "
                         "model; lower the limits (LIMITS) to refuse such files sooner.") \
            from exc
    except Exception as exc:  # skops/numpy errors on malformed content: name the file
        raise ValueError(f"{where} (model.skops) cannot be rebuilt (malformed or "
                         f"incompatible file): {type(exc).__name__}: {exc}") from exc
    if not isinstance(model, BaseEstimator):
        raise ValueError(f"{where} does not hold an estimator.")
    try:
        mismatch = _summary_mismatch(model, manifest.get("model"))
    except ValueError as exc:  # a restored estimator without all its parameters
        raise ValueError(f"{where}: malformed model: {exc}") from exc
    if mismatch:
        raise ValueError(f"{where} says one model and holds another: {mismatch}. Refused, "
                         "as model_info and the model would disagree.")
    try:
        check_restored(model)
    except ValueError as exc:
        raise ValueError(f"{where}: malformed model: {exc}") from exc
    return model
