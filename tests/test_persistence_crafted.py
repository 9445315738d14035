"""Crafted model files (issue 21): no file may crash, hang or mislead the loader.

Every file here is unsigned with its digests recomputed (``_hostile.forge``), as anyone
can make one. Files that crashed (segfault) or hung the process on the format before
these checks are loaded in a child process with a timeout (``_hostile.ChildLoader``),
so a crash fails the test rather than the run.
"""

import copy
import io
import json
import os
import re
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from _hostile import (
    ChildLoader,
    find,
    forge,
    raw_zip,
    read_inner,
    read_outer,
    sign,
    zeros_bomb,
    zip_bytes,
)
from sklearn.ensemble import HistGradientBoostingClassifier
from sklearn.pipeline import make_pipeline

import skcam
from skcam import BalancedEnsembleClassifier, KinematicFilter, LSTMClassifier, Windower, ZScore
from skcam.persistence import LIMITS, MIN_KEY_BYTES, load_model, save_model

ROOT = Path(skcam.__file__).parents[1]
KEY = "a-key-of-sixteen-bytes-or-more"


@pytest.fixture(scope="module")
def loader():
    child = ChildLoader(ROOT, timeout=90.0)
    yield child
    child.close()


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("crafted")


def _saved(folder, name, model, X, method):
    path = save_model(model, folder / f"{name}.skcam")
    data = folder / f"{name}.X.npy"
    np.save(data, X)
    return {"model": model, "path": path, "X": X, "data": data, "method": method,
            "expected": np.asarray(getattr(model, method)(X))}


@pytest.fixture(scope="module")
def hgb(folder):
    rng = np.random.default_rng(0)
    X = rng.normal(size=(300, 6))
    y = (X[:, 0] + X[:, 1] ** 2 > 0.8).astype(int)
    model = HistGradientBoostingClassifier(max_iter=5, max_leaf_nodes=8, random_state=0)
    return _saved(folder, "hgb", model.fit(X, y), X, "predict_proba")


@pytest.fixture(scope="module")
def zscore(folder):
    X = np.random.default_rng(1).normal(size=(20, 30, 4))
    return _saved(folder, "zscore", ZScore().fit(X), X, "transform")


@pytest.fixture(scope="module")
def kinematic(folder):
    X = np.random.default_rng(2).normal(scale=1e-3, size=(10, 60, 8)).cumsum(axis=1)
    return _saved(folder, "kf", KinematicFilter().fit(X), X, "transform")


@pytest.fixture(scope="module")
def lstm_ensemble(folder):
    rng = np.random.default_rng(3)
    X = rng.normal(size=(48, 8, 2)).astype(np.float32)
    y = (X[:, -1, 0] > 0.5).astype(int)
    lstm = LSTMClassifier(hidden_sizes=(3,), max_epochs=1, batch_size=16, n_threads=1,
                          early_stopping=False, random_state=0)
    model = BalancedEnsembleClassifier(lstm, n_estimators=2, random_state=0).fit(X, y)
    return _saved(folder, "lstm", model, X, "predict_proba")


@pytest.fixture(scope="module")
def pipeline(folder):
    X = np.random.default_rng(4).normal(size=(20, 60, 4))
    model = make_pipeline(Windower(duration=1.0), ZScore()).fit(X)
    return _saved(folder, "pipe", model, X, "transform")


def _refused(reply, match):
    assert "refused" in reply, f"not refused at load: {reply}"
    assert match in reply["refused"], reply["refused"]


def _schema_node(schema, cls):
    return find(schema, lambda d: d.get("__class__") == cls)[0]


def _replace_array(path, dst, cls, attribute, edit):
    """``path`` with ``cls.attribute`` (an .npy entry) replaced by ``edit(array)``."""
    def replace(entries):
        node = _schema_node(json.loads(entries["schema.json"]), cls)
        name = node["content"]["content"][attribute]["file"]
        array = np.load(io.BytesIO(entries[name]), allow_pickle=False)
        buffer = io.BytesIO()
        np.save(buffer, edit(array.copy()), allow_pickle=False)
        entries[name] = buffer.getvalue()
        return entries

    return forge(path, dst, inner=replace)


def _skops_bytes(model):
    import skops.io as sio

    return sio.dumps(model)


# --- HistGradientBoosting trees: crashes and hangs before --------------------------------


