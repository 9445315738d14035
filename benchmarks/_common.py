"""Shared code of the benchmark scripts: the results writer, the matmul peak, LSTM FLOP counts."""

import csv
import datetime
import json
import math
import os
import shlex
import sys
import time
from pathlib import Path

import torch


def matmul_peak(n_threads, n=2048, repeat=5):
    """Best GFLOP/s of a float32 n x n matmul with ``n_threads`` torch threads."""
    previous = torch.get_num_threads()
    torch.set_num_threads(n_threads)
    try:
        a, b = torch.randn(n, n), torch.randn(n, n)
        a @ b
        best = math.inf
        for _ in range(repeat):
            start = time.perf_counter()
            a @ b
            best = min(best, time.perf_counter() - start)
    finally:
        torch.set_num_threads(previous)
    return 2 * n**3 / best / 1e9


def forward_flops(n_channels, hidden_sizes, n_timesteps, n_classes=2):
    """Multiply-add FLOPs of one window through the LSTM layers and the head."""
    flops, width = 0, n_channels
    for h in hidden_sizes:
        flops += 2 * 4 * h * (width + h) * n_timesteps
        width = h
    return flops + 2 * width * n_classes


# -- results files: every measured figure is written once, here, by the script that measured it

#: The repository's results folder: the docs' results pages and the README's headline
#: table are rendered from the files in it (DESIGN.md section 9, "Figures are data").
RESULTS = Path(__file__).resolve().parent / "results"


def add_out_argument(parser, name):
    """``--out PATH``: the CSV a script writes (default ``benchmarks/results/<name>.csv``)."""
    parser.add_argument("--out", type=Path, default=RESULTS / f"{name}.csv",
                        help=f"results CSV, beside a JSON sidecar of the same name "
                             f"(default: benchmarks/results/{name}.csv)")


def provenance():
    """Command, versions, machine and date of this run, as plain data."""
    import platform

    import numpy as np
    import sklearn

    import skcam

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = [round(v, 2) for v in os.getloadavg()]
    except OSError:
        load = None
    gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else None
    script = Path(sys.argv[0])
    try:
        script = script.resolve().relative_to(Path.cwd())
    except ValueError:
        pass
    return {
        "command": shlex.join(["python", str(script), *sys.argv[1:]]),
        "source": _source(Path(skcam.__file__).resolve().parents[1]),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "versions": {"skcam": skcam.__version__, "torch": torch.__version__,
                     "sklearn": sklearn.__version__, "numpy": np.__version__,
                     "python": platform.python_version()},
        "machine": {"cpu": cpu, "cores": os.cpu_count(), "load_average_1_5_15": load,
                    # the instruction set torch's kernels run (AVX2, AVX512...): figures
                    # from training differ slightly between them
                    "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
                    "gpu": gpu, "platform": platform.platform()},
    }


def _source(repo):
    """The git commit of the skcam that ran (and whether its tree had local changes)."""
    import subprocess

    try:
        commit = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], check=True,
                                capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(repo), "status", "--porcelain", "--",
                                "skcam"], check=True, capture_output=True, text=True,
                               timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return {"skcam_path": str(repo), "commit": None, "local_changes": None}
    return {"skcam_path": str(repo), "commit": commit, "local_changes": bool(dirty)}


def write_results(path, rows, *, notes=None, **meta):
    """Write ``rows`` (dicts with the same keys) to the CSV ``path`` and its JSON sidecar.

    The CSV holds the table as the docs render it (its header is the first row); the
    sidecar ``path.with_suffix(".json")`` holds :func:`provenance`, the columns,
    ``notes`` (what the rows are, in words) and any other keyword as plain data.
    Returns the CSV's path.
    """
    path = Path(path)
    if not rows:
        raise ValueError(f"no rows to write to {path}")
    columns = list(rows[0])
    for row in rows:
        if list(row) != columns:
            raise ValueError(f"rows for {path} have different columns: {list(row)} vs {columns}")
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns, lineterminator="\n")
        writer.writeheader()
        writer.writerows({k: _cell(v) for k, v in row.items()} for row in rows)
    sidecar = {**provenance(), "columns": columns, "notes": notes, **meta}
    path.with_suffix(".json").write_text(json.dumps(sidecar, indent=2, default=_plain) + "\n")
    print(f"results: {path} (+ {path.with_suffix('.json').name})", flush=True)
    return path


def fmt(value, digits=3):
    """A figure as the tables show it: ``digits`` decimals, '' for None or NaN."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    return f"{value:.{digits}f}"


def msd(values, digits=3):
    """``'mean ± sd'`` of ``values`` (sample sd), as the tables show it.

    No-break spaces around ``±``, so that a rendered table never splits the pair.
    """
    import numpy as np

    values = np.asarray(values, dtype=float)
    if values.size < 2:
        return fmt(float(values.mean()) if values.size else None, digits)
    return f"{values.mean():.{digits}f}\u00a0±\u00a0{values.std(ddof=1):.{digits}f}"


def _cell(value):
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return "" if value is None else value


def _plain(value):
    if hasattr(value, "tolist"):
        return value.tolist()
    return str(value)


class LongTable:
    """A results table in long form, one measured figure a row: part, measurement, value, unit.

    For scripts whose figures do not form one rectangle (per-part timings, ratios): each
    ``add`` sits beside the ``print`` of the same figure, and ``write`` hands the rows to
    :func:`write_results`.
    """

    def __init__(self):
        self.rows = []

    def add(self, part, measurement, value, unit="", digits=3):
        """Record ``value`` (a float: ``digits`` decimals; else as given)."""
        text = fmt(value, digits) if isinstance(value, float) else str(value)
        self.rows.append({"part": part, "measurement": measurement, "value": text,
                          "unit": unit})

    def write(self, path, **meta):
        """Write the rows (see :func:`write_results`); nothing when no row was added."""
        return write_results(path, self.rows, **meta) if self.rows else None


# -- JIGSAWS levels: one per surgeon

#: The levels a meta file gives (JIGSAWS's self-reported skill).
LEVELS = ("expert", "intermediate", "novice")


def surgeon_levels(recordings):
    """Each surgeon's level, from the levels their recordings carry (their meta entries).

    JIGSAWS gives one self-reported level per surgeon; a trial missing from the meta
    files (``expertise="unknown"``) takes its surgeon's level from the surgeon's other
    trials. A surgeon with no known level at all maps to None; a surgeon whose trials
    carry two levels is an error naming the surgeon.
    """
    known = {}
    for rec in recordings:
        known.setdefault(rec.surgeon, set())
        if rec.expertise in LEVELS:
            known[rec.surgeon].add(rec.expertise)
    conflicts = {s: sorted(levels) for s, levels in known.items() if len(levels) > 1}
    if conflicts:
        raise ValueError(f"surgeons whose trials carry two levels in the meta files: "
                         f"{conflicts}; JIGSAWS gives one level per surgeon.")
    return {s: next(iter(levels)) if levels else None for s, levels in sorted(known.items())}


def with_levels(recordings, levels):
    """The recordings with ``expertise`` set from ``levels`` (surgeon to level)."""
    from dataclasses import replace

    return [replace(rec, expertise=levels[rec.surgeon], metadata=dict(rec.metadata))
            for rec in recordings]
