"""Tables in, Recordings out: canonical layout, column map, units, manifest, data checks."""

import warnings

import numpy as np
import pandas as pd
import pytest
from sklearn.pipeline import make_pipeline

from skcam import (
    BalancedEnsembleClassifier,
    HorizonLabeller,
    KinematicFilter,
    LSTMClassifier,
    Windower,
    ZScore,
    simulate_recordings,
)
from skcam.datasets import Recording
from skcam.io import (
    SampleChecks,
    read_folder,
    read_manifest,
    read_table,
    regularize,
    table_columns,
    write_folder,
    write_table,
)
from skcam.metrics import confusion_table, format_confusion_table, true_positive_rate


def _recording(n=500, n_arms=2, fs=50.0, velocity=False, seed=0, **kwargs):
    rng = np.random.default_rng(seed)
    position = np.cumsum(rng.normal(0, 1e-4, (n, n_arms, 3)), axis=0) + 0.05
    return Recording(
        position=position, gripper=rng.uniform(-1.3, 0.55, (n, n_arms)),
        camera=np.cumsum(rng.normal(0, 1e-4, (n, 3)), axis=0), fs=fs,
        velocity=np.gradient(position, 1 / fs, axis=0) if velocity else None, **kwargs,
    )


def _frame(rec, t=None):
    """The canonical table of ``rec`` as a DataFrame."""
    data = {"time": np.arange(rec.n_samples) / rec.fs if t is None else t}
    for i in range(rec.n_arms):
        for j, c in enumerate("xyz"):
            data[f"psm{i + 1}_{c}"] = rec.position[:, i, j]
        data[f"psm{i + 1}_gripper"] = rec.gripper[:, i]
    for j, c in enumerate("xyz"):
        data[f"camera_{c}"] = rec.camera[:, j]
    return pd.DataFrame(data)


def test_table_columns_is_the_documented_layout():
    cols = table_columns(2, velocity=True)
    assert cols[0] == "time" and cols[-3:] == ["camera_x", "camera_y", "camera_z"]
    assert cols[1:8] == ["psm1_x", "psm1_y", "psm1_z", "psm1_gripper", "psm1_vx", "psm1_vy",
                         "psm1_vz"]
    assert len(cols) == 1 + 2 * 7 + 3
    assert "camera_x" not in table_columns(1, camera=False)


@pytest.mark.parametrize("suffix", ["csv", "parquet"])
@pytest.mark.parametrize("velocity", [False, True])
def test_write_read_round_trip_is_exact(tmp_path, suffix, velocity):
    rec = _recording(velocity=velocity, surgeon="S1")
    path = write_table(rec, tmp_path / f"rec.{suffix}")
    [back] = read_table(path, surgeon="S1")
    np.testing.assert_array_equal(back.position, rec.position)
    np.testing.assert_array_equal(back.gripper, rec.gripper)
    np.testing.assert_array_equal(back.camera, rec.camera)
    if velocity:
        np.testing.assert_array_equal(back.velocity, rec.velocity)
    else:
        assert back.velocity is None
    assert back.fs == 50.0 and back.name == "rec" and back.surgeon == "S1"
    assert back.metadata["labelled"] is True
    assert back.metadata["checks"]["resampled"] is False
    assert list(pd.read_csv(path).columns if suffix == "csv" else pd.read_parquet(path).columns
                ) == table_columns(2, velocity=velocity)


def test_column_map_and_units_convert_to_metres_radians_seconds(tmp_path):
    rec = _recording(n_arms=1)
    frame = pd.DataFrame({
        "stamp_ms": np.arange(rec.n_samples) * 20.0,
        "X": rec.position[:, 0, 0] * 1000, "Y": rec.position[:, 0, 1] * 1000,
        "Z": rec.position[:, 0, 2] * 1000, "jaw_deg": np.degrees(rec.gripper[:, 0]),
        "camera_x": rec.camera[:, 0] * 1000, "camera_y": rec.camera[:, 1] * 1000,
        "camera_z": rec.camera[:, 2] * 1000, "note": "x",
    })
    frame.to_csv(tmp_path / "t.csv", index=False)
    [back] = read_table(tmp_path / "t.csv", length_unit="mm", angle_unit="deg", time_unit="ms",
                        column_map={"time": "stamp_ms", "psm1_x": "X", "psm1_y": "Y",
                                    "psm1_z": "Z", "psm1_gripper": "jaw_deg"})
    np.testing.assert_allclose(back.position, rec.position, rtol=0, atol=1e-15)
    np.testing.assert_allclose(back.gripper, rec.gripper, rtol=0, atol=1e-14)
    np.testing.assert_allclose(back.camera, rec.camera, rtol=0, atol=1e-15)
    assert back.fs == 50.0
    assert back.metadata["ignored_columns"] == ["note"]