def _edit_root(field, value):
    def edit(nodes):
        nodes[0][field] = value
        return nodes
    return edit


@pytest.mark.parametrize("field, value, match", [
    ("left", 10**6, "not a tree"),          # before: segfault (signal 11) in predict_proba
    ("feature_idx", 10**6, "splits on feature"),  # before: segfault
    ("left", 0, "not a tree"),              # the root its own child; before: hangs forever
    ("right", 1, "not a tree"),             # both children the same node
])
def test_crafted_tree_nodes_are_refused_not_crashing(hgb, loader, tmp_path, field, value, match):
    hostile = _replace_array(hgb["path"], tmp_path / "tree.skcam", "TreePredictor", "nodes",
                             _edit_root(field, value))
    _refused(loader.ask(hostile, hgb["data"], hgb["method"]), match)


def test_non_finite_leaves_and_inconsistent_trees_are_refused(hgb, tmp_path):
    def nan_leaf(nodes):
        nodes["value"][np.flatnonzero(nodes["is_leaf"])[0]] = np.nan
        return nodes

    with pytest.raises(ValueError, match="non-finite leaf values"):  # before: NaN probabilities
        load_model(_replace_array(hgb["path"], tmp_path / "nan.skcam", "TreePredictor",
                                  "nodes", nan_leaf))

    def one_tree_more(tree):
        owner = _schema_node(tree, "HistGradientBoostingClassifier")["content"]["content"]
        owner["n_trees_per_iteration_"]["content"] = "2"

    with pytest.raises(ValueError, match="n_trees_per_iteration_=2 does not match"):
        load_model(forge(hgb["path"], tmp_path / "n.skcam", schema=one_tree_more))


def test_valid_tree_ensembles_still_round_trip(hgb):
    np.testing.assert_array_equal(load_model(hgb["path"]).predict_proba(hgb["X"]),
                                  hgb["expected"])


# --- restored state complete and typed ---------------------------------------------------


def _drop_key(node, name, *, key_types_too=True):
    content = node["content"]
    keys = list(content["content"])
    if key_types_too:
        del content["key_types"]["content"][keys.index(name)]
    del content["content"][name]


def test_a_zscore_without_scale_is_refused_at_load(zscore, tmp_path):
    def drop(tree):
        _drop_key(_schema_node(tree, "ZScore"), "scale_")

    with pytest.raises(ValueError, match=r"ZScore is fitted but lacks the attributes \['scale_'\]"):
        load_model(forge(zscore["path"], tmp_path / "noscale.skcam", schema=drop))

    def short_key_types(tree):  # skops zips keys with their types: scale_ silently dropped
        _schema_node(tree, "ZScore")["content"]["key_types"]["content"].pop()

    with pytest.raises(ValueError, match=r"lacks the attributes \['scale_'\]"):
        load_model(forge(zscore["path"], tmp_path / "short.skcam", schema=short_key_types))


def test_an_lstm_member_without_its_network_is_refused_at_load(lstm_ensemble, tmp_path):
    model = lstm_ensemble["model"]
    hollow = copy.copy(model)
    members = []
    for member in model.estimators_:  # the fitted attributes, but no net_
        bare = LSTMClassifier(**member.get_params())
        for name in ("classes_", "n_features_in_", "n_channels_in_", "n_iter_"):
            setattr(bare, name, getattr(member, name))
        members.append(bare)
    hollow.estimators_ = members
    hostile = forge(lstm_ensemble["path"], tmp_path / "hollow.skcam",
                    inner=_skops_bytes(hollow))
    with pytest.raises(ValueError, match=r"LSTMClassifier is fitted but lacks the attributes "
                                         r"\['net_'\]"):  # before: AttributeError at predict
        load_model(hostile)


