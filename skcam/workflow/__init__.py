"""Your recordings, end to end: grouped comparison with the references, a deployable model.

The Python side of ``skcam fit | predict | stream | info`` (the commands compose it):

* :func:`compare_models`: models beside the reactive tracking rule, a stratified guess
  and rate-matched random alarms, on the same grouped folds, at the window level (the
  paper's accuracy, TPR, TNR and confusion matrix) and the event level (recall at a
  false-alarm rate, and an alarm policy fitted on cross-fitted traces, scored held out);
* :func:`fit_camera_model`: that comparison, the refit on every recording, and a
  :class:`CameraModel` (labelling settings, fitted pipeline, calibration, alarm policy,
  model card) saved and loaded with :func:`save_camera_model` / :func:`load_camera_model`
  through :mod:`skcam.persistence` (``pip install "skcam[persist]"``);
* :func:`demo_setup`: the simulated data, labeller, models and split ``skcam demo``
  compares.
"""

from ._bundle import (
    CameraModel,
    camera_model_card,
    fit_camera_model,
    load_camera_model,
    save_camera_model,
)
from ._compare import (
    REFERENCES,
    ModelComparison,
    compare_models,
    cross_fitted_policy,
    reference_pipeline,
)
from ._demo import DEMO_MODELS, demo_setup

__all__ = ["DEMO_MODELS", "REFERENCES", "CameraModel", "ModelComparison", "camera_model_card",
           "compare_models", "cross_fitted_policy", "demo_setup", "fit_camera_model",
           "load_camera_model", "reference_pipeline", "save_camera_model"]