def test_column_map_errors_name_the_problem(tmp_path):
    write_table(_recording(n_arms=1), tmp_path / "t.csv")
    with pytest.raises(ValueError, match="did you swap keys and values"):
        read_table(tmp_path / "t.csv", column_map={"stamp": "time"})
    with pytest.raises(ValueError, match=r"columns \['nope'\] that the file does not have"):
        read_table(tmp_path / "t.csv", column_map={"time": "nope"})
    with pytest.raises(ValueError, match="length_unit must be one of"):
        read_table(tmp_path / "t.csv", length_unit="inch")
    pd.DataFrame({"a": [1.0, 2.0]}).to_csv(tmp_path / "bad.csv", index=False)
    with pytest.raises(ValueError, match="no instrument columns"):
        read_table(tmp_path / "bad.csv")
    frame = _frame(_recording(n_arms=1)).drop(columns="psm1_gripper")
    frame.to_csv(tmp_path / "nogrip.csv", index=False)
    with pytest.raises(ValueError, match=r"arm 1 lacks the columns \['psm1_gripper'\]"):
        read_table(tmp_path / "nogrip.csv")


def test_missing_time_column_needs_fs(tmp_path):
    rec = _recording()
    _frame(rec).drop(columns="time").to_csv(tmp_path / "t.csv", index=False)
    with pytest.raises(ValueError, match="no 'time' column"):
        read_table(tmp_path / "t.csv")
    [back] = read_table(tmp_path / "t.csv", fs=50.0)
    np.testing.assert_array_equal(back.position, rec.position)


def test_table_without_camera_is_unlabelled_and_the_labeller_refuses_it(tmp_path):
    rec = _recording()
    _frame(rec).drop(columns=["camera_x", "camera_y", "camera_z"]).to_csv(tmp_path / "nc.csv",
                                                                            index=False)
    [back] = read_table(tmp_path / "nc.csv")
    assert back.metadata["labelled"] is False
    np.testing.assert_array_equal(back.camera, 0.0)
    with pytest.raises(ValueError, match=r"\['nc'\] are unlabelled"):
        HorizonLabeller().fit_resample([back])
    # written back without camera columns, and still unlabelled
    write_table(back, tmp_path / "nc2.csv")
    assert "camera_x" not in pd.read_csv(tmp_path / "nc2.csv").columns
    assert read_table(tmp_path / "nc2.csv")[0].metadata["labelled"] is False


def test_duplicated_timestamps_are_dropped_and_counted_or_an_error(tmp_path):
    rec = _recording()
    frame = _frame(rec)
    frame = pd.concat([frame.iloc[:100], frame.iloc[99:101], frame.iloc[101:]]).reset_index(
        drop=True)  # row 99 repeated
    frame.loc[100, "psm1_x"] = 9.0  # a conflicting value at a repeated timestamp
    frame.to_csv(tmp_path / "d.csv", index=False)
    [back] = read_table(tmp_path / "d.csv")
    assert back.metadata["checks"]["streams"]["table"]["duplicates_dropped"] == 1
    np.testing.assert_array_equal(back.position, rec.position)  # the first row is kept
    with pytest.raises(ValueError, match="repeat an earlier timestamp"):
        read_table(tmp_path / "d.csv", checks={"duplicates": "error"})


def test_timestamps_going_backwards_are_an_error(tmp_path):
    frame = _frame(_recording())
    frame.loc[10, "time"] = 0.0
    frame.to_csv(tmp_path / "b.csv", index=False)
    with pytest.raises(ValueError, match="timestamps go backwards at row 10"):
        read_table(tmp_path / "b.csv")


def test_rows_out_of_time_order_are_reported_as_such_not_as_a_time_unit(tmp_path):
    # shuffled rows make the positive steps long (median ~ the recording's length / 3):
    # the rate check read that as a unit ("the times look like ms") before
    frame = _frame(_recording(n=200)).sample(frac=1.0, random_state=0)
    frame.to_csv(tmp_path / "shuffled.csv", index=False)
    with pytest.raises(ValueError, match="timestamps go backwards at row") as exc:
        read_table(tmp_path / "shuffled.csv")
    assert "look like" not in str(exc.value) and "shuffled.csv" in str(exc.value)


