"""The study's event-level experiment: streamed models beside the event-level ceiling."""

import json
import re

import numpy as np
import pytest

from skcam.datasets import simulate_recordings
from skcam.metrics import random_alarm_recall
from skcam.study import EXPERIMENTS, PRESETS, dry_run, run_study, study_cells

# Four surgeons (two held out, one validates, one trains), both tasks, 300 s: about 40
# held-out movements per data set, seconds per cell.
TINY = PRESETS["standard"].replace(
    seeds=(0,), n_splits=2, history=2.0, negatives_per_positive=3,
    simulator={"n_experts": 2, "n_novices": 2, "duration": 300.0},
    options={"online": {"models": ("tracking", "features-logreg")}})


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("online")
    recs = simulate_recordings(**TINY.simulator, random_state=0)
    rows = run_study(recs, config=TINY, out_dir=out, verbose=0, experiments=["online"])
    return out, recs, rows


def test_online_cells_are_couplings_by_seeds_and_the_quick_preset_stays_cheap():
    cells = [c for c in study_cells(PRESETS["quick"]) if c["experiment"] == "online"]
    assert sorted((c["coupling"], c["seed"]) for c in cells) == [
        (0.0, 0), (0.0, 1), (1.0, 0), (1.0, 1)]
    assert EXPERIMENTS["online"].params(PRESETS["quick"])["models"] == (
        "tracking", "features-logreg", "best")
    assert "streaming-lstm" in EXPERIMENTS["online"].params(PRESETS["paper"])["models"]
    # (the recordings only size the LSTM cells; a small set keeps the dry run fast)
    small = simulate_recordings(n_experts=1, n_novices=2, duration=60.0, random_state=0)
    plan = dry_run(preset="quick", experiments=["online"], recordings=small)
    # the measured cell costs, a minute in all, well under the 3 minutes allowed
    assert 0 < sum(p["seconds"] for p in plan) < 180


def test_online_rows_resume_and_the_ceiling_tops_every_model(study):
    out, recs, rows = study
    # simulator v3 (the default) carries the population ceiling beside the oracle's
    models = {"tracking", "features-logreg", "ceiling", "population ceiling"}
    assert {(r["model"], float(r["coupling"])) for r in rows} == {
        (m, c) for m in models for c in (0.0, 1.0)}
    before = (out / "runs.csv").read_text()
    run_study(recs, config=TINY, out_dir=out, verbose=0, experiments=["online"])
    assert (out / "runs.csv").read_text() == before  # resumed: nothing re-run
    by = {(r["model"], float(r["coupling"])): json.loads(r["detail"]) for r in rows}
    for coupling in (0.0, 1.0):
        ceiling = by[("ceiling", coupling)]
        n = ceiling["n_onsets"]
        assert n >= 25
        for model in ("tracking", "features-logreg"):
            d = by[(model, coupling)]
            assert d["n_onsets"] == n  # same held-out movements, same ticks
            for rate, recall in d["recall"].items():
                assert 0.0 <= recall <= 1.0
                # The ceiling is an expected recall; a model's is k / n movements of a
                # binomial at most the ceiling's rate, read at its best held-out
                # threshold. Tolerance: 3 binomial sd at the larger of both (one-sided
                # 0.13 % each, 12 comparisons) plus one movement for the discreteness
                # of k and the noise of the false-alarm axis.
                q = max(ceiling["recall"][rate], recall)
                tol = 3 * np.sqrt(q * (1 - q) / n) + 1 / n
                assert ceiling["recall"][rate] >= recall - tol, (model, coupling, rate)
                # the hull of both alarm rules holds the fixed rule's points: never
                # below it; and on the ceiling's terms, the same tolerance
                hull = d["hull"][rate]
                assert recall - 1e-12 <= hull <= 1.0, (model, coupling, rate)
                q = max(ceiling["recall"][rate], hull)
                tol = 3 * np.sqrt(q * (1 - q) / n) + 1 / n
                assert ceiling["recall"][rate] >= hull - tol, (model, coupling, rate)
    # Coupling 1 carries timing information: the ceiling is far above random alarms
    # (measured 36 % vs 1.2 % at 1/min on the default data), at coupling 0 it is not.
    assert by[("ceiling", 1.0)]["recall"]["1"] > 5 * random_alarm_recall(1.0)


