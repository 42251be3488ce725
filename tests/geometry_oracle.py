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
