"""The dry run's cost from a short calibration on the study's device, and the study's
device / member-training / precision options."""

import math

import numpy as np
import pytest
import torch

from skcam.study import PRESETS, Throughput, calibrate, dry_run, format_plan, forward_flops

CUDA = torch.cuda.is_available()
needs_cuda = pytest.mark.skipif(not CUDA, reason="needs a CUDA device")

TINY = PRESETS["standard"].replace(
    seeds=(0,), n_estimators=3, architectures={"lstm4": {"hidden_sizes": (4,)}},
    lstm={"max_epochs": 2, "early_stopping": False, "lr": 1e-2}, durations=(0.5, 1.0),
    horizons=(0.0,), history=1.0, negatives_per_positive=2, n_splits=2,
    grid={"hidden_sizes": [(4,), (6,), (8,)]}, halving_epochs=(1, 2),
    simulator={"n_experts": 1, "n_novices": 1, "duration": 120.0},
)
LSTM_EXPERIMENTS = ["search", "lstm_core", "horizon", "undersampling"]


def true_rate(fwd, mode):
    """The fake device (slow, so that its fits outlast the overhead): FLOP/s linear in
    log forward FLOPs per step (so interpolation between measured sizes is exact),
    batched 4x faster."""
    return (1e6 + 2e5 * math.log(fwd)) * (4.0 if mode == "batched" else 1.0)


class FakeDevice:
    """A clock and a ``train`` that advances it by what the work costs on the fake
    device, plus a fixed per-fit overhead (which the calibration must cancel)."""

    def __init__(self, overhead=0.05):
        self.now, self.overhead, self.fits = 0.0, overhead, []

    def timer(self):
        return self.now

    def train(self, params, n_steps, n_windows, n_epochs, n_members, mode):
        self.fits.append((tuple(params["hidden_sizes"]), n_windows, n_epochs, n_members, mode,
                          params["device"], params["precision"], n_steps,
                          params.get("batch_size")))
        step = forward_flops(params["hidden_sizes"], 1)
        self.now += self.overhead + (
            3 * step * n_steps * n_windows * n_epochs * n_members / true_rate(step, mode))


def test_calibrated_rates_are_the_devices_without_the_per_fit_overhead():
    fake = FakeDevice()
    t = calibrate(TINY, budget=3.0, timer=fake.timer, train=fake.train)
    assert t.measured and t.device == "cpu" and set(t.points) == {"sequential"}
    # the smallest and the largest network of the study, and one between
    sizes = [p[0] for p in t.points["sequential"]]
    assert sizes == [forward_flops((h,), 1) for h in (4, 6, 8)]
    for fwd, rate in t.points["sequential"]:
        assert rate == pytest.approx(true_rate(fwd, "sequential"), rel=1e-9)
    # bounded: each network's share plus two overheads, plus the warm-up fit
    assert fake.now == pytest.approx(t.seconds) and t.seconds <= 3.0 + 7 * fake.overhead
    # every timed fit ran the study's device and precision, one member at a time
    assert {f[5:7] for f in fake.fits} == {("cpu", "float32")}
    assert {f[3] for f in fake.fits} == {1}


def test_the_main_network_is_always_measured():
    fake = FakeDevice()
    t = calibrate(PRESETS["paper"], budget=3.0, n_points=2, timer=fake.timer,
                  train=fake.train)
    # the grid's extremes, and LSTMClassifier.paper() (the single-network experiments')
    assert [p[0] for p in t.points["sequential"]] == [
        forward_flops(h, 1) for h in [(100,), (1100, 300), (1100, 1100)]]
    # timed on the preset's 1 s windows (50 steps) with the networks' own batch sizes
    timed = {f[0]: f[7:] for f in fake.fits if f[0] != (4,)}  # (4,): the warm-up
    assert timed[(1100, 300)] == (50, 128) and timed[(100,)] == (50, 128)


