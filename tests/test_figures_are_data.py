"""Figures are data: every measured figure in a README or docs table comes from a results file.

DESIGN.md section 9: a measured figure is written once, by the script that measured it,
into ``benchmarks/results/``; the docs render their tables from those files
(``results-table``, docs/_ext/results.py) and the README's headline table is generated
from one (benchmarks/readme_table.py). This test scans every table typed into README.md
and the docs' ``.rst`` / ``.md`` pages — Markdown pipe tables, reStructuredText simple
and grid tables, ``list-table`` and inline ``csv-table`` — and fails on a numeric cell
whose figure no results file holds.

What counts as a figure: every number in a numeric cell (:func:`is_numeric_cell`:
figures with their units, ranges and ± — not a sentence that mentions a number, such as a
file format's limits), except

* in the first column (the row's label: a model name, a step, a setting);
* in a column whose header names a parameter (:data:`PARAMETER_HEADERS`: seed, N,
  horizon, duration, ...) or a quotation of the literature (:data:`QUOTED_HEADERS`:
  the paper's or a published figure, with its source);
* inside inline code (````...````, `` `...` ``): a name or a call, not a measurement;
* version numbers (``2.13``, ``>= 3.10``) after a package name or a comparison.

A typed figure matches a results value when they agree at the typed precision (``0.70``
matches 0.695…0.705; an integer must be exact); a percentage also matches a fraction
(``37.5 %`` matches 0.375). Doctest output is not a table and is checked by the doctests
themselves (under the portability issue's tolerance rule).
"""

import csv
import json
import math
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
FIXTURES = Path(__file__).resolve().parent / "data" / "figures"

#: Column headers (lower case, matched as words) whose cells are parameters, not figures.
PARAMETER_HEADERS = ("seed", "seeds", "n", "horizon", "duration", "history", "coupling",
                     "k", "rank", "members", "units", "folds", "epochs", "threads", "fs",
                     "hz", "step", "default", "parameter", "option", "version", "extra",
                     "window", "hop", "lead", "rate", "setting", "value range", "shape",
                     "arms", "channels", "size", "sizes", "weight")
#: Keys of a JSON sidecar that describe the run, not what it measured.
PROVENANCE = {"command", "date", "versions", "machine", "source", "columns", "notes"}
#: Column headers whose cells quote the literature (each cell names its source).
QUOTED_HEADERS = ("paper", "published", "the paper", "source")

_NUMBER = re.compile(r"(?<![\w.])[-−]?\d+(?:[  ]\d{3})*(?:\.\d+)?(?:e[-+]?\d+)?(?![\w])"
                     r"(\s*%)?")
_CODE = re.compile(r"``[^`]*``|`[^`]*`")
_YEAR = re.compile(r"(?<![\d.])(?:19|20)\d{2}(?![\d.])")  # a citation's year, not a figure
_VERSION = re.compile(r"(?:python|torch|numpy|scikit-learn|sklearn|sphinx|pytorch|cuda|"
                      r"[<>=]=?|≥|≤|v)\s*\d+(?:\.\d+)*", re.IGNORECASE)


# -- the numbers the results files hold --------------------------------------------------

def _numbers_in(text):
    for m in _NUMBER.finditer(text):
        token = m.group(0)
        value = _parse(token)
        if value is not None:
            yield value


def _parse(token):
    token = token.replace("−", "-").replace(" ", "").replace(" ", "").rstrip("%").strip()
    try:
        return float(token)
    except ValueError:
        return None


def _walk_json(value, out):
    if isinstance(value, dict):
        for v in value.values():
            _walk_json(v, out)
    elif isinstance(value, list):
        for v in value:
            _walk_json(v, out)
    elif isinstance(value, bool) or value is None:
        return
    elif isinstance(value, int | float):
        out.append(float(value))
    elif isinstance(value, str):
        out.extend(_numbers_in(value))


