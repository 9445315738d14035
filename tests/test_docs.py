"""The documentation: numpydoc docstrings of the public API, the pages' code, the gallery.

* Every class and function exported by ``skcam`` or a public subpackage (``__all__``)
  has a numpydoc docstring with a summary, its parameters documented and an Examples
  section (the examples themselves run as doctests: ``--doctest-modules``).
* Every exported constant has a documentation comment (the API reference shows it).
* The code on the Quickstart, "Using your own recordings" and "Online prediction" pages
  runs and prints what the pages show.
* Every gallery script compiles and imports only names that exist; the fast ones run
  here (the docs build runs them all). ``SKCAM_TEST_ALL_EXAMPLES=1`` runs them all here.
"""

import ast
import doctest
import importlib
import inspect
import json
import math
import os
import re
import runpy
import sys
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
EXAMPLES = ROOT / "examples"
sys.path.insert(0, str(DOCS / "_ext"))

import apigen  # noqa: E402  (docs/_ext: the API reference is generated from the same lists)
import gallery_order  # noqa: E402


def _public_modules():
    return ["skcam"] + [f"skcam.{name}" for name in apigen.public_subpackages()]


def _public_callables():
    seen = {}
    for module_name in _public_modules():
        module = importlib.import_module(module_name)
        for name in module.__all__:
            obj = getattr(module, name)
            if inspect.isclass(obj) or inspect.isfunction(obj) or hasattr(obj, "__wrapped__"):
                seen.setdefault(id(obj), (f"{module_name}.{name}", obj))
    return sorted(seen.values(), key=lambda item: item[0])


def _public_constants():
    out = []
    for module_name in _public_modules()[1:]:
        _, _, data = apigen.classify(module_name)
        out += [(module_name, name) for name in data]
    return out


CALLABLES = _public_callables()

# Docstring gaps reported to the modules' owners. Each entry is a strict xfail: when the
# docstring is fixed the test passes, pytest reports XPASS(strict) as a failure, and the
# entry must be deleted here.
KNOWN_GAPS = {
    "docstring": {
    },
    "methods": {
    },
    "constants": {
    },
}


def _params(items, gaps, key=lambda item: item[0]):
    """pytest params, a strict xfail for each entry of ``KNOWN_GAPS[gaps]``."""
    out = []
    for item in items:
        name = key(item)
        known = KNOWN_GAPS[gaps]
        marks = [pytest.mark.xfail(strict=True, reason=known[name])] if name in known else []
        out.append(pytest.param(*item, id=name, marks=marks))
    return out


@pytest.mark.parametrize("name, obj", _params(CALLABLES, "docstring"))
def test_public_name_has_a_numpydoc_docstring_with_examples(name, obj):
    pytest.importorskip("numpydoc")  # the docs extra; the docs build needs it anyway
    from numpydoc.docscrape import ClassDoc, FunctionDoc
    from numpydoc.validate import validate

    assert inspect.getdoc(obj), f"{name} has no docstring"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        doc = (ClassDoc if inspect.isclass(obj) else FunctionDoc)(obj)
    assert not caught, f"{name}: numpydoc cannot parse the docstring: {caught[0].message}"
    assert doc["Summary"], f"{name}: no one-line summary"
    assert "".join(doc["Examples"]).strip(), f"{name}: no Examples section"
    assert ">>>" in "\n".join(doc["Examples"]), f"{name}: the Examples run no code"
    result = validate(f"{obj.__module__}.{obj.__qualname__}")
    missing = [msg for code, msg in result["errors"] if code in ("PR01", "PR02")]
    assert not missing, f"{name}: {missing}"


@pytest.mark.parametrize("name, obj", _params([(n, o) for n, o in CALLABLES
                                               if inspect.isclass(o)], "methods"))
def test_public_methods_and_properties_have_docstrings(name, obj):
    undocumented = []
    for attr, value in vars(obj).items():
        if attr.startswith("_") or (attr.startswith("set_") and attr.endswith("_request")):
            continue
        target = value.fget if isinstance(value, property) else value
        if isinstance(target, classmethod | staticmethod):
            target = target.__func__
        if inspect.isfunction(target) and not inspect.getdoc(target):
            undocumented.append(attr)
    assert not undocumented, f"{name}: no docstring on {undocumented}"


@pytest.mark.parametrize("module_name, name",
                         _params(_public_constants(), "constants",
                                 key=lambda item: ".".join(item)))
def test_public_constant_has_a_documentation_comment(module_name, name):
    pytest.importorskip("sphinx")  # its source analyser finds the comments, as autodoc does
    assert apigen.data_doc(module_name, name), (
        f"{module_name}.{name} has no documentation: add a '#:' comment above its "
        "assignment, or a string right after it, in the module that defines it")


# -- the pages' code ---------------------------------------------------------------------

FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE

#: ``# doctest: +TRAINED`` marks output that comes out of training: its numbers are
#: checked within TRAINED_TOLERANCE, the rest of the text exactly.
TRAINED = doctest.register_optionflag("TRAINED")
SPREAD = ROOT / "benchmarks" / "results" / "doc_figure_spread.json"


def trained_tolerance():
    """Tolerances of the quickstart page's trained figures, from their measured spread.

    Another CPU's kernels round the LSTM's sums in another order and train another
    model; benchmarks/doc_figure_spread.py measures how far the page's figures move
    over training seeds (an upper bound: a reseed changes every random draw, a CPU
    only the rounding; seed 0 printed 0.70 / 0.58 / 0.81 on an AVX-512 CPU and
    0.655 / 0.541 / 0.770 on an AVX2 one, within one seed sd). Two such draws differ
    with sd sqrt(2) * sd, so 3 sqrt(2) sd (rounded up) leaves a false failure at 0.3 %.

    Returns
    -------
    tolerance : dict
        ``"accuracy"``, ``"TPR"``, ``"TNR"``: each figure's own; ``"rate"``: the
        largest of them (a number with no name before it); ``"count"``: for the
        confusion-matrix cells, from the largest cell sd.
    """
    summary = json.loads(SPREAD.read_text())["summary"]
    k = 3 * 2 ** 0.5
    tolerance = {key: math.ceil(k * summary[key]["sd"] * 100) / 100
                 for key in ("accuracy", "TPR", "TNR")}
    tolerance["rate"] = max(tolerance.values())
    tolerance["count"] = math.ceil(k * max(summary["cells"]["sd"]))
    return tolerance


_NUMBER = re.compile(r"-?\d+(?:\.\d+)?")
_NAMED = re.compile(r"(\w+) (-?\d+(?:\.\d+)?)")
_COUNT = re.compile(r"(?<![\d.])\d+(?![\d.])")
_DECIMAL = re.compile(r"\d\.\d")


class TrainedFigureChecker(doctest.OutputChecker):
    """Exact text, except that under +TRAINED each number may move by its tolerance.

    A number right after the name of a figure (``accuracy 0.70``) gets that figure's
    tolerance, other decimals the largest, integers the count tolerance.
    """

    def check_output(self, want, got, optionflags):
        if super().check_output(want, got, optionflags):
            return True
        if not optionflags & TRAINED:
            return False
        # A line of counts only (a confusion matrix's row) sums to a class's size, which
        # no training changes: its sum must be exact, whatever each cell's tolerance.
        want_lines, got_lines = want.strip().splitlines(), got.strip().splitlines()
        if len(want_lines) != len(got_lines):
            return False
        for w_line, g_line in zip(want_lines, got_lines, strict=True):
            w_counts, g_counts = _COUNT.findall(w_line), _COUNT.findall(g_line)
            if len(w_counts) >= 2 and not _DECIMAL.search(w_line) and (
                    sum(map(int, w_counts)) != sum(map(int, g_counts))):
                return False
        want_text, got_text = " ".join(want.split()), " ".join(got.split())
        if _NUMBER.sub("#", want_text) != _NUMBER.sub("#", got_text):
            return False
        tolerance = trained_tolerance()
        names = {m.start(2): m.group(1) for m in _NAMED.finditer(want_text)}
        wanted = list(_NUMBER.finditer(want_text))
        for w, g in zip(wanted, _NUMBER.findall(got_text), strict=True):
            if "." not in w.group():
                tol = tolerance["count"]
            else:
                tol = tolerance.get(names.get(w.start()), tolerance["rate"])
            if abs(float(w.group()) - float(g)) > tol:
                return False
        return True


def _run_page(page):
    path = DOCS / page
    test = doctest.DocTestParser().get_doctest(path.read_text(), {}, page, str(path), 0)
    runner = doctest.DocTestRunner(checker=TrainedFigureChecker(), optionflags=FLAGS,
                                   verbose=False)
    result = runner.run(test)
    assert result.attempted > 0, f"{page} has no doctest"
    assert result.failed == 0, f"{page}: {result.failed} of {result.attempted} examples failed"


def test_quickstart_page_prints_the_results_it_shows():
    _run_page("quickstart.rst")
    # the page states the tolerances its trained figures are checked with
    tol = trained_tolerance()
    text = " ".join((DOCS / "quickstart.rst").read_text().split())
    for key in ("accuracy", "TPR", "TNR"):
        assert f"{key} ±{tol[key]:.2f}" in text, key
    assert f"±{tol['count']} windows" in text
    # ...and the measured range over training seeds, as the results file holds it
    summary = json.loads(SPREAD.read_text())["summary"]
    for key in ("accuracy", "TPR", "TNR"):
        s = summary[key]
        assert f"{key} {s['min']:.3f}-{s['max']:.3f} (sd {s['sd']:.3f})" in text.replace(
            " spread ", " "), key