@pytest.mark.parametrize("scale, match", [
    ("object", "an array of dtype float64; got an array of dtype object"),  # before:
    # ZeroDivisionError at transform
    ("str", "an array of dtype float64; got an array of dtype <U"),  # before: numpy's
    # casting TypeError
    ("shape", "of shape (4,)"),                         # before: a broadcasting message
])
def test_a_zscore_scale_of_the_wrong_kind_is_refused_at_load(zscore, tmp_path, scale, match):
    if scale == "object":
        bad = copy.copy(zscore["model"])
        bad.scale_ = np.zeros(4, dtype=object)  # skops stores it as a JSON list
        hostile = forge(zscore["path"], tmp_path / "obj.skcam", inner=_skops_bytes(bad))
    else:
        edit = (lambda a: a.astype(str)) if scale == "str" else (lambda a: np.ones(5))
        hostile = _replace_array(zscore["path"], tmp_path / "s.skcam", "ZScore", "scale_", edit)
    with pytest.raises(ValueError, match=r"ZScore.scale_ must be .*" + re.escape(match)):
        load_model(hostile)


def test_a_filter_other_than_its_parameters_design_is_refused(kinematic, tmp_path):
    def huge(sos):
        sos[0, 0] = 1e300
        return sos

    hostile = _replace_array(kinematic["path"], tmp_path / "sos.skcam", "KinematicFilter",
                             "position_sos_", huge)
    with pytest.raises(ValueError, match="position_sos_ must be the Butterworth filter"):
        load_model(hostile)  # before: "Input X contains NaN" downstream


def test_invalid_parameters_are_refused_at_load(kinematic, tmp_path):
    def nan_fs(tree):
        _schema_node(tree, "KinematicFilter")["content"]["content"]["fs"]["content"] = "NaN"

    def said(manifest):  # the manifest agrees, so only the parameter check can refuse it
        manifest["model"]["params"]["fs"] = float("nan")

    hostile = forge(kinematic["path"], tmp_path / "fs.skcam", schema=nan_fs, manifest=said)
    with pytest.raises(ValueError, match=r"KinematicFilter\) has invalid parameters: The 'fs'"):
        load_model(hostile)  # before: "Give every step fs=nan" at predict


def test_unknown_attributes_are_refused_naming_them(zscore, tmp_path):
    def extra(tree):
        content = _schema_node(tree, "ZScore")["content"]
        content["content"]["extra_"] = dict(content["content"]["n_samples_seen_"])
        content["key_types"]["content"].append(content["key_types"]["content"][0])

    def newer(manifest):
        manifest["versions"]["skcam"] = "99.0"

    hostile = forge(zscore["path"], tmp_path / "extra.skcam", schema=extra, manifest=newer)
    with pytest.raises(ValueError, match=r"ZScore has the attributes \['extra_'\], which this "
                                         "version of skcam does not know"):
        load_model(hostile)  # before: loaded without a word


def test_every_allowlisted_skcam_estimator_declares_its_fitted_state():
    import importlib

    from skcam.persistence import TRUSTED_CLASSES
    from skcam.utils import fitted_declaration

    for dotted in sorted(TRUSTED_CLASSES):
        module, _, name = dotted.rpartition(".")
        if not module.startswith("skcam.") or name.startswith("_"):
            continue
        cls = getattr(importlib.import_module(module), name)
        # a container with no fitted attributes declares an empty dict
        assert fitted_declaration(cls) is not None, f"{dotted} declares no _fitted_attributes"


# --- one model type per file, duplicate keys, keys ---------------------------------------


def test_a_file_holding_another_model_than_its_manifest_says_is_refused(pipeline, zscore,
                                                                        tmp_path):
    other = read_outer(zscore["path"])["model.skops"]
    hostile = forge(pipeline["path"], tmp_path / "swap.skcam", inner=other)
    with pytest.raises(ValueError, match=r"says one model and holds another: the manifest says "
                                         r"model is 'sklearn.pipeline.Pipeline'"):
        load_model(hostile)  # before: a ZScore, while model_info said Pipeline


def test_duplicate_json_keys_are_refused(zscore, tmp_path):
    def twice(entries):
        text = entries["schema.json"].decode()
        scale = json.dumps(_schema_node(json.loads(text), "ZScore")["content"]["content"][
            "mean_"])
        entries["schema.json"] = text.replace('"scale_": ', f'"scale_": {scale}, "scale_": ',
                                              1).encode()
        return entries

    with pytest.raises(ValueError, match="schema.json has the key 'scale_' twice"):
        load_model(forge(zscore["path"], tmp_path / "dup.skcam", inner=twice))


