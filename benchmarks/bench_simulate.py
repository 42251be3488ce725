"""Speed of the closed loop: real-time factor and cost per 1 ms plant step in crba calls.

Runs the test fixture (the simple Cartesian impedance of the tests, 10 s: a search that finds
the hole, and one that never does) and the paper's three experiments (seed 1, with a spiral
search), and prints for each the real-time factor (simulated seconds per wall-clock second)
and the wall time per 1 ms plant step in units of one `pinocchio.crba` call on the paper's
arm, timed in the same process before and after the runs (the machine's speed cancels out;
compare runs only within one process). The unit is the faster of the two timings, as each
case's figure is the best of its runs: a crba timing taken while the shared machine was slow
would flatter every figure, and a gap of more than 20 % between the two is printed as a
warning. Best (and median) of `--repeat` runs each (default 3), taken round-robin over the
cases (a change in a shared machine's load then touches every case alike), after one run
that loads the compiled kernels. Goal (issue 11): at most 30 units for every experiment,
at most 15 for the fixture run that finds the hole, the run the issue's figure (53 units) was
measured on (docs/performance.md, "Which fixture run the goal is about").

With ``--parts`` it runs each case once more with the controller, the supervisor and the
plant timed separately and prints their shares per 1 ms step, in crba units (the rest is the
loop's own Python).

The same three experiments on flexible joints (`plant.FlexibleJoints`) follow, with their
cost per step against the rigid plant's (goal of issue 23: at most 2x), then on a floating
base (the plate on the bus; a free bus and one held by reaction wheels, `AttitudeControl`) on
the compiled floating period and on Pinocchio's dynamics each step (``dynamics="pinocchio"``,
the reference path), with their cost per step against the fixed base's (goal of the
spacecraft issue: at most 2x on the compiled period).

Usage: ``python benchmarks/bench_simulate.py [--repeat N] [--parts]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from _crba import crba_time
from fixture_control import FixtureImpedance

from spacepeg import experiment_setup, paper, task
from spacepeg.contact import Environment
from spacepeg.experiments import run_experiment
from spacepeg.model import Arm, perturbed_arm
from spacepeg.plant import AttitudeControl, ComposedPlant, FixedBasePlant, FreeFloatingPlant
from spacepeg.simulate import simulate_assembly
from spacepeg.stiffness import compliance


def fixture_setup(arm: Arm, offset, **plant_options) -> tuple[FixedBasePlant, FixtureImpedance]:
    """The test fixture's plant (the hole at x_dst + offset [m], `FixedBasePlant` options
    passed on) and its controller: the case every fixture figure here is measured on."""
    controller = FixtureImpedance(
        perturbed_arm(arm), compliance(arm, paper.Q_INI1, 5000.0).stiffness
    )
    env = Environment.default(center=paper.X_DST_POSITION[:2] + np.asarray(offset))
    return FixedBasePlant(arm, env, paper.Q_INI1, **plant_options), controller


def fixture_run(arm: Arm, offset, t_end: float = 10.0) -> tuple[float, float, float]:
    """(simulated time [s], wall time [s], mean sub-steps) of one fixture run."""
    plant, controller = fixture_setup(arm, offset)
    start = time.perf_counter()
    log = simulate_assembly(plant, controller, t_end=t_end)
    wall = time.perf_counter() - start
    return len(log.t) * 1e-3, wall, float(log.substeps.mean())


def experiment_run(
    n: int, seed: int = 1, joints: str = "rigid", dynamics: str | None = None, **fields
) -> tuple[float, float, float]:
    """(simulated time [s], wall time [s], mean sub-steps) of `run_experiment(n, seed)` with
    set-up `fields`; `dynamics` the floating plant's (None: its default, the compiled period
    where it applies)."""
    plant = experiment_setup.FreeFloatingPlant
    if dynamics is not None:
        experiment_setup.FreeFloatingPlant = partial(FreeFloatingPlant, dynamics=dynamics)
    try:
        start = time.perf_counter()
        r = run_experiment(n, seed=seed, joints=joints, **fields)
        wall = time.perf_counter() - start
    finally:
        experiment_setup.FreeFloatingPlant = plant
    return len(r.t) * 1e-3, wall, float(r.log.substeps.mean())


FLOATING = {
    "floating": {"base": "floating"},
    "floating, wheels": {"base": "floating", "attitude_control": AttitudeControl()},
}
"""The floating-base cases: the plate on the bus (the floating base's default target), a free
bus and one held by reaction wheels."""


class Parts:
    """Wall time spent in the controllers, the supervisor and the plant [s] (wrapped calls)."""

    def __init__(self) -> None:
        self.spent: dict[str, float] = {}
        self._undo: list = []

    def wrap(self, owner: object, name: str, key: str) -> None:
        original = getattr(owner, name)

        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                self.spent[key] = self.spent.get(key, 0.0) + time.perf_counter() - start

        setattr(owner, name, timed)
        self._undo.append((owner, name, original))

    def __enter__(self) -> Parts:
        from spacepeg import control

        self.wrap(control.TaskImpedance, "__call__", "controller")
        self.wrap(FixtureImpedance, "__call__", "controller")
        self.wrap(task.Supervisor, "update", "supervisor")
        self.wrap(ComposedPlant, "advance", "plant")
        return self

    def __exit__(self, *exc: object) -> None:
        for owner, name, original in reversed(self._undo):
            setattr(owner, name, original)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per case (best is kept)")
    parser.add_argument("--parts", action="store_true", help="also time the loop's parts")
    args = parser.parse_args()
    arm = Arm.paper()
    fixture_run(arm, (0.0, 0.011), t_end=0.5)  # load the compiled kernels (numba's cache)
    run_experiment(1, seed=1)  # and the optimiser's posture (cached per process)
    run_experiment(2, seed=1)
    run_experiment(2, seed=1, joints="flexible")  # the elastic joints' kernel
    for fields in FLOATING.values():  # the floating period's
        experiment_run(2, **fields)
    before = crba_time(arm)
    cases = (
        [
            ("fixture, hole found in the search", lambda: fixture_run(arm, (0.004, 0.002))),
            ("fixture, hole never found (10 s)", lambda: fixture_run(arm, (0.0, 0.011))),
        ]
        + [(f"experiment {n} (seed 1)", lambda n=n: experiment_run(n)) for n in (1, 2, 3)]
        + [
            (
                f"experiment {n} (seed 1), flexible joints",
                lambda n=n: experiment_run(n, 1, "flexible"),
            )
            for n in (1, 2, 3)
        ]
        + [
            (
                f"experiment {n} (seed 1), {name}, {dynamics}",
                lambda n=n, fields=fields, dynamics=dynamics: experiment_run(
                    n, 1, dynamics=dynamics, **fields
                ),
            )
            for name, fields in FLOATING.items()
            for dynamics in ("compiled", "pinocchio")
            for n in (1, 2, 3)
        ]
    )
    runs: dict[str, list[tuple[float, float, float]]] = {label: [] for label, _ in cases}
    for _ in range(args.repeat):  # round-robin: every case sees the machine's load alike
        for label, run in cases:
            runs[label].append(run())
    timed = [(label, sorted(runs[label], key=lambda r: r[1])) for label, _ in cases]
    parts: list[tuple[str, float, float, dict[str, float]]] = []
    if args.parts:
        for label, run in cases:
            with Parts() as p:
                sim, wall, _ = run()
            parts.append((label, sim, wall, dict(p.spent)))
    after = crba_time(arm)
    # the unit: the faster of the two crba timings, like the best of the runs (a disturbed
    # timing of the unit would flatter every figure)
    unit = min(before, after)
    print(f"one pinocchio.crba call on the paper's arm: {before * 1e6:.2f} us before the runs, "
          f"{after * 1e6:.2f} us after; the unit below is {unit * 1e6:.2f} us")  # fmt: skip
    if max(before, after) > 1.2 * unit:
        print("  (the two differ by more than 20 %: the machine's speed changed during the runs)")
    print("closed loop, 1 kHz plant, 100 Hz control; best and median of", args.repeat, "runs")
    for label, runs in timed:
        sim, wall, sub = runs[0]
        per_step = wall / (sim / 1e-3)
        median = float(np.median([w for _, w, _ in runs])) / (sim / 1e-3)
        print(
            f"  {label:50s} {sim:5.2f} s in {wall:5.2f} s: real-time factor {sim / wall:5.2f},"
            f" {per_step * 1e6:6.1f} us = {per_step / unit:5.1f} crba per 1 ms step"
            f" (median {median / unit:5.1f}; mean sub-steps {sub:.2f})"
        )
    cost = {label: runs[0][1] / (runs[0][0] / 1e-3) for label, runs in timed}
    print("flexible joints against rigid, cost per 1 ms step (same process, best runs):")
    for n in (1, 2, 3):
        rigid, flexible = (
            cost[f"experiment {n} (seed 1)"],
            cost[f"experiment {n} (seed 1), flexible joints"],
        )
        print(f"  experiment {n}: {flexible / rigid:4.2f} x")
    print("floating base (the plate on the bus) against the fixed base, cost per 1 ms step"
          " (same process, best runs; goal on the compiled period: at most 2x):")  # fmt: skip
    for name in FLOATING:
        for n in (1, 2, 3):
            fixed = cost[f"experiment {n} (seed 1)"]
            compiled, reference = (
                cost[f"experiment {n} (seed 1), {name}, {dynamics}"]
                for dynamics in ("compiled", "pinocchio")
            )
            print(
                f"  experiment {n}, {name:16s} compiled {compiled / unit:5.1f} crba"
                f" = {compiled / fixed:4.2f} x, Pinocchio {reference / unit:5.1f} crba"
                f" = {reference / fixed:4.2f} x (fixed {fixed / unit:5.1f} crba)"
            )
    if parts:
        print("where a 1 ms step goes, crba units (one more run each, calls timed):")
        for label, sim, wall, spent in parts:
            steps = sim / 1e-3
            shares = {k: v / steps / unit for k, v in spent.items()}
            rest = wall / steps / unit - sum(shares.values())
            listed = ", ".join(f"{k} {v:5.1f}" for k, v in sorted(shares.items()))
            print(f"  {label:50s} {listed}, loop {rest:5.1f}")


if __name__ == "__main__":
    main()