def test_online_report_has_the_table_with_ceiling_and_random_rows_and_a_figure(study):
    from PIL import Image

    out, _, _ = study
    report = (out / "report.md").read_text()
    assert "| coupling 1 | **event-level ceiling** |" in report
    assert "| coupling 0 (negative control) | **event-level ceiling** |" in report
    random = " | ".join(f"{random_alarm_recall(r):.3f}" for r in (0.5, 1.0, 2.0))
    assert f"| coupling 1 | random alarms | {random} |" in report
    assert re.search(r"\| coupling 1 \| tracking rule \| \d\.\d{3} \|", report)
    assert "| both rules (hull) @ 1 |" in report
    # the coupling-0 reference: random alarms at each recording's own movement rate,
    # never below the same pooled rate everywhere (equal only when the rates are equal)
    for data in ("coupling 1", "coupling 0 (negative control)"):
        row = next(line for line in report.splitlines()
                   if line.startswith(f"| {data} | random alarms, rate-matched |"))
        cells = [float(c.split()[0]) for c in row.strip("|").split("|")[2:5]]
        assert all(c >= random_alarm_recall(r) - 5e-4 for c, r in zip(
            cells, (0.5, 1.0, 2.0), strict=True)), (data, cells)
    # the random row's hull cell is the random recall at the policy's rate
    assert f"| coupling 1 | random alarms | {random} | | {random_alarm_recall(1.0):.3f} | |" \
        in report
    assert "![event level](online.png)" in report
    assert round(Image.open(out / "online.png").info["dpi"][0]) == 300
    texts = set(re.findall(r">([^<>]+)</text>", (out / "online.svg").read_text()))
    assert {"event-level ceiling", "random alarms", "tracking rule", "coupling 1",
            "coupling 0 (negative control)"} <= texts
    assert any(t.startswith("false alarms per minute") for t in texts)
    assert any(t.startswith("movements anticipated") for t in texts)


def test_online_report_of_rows_written_before_the_hull_column_leaves_it_empty(study, tmp_path):
    import pandas as pd

    from skcam.study import write_report

    out, _, _ = study
    runs = pd.read_csv(out / "runs.csv")

    def strip(text):
        detail = json.loads(text)
        detail.pop("hull", None)
        detail.pop("rate_matched_random", None)
        return json.dumps(detail)

    runs["detail"] = runs["detail"].map(strip)  # as a study folder of the last release
    runs.to_csv(tmp_path / "runs.csv", index=False)
    for name in ("study.json",):
        if (out / name).exists():
            (tmp_path / name).write_text((out / name).read_text())
    report = write_report(tmp_path, TINY, experiments=["online"]).read_text()
    row = next(line for line in report.splitlines()
               if line.startswith("| coupling 1 | tracking rule |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[-2] == ""  # the hull: not recorded then
    assert re.fullmatch(r"\d\.\d{3}(, \d\.\d{3})?( ± \d\.\d{3})?.*", cells[-1])  # policy kept
    ceiling = next(line for line in report.splitlines()
                   if line.startswith("| coupling 1 | **event-level ceiling** |"))
    assert ceiling.split("|")[-3].strip() != ""  # the ceiling's own recall still shown
    assert "random alarms, rate-matched" not in report  # not recorded then: no row


def test_online_refuses_recordings_of_fewer_than_four_surgeons():
    recs = simulate_recordings(n_experts=1, n_novices=2, duration=60.0, random_state=0)
    with pytest.raises(ValueError, match="at least 4 surgeons"):
        EXPERIMENTS["online"].run({"coupling": 1.0, "seed": 0}, recs, TINY)
