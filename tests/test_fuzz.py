"""Fuzzing of the readers and of model files: a clear ValueError or an identical result,
never another exception, a hang or unbounded memory.

Hypothesis draws a bounded number of examples per test (``max_examples``) with a fixed
seed (``derandomize=True``) so that CI time stays small and failures reproduce.
"""

import io
import struct
import tracemalloc
import warnings
import zipfile

import numpy as np
import pandas as pd
import pytest
from _hostile import forge, read_inner, read_outer, sign, zip_bytes
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sklearn.pipeline import make_pipeline

from skcam.datasets import Recording
from skcam.io import read_folder, read_table, write_table
from skcam.persistence import load_model, save_model
from skcam.preprocessing import Windower, ZScore

FUZZ = settings(max_examples=40, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])
#: Extra memory any single hostile input may cost (the issue's bound for a 1 MB file).
MAX_EXTRA_MIB = 100


def _bounded(fn):
    """Run ``fn`` under tracemalloc; its result, and assert the peak stayed bounded."""
    tracemalloc.start()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # unit / repeat / version warnings are fine
            result = fn()
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert peak < MAX_EXTRA_MIB * 2**20, f"peak {peak / 2**20:.0f} MiB"
    return result


def _valid(recordings):
    for rec in recordings:
        assert isinstance(rec, Recording) and 1 <= rec.fs <= 2000
        assert np.isfinite(rec.position).all() and np.isfinite(rec.gripper).all()


# --- tables ---------------------------------------------------------------------------------


def _table_recording(n=60):
    rng = np.random.default_rng(0)
    return Recording(position=0.05 + np.cumsum(rng.normal(0, 1e-4, (n, 1, 3)), axis=0),
                     gripper=rng.uniform(-1, 0.5, (n, 1)), camera=np.zeros((n, 3)))


@pytest.fixture(scope="module")
def csv_bytes(tmp_path_factory):
    path = write_table(_table_recording(), tmp_path_factory.mktemp("csv") / "t.csv")
    return path.read_bytes()


@FUZZ
@given(data=st.data())
def test_read_table_on_mutated_csv_bytes(tmp_path, csv_bytes, data):
    raw = bytearray(csv_bytes)
    for _ in range(data.draw(st.integers(1, 8))):
        op = data.draw(st.sampled_from(["flip", "cut", "insert"]))
        at = data.draw(st.integers(0, len(raw) - 1))
        if op == "flip":
            raw[at] = data.draw(st.sampled_from(b",\n.-eE0x\"\x00 "))
        elif op == "cut":
            del raw[at:at + data.draw(st.integers(1, 200))]
        else:
            raw[at:at] = data.draw(st.sampled_from([b"nan", b"inf", b"1e39", b"True", b",",
                                                    b"\n", b"-", b"1e-9"]))
        if not raw:
            raw = bytearray(b"\n")
    path = tmp_path / "fuzz.csv"
    path.write_bytes(bytes(raw))
    try:
        _valid(_bounded(lambda: read_table(path)))
    except ValueError:
        pass


@FUZZ
@given(n=st.integers(0, 80), dt=st.sampled_from([0.02, 20.0, 2e-5, 0.0, -0.02, 1e-3, 7.0]),
       jitter=st.floats(0, 0.5), nan_rows=st.lists(st.integers(0, 79), max_size=10),
       drop=st.lists(st.sampled_from(["time", "psm1_x", "psm1_gripper", "camera_x"]),
                     max_size=2),
       kind=st.sampled_from(["float", "bool", "str", "datetime", "big"]),
       unit=st.sampled_from(["s", "ms", "us"]), fs=st.sampled_from([None, 50.0, 0.01, 1e9]))
def test_read_table_on_generated_tables(tmp_path, n, dt, jitter, nan_rows, drop, kind, unit,
                                        fs):
    rng = np.random.default_rng(n)
    time = np.arange(n) * dt * (1 + jitter * rng.random(n))
    frame = pd.DataFrame({"time": time, "psm1_x": rng.normal(size=n), "psm1_y": 0.0,
                          "psm1_z": 0.1, "psm1_gripper": rng.uniform(-1, 0.5, n),
                          "camera_x": 0.0, "camera_y": 0.0, "camera_z": 0.0})
    for r in nan_rows:
        if r < n:
            frame.loc[r, "psm1_x"] = np.nan
    if kind == "bool":
        frame["psm1_gripper"] = frame["psm1_gripper"] > 0
    elif kind == "str":
        frame["psm1_y"] = "a"
    elif kind == "datetime":
        frame["time"] = pd.Timestamp("2024-01-01") + pd.to_timedelta(frame["time"], unit="s")
    elif kind == "big":
        frame["psm1_z"] = 1e300
    frame = frame.drop(columns=drop)
    # CSV, not Parquet: reading Parquet under tracemalloc (see _bounded) crashed the
    # interpreter intermittently (pyarrow's reader threads, a segfault in the next pandas
    # call); the Parquet reader is tested without tracemalloc in tests/test_io_table.py.
    path = tmp_path / "gen.csv"
    frame.to_csv(path, index=False)
    try:
        _valid(_bounded(lambda: read_table(path, time_unit=unit, fs=fs)))
    except ValueError:
        pass