def test_trained_figure_checker_allows_the_tolerance_and_nothing_else():
    tol = trained_tolerance()
    check = TrainedFigureChecker().check_output
    want = "accuracy 0.70  TPR 0.58\ncells 60 40\n"
    t = min(tol["count"], 40)  # cells move by the tolerance, keeping their row's sum
    near = f"accuracy {0.70 - tol['accuracy']:.2f}  TPR 0.58\ncells {60 + t} {40 - t}\n"
    assert check(want, near, FLAGS | TRAINED)
    assert not check(want, near, FLAGS)  # only where marked
    too_far = f"accuracy {0.70 - tol['accuracy'] - 0.01:.2f}  TPR 0.58\ncells 60 40\n"
    assert not check(want, too_far, FLAGS | TRAINED)
    assert not check(want, f"accuracy 0.70  TPR 0.58\ncells {61 + tol['count']} "
                           f"{39 - tol['count']}\n", FLAGS | TRAINED)
    assert not check(want, "accuracy 0.70  FPR 0.58\ncells 60 40\n", FLAGS | TRAINED)
    assert not check(want, "accuracy 0.70  TPR 0.58\ncells 60 40 1\n", FLAGS | TRAINED)
    # a row of counts is a class's size: cells may move, their sum may not
    assert check(want, "accuracy 0.70  TPR 0.58\ncells 59 41\n", FLAGS | TRAINED)
    assert not check(want, "accuracy 0.70  TPR 0.58\ncells 60 41\n", FLAGS | TRAINED)
    # each figure its own tolerance: accuracy's is the tightest
    assert tol["accuracy"] <= tol["rate"]


def test_own_recordings_page_runs():
    pytest.importorskip("pandas")
    _run_page("user_guide/own_recordings.rst")


def test_warning_signal_page_runs_the_four_commands():
    pytest.importorskip("skops")
    pytest.importorskip("rosbags")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _run_page("user_guide/warning_signal.rst")


def test_simulator_page_overlays_a_camera_on_recorded_motion():
    _run_page("user_guide/simulator.rst")


def test_online_page_saves_and_loads_a_model():
    pytest.importorskip("skops")
    _run_page("user_guide/online.rst")


def test_readme_example_runs_and_compares_with_the_reactive_rule(monkeypatch):
    """The README's workflow example (its one ``python`` block) runs as written."""
    import re

    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    assert len(blocks) == 1, "the README holds one Python example"
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    namespace = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)
    search, reactive = namespace["search"], namespace["reactive"]
    # a fold's balanced accuracy has an sd of about 0.05 over these 7 folds
    # (benchmarks/results/compare_models.csv), the mean's about 0.02: both means lie
    # 3-4 such errors above the bounds below, which are well above chance (0.5)
    assert search.best_params_["windower__duration"] in (0.5, 1.0, 2.0)
    assert len(search.cv_results_["mean_test_score"]) == 3
    assert 0.58 < search.best_score_ < 0.9
    assert len(reactive) == 7 and 0.55 < reactive.mean() < 0.9


# -- the gallery -------------------------------------------------------------------------

SCRIPTS = sorted(EXAMPLES.rglob("plot_*.py"))
FAST = {"plot_simulator.py", "plot_online_trace.py"}  # ~15 s together on 2 cores


def test_every_example_is_in_the_gallery_order():
    assert sorted(p.name for p in SCRIPTS) == sorted(gallery_order.EXAMPLES)
    sections = {p.parent.name for p in SCRIPTS}
    assert sections == set(gallery_order.SECTIONS)
    for section in sections:
        assert (EXAMPLES / section / "GALLERY_HEADER.rst").exists()


@pytest.mark.parametrize("script", SCRIPTS, ids=[p.name for p in SCRIPTS])
def test_example_is_a_gallery_script_importing_existing_names(script):
    tree = ast.parse(script.read_text(), filename=str(script))
    docstring = ast.get_docstring(tree)
    assert docstring and "\n===" in docstring, f"{script.name}: needs a titled docstring"
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("skcam"):
            module = importlib.import_module(node.module)
            for alias in node.names:
                assert hasattr(module, alias.name), f"{node.module}.{alias.name}"


@pytest.mark.parametrize("script", SCRIPTS, ids=[p.name for p in SCRIPTS])
def test_example_runs(script, monkeypatch, tmp_path):
    if script.name not in FAST and not os.environ.get("SKCAM_TEST_ALL_EXAMPLES"):
        pytest.skip("run by the docs build; set SKCAM_TEST_ALL_EXAMPLES=1 to run it here")
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    monkeypatch.chdir(tmp_path)
    try:
        runpy.run_path(str(script), run_name="__main__")
    finally:
        plt.close("all")
