"""How the contact sub-step rule moves the results: the reference runs under several factors.

The plant takes as many sub-steps per 1 ms step as omega_c h <= `substep_factor` needs
(`spacepeg.plant`, default 0.075). A coarser factor is the one lever left on the fixture's
cost in long contact (docs/performance.md), so this prints what it would do: for the test
fixture (hole found in the search, 4 s; hole never found, 10 s of pressing) and experiments
1-3 (seed 1), the peak contact force, the transition metrics and the base force under each
factor, with the change against the finest one. The step-halving tests
(`tests/test_simulate.py`) allow 2 % between a factor and its half.

Usage: ``python benchmarks/substep_factor.py [--factors 0.0375 0.075 0.15 0.3]``.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from bench_simulate import fixture_setup  # the fixture's set-up (it puts tests/ on the path)

from spacepeg.experiments import run_experiment
from spacepeg.model import Arm
from spacepeg.simulate import simulate_assembly

FIXTURE_CASES = (("fixture, hole found", (0.004, 0.002), 4.0),
                 ("fixture, never found", (0.0, 0.011), 10.0))  # fmt: skip
EXPERIMENT_METRICS = ("peak_contact_force", "sudden_change", "transition_peak", "peak_base_force")


def _fixture(arm: Arm, offset: tuple[float, float], t_end: float, factor: float) -> dict:
    plant, controller = fixture_setup(arm, offset, substep_factor=factor)
    log = simulate_assembly(plant, controller, t_end=t_end)
    force = np.linalg.norm(log.contact_wrench[:, :3], axis=1)
    return {"peak_contact_force": float(force.max()), "sub-steps": float(log.substeps.mean())}


def _experiment(n: int, factor: float) -> dict:
    """run_experiment(n, seed=1) with the plant's sub-step factor set to `factor`."""
    r = run_experiment(n, seed=1, substep_factor=factor)
    out = {name: float(getattr(r.metrics, name)) for name in EXPERIMENT_METRICS}
    out["sub-steps"] = float(r.log.substeps.mean())
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--factors", type=float, nargs="+", default=[0.0375, 0.075, 0.15, 0.3])
    args = parser.parse_args()
    factors = sorted(args.factors)
    if not factors or min(factors) <= 0:
        print(f"substep_factor: --factors {factors} must be positive", file=sys.stderr)
        return 2
    arm = Arm.paper()
    rows: dict[tuple[str, str], list[float]] = {}
    for factor in factors:
        for label, offset, t_end in FIXTURE_CASES:
            for key, value in _fixture(arm, offset, t_end, factor).items():
                rows.setdefault((label, key), []).append(value)
        for n in (1, 2, 3):
            for key, value in _experiment(n, factor).items():
                rows.setdefault((f"experiment {n} (seed 1)", key), []).append(value)
        print(f"factor {factor} done", flush=True)
    head = "".join(f"{f:>12g}" for f in factors)
    print(f"{'case':24s} {'quantity':20s}{head}   change against {factors[0]:g} [%]")
    for (label, key), values in rows.items():
        ref = values[0]
        change = "".join(f"{100 * (v - ref) / ref:+8.2f}" if ref else "     nan" for v in values)
        print(f"{label:24s} {key:20s}" + "".join(f"{v:12.5g}" for v in values) + "   " + change)
    return 0


if __name__ == "__main__":
    sys.exit(main())
