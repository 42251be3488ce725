"""Does the contact sub-step resolve the contact law's dissipation? Restitution of a passive
drop against the law, per approach speed and sub-step factor, and what each factor costs.

A passive arm dropped onto the flat face (one rim sphere, tests/test_contact_events.py's
`drop`) rebounds with the restitution of its single-point impact, measured along the impulse's
own direction; the law is `restitution_from_damping` at the measured approach speed (exact for
a free Hunt-Crossley impact, 1 - e ~ alpha v: 0.25 % at 10 mm/s, 0.025 % at 1 mm/s). The
semi-implicit step's own energy error is O((omega h)^2): at the default bound omega h <= 0.075
it exceeds the law's dissipation below ~10 mm/s. Prints, per speed and factor: e, e / e_law - 1
and the contact step's sub-steps (the cost: the contact steps' sub-steps scale as 1 / factor).

Run: PYTHONPATH=src python benchmarks/restitution_convergence.py [--factors 0.075 0.02 0.005]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_contact_events import drop

SPEEDS = (0.001, 0.002, 0.005, 0.01, 0.03, 0.05)  # [m/s]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--factors", type=float, nargs="+", default=[0.075, 0.02, 0.01, 0.005])
    parser.add_argument("--site", default="flat", choices=["flat", "rim", "chamfer"])
    args = parser.parse_args()
    drop(args.site, 0.01, 0.37, "frozen")  # compile
    print(f"passive drop onto the {args.site} site, frozen integrator, first touch 0.37 of a step")
    print(f"{'speed':>8s} {'factor':>7s} {'e':>9s} {'e_law':>9s} {'e/e_law-1':>10s}"
          f" {'KE gain':>9s} {'sub-steps':>10s} {'wall':>7s}")  # fmt: skip
    for v in SPEEDS:
        for factor in args.factors:
            t = time.perf_counter()
            r = drop(args.site, v, 0.37, "frozen", substep_factor=factor)
            wall = time.perf_counter() - t
            print(f"{v * 1e3:6.0f}mm/s {factor:7.4f} {r['e']:9.5f} {r['e_model']:9.5f}"
                  f" {r['e'] / r['e_model'] - 1:+10.2e} {r['gain']:+9.1e}"
                  f" {r['substeps']:10.0f} {wall:6.2f}s")  # fmt: skip


if __name__ == "__main__":
    main()
