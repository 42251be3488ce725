"""Is the study converged in the integration step? Experiments 1-3 over many seeds, two factors.

The step-halving tests (`tests/test_simulate.py`) check the sub-step rule on the test
fixture's reference run. The study's results are statistics over seeds, and single runs of
the paper's controllers hold intermittent events (a spike at the change of contact state that
occurs in one run and not in the next) which any change of the numerics can flip, like a
change of seed. This runs experiments 1-3 over the same seeds under the plant's default
sub-step factor and a finer one (`run_experiment(..., substep_factor=...)`) and prints, per
experiment and metric, the means under both, the paired difference (finer - default) with its
bootstrap 95 % interval, the share of seeds that moved by more than 2 %, and the paper's
comparisons (the reductions of experiments 2 and 3 against 1) under both factors.

Usage: ``python benchmarks/step_convergence.py [--seeds 200] [--finer 0.0375]
[--processes 2] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import multiprocessing
import sys
import time

import numpy as np

from spacepeg._io import atomic_write_json
from spacepeg.experiments import run_experiment
from spacepeg.plant import FixedBasePlant
from spacepeg.study import paired_comparison

METRICS = ("sudden_change", "transition_base_force", "peak_contact_force", "peak_base_force")
DEFAULT = FixedBasePlant.__init__.__kwdefaults__["substep_factor"]


def _run(job: tuple[int, int, float]) -> tuple[int, int, float, dict[str, float]]:
    n, seed, factor = job
    m = run_experiment(n, seed=seed, substep_factor=factor).metrics
    return n, seed, factor, {k: float(getattr(m, k)) for k in METRICS}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=200, help="seeds 0 .. N-1 (default 200)")
    parser.add_argument("--finer", type=float, default=DEFAULT / 2,
                        help=f"the finer factor (default {DEFAULT / 2:g})")  # fmt: skip
    parser.add_argument("--processes", type=int, default=2, help="worker processes")
    parser.add_argument("--json", help="also write the per-run metrics to this JSON file")
    args = parser.parse_args()
    if args.seeds < 2 or args.processes < 1 or not 0 < args.finer < DEFAULT:
        print(f"step_convergence: --seeds {args.seeds} (>= 2), --processes {args.processes} "
              f"(>= 1), --finer {args.finer} (0 < finer < {DEFAULT})", file=sys.stderr)  # fmt: skip
        return 2
    factors = (DEFAULT, args.finer)
    jobs = [(n, s, f) for f in factors for n in (1, 2, 3) for s in range(args.seeds)]
    start = time.perf_counter()
    with multiprocessing.get_context("spawn").Pool(args.processes) as pool:
        rows = pool.map(_run, jobs, chunksize=8)
    wall = time.perf_counter() - start
    values = {(n, f, k): np.full(args.seeds, np.nan) for n in (1, 2, 3) for f in factors
              for k in METRICS}  # fmt: skip
    for n, s, f, m in rows:
        for k in METRICS:
            values[(n, f, k)][s] = m[k]
    print(f"experiments 1-3 over seeds 0-{args.seeds - 1}, sub-step factor {DEFAULT:g} "
          f"(default) and {args.finer:g}: {len(jobs)} runs in {wall:.0f} s")  # fmt: skip
    print(f"{'':14s}{'metric':24s}{'mean':>9s}{'finer':>9s}  paired mean difference [95 % CI]"
          "   median difference   seeds moved > 2 %")  # fmt: skip
    for n in (1, 2, 3):
        for k in METRICS:
            base, fine = values[(n, DEFAULT, k)], values[(n, args.finer, k)]
            c = paired_comparison(fine, base, seed=0)
            moved = np.mean(np.abs(fine - base) > 0.02 * np.abs(base))
            print(f"experiment {n}   {k:24s}{np.nanmean(base):9.3f}{np.nanmean(fine):9.3f}  "
                  f"{c.mean:+8.3f} [{c.mean_ci[0]:+.3f}, {c.mean_ci[1]:+.3f}]"
                  f"   {c.median:+8.4f}          {100 * moved:5.1f} %")  # fmt: skip
    print("the paper's comparisons, reduction of the mean against experiment 1 [95 % CI]:")
    for k in ("sudden_change", "transition_base_force"):
        for n in (2, 3):
            parts = []
            for f in factors:
                c = paired_comparison(values[(n, f, k)], values[(1, f, k)], seed=0)
                lo, hi = c.reduction_ci
                parts.append(f"factor {f:g}: {100 * c.reduction:5.1f} % [{100 * lo:5.1f}, "
                             f"{100 * hi:5.1f}]")  # fmt: skip
            print(f"  {k:24s} 1 -> {n}:  " + ";  ".join(parts))
    if args.json:
        atomic_write_json(args.json, {
            "seeds": args.seeds, "factors": list(factors), "wall_time": wall,
            "runs": [{"experiment": n, "seed": s, "factor": f, **m} for n, s, f, m in rows],
        })  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
