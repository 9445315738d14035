"""Which precisions a device computes natively, and what every LSTM does with the answer.

The capability check is forced both ways (``cpu_bfloat16`` fixture), so both branches
run on any CPU; the tests that really train in bfloat16 are in test_batched.py and
test_streaming_device.py and take the branch this CPU has.
"""

import os
import platform
import subprocess
import sys

import numpy as np
import pytest
import torch

from skcam.nn import (
    PRECISION_OPTIONS,
    LSTMClassifier,
    StreamingLSTMClassifier,
    fit_batched,
    native_precisions,
    resolve_precision,
)
from skcam.study import PRESETS

CUDA = torch.cuda.is_available()


def _windows(n=40, T=6, C=2, seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, T, C)), np.arange(n) % 2


def test_native_precisions_follow_the_cpu_check(cpu_bfloat16):
    expected = ("float32", "bfloat16") if cpu_bfloat16 else ("float32",)
    assert native_precisions("cpu") == expected
    assert PRECISION_OPTIONS == ("float32", "bfloat16", "float16", "auto")


def test_bfloat16_is_accepted_only_where_the_cpu_has_it(cpu_bfloat16):
    if cpu_bfloat16:
        assert resolve_precision("bfloat16", "cpu") == "bfloat16"
        return
    with pytest.raises(ValueError) as exc:
        resolve_precision("bfloat16", "cpu")
    message = str(exc.value)
    # names the problem, the CPU's capability and the alternatives
    assert "this CPU lacks native bfloat16" in message
    assert torch.backends.cpu.get_cpu_capability() in message
    assert "Supported there: 'float32'; precision='auto'" in message


def test_auto_is_float32_on_every_cpu(cpu_bfloat16):
    # bfloat16 on a CPU measured 0.8-1.3x float32 for these nets: not worth other results
    assert resolve_precision("auto", "cpu") == "float32"


def test_float16_on_the_cpu_is_refused_whatever_the_cpu(cpu_bfloat16):
    with pytest.raises(ValueError, match=r"precision='float16' needs a CUDA device \(oneDNN"):
        resolve_precision("float16", "cpu")


def test_unknown_precision_is_refused():
    with pytest.raises(ValueError, match="precision must be one of"):
        resolve_precision("float64", "cpu")


def test_restoring_a_bfloat16_model_without_it_predicts_in_float32_with_a_warning(
        cpu_bfloat16):
    if cpu_bfloat16:
        assert resolve_precision("bfloat16", "cpu", for_inference=True) == "bfloat16"
        return
    with pytest.warns(UserWarning, match="lacks native bfloat16.*Predicting in float32"):
        assert resolve_precision("bfloat16", "cpu", for_inference=True) == "float32"


@pytest.mark.skipif(CUDA, reason="checks the CPU branch")
def test_every_lstm_fit_refuses_bfloat16_on_a_cpu_without_it(monkeypatch):
    import skcam.nn._precision as precision

    monkeypatch.setattr(precision, "_cpu_has_native_bfloat16", lambda: False)
    X, y = _windows()
    match = "this CPU lacks native bfloat16"
    with pytest.raises(ValueError, match=match):
        LSTMClassifier(hidden_sizes=(4,), max_epochs=1, precision="bfloat16").fit(X, y)
    with pytest.raises(ValueError, match=match):
        fit_batched([LSTMClassifier(hidden_sizes=(4,), max_epochs=1, precision="bfloat16")],
                    [X], [y])
    steps = (np.arange(40 * 6).reshape(40, 6) % 3 == 0).astype(int)  # per-step targets
    with pytest.raises(ValueError, match=match):
        StreamingLSTMClassifier(hidden_sizes=(4,), max_epochs=1,
                                precision="bfloat16").fit(X, steps)
    # "auto" trains, exactly as float32 on the CPU
    auto = LSTMClassifier(hidden_sizes=(4,), max_epochs=1, precision="auto",
                          random_state=0).fit(X, y)
    ref = LSTMClassifier(hidden_sizes=(4,), max_epochs=1, random_state=0).fit(X, y)
    np.testing.assert_array_equal(auto.predict_proba(X), ref.predict_proba(X))
    assert auto.precision == "auto"  # the parameter is stored unchanged


