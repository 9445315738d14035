"""``results-table``: a table rendered at build time from a file in ``benchmarks/results/``.

Every measured figure in the documentation comes from a results file written by a
benchmark script (DESIGN.md section 9). The directive is docutils' own ``csv-table``
with ``:file:`` and a header row, plus two things it lacks:

* the provenance recorded beside the file (the JSON sidecar's command, date, versions
  and machine), printed under the table, so a reader sees how to reproduce it;
* a missing file is not an error: a checkout where the benchmark has not been run yet
  gets a note saying so and the command that writes it (``:command:``), so the docs
  build without every expensive benchmark having run.

Usage::

    .. results-table:: compare_models.csv
       :command: python benchmarks/compare_models.py
       :caption: Every factory model, leave-one-surgeon-out

(``:pending:`` instead of ``:command:``: a sentence saying what will write the file.)

A ``.json`` results file with a ``"rows"`` list of objects renders the same way; one
without renders its figures (every other non-provenance value) as "what, value" rows.
"""

import json
from pathlib import Path

from docutils import nodes
from docutils.parsers.rst import directives
from docutils.parsers.rst.directives.tables import CSVTable
from docutils.statemachine import StringList

RESULTS = Path(__file__).resolve().parents[2] / "benchmarks" / "results"


def sidecar(path):
    """The JSON sidecar of a results CSV (the file itself for a .json), or {}."""
    side = path if path.suffix == ".json" else path.with_suffix(".json")
    try:
        return json.loads(side.read_text())
    except (OSError, ValueError):
        return {}


def provenance_nodes(meta):
    """A paragraph under the table: the command (literal), date, versions, machine, notes.

    Built as nodes, not parsed: a results file's text is data, never markup.
    """
    para = nodes.paragraph(classes=["results-provenance"])
    if not meta:
        para += nodes.emphasis(text="No provenance recorded beside this file.")
        return para
    versions = meta.get("versions", {})
    machine = meta.get("machine", {})
    load = machine.get("load_average_1_5_15")
    para += nodes.Text("Written by ")
    para += nodes.literal(text=str(meta.get("command", "?")))
    rest = [f" on {str(meta.get('date', '?'))[:10]}",
            ", ".join(f"{k} {v}" for k, v in versions.items() if k != "python"),
            f"{machine.get('cpu', '?')}, {machine.get('cores', '?')} cores"
            + (f", load average {load[0]:g} / {load[1]:g} / {load[2]:g} (1 / 5 / 15 min)"
               if load else "")
            + (f", GPU {machine['gpu']}" if machine.get("gpu") else "")]
    text = "; ".join(p for p in rest if p) + "."
    if meta.get("notes"):
        text += f" {meta['notes']}."
    para += nodes.Text(text)
    if meta.get("kept_for_comparison"):  # a figure of an earlier simulator or labelling
        para += nodes.Text(" ")
        para += nodes.strong(text="Kept for comparison: ")
        para += nodes.Text(meta["kept_for_comparison"])
    return para


class ResultsTable(CSVTable):
    """``csv-table`` over ``benchmarks/results/<argument>``; a note when it does not exist."""

    required_arguments = 1
    optional_arguments = 0
    final_argument_whitespace = False
    option_spec = {**CSVTable.option_spec, "command": directives.unchanged_required,
                   "pending": directives.unchanged_required, "caption": directives.unchanged}

    def run(self):
        name = self.arguments[0]
        results = Path(RESULTS)
        path = (results / name).resolve()
        if results.resolve() not in path.parents:
            raise self.error(f"results-table: {name!r} is not inside benchmarks/results/")
        env = getattr(self.state.document.settings, "env", None)  # None outside Sphinx
        if env is not None:  # rebuild the page when the results change
            env.note_dependency(str(path))
            env.note_dependency(str(path.with_suffix(".json")))
        command = self.options.pop("command", None)
        pending = self.options.pop("pending", None)
        caption = self.options.pop("caption", None)
        if not path.exists():
            if pending:
                return self._parse([".. admonition:: Not yet measured", "   :class: note", "",
                                    f"   ``benchmarks/results/{name}`` is not in this "
                                    f"checkout. {pending}"])
            if not command:
                raise self.error(f"results-table: {name!r} is missing and no :command: "
                                 "says how to write it")
            return self._parse(
                [".. admonition:: Not yet measured", "   :class: note", "",
                 f"   ``benchmarks/results/{name}`` is not in this checkout: run",
                 "", "   .. code-block:: bash", "", f"      {command}", "",
                 "   from the repository root to write it; this table is then rendered "
                 "from it."])
        meta = sidecar(path)
        self.arguments = [caption] if caption else []
        self.options.setdefault("header-rows", 1)
        self.options.setdefault("class", ["results-table"])
        if path.suffix == ".json":
            rows = meta.get("rows") or _items(meta)
            if not rows:
                raise self.error(f"results-table: {name} has neither a 'rows' list nor "
                                 "figures to render")
            columns = list(rows[0])
            self.options.pop("file", None)
            self.content = StringList(
                [",".join(_quote(c) for c in columns)]
                + [",".join(_quote(r.get(c, "")) for c in columns) for r in rows])
        else:
            self.options["file"] = str(path)
        return [*super().run(), provenance_nodes(meta)]

    def _parse(self, lines, classes=()):
        container = nodes.container(classes=list(classes))
        self.state.nested_parse(StringList(lines, source="results-table"), self.content_offset,
                                container)
        return [container]


#: Keys of a results file that describe the run (shown under the table, not in it).
PROVENANCE = ("command", "date", "versions", "machine", "source", "columns", "notes", "rows",
              "kept_for_comparison", "simulator_version")


def _items(meta, prefix=""):
    """A JSON results file without ``rows``: its figures as (what, value) rows."""
    rows = []
    for key, value in meta.items():
        if not prefix and key in PROVENANCE:
            continue
        if isinstance(value, dict):
            rows += _items(value, f"{prefix}{key}, ")
        elif not isinstance(value, list):
            rows.append({"what": f"{prefix}{key}", "value": value})
    return rows


def _quote(value):
    return '"' + str(value).replace('"', '""') + '"'


def setup(app):
    app.add_directive("results-table", ResultsTable)
    return {"parallel_read_safe": True, "version": "1"}
