"""Command line: ``skcam demo | study | fit | predict | stream | info``.

Each command composes the public Python API (:mod:`skcam.workflow`, :mod:`skcam.io`,
:mod:`skcam.online`, :mod:`skcam.persistence`, :mod:`skcam.study`): nothing here is
reachable only from the shell. One module per command (``skcam.cli.demo``, ...,
``skcam.cli.info``: its parser and what it runs); the options and helpers they share
are in ``skcam.cli._common``; the parser and the entry point in ``skcam.cli._main``.
"""

from ._main import build_parser, main  # noqa: F401  (the entry point and the docs' parser)