def test_nonuniform_timestamps_are_resampled_onto_a_uniform_grid(tmp_path):
    rng = np.random.default_rng(1)
    n = 400
    t = np.cumsum(rng.uniform(0.01, 0.03, n))  # ~50 Hz with large jitter
    t -= t[0]
    rec = _recording(n=n)
    frame = _frame(rec, t=t)
    # a signal linear in time is interpolated exactly
    frame["psm1_x"] = 0.1 * t
    frame.to_csv(tmp_path / "j.csv", index=False)
    [back] = read_table(tmp_path / "j.csv", fs=50.0)
    assert back.metadata["checks"]["resampled"] is True
    assert back.metadata["checks"]["streams"]["table"]["jitter_periods"] > 0.05
    assert back.n_samples == int(np.floor(t[-1] * 50)) + 1
    np.testing.assert_allclose(back.position[:, 0, 0], 0.1 * np.arange(back.n_samples) / 50,
                               atol=1e-12)
    with pytest.raises(ValueError, match="timestamps are not uniform"):
        read_table(tmp_path / "j.csv", checks=SampleChecks(nonuniform="error"))


def test_resampling_to_another_rate(tmp_path):
    rec = _recording(n=1000, fs=100.0)
    write_table(rec, tmp_path / "r.parquet")
    [back] = read_table(tmp_path / "r.parquet", fs=50.0)
    assert back.fs == 50.0 and back.n_samples == 500
    np.testing.assert_array_equal(back.position, rec.position[::2])  # grid hits every 2nd


def test_short_nan_gaps_are_interpolated_and_counted(tmp_path):
    rec = _recording()
    frame = _frame(rec)
    frame.loc[200:202, "psm2_y"] = np.nan  # 3 samples = 60 ms <= max_gap 0.1 s
    frame.loc[300, "camera_z"] = np.nan
    frame.to_csv(tmp_path / "g.csv", index=False)
    [back] = read_table(tmp_path / "g.csv")
    counts = back.metadata["checks"]["streams"]["table"]
    assert counts["nan_rows"] == 4
    assert counts["gaps_interpolated"] == 2 and counts["samples_interpolated"] == 4
    expected = np.interp(np.arange(200, 203), [199, 203], rec.position[[199, 203], 1, 1])
    np.testing.assert_allclose(back.position[200:203, 1, 1], expected, rtol=1e-12)
    np.testing.assert_array_equal(back.position[:200], rec.position[:200])


def test_long_gaps_split_the_recording_or_are_an_error(tmp_path):
    rec = _recording(n=600)
    frame = _frame(rec)
    frame.loc[250:274, "psm1_x"] = np.nan  # 0.5 s
    frame = frame.drop(index=range(450, 470))  # a 0.4 s hole in the timestamps
    frame.to_csv(tmp_path / "long.csv", index=False)
    backs = read_table(tmp_path / "long.csv", name="trial")
    assert [b.name for b in backs] == ["trial#1", "trial#2", "trial#3"]
    assert [b.n_samples for b in backs] == [250, 175, 130]
    report = backs[1].metadata["checks"]
    assert report["n_segments"] == 3 and report["segment"] == 1
    assert len(report["streams"]["table"]["long_gaps"]) == 2
    assert backs[1].metadata["t_start"] == pytest.approx(275 / 50)
    np.testing.assert_array_equal(backs[1].position, rec.position[275:450])
    with pytest.raises(ValueError, match="2 gaps longer than max_gap=0.1 s"):
        read_table(tmp_path / "long.csv", checks={"long_gaps": "error"})
    # a larger max_gap interpolates them instead
    [one] = read_table(tmp_path / "long.csv", checks={"max_gap": 1.0})
    assert one.n_samples == 600