def result_values(folder=RESULTS):
    """Every number in every results file of ``folder`` (CSV cells, JSON values)."""
    values = []
    for path in sorted(Path(folder).glob("*")):
        if path.suffix == ".csv":
            with path.open(newline="") as fh:
                for row in csv.reader(fh):
                    for cell in row:
                        values.extend(_numbers_in(cell))
        elif path.suffix == ".json":
            data = json.loads(path.read_text())
            if isinstance(data, dict):  # the provenance is not a measurement
                data = {k: v for k, v in data.items() if k not in PROVENANCE}
            _walk_json(data, values)
    return sorted(set(v for v in values if math.isfinite(v)))


# -- the tables typed into the pages -------------------------------------------------------

def _markdown_tables(lines):
    """Pipe tables outside fenced code: (line number, header cells, rows of cells)."""
    tables, i, fenced = [], 0, False
    while i < len(lines):
        if lines[i].lstrip().startswith("```"):
            fenced = not fenced
        if not fenced and lines[i].lstrip().startswith("|") and i + 1 < len(lines) \
                and re.match(r"^\s*\|?\s*:?-{3,}", lines[i + 1]):
            header = _pipe_cells(lines[i])
            j, rows = i + 2, []
            while j < len(lines) and lines[j].lstrip().startswith("|"):
                rows.append((j + 1, _pipe_cells(lines[j])))
                j += 1
            tables.append((i + 1, header, rows))
            i = j
            continue
        i += 1
    return tables


def _pipe_cells(line):
    line = re.sub(r"`[^`]*`", lambda m: m.group(0).replace("|", "¦"), line.strip())
    return [c.strip() for c in line.strip("|").replace("\\|", "¦").split("|")]


_BORDER = re.compile(r"^(\s*)(=+(?: +=+)+)\s*$")


def _rst_simple_tables(lines):
    tables, i = [], 0
    while i < len(lines):
        m = _BORDER.match(lines[i])
        if not m:
            i += 1
            continue
        spans = [(s.start(), s.end()) for s in re.finditer(r"=+", lines[i])]
        borders = [i]
        j = i + 1
        while j < len(lines) and len(borders) < 3:
            if _BORDER.match(lines[j]):
                borders.append(j)
            elif not lines[j].strip() and len(borders) >= 2 and j + 1 < len(lines) \
                    and not lines[j + 1].strip():
                break
            j += 1
        if len(borders) < 3:
            borders = borders[:2]
        if len(borders) == 2:  # a table without a header: every row is a row
            header_lines, body = [], range(borders[0] + 1, borders[1])
            end = borders[1]
        else:
            header_lines = range(borders[0] + 1, borders[1])
            body, end = range(borders[1] + 1, borders[2]), borders[2]

        def cut(line, spans=spans):
            cells = []
            for k, (a, _) in enumerate(spans):
                b = spans[k + 1][0] if k + 1 < len(spans) else None
                cells.append(line[a:b].strip() if b else line[a:].strip())
            return cells

        header = [" ".join(c) for c in zip(*(cut(lines[k]) for k in header_lines),
                                            strict=True)] if header_lines else []
        rows = [(k + 1, cut(lines[k])) for k in body if lines[k].strip()]
        tables.append((i + 1, header, rows))
        i = end + 1
    return tables


def _rst_grid_tables(lines):
    tables, i = [], 0
    while i < len(lines):
        if not re.match(r"^\s*\+[-=]+\+", lines[i]):
            i += 1
            continue
        j, block = i, []
        while j < len(lines) and re.match(r"^\s*[+|]", lines[j]):
            block.append((j + 1, lines[j]))
            j += 1
        header, rows, seen_header_sep = [], [], False
        for n, line in block:
            if re.match(r"^\s*\+=", line):
                seen_header_sep = True
            elif line.lstrip().startswith("|"):
                cells = _pipe_cells(line)
                if not seen_header_sep and any("+==" in b for _, b in block):
                    header = [f"{h} {c}".strip() for h, c in
                              zip(header or [""] * len(cells), cells, strict=False)]
                else:
                    rows.append((n, cells))
        tables.append((i + 1, header, rows))
        i = j
    return tables


