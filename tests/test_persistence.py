"""Fitted models saved and loaded without pickle: identical predictions, versions, tampering,
and hostile files refused with bounded memory before anything is parsed or allocated."""

import io
import json
import pickle
import sys
import tracemalloc

import numpy as np
import pytest
import torch
from _hostile import find, forge, raw_zip, read_inner, read_outer, zeros_bomb, zip_bytes
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.ensemble import HistGradientBoostingClassifier
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline

from skcam import (
    BalancedEnsembleClassifier,
    HorizonLabeller,
    KinematicFilter,
    LSTMClassifier,
    Windower,
    ZScore,
)
from skcam.baselines import TrackingRule, WindowFeatures
from skcam.persistence import FORMAT_VERSION, LIMITS, load_model, model_info, save_model


@pytest.fixture(scope="module")
def windows(small_recordings):
    lab = HorizonLabeller(horizon=0.0, history=2.0, negatives_per_positive=4, random_state=0)
    X, y, _ = lab.fit_resample(small_recordings)
    return X, y


@pytest.fixture(scope="module")
def lstm_pipeline(windows):
    X, y = windows
    lstm = LSTMClassifier(hidden_sizes=(8,), n_batchnorm=1, max_epochs=3, lr_decay=0.9,
                          batch_size=32, n_threads=1)
    return make_pipeline(
        KinematicFilter(), Windower(duration=1.0), ZScore(),
        BalancedEnsembleClassifier(lstm, n_estimators=3, random_state=0),
    ).fit(X, y)


@pytest.fixture(scope="module")
def saved_pipeline(lstm_pipeline, tmp_path_factory):
    return save_model(lstm_pipeline, tmp_path_factory.mktemp("model") / "pipe.skcam")


@pytest.fixture(scope="module")
def small_model(windows, tmp_path_factory):
    """A quick Windower + ZScore pipeline, the target of the hostile edits."""
    X, y = windows
    model = make_pipeline(Windower(duration=1.0), ZScore()).fit(X, y)
    return model, save_model(model, tmp_path_factory.mktemp("small") / "small.skcam")


# --- round trips ---------------------------------------------------------------------------


def test_lstm_pipeline_round_trip_gives_identical_predictions(windows, lstm_pipeline,
                                                              saved_pipeline):
    X, _ = windows
    loaded = load_model(saved_pipeline)
    np.testing.assert_array_equal(loaded.predict_proba(X), lstm_pipeline.predict_proba(X))
    np.testing.assert_array_equal(loaded.predict(X), lstm_pipeline.predict(X))
    ens, orig = loaded[-1], lstm_pipeline[-1]
    for a, b in zip(ens.estimators_, orig.estimators_, strict=True):
        assert a.n_iter_ == b.n_iter_ and a.get_params() == b.get_params()
        assert [h["valid_loss"] for h in a.net_.history] == pytest.approx(
            [h["valid_loss"] for h in b.net_.history])
        for (ka, va), (kb, vb) in zip(a.module_.state_dict().items(),
                                      b.module_.state_dict().items(), strict=True):
            assert ka == kb
            torch.testing.assert_close(va, vb, rtol=0, atol=0)
    for a, b in zip(ens.estimators_samples_, orig.estimators_samples_, strict=True):
        np.testing.assert_array_equal(a, b)
    assert type(ens.minority_class_) is type(orig.minority_class_)
    np.testing.assert_array_equal(loaded[2].scale_, lstm_pipeline[2].scale_)
    assert loaded.get_params(deep=False).keys() == lstm_pipeline.get_params(deep=False).keys()


def test_logistic_regression_ensemble_on_2d_data_round_trips(tmp_path):
    rng = np.random.default_rng(0)
    X = rng.normal(size=(300, 5))
    y = np.where(X[:, 0] + 0.3 * rng.normal(size=300) > 1.0, "move", "still")  # string classes
    model = BalancedEnsembleClassifier(LogisticRegression(C=0.5), n_estimators=5, voting="soft",
                                       random_state=0).fit(X, y)
    loaded = load_model(save_model(model, tmp_path / "lr.skcam"))
    np.testing.assert_array_equal(loaded.predict_proba(X), model.predict_proba(X))
    np.testing.assert_array_equal(loaded.predict(X), model.predict(X))
    assert loaded.classes_.tolist() == ["move", "still"]
    assert loaded.minority_class_ == model.minority_class_ == "move"


