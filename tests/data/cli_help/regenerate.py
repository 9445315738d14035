"""Write the ``--help`` text of ``skcam`` and of each command into this folder.

The files are the reference ``tests/test_cli_help.py`` compares today's help with, so a
refactoring of the command line provably leaves every help text as it was. Regenerate
them only when a help text changes on purpose (and say so in the commit)::

    PYTHONPATH=$PWD python tests/data/cli_help/regenerate.py
"""

import os
import sys
from pathlib import Path

HERE = Path(__file__).parent
#: argparse wraps at the terminal width (COLUMNS); fixed, the help wraps the same anywhere.
COLUMNS = "100"


def help_texts():
    """``{name: help text}`` of the top-level parser (``skcam``) and every command."""
    from skcam.cli import build_parser

    saved = {k: os.environ.get(k) for k in ("COLUMNS", "NO_COLOR")}
    # NO_COLOR: Python 3.14's argparse colours the help of a terminal.
    os.environ.update(COLUMNS=COLUMNS, NO_COLOR="1")
    try:
        parser = build_parser()
        texts = {"skcam": parser.format_help()}
        commands = next(a for a in parser._actions if a.dest == "command")
        for name, sub in commands.choices.items():
            texts[name] = sub.format_help()
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return texts


if __name__ == "__main__":
    for name, text in help_texts().items():
        (HERE / f"{name}.txt").write_text(text, encoding="utf-8")
        print(f"wrote {HERE / (name + '.txt')}", file=sys.stderr)
