"""An independent geometric oracle for the contact model: how deep do the two solids overlap?

The exact solids, built from the documented geometry only (contact.py's module docstring), not
from the contact model's code: the plate is the intersection of half-planes in each meridian
half-plane (bore r >= a, top z <= S, chamfer), opened by the hole's edge radius r_e (both
corners are convex), cut by the plate's bottom and its square sides. The peg is sampled densely
on its surface: the flat tip, the fillet torus and the cylindrical side. The overlap of a pose
is the largest depth of a peg surface point inside the plate solid (any overlap of the two
solids puts a point of the peg's surface inside the plate). Sampling finds it in two stages: a
coarse grid over the whole surface, then two finer local grids around each part's deepest
samples in every azimuth sector, so the estimate never exceeds the true overlap and lies
within a fraction of a micrometre of it.

Vectorised over poses: arrays of shape (n, ...) throughout.
"""

from __future__ import annotations

import math

import numpy as np

from spacepeg.contact import Environment


class PlateSolid:
    """Depth of world points inside the plate [m] (> 0 inside, < 0 outside near the hole)."""

    def __init__(self, env: Environment) -> None:
        hole = env.hole
        self.cx, self.cy = hole.center
        self.S, self.bottom, self.half = (
            hole.surface_z,
            hole.surface_z - hole.thickness,
            (hole.plate_half_size),
        )
        self.a, self.c, self.re = hole.radius, hole.chamfer, hole.edge_radius
        s2 = math.sqrt(2.0)
        re = self.re
        # eroded half-planes h_i(r, z) >= re; their boundary lines' intersections A, B
        # h1 = r - a; h2 = S - z; h3 = ((r - a) - (z - (S - c))) / sqrt2
        za = None  # A: r = a + re and h3 = re
        ra = self.a + re
        za = (self.S - self.c) + (ra - self.a) - re * s2
        zb = self.S - re  # B: z = S - re and h3 = re
        rb = self.a + (zb - (self.S - self.c)) + re * s2
        self.A, self.B = np.array([ra, za]), np.array([rb, zb])

    def _h(self, r, z):
        s2 = math.sqrt(2.0)
        return r - self.a, self.S - z, ((r - self.a) - (z - (self.S - self.c))) / s2

    def depth(self, pts: np.ndarray) -> np.ndarray:
        """Depth [m] of points (..., 3) inside the plate; negative outside (a distance there)."""
        x, y, z = pts[..., 0] - self.cx, pts[..., 1] - self.cy, pts[..., 2]
        r = np.hypot(x, y)
        h1, h2, h3 = self._h(r, z)
        re = self.re
        inside_e = (h1 >= re) & (h2 >= re) & (h3 >= re)
        # distance to the eroded convex region E outside it: its boundary is the ray down from
        # A along r = a + re, the segment AB and the ray outward from B along z = S - re
        d_ray1 = np.where(
            z <= self.A[1], np.abs(r - self.A[0]), np.hypot(r - self.A[0], z - self.A[1])
        )
        d_ray2 = np.where(
            r >= self.B[0], np.abs(z - self.B[1]), np.hypot(r - self.B[0], z - self.B[1])
        )
        ab = self.B - self.A
        t = np.clip(((r - self.A[0]) * ab[0] + (z - self.A[1]) * ab[1]) / (ab @ ab), 0.0, 1.0)
        d_seg = np.hypot(r - (self.A[0] + t * ab[0]), z - (self.A[1] + t * ab[1]))
        dist_e = np.minimum(np.minimum(d_ray1, d_ray2), d_seg)
        profile = np.where(inside_e, np.minimum(np.minimum(h1, h2), h3), re - dist_e)
        sides = np.minimum(self.half - np.abs(x), self.half - np.abs(y))
        return np.minimum(np.minimum(profile, z - self.bottom), sides)


def _surface(env: Environment, phi: np.ndarray, t: np.ndarray, part: str) -> np.ndarray:
    """Peg surface points in the tool frame, (..., 3), of the parameters phi [rad], t.

    part "fillet": t = psi in [0, pi/2] from the outward radial toward the tip (+z);
    "side": t = z_tool in [-length, -rho]; "tip": t = radius in [0, R - rho] at z_tool = 0.
    """
    R, rho = env.peg.radius, env.peg.edge_radius
    c, s = np.cos(phi), np.sin(phi)
    if part == "fillet":
        rr, zz = R - rho + rho * np.cos(t), -rho + rho * np.sin(t)
    elif part == "side":
        rr, zz = np.full_like(t, R), t
    else:
        rr, zz = t, np.zeros_like(t)
    return np.stack([rr * c, rr * s, zz], axis=-1)


