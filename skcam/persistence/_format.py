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
nesting depth of every JSON text, and the shape and dtype in every ``.npy`` header
against the member's size. After skops built the model, the restored state is
checked: no attribute may shadow a method, skcam estimators' float arrays must be
finite and scales positive.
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

from ..utils import import_optional

__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "LIMITS", "TRUSTED_CLASSES", "load_model",
           "model_info", "save_model"]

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
    "aeon.transformations.collection.convolution_based._minirocket.MiniRocket",
})

#: Resource limits enforced before anything in a file is parsed or allocated. Override
#: per call with ``load_model(..., limits={...})``.
LIMITS = {
    "max_file_bytes": 4 * 2**30,      # the model file on disk
    "max_members": 100_000,           # entries of the inner skops archive
    "max_member_bytes": 2 * 2**30,    # decompressed size of one entry
    "max_total_bytes": 4 * 2**30,     # decompressed size of all entries together
    "max_ratio": 100.0,               # decompressed / compressed, for entries > 1 MiB
    "max_json_bytes": 64 * 2**20,     # schema.json and manifest.json
    "max_json_depth": 200,            # nesting of [ and { in a JSON text
}

_OUTER = ("manifest.json", "model.skops", "signature.json")
_RATIO_FLOOR = 2**20  # small members may compress arbitrarily well (zeros): no ratio check
_CHUNK = 2**20


def _trusted_names(trusted):
    if isinstance(trusted, str):
        trusted = [trusted]
    extra = set(trusted or ())
    bad = [t for t in extra if not isinstance(t, str) or t.count(".") < 1]
    if bad:
        raise ValueError(f"trusted must be dotted class names like 'package.Class'; got {bad}.")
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


# -- checks on restored state ---------------------------------------------------------------
def _check_restored(obj, where="model", depth=0):
    """Refuse restored state that would fail later or hijack a method: at load, not predict."""
    if depth > 100:
        raise ValueError("Malformed model file: estimators nested more than 100 levels deep.")
    if isinstance(obj, BaseEstimator):
        cls = type(obj)
        for name, value in vars(obj).items():
            if name.startswith("__") or callable(getattr(cls, name, None)) or isinstance(
                    getattr(cls, name, None), property):
                raise ValueError(f"Malformed model file: {where} ({cls.__name__}) has an "
                                 f"attribute {name!r}, which would shadow a method.")
            here = f"{where}.{name}"
            if (cls.__module__.startswith("skcam.") and name.endswith("_")
                    and isinstance(value, (np.ndarray, float)) and np.asarray(value).dtype.kind
                    == "f" and not np.isfinite(value).all()):
                raise ValueError(f"Malformed model file: {here} holds non-finite values.")
            if name == "scale_" and np.asarray(value).dtype.kind == "f" and not (
                    np.isfinite(value).all() and (np.asarray(value) > 0).all()):
                raise ValueError(f"Malformed model file: {here} must be finite and positive; "
                                 "a zero or non-finite scale would give infinite features.")
            _check_restored(value, here, depth + 1)
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            _check_restored(v, f"{where}[{i}]", depth + 1)
    elif isinstance(obj, dict):
        for k, v in obj.items():
            _check_restored(v, f"{where}[{k!r}]", depth + 1)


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
    total = 0
    for info in infos:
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
    if total > limits["max_total_bytes"]:
        raise ValueError(f"{where} declares {total} bytes in all, more than the limit "
                         f"{limits['max_total_bytes']}.")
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
        return json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ValueError(f"{where}: {what} is not valid JSON (corrupted or tampered file): "
                         f"{exc}") from exc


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
        except (ValueError, SyntaxError, EOFError, OSError, TypeError) as exc:
            raise ValueError(f"{where}: array {info.filename!r} has a malformed header: "
                             f"{exc}") from exc
        header = stream.tell()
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
    """Every bounded check on the skops archive, before skops opens it."""
    where = f"{where} (model.skops)"
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            infos = _check_members(archive, where, limits)
            if "schema.json" not in {i.filename for i in infos}:
                raise ValueError(f"{where} has no schema.json.")
            for info in infos:
                if info.filename == "schema.json":
                    schema, _ = _read_member(archive, info, where, limits,
                                             max_bytes=limits["max_json_bytes"])
                    _parse_json(schema, "schema.json", where, limits)
                elif info.filename.endswith(".npy"):
                    _read_member(archive, info, where, limits, keep=False)
                    _check_npy(archive, info, where)
                else:
                    _read_member(archive, info, where, limits, keep=False)
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, OSError) as exc:
        raise ValueError(f"{where} is corrupted: {exc}.") from exc


