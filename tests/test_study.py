"""The study runner: protocol comparison, resumable reproducible runs, Dask scale-out."""

import csv

import numpy as np
import pytest
from conftest import chance_sd
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import balanced_accuracy_score
from sklearn.model_selection import GroupKFold, cross_val_predict
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skcam import (
    BalancedEnsembleClassifier,
    HorizonLabeller,
    KinematicFilter,
    Windower,
    simulate_recordings,
)
from skcam.baselines import WindowFeatures
from skcam.study import (
    EXPERIMENTS,
    PRESETS,
    Experiment,
    dry_run,
    register,
    run_study,
    study_cells,
    whole_recording_windows,
)

TINY = PRESETS["standard"].replace(
    seeds=(0, 1), n_estimators=2, architectures={"lstm4": {"hidden_sizes": (4,)}},
    lstm={"max_epochs": 2, "early_stopping": False, "lr": 1e-2}, durations=(0.5, 1.0),
    horizons=(0.0, 0.5), history=2.0, negatives_per_positive=3, n_splits=2,
    couplings=(0.0,), undersampling=(1.0,), grid={"hidden_sizes": [(4,), (8,)]},
    halving_epochs=(1, 2), protocol_lstm_onsets=(),
    simulator={"n_experts": 1, "n_novices": 1, "duration": 180.0},
    options={"leak": {"seeds": (0,), "couplings": (0.0,), "horizons": (0.0,)}},
)


def test_whole_recording_windows_are_slices_of_the_filtered_recording(small_recordings):
    lab = HorizonLabeller(history=1.0, negatives_per_positive=2, random_state=0)
    X, y, _ = lab.fit_resample(small_recordings)
    Xp = whole_recording_windows(small_recordings, lab)
    assert Xp.shape == X.shape[:2] + (21,) and Xp.dtype == X.dtype
    i = 3
    rec = next(r for r in small_recordings if r.name == lab.anchors_.recording[i])
    full = KinematicFilter().fit_transform(rec.raw_channels()[None])[0]
    a = lab.anchors_.anchor_index[i]
    np.testing.assert_allclose(Xp[i], full[a - lab.n_history_:a], rtol=1e-5, atol=1e-7)


def _summary_accuracy(X, y, groups, prefilter):
    steps = [] if prefilter else [KinematicFilter()]
    clf = BalancedEnsembleClassifier(make_pipeline(StandardScaler(), LogisticRegression()),
                                     n_estimators=5, random_state=0)
    pipe = make_pipeline(*steps, Windower(1.0), WindowFeatures(), clf)
    pred = cross_val_predict(pipe, X, y, groups=groups, cv=GroupKFold(n_splits=7))
    return balanced_accuracy_score(y, pred), chance_sd(y)


def test_the_papers_whole_recording_filter_leaks_where_per_window_filtering_does_not():
    # Negative control data (coupling 0): camera timing carries no information. With
    # exact onsets and abrupt camera starts the zero-phase filter of a whole recording
    # smears each movement's start into the window before it.
    recs = simulate_recordings(coupling=0.0, camera_start="abrupt", random_state=0)
    lab = HorizonLabeller(history=2.0, negatives_per_positive=5, movements="metadata",
                          random_state=0)
    X, y, groups = lab.fit_resample(recs)
    honest, sd = _summary_accuracy(X, y, groups, prefilter=False)
    leaky, _ = _summary_accuracy(whole_recording_windows(recs, lab), y, groups,
                                 prefilter=True)
    z = 3.29  # two-sided 99.9 % binomial interval around chance
    assert abs(honest - 0.5) < z * sd, honest
    assert leaky > 0.5 + z * sd, leaky


def test_study_rows_are_reproducible_and_resume_skips_finished_cells(tmp_path):
    recs = simulate_recordings(**TINY.simulator, random_state=0)
    exps = ["lstm_core", "ablation"]
    a = run_study(recs, config=TINY, out_dir=tmp_path / "a", verbose=0, experiments=exps)
    b = run_study(recs, config=TINY, out_dir=tmp_path / "b", verbose=0, experiments=exps)

    def metrics(rows):
        return sorted((r["cell"], str(r["voting"]), str(r["n_members"]),
                       round(float(r["accuracy"]), 12)) for r in rows)

    assert metrics(a) == metrics(b)
    n_cells = len([c for c in study_cells(TINY) if c["experiment"] in exps])
    assert len({r["cell"] for r in a}) == n_cells
    before = (tmp_path / "a" / "runs.csv").read_text()
    again = run_study(recs, config=TINY, out_dir=tmp_path / "a", verbose=0, experiments=exps)
    assert (tmp_path / "a" / "runs.csv").read_text() == before  # nothing re-run
    assert metrics(again) == metrics(a)
    report = (tmp_path / "a" / "report.md").read_text()
    assert "## 1. Ensemble size" in report and "## 4. Feature ablation" in report
    assert (tmp_path / "a" / "ensemble_size.png").stat().st_size > 1000


