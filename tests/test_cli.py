import io

import numpy as np
import pytest

from skcam import __version__, simulate_recordings
from skcam.cli import build_parser, main
from skcam.cli.demo import demo
from skcam.io import read_folder, write_folder
from skcam.study import EXPERIMENTS


def test_quick_demo_reports_consistent_paper_metrics(capfd):
    out = io.StringIO()
    res = demo(seed=0, quick=True, out=out)
    table = res["confusion"]
    (tn, fp), (fn, tp) = table
    # The balanced test set: as many positives as negatives.
    assert tn + fp == fn + tp > 0
    assert np.isclose(res["accuracy"], (tn + tp) / table.sum())
    assert np.isclose(res["tpr"], tp / (tp + fn)) and np.isclose(res["tnr"], tn / (tn + fp))
    text = out.getvalue()
    assert "Held-out surgeons" in text and "Predicted class" in text
    # one table: both models, the references and the ceiling, on the same windows
    lines = {line.split("  ")[0]: line for line in text.splitlines()}
    assert f"{res['accuracy']:.3f}" in lines["lstm-ensemble"]
    for label in ("best (dwell-hgb)", "reactive tracking rule", "stratified guess",
                  "Bayes ceiling (oracle)"):
        assert label in lines
    assert len({np.asarray(r["confusion"]).sum() for r in res["rows"].values()
                if r["confusion"] is not None}) == 1
    # The Bayes ceiling is printed beside the models and is a balanced accuracy in [0, 1].
    assert 0.0 <= res["ceiling"] <= 1.0
    assert f"{res['ceiling']:.3f}" in lines["Bayes ceiling (oracle)"]
    captured = capfd.readouterr()
    assert "[Parallel(" not in captured.out + captured.err + text


def test_main_dispatches_demo(capsys, monkeypatch):
    calls = {}
    monkeypatch.setattr("skcam.cli.demo.demo", lambda **kw: calls.update(kw) or {})
    assert main(["demo", "--seed", "3", "--members", "5", "--quick"]) == 0
    assert calls == {"seed": 3, "model": None, "n_estimators": 5, "duration": None,
                     "quick": True, "event_level": False, "simulator_version": 3}
    assert main(["demo", "--model", "best", "--duration", "0.5"]) == 0
    assert calls["model"] == "best" and calls["duration"] == 0.5 and calls["n_estimators"] is None
    assert main(["demo", "--simulator-version", "2"]) == 0
    assert calls["simulator_version"] == 2


def test_demo_on_simulator_v3_shows_both_ceilings_and_reads_shares_on_the_population():
    out = io.StringIO()
    res = demo(seed=1, model="geometry-logreg", quick=True, out=out)  # v3: the default
    text = out.getvalue()
    assert "simulator version 3" in text
    assert res["population_ceiling"] is not None and res["ceiling"] is not None
    assert "Bayes ceiling (population)" in res["rows"]
    assert "the population ceiling allows" in text
    # v2's demo has the oracle only (the data carry no population ground truth)
    v2 = io.StringIO()
    assert demo(seed=1, model="geometry-logreg", quick=True, simulator_version=2, out=v2)[
        "population_ceiling"] is None
    assert "population ceiling allows" not in v2.getvalue()


def test_demo_fits_any_factory_model_and_shows_the_ceiling(tmp_path):
    out = io.StringIO()
    res = demo(seed=1, model="geometry-logreg", quick=True, out=out)
    from skcam.cli._common import write_results

    write_results(tmp_path / "demo.json", ["demo"], res["comparison"])
    import csv

    with open(tmp_path / "demo.csv") as handle:
        table = list(csv.DictReader(handle))
    assert [r["model"] for r in table][0] == "geometry-logreg"
    assert float(table[0]["accuracy"]) == pytest.approx(res["accuracy"], abs=5e-4)
    assert set(res["rows"]) == {"geometry-logreg", "reactive tracking rule", "stratified guess",
                                "Bayes ceiling (oracle)", "Bayes ceiling (population)"}
    assert "Bayes ceiling" in out.getvalue() and "lstm-ensemble" not in out.getvalue()
    # the demo names the CPU its figures come from
    import torch

    assert f"torch CPU capability {torch.backends.cpu.get_cpu_capability()}" in out.getvalue()
    assert 0.0 <= res["accuracy"] <= 1.0