def overlap(
    env: Environment, rotations: np.ndarray, positions: np.ndarray, refine: int = 4
) -> np.ndarray:
    """Largest depth [m] of the peg's surface inside the plate, per pose; (n,).

    rotations: (n, 3, 3) tool orientations; positions: (n, 3) tool origins (tip centres) [m].
    The side is sampled up to 35 mm above the tip: enough for tips at most 25 mm deep.
    refine: local grid stages (0: the coarse grid only, a rougher lower bound).
    """
    plate = PlateSolid(env)
    R, rho, L = env.peg.radius, env.peg.edge_radius, env.peg.length
    ranges = {"fillet": (0.0, math.pi / 2), "side": (-min(L, 0.035), -rho), "tip": (0.0, R - rho)}
    counts = {"fillet": 7, "side": 36, "tip": 12}
    n, n_phi, n_sect, n_seed = len(positions), 180, 12, 4
    best = np.full(n, -np.inf)
    for part, (lo, hi) in ranges.items():
        phi = np.linspace(0.0, 2 * np.pi, n_phi, endpoint=False)
        t = np.linspace(lo, hi, counts[part])
        dphi, dt = phi[1] - phi[0], t[1] - t[0]
        P, T = np.meshgrid(phi, t, indexing="ij")  # (n_phi, n_t)
        world = np.einsum("nij,abj->nabi", rotations, _surface(env, P, T, part))
        d = plate.depth(world + positions[:, None, None, :])  # (n, n_phi, n_t)
        best = np.maximum(best, d.max(axis=(1, 2)))
        # seeds: the deepest sample of each azimuth sector, the n_seed deepest sectors
        per = d.reshape(n, n_sect, -1)
        arg = per.argmax(axis=2)
        top = np.argsort(-per.max(axis=2), axis=1)[:, :n_seed]
        arg = np.take_along_axis(arg, top, 1)
        ip = arg // len(t) + top * (n_phi // n_sect)
        sp, st = phi[ip], t[arg % len(t)]  # (n, n_seed)
        g = np.linspace(-1.0, 1.0, 9)
        for _ in range(refine):  # local 9 x 9 grids over +-1 step, the step shrinking 4x each time
            lp = sp[..., None, None] + dphi * g[:, None]
            lt = np.clip(st[..., None, None] + dt * g[None, :], lo, hi)
            lp, lt = np.broadcast_arrays(lp, lt)
            w = np.einsum("nij,nsabj->nsabi", rotations, _surface(env, lp, lt, part))
            dd = plate.depth(w + positions[:, None, None, None]).reshape(n, n_seed, -1)
            k = dd.argmax(axis=2)[..., None]
            sp = np.take_along_axis(lp.reshape(n, n_seed, -1), k, 2)[..., 0]
            st = np.take_along_axis(lt.reshape(n, n_seed, -1), k, 2)[..., 0]
            dphi, dt = dphi / 4, dt / 4
            best = np.maximum(best, dd.max(axis=(1, 2)))
    return best


def overlaps(env: Environment, rotations, positions, refine: int = 4, chunk: int = 250):
    """`overlap` in chunks of poses (bounded memory): (n,) [m]."""
    out = [overlap(env, rotations[i : i + chunk], positions[i : i + chunk], refine)
           for i in range(0, len(positions), chunk)]  # fmt: skip
    return np.concatenate(out)


# --- the same oracle compiled: one pose at a time, the same grids and stages -------------------

try:
    from numba import njit
except ImportError:  # pragma: no cover - numba is a dependency of the package
    njit = None


def _plate_constants(env: Environment) -> np.ndarray:
    """PlateSolid's numbers for the compiled depth: cx, cy, S, bottom, half, a, c, re, A, B."""
    p = PlateSolid(env)
    return np.array([p.cx, p.cy, p.S, p.bottom, p.half, p.a, p.c, p.re, *p.A, *p.B], float)


def _compiled_depth(k, x, y, z):  # PlateSolid.depth of one point, the same formulas
    s2 = math.sqrt(2.0)
    cx, cy, S, bottom, half, a, c, re = k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7]
    ar, az, br, bz = k[8], k[9], k[10], k[11]
    x, y = x - cx, y - cy
    r = math.hypot(x, y)
    h1, h2, h3 = r - a, S - z, ((r - a) - (z - (S - c))) / s2
    if h1 >= re and h2 >= re and h3 >= re:
        profile = min(h1, h2, h3)
    else:
        d1 = abs(r - ar) if z <= az else math.hypot(r - ar, z - az)
        d2 = abs(z - bz) if r >= br else math.hypot(r - br, z - bz)
        abr, abz = br - ar, bz - az
        t = ((r - ar) * abr + (z - az) * abz) / (abr * abr + abz * abz)
        t = min(max(t, 0.0), 1.0)
        d3 = math.hypot(r - (ar + t * abr), z - (az + t * abz))
        profile = re - min(d1, d2, d3)
    return min(profile, z - bottom, half - abs(x), half - abs(y))


