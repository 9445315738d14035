"""``skcam study``: the paper's study as resumable cells, written to a report folder."""

from pathlib import Path

from ._common import add_table_options, column_map, given, on_cluster, setting, table_units

#: Seconds ``--dry-run`` times the networks for, without ``--calibration-seconds``.
CALIBRATION_SECONDS = 5.0

# Valid reST as well as plain text: sphinx-argparse parses the epilog as reST on the CLI
# page, so each preset and experiment is a definition list item (its name on its own
# line; issue 28: the names padded beside their text had made a broken list).
EPILOG = """\
presets:
  quick
      a smoke run: every experiment on tiny simulated data (4 surgeons, 2 min a task),
      2 seeds, ensembles of 2 tiny LSTMs, 2 grouped folds; minutes on 2 cores. It
      checks that the study runs and the report builds: its figures are noise.
  standard
      every experiment at a small scale on the default simulated data set: 2 seeds,
      ensembles of 5 small one-layer LSTMs, 3 folds grouped by surgeon; tens of minutes
      on 2 cores. Its report lists how it departs from the paper.
  paper
      the paper's study: 10 seeds, 7 grouped folds, the nine architectures
      (ensemble-size curve to 30 members), a halving search over the paper's grid, and
      the paper's final network (LSTMClassifier.paper()) in the horizon, ablation,
      under-sampling, baseline and protocol experiments. Days on a CPU.

Estimate any preset's time first with --dry-run (with --n-jobs, the wall time).

seeds:
  --seed seeds the labeller and the simulated data; each preset repeats every cell
  over its own seeds (quick and standard: 0 1, paper: 0..9), which seed the splits
  and networks.

experiments (--experiments, default: all of the preset's):
{experiments}

data:
  without --data the study runs on the built-in simulator's data set; with --data
  it reads a folder of recordings (skcam.io.read_folder: CSV/Parquet tables and a
  manifest). The protocol and leak experiments, the model comparison's negative
  control (coupling 0) and the event level (online: its ceiling needs the simulator's
  true decision intensity) always simulate (they need a known coupling between the
  instruments and the camera). The simulator is version 3 (surgeons with traits;
  the report shows the population ceiling beside the oracle's); --simulator-version 2
  runs the earlier simulator, kept to reproduce figures measured on it.

Results go to --out: runs.csv (the rows of each cell, appended as cells finish, so a
rerun resumes), report.md and figures (PNG at 300 dpi and SVG).
"""


def _experiment_help():
    import textwrap

    try:
        from ..study import EXPERIMENTS
    except ImportError:  # pragma: no cover - without the study extra
        return "  (install skcam[study] to list them)"

    lines = []
    for name, exp in EXPERIMENTS.items():  # a definition list item each (see EPILOG)
        lines.append(f"  {name}")
        lines += ["      " + t for t in textwrap.wrap(exp.help or exp.title, width=80)]
    return "\n".join(lines)


