import io

import numpy as np
import pytest

from skcam import __version__, simulate_recordings
from skcam.cli import build_parser, demo, main
from skcam.io import write_folder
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
    assert f"accuracy {res['accuracy']:.3f}" in text
    # The Bayes ceiling is printed beside the model and is a balanced accuracy in [0, 1].
    assert 0.0 <= res["ceiling"] <= 1.0 and f"accuracy {res['ceiling']:.3f}" in text
    captured = capfd.readouterr()
    assert "[Parallel(" not in captured.out + captured.err + text


def test_main_dispatches_demo(capsys, monkeypatch):
    calls = {}
    monkeypatch.setattr("skcam.cli.demo", lambda **kw: calls.update(kw))
    assert main(["demo", "--seed", "3", "--members", "5", "--quick"]) == 0
    assert calls == {"seed": 3, "model": "lstm-ensemble", "n_estimators": 5, "duration": None,
                     "quick": True}
    assert main(["demo", "--model", "best", "--duration", "0.5"]) == 0
    assert calls["model"] == "best" and calls["duration"] == 0.5 and calls["n_estimators"] is None


def test_demo_fits_any_factory_model_and_shows_the_ceiling():
    out = io.StringIO()
    res = demo(seed=1, model="geometry-logreg", quick=True, out=out)
    assert "'geometry-logreg'" in out.getvalue() and "Bayes ceiling" in out.getvalue()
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
    monkeypatch.setattr("skcam.cli.demo", fail)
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
