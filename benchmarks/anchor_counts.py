"""How many anchors the labeller keeps per history on the built-in data.

Run: ``python benchmarks/anchor_counts.py [--histories 0.5 1 2 4] [--seed 0]`` (a few
seconds). Simulates the default data set and, for each history, labels it with
``HorizonLabeller(history=h, random_state=seed)`` and sums ``labeller.summary_``: the
positives kept, those dropped because a movement touches their history, and the valid
negative anchors (every sample that could serve as a negative).

Writes ``--out`` (default ``benchmarks/results/anchor_counts.csv``) and its JSON sidecar.
"""

import argparse
import sys
import warnings
from pathlib import Path

from skcam import HorizonLabeller, simulate_recordings

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import add_out_argument, write_results  # noqa: E402


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--histories", type=float, nargs="+", default=[0.5, 1.0, 2.0, 4.0])
    parser.add_argument("--seed", type=int, default=0)
    add_out_argument(parser, "anchor_counts")
    args = parser.parse_args(argv)
    recs = simulate_recordings(random_state=args.seed)
    simulated = sum(len(r.metadata["camera_movements"]) for r in recs)
    rows = []
    for history in args.histories:
        labeller = HorizonLabeller(history=history, random_state=args.seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            labeller.fit_resample(recs)
        total = {k: sum(s[k] for s in labeller.summary_)
                 for k in ("movements", "positives", "positives_dropped_overlap",
                           "valid_negative_anchors")}
        rows.append({"history, s": f"{history:g}", "movements detected": total["movements"],
                     "positives": total["positives"],
                     "dropped (movement in history)": total["positives_dropped_overlap"],
                     "valid negative anchors": total["valid_negative_anchors"],
                     "valid negatives per positive":
                         f"{total['valid_negative_anchors'] / total['positives']:.0f}"})
        print(rows[-1])
    write_results(args.out, rows, simulated_movements=simulated, seed=args.seed,
                  notes=(f"simulate_recordings(random_state={args.seed}) ({simulated} "
                         "simulated camera movements), HorizonLabeller(history=h, "
                         "random_state=seed).fit_resample, summed over labeller.summary_"))


if __name__ == "__main__":
    main()