@pytest.mark.parametrize("key", ["", "short", b"x" * (MIN_KEY_BYTES - 1)])
def test_empty_and_short_keys_are_refused_at_save_and_load(zscore, tmp_path, key):
    with pytest.raises(ValueError, match=f"an HMAC key needs at least {MIN_KEY_BYTES}"):
        save_model(zscore["model"], tmp_path / "k.skcam", key=key)  # before: signed with ""
    signed = save_model(zscore["model"], tmp_path / "ok.skcam", key=KEY)
    with pytest.raises(ValueError, match=f"an HMAC key needs at least {MIN_KEY_BYTES}"):
        load_model(signed, key=key)
    np.testing.assert_array_equal(load_model(signed, key=KEY).transform(zscore["X"]),
                                  zscore["expected"])


# --- trusted= takes classes only ---------------------------------------------------------


def test_trusted_refuses_anything_but_classes_before_reading(zscore, tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(os, "system", lambda *a: calls.append(a) or 0)

    def call_system(tree):
        tree["__module__"], tree["__class__"] = "os", "system"

    crafted = forge(zscore["path"], tmp_path / "os.skcam", schema=call_system)
    with pytest.raises(ValueError, match=r"trusted entry 'os.system' is a "
                                         r"(builtin_function_or_method|function), not a class"):
        load_model(crafted, trusted=["os.system"])  # before: os.system ran
    assert calls == []
    for entry, match in [("builtins.eval", "not a class"), ("os.path", "is a module"),
                         ("no_such_module_x.Thing", "names no importable class"), (len, "len")]:
        with pytest.raises(ValueError, match=match):
            load_model(tmp_path / "does-not-exist.skcam", trusted=[entry])
        with pytest.raises(ValueError, match=match):
            save_model(zscore["model"], tmp_path / "never.skcam", trusted=[entry])
    assert not (tmp_path / "never.skcam").exists()
    # classes, by name or as objects, still extend the allowlist
    assert load_model(zscore["path"], trusted=[ZScore, "collections.OrderedDict"]) is not None


CALLS = []


class Recorder:
    """A class a caller may trust; calling it (not rebuilding it from state) is recorded."""

    def __init__(self, *args):
        CALLS.append(args)


def test_a_trusted_class_is_never_called_with_arguments_from_the_file(zscore, tmp_path):
    def call(tree):  # skops' ConstructorFromReduceNode calls the class with the file's args
        kept = {k: v for k, v in tree.items() if not k.startswith("__") and k != "content"}
        tree.clear()
        tree.update(kept)  # the protocol version
        tree.update({"__class__": "Recorder", "__module__": Recorder.__module__,
                     "__loader__": "ConstructorFromReduceNode",
                     "content": {"__class__": "tuple", "__module__": "builtins",
                                 "__loader__": "TupleNode", "content": []}})

    crafted = forge(zscore["path"], tmp_path / "call.skcam", schema=call)
    CALLS.clear()
    with pytest.raises(ValueError, match=r"would call .*Recorder \(a class given in trusted=\)"):
        load_model(crafted, trusted=[f"{Recorder.__module__}.Recorder"])  # Popen: a program
    assert CALLS == []


# --- every parser error a ValueError naming the file and the entry ----------------------


def _first_npy(entries):
    return sorted(n for n in entries if n.endswith(".npy"))[0]


def test_a_broken_npy_header_is_a_value_error_naming_the_entry(zscore, tmp_path):
    def bracket(entries):  # ")" -> "(": numpy's header parser raised tokenize's TokenError
        name = _first_npy(entries)
        entries[name] = entries[name].replace(b")", b"(", 1)
        return entries

    name = _first_npy(read_inner(zscore["path"]))
    with pytest.raises(ValueError, match=rf"array '{name}' has a malformed header: TokenError"):
        load_model(forge(zscore["path"], tmp_path / "tok.skcam", inner=bracket))


def test_a_negative_dimension_is_refused_naming_the_entry(zscore, tmp_path):
    def negative(entries):
        name = _first_npy(entries)
        header = io.BytesIO()
        np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False,
                                                      "shape": (-1, -1, 4)})
        entries[name] = header.getvalue() + bytes(32)
        return entries

    with pytest.raises(ValueError, match=r"declares shape \(-1, -1, 4\): dimensions must be "
                                         "non-negative"):
        load_model(forge(zscore["path"], tmp_path / "neg.skcam", inner=negative))