def test_dry_run_divides_each_cells_flops_by_the_rate_at_its_network_size():
    fake = FakeDevice()
    # two sizes measured, (4,) and (8,): the search's (6,) is interpolated
    t = calibrate(TINY, budget=3.0, n_points=2, timer=fake.timer, train=fake.train)
    assert len(t.points["sequential"]) == 2
    nominal = dry_run(config=TINY, experiments=LSTM_EXPERIMENTS)
    measured = dry_run(config=TINY, experiments=LSTM_EXPERIMENTS, throughput=t)
    assert [p["cell"] for p in nominal] == [p["cell"] for p in measured]
    for a, b in zip(nominal, measured, strict=True):
        if a["experiment"] == "search":
            continue
        # the nominal cost is the cell's training FLOPs at 100 GFLOP/s
        step = forward_flops((4,), 1)  # every duration: the rate is per step's size
        assert b["seconds"] == pytest.approx(a["seconds"] * 1e11 / true_rate(step, "sequential"))
    # The search, counted by hand: 3 candidates for 1 epoch, then the better 2 for 2
    # epochs, each a one-member fit on each of the 2 folds' training windows (every
    # positive of the other fold and as many negatives); each grid size a third of them.
    n_pos = dry_run_positives(TINY)
    n_train = 2 * n_pos * (TINY.n_splits - 1) / TINY.n_splits
    expect = sum((3 / 3 * 1 + 2 / 3 * 2) * 3 * forward_flops(h, 50) * n_train * 2
                 / true_rate(forward_flops(h, 1), "sequential") for h in [(4,), (6,), (8,)])
    search = next(p for p in measured if p["experiment"] == "search")
    assert search["seconds"] == pytest.approx(expect)
    # the under-sampling ratio multiplies the negatives each member trains on
    under = {p["cell"]["undersampling"]: p["seconds"] for p in measured
             if p["experiment"] == "undersampling"}
    assert under[3.0] == pytest.approx(2 * under[1.0])


def dry_run_positives(config):
    from skcam.datasets import simulate_recordings
    from skcam.study._data import StudyData

    recs = simulate_recordings(**config.simulator, random_state=0)
    return int(StudyData(config, recs, 0).get().y.sum())


def test_batched_studies_calibrate_their_ensembles_and_use_them_for_ensembles_only():
    fake = FakeDevice()
    cfg = TINY.replace(member_training="batched")
    t = calibrate(cfg, budget=6.0, timer=fake.timer, train=fake.train)
    assert set(t.points) == {"sequential", "batched"} and t.n_members == 3
    assert {f[3] for f in fake.fits if f[4] == "batched"} == {3}
    fwd = forward_flops((4,), 1)
    assert t.rate(fwd, members=3) == pytest.approx(true_rate(fwd, "batched"))
    # one member (the search's fits) trains sequentially
    assert t.rate(fwd, members=1) == pytest.approx(true_rate(fwd, "sequential"))
    plain = FakeDevice()
    seq = calibrate(TINY, budget=3.0, timer=plain.timer, train=plain.train)
    exps = ["horizon", "search"]
    batched = dry_run(config=cfg, experiments=exps, throughput=t)
    sequential = dry_run(config=TINY, experiments=exps, throughput=seq)
    for b, s in zip(batched, sequential, strict=True):
        ratio = 1.0 if b["experiment"] == "search" else 4.0
        assert s["seconds"] / b["seconds"] == pytest.approx(ratio), b["cell"]


def test_format_plan_heads_the_plan_with_the_device_and_rates():
    fake = FakeDevice()
    t = calibrate(TINY, budget=1.0, timer=fake.timer, train=fake.train)
    text = format_plan(dry_run(config=TINY, experiments=["horizon"], throughput=t), t)
    first = text.splitlines()[0]
    assert first.startswith("device: cpu (") and "calibrated in" in first
    assert "GFLOP/s at" in text and text.rstrip().endswith("see skcam.study.dry_run)")
    assert "hours on cpu" in text.splitlines()[-1]
    nominal = format_plan(dry_run(config=TINY, experiments=["horizon"],
                                  throughput=Throughput.nominal(TINY)),
                          Throughput.nominal(TINY))
    assert nominal.startswith("device: cpu (not measured") and "core-hours" in nominal