def test_staged_rows_cover_every_ensemble_size_and_both_votings(tmp_path):
    recs = simulate_recordings(**TINY.simulator, random_state=0)
    rows = run_study(recs, config=TINY, out_dir=tmp_path, verbose=0,
                     experiments=["lstm_core"])
    with open(tmp_path / "runs.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == len(rows)
    hard = {int(r["n_members"]) for r in table if r["voting"] == "hard"}
    assert hard == set(range(1, TINY.n_estimators + 1))
    for r in table:
        acc, tpr, tnr = float(r["accuracy"]), float(r["tpr"]), float(r["tnr"])
        assert acc == pytest.approx((tpr + tnr) / 2)


def test_dask_backend_gives_the_same_rows_as_the_local_run(tmp_path):
    distributed = pytest.importorskip("distributed")
    from joblib import parallel_config

    recs = simulate_recordings(**TINY.simulator, random_state=0)
    # Summary-feature cells only: torch in threaded Dask workers is not bit-reproducible.
    exps = ["leak"]
    cfg = TINY.replace(options={"leak": {**TINY.options["leak"], "camera_starts": ("abrupt",),
                                         "derivatives": ("central",)}})
    local = run_study(recs, config=cfg, out_dir=tmp_path / "local", verbose=0,
                      experiments=exps)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster), parallel_config(backend="dask"):
        remote = run_study(recs, config=cfg, out_dir=tmp_path / "dask", verbose=0,
                           experiments=exps, n_jobs=2)

    def metrics(rows):
        return sorted((r["cell"], round(float(r["accuracy"]), 12)) for r in rows)

    assert metrics(local) == metrics(remote)


def test_device_options_travel_with_the_cells_to_dask_workers(tmp_path, monkeypatch):
    """Sharding across hosts: each cell is shipped with the StudyConfig, so every worker
    builds its LSTMs with the study's device, precision and member training (``auto``
    resolves on the worker, to its own GPU). Worker processes: the cells are pickled."""
    distributed = pytest.importorskip("distributed")
    import json

    from joblib import parallel_config

    from skcam.study._experiments import pipeline

    class Probe(Experiment):
        name = "probe"
        title = "Probe"

        def data(self, cell, store):
            return None

        def cells(self, config):
            return [{"seed": s} for s in config.seeds]

        def run(self, cell, data, config):
            import os

            ens = pipeline("lstm", config, cell["seed"])[-1]
            seen = {"device": ens.estimator.device, "precision": ens.estimator.precision,
                    "member_training": ens.member_training, "pid": os.getpid()}
            return [{**cell, "accuracy": 0.5, "detail": json.dumps(seen)}]

        def report(self, frame, ctx):
            return [("Probe", ["-"])]

    monkeypatch.setitem(EXPERIMENTS, "probe", None)  # restored after the test
    register(Probe())
    cfg = TINY.replace(seeds=(0, 1, 2, 3), device="auto", precision="bfloat16",
                       member_training="batched")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster), parallel_config(backend="dask"):
        rows = run_study([], config=cfg, out_dir=tmp_path, verbose=0, experiments=["probe"],
                         n_jobs=2)
    seen = [json.loads(r["detail"]) for r in rows]
    assert len(seen) == 4
    assert {(s["device"], s["precision"], s["member_training"]) for s in seen} == {
        ("auto", "bfloat16", "batched")}
    import os

    assert os.getpid() not in {s["pid"] for s in seen}  # ran in the workers