def test_a_huge_integer_is_a_value_error_naming_file_and_entry(zscore, tmp_path):
    outer = read_outer(zscore["path"])
    manifest = outer["manifest.json"].replace(b'"format_version": 2',
                                              b'"format_version": ' + b"7" * 5000)
    hostile = tmp_path / "digits.skcam"
    hostile.write_bytes(zip_bytes({"manifest.json": manifest, "model.skops": outer["model.skops"],
                                   "signature.json": sign(manifest)}))
    with pytest.raises(ValueError, match=r"digits.skcam': manifest.json is not valid JSON"):
        load_model(hostile)

    def digits(tree):
        node = _schema_node(tree, "ZScore")["content"]["content"]["n_samples_seen_"]
        node["content"] = "7" * 5000

    with pytest.raises(ValueError, match=r"\(model.skops\): a JSON value in schema.json is not "
                                         "valid JSON"):
        load_model(forge(zscore["path"], tmp_path / "d2.skcam", schema=digits))


def _flag_encrypted(blob, name):
    """``blob`` (a zip) with the encryption bit set on entry ``name``."""
    raw, encoded = bytearray(blob), name.encode()
    for signature, flag_at, name_at in ((b"PK\x03\x04", 6, 30), (b"PK\x01\x02", 8, 46)):
        at = 0
        while (at := raw.find(signature, at)) >= 0:
            if raw[at + name_at:at + name_at + len(encoded)] == encoded:
                raw[at + flag_at] |= 0x1
            at += 4
    return bytes(raw)


def test_an_encrypted_entry_is_a_value_error_naming_it(zscore, tmp_path):
    inner = read_outer(zscore["path"])["model.skops"]
    hostile = forge(zscore["path"], tmp_path / "enc.skcam",
                    inner=_flag_encrypted(inner, "schema.json"))
    with pytest.raises(ValueError, match="entry 'schema.json' is encrypted"):
        load_model(hostile)  # before: a bare RuntimeError


def test_many_small_entries_inflating_together_are_refused_from_the_directory(zscore,
                                                                               tmp_path):
    # 3400 entries of 1 MiB (each under the per-entry ratio floor) in a 3.6 MB file
    stream, crc = zeros_bomb(1)
    inner = read_inner(zscore["path"])
    entries = [{"name": n, "data": b, "method": 0, "crc": _crc(b), "size": len(b)}
               for n, b in inner.items()]
    entries += [{"name": f"pad{i}.bin", "data": stream, "method": 8, "crc": crc,
                 "size": 2**20} for i in range(3400)]
    hostile = forge(zscore["path"], tmp_path / "many.skcam", inner=raw_zip(entries))
    assert hostile.stat().st_size < 4 * 10**6
    tracemalloc.start()
    start = time.perf_counter()
    try:
        with pytest.raises(ValueError, match=r"3404 entries declare \d+ bytes from \d+ "
                                             r"compressed, a ratio of \d+, more than the limit"):
            load_model(hostile)  # before: loaded after 29 s of decompression
    finally:
        seconds = time.perf_counter() - start
        peak = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
    print(f"refused in {seconds:.2f} s, peak {peak:.0f} MiB")
    assert peak < 100  # the file itself is read (3.6 MB); nothing is inflated
    assert LIMITS["max_total_ratio"] == 100.0


def _crc(data):
    import zlib
    return zlib.crc32(data)


def test_memory_errors_while_rebuilding_are_value_errors_naming_the_file(zscore, monkeypatch):
    import skops.io

    def no_memory(*args, **kwargs):
        raise MemoryError("Unable to allocate output buffer.")

    monkeypatch.setattr(skops.io, "loads", no_memory)
    with pytest.raises(ValueError, match=r"zscore.skcam' needs more memory than is available"):
        load_model(zscore["path"])


# --- property: a mutated file gives a clear ValueError or identical predictions ------------

#: Examples per model type (4 types): the whole property test stays under a minute on a
#: loaded 2-core machine (each example is one file forged and loaded in the child).
MUTATION_EXAMPLES = 15
_JSON_VALUES = ["0", "-1", "1", "2", "1e300", "NaN", "Infinity", "-Infinity", "null", "true",
                '"x"', "[]", "{}", "[1, 2]", "4294967297", "7" * 5000]