@pytest.mark.skipif(CUDA, reason="checks the CPU branch")
def test_a_bfloat16_model_loads_on_a_cpu_without_it_and_predicts_in_float32(monkeypatch):
    # trained where bfloat16 was native (here: its state with precision="bfloat16")
    X, y = _windows()
    clf = LSTMClassifier(hidden_sizes=(4,), max_epochs=1, random_state=0).fit(X, y)
    state = clf.get_fitted_state()
    state["params"]["precision"] = "bfloat16"
    import skcam.nn._precision as precision

    monkeypatch.setattr(precision, "_cpu_has_native_bfloat16", lambda: False)
    with pytest.warns(UserWarning, match="Predicting in float32"):
        restored = LSTMClassifier.from_fitted_state(state)
    # float32 inference of the same float32 weights: identical to the float32 model
    np.testing.assert_array_equal(restored.predict_proba(X), clf.predict_proba(X))


def test_the_study_config_follows_the_same_rule(cpu_bfloat16):
    if cpu_bfloat16:
        assert PRESETS["quick"].replace(precision="bfloat16").precision == "bfloat16"
    else:
        with pytest.raises(ValueError, match="this CPU lacks native bfloat16"):
            PRESETS["quick"].replace(precision="bfloat16")
    # on "auto"/CUDA the device is known only where each cell runs
    assert PRESETS["quick"].replace(device="auto", precision="bfloat16").precision \
        == "bfloat16"
    assert PRESETS["quick"].replace(precision="auto").precision == "auto"


@pytest.mark.skipif(CUDA, reason="checks the error without CUDA")
def test_the_study_command_refuses_bfloat16_in_one_line_before_any_work(
        cpu_bfloat16, capsys, monkeypatch):
    from skcam.cli import main

    monkeypatch.setattr("skcam.study.calibrate", lambda *a, **k: pytest.fail("calibrated"))
    seen = {}
    monkeypatch.setattr("skcam.study.run_study", lambda *a, **k: seen.update(k))
    argv = ["study", "--device", "auto", "--precision", "bfloat16", "--quiet"]
    if cpu_bfloat16:
        assert main(argv) == 0 and seen["config"].precision == "bfloat16"
        return
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("skcam: error: --precision bfloat16: precision='bfloat16' is not")
    assert "lacks native bfloat16" in err and err.count("\n") == 1 and not seen


#: The cap CI runs the precision, device and doc tests under (.ci/run): what an AVX2-only
#: CPU without native bfloat16 computes, on any x86 host.
AVX2_CAP = {"ONEDNN_MAX_CPU_ISA": "AVX2", "ATEN_CPU_CAPABILITY": "avx2",
            "MKL_ENABLE_INSTRUCTIONS": "AVX2"}


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="x86 ISA cap")
def test_the_ci_cap_makes_any_x86_host_an_avx2_cpu_without_bfloat16():
    """torch 2.13 honours the cap: ATen's kernels, oneDNN's ISA and its bfloat16 check."""
    probe = (
        "import torch\n"
        "lstm = torch.nn.LSTM(4, 8, batch_first=True)\n"
        "with torch.no_grad(), torch.backends.mkldnn.verbose(torch.backends.mkldnn.VERBOSE_ON):\n"
        "    lstm(torch.randn(2, 5, 4))\n"
        "print('capability', torch.backends.cpu.get_cpu_capability())\n"
        # skcam.nn.native_precisions' CPU check (importing skcam would triple the time)
        "print('bf16', torch.ops.mkldnn._is_mkldnn_bf16_supported())\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         env={**os.environ, **AVX2_CAP}, timeout=120, check=True).stdout
    assert "capability AVX2" in out
    assert "bf16 False" in out
    isa = [line for line in out.splitlines() if ",isa:" in line]
    # oneDNN reports the ISA it dispatches to: AVX2 at most (e.g. "Intel AVX2")
    assert isa and isa[0].rstrip().endswith(("AVX2", "SSE4.1", "AVX")), isa


def test_the_dry_run_calibration_follows_the_same_rule(cpu_bfloat16):
    from skcam.study import calibrate

    tiny = PRESETS["quick"].replace(device="auto")
    t = calibrate(tiny.replace(precision="auto"), budget=0.5, n_points=1,
                  train=lambda *a: None, timer=iter(range(10**6)).__next__)
    assert t.precision == ("bfloat16" if CUDA else "float32")  # "auto" resolved
    if cpu_bfloat16 or CUDA:
        return
    with pytest.raises(ValueError, match="lacks native bfloat16"):
        calibrate(tiny.replace(precision="bfloat16"), budget=0.5, n_points=1,
                  train=lambda *a: pytest.fail("timed"))