def test_a_real_calibration_times_lstm_members_on_this_machine():
    torch.set_num_threads(1)
    t = calibrate(TINY, budget=0.5, n_points=2)
    assert t.measured and t.device == "cpu" and 0 < t.seconds < 30
    rates = [r for _, r in t.points["sequential"]]
    assert len(rates) == 2 and all(np.isfinite(rates)) and min(rates) > 1e6
    assert str(t).startswith("device: cpu (")


def test_calibrate_refuses_a_bad_budget():
    with pytest.raises(ValueError, match="budget must be a positive"):
        calibrate(TINY, budget=0)
    with pytest.raises(ValueError, match="n_points must be a positive int"):
        calibrate(TINY, n_points=0)


@pytest.mark.parametrize("field, value, match", [
    ("device", "tpu", "device must be 'auto', 'cpu', 'cuda' or 'cuda:N'"),
    ("member_training", "parallel", "member_training must be 'sequential' or 'batched'"),
    ("precision", "float64", "precision must be one of"),
    ("precision", "float16", "precision='float16' needs a CUDA device"),
])
def test_study_config_refuses_bad_device_options(field, value, match):
    with pytest.raises(ValueError, match=match):
        PRESETS["quick"].replace(**{field: value})


def test_device_options_reach_every_lstm_the_study_builds():
    from skcam.study._experiments import pipeline

    cfg = TINY.replace(device="auto", precision="bfloat16", member_training="batched")
    ens = pipeline("lstm", cfg, 0)[-1]
    assert ens.member_training == "batched"
    assert (ens.estimator.device, ens.estimator.precision) == ("auto", "bfloat16")
    paper = pipeline("lstm", cfg.replace(network="paper"), 0)[-1]
    assert paper.estimator.hidden_sizes == (1100, 300) and paper.estimator.device == "auto"
    single = pipeline("lstm", cfg, 0, n_estimators=1)[-1]  # the search's fits
    assert single.member_training == "sequential" and single.estimator.device == "auto"
    # other models keep sequential members (batched needs LSTM members)
    assert pipeline("logreg_ensemble", cfg, 0)[-1].member_training == "sequential"
    # the factory's models (the model comparison) take them too, where they have LSTMs
    factory = pipeline("paper", cfg, 0)[-1]
    assert factory.member_training == "batched"
    assert (factory.estimator.device, factory.estimator.precision) == ("auto", "bfloat16")
    stream = pipeline("streaming-lstm", cfg, 0)[-1]
    assert (stream.device, stream.precision) == ("auto", "bfloat16")
    assert pipeline("features-hgb", cfg, 0)[-1].member_training == "sequential"


def test_cli_flags_become_the_studys_options(monkeypatch):
    import skcam.nn._precision as precision
    from skcam.cli import main

    # as on a CPU with native bfloat16 (without it, test_precision.py: refused)
    monkeypatch.setattr(precision, "_cpu_has_native_bfloat16", lambda: True)
    seen = {}
    monkeypatch.setattr("skcam.study.run_study", lambda *a, **k: seen.update(k))
    assert main(["study", "--device", "auto", "--member-training", "batched",
                 "--precision", "bfloat16", "--quiet"]) == 0
    cfg = seen["config"]
    assert (cfg.device, cfg.member_training, cfg.precision) == ("auto", "batched", "bfloat16")
    assert cfg.seeds == PRESETS["quick"].seeds


