"""What the commands share: the data, key and table options, reading recordings, loading a
model file, results files and the Dask cluster."""

import json
import math
import os
import warnings
from pathlib import Path

#: Environment variable holding the HMAC key of ``skcam fit | predict | stream | info``.
KEY_ENV = "SKCAM_MODEL_KEY"

_TABLES = (".csv", ".parquet")

#: What the reading options default to. The parser's defaults are None, so that a check
#: can tell an option given (and refuse one that cannot act) from one left out.
DEFAULTS = {"manifest": "manifest.csv", "length_unit": "m", "angle_unit": "rad",
            "time_unit": "s"}


# -- options ---------------------------------------------------------------------------------
def add_data_options(parser, *, many=True):
    """The reading options; ``many=False`` (one SOURCE, never a folder): no ``--data``
    and no ``--manifest``."""
    own = parser.add_argument_group("recordings (skcam.io)")
    if many:
        own.add_argument("--data", nargs="+", required=True, metavar="PATH",
                         help="folders of tables with a manifest, ROS 1 .bag files, ROS 2 bag "
                              "folders, or single CSV/Parquet tables")
        own.add_argument("--manifest", metavar="FILE", default=None,
                         help="manifest of a folder, relative to it or absolute (default "
                              "manifest.csv)")
    add_table_options(own)
    own.add_argument("--arms", nargs="+", default=None, metavar="ARM",
                     help="instrument arms of ROS bags (default PSM1 PSM2 for fit; the "
                          "model's arms PSM1 ... PSMn for predict and stream)")


def add_key(parser):
    parser.add_argument("--key", default=None,
                        help=f"HMAC key to sign or verify the model file (default: the "
                             f"environment variable {KEY_ENV})")


def add_table_options(group):
    """How recording tables are read (skcam.io.read_folder / read_table): the options
    ``skcam study --data`` and ``skcam fit/predict --data`` share."""
    group.add_argument("--column-map", metavar="JSON",
                       help='file column -> channel, e.g. \'{"PSM1_X": "psm1_x"}\'')
    group.add_argument("--length-unit", choices=("m", "cm", "mm"), default=None,
                       help="unit of the position columns (default m)")
    group.add_argument("--angle-unit", choices=("rad", "deg"), default=None,
                       help="unit of the gripper angle (default rad)")
    group.add_argument("--time-unit", choices=("s", "ms", "us", "ns"), default=None,
                       help="unit of the time column (default s)")
    group.add_argument("--fs", type=float, default=None,
                       help="sampling rate in Hz (default: the manifest's or each file's)")


def given(args, *names):
    """The options among ``names`` (attribute names) given on the command line."""
    return [f"--{n.replace('_', '-')}" for n in names
            if getattr(args, n, None) not in (None, False)]


def setting(args, name):
    """An option's value, or its default (:data:`DEFAULTS`) where it was left out."""
    value = getattr(args, name, None)
    return DEFAULTS[name] if value is None else value


def table_units(args):
    return {n: setting(args, n) for n in ("length_unit", "angle_unit", "time_unit")}


def positive(name, value, *, integer=False, allow_zero=False):
    ok = value >= 0 if allow_zero else value > 0
    if not ok or not math.isfinite(value) or integer and value != int(value):
        kind = "integer" if integer else "number"
        raise ValueError(f"{name} must be a {'non-negative' if allow_zero else 'positive'} "
                         f"{kind}; got {value}.")


def say_for(args):
    """``print`` with flush, or nothing under ``--quiet``."""
    return (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))


# -- your recordings: reading, checked before any work ---------------------------------------
def source_kind(path):
    """``"folder"`` (tables + manifest), ``"bag"`` (ROS 1 file or ROS 2 folder), ``"table"``."""
    path = Path(path)
    if path.is_dir():
        return "bag" if (path / "metadata.yaml").is_file() else "folder"
    if path.is_file():
        if path.suffix.lower() == ".bag":
            return "bag"
        if path.suffix.lower() in _TABLES:
            return "table"
        raise ValueError(f"--data {str(path)!r}: not a folder, a ROS bag (.bag, or a ROS 2 "
                         "bag folder with metadata.yaml) or a table (.csv, .parquet).")
    raise ValueError(f"--data {str(path)!r} does not exist.")