def _compiled_overlap(k, rots, positions, geo, refine):  # `overlap`, one pose at a time
    n = positions.shape[0]
    R_peg, rho, L = geo[0], geo[1], geo[2]
    out = np.full((n, 3), -np.inf)
    g = np.linspace(-1.0, 1.0, 9)
    n_phi, n_sect, n_seed = 180, 12, 4
    per_sect = n_phi // n_sect
    for part in range(3):  # fillet, side, tip
        if part == 0:
            lo, hi, nt = 0.0, math.pi / 2, 7
        elif part == 1:
            lo, hi, nt = -min(L, 0.035), -rho, 36
        else:
            lo, hi, nt = 0.0, R_peg - rho, 12
        phi = np.linspace(0.0, 2 * np.pi, n_phi + 1)[:n_phi]
        tt = np.linspace(lo, hi, nt)
        for m in range(n):
            R, p = rots[m], positions[m]
            sect_best = np.full(n_sect, -np.inf)
            sect_phi, sect_t = np.zeros(n_sect), np.zeros(n_sect)
            best = -np.inf
            for i in range(n_phi):
                cph, sph = math.cos(phi[i]), math.sin(phi[i])
                for j in range(nt):
                    d = _compiled_surface_depth(k, R, p, R_peg, rho, part, cph, sph, tt[j])
                    s = i // per_sect
                    if d > sect_best[s]:
                        sect_best[s], sect_phi[s], sect_t[s] = d, phi[i], tt[j]
                    best = max(best, d)
            order = np.argsort(-sect_best)[:n_seed]
            dphi, dt = phi[1] - phi[0], tt[1] - tt[0]
            for q in range(n_seed):
                sp, st = sect_phi[order[q]], sect_t[order[q]]
                dp, dtt = dphi, dt
                for _ in range(refine):
                    bd, bp, bt = -np.inf, sp, st
                    for a in range(9):
                        lp = sp + dp * g[a]
                        cph, sph = math.cos(lp), math.sin(lp)
                        for b in range(9):
                            lt = min(max(st + dtt * g[b], lo), hi)
                            d = _compiled_surface_depth(k, R, p, R_peg, rho, part, cph, sph, lt)
                            if d > bd:
                                bd, bp, bt = d, lp, lt
                    sp, st = bp, bt
                    dp, dtt = dp / 4, dtt / 4
                    best = max(best, bd)
            out[m, part] = best
    return out


def _compiled_surface_depth(k, R, p, R_peg, rho, part, c, s, t):  # `_surface`, then the depth
    if part == 0:
        rr, zz = R_peg - rho + rho * math.cos(t), -rho + rho * math.sin(t)
    elif part == 1:
        rr, zz = R_peg, t
    else:
        rr, zz = t, 0.0
    lx, ly = rr * c, rr * s
    x = R[0, 0] * lx + R[0, 1] * ly + R[0, 2] * zz + p[0]
    y = R[1, 0] * lx + R[1, 1] * ly + R[1, 2] * zz + p[1]
    z = R[2, 0] * lx + R[2, 1] * ly + R[2, 2] * zz + p[2]
    return _compiled_depth(k, x, y, z)


if njit is not None:
    _compiled_depth = njit(cache=True, inline="always")(_compiled_depth)
    _compiled_surface_depth = njit(cache=True, inline="always")(_compiled_surface_depth)
    _compiled_overlap = njit(cache=True)(_compiled_overlap)


def fast_overlaps(env: Environment, rotations, positions, refine: int = 4, parts: bool = False):
    """`overlaps` compiled: the same grids and local stages, one pose at a time (about 50 times
    faster); (n,) [m], or (n, 3) per part (fillet, side, tip) with ``parts=True``."""
    geo = np.array([env.peg.radius, env.peg.edge_radius, env.peg.length])
    out = _compiled_overlap(_plate_constants(env), np.ascontiguousarray(rotations, float),
                            np.ascontiguousarray(positions, float), geo, int(refine))  # fmt: skip
    return out if parts else out.max(axis=1)
