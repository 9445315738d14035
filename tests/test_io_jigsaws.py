"""JIGSAWS kinematics in: two PSMs as instrument arms, unlabelled, resampled on request."""

import numpy as np
import pytest

from skcam import HorizonLabeller
from skcam.io import JIGSAWS_FS, read_jigsaws, read_jigsaws_meta
from skcam.labelling import describe_recordings


def _kinematics(n=300, seed=0):
    """A 76-column JIGSAWS-like table with distinct, known values per column group."""
    rng = np.random.default_rng(seed)
    table = rng.normal(size=(n, 76))
    t = np.arange(n) / JIGSAWS_FS
    for arm, start in enumerate((38, 57)):
        for j in range(3):
            pos = 0.05 * np.sin(0.5 * t + arm + j) + 0.01 * j
            table[:, start + j] = pos
            table[:, start + 12 + j] = np.gradient(pos, 1 / JIGSAWS_FS)
        table[:, start + 18] = -0.4 + 0.5 * np.sin(0.3 * t + arm)
    return table


def _trial_folder(root, task="Suturing", trials=(("B001", "N"), ("C002", "E")), n=300):
    """The JIGSAWS layout: {task}/kinematics/AllGestures/*.txt and {task}/meta_file_{task}.txt."""
    folder = root / task / "kinematics" / "AllGestures"
    folder.mkdir(parents=True)
    tables = {}
    for k, (trial, _) in enumerate(trials):
        tables[f"{task}_{trial}"] = _kinematics(n, seed=k)
        np.savetxt(folder / f"{task}_{trial}.txt", tables[f"{task}_{trial}"], fmt="%.10f")
    (root / task / "meta_file_Suturing.txt").write_text("".join(
        f"{task}_{trial}\t\t{skill}\t{10 + k}\t2\t2\t2\t2\t1\t1\n"
        for k, (trial, skill) in enumerate(trials)))
    (root / task / "transcriptions").mkdir()
    (root / task / "transcriptions" / f"{task}_B001.txt").write_text("1 50 G1\n")
    return tables


def test_psm_channels_become_the_two_arms(tmp_path):
    tables = _trial_folder(tmp_path)
    recs = read_jigsaws(tmp_path / "Suturing")  # finds kinematics/AllGestures and the meta file
    assert [r.name for r in recs] == ["Suturing_B001", "Suturing_C002"]
    rec, table = recs[0], tables["Suturing_B001"]
    assert rec.n_arms == 2 and rec.fs == 30.0 and rec.n_samples == 300
    np.testing.assert_allclose(rec.position[:, 0], table[:, 38:41], atol=1e-10)  # cols 39-41
    np.testing.assert_allclose(rec.position[:, 1], table[:, 57:60], atol=1e-10)  # cols 58-60
    np.testing.assert_allclose(rec.velocity[:, 1], table[:, 69:72], atol=1e-10)  # cols 70-72
    np.testing.assert_allclose(rec.gripper, table[:, [56, 75]], atol=1e-10)      # cols 57, 76
    assert (rec.surgeon, rec.task, rec.expertise) == ("B", "Suturing", "novice")
    assert recs[1].expertise == "expert"
    assert rec.metadata["trial"] == "001"
    assert rec.metadata["grs_scores"] == [10.0, 2.0, 2.0, 2.0, 2.0, 1.0, 1.0]


def test_jigsaws_recordings_are_unlabelled_and_the_labeller_says_so(tmp_path):
    _trial_folder(tmp_path)
    recs = read_jigsaws(tmp_path / "Suturing")
    assert all(r.metadata["labelled"] is False for r in recs)
    np.testing.assert_array_equal(recs[0].camera, 0.0)
    with pytest.raises(ValueError, match=r"\['Suturing_B001', 'Suturing_C002'\] are unlabelled"):
        HorizonLabeller().fit_resample(recs)


def test_resampled_to_the_simulator_rate(tmp_path):
    tables = _trial_folder(tmp_path)
    [rec] = read_jigsaws(tmp_path / "Suturing" / "kinematics" / "AllGestures" /
                         "Suturing_B001.txt", fs=50.0)
    assert rec.fs == 50.0 and rec.n_samples == 499  # 299 / 30 s at 50 Hz, plus the first
    assert rec.metadata["checks"]["resampled"] is True
    t = np.arange(rec.n_samples) / 50.0
    expected = np.interp(t, np.arange(300) / 30.0, tables["Suturing_B001"][:, 38])
    np.testing.assert_allclose(rec.position[:, 0, 0], expected, atol=1e-10)


def test_statistics_compare_with_the_simulator(tmp_path):
    _trial_folder(tmp_path, n=900)
    figures = describe_recordings(read_jigsaws(tmp_path / "Suturing"))
    assert 0 < figures["tip_speed_median_mm_s"] < 100
    assert figures["gripper_range_rad"][0] < -0.5