@FUZZ
@given(entries=st.lists(st.sampled_from(["t.csv", "../outside.csv", "/etc/passwd", "sub/../t.csv",
                                         "missing.csv", "t.csv\n", "link.csv", "t.parquet"]),
                        min_size=1, max_size=4),
       fs=st.sampled_from(["", "50", "1e9", "0.01", "nan", "abc", "-5"]))
def test_read_folder_on_generated_manifests(tmp_path_factory, entries, fs):
    root = tmp_path_factory.mktemp("fuzz")
    folder = root / "data"
    folder.mkdir()
    write_table(_table_recording(), folder / "t.csv")
    write_table(_table_recording(), root / "outside.csv")
    (folder / "link.csv").symlink_to(root / "outside.csv")
    lines = ["file,fs"] + [f"{e.strip()},{fs}" for e in entries]
    (folder / "manifest.csv").write_text("\n".join(lines))
    try:
        recordings = _bounded(lambda: read_folder(folder))
    except ValueError:
        return
    _valid(recordings)
    # what loaded came from inside the folder only
    assert all(r.metadata["source"].startswith(str(folder)) for r in recordings)
    assert all("outside" not in str(r.metadata["source"]) for r in recordings)


# --- model files ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    rng = np.random.default_rng(0)
    X = rng.normal(size=(30, 60, 4))
    model = make_pipeline(Windower(duration=0.5), ZScore()).fit(X)
    folder = tmp_path_factory.mktemp("model")
    return (model, X, save_model(model, folder / "m.skcam"),
            save_model(model, folder / "signed.skcam", key="secret-key-16bytes+"))


def _identical_or_value_error(path, model, X, key=None):
    try:
        loaded = _bounded(lambda: load_model(path, key=key))
    except ValueError:
        return False
    np.testing.assert_array_equal(loaded.transform(X), model.transform(X))
    return True


@FUZZ
@given(data=st.data())
def test_byte_flips_and_truncations_of_model_files(tmp_path, model_file, data):
    model, X, path, signed = model_file
    source = data.draw(st.sampled_from([path, signed]))
    raw = bytearray(source.read_bytes())
    if data.draw(st.booleans()):
        for _ in range(data.draw(st.integers(1, 6))):
            raw[data.draw(st.integers(0, len(raw) - 1))] ^= data.draw(st.integers(1, 255))
    else:
        raw = raw[:data.draw(st.integers(0, len(raw) - 1))]
    hostile = tmp_path / "flip.skcam"
    hostile.write_bytes(bytes(raw))
    key = "secret-key-16bytes+" if source == signed else None
    _identical_or_value_error(hostile, model, X, key=key)


@FUZZ
@given(data=st.data())
def test_member_swaps_are_detected(tmp_path, model_file, data):
    model, X, path, signed = model_file
    inner = read_inner(signed)
    names = sorted(inner)
    a, b = data.draw(st.sampled_from(names)), data.draw(st.sampled_from(names))
    swapped = dict(inner)
    swapped[a], swapped[b] = inner[b], inner[a]
    if data.draw(st.booleans()):  # recomputed digests, forged without the key
        hostile = forge(signed, tmp_path / "swap.skcam", inner=lambda _: swapped,
                        key="attacker-key-16bytes+")
    else:  # digests left as they were
        outer = read_outer(signed)
        outer["model.skops"] = zip_bytes(swapped)
        hostile = tmp_path / "swap.skcam"
        hostile.write_bytes(zip_bytes(outer, compression=zipfile.ZIP_STORED))
    changed = a != b and inner[a] != inner[b]
    ok = _identical_or_value_error(hostile, model, X, key="secret-key-16bytes+")
    assert not (ok and changed), "a modified signed file was loaded"


def _declare_sizes(blob, sizes):
    """The zip ``blob`` with the uncompressed sizes of its central directory replaced."""
    raw = bytearray(blob)
    at, k = 0, 0
    while (at := raw.find(b"PK\x01\x02", at)) >= 0 and k < len(sizes):
        if sizes[k] is not None:
            raw[at + 24:at + 28] = struct.pack("<I", sizes[k])
        at, k = at + 4, k + 1
    return bytes(raw)


@FUZZ
@given(data=st.data())
def test_oversized_declarations_are_refused_in_bounded_memory(tmp_path, model_file, data):
    model, X, path, _ = model_file
    size = st.one_of(st.none(), st.integers(0, 2**32 - 1), st.sampled_from([2**31, 2**32 - 1]))
    if data.draw(st.booleans()):  # the outer archive
        blob = _declare_sizes(path.read_bytes(), data.draw(st.lists(size, max_size=3)))
        hostile = tmp_path / "outer.skcam"
        hostile.write_bytes(blob)
    else:  # the skops archive, digests recomputed
        inner = read_outer(path)["model.skops"]
        n = len(zipfile.ZipFile(io.BytesIO(inner)).namelist())
        blob = _declare_sizes(inner, data.draw(st.lists(size, min_size=1, max_size=n)))
        hostile = forge(path, tmp_path / "inner.skcam", inner=blob)
    _identical_or_value_error(hostile, model, X)


def test_fuzz_helpers_really_change_the_file(tmp_path, model_file):
    # guards the fuzz tests above against mutations that silently do nothing
    _, _, path, _ = model_file
    blob = read_outer(path)["model.skops"]
    assert _declare_sizes(blob, [7]) != blob
    assert sign(b"x") != sign(b"y")