def add_parser(sub, parents):
    import argparse

    p_study = sub.add_parser(
        "study", help="the paper's study, written to a report folder", parents=parents,
        description="Run the paper's study as resumable cells and write a report.",
        epilog=EPILOG.format(experiments=_experiment_help()),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p_study.add_argument("--preset", choices=("quick", "standard", "paper"), default="quick",
                         help="what the study runs (see below; default quick)")
    p_study.add_argument("--out", default="skcam-report", help="report folder")
    p_study.add_argument("--n-jobs", type=int, default=1,
                         help="cells run in parallel (default 1)")
    p_study.add_argument("--dask", metavar="ADDRESS", default=None,
                         help="run the cells on the Dask cluster whose scheduler is at "
                              "ADDRESS (e.g. tcp://10.0.0.5:8786; needs skcam[dask])")
    p_study.add_argument("--seed", type=int, default=0,
                         help="seeds the labeller and the simulated data (default 0)")
    p_study.add_argument("--simulator-version", type=int, choices=(2, 3), default=3,
                         help="version of the built-in simulator (default 3: surgeons with "
                              "traits, and the population ceiling beside the oracle's; 2: "
                              "the earlier simulator; see the simulator page)")
    p_study.add_argument("--no-resume", action="store_true",
                         help="start again instead of skipping cells already in runs.csv")
    p_study.add_argument("--experiments", nargs="+", default=None, metavar="NAME",
                         help="run only these experiments (see below)")
    p_study.add_argument("--dry-run", action="store_true",
                         help="list the cells, their networks and estimated cost; train "
                              "nothing")
    p_study.add_argument("--quiet", action="store_true", help="no progress output")
    gpu = p_study.add_argument_group("device (see the GPU page of the user guide)")
    gpu.add_argument("--device", choices=("auto", "cpu", "cuda"), default="cpu",
                     help="torch device of every LSTM (default cpu; auto: CUDA when "
                          "available)")
    gpu.add_argument("--member-training", choices=("sequential", "batched"),
                     default="sequential",
                     help="train each ensemble's members one after another or as one "
                          "batched network (meant for GPUs; default sequential)")
    gpu.add_argument("--precision", choices=("float32", "bfloat16", "float16", "auto"),
                     default="float32",
                     help="LSTM compute precision (default float32; float16 needs CUDA, "
                          "bfloat16 a GPU or a CPU with native bfloat16; auto: the best "
                          "the device has)")
    gpu.add_argument("--no-calibration", action="store_true",
                     help="with --dry-run, cost the cells at the fixed development-CPU "
                          "rate instead of timing the networks on the device first")
    gpu.add_argument("--calibration-seconds", type=float, default=None, metavar="S",
                     help="with --dry-run, seconds to spend timing the networks (a "
                          "target; default 5)")
    own = p_study.add_argument_group("your own recordings (skcam.io.read_folder)")
    own.add_argument("--data", metavar="FOLDER", help="folder of recording tables")
    own.add_argument("--manifest", metavar="FILE", default=None,
                     help="manifest, relative to FOLDER or absolute (default manifest.csv)")
    add_table_options(own)
    return p_study


def check_args(args):
    """Every argument of ``skcam study`` checked before any work; ValueError if wrong."""
    from ..study import EXPERIMENTS

    if args.n_jobs == 0 or args.n_jobs < -1:
        raise ValueError(f"--n-jobs must be a positive number or -1; got {args.n_jobs}.")
    if args.seed < 0:
        raise ValueError(f"--seed must be a non-negative integer; got {args.seed}.")
    if args.experiments is not None:
        unknown = [e for e in args.experiments if e not in EXPERIMENTS]
        if unknown:
            raise ValueError(f"Unknown experiments {unknown}; choose from "
                             f"{', '.join(EXPERIMENTS)}.")
    if args.device == "cuda" and not _cuda_available():
        raise ValueError("--device cuda: torch finds no CUDA device here "
                         "(torch.cuda.is_available() is False); use --device auto or cpu.")
    from ..nn import resolve_device, resolve_precision

    try:  # the rule every LSTM applies at fit, on this machine's device
        resolve_precision(args.precision, resolve_device(args.device))
    except ValueError as exc:
        raise ValueError(f"--precision {args.precision}: {exc}") from None
    timing = given(args, "no_calibration", "calibration_seconds")
    if timing and not args.dry_run:
        raise ValueError(f"{', '.join(timing)}: how --dry-run costs the cells; without "
                         "--dry-run nothing is costed. Add --dry-run, or leave "
                         f"{'them' if len(timing) > 1 else 'it'} out.")
    if len(timing) == 2:
        raise ValueError("--no-calibration costs the cells without timing the networks, "
                         "--calibration-seconds says how long to time them: pass one.")
    if args.dry_run and given(args, "dask", "no_resume"):
        raise ValueError(f"{', '.join(given(args, 'dask', 'no_resume'))}: how the cells run; "
                         "--dry-run runs none.")
    if args.calibration_seconds is not None and not 0 < args.calibration_seconds <= 3600:
        raise ValueError(f"--calibration-seconds must be in (0, 3600]; got "
                         f"{args.calibration_seconds}.")
    if args.fs is not None and not 0 < args.fs <= 1e5:
        raise ValueError(f"--fs must be a sampling rate in Hz; got {args.fs}.")
    mapping = column_map(args.column_map)
    if args.data is None:
        own = given(args, "manifest", "column_map", "length_unit", "angle_unit", "time_unit",
                    "fs")
        if own:
            raise ValueError(f"{', '.join(own)} {'needs' if len(own) == 1 else 'need'} "
                             "--data FOLDER: without it the study simulates its data.")
        return mapping
    folder = Path(args.data)
    if not folder.is_dir():
        raise ValueError(f"--data {args.data!r} is not a folder.")
    manifest = Path(setting(args, "manifest"))
    manifest = manifest if manifest.is_absolute() else folder / manifest
    if not manifest.is_file():
        raise ValueError(f"--manifest {str(manifest)!r} does not exist.")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {args.out!r} exists and is not a folder.")
    return mapping


def _cuda_available():
    import torch

    return torch.cuda.is_available()


def run(args, argv):
    from ..study import PRESETS, Throughput, calibrate, dry_run, format_plan, run_study

    mapping = check_args(args)
    config = PRESETS[args.preset]
    config = config.replace(device=args.device, precision=args.precision,
                            member_training=args.member_training,
                            simulator={**config.simulator, "version": args.simulator_version})
    recordings = None
    if args.data is not None:
        from ..io import read_folder

        recordings = read_folder(args.data, manifest=setting(args, "manifest"),
                                 column_map=mapping, fs=args.fs, **table_units(args))
        if not args.quiet:
            print(f"Read {len(recordings)} recordings from {args.data}.", flush=True)
    if args.dry_run:
        if args.no_calibration:
            throughput = Throughput.nominal(config)
        else:
            seconds = (CALIBRATION_SECONDS if args.calibration_seconds is None
                       else args.calibration_seconds)
            if not args.quiet:
                print(f"Timing the study's networks on {args.device} for about "
                      f"{seconds:g} s...", flush=True)
            throughput = calibrate(config, budget=seconds)
        plan = dry_run(config=config, experiments=args.experiments, recordings=recordings,
                       random_state=args.seed, throughput=throughput)
        print(format_plan(plan, throughput, n_jobs=args.n_jobs))
        return
    with on_cluster(args.dask):
        run_study(recordings, config=config, out_dir=args.out,
                  n_jobs=-1 if args.dask and args.n_jobs == 1 else args.n_jobs,
                  random_state=args.seed, resume=not args.no_resume,
                  experiments=args.experiments, verbose=0 if args.quiet else 1)
    print(f"Report: {Path(args.out) / 'report.md'}")
