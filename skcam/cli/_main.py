"""The ``skcam`` parser and entry point: one module per command, dispatched by name."""

import argparse
import sys

from . import demo, fit, info, predict, stream, study

#: The commands, in the order ``skcam --help`` lists them: each module has
#: ``add_parser(sub, parents)`` and ``run(args, argv)``.
COMMANDS = {"demo": demo, "study": study, "fit": fit, "predict": predict, "stream": stream,
            "info": info}


class _Parser(argparse.ArgumentParser):
    """A command's parser: argparse's, but one with ``intermixed = True`` (``stream``, whose
    SOURCE is optional) takes its positionals after options too (``MODEL --jsonl -``),
    which plain parsing of an optional positional refuses as unrecognized."""

    intermixed = False

    def parse_known_args(self, args=None, namespace=None):
        if not self.intermixed:
            return super().parse_known_args(args, namespace)
        self.intermixed = False  # the intermixed parse calls parse_known_args (< 3.13)
        try:
            return self.parse_known_intermixed_args(args, namespace)
        finally:
            self.intermixed = True


def build_parser():
    """The ``skcam`` argument parser (also read by the docs' CLI page)."""
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="skcam", description="Predict when the endoscopic camera of a surgical robot "
        "will be moved, from instrument kinematics.")
    parser.add_argument("--version", action="version", version=f"skcam {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show the full traceback of an error")
    # --debug is also accepted after the command (SUPPRESS keeps the top level's value).
    debug = argparse.ArgumentParser(add_help=False)
    debug.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="show the full traceback of an error")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser,
                                metavar="{" + ",".join(COMMANDS) + "}")
    for command in COMMANDS.values():
        command.add_parser(sub, [debug])
    return parser


def main(argv=None):
    """Entry point of the ``skcam`` command.

    User errors (bad arguments, unreadable data, a refused model file) print one line
    ``skcam: error: ...`` and exit with status 2; ``--debug`` shows the traceback
    instead.
    """
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    try:
        COMMANDS[args.command].run(args, argv)
    except (ValueError, OSError, ImportError) as exc:
        if args.debug:
            raise
        message = " ".join(str(exc).split())  # one line, whatever the message holds
        parser.exit(2, f"skcam: error: {message}\n")
    return 0