def test_version_flag_prints_the_package_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"skcam {__version__}"


def test_study_help_explains_presets_seeds_and_every_experiment():
    text = build_parser()._subparsers._group_actions[0].choices["study"].format_help()
    assert "presets:" in text and "seeds:" in text
    for name in EXPERIMENTS:
        assert f"  {name}" in text


@pytest.mark.parametrize("argv, message", [
    (["study", "--experiments", "nonsense"], "Unknown experiments ['nonsense']"),
    (["study", "--n-jobs", "0"], "--n-jobs must be"),
    (["study", "--column-map", "{not json"], "--column-map is not valid JSON"),
    (["study", "--column-map", '{"a": "b"}'], "--column-map needs --data"),
    (["study", "--data", "/nonexistent/folder"], "is not a folder"),
    (["demo", "--members", "0"], "--members must be at least 1"),
    (["demo", "--model", "nonsense"], "--model must be one of"),
])
def test_user_errors_are_one_line_before_any_work(argv, message, capsys, monkeypatch):
    def fail(*a, **k):  # pragma: no cover - reaching it is the failure
        raise AssertionError("work started before the arguments were checked")

    monkeypatch.setattr("skcam.study.run_study", fail)
    monkeypatch.setattr("skcam.cli.demo.demo", fail)
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_debug_flag_shows_the_traceback_instead():
    with pytest.raises(ValueError, match="Unknown experiments"):
        main(["study", "--experiments", "nonsense", "--debug"])


def test_study_runs_on_a_folder_written_by_write_folder(tmp_path, capsys, monkeypatch):
    from skcam.study import PRESETS

    # A tiny "quick" preset: the test checks the data path, not the study's cost.
    monkeypatch.setitem(PRESETS, "quick", PRESETS["quick"].replace(
        seeds=(0,), n_estimators=2, architectures={"lstm4": {"hidden_sizes": (4,)}},
        lstm={"max_epochs": 1, "early_stopping": False}, n_splits=2,
        negatives_per_positive=2))
    recs = simulate_recordings(n_experts=1, n_novices=1, duration=120.0, random_state=0)
    write_folder(recs, tmp_path / "data")
    out = tmp_path / "report"
    assert main(["study", "--data", str(tmp_path / "data"), "--out", str(out),
                 "--experiments", "baselines", "--quiet"]) == 0
    assert "Report:" in capsys.readouterr().out
    import pandas as pd

    runs = pd.read_csv(out / "runs.csv")
    assert set(runs.experiment) == {"baselines"}
    # The folder's recordings, not the built-in data set (hundreds of positives).
    assert runs.n_test_pos.max() < 100
    assert "## 1. Baselines" in (out / "report.md").read_text()


