"""Timing of `spacepeg.contact.contact`, the call a simulator makes at every integration step,
and of its compiled twin `spacepeg._kernels.contact_load` (the frozen integrator's).

Run: PYTHONPATH=src python benchmarks/bench_contact.py
"""

from __future__ import annotations

import math
import timeit
from functools import partial

import numpy as np
from numba import njit

from spacepeg._kernels import contact_load, contact_load_compiled, pack
from spacepeg.contact import Environment, _contact_load, contact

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


def main() -> None:
    v, w = np.array([0.004, -0.002, -0.013]), np.array([0.01, -0.02, 0.005])
    cases = {
        "free, 50 mm above the plate": (DOWN, [0.0, 0.0, S + 0.05]),
        "free, centred 10 mm deep in the bore": (DOWN, [0.0, 0.0, S - 0.010]),
        "free, 2 mm off-axis above the chamfer": (DOWN, [0.002, 0.0, S - 1.0e-3]),
        "flat on the plate (21 rim-plane)": (DOWN, [0.038, 0.0, S - 2e-6]),
        "tilted 5 deg on the plate (1 rim-plane)": on_plate_tilted(),
        "on the chamfer, 2 mm off-axis": (DOWN, [0.002, 0.0, S - 1.79e-3]),
        "jammed, tilted 3.9 deg (rim-bore + edge)": jammed(),
        "pressed on the bore wall (4 points)": (DOWN, [0.205e-3, 0.0, S - 0.010]),
    }
    print(f"contact(), n_rim = {ENV.n_rim}, n_edge = {ENV.n_edge}; best of 7 x 5000 calls")
    for name, (rot, pos) in cases.items():
        call = partial(contact, ENV, rot, np.array(pos), v, w)
        kinds = call().kinds
        t = min(timeit.repeat(call, number=5000, repeat=7)) / 5000
        print(f"  {name:42s} {t * 1e6:7.1f} us  {len(kinds):2d} points {set(kinds) or ''}")
    compiled(cases, v, w)


@njit(cache=True)
def _sweep(consts, rim, edge, R, p, v, w, n, step):
    """n calls of contact_load from compiled code, the tip moving by `step` [m] per call."""
    wrench, q = np.zeros(6), p.copy()
    points = 0
    for i in range(n):
        q[0] = p[0] + i * step[0]
        q[1] = p[1] + i * step[1]
        q[2] = p[2] + i * step[2]
        count, _, _ = contact_load(consts, rim, edge, R, q, v, w, wrench)
        points += count
    return points


def compiled(cases: dict, v: np.ndarray, w: np.ndarray, n: int = 100_000) -> None:
    """us per call of the kernel from an njit loop and via its wrapper, next to numpy's."""
    consts, rim, edge = pack(ENV)
    step = np.array([1e-12, -1e-12, -1e-13])  # 0.1 um over the sweep: the contacts persist
    print(f"contact_load (numba) from an njit loop of {n} calls over a slowly moving pose, best of"
          " 5; the Python wrapper and numpy `_contact_load`, best of 7 x 5000")  # fmt: skip
    for name, (rot, pos) in cases.items():
        R, p = np.ascontiguousarray(rot, dtype=float), np.array(pos, dtype=float)
        _sweep(consts, rim, edge, R, p, v, w, 10, step)  # compiled (or loaded from the cache)
        t_njit = min(timeit.repeat(lambda R=R, p=p: _sweep(consts, rim, edge, R, p, v, w, n, step),
                                   number=1, repeat=5)) / n  # fmt: skip
        points = _sweep(consts, rim, edge, R, p, v, w, n, step) / n
        wrap = partial(contact_load_compiled, ENV, R, p, v, w)
        ref = partial(_contact_load, ENV, R, p, v, w)
        t_wrap, t_ref = (min(timeit.repeat(f, number=5000, repeat=7)) / 5000 for f in (wrap, ref))
        print(
            f"  {name:42s} njit {t_njit * 1e6:6.3f} us  wrapper {t_wrap * 1e6:5.2f} us  numpy"
            f" {t_ref * 1e6:5.1f} us  ({points:.1f} points)"
        )


if __name__ == "__main__":
    main()
