"""The package's public functions check their arguments the sklearn way (validate_params).

sklearn's InvalidParameterError is a ValueError whose message names the parameter and the
function, so a bad argument fails before any work with a message that says which one.
"""

import numpy as np
import pytest

from skcam import make_camera_pipeline
from skcam.metrics import event_curve
from skcam.online import compile_classifier, make_event_scorer


@pytest.mark.parametrize("kwargs, name", [
    ({"fs": 0.0}, "fs"), ({"fs": "50"}, "fs"), ({"duration": -1.0}, "duration"),
    ({"duration": "1s"}, "duration"), ({"random_state": "x"}, "random_state"),
])
def test_make_camera_pipeline_names_the_bad_argument(kwargs, name):
    with pytest.raises(ValueError, match=f"'{name}' parameter of make_camera_pipeline"):
        make_camera_pipeline("features-logreg", **kwargs)


def test_make_camera_pipeline_still_names_unknown_models():
    with pytest.raises(ValueError, match="Unknown model 'nope'"):
        make_camera_pipeline("nope")


@pytest.mark.parametrize("kwargs, name", [
    ({"backend": "tpu"}, "backend"), ({"n_threads": 0}, "n_threads"),
    ({"batch_size": 0}, "batch_size"), ({"batch_size": 2.5}, "batch_size"),
])
def test_compile_classifier_names_the_bad_argument(kwargs, name):
    # checked before the classifier is even looked at
    with pytest.raises(ValueError, match=f"'{name}' parameter of compile_classifier"):
        compile_classifier(object(), **kwargs)


@pytest.mark.parametrize("rate", [0.0, -1.0, "1/min"])
def test_event_scorer_and_curve_refuse_non_positive_rates(rate):
    with pytest.raises(ValueError, match="'rate' parameter of make_event_scorer"):
        make_event_scorer(rate=rate)
    trace = (np.arange(10) / 50.0, np.zeros(10), np.zeros((0, 2)))
    with pytest.raises(ValueError, match="'max_rate' parameter of event_curve"):
        event_curve([trace], max_rate=rate)