def test_window_features_with_hist_gradient_boosting_round_trips(windows, tmp_path):
    # the study's best baseline could not be saved at all before skops
    X, y = windows
    model = make_pipeline(
        WindowFeatures(),
        BalancedEnsembleClassifier(HistGradientBoostingClassifier(max_iter=5, random_state=0),
                                   n_estimators=2, random_state=0),
    ).fit(X, y)
    loaded = load_model(save_model(model, tmp_path / "hgb.skcam"))
    np.testing.assert_array_equal(loaded.predict_proba(X), model.predict_proba(X))
    single = make_pipeline(WindowFeatures(), HistGradientBoostingClassifier(max_iter=3)).fit(X, y)
    np.testing.assert_array_equal(
        load_model(save_model(single, tmp_path / "h1.skcam")).predict_proba(X),
        single.predict_proba(X))


def test_tracking_rule_round_trips(windows, tmp_path):
    X, y = windows
    model = TrackingRule(channel_names="raw").fit(X, y)  # the labeller's raw histories
    loaded = load_model(save_model(model, tmp_path / "rule.skcam"))
    np.testing.assert_array_equal(loaded.predict_proba(X), model.predict_proba(X))


def test_minirocket_pipeline_round_trips(windows, tmp_path):
    pytest.importorskip("aeon")
    from aeon.transformations.collection.convolution_based import MiniRocket
    from sklearn.linear_model import RidgeClassifierCV

    X, y = windows
    X = np.ascontiguousarray(np.transpose(X[:, ::4], (0, 2, 1)))  # aeon: (n, channels, T)
    model = make_pipeline(MiniRocket(n_kernels=84, random_state=0), RidgeClassifierCV())
    model.fit(X, y)
    with pytest.raises(ValueError, match="not on the allowlist"):
        save_model(model, tmp_path / "never.skcam")
    # its numba kernels index the fitted parameters unchecked: only with trusted=
    trusted = [MiniRocket]
    path = save_model(model, tmp_path / "rocket.skcam", trusted=trusted)
    with pytest.raises(ValueError, match="numba kernels index the fitted parameters"):
        load_model(path)
    loaded = load_model(path, trusted=trusted)
    np.testing.assert_array_equal(loaded.decision_function(X), model.decision_function(X))


