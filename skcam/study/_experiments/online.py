"""The event level: alarms on held-out surgeons' whole recordings."""

import json
import time

import numpy as np

from ..._factory import camera_model_names
from .._figures import label
from .._registry import Experiment
from .._report import msd
from ._common import (
    pipeline,
    scenario,
)

#: The online experiment's default models: the tracking rule (streamed) and two cheap
#: window models of the factory; the paper preset adds the LSTMs.
ONLINE_MODELS = ("tracking", "features-logreg", "best")
#: False alarms per minute of non-moving time at which recall is read.
ONLINE_RATES = (0.5, 1.0, 2.0)
# The operating curves are stored on this grid of false-alarm rates (per minute) for the
# figure (recall_at of the curve at each point: its envelope).
_RATE_GRID = np.round(np.arange(0.0, 2.0001, 0.05), 2)
#: The ceilings' rows (model column) and their labels in the table: the oracle's, and
#: the population's where the data carry it (simulator version 3).
_CEILINGS = {"ceiling": "**event-level ceiling**",
             "population ceiling": "**event-level population ceiling**"}
# Measured CPU seconds of one cell of the default data set (7 surgeons x 2 tasks x 10
# min) on one core of the development machine (the standard preset's cell: 28 s in all,
# shared machine at load 9; benchmarks/time_study.py --preset standard --cells 1):
# simulation, labelling and the event-level ceiling, then each model's fit and streaming
# over the 6 validation and held-out recordings (the paper preset's LSTMs: one cell
# beside other jobs, 90 s in all); 60 s for a model not measured. The dry run scales the
# share _ONLINE_FIXED of them by nothing, the rest by the recorded minutes: the quick
# preset's cells (11 % of the minutes) took 4.4 CPU s each (--cells 0).
_ONLINE_FIXED = 0.05
_ONLINE_SECONDS = {"data": 6.5, "tracking": 2.4, "features-logreg": 6.5, "best": 13.0,
                   "lstm-ensemble": 22.0, "streaming-lstm": 28.0}


def online_split(recordings):
    """Train / validation / held-out recordings by surgeon, for the event-level comparisons.

    The last two surgeons (sorted by name) are held out, the one before validates (an
    alarm policy is fitted there), the others train. Used by the study's ``online``
    experiment and ``benchmarks/bench_online.py``.

    Parameters
    ----------
    recordings : list of Recording
        From at least 4 surgeons.

    Returns
    -------
    train, validation, held_out : list of Recording

    Examples
    --------
    >>> from skcam.datasets import simulate_recordings
    >>> from skcam.study import online_split
    >>> recs = simulate_recordings(n_experts=2, n_novices=2, duration=60.0, random_state=0)
    >>> [sorted({r.surgeon for r in part}) for part in online_split(recs)]
    [['E1'], ['E2'], ['N1', 'N2']]
    """
    surgeons = sorted({r.surgeon for r in recordings})
    if len(surgeons) < 4:
        raise ValueError(f"The online experiment holds out 2 surgeons, validates on 1 and "
                         f"trains on the others: it needs at least 4 surgeons; the "
                         f"recordings have {len(surgeons)}.")
    held_out, validation = set(surgeons[-2:]), {surgeons[-3]}
    return ([r for r in recordings if r.surgeon not in held_out | validation],
            [r for r in recordings if r.surgeon in validation],
            [r for r in recordings if r.surgeon in held_out])


def _rate_key(rate):
    return f"{float(rate):g}"


def _model_label(model):
    """A model's readable name; "best" with the name it stands for."""
    import re

    if model == "best":
        found = re.search(r"'([^']+)'", camera_model_names()["best"])
        return f"best ({found.group(1)})" if found else "best"
    return label(model)


