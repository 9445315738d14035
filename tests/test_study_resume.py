"""Resuming a study from a ``runs.csv`` written by an earlier version of the code.

``tests/data/study_resume/`` holds the output folder (``runs.csv``, ``study.json``) of a
tiny study over all ten built-in experiments, written at commit e1ae7b5, before the
experiments moved from one file into one module each. A study resumed on that folder
must find every cell's rows (its cell keys, which name the conditions, unchanged), run
nothing for them, and build the report from them. Rewrite the fixture only when the
format of ``runs.csv`` changes on purpose::

    PYTHONPATH=. python tests/test_study_resume.py
"""

import csv
import shutil
from pathlib import Path

import pytest

from skcam.datasets import simulate_recordings
from skcam.study import EXPERIMENTS, StudyConfig, run_study, study_cells
from skcam.study._registry import cell_key

FIXTURE = Path(__file__).parent / "data" / "study_resume"

#: The ten experiments the fixture holds, in registration (report) order.
NAMES = ["lstm_core", "search", "horizon", "ablation", "undersampling", "baselines",
         "models", "protocol", "leak", "online"]

#: Spelled out field by field (not a preset's replace), so that changing a preset does
#: not change the cells this fixture was written for. Four surgeons: the event level
#: holds out two, validates on one and trains on the other.
CONFIG = StudyConfig(
    name="resume-fixture", seeds=(0,), n_estimators=2,
    architectures={"lstm4": {"hidden_sizes": (4,)}},
    lstm={"lr": 1e-2, "max_epochs": 1, "early_stopping": False, "batch_size": 64},
    durations=(0.5, 1.0), horizons=(0.0, 0.5), history=2.0, duration=1.0,
    negatives_per_positive=2, n_splits=2, couplings=(0.0,),
    grid={"hidden_sizes": [(4,), (8,)]}, halving_epochs=(1, 2), undersampling=(1.0, 2.0),
    protocol_lstm_onsets=(),
    simulator={"n_experts": 2, "n_novices": 2, "duration": 120.0},
    options={"leak": {"seeds": (0,), "couplings": (0.0,), "horizons": (0.0,),
                      "camera_starts": ("abrupt",), "derivatives": ("central",)},
             "models": {"models": ["geometry-logreg"]},
             "baselines": {"models": ("lstm", "dummy", "tracking", "geometry-logreg")},
             "online": {"models": ("tracking",), "couplings": (1.0,)}},
)


def _recordings():
    return simulate_recordings(**CONFIG.simulator, random_state=0)


def _table(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def write_fixture(out=FIXTURE):
    """Run the fixture's study from scratch into ``out`` (``runs.csv``, ``study.json``)."""
    out = Path(out)
    tmp = out.with_name(out.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    run_study(_recordings(), config=CONFIG, out_dir=tmp, verbose=0, experiments=NAMES,
              resume=False)
    out.mkdir(parents=True, exist_ok=True)
    for name in ("runs.csv", "study.json"):
        shutil.copyfile(tmp / name, out / name)
    shutil.rmtree(tmp)


#: The report's sections from those rows, in order (the registration order).
SECTIONS = [
    "Ensemble size (lstm4, balanced accuracy)", "Window duration",
    "Voting and the single network (lstm4)",
    "Hyperparameter search (successive halving, epochs as resource)",
    "Advance prediction (same movements at every horizon)",
    "Feature ablation (features kept)", "Under-sampling ratios",
    "Baselines (same anchors, same grouped splits)",
    "Model comparison (every factory model, same anchors and folds)",
    "The paper's protocol against the leak-free one (simulated data)",
    "The leak, crossed (simulated data)",
    "Event level: movements anticipated at a false-alarm rate (held-out surgeons)",
]


@pytest.fixture
def resumed(tmp_path, monkeypatch):
    """A copy of the fixture's folder, and the cells any experiment is asked to run."""
    out = tmp_path / "study"
    shutil.copytree(FIXTURE, out)
    calls = []
    for name in NAMES:
        exp = EXPERIMENTS[name]

        def run(cell, data, config, _run=exp.run):
            calls.append(cell_key(cell))
            return _run(cell, data, config)

        monkeypatch.setattr(exp, "run", run)  # the instance's attribute, removed after
    return out, calls


def test_the_fixture_holds_every_cell_of_the_ten_experiments_in_registration_order():
    assert list(EXPERIMENTS)[:len(NAMES)] == NAMES
    rows = _table(FIXTURE / "runs.csv")
    assert list(dict.fromkeys(r["experiment"] for r in rows)) == [
        "search", *[n for n in NAMES if n != "search"]]  # the search's stage runs first
    # today's cells of this config are exactly the fixture's: none new, none gone
    assert {r["cell"] for r in rows} == {cell_key(c) for c in study_cells(CONFIG, NAMES)}


def test_resuming_the_fixture_runs_no_cell_and_reports_every_experiment(resumed):
    out, calls = resumed
    before = (out / "runs.csv").read_text()
    rows = run_study(_recordings(), config=CONFIG, out_dir=out, verbose=0,
                     experiments=NAMES)
    assert calls == []
    assert (out / "runs.csv").read_text() == before
    assert [r["cell"] for r in rows] == [r["cell"] for r in _table(out / "runs.csv")]
    report = (out / "report.md").read_text()
    found = [line.split(". ", 1)[1] for line in report.splitlines()
             if line.startswith("## ")]
    assert found == SECTIONS
    for stem in ("ensemble_size", "durations", "voting", "search", "horizon", "ablation",
                 "undersampling", "baselines", "models", "protocol", "leak_c0_h0", "online"):
        assert f"({stem}.png)" in report
        assert (out / f"{stem}.png").stat().st_size > 1000, stem


def test_a_cell_missing_from_the_fixture_is_the_only_one_run_and_gives_its_rows_again(
        resumed):
    out, calls = resumed
    rows = _table(out / "runs.csv")
    # the leak's last cell: a logistic-regression ensemble on window summaries (seconds)
    gone = [r for r in rows if r["experiment"] == "leak"][-1]
    kept = [r for r in rows if r["cell"] != gone["cell"]]
    assert len(kept) == len(rows) - 1
    with open(out / "runs.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(kept)
    head = (out / "runs.csv").read_text()
    run_study(_recordings(), config=CONFIG, out_dir=out, verbose=0, experiments=NAMES)
    assert calls == [gone["cell"]]
    assert (out / "runs.csv").read_text().startswith(head)  # kept rows untouched
    again = _table(out / "runs.csv")[len(kept):]
    assert [r["cell"] for r in again] == [gone["cell"]]
    new = again[0]
    for column in ("experiment", "model", "n_members", "n_test_pos", "n_test_neg"):
        assert new[column] == gone[column], column
    # Same windows, labels and seeds: the same predictions up to floating-point spread
    # across CPUs, which may flip a prediction lying on the threshold; one flip in each
    # class moves balanced accuracy by 0.5 / n_pos + 0.5 / n_neg.
    n_pos, n_neg = float(gone["n_test_pos"]), float(gone["n_test_neg"])
    assert float(new["accuracy"]) == pytest.approx(float(gone["accuracy"]),
                                                   abs=0.5 / n_pos + 0.5 / n_neg)


if __name__ == "__main__":
    write_fixture()