def _directive_tables(lines):
    """``list-table`` and inline ``csv-table`` (a ``:file:`` or results-table is data)."""
    tables, i = [], 0
    while i < len(lines):
        m = re.match(r"^(\s*)\.\. (list-table|csv-table)::", lines[i])
        if not m:
            i += 1
            continue
        indent, kind = len(m.group(1)), m.group(2)
        j, options, body, phase = i + 1, {}, [], "argument"
        while j < len(lines) and (not lines[j].strip() or
                                  len(lines[j]) - len(lines[j].lstrip()) > indent):
            text = lines[j].strip()
            opt = re.match(r"^:([\w-]+):\s*(.*)$", text)
            if not text:
                phase = "content" if phase != "argument" or options else "content"
            elif phase != "content" and opt:
                phase = "options"
                options[opt.group(1)] = opt.group(2)
            elif phase == "content":
                body.append((j + 1, lines[j]))
            j += 1
        n_header = int(options.get("header-rows", "0") or 0)
        rows = []
        if kind == "csv-table" and "file" not in options and "url" not in options:
            text = [t.strip() for _, t in body]
            for (n, _), cells in zip(body, csv.reader(text), strict=False):
                rows.append((n, [c.strip() for c in cells]))
        elif kind == "list-table":
            current = None
            for n, t in body:
                s = t.strip()
                if s.startswith("* -"):
                    current = (n, [s[3:].strip()])
                    rows.append(current)
                elif s.startswith("- ") and current is not None:
                    current[1].append(s[2:].strip())
                elif s == "-" and current is not None:
                    current[1].append("")
                elif current is not None and current[1]:
                    current[1][-1] += " " + s
        header = rows[0][1] if n_header and rows else []
        tables.append((i + 1, header, rows[n_header:]))
        i = j
    return tables


def tables_of(path):
    """Every typed table of a page: (line, header, rows of (line, cells))."""
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    if Path(path).suffix == ".md":
        return _markdown_tables(lines)
    return _rst_simple_tables(lines) + _rst_grid_tables(lines) + _directive_tables(lines)


def _exempt_column(header):
    h = re.sub(r"[`*_()]", " ", header.lower())
    words = set(re.findall(r"[a-z]+", h))
    return any((p in words) if " " not in p else (p in h)
               for p in PARAMETER_HEADERS + QUOTED_HEADERS)


def _matches(typed, token, values):
    """``typed`` (from ``token``) agrees with a value at the typed precision."""
    percent = token.rstrip().endswith("%")
    digits = token.replace("%", "").strip()
    decimals = len(digits.split(".")[1]) if "." in digits else 0
    half = 0.5 * 10.0 ** -decimals + 1e-9
    candidates = [typed] + ([typed / 100.0] if percent else [])
    for target in candidates:
        h = half if target == typed else half / 100.0
        if decimals == 0 and target == typed:
            if _contains(values, target, 1e-9):
                return True
        elif _contains(values, target, h):
            return True
    return False


def _contains(values, target, tol):
    import bisect

    k = bisect.bisect_left(values, target - tol)
    return k < len(values) and values[k] <= target + tol


#: Units and symbols a figure carries; any other word makes a cell prose, not a figure.
UNITS = {"mm", "cm", "rad", "min", "ms", "mib", "gib", "gflop", "pflop", "days", "fold",
         "folds", "per", "seed", "seeds", "real", "time", "headroom", "and", "the", "of",
         "vs", "at", "to"}


def is_numeric_cell(text):
    """A cell whose content is figures (numbers with units, ranges, ± and one label word)."""
    if not _NUMBER.search(text):
        return False
    words = [w for w in re.findall(r"[A-Za-z]{3,}", _NUMBER.sub(" ", text))
             if w.lower() not in UNITS]
    return len(words) <= 2


