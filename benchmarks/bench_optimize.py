"""Wall time of the paper's stiffness optimisation: 50 particles x 100 iterations (experiment 2).

Run: PYTHONPATH=src python benchmarks/bench_optimize.py [--repeat 5] [--profile]
Goal: <= 2 s on one core (set OMP_NUM_THREADS=1 etc. to pin BLAS to one thread).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import time

from spacepeg import paper
from spacepeg.model import Arm
from spacepeg.optimize import PSOSettings, optimize_stiffness


def run(arm: Arm, seed: int = 0):
    return optimize_stiffness(
        arm,
        paper.Q_INI1,
        kc_bounds=paper.KC_BOUNDS,
        pso=PSOSettings.paper(),
        seed=seed,
        progress=False,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--profile", action="store_true", help="print the top cProfile entries")
    args = parser.parse_args()
    arm = Arm.paper()
    run(arm)  # warm-up: imports, pyswarms, first-call costs
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        result = run(arm)
        times.append(time.perf_counter() - t0)
    print(
        f"optimize_stiffness 50 x 100 (paper settings): median {statistics.median(times):.3f} s "
        f"(min {min(times):.3f}, max {max(times):.3f}, {args.repeat} runs); "
        f"||R|| = {result.flexibility:.4e} m/N, {result.ratio:.2f}x initial, "
        f"{result.n_evaluations} evaluations"
    )
    if args.profile:
        profiler = cProfile.Profile()
        profiler.enable()
        run(arm)
        profiler.disable()
        pstats.Stats(profiler).sort_stats("cumulative").print_stats(15)


if __name__ == "__main__":
    main()
