"""Timing of `spacepeg.contact.contact`, the call a simulator makes at every integration step,
and of its compiled twin `spacepeg._plant_kernels.contact_load` (the frozen integrator's).

Prints, per pose: the numpy model's cost; the compiled kernel's from an njit loop (us and
units of one `pinocchio.crba` call on the paper's arm, timed in the same process), next to
the frozen copy of the kernel before issue 11's optimisations (`tests/frozen_kernel.py`,
same bits) measured back to back; and how many golden-section refinements the numpy model
runs per call (rim, edge), next to those of the trigger before issue 35 (a discrete local
maximum within 50 um, `_reach_rule`; the bound that replaced it: contact.py's docstring).
`--fixture` also replays the contact kernel's inputs recorded at
the start of every 1 ms plant step of the test fixture's two 10 s runs (hole found, hole
never found), the poses the simulator really meets.

Run: PYTHONPATH=src python benchmarks/bench_contact.py [--fixture]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import timeit
from functools import partial
from pathlib import Path

import numpy as np
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from _crba import crba_time
from frozen_kernel import frozen_contact_load

import spacepeg.contact as contact_module
from spacepeg._plant_kernels import contact_load, contact_load_compiled, pack
from spacepeg.contact import Environment, _contact_load, contact
from spacepeg.model import Arm

ENV = Environment.default()
S = ENV.hole.surface_z
DOWN = np.diag([1.0, -1.0, -1.0])  # tool z along world -Z


def tilted(beta: float) -> np.ndarray:
    """Tool z = (sin beta, 0, -cos beta): the tip leans toward +X."""
    c, s = math.cos(beta), math.sin(beta)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]]) @ DOWN


def jammed(beta: float = 0.068628, delta: float = 1e-6) -> tuple[np.ndarray, list[float]]:
    """Tip 10 mm deep, rim on the +X bore wall, side on the -X entry edge (both ~1 um)."""
    rc, rho = ENV.peg.radius - ENV.peg.edge_radius, ENV.peg.edge_radius
    px = ENV.hole.radius - rho + delta - rc * math.cos(beta) + rho * math.sin(beta)
    return tilted(beta), [px, 0.0, S - 0.010]


def on_plate_tilted(beta: float = 0.0873) -> tuple[np.ndarray, list[float]]:
    """Tilted, one rim sphere 2 um into the plate top far from the hole."""
    rc, rho = ENV.peg.radius - ENV.peg.edge_radius, ENV.peg.edge_radius
    z = S - 2e-6 + rc * math.sin(beta) - rho * math.cos(beta) + rho
    return tilted(beta), [-0.035, 0.0, z]


def pressed(R: np.ndarray, xy: tuple[float, float], force: float = 30.0) -> list[float]:
    """Tip position over world (x, y) where the peg presses with `force` [N] along z."""
    v0 = np.zeros(3)
    lo, hi = S - 1e-4, S + 0.01  # bisection on the tip height: the force falls as it rises
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if contact(ENV, R, [*xy, mid], v0, v0).wrench[2] > force else (lo, mid)
    return [*xy, hi]


def _reach_rule(f, bound):
    """The refinement's trigger before issue 35 (a discrete local maximum within 50 um), for
    comparison: the bound that replaced it refines more often, only where a bracket may touch."""
    fm, fp = np.roll(f, 1), np.roll(f, -1)
    return ((f >= fm) & (f > fp) & (f > -50e-6)).nonzero()[0].tolist()


def refinements(env: Environment, R, p, v, w, old_rule: bool = False) -> tuple[int, int]:
    """Golden sections the numpy model runs at one pose: (rim, edge); ``old_rule``: under the
    trigger before issue 35 (`_reach_rule`)."""
    calls = {"rim": 0, "edge": 0}
    golden, candidates = contact_module._golden, contact_module._candidates
    if old_rule:
        contact_module._candidates = _reach_rule

    def counting(f, x0, f0, half):
        calls["rim" if "_rim_depth_at" in f.__code__.co_names else "edge"] += 1
        return golden(f, x0, f0, half)

    contact_module._golden = counting
    try:
        _contact_load(env, R, p, v, w)
    finally:
        contact_module._golden, contact_module._candidates = golden, candidates
    return calls["rim"], calls["edge"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fixture", action="store_true", help="also replay the fixture's poses")
    args = parser.parse_args()
    v, w = np.array([0.004, -0.002, -0.013]), np.array([0.01, -0.02, 0.005])
    off_plate = (0.032, 0.032)  # the whole peg over the plate, clear of the chamfer
    cases = {
        "free, 50 mm above the plate": (DOWN, [0.0, 0.0, S + 0.05]),
        "free, centred 10 mm deep in the bore": (DOWN, [0.0, 0.0, S - 0.010]),
        "free, 2 mm off-axis above the chamfer": (DOWN, [0.002, 0.0, S - 1.0e-3]),
        "flat on the plate (21 rim-plane)": (DOWN, [0.038, 0.0, S - 2e-6]),
        "pressing flat on the plate, 30 N": (DOWN, pressed(DOWN, off_plate)),
        "pressing on the plate, 30 N, tilted 0.01 deg": (
            tilted(math.radians(0.01)),
            pressed(tilted(math.radians(0.01)), off_plate),
        ),
        "tilted 5 deg on the plate (1 rim-plane)": on_plate_tilted(),
        "on the chamfer, 2 mm off-axis": (DOWN, [0.002, 0.0, S - 1.79e-3]),
        "in the chamfer, 4 mm off-axis, 30 N": (DOWN, pressed(DOWN, (0.004, 0.0))),
        "jammed, tilted 3.9 deg (rim-bore + edge)": jammed(),
        "pressed on the bore wall (4 points)": (DOWN, [0.205e-3, 0.0, S - 0.010]),
    }
    print(f"contact(), n_rim = {ENV.n_rim}, n_edge = {ENV.n_edge}; best of 7 x 2000 calls")
    for name, (rot, pos) in cases.items():
        call = partial(contact, ENV, rot, np.array(pos), v, w)
        kinds = call().kinds
        t = min(timeit.repeat(call, number=2000, repeat=7)) / 2000
        print(f"  {name:44s} {t * 1e6:7.1f} us  {len(kinds):2d} points {set(kinds) or ''}")
    unit = crba_time(Arm.paper())
    print(f"one pinocchio.crba call on the paper's arm: {unit * 1e6:.2f} us")
    compiled(cases, v, w, unit)
    if args.fixture:
        replay(unit)


def _sweeper(kernel):
    """A compiled loop of n calls of `kernel` (a contact kernel), the tip moving by `step` [m]
    per call: (consts, rim, edge, R, p, v, w, n, step) -> contact points summed."""

    @njit
    def sweep(consts, rim, edge, R, p, v, w, n, step):
        wrench, q = np.zeros(6), p.copy()
        points = 0
        for i in range(n):
            q[0] = p[0] + i * step[0]
            q[1] = p[1] + i * step[1]
            q[2] = p[2] + i * step[2]
            count, _, _ = kernel(consts, rim, edge, R, q, v, w, wrench)
            points += count
        return points

    return sweep


_sweep = _sweeper(contact_load)
_sweep_frozen = _sweeper(frozen_contact_load)


def _timed(f, *args) -> float:
    """Wall time of one call f(*args) [s]."""
    start = time.perf_counter()
    f(*args)
    return time.perf_counter() - start


def compiled(cases: dict, v: np.ndarray, w: np.ndarray, unit: float, n: int = 20_000) -> None:
    """us per call of the kernel and of the frozen one from njit loops, interleaved; the
    wrapper's and numpy's cost; golden sections per call."""
    consts, rim, edge = pack(ENV)
    step = np.array([1e-12, -1e-12, -1e-13])  # 0.02 um over the sweep: the contacts persist
    print(f"contact_load (numba) from an njit loop of {n} calls over a slowly moving pose, best of"
          " 15 interleaved with the frozen kernel before issue 11 (same bits); the Python"
          " wrapper and numpy `_contact_load`, best of 5 x 2000; golden sections per call"
          " (rim, edge)")  # fmt: skip
    for name, (rot, pos) in cases.items():
        R, p = np.ascontiguousarray(rot, dtype=float), np.array(pos, dtype=float)
        args = (consts, rim, edge, R, p, v, w)
        _sweep(*args, 10, step), _sweep_frozen(*args, 10, step)  # compile
        t_new = t_old = math.inf
        for _ in range(15):
            t_new = min(t_new, _timed(_sweep, *args, n, step) / n)
            t_old = min(t_old, _timed(_sweep_frozen, *args, n, step) / n)
        points = _sweep(*args, n, step) / n
        wrap = partial(contact_load_compiled, ENV, R, p, v, w)
        ref = partial(_contact_load, ENV, R, p, v, w)
        t_wrap, t_ref = (min(timeit.repeat(f, number=2000, repeat=5)) / 2000 for f in (wrap, ref))
        g_rim, g_edge = refinements(ENV, R, p, v, w)
        o_rim, o_edge = refinements(ENV, R, p, v, w, old_rule=True)
        print(
            f"  {name:44s} njit {t_new * 1e6:6.3f} us = {t_new / unit:5.2f} crba (before"
            f" {t_old * 1e6:6.3f} us, {t_old / t_new:4.2f}x)  wrapper {t_wrap * 1e6:5.2f} us"
            f"  numpy {t_ref * 1e6:6.1f} us  ({points:.1f} points, golden {g_rim}+{g_edge},"
            f" 50 um rule {o_rim}+{o_edge})"
        )


@njit(cache=True)
def _replay(consts, rim, edge, poses, frozen):
    """One kernel call per row of poses (R (9), p, v, w), the new or the frozen kernel."""
    wrench = np.zeros(6)
    points = 0
    for k in range(poses.shape[0]):
        R = poses[k, :9].copy().reshape(3, 3)
        p, v, w = poses[k, 9:12].copy(), poses[k, 12:15].copy(), poses[k, 15:18].copy()
        if frozen:
            count, _, _ = frozen_contact_load(consts, rim, edge, R, p, v, w, wrench)
        else:
            count, _, _ = contact_load(consts, rim, edge, R, p, v, w, wrench)
        points += count
    return points


def _record(arm: Arm, offset) -> tuple[Environment, np.ndarray]:
    """The fixture's 10 s run (as `bench_simulate.fixture_run`) with the contact kernel's
    inputs at the start of every plant step: (environment, (steps, 19) rows R, p, v, w, in
    contact). The plant runs with ``dynamics="pinocchio"``: its steps call
    `_plant_kernels.frozen_step` from Python, where the spy sees them (the compiled period calls
    it inside numba); the two agree to rounding (tests/test_plant.py)."""
    from bench_simulate import fixture_setup

    import spacepeg.plant.composed as plant_module
    from spacepeg.simulate import simulate_assembly

    rows = []
    real = plant_module.frozen_step

    def spy(start, dynamics, servo, rule, contact, out):
        _, v0 = start
        J, p0, R0 = dynamics[2:5]
        result = real(start, dynamics, servo, rule, contact, out)
        twist = J @ v0
        rows.append(np.concatenate([np.ravel(R0), p0, twist, [result[1]]]))
        return result

    plant, controller = fixture_setup(arm, offset, dynamics="pinocchio")
    plant_module.frozen_step = spy
    try:
        simulate_assembly(plant, controller, t_end=10.0)
    finally:
        plant_module.frozen_step = real
    if not rows:
        raise RuntimeError("no plant step reached the spy: the plant no longer calls "
                           "plant.frozen_step per step")  # fmt: skip
    return plant.environment, np.array(rows)


def replay(unit: float) -> None:
    """us per call over the fixture's recorded poses in contact, new and frozen kernel."""
    arm = Arm.paper()
    print("the fixture's poses at the start of each plant step in contact, one kernel call"
          " each; best of 15 interleaved")  # fmt: skip
    for label, offset in (("fixture, hole found", (0.004, 0.002)),
                          ("fixture, hole never found", (0.0, 0.011))):  # fmt: skip
        env, rows = _record(arm, offset)
        poses = np.ascontiguousarray(rows[rows[:, 18] > 0, :18])
        consts, rim, edge = pack(env)
        _replay(consts, rim, edge, poses[:2], False), _replay(consts, rim, edge, poses[:2], True)
        t_new = t_old = math.inf
        for _ in range(15):
            t_new = min(t_new, _timed(_replay, consts, rim, edge, poses, False))
            t_old = min(t_old, _timed(_replay, consts, rim, edge, poses, True))
        t_new, t_old = t_new / len(poses), t_old / len(poses)
        golden = np.array([refinements(env, r[:9].reshape(3, 3), r[9:12], r[12:15], r[15:18])
                           for r in poses[::10]])  # fmt: skip
        old = np.array([refinements(env, r[:9].reshape(3, 3), r[9:12], r[12:15], r[15:18], True)
                        for r in poses[::10]])  # fmt: skip
        points = _replay(consts, rim, edge, poses, False) / len(poses)
        print(
            f"  {label:28s} {len(poses):5d} poses: njit {t_new * 1e6:6.3f} us = "
            f"{t_new / unit:5.2f} crba (before {t_old * 1e6:6.3f} us, {t_old / t_new:4.2f}x)"
            f"  ({points:.1f} points, golden {golden[:, 0].mean():.2f}+{golden[:, 1].mean():.2f}"
            f" per call; 50 um rule {old[:, 0].mean():.2f}+{old[:, 1].mean():.2f})"
        )


if __name__ == "__main__":
    main()