def hand_typed_figures(path, values):
    """``(line, column header, figure)`` of every figure in ``path``'s tables no value holds."""
    found = []
    for _, header, rows in tables_of(path):
        for n, cells in rows:
            for col, cell in enumerate(cells):
                name = header[col] if col < len(header) else ""
                if col == 0 or _exempt_column(name):
                    continue
                text = _YEAR.sub(" ", _VERSION.sub(" ", _CODE.sub(" ", cell)))
                if not is_numeric_cell(text):
                    continue
                for m in _NUMBER.finditer(text):
                    value = _parse(m.group(0))
                    if value is not None and not _matches(value, m.group(0), values):
                        found.append((n, name, m.group(0).strip()))
    return found


def _pages():
    docs = ROOT / "docs"
    skip = {"_build", "auto_examples", "generated"}
    pages = [ROOT / "README.md", ROOT / "benchmarks" / "README.md"]
    pages += sorted(p for p in docs.rglob("*") if p.suffix in (".rst", ".md")
                    and not skip & set(p.relative_to(docs).parts)
                    and p.name != "sg_execution_times.rst")  # sphinx-gallery's, generated
    return [p for p in pages if p.exists()]


PAGES = _pages()


@pytest.fixture(scope="module")
def values():
    return result_values()


@pytest.mark.parametrize("page", PAGES, ids=[str(p.relative_to(ROOT)) for p in PAGES])
def test_every_table_figure_comes_from_a_results_file(page, values):
    found = hand_typed_figures(page, values)
    assert not found, (
        f"{page.relative_to(ROOT)}: figures in tables that no file in benchmarks/results/ "
        "holds (line, column, figure): " + "; ".join(f"{n} [{c}] {f}" for n, c, f in found)
        + ". Render the table from the results file its script writes (results-table), or "
          "point to the results page instead of restating the figure.")


def _fixture_results(folder):
    """A results file written by the benchmarks' own writer, as a script would."""
    import sys

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from _common import write_results

    write_results(folder / "fixture.csv",
                  [{"model": "dwell-hgb", "balanced accuracy": "0.695 ± 0.044"}],
                  notes="a fixture of tests/test_figures_are_data.py")
    return result_values(folder)


def test_a_hand_typed_figure_is_flagged(tmp_path):
    """The fixture pages hold figures from their results file and hand-typed ones."""
    values = _fixture_results(tmp_path)
    assert 0.695 in values and 0.044 in values  # the results file is read
    md = hand_typed_figures(FIXTURES / "hand_typed.md", values)
    assert [(c, f) for _, c, f in md] == [("balanced accuracy", "0.731"), ("wall", "33")]
    rst = hand_typed_figures(FIXTURES / "hand_typed.rst", values)
    assert [f for _, _, f in rst] == ["61 %", "0.812", "0.77"]


def test_precision_and_exemptions_of_the_matching():
    values = [0.3752, 0.6949, 7.0]
    assert _matches(0.695, "0.695", values)  # agrees at the typed precision
    assert _matches(0.69, "0.69", values)
    assert not _matches(0.696, "0.696", values)  # one more digit than the value supports
    assert _matches(37.5, "37.5 %", values)  # a percentage of a fraction
    assert _matches(7.0, "7", values) and not _matches(8.0, "8", values)
    assert _exempt_column("seed") and _exempt_column("horizon, s")
    assert _exempt_column("published (source)") and not _exempt_column("balanced accuracy")
    assert is_numeric_cell("0.695 ± 0.044") and is_numeric_cell("7.1 mm/s (9.4 / 5.7)")
    assert is_numeric_cell("28.0 %, 0.82") and is_numeric_cell("median 1.2 s (0.5–3 s)")
    assert not is_numeric_cell("at most 256 members, each under the size limit")


def test_the_scan_reads_every_table_kind():
    """Each parser finds the fixture's tables (a scanner that finds none passes vacuously)."""
    md = tables_of(FIXTURES / "hand_typed.md")
    rst = tables_of(FIXTURES / "hand_typed.rst")
    assert len(md) == 1 and len(md[0][2]) == 3
    assert len(rst) == 3  # a simple table, a list-table, an inline csv-table
    assert sum(len(rows) for _, _, rows in rst) == 4