_CLASSES = [("ZScore", "skcam.preprocessing._zscore"),
            ("KinematicFilter", "skcam.preprocessing._kinematic_filter"),
            ("TreePredictor", "sklearn.ensemble._hist_gradient_boosting.predictor"),
            ("LSTMClassifier", "skcam.nn._classifier"), ("dict", "builtins"),
            ("list", "builtins"), ("ndarray", "numpy"), ("_FittedState",
                                                          "skcam.persistence._format")]
_LOADERS = ["DictNode", "ListNode", "JsonNode", "ObjectNode", "NdArrayNode", "TupleNode"]
_NUMBERS = [0, 1, 2, -1, 7, 10**6, 2**31, 0.5, -3.0, 1e300]
_SPECIAL = [np.nan, np.inf, -np.inf]


@pytest.fixture(scope="module")
def models(hgb, zscore, kinematic, lstm_ensemble):
    return {"hgb": hgb, "zscore": zscore, "kinematic": kinematic, "lstm": lstm_ensemble}


def _finite_number(text):
    """True for the JSON text of a finite number of moderate size (a value-only edit)."""
    try:
        value = json.loads(text) if isinstance(text, str) and len(text) < 20 else None
    except ValueError:
        return False
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and np.isfinite(value) and abs(value) < 1e100)


def _mutate_schema(tree, data):
    """One edit of the parsed schema; True when it only changes a number's value."""
    from hypothesis import assume
    from hypothesis import strategies as st

    nodes = find(tree, lambda d: "__loader__" in d)
    node = nodes[data.draw(st.integers(0, len(nodes) - 1), label="node")]
    op = data.draw(st.sampled_from(["json", "drop", "class", "loader"]), label="op")
    if op == "json":
        assume(node.get("__loader__") == "JsonNode")
        old, new = node.get("content"), data.draw(st.sampled_from(_JSON_VALUES), label="v")
        node["content"] = new
        return _finite_number(old) and _finite_number(new)
    if op == "drop":
        content = node.get("content")
        assume(isinstance(content, dict) and isinstance(content.get("content"), dict)
               and content["content"])
        keys = list(content["content"])
        key = keys[data.draw(st.integers(0, len(keys) - 1), label="key")]
        if data.draw(st.booleans(), label="with its key type") and "key_types" in content:
            types = content["key_types"].get("content", [])
            if len(types) == len(keys):
                del types[keys.index(key)]
        del content["content"][key]
    elif op == "class":
        node["__class__"], node["__module__"] = data.draw(st.sampled_from(_CLASSES), label="c")
    else:
        node["__loader__"] = data.draw(st.sampled_from(_LOADERS), label="loader")
    return False


def _mutate_array(array, data):
    """One edit of an array; True when it only sets an element to another finite number."""
    from hypothesis import assume
    from hypothesis import strategies as st

    op = data.draw(st.sampled_from(["set", "special", "dtype", "shape"]), label="array op")
    if array.dtype.names:  # a structured array: HistGradientBoosting's tree nodes
        assume(op in ("set", "special") and array.size)
        field = data.draw(st.sampled_from(array.dtype.names), label="field")
        target = array[field]
    else:
        field, target = None, array
    if op in ("set", "special"):
        assume(target.size > 0)
        at = data.draw(st.integers(0, target.size - 1), label="at")
        value = data.draw(st.sampled_from(_NUMBERS if op == "set" else _SPECIAL), label="x")
        flat = target.reshape(-1)
        try:
            with np.errstate(all="ignore"):
                flat[at] = value
        except (OverflowError, ValueError, TypeError):
            assume(False)
        if field is not None:
            array[field] = flat.reshape(target.shape)
            return op == "set"
        return op == "set" and array.dtype.kind in "fiu"
    if op == "dtype":
        dtype = data.draw(st.sampled_from(["float32", "int64", "<U4", "bool", "complex128"]))
        assume(array.dtype != np.dtype(dtype))
        with np.errstate(all="ignore"):
            return _Replaced(array.astype(dtype))
    shape = data.draw(st.sampled_from(["drop", "append", "2d", "transpose"]), label="shape")
    flat = array.reshape(-1)
    if shape == "drop":
        assume(flat.size > 0)
        return _Replaced(flat[:-1])
    if shape == "append":
        return _Replaced(np.concatenate([flat, flat[:1]]) if flat.size else np.zeros(1))
    if shape == "2d":
        return _Replaced(flat.reshape(1, -1))
    assume(array.ndim == 2 and array.shape[0] != array.shape[1])
    return _Replaced(np.ascontiguousarray(array.T))