def _sha256(data):
    return hashlib.sha256(data).hexdigest()


def _same(digest, expected):
    """Constant-time comparison of a digest read from the file with the expected one."""
    return hmac.compare_digest(str(digest).encode("utf-8"), expected.encode("utf-8"))


def _key_bytes(key):
    if key is None:
        return None
    if isinstance(key, str):
        return key.encode("utf-8")
    if isinstance(key, (bytes, bytearray)):
        return bytes(key)
    raise ValueError(f"key must be str or bytes; got {type(key).__name__}.")


def _versions():
    import platform

    import sklearn

    import skcam

    versions = {"skcam": skcam.__version__, "scikit-learn": sklearn.__version__,
                "numpy": np.__version__, "python": platform.python_version()}
    for module in ("torch", "skorch", "skops"):
        try:
            versions[module] = importlib.import_module(module).__version__
        except ImportError:
            pass
    return versions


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
        classifiers, scikit-learn estimators (HistGradientBoosting included), aeon's
        MiniRocket. An ``LSTMClassifier`` must have ``callbacks=None`` and an int or
        None ``random_state``.
    path : str or path-like
        Destination file (``.skcam`` by convention); overwritten if it exists.
    key : str or bytes, default=None
        Sign the file with an HMAC-SHA256 under this secret key, so that
        :func:`load_model` with the same key detects any modification, including a
        deliberate one with recomputed digests.
    trusted : iterable of str, default=()
        Extra dotted class names the model may contain, besides skops' defaults and
        :data:`TRUSTED_CLASSES`; checked here so that a file that cannot be loaded
        with the same ``trusted`` is never written.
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
        "versions": _versions(),
        "trusted": sorted(set(allowed) - TRUSTED_CLASSES),
        "files": {"model.skops": _sha256(inner)},
        "model": _summary(model),
        **({"metadata": metadata} if metadata is not None else {}),
    }
    manifest_bytes = json.dumps(manifest, indent=1, sort_keys=True).encode("utf-8")
    key = _key_bytes(key)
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
            key = _key_bytes(key)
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
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, OSError) as exc:
        raise ValueError(f"{where} is not a skcam model file or is corrupted: {exc}.") from exc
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

    In this order, each step before the next reads further: the archive's directory
    (member names, duplicates, declared sizes and compression ratios against
    :data:`LIMITS`), the manifest's SHA-256 and, when ``key`` is given, its HMAC —
    before the manifest is parsed; then the format version, the SHA-256 of the skops
    archive, that archive's directory, the actual decompressed size of every entry
    (decompressed in chunks, stopped at the declared size), the size and nesting
    depth of its JSON schema, the shape and dtype of every ``.npy`` header against
    its entry's size, and the types it names against skops' defaults plus
    :data:`TRUSTED_CLASSES` and ``trusted``. Only then does :func:`skops.io.loads`
    build the model; estimators stored as a fitted state are rebuilt by their
    ``from_fitted_state``, which checks network sizes against the arrays before
    allocating. The restored state is then checked (attributes shadowing methods,
    non-finite arrays, zero scales). A warning is issued when the file was written
    with other versions of scikit-learn or torch.

    Parameters
    ----------
    path : str or path-like
        A file written by :func:`save_model`.
    key : str or bytes, default=None
        The key the file was signed with; the signature is then verified.
    trusted : iterable of str, default=()
        Extra dotted class names to allow, besides skops' defaults and
        :data:`TRUSTED_CLASSES`.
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
        the allowlist, or holds invalid fitted state; the message names the file.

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
    _check_inner(inner, where, limits)
    try:
        untrusted = sio.get_untrusted_types(data=inner)
    except Exception as exc:  # skops' parser on a checked but malformed schema
        raise ValueError(f"{where}: the model schema is malformed: {exc}") from exc
    refused = sorted(set(untrusted) - _type_paths(allowed))
    if refused:
        raise ValueError(
            f"{where} names the types {refused}, which are not on the allowlist of types "
            "skcam loads. If you trust this file and the types hold only plain data, pass "
            "trusted=[...] with their dotted names."
        )
    saved = manifest.get("versions")
    saved = saved if isinstance(saved, dict) else {}
    current = _versions()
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
        raise ValueError(f"{where}: {exc}") from exc
    except Exception as exc:  # skops/numpy errors on malformed content: name the file
        raise ValueError(f"{where} cannot be rebuilt (malformed or incompatible file): "
                         f"{type(exc).__name__}: {exc}") from exc
    if not isinstance(model, BaseEstimator):
        raise ValueError(f"{where} does not hold an estimator.")
    _check_restored(model)
    return model