def test_search_runs_first_and_its_best_network_feeds_the_other_experiments(tmp_path):
    import json

    recs = simulate_recordings(**TINY.simulator, random_state=0)
    cfg = TINY.replace(network="search", seeds=(0,))
    rows = run_study(recs, config=cfg, out_dir=tmp_path, verbose=0,
                     experiments=["horizon", "search"])
    assert [r["experiment"] for r in rows][0] == "search"
    search = json.loads(rows[0]["detail"])
    assert search["n_candidates"] == 2
    assert search["best_params"]["hidden_sizes"] in ([4], [8])
    assert 0.0 <= float(rows[0]["accuracy"]) <= 1.0
    assert {r["arch"] for r in rows if r["experiment"] == "horizon"} == {"search"}
    assert "the search's best" in (tmp_path / "report.md").read_text()


def test_a_toy_experiment_registered_once_runs_resumes_and_reports(tmp_path, monkeypatch):
    calls = []

    class Toy(Experiment):
        name = "toy"
        title = "Toy"
        defaults = {"levels": (1, 2)}

        def data(self, cell, store):
            return None

        def cells(self, config):
            return [{"level": v, "seed": s} for s in config.seeds
                    for v in self.params(config)["levels"]]

        def run(self, cell, data, config):
            calls.append(cell["level"])
            return [{**cell, "accuracy": 0.5 + 0.1 * cell["level"], "tpr": 0.5, "tnr": 0.5}]

        def report(self, frame, ctx):
            return [("Toy levels", [f"{len(frame)} rows"])]

    monkeypatch.setitem(EXPERIMENTS, "toy", None)  # restored after the test
    register(Toy())
    cfg = TINY.replace(options={"toy": {"levels": (1, 2, 3)}})
    rows = run_study([], config=cfg, out_dir=tmp_path, verbose=0, experiments=["toy"])
    assert sorted(calls) == [1, 1, 2, 2, 3, 3] and len(rows) == 6
    run_study([], config=cfg, out_dir=tmp_path, verbose=0, experiments=["toy"])
    assert len(calls) == 6  # resumed: nothing re-run
    assert "## 1. Toy levels\n\n6 rows" in (tmp_path / "report.md").read_text()
    # rows computed under another precision or device are not mixed in by a resume
    # ("auto" is a valid precision on every machine; bfloat16 is refused on a CPU without it)
    for change in ({"precision": "auto"}, {"device": "auto"},
                   {"member_training": "batched"},
                   {"simulator": {**cfg.simulator, "version": 3}}):
        with pytest.raises(ValueError, match=f"computed with {next(iter(change))}="):
            run_study([], config=cfg.replace(**change), out_dir=tmp_path, verbose=0,
                      experiments=["toy"])
    assert len(calls) == 6
    rows = run_study([], config=cfg.replace(precision="auto"), out_dir=tmp_path,
                     verbose=0, experiments=["toy"], resume=False)  # a fresh start may
    assert len(calls) == 12 and "precision `auto`" in (tmp_path / "report.md").read_text()


def test_unknown_experiment_names_are_refused_before_any_work(tmp_path):
    with pytest.raises(ValueError, match="Unknown experiments \\['nonsense'\\]"):
        run_study([], config=TINY, out_dir=tmp_path / "x", experiments=["nonsense"])
    assert not (tmp_path / "x").exists()


def test_paper_dry_run_lists_the_paper_network_and_ensembles_of_30():
    plan = dry_run(preset="paper", experiments=["lstm_core", "horizon", "ablation",
                                                 "undersampling", "protocol"])
    by = {}
    for p in plan:
        by.setdefault(p["experiment"], []).append(p)
    for exp in ("horizon", "ablation", "undersampling"):
        assert all("LSTM 1100-300 (LSTMClassifier.paper()" in p["network"] for p in by[exp])
    assert any("LSTM 1100-300" in p["network"] for p in by["protocol"])
    assert all(p["network"].startswith("30 x LSTM") for p in by["lstm_core"])
    assert all(p["seconds"] > 0 for p in plan)
    assert len(by["horizon"]) == 10 * 4  # 10 seeds x 4 horizons


def test_leak_experiment_crosses_every_factor():
    cells = [c for c in study_cells(PRESETS["standard"]) if c["experiment"] == "leak"]
    factors = ("camera_start", "onsets", "derivative", "filtering", "horizon", "coupling",
               "seed")
    levels = {f: {c[f] for c in cells} for f in factors}
    assert levels["filtering"] == {"recording", "window", "causal"}
    assert levels["horizon"] == {0.0, 0.25} and levels["coupling"] == {0.0, 1.0}
    assert len(levels["seed"]) >= 3
    assert len(cells) == int(np.prod([len(v) for v in levels.values()]))
    assert len({tuple(c[f] for f in factors) for c in cells}) == len(cells)