def test_paper_dry_run_prints_the_cells_without_training(capsys, monkeypatch):
    monkeypatch.setattr("skcam.study.run_study", lambda *a, **k: pytest.fail("trained"))
    assert main(["study", "--preset", "paper", "--dry-run", "--experiments", "horizon",
                 "--no-calibration"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("device: cpu (not measured")
    assert text.count("horizon ") >= 40 and "LSTMClassifier.paper()" in text
    assert "core-hours" in text


def test_study_runs_the_simulator_version_asked(monkeypatch, tmp_path):
    seen = []
    monkeypatch.setattr("skcam.study.run_study",
                        lambda recordings, config, **k: seen.append(config.simulator))
    for extra, version in (([], 3), (["--simulator-version", "2"], 2)):
        assert main(["study", "--preset", "quick", "--out", str(tmp_path), "--quiet",
                     *extra]) == 0
        assert seen[-1]["version"] == version
        assert seen[-1]["duration"] == 120.0  # the preset's own settings kept
    with pytest.raises(SystemExit):
        build_parser().parse_args(["study", "--simulator-version", "1"])


# -- your recordings: fit | predict | stream | info ------------------------------------------
FIT = ["--model", "geometry-logreg", "--hop", "10", "--negatives", "5", "--quiet"]


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    from skcam.io import write_rosbag

    root = tmp_path_factory.mktemp("own")
    recs = simulate_recordings(n_experts=2, n_novices=1, duration=120.0, random_state=0)
    write_folder(recs, root / "data")
    write_rosbag(recs[0], root / "trial.bag", ros_version=1)
    return root


@pytest.fixture(scope="module")
def fitted(folder):
    """``skcam fit`` on the folder: the signed model, its results file and its output."""
    import contextlib

    model, results = folder / "camera.skcam", folder / "results.json"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["fit", "--data", str(folder / "data"), *FIT, "--out", str(model),
                     "--key", "k1-0123456789abcdef", "--results", str(results)]) == 0
    return model, results, out.getvalue()


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_fit_prints_the_table_beside_the_three_references_and_saves(fitted):
    import json

    model, results, text = fitted
    for needle in ("geometry-logreg", "reactive tracking rule", "stratified guess",
                   "random alarms, rate-matched", "accuracy", "TPR", "TNR", "@0.5/min",
                   "@2/min", "Predicted class", "asked 1 false alarms/min, got",
                   "signed (HMAC-SHA256)"):
        assert needle in text
    data = json.loads(results.read_text())
    assert data["command"].startswith("skcam fit --data") and data["versions"]["skcam"]
    assert {"machine", "date", "rows", "folds"} <= set(data)
    assert data["folds"] == [["E1"], ["E2"], ["N1"]]
    row = data["rows"][0]
    assert f"{row['accuracy']:.3f}" in text and model.is_file()


def test_info_reads_the_card_and_the_signature(fitted, capsys):
    model = fitted[0]
    assert main(["info", str(model), "--key", "k1-0123456789abcdef"]) == 0
    text = capsys.readouterr().out
    assert "signed, verified with the key" in text and "reactive tracking rule" in text
    assert "Model 'geometry-logreg'" in text and "6 recordings" in text
    assert main(["info", str(model)]) == 0
    assert "signed; not verified" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exc:
        main(["info", str(model), "--key", "wrong-0123456789abcdef"])
    assert exc.value.code == 2
    assert "does not match this key" in capsys.readouterr().err


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_predict_and_stream_agree(fitted, folder, capsys, monkeypatch):
    import pandas as pd

    model = fitted[0]
    out = folder / "pred"
    monkeypatch.setenv("SKCAM_MODEL_KEY", "k1-0123456789abcdef")  # the key from the environment
    assert main(["predict", str(model), "--data", str(folder / "data"), "--out", str(out),
                 "--quiet"]) == 0
    summary = pd.read_csv(out / "summary.csv")
    assert list(summary.recording)[-1] == "all" and len(summary) == 7
    assert summary.movements.iloc[-1] == summary.movements.iloc[:-1].sum() > 0
    # the recording with the most alarms, so that the comparison has alarms to compare
    busiest = summary.iloc[:-1].sort_values("alarms").recording.iloc[-1].replace("/", "_")
    table = pd.read_csv(out / f"{busiest}.csv")
    assert list(table.columns) == ["time", "probability", "calibrated_probability", "alarm",
                                   "camera_moving"]
    assert (out / f"{busiest}.png").stat().st_size > 10_000
    capsys.readouterr()
    assert main(["stream", str(model), str(folder / "data" / f"{busiest}.csv"),
                 "--speed", "0"]) == 0
    text = capsys.readouterr().out
    streamed = [line.split() for line in text.splitlines() if line.startswith("ALARM")]
    offline = table[table.alarm]
    assert len(streamed) == len(offline) > 0
    # times (ms) and probabilities printed to 3 decimals: equal within half a unit
    np.testing.assert_allclose([float(s[1].split("=")[1]) for s in streamed], offline.time,
                               rtol=0, atol=5e-4)
    np.testing.assert_allclose([float(s[3].split("=")[1]) for s in streamed],
                               offline.calibrated_probability, rtol=0, atol=5e-4 + 1e-6)
    assert "Latency per tick: p50" in text and "Glitches: held 0" in text


def test_a_key_refuses_an_unsigned_model(folder, fitted, capsys):
    from skcam.workflow import load_camera_model, save_camera_model

    unsigned = save_camera_model(load_camera_model(fitted[0], key="k1-0123456789abcdef"),
                                 folder / "unsigned.skcam")
    for argv in (["info", str(unsigned), "--key", "k1-0123456789abcdef"],
                 ["predict", str(unsigned), "--data", str(folder / "data"), "--out",
                  str(folder / "p2"), "--key", "k1-0123456789abcdef"]):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert "is not signed, but a key was given" in err and err.count("\n") == 1
    assert not (folder / "p2").exists()


def test_a_short_key_is_refused_before_any_work(folder, fitted, capsys, monkeypatch):
    monkeypatch.setattr("skcam.workflow.fit_camera_model", lambda *a, **k: pytest.fail("fit"))
    for argv in (["info", str(fitted[0]), "--key", "short"],
                 ["fit", "--data", str(folder / "data"), "--out", str(folder / "k.skcam"),
                  "--key", "short"]):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        err = capsys.readouterr().err
        assert exc.value.code == 2 and "must be at least 16 bytes" in err, err
        assert err.count("\n") == 1


def test_fit_and_stream_on_ros_bags(tmp_path, capsys):
    from skcam.io import write_rosbag

    recs = simulate_recordings(n_experts=2, n_novices=0, duration=120.0, random_state=1,
                               tasks=("uterine_horn_dissection",))
    bags = [str(write_rosbag(recs[0], tmp_path / "trial_a", ros_version=2)),
            str(write_rosbag(recs[1], tmp_path / "trial_b.bag", ros_version=1))]
    model = tmp_path / "bag.skcam"
    with pytest.raises(SystemExit) as exc:  # a bag carries no surgeon
        main(["fit", "--data", *bags, *FIT, "--out", str(model)])
    assert exc.value.code == 2 and "--groups recording" in capsys.readouterr().err
    assert main(["fit", "--data", *bags, *FIT, "--out", str(model), "--groups",
                 "recording"]) == 0
    text = capsys.readouterr().out
    assert "Held out by recording, 2 folds" in text and "reactive tracking rule" in text
    assert main(["stream", str(model), bags[0], "--speed", "0"]) == 0
    assert "Streaming trial_a" in capsys.readouterr().out


class _Reached(Exception):
    pass


def test_missing_surgeon_column_is_named_unless_grouping_by_recording(folder, tmp_path,
                                                                      capsys, monkeypatch):
    import shutil

    data = tmp_path / "nosurgeon"
    shutil.copytree(folder / "data", data)
    manifest = data / "manifest.csv"
    lines = [line.split(",") for line in manifest.read_text().splitlines()]
    col = lines[0].index("surgeon")
    manifest.write_text("\n".join(",".join(v for i, v in enumerate(line) if i != col)
                                  for line in lines) + "\n")

    def reached(*a, **k):
        raise _Reached

    monkeypatch.setattr("skcam.workflow.fit_camera_model", reached)
    with pytest.raises(SystemExit) as exc:
        main(["fit", "--data", str(data), *FIT, "--out", str(tmp_path / "m.skcam")])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "has no 'surgeon' column" in err and err.count("\n") == 1
    with pytest.raises(_Reached):
        main(["fit", "--data", str(data), *FIT, "--out", str(tmp_path / "m.skcam"),
              "--groups", "recording"])


@pytest.mark.parametrize("argv, message", [
    (["fit", "--data", "{data}", "--model", "nonsense", "--out", "{tmp}/m"], "--model must be"),
    (["fit", "--data", "{data}", "--folds", "1", "--out", "{tmp}/m"], "--folds must be"),
    (["fit", "--data", "{data}", "--alarm-rate", "0", "--out", "{tmp}/m"], "--alarm-rate must"),
    (["fit", "--data", "{data}", "--out", "{tmp}/no/m"], "does not exist"),
    (["fit", "--data", "{tmp}/nothing", "--out", "{tmp}/m"], "does not exist"),
    (["fit", "--data", "{data}", "--duration", "3", "--out", "{tmp}/m"], "longer than --history"),
    (["fit", "--data", "{data}", "--hop", "0", "--out", "{tmp}/m"], "--hop must be"),
    (["fit", "--data", "{data}", "--history", "1", "--out", "{tmp}/m"], "2-s windows, longer"),
    (["fit", "--data", "{data}", "--n-jobs", "0", "--out", "{tmp}/m"], "--n-jobs must be"),
    (["fit", "--data", "{data}", "--column-map", "{{x", "--out", "{tmp}/m"], "not valid JSON"),
    (["predict", "{tmp}/none.skcam", "--data", "{data}", "--out", "{tmp}/p"], "No model file"),
    (["predict", "{tmp}/none.skcam", "--data", "{data}", "--out", "{data}/manifest.csv"],
     "is not a folder"),
    (["stream", "{tmp}/none.skcam", "{data}", "--speed", "0"], "is a folder"),
    (["stream", "{tmp}/none.skcam", "{data}/manifest.csv", "--speed", "-1"], "--speed must"),
    (["info", "{tmp}/none.skcam"], "No model file"),
    (["study", "--dask", "tcp://127.0.0.1:1", "--experiments", "nonsense"],
     "Unknown experiments"),
    # options that cannot act on the sources given are refused, named (issue 29)
    (["stream", "{tmp}/none.skcam", "{table}", "--arms", "PSM1"],
     "--arms names the instrument arms of a ROS bag; SOURCE"),
    (["predict", "{tmp}/none.skcam", "--data", "{table}", "--out", "{tmp}/p", "--arms", "PSM1"],
     "--arms names the instrument arms of a ROS bag; --data has no bag"),
    (["fit", "--data", "{data}", "--arms", "PSM1", "PSM2", "--out", "{tmp}/m"],
     "--arms names the instrument arms"),
    (["stream", "{tmp}/none.skcam", "{bag}", "--column-map", '{{"a": "b"}}'],
     "--column-map: how a table is read; SOURCE"),
    (["stream", "{tmp}/none.skcam", "{bag}", "--length-unit", "mm"], "--length-unit: how a"),
    (["predict", "{tmp}/none.skcam", "--data", "{bag}", "--out", "{tmp}/p", "--angle-unit",
      "deg", "--time-unit", "ms"], "--angle-unit, --time-unit: how a table is read"),
    (["fit", "--data", "{bag}", "--groups", "recording", "--manifest", "m.csv", "--out",
      "{tmp}/m"], "--manifest names the manifest of a folder of tables; --data has no"),
    (["study", "--length-unit", "mm"], "--length-unit needs --data FOLDER"),
    (["study", "--manifest", "m.csv", "--fs", "100"], "--manifest, --fs need --data FOLDER"),
    (["study", "--angle-unit", "deg", "--time-unit", "ms"], "--angle-unit, --time-unit need"),
    (["study", "--no-calibration"], "--no-calibration: how --dry-run costs the cells"),
    (["study", "--calibration-seconds", "2"], "--calibration-seconds: how --dry-run costs"),
    (["study", "--dry-run", "--no-calibration", "--calibration-seconds", "2"], "pass one"),
    (["study", "--dry-run", "--dask", "tcp://127.0.0.1:1"], "--dask: how the cells run"),
    (["study", "--dry-run", "--no-resume"], "--no-resume: how the cells run"),
])
def test_fit_predict_stream_info_errors_are_one_line_before_any_work(
        argv, message, folder, tmp_path, capsys, monkeypatch):
    def fail(*a, **k):  # pragma: no cover - reaching it is the failure
        raise AssertionError("work started before the arguments were checked")

    for target in ("skcam.workflow.fit_camera_model", "skcam.workflow.load_camera_model",
                   "skcam.io.read_folder", "skcam.io.read_table", "skcam.io.read_rosbag",
                   "skcam.study.run_study", "skcam.study.calibrate", "skcam.study.dry_run"):
        monkeypatch.setattr(target, fail)
    argv = [a.format(data=folder / "data", tmp=tmp_path, bag=folder / "trial.bag",
                     table=folder / "data" / "E1_simulated_cuff_closure.csv") for a in argv]
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_fit_on_a_dask_cluster_gives_the_local_table(fitted, folder, tmp_path):
    import contextlib
    import json

    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        results = tmp_path / "dask.json"
        with contextlib.redirect_stdout(io.StringIO()):
            assert main(["fit", "--data", str(folder / "data"), *FIT, "--out",
                         str(tmp_path / "m.skcam"), "--key", "k1-0123456789abcdef",
                         "--results", str(results),
                         "--dask", cluster.scheduler_address]) == 0
    local = json.loads(fitted[1].read_text())
    remote = json.loads(results.read_text())
    assert "--dask" in remote["command"]
    # the seeds, not the workers, decide every figure (fit times aside)
    for a, b in zip(local["rows"], remote["rows"], strict=True):
        a.pop("fit_seconds"), b.pop("fit_seconds")
        assert a == b


def test_dask_address_that_answers_nothing_is_one_line(folder, tmp_path, capsys):
    pytest.importorskip("distributed")
    with pytest.raises(SystemExit) as exc:
        main(["fit", "--data", str(folder / "data"), *FIT, "--out", str(tmp_path / "m"),
              "--dask", "tcp://127.0.0.1:9"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "cannot reach the scheduler" in err and err.count("\n") == 1


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_fit_at_coupling_0_scores_within_chance_of_its_references(tmp_path):
    # The negative control: camera timing independent of the kinematics, so every row
    # scores what its reference expects: a balanced accuracy of 0.5 (the stratified
    # guess's expectation on balanced windows) within z binomial standard errors for
    # the model, the tracking rule and the guess itself, and at each rate the recall of
    # random alarms at each recording's own movement rate (an expectation, p) within z
    # binomial standard errors at p on the n held-out movements, sqrt(p (1 - p) / n).
    # (Two realised rows are not compared with each other: scored on the same windows
    # their errors are correlated, so an independent-error standard error of their
    # difference would be wrong.)
    import contextlib
    import json

    recs = simulate_recordings(n_experts=2, n_novices=2, duration=240.0, coupling=0.0,
                               random_state=3)
    write_folder(recs, tmp_path / "data")
    results = tmp_path / "r.json"
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["fit", "--data", str(tmp_path / "data"), *FIT, "--out",
                     str(tmp_path / "m.skcam"), "--results", str(results)]) == 0
    data = json.loads(results.read_text())
    rows = {r["model"]: r for r in data["rows"]}
    model = rows["geometry-logreg"]
    # Six comparisons with the null (three accuracies, three recalls): each within
    # z = 3.14 standard errors, Bonferroni for a 1 % chance that any of the six fails
    # by chance (norm.isf(0.01 / 12)); at 2 SE each, one in four null runs would fail
    # (seed 3 put the tracking rule at 2.4 SE once the labeller widened movements).
    z = 3.14
    for name in ("geometry-logreg", "reactive tracking rule", "stratified guess"):
        assert abs(rows[name]["accuracy"] - 0.5) < z * rows[name]["accuracy_se"], name
    random = rows["random alarms, rate-matched"]
    for rate, recall in model["recall"].items():
        p = random["recall"][rate]  # the null: its standard error at that recall
        assert abs(recall - p) < z * (p * (1 - p) / data["n_onsets"]) ** 0.5, rate


def test_study_dask_address_runs_the_cells_on_that_cluster(tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    from joblib.parallel import get_active_backend

    seen = {}

    def run_study(*args, **kwargs):  # the runner's cells go through joblib
        backend, _ = get_active_backend()
        seen.update(backend=type(backend).__name__, n_jobs=kwargs["n_jobs"],
                    scheduler=distributed.get_client().scheduler.address)

    monkeypatch.setattr("skcam.study.run_study", run_study)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        assert main(["study", "--out", str(tmp_path / "r"), "--quiet", "--dask",
                     cluster.scheduler_address]) == 0
        assert seen == {"backend": "DaskDistributedBackend", "n_jobs": -1,
                        "scheduler": cluster.scheduler_address}


def test_stream_has_no_manifest_option(folder, capsys):
    # SOURCE is one table or one bag (a folder is refused): a manifest could not act
    with pytest.raises(SystemExit) as exc:
        main(["stream", "m.skcam", str(folder / "trial.bag"), "--manifest", "m.csv"])
    assert exc.value.code == 2
    assert "unrecognized arguments: --manifest m.csv" in capsys.readouterr().err


def test_reading_options_given_reach_the_reader(folder, tmp_path, monkeypatch):
    # the options a check refuses where they cannot act still act where they can: their
    # parser defaults are None (so a check sees them given), the reader gets the values
    seen = []

    def read_folder(path, **kwargs):
        seen.append(kwargs)
        raise _Reached

    monkeypatch.setattr("skcam.io.read_folder", read_folder)
    base = ["--data", str(folder / "data"), *FIT, "--out", str(tmp_path / "m.skcam")]
    for extra in ([], ["--manifest", "manifest.csv", "--length-unit", "mm", "--angle-unit",
                       "deg", "--time-unit", "ms"]):
        with pytest.raises(_Reached):
            main(["fit", *base, *extra])
    units = ("manifest", "length_unit", "angle_unit", "time_unit")
    assert [tuple(k[u] for u in units) for k in seen] == [
        ("manifest.csv", "m", "rad", "s"), ("manifest.csv", "mm", "deg", "ms")]
    seen.clear()
    with pytest.raises(_Reached):  # study --data: the same options, the same reader
        main(["study", "--data", str(folder / "data"), "--length-unit", "cm", "--quiet",
              "--out", str(tmp_path / "r")])
    assert [tuple(k[u] for u in units) for k in seen] == [("manifest.csv", "cm", "rad", "s")]


def test_study_calibration_seconds_act_with_dry_run(monkeypatch, capsys):
    from skcam.study import Throughput

    budgets = []

    def calibrate(config, budget):
        budgets.append(budget)
        return Throughput.nominal(config)

    monkeypatch.setattr("skcam.study.calibrate", calibrate)
    for extra, budget in (([], 5.0), (["--calibration-seconds", "2"], 2.0)):
        assert main(["study", "--dry-run", "--experiments", "baselines", *extra]) == 0
        assert budgets[-1] == budget
    assert f"for about {budget:g} s" in capsys.readouterr().out


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_a_signed_model_loaded_without_its_key_is_noted_once(fitted, folder, capsys,
                                                              monkeypatch):
    monkeypatch.delenv("SKCAM_MODEL_KEY", raising=False)
    table = str(folder / "data" / "E1_simulated_cuff_closure.csv")
    assert main(["stream", str(fitted[0]), table, "--speed", "0"]) == 0
    err = capsys.readouterr().err
    assert err.count("is signed, but no key was given: its signature is not verified") == 1
    assert "load_model" not in err  # the loader's words (its Python API) are not repeated
    assert main(["stream", str(fitted[0]), table, "--speed", "0", "--key",
                 "k1-0123456789abcdef"]) == 0
    assert "signed" not in capsys.readouterr().err


def test_fit_reads_a_folder_of_symbolic_links(folder, tmp_path, monkeypatch):
    # issue 29: tables linked from another disk were refused ("lists files outside")
    linked = tmp_path / "linked"
    linked.mkdir()
    for table in (folder / "data").glob("*.csv"):
        if table.name != "manifest.csv":
            (linked / table.name).symlink_to(table)
    (linked / "manifest.csv").write_text((folder / "data" / "manifest.csv").read_text())
    seen = []

    def fit_camera_model(recordings, *a, **k):
        seen.extend(recordings)
        raise _Reached

    monkeypatch.setattr("skcam.workflow.fit_camera_model", fit_camera_model)
    with pytest.raises(_Reached):
        main(["fit", "--data", str(linked), *FIT, "--out", str(tmp_path / "m.skcam")])
    assert sorted(r.name for r in seen) == sorted(
        r.name for r in read_folder(folder / "data"))
