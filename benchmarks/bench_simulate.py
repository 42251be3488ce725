"""Real-time factor of the closed loop: simulated seconds per wall-clock second.

Runs 10 s assemblies (approach, settle, spiral search, insertion) with the simple Cartesian
impedance fixture of the tests and with the paper's three controllers, and prints the real-time
factor (wall clock, after loading the compiled sub-steps) and the mean number of plant sub-steps
per 1 ms step. Goal (issue): at least 20 with
the fixture on one core. Usage: ``python benchmarks/bench_simulate.py``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from fixture_control import FixtureImpedance

from spacepeg import paper
from spacepeg.contact import Environment
from spacepeg.experiments import run_experiment
from spacepeg.model import Arm
from spacepeg.plant import FixedBasePlant, perturbed_arm
from spacepeg.simulate import simulate_assembly
from spacepeg.stiffness import compliance


def _fixture_run(offset, t_end: float = 10.0) -> tuple[float, float, float]:
    arm = Arm.paper()
    controller = FixtureImpedance(
        perturbed_arm(arm), compliance(arm, paper.Q_INI1, 5000.0).stiffness
    )
    env = Environment.default(center=paper.X_DST_POSITION[:2] + np.asarray(offset))
    plant = FixedBasePlant(arm, env, paper.Q_INI1)
    start = time.perf_counter()
    log = simulate_assembly(plant, controller, t_end=t_end)
    wall = time.perf_counter() - start
    return log.t[-1] + log.t[1], wall, float(log.substeps.mean())


def main() -> None:
    _fixture_run((0.0, 0.011), t_end=0.5)  # load the compiled sub-steps (numba's cache) first
    print("closed loop, 1 kHz plant output, 100 Hz control; best of 3 runs")
    cases = (
        ("fixture, hole found in the search", (0.004, 0.002)),
        ("fixture, hole never found (10 s)", (0.0, 0.011)),
    )
    for label, offset in cases:
        runs = [_fixture_run(offset) for _ in range(3)]
        sim, wall, sub = min(runs, key=lambda r: r[1])
        print(f"  {label:45s} {sim:5.2f} s in {wall:5.2f} s: real-time factor {sim / wall:5.2f}"
              f" (mean sub-steps {sub:.2f})")  # fmt: skip
    for n in (1, 2, 3):
        start = time.perf_counter()
        r = run_experiment(n, seed=1)
        wall = time.perf_counter() - start
        sim = r.t[-1] + 1e-3
        print(f"  experiment {n} (seed 1){'':28s} {sim:5.2f} s in {wall:5.2f} s: real-time factor "
              f"{sim / wall:5.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
