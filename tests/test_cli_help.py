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



def _rest_messages(text):
    """docutils' messages on ``text`` parsed as reST, as sphinx-argparse parses a
    command's description and epilog for the CLI page (``sphinx -W`` fails on them)."""
    import io

    import docutils.core
    import docutils.nodes

    stream = io.StringIO()
    tree = docutils.core.publish_doctree(text, settings_overrides={
        "warning_stream": stream, "report_level": 1, "halt_level": 5})
    return stream.getvalue() + "".join(
        node.astext() for node in tree.findall(docutils.nodes.system_message))


def test_descriptions_and_epilogs_are_valid_rest():
    # issue 28: study's epilog padded each name beside its text, which docutils read as
    # a definition list broken by the one-line entries ("Unexpected indentation")
    from skcam.cli import build_parser

    commands = next(a for a in build_parser()._actions if a.dest == "command")
    texts = {f"{name} {part}": getattr(sub, part) for name, sub in commands.choices.items()
             for part in ("description", "epilog") if getattr(sub, part)}
    assert "study epilog" in texts and "fit epilog" in texts
    assert {name: _rest_messages(text) for name, text in texts.items()} == dict.fromkeys(
        texts, "")


def test_the_rest_check_sees_the_old_padded_entries():
    old = ("experiments:\n  leak           camera start x onsets, at horizons 0 and\n"
           "                 0.25 s\n  undersampling  majority samples per minority sample\n"
           "  baselines      the LSTM ensemble against a stratified guess and\n"
           "                 the tracking rule\n")
    assert "Unexpected indentation" in _rest_messages(old)


def test_python_m_skcam_cli_runs_the_command():
    import subprocess
    import sys

    from skcam import __version__

    done = subprocess.run([sys.executable, "-m", "skcam.cli", "--version"], capture_output=True,
                          text=True, timeout=120, cwd=Path(__file__).parents[1])
    assert done.returncode == 0 and done.stdout.strip() == f"skcam {__version__}", done.stderr
