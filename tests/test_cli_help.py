"""The command line's help texts, compared with the files in tests/data/cli_help/.

The files were written by ``tests/data/cli_help/regenerate.py`` before the command line
became a package (issue 29), so the refactoring provably left every help text as it was;
a help text that changes on purpose is regenerated with that script, in the same commit.
"""

import difflib
import importlib.util
from pathlib import Path

import pytest

HELP = Path(__file__).parent / "data" / "cli_help"
_spec = importlib.util.spec_from_file_location("_cli_help", HELP / "regenerate.py")
_regenerate = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_regenerate)
NAMES = ("skcam", "demo", "study", "fit", "predict", "stream", "info")


@pytest.fixture(scope="module")
def texts():
    return _regenerate.help_texts()


def test_every_command_has_a_reference_file(texts):
    assert set(texts) == set(NAMES)
    assert sorted(p.stem for p in HELP.glob("*.txt")) == sorted(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_help_text_is_unchanged(texts, name):
    expected = (HELP / f"{name}.txt").read_text(encoding="utf-8")
    diff = "".join(difflib.unified_diff(expected.splitlines(True), texts[name].splitlines(True),
                                        f"{name}.txt", "today"))
    assert texts[name] == expected, diff