class _Replaced:
    """A mutation that replaces the whole array (a structural edit)."""

    def __init__(self, array):
        self.array = array


def _well_formed(out, reference, method):
    assert out.shape == reference.shape and np.isfinite(out).all()
    if method == "predict_proba":
        assert ((out >= 0) & (out <= 1)).all()
        np.testing.assert_allclose(out.sum(axis=1), 1.0, rtol=1e-5)


@pytest.mark.parametrize("kind", ["hgb", "kinematic", "lstm"])
def test_a_file_without_a_constructor_parameter_is_refused(kind, models, loader, tmp_path):
    # Found by the property test below: the HistGradientBoosting file without its
    # ``loss`` entry raised AttributeError from get_params instead of a ValueError.
    case = models[kind]
    inner = read_inner(case["path"])
    tree = json.loads(inner["schema.json"])
    top = find(tree, lambda d: "__loader__" in d)[0]
    state = top["content"]["content"]
    name = next(k for k in state if not k.endswith("_") and not k.startswith("_"))
    del state[name]
    path = forge(case["path"], tmp_path / "m.skcam",
                 inner=lambda _: {**inner, "schema.json": json.dumps(tree).encode()})
    reply = loader.ask(path, case["data"], case["method"])
    assert "refused" in reply, reply
    assert str(path) in reply["refused"] and "constructor parameter" in reply["refused"]
    assert repr(name) in reply["refused"] or name in reply["refused"]


@pytest.mark.parametrize("kind", ["hgb", "zscore", "kinematic", "lstm"])
def test_mutated_model_files_give_a_clear_error_or_identical_predictions(
        kind, models, loader, tmp_path_factory):
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    case = models[kind]
    folder = tmp_path_factory.mktemp(f"mutated-{kind}")
    inner = read_inner(case["path"])
    arrays = sorted(n for n in inner if n.endswith(".npy"))
    outcomes = []

    @settings(max_examples=MUTATION_EXAMPLES, deadline=None, derandomize=True,
              database=None, suppress_health_check=list(HealthCheck))
    @given(data=st.data())
    def check(data):
        entries = dict(inner)
        if data.draw(st.booleans(), label="schema, not an array") or not arrays:
            tree = json.loads(entries["schema.json"])
            value_only = _mutate_schema(tree, data)
            entries["schema.json"] = json.dumps(tree).encode()
        else:
            name = data.draw(st.sampled_from(arrays), label="array")
            array = np.load(io.BytesIO(entries[name]), allow_pickle=False).copy()
            result = _mutate_array(array, data)
            value_only = result is True
            buffer = io.BytesIO()
            np.save(buffer, result.array if isinstance(result, _Replaced) else array,
                    allow_pickle=False)
            entries[name] = buffer.getvalue()
        path = forge(case["path"], folder / "m.skcam", inner=lambda _: entries)
        reply = loader.ask(path, case["data"], case["method"])
        outcomes.append(next(iter(reply)))
        assert not {"crashed", "hung", "error"} & set(reply), reply  # a segfault: -11
        if "refused" in reply:
            assert str(path) in reply["refused"]  # the message names the file
        elif "loaded" in reply:
            out = np.load(reply["loaded"], allow_pickle=False)
            if value_only:  # a different but valid model: only a signature can tell
                _well_formed(out, case["expected"], case["method"])
            else:
                np.testing.assert_array_equal(out, case["expected"])

    check()
    print(kind, {o: outcomes.count(o) for o in sorted(set(outcomes))})
    # The draws above may all be benign edits (which ones depends on the run: under xdist
    # all 15 of hgb's have been); a structural edit must reach the checks, so one is
    # made here: the top object's class swapped for a builtin the file does not declare.
    tree = json.loads(inner["schema.json"])
    top = find(tree, lambda d: "__loader__" in d)[0]
    top["__class__"], top["__module__"] = "list", "builtins"
    path = forge(case["path"], folder / "structural.skcam",
                 inner=lambda _: {**inner, "schema.json": json.dumps(tree).encode()})
    reply = loader.ask(path, case["data"], case["method"])
    assert "refused" in reply and str(path) in reply["refused"], reply