def test_loading_never_unpickles(saved_pipeline, windows, lstm_pipeline, monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("pickle was called while loading")

    for module, name in ((pickle, "loads"), (pickle, "load"), (pickle, "Unpickler"),
                         (torch, "load")):
        monkeypatch.setattr(module, name, forbidden)
    original = np.load

    def no_pickle_np_load(*args, **kwargs):
        assert kwargs.get("allow_pickle") is False, "np.load without allow_pickle=False"
        return original(*args, **kwargs)

    monkeypatch.setattr(np, "load", no_pickle_np_load)
    loaded = load_model(saved_pipeline)
    X, _ = windows
    np.testing.assert_array_equal(loaded.predict_proba(X[:20]), lstm_pipeline.predict_proba(X[:20]))


def test_the_file_holds_no_pickle(saved_pipeline):
    assert sorted(read_outer(saved_pipeline)) == ["manifest.json", "model.skops",
                                                  "signature.json"]
    inner = read_inner(saved_pipeline)
    assert "schema.json" in inner and all(n.endswith(".npy") for n in inner if
                                          n != "schema.json")
    for name, blob in inner.items():
        if name.endswith(".npy"):
            assert np.load(io.BytesIO(blob), allow_pickle=False).dtype != object
    schema = json.loads(inner["schema.json"])
    stand_ins = find(schema, lambda d: d.get("__class__") == "_FittedState")
    assert len(stand_ins) == 3  # the three LSTM members, weights as plain .npy arrays


def test_version_stamp_and_info(saved_pipeline):
    info = model_info(saved_pipeline)
    assert info["format"] == "skcam-model" and info["format_version"] == FORMAT_VERSION == 2
    assert {"skcam", "scikit-learn", "numpy", "torch", "skorch", "skops"} <= set(
        info["versions"])
    assert info["model"]["class"] == "sklearn.pipeline.Pipeline"
    steps = info["model"]["params"]["steps"]
    assert [s[1]["class"] for s in steps] == [
        "skcam.preprocessing.KinematicFilter", "skcam.preprocessing.Windower",
        "skcam.preprocessing.ZScore", "skcam.ensemble.BalancedEnsembleClassifier"]


def test_loading_leaves_the_torch_random_state_alone(saved_pipeline):
    torch.manual_seed(123)
    expected = torch.rand(3)
    torch.manual_seed(123)
    load_model(saved_pipeline)
    torch.testing.assert_close(torch.rand(3), expected)


# --- versions, digests, signatures, allowlist ----------------------------------------------


def test_other_format_versions_are_refused(small_model, tmp_path):
    _, path = small_model
    bad = forge(path, tmp_path / "v99.skcam", manifest=lambda m: m.update(format_version=99))
    with pytest.raises(ValueError, match=r"format version 99.*reads format version 2"):
        load_model(bad)
    old = forge(path, tmp_path / "v1.skcam", manifest=lambda m: m.update(format_version=1))
    with pytest.raises(ValueError, match="pre-release model format version 1"):
        load_model(old)
    other = forge(path, tmp_path / "other.skcam", manifest=lambda m: m.update(format="other"))
    with pytest.raises(ValueError, match="not a skcam model file"):
        load_model(other)


def test_other_library_versions_warn(small_model, tmp_path):
    _, path = small_model

    def older(m):
        m["versions"]["scikit-learn"] = "1.0.0"

    with pytest.warns(UserWarning, match=r"saved with scikit-learn 1.0.0 \(now"):
        load_model(forge(path, tmp_path / "old.skcam", manifest=older))


def test_tampered_files_are_detected(small_model, tmp_path):
    _, path = small_model
    outer = read_outer(path)
    edited = dict(outer, **{"manifest.json": outer["manifest.json"].replace(b"1.0", b"0.5")})
    (tmp_path / "t1.skcam").write_bytes(zip_bytes(edited))  # digest not recomputed
    with pytest.raises(ValueError, match="manifest does not match its SHA-256"):
        load_model(tmp_path / "t1.skcam")

    blob = bytearray(outer["model.skops"])
    blob[len(blob) // 2] ^= 0xFF
    (tmp_path / "t2.skcam").write_bytes(zip_bytes({**outer, "model.skops": bytes(blob)}))
    with pytest.raises(ValueError, match="model.skops does not match its SHA-256"):
        load_model(tmp_path / "t2.skcam")
    raw = bytearray(path.read_bytes())
    for offset in (len(raw) // 3, len(raw) // 2):  # corruption of the archive itself
        corrupt = raw.copy()
        corrupt[offset] ^= 0xFF
        (tmp_path / "c.skcam").write_bytes(bytes(corrupt))
        with pytest.raises(ValueError, match="corrupted|does not match|not a skcam"):
            load_model(tmp_path / "c.skcam")
    (tmp_path / "junk.skcam").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a skcam model file"):
        load_model(tmp_path / "junk.skcam")


def test_hmac_signature_detects_re_signed_files(small_model, tmp_path, windows):
    X, _ = windows
    model, _ = small_model
    path = save_model(model, tmp_path / "signed.skcam", key="secret-key-16bytes+")
    np.testing.assert_array_equal(load_model(path, key="secret-key-16bytes+").transform(X),
                                  model.transform(X))
    with pytest.raises(ValueError, match="does not match this key"):
        load_model(path, key="other-key-16bytes+")
    with pytest.warns(UserWarning, match="is signed; pass its key"):
        load_model(path)

    def edit(tree):  # a different window duration, every digest recomputed
        for node in find(tree, lambda d: "duration" in d.get("content", {})):
            node["content"]["duration"]["content"] = "0.5"
            node["content"]["n_timesteps_out_"]["content"] = "25"  # consistent with it

    def summary(manifest):  # and the manifest's summary, so that the two agree
        manifest["model"]["params"]["steps"][0][1]["params"]["duration"] = 0.5

    forged = forge(path, tmp_path / "forged.skcam", schema=edit, manifest=summary,
                   key="attacker-key-16bytes+")
    with pytest.raises(ValueError, match="does not match this key"):
        load_model(forged, key="secret-key-16bytes+")
    with pytest.warns(UserWarning, match="is signed"):  # the edit itself works
        assert load_model(forged).steps[0][1].duration == 0.5
    unsigned = save_model(model, tmp_path / "unsigned.skcam")
    with pytest.raises(ValueError, match="not signed"):
        load_model(unsigned, key="secret-key-16bytes+")


def test_hmac_is_verified_before_the_manifest_is_parsed(small_model, tmp_path):
    _, path = small_model
    signed = save_model(small_model[0], tmp_path / "s.skcam", key="secret-key-16bytes+")
    outer = read_outer(signed)
    deep = b"[" * 100_000 + b"]" * 100_000  # parsing it would raise RecursionError
    bad = {**outer, "manifest.json": deep}
    from _hostile import sign
    bad["signature.json"] = sign(deep)  # digest right, HMAC absent/wrong
    (tmp_path / "deep.skcam").write_bytes(zip_bytes(bad))
    with pytest.raises(ValueError, match="not signed, but a key was given"):
        load_model(tmp_path / "deep.skcam", key="secret-key-16bytes+")
    bad["signature.json"] = sign(deep, key="attacker-key-16bytes+")
    (tmp_path / "deep2.skcam").write_bytes(zip_bytes(bad))
    with pytest.raises(ValueError, match="does not match this key"):
        load_model(tmp_path / "deep2.skcam", key="secret-key-16bytes+")
    with pytest.warns(UserWarning, match="is signed"), pytest.raises(
            ValueError, match=r"manifest.json nests 100000 levels deep"):
        load_model(tmp_path / "deep2.skcam")  # reading without the key: the depth limit


def test_classes_off_the_allowlist_are_refused_before_import(small_model, tmp_path):
    _, path = small_model

    def evil(tree):
        for node in find(tree, lambda d: d.get("__class__") == "ZScore"):
            node["__module__"] = "evil_module_skcam_test"

    crafted = forge(path, tmp_path / "evil.skcam", schema=evil)
    with pytest.raises(ValueError, match=r"evil_module_skcam_test.ZScore'\], which are not on "
                                         "the allowlist"):
        load_model(crafted)
    assert "evil_module_skcam_test" not in sys.modules

    def builtin(tree):
        tree["__module__"], tree["__class__"] = "os", "system"

    with pytest.raises(ValueError, match="not on the allowlist"):
        load_model(forge(path, tmp_path / "os.skcam", schema=builtin))


class _Plain(ClassifierMixin, BaseEstimator):
    """A classifier outside the allowlist whose state is plain data."""

    def fit(self, X, y):
        self.classes_ = np.unique(y)
        return self

    def predict(self, X):
        return np.full(len(X), self.classes_[0])


def test_unsupported_models_are_refused_at_save_time(tmp_path):
    X, y = np.zeros((4, 2)), np.array([0, 1, 0, 1])
    with pytest.raises(ValueError, match=r"_Plain'\]: they are not on the allowlist"):
        save_model(_Plain().fit(X, y), tmp_path / "plain.skcam")
    with pytest.raises(ValueError, match="save_model saves estimators"):
        save_model([1, 2], tmp_path / "list.skcam")
    rs = LSTMClassifier(hidden_sizes=(2,), max_epochs=1, early_stopping=False,
                        random_state=np.random.RandomState(0))
    with pytest.raises(ValueError, match="random_state"):
        save_model(rs.fit(np.zeros((8, 3, 1)), np.arange(8) % 2), tmp_path / "rs.skcam")


def test_trusted_extends_the_allowlist(tmp_path):
    X, y = np.zeros((4, 2)), np.array([0, 1, 0, 1])
    name = f"{_Plain.__module__}._Plain"
    path = save_model(_Plain().fit(X, y), tmp_path / "plain.skcam", trusted=[name])
    with pytest.raises(ValueError, match="not on the allowlist"):
        load_model(path)
    np.testing.assert_array_equal(load_model(path, trusted=[name]).predict(X), np.zeros(4))


# --- hostile files: bounded resources, restored state checked at load --------------------


def _outer_with_model(path, blob, method=8, crc=None, size=None):
    """An outer file whose model.skops entry holds raw (pre-compressed) ``blob``."""
    outer = read_outer(path)
    entries = [{"name": n, "data": outer[n], "method": 0, "crc": _crc(outer[n]),
                "size": len(outer[n])} for n in ("manifest.json", "signature.json")]
    entries.append({"name": "model.skops", "data": blob, "method": method,
                    "crc": crc if crc is not None else _crc(blob), "size": size})
    return raw_zip(entries)


def _crc(data):
    import zlib
    return zlib.crc32(data)


@pytest.fixture(scope="module")
def bomb():
    return zeros_bomb(1024)  # 1 GiB of zeros in about 1 MiB


def _peak_mib(fn):
    tracemalloc.start()
    try:
        fn()
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    return peak / 2**20


@pytest.mark.parametrize("declared", ["honest", "lying"])
@pytest.mark.parametrize("key", [None, "secret-key-16bytes+"])
def test_a_1mb_decompression_bomb_is_refused_in_bounded_memory(small_model, tmp_path, bomb,
                                                               declared, key):
    _, path = small_model
    signed = save_model(small_model[0], tmp_path / "s.skcam", key=key)
    stream, crc = bomb
    size = 2**30 if declared == "honest" else 2**20  # lying: claims 1 MiB, inflates to 1 GiB
    hostile = tmp_path / "bomb.skcam"
    hostile.write_bytes(_outer_with_model(signed, stream, crc=crc, size=size))
    assert hostile.stat().st_size < 1.1 * 2**20

    def load():
        with pytest.raises(ValueError, match="compression ratio|inflates beyond|CRC|corrupted"):
            load_model(hostile, key=key)

    assert _peak_mib(load) < 100  # before: 2.4 GB, then MemoryError


def test_a_bomb_inside_the_skops_archive_is_refused_in_bounded_memory(small_model, tmp_path,
                                                                      bomb):
    _, path = small_model
    stream, crc = bomb
    inner = read_inner(path)
    entries = [{"name": n, "data": _deflate(b), "method": 8, "crc": _crc(b), "size": len(b)}
               for n, b in inner.items()]
    entries.append({"name": "payload.npy", "data": stream, "method": 8, "crc": crc,
                    "size": 2**20})  # lies about its size
    hostile = forge(path, tmp_path / "inner.skcam", inner=raw_zip(entries))

    def load():
        with pytest.raises(ValueError, match="inflates beyond|CRC|corrupted"):
            load_model(hostile)

    assert _peak_mib(load) < 100


def _deflate(data):
    import zlib
    comp = zlib.compressobj(6, zlib.DEFLATED, -15)
    return comp.compress(data) + comp.flush()


def test_limits_are_enforced_and_adjustable(small_model, tmp_path):
    model, path = small_model
    with pytest.raises(ValueError, match="has 3 entries, more than the limit 1"):
        load_model(path, limits={"max_members": 1})
    with pytest.raises(ValueError, match="more than the limit 10"):
        load_model(path, limits={"max_json_bytes": 10})
    with pytest.raises(ValueError, match="Unknown limit"):
        load_model(path, limits={"max_everything": 1})
    assert LIMITS["max_ratio"] == 100.0 and LIMITS["max_json_depth"] == 200
    load_model(path, limits={"max_total_bytes": 10**9})


def test_an_npy_header_declaring_a_huge_shape_is_refused_before_allocating(small_model,
                                                                           tmp_path):
    _, path = small_model

    def huge(entries):
        name = next(n for n in entries if n.endswith(".npy"))
        buffer = io.BytesIO()
        np.lib.format.write_array_header_1_0(buffer, {"descr": "<f8", "fortran_order": False,
                                                      "shape": (10**10,)})
        entries[name] = buffer.getvalue() + bytes(64)
        return entries

    hostile = forge(path, tmp_path / "shape.skcam", inner=huge)

    def load():
        with pytest.raises(ValueError, match=r"declares shape \(10000000000,\)"):
            load_model(hostile)

    assert _peak_mib(load) < 100  # before: MemoryError (74.5 GiB)


def test_an_object_dtype_array_is_refused(small_model, tmp_path):
    _, path = small_model

    def objects(entries):
        name = next(n for n in entries if n.endswith(".npy"))
        buffer = io.BytesIO()
        np.lib.format.write_array_header_1_0(buffer, {"descr": "|O", "fortran_order": False,
                                                      "shape": (1,)})
        entries[name] = buffer.getvalue() + pickle.dumps([1])
        return entries

    with pytest.raises(ValueError, match="would need pickle"):
        load_model(forge(path, tmp_path / "obj.skcam", inner=objects))


def test_a_network_larger_than_its_weights_is_refused_before_allocating(saved_pipeline,
                                                                        tmp_path):
    def wide(tree):  # hidden_sizes=(20000,): torch would allocate 6.4 GB for the network
        for node in find(tree, lambda d: "hidden_sizes" in d.get("content", {})):
            node["content"]["hidden_sizes"]["content"][0]["content"] = "20000"

    hostile = forge(saved_pipeline, tmp_path / "wide.skcam", schema=wide)

    def load():
        with pytest.raises(ValueError, match=r"has shape .*the network needs"):
            load_model(hostile)

    assert _peak_mib(load) < 100


def test_deeply_nested_json_is_refused_without_recursion_error(small_model, tmp_path):
    _, path = small_model

    def deep(entries):
        entries["schema.json"] = b"[" * 100_000 + b"]" * 100_000
        return entries

    with pytest.raises(ValueError, match="schema.json nests 100000 levels deep"):
        load_model(forge(path, tmp_path / "deep.skcam", inner=deep))


def test_a_bare_npy_instead_of_the_archive_is_refused_clearly(small_model, tmp_path):
    _, path = small_model
    buffer = io.BytesIO()
    np.save(buffer, np.zeros(10))
    with pytest.raises(ValueError, match=r"model.skops\) is corrupted"):
        load_model(forge(path, tmp_path / "npy.skcam", inner=buffer.getvalue()))


def test_duplicate_entries_are_refused(small_model, tmp_path):
    _, path = small_model

    def twice(members):
        return [*members.items(), ("manifest.json", members["manifest.json"])]

    with pytest.raises(ValueError, match=r"duplicate entries \['manifest.json'\]"):
        load_model(forge(path, tmp_path / "dup.skcam", outer=twice))

    def twice_inner(entries):
        return [*entries.items(), ("schema.json", entries["schema.json"])]

    with pytest.raises(ValueError, match=r"duplicate entries \['schema.json'\]"):
        load_model(forge(path, tmp_path / "dup2.skcam", inner=twice_inner))


def test_state_shadowing_a_method_is_refused_at_load(small_model, tmp_path):
    _, path = small_model

    def shadow(tree):
        node = find(tree, lambda d: d.get("__class__") == "ZScore")[0]
        node["content"]["key_types"]["content"].append(node["content"]["key_types"]["content"][0])
        node["content"]["content"]["transform"] = {"__class__": "str", "__module__": "builtins",
                              "__loader__": "JsonNode", "content": '"x"', "is_json": True,
                              "__id__": 1}

    with pytest.raises(ValueError, match="attribute 'transform', which would shadow a method"):
        load_model(forge(path, tmp_path / "shadow.skcam", schema=shadow))


def _array_entry(schema, cls, attribute):
    """The .npy entry holding ``cls``'s ``attribute`` in a parsed schema."""
    node = find(schema, lambda d: d.get("__class__") == cls)[0]
    return node["content"]["content"][attribute]["file"]


def _with_array(path, dst, cls, attribute, array):
    """``path`` with ``cls.attribute`` replaced by ``array`` (same entry), digests recomputed."""
    def replace(entries):
        name = _array_entry(json.loads(entries["schema.json"]), cls, attribute)
        buffer = io.BytesIO()
        np.save(buffer, array, allow_pickle=False)
        entries[name] = buffer.getvalue()
        return entries

    return forge(path, dst, inner=replace)


@pytest.mark.parametrize("scale", [0.0, np.inf, np.nan])
def test_zero_or_non_finite_scales_are_refused_at_load(windows, tmp_path, scale):
    X, y = windows
    zscore = ZScore().fit(X)
    path = save_model(zscore, tmp_path / "z.skcam")
    bad = np.full_like(zscore.scale_, scale)
    hostile = _with_array(path, tmp_path / "bad.skcam", "ZScore", "scale_", bad)
    with pytest.raises(ValueError, match=r"ZScore.scale_ must be (finite|positive) everywhere"):
        load_model(hostile)  # before: inf at predict
    zscore.scale_ = bad
    with pytest.raises(ValueError, match=r"Cannot save this ZScore: .*ZScore.scale_ must be"):
        save_model(zscore, tmp_path / "never.skcam")  # nor is such a file written