def column_map(text):
    if text is None:
        return None
    try:
        mapping = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"--column-map is not valid JSON ({exc.msg}).") from None
    if not isinstance(mapping, dict) or not all(
            isinstance(k, str) and isinstance(v, str) for k, v in mapping.items()):
        raise ValueError("--column-map must be a JSON object of file column names to "
                         'channel names, e.g. \'{"PSM1_X": "psm1_x"}\'.')
    return mapping


def check_sources(args, kinds, where="--data"):
    """Refuse the reading options that cannot act on these kinds of source."""
    if "folder" not in kinds and given(args, "manifest"):
        raise ValueError(f"--manifest names the manifest of a folder of tables; {where} "
                         "has no folder.")
    if "bag" not in kinds and given(args, "arms"):
        raise ValueError(f"--arms names the instrument arms of a ROS bag; {where} has no "
                         "bag (a table names its arms by its columns: --column-map).")
    if set(kinds) == {"bag"}:
        table_only = given(args, "column_map", "length_unit", "angle_unit", "time_unit")
        if table_only:
            raise ValueError(f"{', '.join(table_only)}: how a table is read; {where} is "
                             "only ROS bags, whose messages name their fields and carry SI "
                             "units and their own time stamps.")


def check_data(args, *, need_surgeons):
    """The kinds of ``--data`` sources; ValueError naming a missing surgeon column or an
    option that cannot act on them."""
    from ..io import read_manifest

    if args.fs is not None and not 0 < args.fs <= 1e5:
        raise ValueError(f"--fs must be a sampling rate in Hz; got {args.fs}.")
    kinds = [source_kind(path) for path in args.data]
    check_sources(args, kinds)
    for path, kind in zip(args.data, kinds, strict=True):
        if kind == "folder":
            manifest = Path(setting(args, "manifest"))
            manifest = manifest if manifest.is_absolute() else Path(path) / manifest
            if not manifest.is_file():
                raise ValueError(f"--data {path!r}: no manifest {str(manifest)!r} (columns "
                                 "file, surgeon, expertise, task; --manifest names another).")
            rows = read_manifest(manifest)
            if need_surgeons and not all("surgeon" in row for row in rows):
                missing = [row["file"] for row in rows if "surgeon" not in row][:3]
                raise ValueError(
                    f"--data {path!r}: the manifest {str(manifest)!r} has no 'surgeon' column "
                    f"(or empty cells, e.g. for {missing}): grouping by surgeon needs it. "
                    "Add it, or pass --groups recording.")
        elif need_surgeons:
            raise ValueError(f"--data {path!r}: a {'ROS bag' if kind == 'bag' else 'single table'}"
                             " carries no surgeon, and grouping by surgeon needs one; put "
                             "tables in a folder with a manifest 'surgeon' column, or pass "
                             "--groups recording.")
    return kinds


def read_data(args, kinds, mapping=None, say=None):
    """Recordings of every ``--data`` source, through :mod:`skcam.io`."""
    from ..io import read_folder, read_rosbag, read_table

    units = table_units(args)
    recordings = []
    for path, kind in zip(args.data, kinds, strict=True):
        if kind == "folder":
            recs = read_folder(path, manifest=setting(args, "manifest"), column_map=mapping,
                               fs=args.fs, **units)
        elif kind == "bag":
            arms = getattr(args, "arms", None) or ("PSM1", "PSM2")
            recs = read_rosbag(path, fs=args.fs, arms=tuple(arms))
        else:
            recs = read_table(path, column_map=mapping, fs=args.fs, **units)
        recordings.extend(recs)
    names = [r.name for r in recordings]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"Recording names must be unique across --data; repeated: {dup}.")
    if say is not None:
        minutes = sum(r.duration for r in recordings) / 60
        say(f"Read {len(recordings)} recordings ({minutes:.1f} min; surgeons "
            f"{', '.join(sorted({r.surgeon for r in recordings}))}) from "
            f"{', '.join(map(str, args.data))}.")
    return recordings


