"""The transition metrics over the 20-seed campaign, the ±5 mm square's corners and edge
midpoints, and the paper's scenario; and whether the transition window's length (0.3, 0.5,
1.0 s) changes the ordering of the three experiments.

Run: PYTHONPATH=src python benchmarks/transition_window.py [--workers 2] [--json out.json]
Prints one line per run and the per-experiment means of each window; ~87 runs.
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from spacepeg.experiments import experiment_metrics, paper_optimum, run_experiment

WINDOWS = (0.3, 0.5, 1.0)
EDGES = [(5e-3, 5e-3), (5e-3, -5e-3), (-5e-3, 5e-3), (-5e-3, -5e-3),
         (5e-3, 0.0), (-5e-3, 0.0), (0.0, 5e-3), (0.0, -5e-3)]  # fmt: skip


def _one(job):
    n, seed, offset = job
    r = run_experiment(n, seed=seed, hole_offset=offset)
    m = r.metrics
    out = {"n": n, "seed": seed, "offset_mm": (r.hole_offset * 1e3).round(3).tolist(),
           "scenario": r.scenario, **m.as_json()}  # fmt: skip
    for w in WINDOWS:
        mw = experiment_metrics(r.log, window=w)
        out[f"peak_{w}"] = mw.transition_peak
        out[f"base_{w}"] = mw.transition_base_force
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    paper_optimum()  # once, before the workers fork
    jobs = [(n, 0, "paper") for n in (1, 2, 3)]
    jobs += [(n, 0, off) for off in EDGES for n in (1, 2, 3)]
    jobs += [(n, s, None) for s in range(20) for n in (1, 2, 3)]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(_one, jobs))
    for r in rows:
        print(json.dumps(r))
    seeded = [r for r in rows if r["scenario"] == "seed"]
    print("\nseeds 0-19, mean over runs with the hole found (n):")
    for key in ("transition_peak", "sudden_change", "contact_loss", "transition_base_force",
                "peak_after_found", "peak_contact_force", "peak_base_force", "hole_found_time",
                *[f"peak_{w}" for w in WINDOWS], *[f"base_{w}" for w in WINDOWS]):  # fmt: skip
        cells = []
        for n in (1, 2, 3):
            v = np.array([r[key] for r in seeded if r["n"] == n and r[key] is not None], float)
            cells.append(f"{v.mean():8.1f} +- {v.std(ddof=1):6.1f} (n={len(v)})")
        print(f"{key:24s} " + " | ".join(cells))
    for key in ("inserted", "jammed", "jam_retries"):
        print(key, [sum(bool(r[key]) if key != "jam_retries" else r[key]
                        for r in seeded if r["n"] == n) for n in (1, 2, 3)])  # fmt: skip
    for w in WINDOWS:
        means = [np.nanmean([np.nan if r[f"peak_{w}"] is None else r[f"peak_{w}"]
                             for r in seeded if r["n"] == n]) for n in (1, 2, 3)]  # fmt: skip
        print(
            f"window {w} s: mean transition peaks {np.round(means, 1).tolist()} N, "
            f"ordering {np.argsort(means)[::-1] + 1}"
        )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