def test_meta_file_options_and_errors(tmp_path):
    _trial_folder(tmp_path)
    file = tmp_path / "Suturing" / "kinematics" / "AllGestures" / "Suturing_B001.txt"
    [rec] = read_jigsaws(file, meta_file=None)
    assert rec.expertise == "unknown" and "grs_scores" not in rec.metadata
    other = tmp_path / "meta.txt"
    other.write_text("Suturing_B001 I 20\n")
    assert read_jigsaws(file, meta_file=other)[0].expertise == "intermediate"
    other.write_text("Suturing_X001 I 20\n")
    with pytest.warns(UserWarning, match="not in the meta file"):
        read_jigsaws(file, meta_file=other)
    other.write_text("Suturing_B001 Q 20\n")
    with pytest.raises(ValueError, match="skill level N, I or E"):
        read_jigsaws_meta(other)


def test_wrong_column_count_and_nan_gaps(tmp_path):
    np.savetxt(tmp_path / "Suturing_B001.txt", np.zeros((10, 75)))
    with pytest.raises(ValueError, match="76 columns per row.*this file has 75"):
        read_jigsaws(tmp_path / "Suturing_B001.txt", meta_file=None)
    table = _kinematics()
    table[100:102, 40] = np.nan
    np.savetxt(tmp_path / "Suturing_B001.txt", table)
    [rec] = read_jigsaws(tmp_path / "Suturing_B001.txt", meta_file=None)
    assert rec.metadata["checks"]["streams"]["kinematics"]["samples_interpolated"] == 2
    assert np.all(np.isfinite(rec.position))


def _public_copy(root, trials=("B001", "C001", "D001")):
    """The layout of the public copy: raw/suturing/*.txt, raw/trial_results/meta_file_*."""
    folder = root / "raw" / "suturing"
    folder.mkdir(parents=True)
    for k, trial in enumerate(trials):
        np.savetxt(folder / f"Suturing_{trial}.txt", _kinematics(60, seed=k), fmt="%.6f")
    (root / "raw" / "trial_results").mkdir()
    (root / "raw" / "trial_results" / "meta_file_Suturing.txt").write_text("".join(
        f"Suturing_{trial}\t\t{'NEI'[k % 3]}\t10\t2\t2\t2\t2\t1\t1\n"
        for k, trial in enumerate(trials)))
    return folder


def test_meta_file_auto_finds_a_trial_results_folder(tmp_path):
    folder = _public_copy(tmp_path)
    recs = read_jigsaws(folder)
    assert [r.expertise for r in recs] == ["novice", "expert", "intermediate"]
    assert recs[0].metadata["grs_scores"][0] == 10.0


def test_a_folder_read_skips_an_unreadable_trial_with_a_warning_naming_it(tmp_path):
    folder = _public_copy(tmp_path)
    (folder / "Suturing_C001.txt").write_bytes(b"")          # a blob missing from the copy
    (folder / "Suturing_E001.txt").write_text("not numbers\n")
    with pytest.warns(UserWarning) as caught:
        recs = read_jigsaws(folder)
    assert [r.name for r in recs] == ["Suturing_B001", "Suturing_D001"]
    skipped = [str(w.message) for w in caught if "Skipped" in str(w.message)]
    assert len(skipped) == 2
    assert "Suturing_C001.txt: empty file" in skipped[0]
    assert "Suturing_E001.txt: not a JIGSAWS kinematics file" in skipped[1]


def test_strict_folder_reads_and_single_files_raise(tmp_path):
    folder = _public_copy(tmp_path)
    (folder / "Suturing_C001.txt").write_bytes(b"")
    with pytest.raises(ValueError, match=r"Suturing_C001\.txt: empty file"):
        read_jigsaws(folder, on_error="raise")
    with pytest.raises(ValueError, match=r"Suturing_C001\.txt: empty file"):
        read_jigsaws(folder / "Suturing_C001.txt")  # asked for by name: never skipped
    (folder / "Suturing_D001.txt").write_text("\n\n")
    with pytest.raises(ValueError, match=r"Suturing_D001\.txt: no rows"):
        read_jigsaws(folder / "Suturing_D001.txt")
    for bad in ("skip", None, True):
        with pytest.raises(ValueError, match="on_error must be one of"):
            read_jigsaws(folder, on_error=bad)


def test_a_folder_with_no_readable_trial_is_an_error(tmp_path):
    (tmp_path / "Suturing_B001.txt").write_bytes(b"")
    (tmp_path / "Suturing_C001.txt").write_bytes(b"")
    with pytest.warns(UserWarning, match="Skipped"), \
            pytest.raises(ValueError, match=r"No JIGSAWS trial could be read.*every file"):
        read_jigsaws(tmp_path, meta_file=None)


def test_a_bad_meta_file_is_not_taken_for_a_bad_trial(tmp_path):
    folder = _public_copy(tmp_path)
    (tmp_path / "raw" / "trial_results" / "meta_file_Suturing.txt").write_text("x Q 1\n")
    with pytest.raises(ValueError, match="skill level N, I or E"):
        read_jigsaws(folder)
