"""Does `impact.event_peak` predict the transition's first impact, run by run? Its rank
correlation (Spearman) and ratio to the measured instant peak, per event kind.

Seeded runs of experiments 1-3 under the paper's reading ("hold"), each seed's hole offset
drawn in the +-5 mm square (`ExperimentSetup`'s default): for every run with a first impact
(`ExperimentMetrics.transition_event` not "none") the model's peak from the run's
impact_normal_mass, impact_normal_speed and impact_normal_push against the measured
transition_peak_instant, and, beside it, Hertz alone (push 0: `impact.hertz_peak`'s elastic
closed form). Prints per event kind (a wedge's two surfaces count as one kind) and over all
runs: runs, Spearman rho of predicted against measured, and the ratio predicted / measured
(median and 10th-90th percentiles).

The push is measured from the run's log (the loop's mean force along the normal over the
impact, `ExperimentMetrics.impact_normal_push`), so the model with the push decomposes the
measured peak into the Hertz impact and the loop's share; Hertz alone predicts from the state
before onset only.

Run: PYTHONPATH=src python benchmarks/event_peak.py [--seeds 300] [--workers 2] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from scipy.stats import spearmanr

FIELDS = ("transition_event", "transition_peak", "transition_peak_instant",
          "impact_normal_speed", "impact_normal_mass", "impact_normal_push")  # fmt: skip


def one(job: tuple[int, int]) -> dict:
    """Run experiment n with seed s; its impact metrics."""
    from spacepeg.experiments import run_experiment

    n, seed = job
    r = run_experiment(n, seed=seed)
    out = {"n": n, "seed": seed, "transition": r.transition}
    out.update({k: getattr(r.metrics, k) for k in FIELDS})
    return out


def stats(measured: np.ndarray, predicted: np.ndarray) -> str:
    """rho and ratio percentiles of one group of runs."""
    if measured.size < 3:
        return f"{measured.size:5d} runs (too few)"
    rho = spearmanr(predicted, measured).statistic
    ratio = predicted / measured
    p10, p50, p90 = np.percentile(ratio, [10, 50, 90])
    return f"{measured.size:5d}  rho {rho:+.3f}  ratio {p50:.3f} [{p10:.3f}, {p90:.3f}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=300, help="seeds per experiment")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", help="also write the runs' metrics to this file")
    parser.add_argument("--load", help="analyse the runs of a file written by --json instead")
    args = parser.parse_args()
    from spacepeg.contact import Environment
    from spacepeg.impact import contact_stiffness, event_peak

    start = time.perf_counter()
    if args.load:
        with open(args.load, encoding="utf-8") as fh:
            rows = json.load(fh)
        args.seeds = 1 + max(r["seed"] for r in rows)
    else:
        jobs = [(n, s) for s in range(args.seeds) for n in (1, 2, 3)]
        with ProcessPoolExecutor(args.workers) as pool:
            rows = list(pool.map(one, jobs, chunksize=4))
    wall = time.perf_counter() - start
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, default=float)
    K = contact_stiffness(Environment.default())
    hits = [r for r in rows if r["transition_event"] not in ("none", "")
            and np.isfinite(r["impact_normal_mass"])]  # fmt: skip
    readings = sorted({r["transition"] for r in rows})
    source = f"read from {args.load}" if args.load else f"in {wall:.0f} s on {args.workers} workers"
    print(f"{len(rows)} runs (experiments 1-3 x seeds 0-{args.seeds - 1}, reading {readings}) "
          f"{source}; {len(hits)} with a first impact, "
          f"{sum(r['transition_event'] == 'none' for r in rows)} without")  # fmt: skip
    for n in (1, 2, 3):
        mine = [r for r in rows if r["n"] == n]
        kinds: dict[str, int] = {}
        for r in mine:
            kinds[r["transition_event"]] = kinds.get(r["transition_event"], 0) + 1
        print(f"  experiment {n}: " + ", ".join(f"{k} {c}" for k, c in sorted(kinds.items())))

    receding = sum(r["impact_normal_speed"] < 0 for r in hits)
    print(f"  {receding} of the {len(hits)} impacts' points recede along the normal before onset"
          " (the model takes their speed as 0)")  # fmt: skip

    def columns(group: list[dict]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        measured = np.array([r["transition_peak_instant"] for r in group])
        speed = [max(r["impact_normal_speed"], 0.0) for r in group]
        model = np.array([event_peak(r["impact_normal_mass"], v, r["impact_normal_push"], K)
                          for r, v in zip(group, speed, strict=True)])  # fmt: skip
        hertz = np.array([event_peak(r["impact_normal_mass"], v, 0.0, K)
                          for r, v in zip(group, speed, strict=True)])  # fmt: skip
        return measured, model, hertz

    groups = {"all": hits}
    for r in hits:
        groups.setdefault(r["transition_event"], []).append(r)
    print(f"\n{'event':24s} {'event_peak (Hertz + push)':>48s} | {'Hertz alone':>44s}")
    for name, group in sorted(groups.items(), key=lambda kv: -len(kv[1])):
        measured, model, hertz = columns(group)
        print(f"{name:24s} {stats(measured, model):>48s} | {stats(measured, hertz):>44s}")
    pushes = np.array([r["impact_normal_push"] for r in hits])
    speeds = np.array([r["impact_normal_speed"] for r in hits])
    masses = np.array([r["impact_normal_mass"] for r in hits])
    print(
        f"\nnormal speed {1e3 * np.median(speeds):.1f} mm/s median "
        f"[{1e3 * speeds.min():.2f}, {1e3 * speeds.max():.1f}], effective mass "
        f"{masses.min():.2f}-{masses.max():.2f} kg, push {np.median(pushes):.1f} N median "
        f"[{pushes.min():.1f}, {pushes.max():.1f}]"
    )


if __name__ == "__main__":
    main()