@pytest.mark.skipif(CUDA, reason="checks the error without CUDA")
@pytest.mark.parametrize("argv, match", [
    (["--device", "cuda"], "--device cuda: torch finds no CUDA device"),
    (["--device", "auto", "--precision", "float16"],
     "--precision float16: precision='float16' needs a CUDA"),
    (["--dry-run", "--calibration-seconds", "0"], "--calibration-seconds must be in"),
])
def test_cli_refuses_device_options_before_any_work(argv, match, capsys, monkeypatch):
    from skcam.cli import main

    monkeypatch.setattr("skcam.study.calibrate", lambda *a, **k: pytest.fail("calibrated"))
    monkeypatch.setattr("skcam.study.run_study", lambda *a, **k: pytest.fail("trained"))
    with pytest.raises(SystemExit) as exc:
        main(["study", *argv])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("skcam: error: ") and match in err and err.count("\n") == 1


def test_cli_dry_run_times_the_networks_and_reports_the_device(capsys, monkeypatch):
    from skcam.cli import main

    monkeypatch.setattr("skcam.study.run_study", lambda *a, **k: pytest.fail("trained"))
    assert main(["study", "--dry-run", "--experiments", "horizon", "--calibration-seconds",
                 "0.5", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("device: cpu (") and "calibrated in" in text
    assert "GFLOP/s at" in text and "hours on cpu" in text


@needs_cuda
def test_cuda_calibration_names_the_gpu():
    t = calibrate(TINY.replace(device="cuda"), budget=1.0, n_points=2)
    assert t.device == "cuda" and t.device_name == torch.cuda.get_device_name("cuda")
    assert all(r > 0 for _, r in t.points["sequential"])


@needs_cuda
def test_cuda_batched_calibration_measures_both_modes():
    t = calibrate(TINY.replace(device="auto", member_training="batched",
                               precision="bfloat16"), budget=2.0, n_points=2)
    assert t.device == "cuda" and set(t.points) == {"sequential", "batched"}


def test_the_search_is_costed_with_sklearns_halving_schedule():
    from sklearn.base import BaseEstimator, ClassifierMixin
    from sklearn.experimental import enable_halving_search_cv  # noqa: F401
    from sklearn.model_selection import HalvingGridSearchCV

    class Stub(ClassifierMixin, BaseEstimator):
        def __init__(self, max_epochs=1, lr=0.0):
            self.max_epochs, self.lr = max_epochs, lr

        def fit(self, X, y):
            self.classes_ = np.unique(y)
            return self

        def predict(self, X):
            return np.zeros(len(X), dtype=int)

    lrs = [10.0**-k for k in range(12)]
    cfg = TINY.replace(grid={"hidden_sizes": [(4,)], "lr": lrs}, halving_epochs=(4, 40))
    X, y = np.zeros((40, 1)), np.arange(40) % 2
    search = HalvingGridSearchCV(Stub(), {"lr": lrs}, resource="max_epochs", factor=2,
                                 min_resources=4, max_resources=40, cv=2).fit(X, y)
    epochs = sum(n * r for n, r in zip(search.n_candidates_, search.n_resources_,
                                       strict=True))
    assert epochs == 12 * 4 + 6 * 8 + 3 * 16 + 2 * 32  # sklearn's own schedule
    plan = dry_run(config=cfg, experiments=["search"])
    n_train = 2 * dry_run_positives(cfg) * (cfg.n_splits - 1) / cfg.n_splits
    per_epoch = 3 * forward_flops((4,), 50) * n_train * cfg.n_splits / 1e11  # nominal rate
    assert plan[0]["seconds"] == pytest.approx(epochs * per_epoch)


# --- the cost of the other models, the wall time, the quick preset ----------------------


def test_every_built_in_model_has_a_measured_cost_per_fold_growing_with_the_data():
    from skcam import camera_model_names
    from skcam.study._experiments._common import OWN_MODELS
    from skcam.study._experiments._cost import MODEL_SECONDS, model_seconds

    # every factory model but the alias and the paper's ensemble (costed by its FLOPs)
    assert set(camera_model_names()) - {"best", "paper"} <= set(MODEL_SECONDS)
    assert set(OWN_MODELS) - {"lstm"} <= set(MODEL_SECONDS)
    for model in MODEL_SECONDS:
        assert 0 < model_seconds(model, 100) < model_seconds(model, 3000), model
        assert model_seconds(model, 3000, n_folds=3) == pytest.approx(
            3 * model_seconds(model, 3000))
    # on the standard preset's data (2 970 windows) the streaming net, which trains one
    # step per sample, is the dearest; the tracking rule, which fits two thresholds, is
    # cheaper than a logistic regression on window statistics, cheaper than boosting
    fold = {m: model_seconds(m, 2970) for m in MODEL_SECONDS}
    assert max(fold, key=fold.get) == "streaming-lstm"
    assert fold["tracking"] < fold["features-logreg"] < fold["features-hgb"]
    # each model comparison cell: its folds on the study data's windows
    from skcam.datasets import simulate_recordings
    from skcam.study._data import StudyData

    data = StudyData(TINY, simulate_recordings(**TINY.simulator, random_state=0), 0).get()
    for p in dry_run(config=TINY, experiments=["models"]):
        assert p["seconds"] == pytest.approx(model_seconds(
            p["cell"]["model"], data.y.size, TINY.n_splits)), p["cell"]
    # "best" costs what the model it stands for costs
    best = dry_run(config=TINY.replace(options={"models": {"models": ["best", "dwell-hgb"]}}),
                   experiments=["models"])
    assert best[0]["seconds"] == pytest.approx(best[1]["seconds"])


def test_plan_seconds_runs_the_stages_in_turn_and_each_stages_cells_on_free_workers():
    from skcam.study import plan_seconds
    from skcam.study._runner import REPORT_SECONDS, RUN_SECONDS, WORKER_SECONDS

    plan = [{"experiment": "search", "cell": {}, "network": "", "seconds": 100.0}] + [
        {"experiment": "horizon", "cell": {"seed": i}, "network": "", "seconds": s}
        for i, s in enumerate((50.0, 50.0, 30.0, math.nan))]
    own = RUN_SECONDS + 2 * REPORT_SECONDS
    # the search (stage 0) runs alone, then the horizon's cells: 50 | 50, then 30 on the
    # first worker free (the cost unknown until the search has run counts nothing)
    assert plan_seconds(plan) == pytest.approx(own + 100 + 130)
    assert plan_seconds(plan, n_jobs=2) == pytest.approx(own + WORKER_SECONDS + 100 + 80)
    assert plan_seconds(plan, n_jobs=8) == pytest.approx(own + WORKER_SECONDS + 100 + 50)
    for bad in (0, -2, 1.5):
        with pytest.raises(ValueError, match="n_jobs must be a positive int or -1"):
            plan_seconds(plan, n_jobs=bad)
    text = format_plan(plan, n_jobs=2)
    assert text.splitlines()[-1] == (f"wall time      ~{plan_seconds(plan, 2) / 60:.1f} min "
                                     "with --n-jobs 2, report included")


def test_the_quick_preset_is_a_smoke_run_of_every_experiment_in_minutes():
    from skcam.study import EXPERIMENTS, plan_seconds, study_cells

    quick, standard = PRESETS["quick"], PRESETS["standard"]
    count = {name: 0 for name in EXPERIMENTS}
    for cell in study_cells(quick):
        count[cell["experiment"]] += 1
    assert all(count.values()), count  # every registered experiment runs
    for cell in study_cells(standard):
        count[cell["experiment"]] -= 1
    assert all(n <= 0 for n in count.values()), count  # nowhere more than standard
    # on fewer surgeons and minutes (the event level needs 4 surgeons)
    assert quick.simulator["n_experts"] + quick.simulator["n_novices"] == 4
    # what it is for: at most 5 minutes with --n-jobs 2 on 2 cores, by the dry run's own
    # projection (the measured time: benchmarks/results/time_study_quick_run.json)
    quick_wall = plan_seconds(dry_run(preset="quick"), n_jobs=2)
    assert quick_wall < 300
    assert plan_seconds(dry_run(preset="standard"), n_jobs=2) > 3 * quick_wall