class Online(Experiment):
    name = "online"
    title = "Event level"
    help = ("event level on held-out surgeons' whole recordings: each model streamed (a "
            "tick every 5 samples), the share of camera movements anticipated 0.25-1 s ahead at "
            "0.5, 1 and 2 false alarms per minute, beside the event-level ceiling "
            "(skcam.metrics.event_ceiling) and random alarms, at coupling 1 and 0")
    #: ``models``: study pipeline names (the factory's or the study's own, see
    #: :func:`pipeline`); ``couplings``: None is the preset's; ``horizon``: the
    #: labeller's horizon the window models are trained at (s); ``hop``: samples between
    #: ticks; ``refractory`` / ``movement_refractory``: seconds without alarm after an
    #: alarm / a movement; ``policy_rate``: the false-alarm rate an ``AlarmPolicy`` is
    #: fitted to on the validation surgeon; ``new_data``: each seed simulates new
    #: recordings (else every seed shares seed 0's and varies only the models).
    defaults = {"models": ONLINE_MODELS, "couplings": None, "rates": ONLINE_RATES,
                "lead_window": (0.25, 1.0), "horizon": 0.5, "hop": 5, "refractory": 2.0,
                "movement_refractory": 1.0, "policy_rate": 1.0, "new_data": True}

    def cells(self, config):
        p = self.params(config)
        couplings = sorted(p["couplings"] if p["couplings"] is not None else config.couplings,
                           reverse=True)
        return [{"coupling": float(c), "seed": s} for s in config.seeds for c in couplings]

    def describe(self, cell, config, sizes=None):
        import inspect

        from ...datasets import simulate_recordings

        p = self.params(config)
        sim = {k: v.default for k, v in inspect.signature(
            simulate_recordings).parameters.items()}
        sim.update(config.simulator)
        share = (sim["n_experts"] + sim["n_novices"]) * len(sim["tasks"]) * sim[
            "duration"] / (7 * 2 * 600.0)
        # a part of each cost does not shrink with the data (fits' and streams' set-up)
        seconds = (_ONLINE_FIXED + (1 - _ONLINE_FIXED) * share) * (
            _ONLINE_SECONDS["data"] + sum(_ONLINE_SECONDS.get(m, 60.0) for m in p["models"]))
        return "streamed: " + ", ".join(_model_label(m) for m in p["models"]), seconds

    def data(self, cell, store):
        seed = cell["seed"] if self.params(store.config)["new_data"] else 0
        return store.recordings_for(cell["coupling"], data_seed=seed)

    def run(self, cell, data, config):  # the runner limits each cell to one thread
        from ...labelling import HorizonLabeller
        from ...metrics import (
            event_ceiling,
            event_curve,
            hull_recall,
            rate_matched_alarm_recall,
            recall_at,
        )
        from ...online import AlarmPolicy, StreamingPredictor, recording_traces

        p = self.params(config)
        rates, lead = tuple(p["rates"]), tuple(p["lead_window"])
        rules = dict(refractory=p["refractory"], movement_refractory=p["movement_refractory"])
        train, validation, held_out = online_split(list(data))
        fs = float(held_out[0].fs)
        moves = {r.name: np.asarray(r.metadata["camera_movements"]) for r in data}
        lab = HorizonLabeller(horizon=p["horizon"], history=config.history,
                              negatives_per_positive=config.negatives_per_positive,
                              movements="metadata", random_state=cell["seed"])
        X, y, _ = lab.fit_resample(train)

        def curve_detail(curve):
            return {"recall": {_rate_key(r): float(recall_at(curve, r)) for r in rates},
                    "area": float(curve.area), "n_onsets": int(curve.n_onsets),
                    "grid": [float(recall_at(curve, r)) for r in _RATE_GRID]}

        common = {**cell, "voting": "", "n_members": "", "accuracy": float("nan"),
                  "n_test_pos": None, "horizon": p["horizon"], "onsets": "exact"}
        rows, starts, ticks = [], set(), None
        for model in p["models"]:
            t0 = time.perf_counter()
            pipe = pipeline(model, config, cell["seed"], duration=config.duration,
                            fs=fs).fit(X, y)
            fit_seconds = time.perf_counter() - t0
            stream = StreamingPredictor(pipe, hop=p["hop"], n_threads=1)
            if stream.n_history_ % p["hop"]:
                raise ValueError(f"The history ({stream.n_history_} samples) must be a "
                                 f"multiple of hop={p['hop']} (the ceiling's ticks).")
            starts.add(stream.n_history_)
            t0 = time.perf_counter()
            test = recording_traces(stream, held_out, movements=moves)
            val = recording_traces(stream, validation, movements=moves)
            stream_seconds = time.perf_counter() - t0
            ticks = test  # every model on the same ticks (checked below)
            curve = event_curve(test, lead_window=lead, **rules)
            # the same rules, but a run above the threshold alarms again once the
            # refractory period is over; the upper hull of both rules' points is read on
            # the ceiling's terms (it is a hull over alarm plans)
            rearmed = event_curve(test, lead_window=lead, rearm="refractory", **rules)
            policy = AlarmPolicy(target_rate=p["policy_rate"], lead_window=lead,
                                 **rules).fit(val)
            deployed = policy.score(test)
            detail = {**curve_detail(curve), "stream_seconds": round(stream_seconds, 2),
                      "hull": {_rate_key(r): hull_recall([curve, rearmed], r) for r in rates},
                      "policy": {"target_rate": p["policy_rate"],
                                 "recall": float(deployed.detection_rate),
                                 "false_alarms_per_minute":
                                     float(deployed.false_alarms_per_minute)},
                      "non_moving_minutes": float(curve.non_moving_minutes)}
            rows.append({**common, "model": model, "duration": config.duration,
                         "n_test_pos": int(curve.n_onsets),
                         "fit_seconds": round(fit_seconds, 2),
                         "detail": json.dumps(detail)})
        if len(starts) != 1:  # all models must tick at the same anchors as the ceiling
            raise ValueError(f"The models' histories differ ({sorted(starts)} samples).")
        t0 = time.perf_counter()
        start = starts.pop()
        truths = [dict(r.metadata, fs=r.fs) for r in held_out]
        ceiling = event_ceiling(truths, lead_window=lead, start=start, hop=p["hop"])
        # random alarms placed at each held-out recording's own movement rate: the
        # reference for coupling 0, where tasks and expertise keep different rates
        matched = {_rate_key(r): rate_matched_alarm_recall(ticks, r, lead) for r in rates}
        rows.append({**common, "model": "ceiling", "duration": "",
                     "n_test_pos": int(ceiling.n_onsets),
                     "fit_seconds": round(time.perf_counter() - t0, 2),
                     "detail": json.dumps({**curve_detail(ceiling),
                                           "rate_matched_random": matched})})
        if all("population_survival" in t for t in truths):  # simulator v3: population too
            t0 = time.perf_counter()
            population = event_ceiling(truths, ceiling="population", lead_window=lead,
                                       start=start, hop=p["hop"])
            rows.append({**common, "model": "population ceiling", "duration": "",
                         "n_test_pos": int(population.n_onsets),
                         "fit_seconds": round(time.perf_counter() - t0, 2),
                         "detail": json.dumps(curve_detail(population))})
        return rows

    def report(self, frame, ctx):
        from ...metrics import random_alarm_recall

        p = self.params(ctx.config)
        rates, lead = tuple(p["rates"]), tuple(p["lead_window"])
        detail = frame.detail.map(json.loads)
        frame = frame.assign(data=frame.coupling.map(scenario))
        for r in rates:
            frame[f"r{_rate_key(r)}"] = detail.map(lambda d, r=r: d["recall"][_rate_key(r)])
        frame["area"] = detail.map(lambda d: d["area"])
        scenarios = list(dict.fromkeys(frame.data))
        models = [m for m in dict.fromkeys(frame.model) if m not in _CEILINGS]
        ceilings = [m for m in _CEILINGS if m in set(frame.model)]
        random = {_rate_key(r): float(random_alarm_recall(r, lead)) for r in rates}
        random_at = float(random_alarm_recall(p["policy_rate"], lead))
        head = " | ".join(f"recall @ {r:g} FA/min" for r in rates)
        at = _rate_key(p["policy_rate"])
        lines = [f"| data | model | {head} | area ≤ {_RATE_GRID[-1]:g} FA/min | "
                 f"both rules (hull) @ {at} | "
                 f"policy @ {at}: recall, FA/min |", "|---" * (len(rates) + 5) + "|"]
        for d in scenarios:
            g = frame[frame.data == d]
            for m in [*ceilings, *models]:
                r = g[g.model == m]
                if r.empty:
                    continue
                name = _CEILINGS.get(m) or _model_label(m)
                pol, key = "", "recall" if m in _CEILINGS else "hull"
                # the ceiling is its own hull; rows written before the models' hull was
                # recorded (or a policy rate off the table's rates) leave the cell empty
                found = detail[r.index].map(lambda x, k=key: x.get(k, {}).get(at))
                hull = msd(found.astype(float)) if found.notna().all() else ""
                if m not in _CEILINGS:
                    pd_ = detail[r.index].map(lambda x: x["policy"])
                    pol = (f"{msd(pd_.map(lambda x: x['recall']))}, "
                           f"{msd(pd_.map(lambda x: x['false_alarms_per_minute']))}")
                lines.append(f"| {d} | {name} | " + " | ".join(
                    msd(r[f"r{_rate_key(x)}"]) for x in rates)
                    + f" | {msd(r.area)} | {hull} | {pol} |")
            lines.append(f"| {d} | random alarms | " + " | ".join(
                f"{random[_rate_key(x)]:.3f}" for x in rates) + f" | | {random_at:.3f} | |")
            # rows written before this reference was recorded have none
            ceil = detail[g[g.model == "ceiling"].index]
            if len(ceil) and ceil.map(lambda v: "rate_matched_random" in v).all():
                matched = {k: msd(ceil.map(lambda v, k=k: v["rate_matched_random"][k]))
                           for k in map(_rate_key, rates)}
                lines.append(f"| {d} | random alarms, rate-matched | " + " | ".join(
                    matched[_rate_key(x)] for x in rates) + f" | | {matched.get(at, '')} | |")
        fig = self._figure(frame, detail, scenarios, models, rates, lead, ctx.out, ceilings)
        n_onsets = frame[frame.model == "ceiling"].groupby("data", sort=False).n_test_pos
        counts = "; ".join(f"{d}: {n.mean():.0f}" for d, n in n_onsets)
        seeds = sorted(frame.seed.unique())
        how = ("each seed simulates new recordings and refits the models" if p["new_data"]
               else "the seeds vary the models' randomness, not the data")
        return [("Event level: movements anticipated at a false-alarm rate (held-out "
                 "surgeons)", [
            "Simulated recordings (the default data set at each coupling), split by surgeon "
            "as `benchmarks/bench_online.py`: the last two surgeons are held out, the one "
            "before validates, the others train. Each model is fitted on the training "
            f"surgeons' labelled windows (horizon {p['horizon']:g} s) and streamed "
            f"(`skcam.online.StreamingPredictor`, a tick every {p['hop']} samples) over "
            "the held-out recordings; a movement counts as anticipated when an alarm "
            f"precedes its onset by {lead[0]:g}-{lead[1]:g} s. Alarms: the trace above a "
            f"threshold, then {p['refractory']:g} s without alarm after an alarm and "
            f"{p['movement_refractory']:g} s after a movement. *Both rules (hull)*: the "
            "same, or a run above the threshold alarming again once the refractory period "
            "is over, whichever is better: the upper concave hull of both rules' operating "
            "points, as the ceiling is a hull over alarm plans (so the two are read on "
            "equal terms). *Recall @ r FA/min*: the "
            "best recall over thresholds with at most r false alarms per minute of "
            "non-moving time (`skcam.metrics.event_curve`, `recall_at`: the held-out "
            "operating curve, read as a ROC curve); *area*: the normalised area under its "
            f"envelope up to {_RATE_GRID[-1]:g} FA/min. *Policy*: an `AlarmPolicy` fitted "
            f"on the validation surgeon to {p['policy_rate']:g} FA/min, applied to the "
            "held-out ones (deployable: no held-out threshold choice). The *event-level "
            "ceiling* (`skcam.metrics.event_ceiling`) is the best recall any alarm policy "
            "has in expectation given the simulator's true decision intensity, reaction "
            "delays and movement history: the share of movements predictable at all "
            "(models read at their best held-out threshold can exceed it by noise). "
            + ("The *event-level population ceiling* (`event_ceiling(..., "
               "ceiling=\"population\")`) plans the alarms from the population's intensity "
               "and delays (the distribution of surgeon traits known, the held-out "
               "surgeon's own not) and scores them on the true movements: what the best "
               "policy trained on other surgeons reaches in expectation, the ceiling a "
               "model's share is read against. " if len(ceilings) > 1 else "") +
            "*Random alarms*: Poisson alarms at the same rate "
            "(`random_alarm_recall`); *rate-matched*: the same pooled rate spread over the "
            "held-out recordings in proportion to each one's movement rate "
            "(`rate_matched_alarm_recall`: what knowing a recording's task and surgeon, "
            "and nothing of the timing, gets). "
            f"Mean ± sd over {len(seeds)} seed(s); {how}. "
            f"Held-out movements per seed: {counts}. Coupling 0 is the negative control: "
            "no model should beat rate-matched random alarms there.",
            f"![event level]({fig})",
            "\n".join(lines)])]

    @staticmethod
    def _figure(frame, detail, scenarios, models, rates, lead, out, ceilings=("ceiling",)):
        """Recall against false alarms per minute, one panel per data set: each model's
        envelope (mean over seeds, ± 1 sd at the table's rates), the ceiling, random."""
        from ...metrics import random_alarm_recall
        from .._figures import save, style

        with style() as plt:
            fig, axes = plt.subplots(1, len(scenarios), figsize=(3.4 * len(scenarios), 3.0),
                                     sharey=True, squeeze=False)
            x = _RATE_GRID
            at = [i for i, v in enumerate(x) if any(np.isclose(v, r) for r in rates)]
            for ax, d in zip(axes[0], scenarios, strict=True):
                for m in [*models, *ceilings]:
                    rows = detail[(frame.data == d) & (frame.model == m)]
                    if rows.empty:
                        continue
                    grid = np.array(list(rows.map(lambda v: v["grid"])), dtype=float)
                    mean = grid.mean(0)
                    sd = grid.std(0, ddof=1) if len(grid) > 1 else np.zeros_like(mean)
                    kw = dict(color="tab:red", ls=":", lw=1.2,
                              label="event-level ceiling") if m == "ceiling" else dict(
                        color="tab:purple", ls="-.", lw=1.2,
                        label="event-level population ceiling") if m in _CEILINGS else dict(
                        lw=1.0, label=_model_label(m))
                    (line,) = ax.plot(x, mean, **kw)
                    ax.errorbar(x[at], mean[at], yerr=sd[at], fmt="o", ms=2.5, lw=0.8,
                                color=line.get_color())
                ax.plot(x, random_alarm_recall(x, lead), color="0.4", ls="--", lw=0.8,
                        label="random alarms")
                ax.set_title(d)
                ax.set_xlabel("false alarms per minute\n(of non-moving time)")
                ax.set_xlim(0, x[-1])
                ax.tick_params(labelleft=True)
            axes[0][0].set_ylabel(f"movements anticipated\n({lead[0]:g}-{lead[1]:g} s "
                                  "ahead, fraction)")
            axes[0][0].set_ylim(0, None)
            fig.tight_layout()
            handles, labels_ = axes[0][0].get_legend_handles_labels()
            fig.legend(handles, labels_, loc="center left", frameon=False,
                       bbox_to_anchor=(1.0, 0.5))
            return save(fig, out, "online")