def test_implausible_units_warn(tmp_path):
    rec = _recording()
    frame = _frame(rec)
    for c in ("psm1_x", "psm1_y", "psm1_z"):
        frame[c] *= 1000  # millimetres, read as metres
    frame["psm2_gripper"] = np.degrees(frame["psm2_gripper"]) * 3
    frame.to_csv(tmp_path / "u.csv", index=False)
    with pytest.warns(UserWarning, match=r"millimetres\?.*degrees\?"):
        read_table(tmp_path / "u.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_table(tmp_path / "u.csv", checks={"units": "ignore"})


def test_repeated_identical_samples_are_counted_warned_and_optionally_dropped(tmp_path):
    rec = _recording(n=700)
    frame = _frame(rec)
    frame.iloc[101:104, 1:] = frame.iloc[100, 1:].to_numpy()  # a 3-sample staircase
    frame.iloc[300:460, 1:] = frame.iloc[299, 1:].to_numpy()  # frozen for 3.2 s
    frame.to_csv(tmp_path / "rep.csv", index=False)
    with pytest.warns(UserWarning, match="identical samples for 3.20 s"):
        [kept] = read_table(tmp_path / "rep.csv")
    counts = kept.metadata["checks"]["streams"]["table"]
    assert counts["repeated_samples"] == 3 + 160
    assert counts["longest_repeat_s"] == pytest.approx(3.2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dropped = read_table(tmp_path / "rep.csv", checks={"repeated": "drop", "max_repeat": None,
                                                           "max_gap": 0.1})
    # the staircase is interpolated; the frozen stretch is a long gap that splits
    assert len(dropped) == 2
    np.testing.assert_allclose(
        dropped[0].position[101:104, 0, 0],
        np.interp([101, 102, 103], [100, 104], frame["psm1_x"].to_numpy()[[100, 104]]))


def test_checks_options_are_validated():
    with pytest.raises(ValueError, match="Unknown SampleChecks options"):
        SampleChecks.coerce({"max_gaps": 1})
    with pytest.raises(ValueError, match="max_gap must be a number"):
        SampleChecks(max_gap=-1)


def test_regularize_intersects_streams_with_different_clocks():
    t1 = np.arange(0, 10, 0.01)
    t2 = np.arange(0.5, 12, 1 / 30)
    [(grid, values, report)] = regularize({"a": (t1, 2 * t1), "b": (t2, t2)}, fs=50.0)
    assert grid[0] == pytest.approx(0.5) and grid[-1] <= t1[-1]
    np.testing.assert_allclose(values["a"][:, 0], 2 * grid, atol=1e-12)
    np.testing.assert_allclose(values["b"][:, 0], grid, atol=1e-12)
    assert report["resampled"] is True
    assert report["streams"]["b"]["source_fs"] == pytest.approx(30.0)


# -- folders and manifests --------------------------------------------------------------------
def test_manifest_gives_surgeon_expertise_task_and_extra_metadata(tmp_path):
    write_table(_recording(seed=0), tmp_path / "a.csv")
    write_table(_recording(seed=1), tmp_path / "b.parquet")
    write_table(_recording(seed=2), tmp_path / "c.csv")
    (tmp_path / "manifest.csv").write_text(
        "file,surgeon,expertise,task,site\n"
        "a.csv,S1,expert,suturing,A\nb.parquet,S2,novice,knot,\n")
    assert read_manifest(tmp_path / "manifest.csv")[1] == {
        "file": "b.parquet", "surgeon": "S2", "expertise": "novice", "task": "knot"}
    with pytest.warns(UserWarning, match=r"not in the manifest.*\['c.csv'\]"):
        recs = read_folder(tmp_path)
    assert [(r.name, r.surgeon, r.expertise, r.task) for r in recs] == [
        ("a", "S1", "expert", "suturing"), ("b", "S2", "novice", "knot")]
    assert recs[0].metadata["site"] == "A" and "site" not in recs[1].metadata
    assert len(read_folder(tmp_path, manifest=None)) == 3


def test_manifest_errors(tmp_path):
    write_table(_recording(), tmp_path / "a.csv")
    with pytest.raises(ValueError, match="Manifest .* not found"):
        read_folder(tmp_path)
    (tmp_path / "manifest.csv").write_text("file,surgeon\na.csv,S1\nmissing.csv,S2\n")
    with pytest.raises(ValueError, match=r"do not exist.*\['missing.csv'\]"):
        read_folder(tmp_path)
    (tmp_path / "manifest.csv").write_text("path,surgeon\na.csv,S1\n")
    with pytest.raises(ValueError, match="'file' column"):
        read_folder(tmp_path)
    (tmp_path / "manifest.csv").write_text("file,name\na.csv,x\na.csv,y\n")
    with pytest.raises(ValueError, match="more than once"):
        read_folder(tmp_path)


def test_write_folder_read_folder_round_trip(tmp_path):
    recs = simulate_recordings(n_experts=1, n_novices=1, duration=30.0, random_state=0)
    write_folder(recs[:2], tmp_path, format="csv")
    write_folder(recs[2:], tmp_path / "pq", format="parquet")
    back = read_folder(tmp_path) + read_folder(tmp_path / "pq")
    assert len(back) == len(recs)
    for a, b in zip(recs, back, strict=True):
        assert (a.name, a.surgeon, a.expertise, a.task, a.fs) == (
            b.name, b.surgeon, b.expertise, b.task, b.fs)
        np.testing.assert_array_equal(a.position, b.position)
        np.testing.assert_array_equal(a.gripper, b.gripper)
        np.testing.assert_array_equal(a.camera, b.camera)


def test_folder_of_tables_goes_through_labeller_pipeline_and_report(tmp_path, small_recordings):
    """Done-criterion: a folder of CSV/Parquet recordings -> labeller -> pipeline -> report."""
    rows = read_manifest(write_folder(small_recordings[::2], tmp_path, format="csv",
                                      manifest="csv_manifest.csv"))
    rows += read_manifest(write_folder(small_recordings[1::2], tmp_path, format="parquet",
                                       manifest="parquet_manifest.csv"))
    pd.DataFrame(rows).to_csv(tmp_path / "manifest.csv", index=False)  # one mixed manifest
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # every table is listed: no warning
        recs = read_folder(tmp_path)
    assert {r.metadata["format"] for r in recs} == {"csv", "parquet"}
    assert len(recs) == len(small_recordings)
    lab = HorizonLabeller(horizon=0.0, history=2.0, negatives_per_positive=4, random_state=0)
    X, y, groups = lab.fit_resample(recs)
    # the loaded recordings give exactly the windows of the originals
    order = {r.name: r for r in small_recordings}
    X0, y0, _ = HorizonLabeller(**lab.get_params()).fit_resample([order[r.name] for r in recs])
    np.testing.assert_array_equal(X, X0)
    np.testing.assert_array_equal(y, y0)
    test = groups == groups[0]
    pipe = make_pipeline(
        KinematicFilter(), Windower(duration=1.0), ZScore(),
        BalancedEnsembleClassifier(LSTMClassifier(hidden_sizes=(8,), max_epochs=3,
                                                  batch_size=32, n_threads=1),
                                   n_estimators=2, random_state=0),
    ).fit(X[~test], y[~test])
    y_pred = pipe.predict(X[test])
    table = confusion_table(y[test], y_pred)
    assert table.sum() == test.sum()
    report = format_confusion_table(table, decimals=0)
    assert "Before Camera Movement" in report
    assert 0.0 <= true_positive_rate(y[test], y_pred) <= 1.0
    assert "uterine_horn_dissection" in lab.summary_table()


# --- hardening: units, rates, types, confinement ---------------------------------------------


def test_time_in_the_wrong_unit_is_refused_naming_the_likely_unit(tmp_path):
    rec = _recording(n=200)
    frame = _frame(rec)
    frame["time"] *= 1000.0  # milliseconds, read with the default time_unit="s"
    frame.to_csv(tmp_path / "ms.csv", index=False)
    with pytest.raises(ValueError, match=r"0.05 Hz.*look like ms \(50 Hz\): pass "
                                         r"time_unit='ms'"):
        read_table(tmp_path / "ms.csv")
    assert read_table(tmp_path / "ms.csv", time_unit="ms")[0].fs == 50.0
    _frame(rec).to_csv(tmp_path / "s.csv", index=False)  # seconds read as milliseconds
    with pytest.raises(ValueError, match=r"50000 Hz.*look like s \(50 Hz\)"):
        read_table(tmp_path / "s.csv", time_unit="ms")


def test_datetime_time_columns_are_accepted(tmp_path):
    rec = _recording(n=200)
    frame = _frame(rec)
    frame["time"] = pd.Timestamp("2024-05-01 10:00", tz="Europe/Berlin") + pd.to_timedelta(
        frame["time"], unit="s")
    frame.to_parquet(tmp_path / "dt.parquet")
    frame.to_csv(tmp_path / "dt.csv", index=False)  # ISO 8601 strings
    for name in ("dt.parquet", "dt.csv"):
        [back] = read_table(tmp_path / name)
        assert back.fs == 50.0 and back.n_samples == 200
        np.testing.assert_allclose(back.position, rec.position)


def test_boolean_and_complex_columns_are_refused(tmp_path):
    frame = _frame(_recording(n=100))
    frame["psm1_gripper"] = frame["psm1_gripper"] > 0
    frame.to_csv(tmp_path / "bool.csv", index=False)  # "True"/"False": read as bool
    with pytest.raises(ValueError, match="'psm1_gripper' holds booleans"):
        read_table(tmp_path / "bool.csv")
    frame = _frame(_recording(n=100))
    frame["psm1_x"] = frame["psm1_x"] + 1j  # written as "(0.05+1j)"
    frame.to_csv(tmp_path / "complex.csv", index=False)
    with pytest.raises(ValueError, match="'psm1_x' is not numeric"):
        read_table(tmp_path / "complex.csv")


def test_one_column_feeding_two_channels_is_refused(tmp_path):
    _frame(_recording(n=100)).rename(columns={"psm1_x": "x"}).to_csv(tmp_path / "t.csv",
                                                                       index=False)
    with pytest.raises(ValueError, match=r"feeds the file's column\(s\) \['x'\] into more "
                                         r"than one channel \(\['psm1_x', 'psm1_y'\]\)"):
        read_table(tmp_path / "t.csv", column_map={"psm1_x": "x", "psm1_y": "x"})


@pytest.mark.parametrize("fs", [1e9, 0.01, 0.0])
def test_implausible_sampling_rates_are_refused(tmp_path, fs):
    rec = _recording(n=100)
    write_folder([rec], tmp_path)
    manifest = (tmp_path / "manifest.csv").read_text().splitlines()
    header, row = manifest[0].split(","), manifest[1].split(",")
    row[header.index("fs")] = repr(fs)
    (tmp_path / "manifest.csv").write_text("\n".join([manifest[0], ",".join(row)]))
    with pytest.raises(ValueError, match="outside the plausible range 1-2000 Hz"):
        read_folder(tmp_path)  # before: 1e9 -> MemoryError, 0.01 -> "no segment ..."
    with pytest.raises(ValueError, match="outside the plausible range"):
        read_table(next(tmp_path.glob("*_*.csv")), fs=fs)


@pytest.mark.parametrize("target", ["../outside/secret.csv", "ABSOLUTE", "../../../../etc/passwd",
                                    "sub/../../outside/secret.csv", "LINK_BY_PATH"])
def test_manifest_paths_must_stay_inside_the_folder(tmp_path, target, monkeypatch):
    folder, outside = tmp_path / "data", tmp_path / "outside"
    folder.mkdir()
    outside.mkdir()
    (folder / "sub").mkdir()
    write_table(_recording(n=100), outside / "secret.csv")
    if target == "ABSOLUTE":
        target = str(outside / "secret.csv")
    if target == "LINK_BY_PATH":  # a link in the folder, named by an absolute path
        (folder / "link.csv").symlink_to(outside / "secret.csv")
        target = str(folder / "link.csv")
    (folder / "manifest.csv").write_text(f"file\n{target}\n")
    opened = []
    monkeypatch.setattr(pd, "read_csv", lambda *a, **k: opened.append(a) or 1 / 0)
    with pytest.raises(ValueError, match="lists files outside"):
        read_folder(folder)
    assert not opened  # refused before anything is opened or parsed


def test_tables_that_are_symbolic_links_in_the_folder_are_read(tmp_path):
    # issue 29: a data set assembled from another disk by links was refused as "outside"
    elsewhere, folder = tmp_path / "disk", tmp_path / "data"
    elsewhere.mkdir()
    (elsewhere / "trials").mkdir()
    folder.mkdir()
    rec = _recording(n=100)
    write_table(rec, elsewhere / "a.csv")
    write_table(rec, elsewhere / "trials" / "b.csv")
    (folder / "a.csv").symlink_to(elsewhere / "a.csv")  # a linked table
    (folder / "more").symlink_to(elsewhere / "trials", target_is_directory=True)  # a folder
    (folder / "manifest.csv").write_text("file,surgeon\na.csv,S1\nmore/b.csv,S2\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # and no "not in the manifest" warning for the link
        back = read_folder(folder)
    direct = read_table(elsewhere / "a.csv")[0]
    assert [r.surgeon for r in back] == ["S1", "S2"]
    for r in back:
        np.testing.assert_array_equal(r.raw_channels(), direct.raw_channels())


def test_regularize_refuses_implausible_rates_of_any_reader():
    # bags and JIGSAWS go through regularize too: nanoseconds read as seconds, say
    t = np.arange(100) * 20e6  # 20 ms steps, in ns
    with pytest.raises(ValueError, match=r"rate of 5e-08 Hz, outside the plausible range 1-2000"):
        regularize({"x": (t, np.zeros(100))}, source="bag")
    with pytest.raises(ValueError, match="outside the plausible range"):
        regularize({"x": (np.arange(100) / 50.0, np.zeros(100))}, fs=1e9)