def test_report_figures_are_300_dpi_with_labelled_axes(tmp_path):
    import re

    from PIL import Image

    recs = simulate_recordings(**TINY.simulator, random_state=0)
    leak = {**TINY.options["leak"], "camera_starts": ("abrupt",), "derivatives": ("central",)}
    run_study(recs, config=TINY.replace(seeds=(0,), options={"leak": leak}), out_dir=tmp_path,
              verbose=0, experiments=["undersampling", "leak"])
    pngs = sorted(tmp_path.glob("*.png"))
    assert {p.stem for p in pngs} == {"undersampling", "leak_c0_h0"}
    for png in pngs:
        dpi = Image.open(png).info["dpi"]
        assert round(dpi[0]) == 300, (png, dpi)
        svg = png.with_suffix(".svg").read_text()
        texts = set(re.findall(r">([^<>]+)</text>", svg))
        assert any("balanced accuracy" in t for t in texts), png
        assert "chance (0.5)" in texts
        # Simulated data: the simulator's Bayes ceiling is drawn and labelled.
        assert any(t.startswith("Bayes ceiling") for t in texts), png
        assert not {"logreg_ensemble", "hgb_ensemble", "window/grouped"} & texts
    report = (tmp_path / "report.md").read_text()
    assert "![under-sampling](undersampling.png)" in report
    assert "| coupling | horizon (s) | camera start | onsets |" in report
    assert "| Bayes ceiling (balanced accuracy) |" in report


# --- the model comparison: every factory model -------------------------------------------


def test_model_comparison_selects_every_factory_model_by_preset():
    from skcam import camera_model_names

    models = EXPERIMENTS["models"]
    quick = models.models(PRESETS["quick"])
    # "best" is an alias (counted once, under its own name); the paper's ensemble is too
    # slow for the quick preset; the tracking rule is a reference row.
    # The models reading the recording context are compared by compare_models.py.
    assert quick == [n for n in camera_model_names() if n not in (
        "best", "paper", "context-hgb", "context-lstm")] + ["tracking"]
    with pytest.raises(ValueError, match="labels without the recording context"):
        models.models(TINY.replace(options={"models": {"models": ["context-hgb"]}}))
    assert "paper" in models.models(PRESETS["paper"])
    cells = [c for c in study_cells(PRESETS["quick"]) if c["experiment"] == "models"]
    assert len(cells) == len(quick) * 2 * len(PRESETS["quick"].seeds)  # + coupling 0
    assert {c["coupling"] for c in cells} == {None, 0.0}
    bad = TINY.replace(options={"models": {"models": ["nope"]}})
    with pytest.raises(ValueError, match="Unknown models \\['nope'\\]"):
        models.cells(bad)


