"""Optional dependencies: one import helper, whose error names the extra to install."""

import sys

import pytest
from sklearn.linear_model import LogisticRegression

from skcam.datasets import simulate_recordings
from skcam.utils import import_optional


def test_import_optional_returns_the_module_or_names_the_extra():
    import json

    assert import_optional("json", "io") is json
    with pytest.raises(ImportError, match=r"Reading X needs the optional dependency "
                                          r"'no_such_pkg'; install it with `pip install "
                                          r"skcam\[study\]`") as info:
        import_optional("no_such_pkg.sub", "study", purpose="Reading X")
    assert isinstance(info.value.__cause__, ImportError)  # the original error is kept


def test_readers_and_model_files_say_which_extra_installs_what_is_missing(
        tmp_path, monkeypatch):
    from skcam.io import write_table
    from skcam.persistence import save_model

    rec = simulate_recordings(n_experts=1, n_novices=0, duration=30.0,
                              random_state=0)[0]
    model = LogisticRegression().fit([[0.0], [1.0]], [0, 1])
    # None in sys.modules makes the next import of that name fail, as when not installed.
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match=r"tables needs .*'pandas'.*skcam\[io\]"):
        write_table(rec, tmp_path / "rec.csv")
    monkeypatch.setitem(sys.modules, "skops.io", None)
    with pytest.raises(ImportError, match=r"models needs .*'skops'.*skcam\[persist\]"):
        save_model(model, tmp_path / "model.skcam")