# -- model files -----------------------------------------------------------------------------
def model_key(args):
    """The HMAC key: ``--key``, else the environment variable, else None."""
    from ..persistence import MIN_KEY_BYTES

    key = args.key if args.key is not None else os.environ.get(KEY_ENV) or None
    if key is not None and len(key.encode("utf-8")) < MIN_KEY_BYTES:
        raise ValueError(f"--key (or {KEY_ENV}) must be at least {MIN_KEY_BYTES} bytes "
                         "(e.g. python -c 'import secrets; print(secrets.token_hex(16))').")
    return key


def model_file(args):
    """The model file ``args.model`` names (it must exist) and the key to check it with."""
    path = Path(args.model)
    if not path.is_file():
        raise ValueError(f"No model file at {args.model!r}.")
    return path, model_key(args)


def load_model(args):
    """The model file and its key; a signed file loaded without its key is said so."""
    import sys

    from ..workflow import load_camera_model

    path, key = model_file(args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = load_camera_model(path, key=key)
    for w in caught:  # the loader's own words name its API (load_model's key): ours, once
        if key is None and "is signed; pass its key" in str(w.message):
            print(f"skcam: note: {args.model} is signed, but no key was given: its "
                  f"signature is not verified (pass --key or set {KEY_ENV}).",
                  file=sys.stderr, flush=True)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return model, key


def model_arms(args, model):
    """Without ``--arms``, a bag is read with the arms the model was trained on."""
    if args.arms is None:
        first = model.pipeline[0] if hasattr(model.pipeline, "steps") else model.pipeline
        n_arms = int(getattr(first, "n_channels_in_", 8)) // 4
        args.arms = [f"PSM{i + 1}" for i in range(n_arms)]


# -- results files ---------------------------------------------------------------------------
def results_header(argv):
    """Command, versions, machine and date of a results file."""
    import datetime
    import platform

    from ..utils import library_versions

    return {"command": "skcam " + " ".join(argv), "versions": library_versions(),
            "machine": {"platform": platform.platform(), "processor": platform.machine(),
                        "cpus": os.cpu_count()},
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}


def write_results(path, argv, comparison):
    """The comparison as JSON (with command, versions, machine, date) and as a CSV table."""
    import csv

    path = Path(path)
    data = {**results_header(argv), **comparison.to_dict()}
    path.write_text(json.dumps(data, indent=1, allow_nan=False))
    rates = [format(r, "g") for r in comparison.rates]

    def cell(value, spec=".3f"):
        return "" if value is None or isinstance(value, float) and not math.isfinite(
            value) else format(value, spec)

    with open(path.with_suffix(".csv"), "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(["model", "accuracy", "± se", "TPR", "TNR",
                         *[f"recall @{r}/min" for r in rates], "policy FA/min held out",
                         "policy recall"])
        for row in comparison.rows:
            policy = row.get("policy") or {}
            writer.writerow([row["model"], cell(row["accuracy"]), cell(row["accuracy_se"]),
                             cell(row["tpr"]), cell(row["tnr"]),
                             *[cell(row["recall"].get(r)) for r in rates],
                             cell(policy.get("false_alarms_per_minute"), ".2f"),
                             cell(policy.get("recall"))])


def print_results(path):
    print(f"Results: {path} and {Path(path).with_suffix('.csv')}")


# -- a Dask cluster --------------------------------------------------------------------------
def _dask_client(address):
    """A ``distributed.Client`` on an existing scheduler, for joblib's dask backend."""
    from ..utils import import_optional

    distributed = import_optional("distributed", "dask", purpose="--dask ADDRESS")
    try:
        return distributed.Client(address, timeout=5)
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"--dask {address!r}: cannot reach the scheduler ({exc}).") from exc


def on_cluster(address):
    """A context: joblib runs on the Dask cluster at ``address`` (or locally when None)."""
    import contextlib

    import joblib

    if address is None:
        return contextlib.nullcontext()
    stack = contextlib.ExitStack()
    client = stack.enter_context(_dask_client(address))
    stack.enter_context(joblib.parallel_config(backend="dask"))
    stack.client = client
    return stack