def test_model_comparison_scores_each_fold_beside_the_ceiling_and_at_coupling_0(
        tmp_path, monkeypatch):
    import json
    import re

    from PIL import Image
    from sklearn.dummy import DummyClassifier

    import skcam._factory as factory
    from skcam import register_camera_model

    # A model registered after the study was written joins the comparison by its name.
    monkeypatch.setitem(factory._MODELS, "prior-floor", None)  # removed after the test
    register_camera_model("prior-floor", lambda *, fs, duration, random_state: [
        ("classifier", DummyClassifier())], default_duration=None,
        description="class prior", overwrite=True)
    recs = simulate_recordings(**TINY.simulator, random_state=0)
    cfg = TINY.replace(options={"models": {"models": ["geometry-logreg", "prior-floor"]}})
    rows = run_study(recs, config=cfg, out_dir=tmp_path, verbose=0, experiments=["models"])
    # 3 models (the tracking rule added) x 2 data sets x 2 seeds x 2 folds
    assert len(rows) == 3 * 2 * 2 * 2
    by = {}
    for r in rows:
        d = json.loads(r["detail"])
        assert 0.0 <= d["auc"] <= 1.0 and d["predict_seconds"] >= 0
        assert float(r["fit_seconds"]) >= 0 and r["onsets"] == "exact"
        data = "study" if r["coupling"] is None else float(r["coupling"])
        by.setdefault((r["model"], data), []).append((float(r["accuracy"]), d))
    # The class prior predicts the majority class everywhere: exactly chance, both scores.
    for data in ("study", 0.0):
        assert all(a == 0.5 and d["auc"] == 0.5 for a, d in by[("prior-floor", data)])
    # The ceiling is that of each fold's anchors; on the negative control it is at chance
    # within a two-sided 99.9 % binomial interval of one fold's balanced accuracy.
    control = [r for r in rows if r["coupling"] is not None]
    for r in control:
        sd = np.sqrt(0.25 / int(r["n_test_pos"]) + 0.25 / int(r["n_test_neg"])) / 2
        assert abs(float(r["ceiling"]) - 0.5) < 3.29 * sd
    before = (tmp_path / "runs.csv").read_text()
    run_study(recs, config=cfg, out_dir=tmp_path, verbose=0, experiments=["models"])
    assert (tmp_path / "runs.csv").read_text() == before  # resumed: nothing re-run
    report = (tmp_path / "report.md").read_text()
    assert "| study data | **Bayes ceiling** |" in report
    assert "| coupling 0 (negative control) | **Bayes ceiling** |" in report
    assert re.search(r"\| coupling 0 \(negative control\) \| prior-floor \| 0\.500 ± 0\.000 \|",
                     report)
    assert "`prior-floor`: class prior" in report
    assert round(Image.open(tmp_path / "models.png").info["dpi"][0]) == 300
    texts = set(re.findall(r">([^<>]+)</text>", (tmp_path / "models.svg").read_text()))
    assert {"chance (0.5)", "Bayes ceiling, study data", "ROC AUC of predict_proba",
            "Bayes ceiling, coupling 0 (negative control)", "model"} <= texts


def test_study_pipelines_of_factory_names_are_the_factorys(tmp_path):
    from skcam import make_camera_pipeline
    from skcam.study._experiments import pipeline

    def flat(pipe):  # every parameter, estimators by their class
        return {k: type(v).__name__ if hasattr(v, "get_params") else v
                for k, v in pipe.get_params(deep=True).items()
                if k not in ("steps", "features__transformer_list")}

    for name in ("features-hgb", "geometry-logreg", "minirocket"):
        ours = pipeline(name, TINY, 0, duration=1.0, fs=50.0)
        assert flat(ours) == flat(make_camera_pipeline(name, random_state=0))
    # The baselines: the factory's classical models and the tracking rule, both presets.
    for preset in ("quick", "standard", "paper"):
        assert {"features-logreg", "features-hgb", "geometry-logreg", "minirocket",
                "tracking", "lstm"} <= set(EXPERIMENTS["baselines"].params(
                    PRESETS[preset])["models"])
    with pytest.raises(ValueError, match="filters each window itself"):
        pipeline("features-hgb", TINY, 0, filtering="recording")
    recs = simulate_recordings(**TINY.simulator, random_state=0)
    cfg = TINY.replace(seeds=(0,), options={"baselines": {"models": ("tracking",
                                                                     "geometry-logreg")}})
    rows = run_study(recs, config=cfg, out_dir=tmp_path, verbose=0, experiments=["baselines"])
    assert [r["model"] for r in rows] == ["tracking", "geometry-logreg"]
    assert all(0.0 <= float(r["accuracy"]) <= 1.0 for r in rows)


def test_dry_run_lists_the_model_comparison_with_each_models_description():
    from skcam import camera_model_names

    plan = dry_run(config=TINY, experiments=["models"])
    names = camera_model_names()
    assert {p["cell"]["model"] for p in plan} == set(EXPERIMENTS["models"].models(TINY))
    assert all(p["network"] == names[p["cell"]["model"]] for p in plan
               if p["cell"]["model"] in names)


def test_detected_onsets_take_the_ceiling_from_exact_ones_without_warning(recwarn):
    # The study labels with detected onsets by default; the oracle on those is only a lower
    # estimate (and warns), so the study takes the ceiling from exact onsets instead and
    # must not show users that warning.
    from skcam.datasets import simulate_recordings
    from skcam.study._data import StudyData, held_out_ceiling

    recs = simulate_recordings(**TINY.simulator, random_state=0)
    data = StudyData(TINY, recs, 0).get(onsets="detected")
    assert not [w for w in recwarn if "oracle_scores on detected" in str(w.message)]
    assert np.isfinite(held_out_ceiling(data, np.arange(len(data.y))))