def test_the_readme_headline_table_is_the_results_file():
    """README.md's generated block equals what benchmarks/readme_table.py renders now."""
    import sys

    sys.path.insert(0, str(ROOT / "benchmarks"))
    import readme_table

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert readme_table.render(text) == text, (
        "README.md's headline or timing table differs from its results files: "
        "run python benchmarks/readme_table.py")


def test_the_readme_block_is_replaced_and_its_markers_required(tmp_path):
    import sys

    sys.path.insert(0, str(ROOT / "benchmarks"))
    import readme_table

    text = f"intro\n{readme_table.BEGIN}\n| old | 0.1 |\n{readme_table.END}\noutro\n"
    new = readme_table.replace_block(text, f"{readme_table.BEGIN}\nnew\n{readme_table.END}")
    assert new == f"intro\n{readme_table.BEGIN}\nnew\n{readme_table.END}\noutro\n"
    with pytest.raises(ValueError, match="exactly one"):
        readme_table.replace_block("no markers", "x")
    # without a results file the block says how to measure, with no figure in it
    block = readme_table.headline_block(tmp_path)
    assert "Not yet measured" in block and not re.search(r"\d\.\d", block)


def test_results_table_renders_the_file_or_says_it_is_not_yet_measured(tmp_path, monkeypatch):
    """docs/_ext/results.py: the table and its provenance; a note naming the command."""
    import sys

    docutils = pytest.importorskip("docutils")
    from docutils.core import publish_doctree
    from docutils.parsers.rst import directives

    sys.path.insert(0, str(ROOT / "docs" / "_ext"))
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import results
    from _common import write_results

    monkeypatch.setattr(results, "RESULTS", tmp_path)
    directives.register_directive("results-table", results.ResultsTable)
    write_results(tmp_path / "here.csv", [{"model": "m", "balanced accuracy": "0.695"}])
    page = (".. results-table:: here.csv\n   :command: python x.py\n\n"
            ".. results-table:: missing.csv\n   :command: python benchmarks/y.py --fast\n")
    tree = publish_doctree(page, settings_overrides={"report_level": 5})
    text = tree.astext()
    assert len(list(tree.findall(docutils.nodes.table))) == 1
    assert "0.695" in text and "Written by" in text  # the file's cells and its provenance
    assert "Not yet measured" in text and "python benchmarks/y.py --fast" in text
    with pytest.raises(Exception, match="inside benchmarks/results"):
        publish_doctree(".. results-table:: ../outside.csv\n   :command: x\n",
                        settings_overrides={"halt_level": 3, "report_level": 5})


def test_a_figure_kept_from_an_earlier_simulator_says_so_on_its_page(tmp_path, monkeypatch):
    """A results file kept from simulator v2 (or an earlier labelling) carries
    ``kept_for_comparison`` in its sidecar, and the docs render it under the table."""
    import sys

    pytest.importorskip("docutils")
    from docutils.core import publish_doctree
    from docutils.parsers.rst import directives

    for sidecar in sorted(RESULTS.glob("*.json")):
        meta = json.loads(sidecar.read_text())
        settings = meta.get("settings") if isinstance(meta.get("settings"), dict) else {}
        if 2 in (settings.get("version"), meta.get("simulator_version")):
            assert meta.get("kept_for_comparison"), f"{sidecar.name}: a v2 figure unmarked"
    sys.path.insert(0, str(ROOT / "docs" / "_ext"))
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import results
    from _common import write_results

    monkeypatch.setattr(results, "RESULTS", tmp_path)
    directives.register_directive("results-table", results.ResultsTable)
    write_results(tmp_path / "old.csv", [{"model": "m", "balanced accuracy": "0.695"}],
                  kept_for_comparison="Measured on simulator v2.")
    text = publish_doctree(".. results-table:: old.csv\n   :command: python x.py\n",
                           settings_overrides={"report_level": 5}).astext()
    assert "Kept for comparison: Measured on simulator v2." in text
    assert "kept_for_comparison" not in text  # not a row of figures
