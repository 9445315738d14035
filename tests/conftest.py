"""Shared fixtures: small simulated data sets, generated once per test session."""

import numpy as np
import pytest

from skcam.datasets import Recording, simulate_recordings


@pytest.fixture(scope="session")
def default_recordings():
    """The default built-in data set (14 recordings of 10 min), seed 0."""
    return simulate_recordings(random_state=0)


@pytest.fixture(scope="session")
def small_recordings():
    """Two surgeons x two tasks, 3 minutes each: fast enough for model tests."""
    return simulate_recordings(n_experts=1, n_novices=1, duration=180.0, random_state=0)


def make_recording(onsets, n_samples=1500, fs=50.0, move_s=1.0, seed=0, name="rec",
                   surgeon="S1"):
    """A hand-made recording whose camera moves 2 cm in a straight line at ``onsets``.

    Instruments follow a random walk; the camera is at rest elsewhere, so every movement
    is unambiguous for the detector.
    """
    rng = np.random.default_rng(seed)
    n_move = int(move_s * fs)
    camera = np.zeros((n_samples, 3))
    offset = 0.0
    for onset in sorted(onsets):
        ramp = np.linspace(0, 0.02, n_move + 1)[1:]
        end = min(onset + n_move, n_samples)
        camera[onset:end, 0] = offset + ramp[: end - onset]
        offset += 0.02
        camera[end:, 0] = offset
    position = np.cumsum(rng.normal(0, 1e-4, (n_samples, 3, 3)), axis=0)
    gripper = rng.uniform(-1, 0.5, (n_samples, 3))
    return Recording(position=position, gripper=gripper, camera=camera, fs=fs, surgeon=surgeon,
                     name=name)


def chance_sd(y):
    """Standard deviation of balanced accuracy under chance, for binary labels ``y``.

    Balanced accuracy is (TPR + TNR) / 2; at chance each rate is a binomial proportion
    with p = 0.5, so its sd is sqrt(0.25 / n_pos + 0.25 / n_neg) / 2.
    """
    y = np.asarray(y)
    return np.sqrt(0.25 / y.sum() + 0.25 / (y == 0).sum()) / 2


# sklearn's checks feed 2-D (n, T) input, one channel; the geometry transformers need the
# positions of two arms, so their checks run on a pipeline that builds 8 raw channels
# (psm1/psm2 x, y, z, gripper) from each 2-D row.
class _EightRawChannels:
    """A callable with a stable repr: a function's repr holds its address, which differs
    between pytest-xdist workers and so would give the checks different test ids."""

    def __call__(self, X):
        return np.stack([X, X ** 2, X + 1, X * 0, -X, X, X - 1, X * 0], axis=-1)

    def __repr__(self):
        return "eight_raw_channels"


eight_raw_channels = _EightRawChannels()


#: sklearn checks that fail because of that wrapping Pipeline, not the transformer in it
PIPELINE_ARTEFACTS = {
    "check_estimators_overwrite_params": "a Pipeline fits its steps in place",
    "check_dont_overwrite_parameters": "a Pipeline fits its steps in place",
    "check_transformer_preserve_dtypes": "Pipeline.set_output needs every step's "
        "set_output; skcam's 3-D transformers have none (no DataFrame of 3-D data)",
}


@pytest.fixture(params=[False, True], ids=["cpu-without-bf16", "cpu-with-bf16"])
def cpu_bfloat16(request, monkeypatch):
    """Both answers of the CPU's native-bfloat16 check, whatever this CPU has.

    The decision (refuse, accept, what "auto" picks) is tested on both branches on any
    machine; only a test that really trains in bfloat16 needs the real capability.
    """
    import skcam.nn._precision as precision

    monkeypatch.setattr(precision, "_cpu_has_native_bfloat16", lambda: request.param)
    return request.param


def cpu_has_native_bfloat16():
    """This CPU's real answer (oneDNN's bfloat16 check), for tests that train in it."""
    import skcam.nn._precision as precision

    return precision._cpu_has_native_bfloat16()
