"""The simulator's compiled hot paths (numba): the contact kernel and the plant sub-steps.

One module on purpose: numba's on-disk cache checks only the file that defines a function, so
a compiled caller in another file would keep running a stale copy of an edited kernel.

Every kernel releases the GIL while it runs (``nogil=True``: none touches a Python object, and
the results are the same bits): in a dask worker the event loop's chores then run beside a
run's compiled parts instead of stopping them (docs/performance.md, Campaigns).

## The contact kernel

A compiled twin of `contact._contact_load` for the simulator's sub-step loop.

`contact_load` evaluates the same contact model as `spacepeg.contact` (its module docstring):
rim spheres against the eroded hole profile, entry-edge spheres against the peg's side (each
moved to its circle's maximum of depth where it is a discrete maximum: `contact`'s refinement),
Hunt-Crossley normal forces max(0, K delta^1.5 (1 + 1.5 alpha delta_dot)), regularised Coulomb
friction and the wrench about the tool origin. It follows `_rim`, `_edge`, `_points` and
`_load` branch for branch, one sphere at a time in scalar loops without temporary arrays (rim
points, then edge points, in the order of `contact`); only the rounding differs (summation
order, no BLAS, x^-0.25 as 1 / sqrt(sqrt(x))). It is `@njit(cache=True, nogil=True)` without
fastmath and with numpy's error model (a float division by zero gives inf / nan like numpy,
never an exception), so other compiled code (`frozen_step`) calls it without Python overhead;
`contact_load_compiled` is its Python wrapper with `_contact_load`'s return convention.

The scalar bounds of `_points` (the peg's lowest point, the rim circle's reach, the edge
circle's distance from the axis) only skip work: here they carry a margin of `_MARGIN` so that
rounding in a bound can never drop a point the full evaluation would find; the plate-square,
below-plate and axial filters are applied to every sphere.

Other shortcuts change no bit of the result either (`tests/frozen_kernel.py` keeps the
straightforward kernel they replaced and `tests/test_kernels.py` compares the two bit for bit):
a fixed sphere whose depth says it cannot touch is not processed further, depths that are
exact without a square root skip it (`_rim_depth`), and the first `_TABLED_STEPS` steps of
each golden section read their points' (cos, sin) from `pack`'s per-sphere table
(`_golden_points`).

Inputs are unchecked by design (no typed errors inside the kernel). Units: SI (m, s, N, N m);
consts as laid out by the index constants below. `tests/test_kernels.py` checks the
kernel against `contact.contact` and `contact._contact_load`.

## The plant's sub-steps

The plant's contact sub-steps inside one 1 ms measurement step (`frozen_step`).

`spacepeg.plant` integrates the arm with semi-implicit Euler, the joint servo's stiffness K
and damping D taken implicitly (its module docstring):

    (M + h D + h^2 K) v+ = M v + h (tau_c + K_v t - K q - b + J^T w_c(x, x_dot)),   q+ = q + h v+

A Hertz contact needs sub-steps of a few microseconds, but over one 1 ms step the arm moves
by micrometres: its inertia M, bias b and tool Jacobian J change by parts in 10^5. The
"frozen" integrator therefore evaluates Pinocchio once per measurement step and takes the
sub-steps here with M, b and J held and the tool pose linearised about the step's start,

    p = p0 + J_v (q - q0),   R = exp([J_w (q - q0)]x) R0,   twist = J v,

which leaves only the contact (`contact_load`) and 7x7 products per sub-step.
The neglected terms are second order in the step's joint motion (|dq| ~ 1e-5 rad: tool error
~ 1e-10 m against micrometre penetrations). `tests/test_simulate.py` compares it with the
"full" integrator, which calls Pinocchio at every sub-step.

Units: SI throughout (rad, rad/s, N m, m, N, s).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .contact import INV_PHI, REFINE_GAIN, REFINE_REACH, REFINE_STEPS, Environment

__all__ = [
    "N_CONSTS",
    "chain_dynamics",
    "contact_load",
    "contact_load_compiled",
    "frozen_period",
    "frozen_step",
    "pack",
    "right_pinv",
    "sense",
    "substeps",
]

# --- layout of `consts` (every scalar the kernel reads) ---------------------------------------
CX, CY = 0, 1
"""Hole axis (world x, y) [m]."""
SURFACE_Z = 2
"""Plate top z [m]."""
BOTTOM = 3
"""Plate bottom z, surface_z - thickness [m]."""
HALF = 4
"""Plate half-size about the hole axis [m]."""
HOLE_RADIUS = 5
"""Bore radius a [m]."""
RB, ZC, UB, L2 = 6, 7, 8, 9
"""Eroded profile: bore line r = rb, entry-edge arc centre z = zc, chamfer run ub, l2 = 2 ub [m]."""
REACH = 10
"""rho + r_e: contact distance of a rim sphere from the eroded profile [m]."""
RHO, RE = 11, 12
"""Peg's tip fillet radius rho and the hole's edge radius r_e [m]."""
INV_RHO, INV_RE = 13, 14
"""1 / rho, 1 / r_e [1/m]."""
CK = 15
"""(4/3) E* [Pa]."""
SIDE = 16
"""peg radius + r_e: contact distance of an edge sphere centre from the peg axis [m]."""
PEG_RADIUS, PEG_LENGTH = 17, 18
"""Peg radius and tip-to-flange length [m]."""
K_EDGE = 19
"""Hertz constant of an edge sphere on the peg side [N/m^1.5]."""
HC = 20
"""1.5 alpha, the Hunt-Crossley damping factor [s/m]."""
MU = 21
"""Coulomb coefficient [-]."""
V_EPS2 = 22
"""Squared friction regularisation speed [m^2/s^2]."""
V_EPS = 23
"""Friction regularisation speed [m/s] (friction damping mu sum(F_n) / v_eps)."""
RIM_RADIUS = 24
"""Radius of the rim spheres' centre circle, peg radius - rho [m]."""
R2_TOP = 25
"""(rb + ub + _MARGIN)^2 [m^2] (inf if ub <= 0): a rim sphere centre at a squared radius
r2 >= R2_TOP from the hole axis has u = r - rb >= ub however sqrt(r2) and r - rb round, so it
lies over the flat top (or inside below it) (`_rim_depth`)."""
N_CONSTS = 26
"""Length of `consts`."""

_S2 = math.sqrt(2.0)
_INV_S2 = 1.0 / _S2  # the chamfer face's normal components, as contact._FACE_NR / _FACE_NZ
_MARGIN = 1e-9
"""Slack of the scalar skip bounds [m], far above their rounding (~1e-16 m)."""
_TABLED_STEPS = min(8, REFINE_STEPS)
"""Golden-section steps whose points `pack` tabulates per sphere (2^(k + 1) entries each)."""


def _pack(env: Environment) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    c, k, peg, hole = env.derived, env.derived.k, env.peg, env.hole
    consts = np.empty(N_CONSTS)
    consts[CX], consts[CY] = c.cx, c.cy
    consts[SURFACE_Z], consts[BOTTOM], consts[HALF] = hole.surface_z, c.bottom, hole.plate_half_size
    consts[HOLE_RADIUS] = hole.radius
    consts[RB], consts[ZC], consts[UB], consts[L2] = c.rb, c.zc, c.ub, c.l2
    consts[REACH], consts[RHO], consts[RE] = k.reach, k.rho, k.re
    consts[INV_RHO], consts[INV_RE], consts[CK], consts[SIDE] = k.inv_rho, k.inv_re, k.ck, k.side
    consts[PEG_RADIUS], consts[PEG_LENGTH] = peg.radius, peg.length
    consts[K_EDGE] = c.k_edge[0]
    consts[HC], consts[MU], consts[V_EPS2] = k.hc, k.mu, k.v_eps2
    consts[V_EPS] = env.friction_velocity
    consts[RIM_RADIUS] = c.rim_radius
    consts[R2_TOP] = (c.rb + c.ub + _MARGIN) ** 2 if c.ub > 0.0 else math.inf
    width = 3 + 2 * (2 << _TABLED_STEPS)  # the centre, then the refinement's table
    rim, edge = np.empty((len(c.rim), width)), np.empty((len(c.edge), width))
    rim[:, :3], edge[:, :3] = c.rim, c.edge
    _golden_points(len(c.rim), c.rim_radius, rim)
    _golden_points(len(c.edge), c.rb, edge)
    for a in (consts, rim, edge):
        a.flags.writeable = False
    return consts, rim, edge


_PACKS: dict[int, tuple[Environment, tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
_PACKS_MAX = 32


def pack(env: Environment) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The kernel's inputs of an Environment: (consts, rim, edge), read-only arrays.

    consts: (N_CONSTS,) float64, indexed by this module's constants (CX, ..., R2_TOP). rim:
    (n_rim, 3 + 2^(_TABLED_STEPS + 2)): columns 0-2 the rim sphere centres in the tool frame [m]
    (env.derived.rim), then each sphere's table of the refinement's first points
    (`_golden_points`). edge: (n_edge, same width): columns 0-2 the entry-edge sphere centres in
    the world [m] (env.derived.edge), then their table.

    Cached per Environment object: a few recent ones, keyed by id and held alive so that the
    id cannot be reused while its entry exists.
    """
    hit = _PACKS.get(id(env))
    if hit is not None and hit[0] is env:
        return hit[1]
    packed = _pack(env)
    if len(_PACKS) >= _PACKS_MAX:
        del _PACKS[next(iter(_PACKS))]  # the oldest entry
    _PACKS[id(env)] = (env, packed)
    return packed


@njit(cache=True, inline="always")
def _add_point(
    acc: tuple,
    stiff: float,
    depth: float,
    nx: float,
    ny: float,
    nz: float,
    ax: float,
    ay: float,
    az: float,
    vx: float,
    vy: float,
    vz: float,
    wx: float,
    wy: float,
    wz: float,
    hc: float,
    mu: float,
    v_eps2: float,
) -> tuple:
    """acc plus one point's Hunt-Crossley normal force and regularised Coulomb friction (as
    contact._load); acc = (force (3); m_xy, m_xz, m_yx, m_yz, m_zx, m_zy; stiffness; sum F_n),
    m_ij = sum arm_i force_j, a tuple of 11 floats (registers, not a heap array). n: the unit
    normal; a: the point's arm from the tool origin."""
    ux = vx + (az * wy - ay * wz)  # v + w x arm
    uy = vy + (ax * wz - az * wx)
    uz = vz + (ay * wx - ax * wy)
    vn = ux * nx + uy * ny + uz * nz  # minus the penetration rate
    sx, sy, sz = ux - vn * nx, uy - vn * ny, uz - vn * nz
    fn = max(stiff * depth * math.sqrt(depth) * (1.0 - hc * vn), 0.0)
    drag = mu * fn / math.sqrt(sx * sx + sy * sy + sz * sz + v_eps2)
    gx, gy, gz = fn * nx - drag * sx, fn * ny - drag * sy, fn * nz - drag * sz
    return (
        acc[0] + gx,
        acc[1] + gy,
        acc[2] + gz,
        acc[3] + ax * gy,
        acc[4] + ax * gz,
        acc[5] + ay * gx,
        acc[6] + ay * gz,
        acc[7] + az * gx,
        acc[8] + az * gy,
        acc[9] + 1.5 * fn / max(depth, 1e-12),
        acc[10] + fn,
    )


@njit(cache=True, inline="always")
def _rim_depth(consts: np.ndarray, r2: float, z: float) -> tuple[float, bool]:
    """(depth, inside) of a rim sphere centre at squared radius r2 [m^2] from the hole axis and
    height z [m]: contact._profile_depth(sqrt(r2), z) bit for bit, and whether the centre is
    inside the eroded profile (nr > nz).

    Cheaper than the plain formula, same bits: over the flat top (r2 >= R2_TOP, s >= ub) the
    closest point has h = l2 / 2 = ub exactly, so nr = +0 and dist = sqrt(nz^2) = nz; on the
    bore line nz = +0 and dist = |nr| (sqrt(x^2) = |x| in IEEE arithmetic; where x^2 underflows,
    reach - x rounds to reach either way).
    """
    ub, reach = consts[UB], consts[REACH]
    s = z - consts[ZC]
    if r2 >= consts[R2_TOP] and s >= ub:
        return reach - (s - ub), False
    u = math.sqrt(r2) - consts[RB]
    h = min(max(u + s, 0.0), consts[L2]) * 0.5
    nr, nz = min(u, ub) - h, max(s, 0.0) - h
    if nr > nz:
        return reach + max(s - ub, -u, (s - u) / _S2), True
    if nz == 0.0:
        return reach - abs(nr), False
    return reach - math.sqrt(nr * nr + nz * nz), False


@njit(cache=True, inline="always")
def _rim_depth_at(
    consts: np.ndarray, R: np.ndarray, px: float, py: float, pz: float, phi: float
) -> tuple[float, float, float, float]:
    """(depth, centre x, y, z) of the rim sphere at angle phi [rad] of the tip circle
    (contact._rim_depth_at); the centre relative to (cx, cy, 0) [m]."""
    rc = consts[RIM_RADIUS]
    return _rim_depth_of(consts, R, px, py, pz, rc * math.cos(phi), rc * math.sin(phi))


@njit(cache=True, inline="always")
def _edge_depth_at(
    consts: np.ndarray,
    px: float,
    py: float,
    pz: float,
    zx: float,
    zy: float,
    zz: float,
    psi: float,
) -> tuple[float, float, float]:
    """(depth, centre x, y) of the entry-edge sphere at angle psi [rad] against the peg side,
    depth -1 beyond the side's axial span (contact._edge_depth_at); world axes [m]."""
    rb = consts[RB]
    return _edge_depth_of(consts, px, py, pz, zx, zy, zz, rb * math.cos(psi), rb * math.sin(psi))


@njit(cache=True, nogil=True)
def _golden_points(n: int, radius: float, out: np.ndarray) -> None:
    """The refinement's first evaluation points on a circle of n spheres, tabulated.

    The golden section of sphere i starts from the bracket [x0 - step, x0 + step], x0 = i step,
    step = 2 pi / n, and each of its first `_TABLED_STEPS` steps goes one of two ways: its
    points form a binary tree fixed by i alone. out[i, 3 + 2 k], out[i, 4 + 2 k] = radius
    (cos x, sin x) of node k: k = 0, 1 the two starting points, then node k's children 2 k (the
    bracket's upper end dropped) and 2 k + 1 (its lower end dropped) from k = 1, as `_golden_rim`
    and `_golden_edge` number them. Computed by the same operations as theirs, so bit for bit
    what they would compute.
    """
    step = 2.0 * math.pi / n
    size = 2 << _TABLED_STEPS
    stack_a, stack_b = np.empty(size), np.empty(size)
    stack_x1, stack_x2 = np.empty(size), np.empty(size)
    stack_node, stack_depth = np.empty(size, np.int64), np.empty(size, np.int64)
    for i in range(n):
        x0 = i * step
        a, b = x0 - step, x0 + step
        x1, x2 = b - INV_PHI * (b - a), a + INV_PHI * (b - a)
        out[i, 3], out[i, 4] = radius * math.cos(x1), radius * math.sin(x1)
        out[i, 5], out[i, 6] = radius * math.cos(x2), radius * math.sin(x2)
        top = 0
        stack_a[0], stack_b[0], stack_x1[0], stack_x2[0] = a, b, x1, x2
        stack_node[0], stack_depth[0] = 1, 0
        top = 1
        while top > 0:
            top -= 1
            a, b, x1, x2 = stack_a[top], stack_b[top], stack_x1[top], stack_x2[top]
            node, depth = stack_node[top], stack_depth[top]
            if depth == _TABLED_STEPS:
                continue
            # f1 < f2: the lower end moves up, the new point is x2
            na = x1
            nx2 = na + INV_PHI * (b - na)
            k = 2 * node + 1
            out[i, 3 + 2 * k], out[i, 4 + 2 * k] = radius * math.cos(nx2), radius * math.sin(nx2)
            stack_a[top], stack_b[top], stack_x1[top], stack_x2[top] = na, b, x2, nx2
            stack_node[top], stack_depth[top] = k, depth + 1
            top += 1
            # otherwise: the upper end moves down, the new point is x1
            nb = x2
            nx1 = nb - INV_PHI * (nb - a)
            k = 2 * node
            out[i, 3 + 2 * k], out[i, 4 + 2 * k] = radius * math.cos(nx1), radius * math.sin(nx1)
            stack_a[top], stack_b[top], stack_x1[top], stack_x2[top] = a, nb, nx1, x1
            stack_node[top], stack_depth[top] = k, depth + 1
            top += 1


@njit(cache=True, inline="always")
def _rim_depth_of(
    consts: np.ndarray, R: np.ndarray, px: float, py: float, pz: float, a0: float, a1: float
) -> tuple[float, float, float, float]:
    """`_rim_depth_at` from a0, a1 = rc (cos phi, sin phi) [m]."""
    a2 = -consts[RHO]
    x = a0 * R[0, 0] + a1 * R[0, 1] + a2 * R[0, 2] + (px - consts[CX])
    y = a0 * R[1, 0] + a1 * R[1, 1] + a2 * R[1, 2] + (py - consts[CY])
    z = a0 * R[2, 0] + a1 * R[2, 1] + a2 * R[2, 2] + pz
    return _rim_depth(consts, x * x + y * y, z)[0], x, y, z


@njit(cache=True, inline="always")
def _edge_depth_of(
    consts: np.ndarray, px: float, py: float, pz: float, zx: float, zy: float, zz: float,
    c: float, s: float,
) -> tuple[float, float, float]:  # fmt: skip
    """`_edge_depth_at` from c, s = rb (cos psi, sin psi) [m]."""
    ex, ey = consts[CX] + c, consts[CY] + s
    qx, qy, qz = ex - px, ey - py, consts[ZC] - pz
    za = qx * zx + qy * zy + qz * zz
    if not (-consts[PEG_LENGTH] <= za <= -consts[RHO]):
        return -1.0, ex, ey
    return consts[SIDE] - math.sqrt(max(qx * qx + qy * qy + qz * qz - za * za, 1e-24)), ex, ey


@njit(cache=True, nogil=True)
def _golden_rim(
    consts: np.ndarray, rim: np.ndarray, i: int, R: np.ndarray, px: float, py: float, pz: float,
    x0: float, f0: float, half: float,
) -> tuple[float, float, float, float, float]:  # fmt: skip
    """contact._golden over the rim depth `_rim_depth_at` of sphere i: the best (phi, depth)
    and the centre there (x, y, z relative to (cx, cy, 0) [m]; NaN if phi = x0).

    The points of the first `_TABLED_STEPS` steps take rc (cos, sin) from `pack`'s table in
    rim[i, 3:] (`_golden_points`): the same bits without the trigonometry.
    """
    a, b = x0 - half, x0 + half
    x1, x2 = b - INV_PHI * (b - a), a + INV_PHI * (b - a)
    f1, u1, v1, w1 = _rim_depth_of(consts, R, px, py, pz, rim[i, 3], rim[i, 4])
    f2, u2, v2, w2 = _rim_depth_of(consts, R, px, py, pz, rim[i, 5], rim[i, 6])
    bx, bf = x0, f0
    bu = bv = bw = math.nan
    node = 1
    for k in range(REFINE_STEPS):
        if f1 > bf:
            bx, bf, bu, bv, bw = x1, f1, u1, v1, w1
        if f2 > bf:
            bx, bf, bu, bv, bw = x2, f2, u2, v2, w2
        if f1 < f2:
            a, x1, f1, u1, v1, w1 = x1, x2, f2, u2, v2, w2
            x2 = a + INV_PHI * (b - a)
            node = 2 * node + 1
            if k < _TABLED_STEPS:
                c, s = rim[i, 3 + 2 * node], rim[i, 4 + 2 * node]
                f2, u2, v2, w2 = _rim_depth_of(consts, R, px, py, pz, c, s)
            else:
                f2, u2, v2, w2 = _rim_depth_at(consts, R, px, py, pz, x2)
        else:
            b, x2, f2, u2, v2, w2 = x2, x1, f1, u1, v1, w1
            x1 = b - INV_PHI * (b - a)
            node = 2 * node
            if k < _TABLED_STEPS:
                c, s = rim[i, 3 + 2 * node], rim[i, 4 + 2 * node]
                f1, u1, v1, w1 = _rim_depth_of(consts, R, px, py, pz, c, s)
            else:
                f1, u1, v1, w1 = _rim_depth_at(consts, R, px, py, pz, x1)
    if f1 > bf:
        bx, bf, bu, bv, bw = x1, f1, u1, v1, w1
    if f2 > bf:
        bx, bf, bu, bv, bw = x2, f2, u2, v2, w2
    return bx, bf, bu, bv, bw


@njit(cache=True, nogil=True)
def _golden_edge(
    consts: np.ndarray, edge: np.ndarray, j: int, px: float, py: float, pz: float, zx: float,
    zy: float, zz: float, x0: float, f0: float, half: float,
) -> tuple[float, float, float, float]:  # fmt: skip
    """contact._golden over the entry-edge depth `_edge_depth_at` of sphere j: the best (psi,
    depth) and the centre's world x, y there [m] (NaN if psi = x0); the first `_TABLED_STEPS`
    steps from the table in edge[j, 3:], as `_golden_rim`."""
    a, b = x0 - half, x0 + half
    x1, x2 = b - INV_PHI * (b - a), a + INV_PHI * (b - a)
    f1, u1, v1 = _edge_depth_of(consts, px, py, pz, zx, zy, zz, edge[j, 3], edge[j, 4])
    f2, u2, v2 = _edge_depth_of(consts, px, py, pz, zx, zy, zz, edge[j, 5], edge[j, 6])
    bx, bf = x0, f0
    bu = bv = math.nan
    node = 1
    for k in range(REFINE_STEPS):
        if f1 > bf:
            bx, bf, bu, bv = x1, f1, u1, v1
        if f2 > bf:
            bx, bf, bu, bv = x2, f2, u2, v2
        if f1 < f2:
            a, x1, f1, u1, v1 = x1, x2, f2, u2, v2
            x2 = a + INV_PHI * (b - a)
            node = 2 * node + 1
            if k < _TABLED_STEPS:
                c, s = edge[j, 3 + 2 * node], edge[j, 4 + 2 * node]
                f2, u2, v2 = _edge_depth_of(consts, px, py, pz, zx, zy, zz, c, s)
            else:
                f2, u2, v2 = _edge_depth_at(consts, px, py, pz, zx, zy, zz, x2)
        else:
            b, x2, f2, u2, v2 = x2, x1, f1, u1, v1
            x1 = b - INV_PHI * (b - a)
            node = 2 * node
            if k < _TABLED_STEPS:
                c, s = edge[j, 3 + 2 * node], edge[j, 4 + 2 * node]
                f1, u1, v1 = _edge_depth_of(consts, px, py, pz, zx, zy, zz, c, s)
            else:
                f1, u1, v1 = _edge_depth_at(consts, px, py, pz, zx, zy, zz, x1)
    if f1 > bf:
        bx, bf, bu, bv = x1, f1, u1, v1
    if f2 > bf:
        bx, bf, bu, bv = x2, f2, u2, v2
    return bx, bf, bu, bv


@njit(cache=True, inline="always")
def _candidate(fm: float, f0: float, fp: float) -> bool:
    """contact._candidates' test of a sphere of depth f0 between its neighbours' fm and fp."""
    return f0 >= fm and f0 > fp and f0 > -REFINE_REACH


@njit(cache=True, inline="always")
def _rim_centre(
    rim: np.ndarray, i: int, R: np.ndarray, ox: float, oy: float, oz: float
) -> tuple[float, float, float]:
    """Centre of rim sphere i relative to (cx, cy, 0) [m]: R rim[i] + p - ctr."""
    a0, a1, a2 = rim[i, 0], rim[i, 1], rim[i, 2]
    x = a0 * R[0, 0] + a1 * R[0, 1] + a2 * R[0, 2] + ox
    y = a0 * R[1, 0] + a1 * R[1, 1] + a2 * R[1, 2] + oy
    z = a0 * R[2, 0] + a1 * R[2, 1] + a2 * R[2, 2] + oz
    return x, y, z


@njit(cache=True, inline="always")
def _rim_sphere_depth(
    consts: np.ndarray, rim: np.ndarray, i: int, R: np.ndarray, ox: float, oy: float, oz: float
) -> tuple[float, bool]:
    """(depth, inside) of fixed rim sphere i (`_rim_depth`)."""
    x, y, z = _rim_centre(rim, i, R, ox, oy, oz)
    return _rim_depth(consts, x * x + y * y, z)


@njit(cache=True, inline="always")
def _edge_sphere_depth(
    consts: np.ndarray, edge: np.ndarray, j: int, px: float, py: float, pz: float, zx: float,
    zy: float, zz: float,
) -> float:  # fmt: skip
    """Depth of fixed entry-edge sphere j against the peg side, -1 beyond its axial span."""
    qx, qy, qz = edge[j, 0] - px, edge[j, 1] - py, edge[j, 2] - pz
    za = qx * zx + qy * zy + qz * zz
    d = math.sqrt(max(qx * qx + qy * qy + qz * qz - za * za, 1e-24))
    return consts[SIDE] - d if za <= -consts[RHO] and za >= -consts[PEG_LENGTH] else -1.0


@njit(cache=True, nogil=True, error_model="numpy")
def contact_load(
    consts: np.ndarray,
    rim: np.ndarray,
    edge: np.ndarray,
    R: np.ndarray,
    p: np.ndarray,
    v: np.ndarray,
    w: np.ndarray,
    wrench_out: np.ndarray,
) -> tuple[int, float, float]:
    """Contact wrench, stiffness and friction damping of a tool pose and twist, nothing checked.

    Args:
        consts, rim, edge: `pack(env)`.
        R: (3, 3) tool orientation in world; p: (3,) tool origin (tip centre) [m].
        v: (3,) velocity of the tool origin [m/s]; w: (3,) angular velocity [rad/s]; world axes.
        wrench_out: (6,) written: [force N; torque N m about p] on the peg, world axes; zeros
            without a contact point.

    Returns:
        (number of contact points, stiffness sum(1.5 F_n / max(delta, 1e-12)) [N/m],
        friction damping mu sum(F_n) / v_eps [N s/m]), as `contact._contact_load`.
    """
    for i in range(6):
        wrench_out[i] = 0.0
    cx, cy = consts[CX], consts[CY]
    rho, re, reach = consts[RHO], consts[RE], consts[REACH]
    peg_r, peg_len = consts[PEG_RADIUS], consts[PEG_LENGTH]
    zx, zy, zz = R[0, 2], R[1, 2], R[2, 2]
    px, py, pz = p[0], p[1], p[2]
    sin_tilt = math.sqrt(max(0.0, 1.0 - zz * zz))
    # the sharp-edged cylinder's lowest point bounds the peg from below
    low = pz + min(0.0, -peg_len * zz) - peg_r * sin_tilt
    if low >= consts[SURFACE_Z] + _MARGIN:
        return 0, 0.0, 0.0
    vx, vy, vz, wx, wy, wz = v[0], v[1], v[2], w[0], w[1], w[2]
    hc, mu, v_eps2 = consts[HC], consts[MU], consts[V_EPS2]
    count = 0
    # force (3), m_ij = sum arm_i force_j (6), stiffness, sum F_n: registers, summed in the
    # order of the points
    acc = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    # rim: centres within (radius - rho) of the tip circle's centre; all inside the bore?
    reach_r = math.hypot(px - rho * zx - cx, py - rho * zy - cy) + peg_r - rho
    if reach_r > consts[HOLE_RADIUS] - rho - _MARGIN:
        rb, zc, ub, l2 = consts[RB], consts[ZC], consts[UB], consts[L2]
        half, bottom = consts[HALF], consts[BOTTOM]
        inv_rho, ck = consts[INV_RHO], consts[CK]
        ox, oy, oz = px - cx, py - cy, pz - 0.0  # p - ctr
        stiff_top = ck / math.sqrt(math.sqrt(inv_rho * (0.0 + inv_rho)))
        n_rim = rim.shape[0]
        step = 2.0 * math.pi / n_rim
        r2_top = consts[R2_TOP]
        # one pass in sphere order, the fixed depths of i - 1, i, i + 1 at hand (cyclic)
        f_last, ins_last = _rim_sphere_depth(consts, rim, n_rim - 1, R, ox, oy, oz)
        f_first, ins_first = _rim_sphere_depth(consts, rim, 0, R, ox, oy, oz)
        fm, f0, ins0 = f_last, f_first, ins_first
        for i in range(n_rim):
            if i + 2 < n_rim:
                fp, ins_p = _rim_sphere_depth(consts, rim, i + 1, R, ox, oy, oz)
            elif i + 2 == n_rim:
                fp, ins_p = f_last, ins_last
            else:
                fp, ins_p = f_first, ins_first
            f_i, ins_i, candidate = f0, ins0, _candidate(fm, f0, fp)
            fm, f0, ins0 = f0, fp, ins_p
            # a sphere at a discrete maximum of depth moves to its circle's maximum (contact._rim)
            moved = False
            if candidate:
                _, best, x, y, z = _golden_rim(consts, rim, i, R, px, py, pz, i * step, f_i, step)
                # moved: the centre at the best angle, R (rc cos, rc sin, -rho) + p - ctr
                moved = best - f_i >= REFINE_GAIN
            if not moved:
                # a fixed sphere touches iff dist < reach (f_i = reach - dist > 0) or it is
                # inside: the test below, decided by the depth already at hand
                if not (f_i > 0.0 or ins_i):
                    continue
                x, y, z = _rim_centre(rim, i, R, ox, oy, oz)
            r2, s = x * x + y * y, z - zc
            if r2 >= r2_top and s > ub:  # over the flat top: nr = +0, nz = s - ub > 0, u >= ub
                nz, flat = s - ub, True
                r = u = t2 = nr = 0.0
            else:
                r = math.sqrt(r2)
                u = r - rb
                # closest point of the eroded profile (contact._rim)
                t2 = u + s
                h = min(max(t2, 0.0), l2) * 0.5
                nr, nz = min(u, ub) - h, max(s, 0.0) - h
                flat = nr == 0.0 and nz > 0.0 and u >= ub
            if flat:
                # the flat top, the common case: dist = nz, the normal is +z and the stiffness
                # a constant (what the general branch computes there, bit for bit)
                if not nz < reach:
                    continue
                if not (abs(x) <= half and abs(y) <= half) or not z > bottom:
                    continue
                depth = reach - nz
                lever = rho - 0.5 * depth
                nx = ny = 0.0
                nz = 1.0
                stiff = stiff_top
            else:
                dist = math.sqrt(nr * nr + nz * nz)
                ins = nr > nz
                if not (dist < reach or ins):
                    continue
                if ins:  # more than rho + r_e deep: push out along the nearest face
                    g0, g1, g2 = s - ub, -u, (s - u) / _S2
                    if g1 > g0 and g1 >= g2:  # argmax: the first of equal maxima
                        nr, nz, dist = -1.0, 0.0, g1
                    elif g2 > g0 and g2 > g1:
                        nr, nz, dist = -_INV_S2, _INV_S2, g2
                    else:
                        nr, nz, dist = 0.0, 1.0, g0
                    v2 = False
                else:
                    nr, nz = nr / dist, nz / dist
                    bore = s <= 0.0
                    v2 = t2 <= 0.0 and not bore  # on the entry-edge arc
                q = nr / r
                nx, ny = x * q, y * q  # radial part; z is nz
                # the entry-edge arc beyond the fillet belongs to "edge-side"
                if v2 and nx * zx + ny * zy + nz * zz > 0.0:
                    continue
                # the plate is a square of half-size `half`; nothing below the plate
                if not (abs(x) <= half and abs(y) <= half) or not z > bottom:
                    continue
                depth = reach - dist
                lever = rho - 0.5 * depth
                # one K for every rim point (the fillet on a plane): F = -grad (2/5) K delta^2.5
                # with delta a distance, so the contact is conservative (contact.py docstring)
                stiff = stiff_top
            # contact point, relative to the tool origin
            ax = ((x + cx) - lever * nx) - px
            ay = ((y + cy) - lever * ny) - py
            az = ((z + 0.0) - lever * nz) - pz
            acc = _add_point(acc, stiff, depth, nx, ny, nz, ax, ay, az, vx, vy, vz, wx, wy, wz,
                             hc, mu, v_eps2)  # fmt: skip
            count += 1
    zc, side = consts[ZC], consts[SIDE]
    if low < zc + re + _MARGIN:  # the peg reaches down to the entry edge
        # distance of the edge circle's centre (cx, cy, zc) from the peg axis: e0; every edge
        # point lies at least rb |zz| - e0 from the axis (contact._points)
        za0 = (cx - px) * zx + (cy - py) * zy + (zc - pz) * zz
        ex, ey, ez = px + za0 * zx - cx, py + za0 * zy - cy, pz + za0 * zz - zc
        e0 = math.sqrt(ex * ex + ey * ey + ez * ez)
        if consts[RB] * abs(zz) - e0 < side + _MARGIN:
            k_edge = consts[K_EDGE]
            n_edge = edge.shape[0]
            step = 2.0 * math.pi / n_edge
            # one pass in sphere order, as the rim's
            f_last = _edge_sphere_depth(consts, edge, n_edge - 1, px, py, pz, zx, zy, zz)
            f_first = _edge_sphere_depth(consts, edge, 0, px, py, pz, zx, zy, zz)
            fm, f0 = f_last, f_first
            for j in range(n_edge):
                if j + 2 < n_edge:
                    fp = _edge_sphere_depth(consts, edge, j + 1, px, py, pz, zx, zy, zz)
                elif j + 2 == n_edge:
                    fp = f_last
                else:
                    fp = f_first
                f_j, candidate = f0, _candidate(fm, f0, fp)
                fm, f0 = f0, fp
                # spheres at a discrete maximum of depth move to the circle's maximum
                # (contact._edge)
                moved = False
                if candidate:
                    _, best, ex, ey = _golden_edge(
                        consts, edge, j, px, py, pz, zx, zy, zz, j * step, f_j, step
                    )
                    moved = best - f_j >= REFINE_GAIN  # then at (cx + rb cos, cy + rb sin, zc)
                    ez = zc
                if not moved:
                    # f_j > 0: the test below (depth > 0 within the side's span) for a fixed
                    # sphere, decided by the depth already at hand
                    if not f_j > 0.0:
                        continue
                    ex, ey, ez = edge[j, 0], edge[j, 1], edge[j, 2]
                qx, qy, qz = ex - px, ey - py, ez - pz
                za = qx * zx + qy * zy + qz * zz
                d = math.sqrt(max(qx * qx + qy * qy + qz * qz - za * za, 1e-24))
                depth = side - d
                # the peg's cylindrical side spans -length <= z_tool <= -rho
                if not (depth > 0.0 and za <= -rho and za >= -peg_len):
                    continue
                nx, ny, nz = (za * zx - qx) / d, (za * zy - qy) / d, (za * zz - qz) / d
                lever = re - 0.5 * depth
                ax = (ex + lever * nx) - px
                ay = (ey + lever * ny) - py
                az = (ez + lever * nz) - pz
                acc = _add_point(acc, k_edge, depth, nx, ny, nz, ax, ay, az, vx, vy, vz, wx, wy,
                                 wz, hc, mu, v_eps2)  # fmt: skip
                count += 1
    if count == 0:
        return 0, 0.0, 0.0
    wrench_out[0], wrench_out[1], wrench_out[2] = acc[0], acc[1], acc[2]
    # torque = sum arm x force: (m_yz - m_zy, m_zx - m_xz, m_xy - m_yx)
    wrench_out[3], wrench_out[4], wrench_out[5] = acc[6] - acc[8], acc[7] - acc[4], acc[3] - acc[5]
    return count, acc[9], mu * acc[10] / consts[V_EPS]


def contact_load_compiled(
    env: Environment, R: np.ndarray, p: np.ndarray, v: np.ndarray, w: np.ndarray
) -> tuple[np.ndarray | None, float, float]:
    """`contact._contact_load` through the compiled kernel: (wrench, stiffness, damping).

    R (3, 3), p, v, w (3,) float64 arrays as in `contact.contact` (unchecked; R is made
    C-contiguous if it is not). Returns the
    (6,) wrench [N, N m], the stiffness [N/m] and the friction damping [N s/m]; without a
    contact point (None, 0.0, 0.0).
    """
    consts, rim, edge = pack(env)
    if not R.flags.c_contiguous:  # e.g. Pinocchio's rotations: one compiled layout only
        R = np.ascontiguousarray(R)
    wrench = np.empty(6)
    count, stiffness, damping = contact_load(consts, rim, edge, R, p, v, w, wrench)
    if count == 0:
        return None, 0.0, 0.0
    return wrench, stiffness, damping


# --- the plant's sub-steps ------------------------------------------------------------------


@njit(cache=True, nogil=True)
def substeps(k_contact: float, mass: float, dt: float, factor: float, max_substeps: int) -> int:
    """Sub-steps per measurement step so that omega_c h <= factor, omega_c = sqrt(k / mass).

    k_contact [N/m], mass [kg], dt [s]; at least 1, at most `max_substeps`; NaN gives 1.
    """
    if not k_contact > 0.0:
        return 1
    x = math.sqrt(k_contact / mass) * dt / factor
    if x != x:
        return 1
    if not x < max_substeps:
        return max_substeps
    return max(1, math.ceil(x))


@njit(cache=True, nogil=True)
def _rotation(rx: float, ry: float, rz: float, R0: np.ndarray, out: np.ndarray) -> None:
    """out = exp([r]x) R0 (Rodrigues), r [rad] in world axes."""
    th2 = rx * rx + ry * ry + rz * rz
    if th2 < 1e-16:  # series to the rounding level: sin th / th, (1 - cos th) / th^2
        a, c = 1.0 - th2 / 6.0, 0.5 - th2 / 24.0
    else:
        th = math.sqrt(th2)
        a, c = math.sin(th) / th, 2.0 * math.sin(0.5 * th) ** 2 / th2
    e00, e11, e22 = (
        1.0 - c * (ry * ry + rz * rz),
        1.0 - c * (rx * rx + rz * rz),
        1.0 - c * (rx * rx + ry * ry),
    )
    e01, e10 = c * rx * ry - a * rz, c * rx * ry + a * rz
    e02, e20 = c * rx * rz + a * ry, c * rx * rz - a * ry
    e12, e21 = c * ry * rz - a * rx, c * ry * rz + a * rx
    for j in range(3):
        x, y, z = R0[0, j], R0[1, j], R0[2, j]
        out[0, j] = e00 * x + e01 * y + e02 * z
        out[1, j] = e10 * x + e11 * y + e12 * z
        out[2, j] = e20 * x + e21 * y + e22 * z


@njit(cache=True, nogil=True)
def _matvec(A: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """out = A @ x for small dense A, without BLAS call overhead."""
    for r in range(A.shape[0]):
        acc = 0.0
        for c in range(A.shape[1]):
            acc += A[r, c] * x[c]
        out[r] = acc


@njit(cache=True, nogil=True)
def _implicit_factor(
    M: np.ndarray, D: np.ndarray, K: np.ndarray, h: float, L: np.ndarray, inv_diag: np.ndarray
) -> None:
    """L L^T = A = M + h D + h^2 K, the SPD matrix of the implicit step (Cholesky).

    L: (n, n) output (lower triangle written); inv_diag: (n,) output, 1 / diag(L).
    """
    n = M.shape[0]
    for i in range(n):
        for j in range(i + 1):
            acc = M[i, j] + h * D[i, j] + (h * h) * K[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                L[i, i] = math.sqrt(acc)
                inv_diag[i] = 1.0 / L[i, i]
            else:
                L[i, j] = acc * inv_diag[j]


@njit(cache=True, nogil=True)
def _implicit_velocity(
    L: np.ndarray,
    inv_diag: np.ndarray,
    M: np.ndarray,
    v: np.ndarray,
    h: float,
    tau: np.ndarray,
    y: np.ndarray,
    out: np.ndarray,
) -> None:
    """out = A^-1 (M v + h tau) [rad/s] with A = L L^T from `_implicit_factor`: the implicit
    step's new velocity. y: (n,) work; out may be v itself (v is read before out is written)."""
    n = v.shape[0]
    for i in range(n):  # L y = M v + h tau
        acc = h * tau[i]
        for k in range(n):
            acc += M[i, k] * v[k]
        for k in range(i):
            acc -= L[i, k] * y[k]
        y[i] = acc * inv_diag[i]
    for i in range(n - 1, -1, -1):  # L^T out = y
        acc = y[i]
        for k in range(i + 1, n):
            acc -= L[k, i] * out[k]
        out[i] = acc * inv_diag[i]


@njit(cache=True, nogil=True)
def frozen_step(
    start: tuple, dynamics: tuple, servo: tuple, rule: tuple, contact: tuple, out: tuple
) -> tuple[int, bool, float, float, float]:
    """One measurement step of dt [s] from (q0, v0) with M, b, J frozen at its start.

    The arguments are plain tuples (a numba call with tuples costs a third of one with named
    tuples), laid out as:

    Args:
        start: (q0, v0), the joint state at the step's start [rad, rad/s], (n,) each
            (tangent coordinates for a floating base).
        dynamics: (M, b, J, p0, R0) at q0: joint-space inertia (n, n) [kg m^2], bias forces
            (n,) [N m], tool Jacobian LOCAL_WORLD_ALIGNED (6, n), tool origin (3,) [m] and
            orientation (3, 3).
        servo: (K, D, tau_c, Kv, elapsed): the held servo's stiffness and damping (n, n),
            tau_c = tau_ff + K q_ref + D v_ref and Kv = K v_ref (n,), and the time since the
            command [s]. The servo torque tau_c + Kv (elapsed + s) - K q - D v is
            `servo.JointCommand.torque` (the reference definition) regrouped.
        rule: (dt, k_previous, factor, max_substeps, mass, floor): the step [s], the previous
            step's contact rate [N/m] that sets the first sub-step count (omega_c h <= factor,
            omega_c = sqrt(k / mass), mass the peg's [kg]); a step meeting a stiffer contact
            than its sub-steps resolve, at any sub-step or at its end state (a contact that
            begins inside the step), is taken again from its start with enough of them, up
            to `max_substeps`, and never fewer than `floor` (a fine reference).
        contact: `pack(environment)`, (consts, rim, edge).
        out: (q, v, wrench, impulse), written: the state at the end (n,); the mean contact
            wrench over the sub-steps (world axes, about the tool origin, on the peg) [N, N m]
            (6,); the contact impulse over the step, world axes, about the world origin
            [N s, N m s] (6,).

    Returns:
        (sub-steps taken, touched: any sub-step in contact, the end state's contact rate
        k = max(k_normal, c_friction^2 / mass) [N/m] for the next step's sub-step count,
        the kinetic energy 1/2 v^T M v at the end [J], NaN if the state is not finite, the
        largest contact force |f| of any sub-step [N]: the instant peak the 1 ms mean hides).
    """
    return _frozen_step(start, dynamics, servo, rule, contact, out, _step_work(start[0].size))


@njit(cache=True, nogil=True)
def _step_work(n: int) -> tuple:
    """The work arrays of `_frozen_step` for n joints (allocated once per period)."""
    e = np.empty
    return (np.zeros(6), e((n, n)), e(n), e(n), e(n), e(n), e(n), np.zeros((3, 3)), np.zeros(3),
            np.zeros(3), np.zeros(3), np.zeros(3), e(n))  # fmt: skip


@njit(cache=True, nogil=True)
def _frozen_step(
    start: tuple,
    dynamics: tuple,
    servo: tuple,
    rule: tuple,
    contact: tuple,
    out: tuple,
    work: tuple,
) -> tuple[int, bool, float, float, float]:
    """`frozen_step` in the work arrays of `_step_work` (no allocation)."""
    q0, v0 = start
    M, b, J, p0, R0 = dynamics
    K, D, tau_c, Kv, elapsed = servo
    dt, k_previous, factor, max_substeps, mass, floor = rule
    consts, rim, edge = contact
    q_out, v_out, wrench_out, impulse_out = out
    w, L, inv_diag, q, v, tau, y, R, p, lin, ang, rot, Mv = work
    n_sub = max(floor, substeps(k_previous, mass, dt, factor, max_substeps))
    n = q0.size
    for i in range(6):
        w[i] = 0.0
    while True:
        h = dt / n_sub
        _implicit_factor(M, D, K, h, L, inv_diag)
        q[:] = q0
        v[:] = v0
        for i in range(6):
            wrench_out[i] = 0.0
            impulse_out[i] = 0.0
        k_max, touched, peak = 0.0, False, 0.0
        for s in range(n_sub + 1):
            for r in range(3):
                acc_p, acc_r, acc_l, acc_a = p0[r], 0.0, 0.0, 0.0
                for i in range(n):
                    dq = q[i] - q0[i]
                    acc_p += J[r, i] * dq
                    acc_r += J[r + 3, i] * dq
                    acc_l += J[r, i] * v[i]
                    acc_a += J[r + 3, i] * v[i]
                p[r], rot[r], lin[r], ang[r] = acc_p, acc_r, acc_l, acc_a
            _rotation(rot[0], rot[1], rot[2], R0, R)
            points, k_c, c_f = contact_load(consts, rim, edge, R, p, lin, ang, w)
            k_c = max(k_c, c_f * c_f / mass)  # friction's viscous rate, as a spring's
            k_max = max(k_max, k_c)
            if s == n_sub:
                # the step's end state: a contact that began inside the step must have been
                # integrated with the sub-steps its stiffness needs (else the state enters the
                # next step inside the plate with elastic energy no sub-step paid for)
                break
            f2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
            if f2 > peak:
                peak = f2
            t_s = elapsed + s * h
            for r in range(n):  # tau = tau_c + K_v t - K q - b (+ J^T w)
                acc = tau_c[r] + Kv[r] * t_s - b[r]
                for c in range(n):
                    acc -= K[r, c] * q[c]
                if points > 0:
                    for c in range(6):
                        acc += J[c, r] * w[c]
                tau[r] = acc
            if points > 0:
                touched = True
                for i in range(6):
                    wrench_out[i] += w[i]
                # the impulse about the world origin: torque + p x f at this sub-step's point
                fx, fy, fz = w[0], w[1], w[2]
                impulse_out[0] += h * fx
                impulse_out[1] += h * fy
                impulse_out[2] += h * fz
                impulse_out[3] += h * (w[3] + (p[1] * fz - p[2] * fy))
                impulse_out[4] += h * (w[4] + (p[2] * fx - p[0] * fz))
                impulse_out[5] += h * (w[5] + (p[0] * fy - p[1] * fx))
            _implicit_velocity(L, inv_diag, M, v, h, tau, y, v)
            for i in range(n):
                q[i] += h * v[i]
        needed = max(floor, substeps(k_max, mass, dt, factor, max_substeps))
        if needed <= n_sub or n_sub >= max_substeps:
            break
        n_sub = needed
    for i in range(6):
        wrench_out[i] /= n_sub
    q_out[:] = q
    v_out[:] = v
    _matvec(M, v, Mv)
    energy = 0.0
    for i in range(n):
        energy += 0.5 * v[i] * Mv[i]
        if not (math.isfinite(q[i]) and math.isfinite(v[i])):
            energy = math.nan
    # k_c: the end state's contact rate, which sets the next step's first sub-step count
    return n_sub, touched, k_c, energy, math.sqrt(peak)


@njit(cache=True, nogil=True)
def sense(
    R: np.ndarray, wrench: np.ndarray, limits: np.ndarray, total: np.ndarray, clipped: np.ndarray
) -> None:
    """total += the wrench (world axes) in tool axes R^T w, each channel clipped to +-limits;
    clipped (6,) bool: set where a channel was clipped."""
    for part in (0, 3):
        for j in range(3):
            x = R[0, j] * wrench[part] + R[1, j] * wrench[part + 1] + R[2, j] * wrench[part + 2]
            lim = limits[part + j]
            if x > lim or x < -lim:
                clipped[part + j] = True
            total[part + j] += min(max(x, -lim), lim)


# --- the arm's rigid-body dynamics: a compiled twin of Pinocchio's, for the plant ---------------
#
# A serial chain of revolute joints (joint i's parent is joint i - 1), in world-frame spatial
# algebra: twists (v_O; w) of the point at the world origin, wrenches (f; n_O) about it. For
# joint i with world axis z_i through o_i the motion subspace is S_i = (o_i x z_i; z_i); a
# body's inertia about the origin is (m, h = m c, I_O = I_c + m ([c]x)^T [c]x). Then
#
#   M_ij = S_i . (Ic_k S_j), k = max(i, j)  (Ic: the composite inertia of bodies k..n-1),
#   b_i = S_i . sum_{k >= i} (I_k A_k + V_k x* I_k V_k) with A_0 = (-g; 0)   (RNEA, a = 0),
#   dh_O/dt = sum_k (I_k A_k + V_k x* I_k V_k) + sum_i (Ic_i S_i) a_i        (gravity off),
#
# the same quantities Pinocchio's crba, nonLinearEffects, computeFrameJacobian and
# computeCentroidalMomentumTimeVariation give. `plant.chain_of` packs a Pinocchio model into
# `chain`; `tests/test_plant.py` compares every output with Pinocchio at random states.
#
# chain = (Rp (n, 3, 3), pp (n, 3): joint placements in the parent joint's frame; axis (n, 3):
# unit joint axes in the joint frames; mass (n,) [kg], lever (n, 3) [m], inertia (n, 3, 3)
# [kg m^2] about the centre of mass in the joint frame; tool (Rt (3, 3), pt (3,)) in the last
# joint's frame; gravity (3,) [m/s^2]).


@njit(cache=True, nogil=True)
def chain_dynamics(chain: tuple, q: np.ndarray, v: np.ndarray, a: np.ndarray, out: tuple) -> None:
    """Everything the plant needs of the arm at (q, v), and its momentum rate under a.

    Args:
        chain: the packed serial chain (section comment above).
        q, v, a: joint angles [rad], velocities [rad/s], accelerations [rad/s^2], (n,).
        out: (M (n, n), b (n,), J (6, n), p (3,), R (3, 3), dh (6,)), written: the joint-space
            inertia [kg m^2]; the bias forces C(q, v) v + g(q) [N m]; the tool Jacobian,
            LOCAL_WORLD_ALIGNED [m/rad; 1/rad]; the tool origin [m] and orientation; the rate of
            the arm's momentum about the world origin, world axes (gravity off) [N; N m].
    """
    _chain_dynamics(chain, q, v, a, out, _chain_work(q.shape[0]))


@njit(cache=True, nogil=True)
def _chain_work(n: int) -> tuple:
    """The work arrays of `_chain_dynamics` for n joints (allocated once per period)."""
    e = np.empty
    return (e((n, 6)), e((n, 6)), e((n, 13)), e((n, 3)), e((3, 3)), e((3, 3)), e(3), e(6),
            e(6), e(6), e(13), e(6), e(6), e(6), e(6))  # fmt: skip


@njit(cache=True, nogil=True)
def _chain_dynamics(
    chain: tuple, q: np.ndarray, v: np.ndarray, a: np.ndarray, out: tuple, work: tuple
) -> None:
    """`chain_dynamics` in the work arrays of `_chain_work` (no allocation)."""
    Rp, pp, axis, mass, lever, inertia, tool, gravity = chain
    Rt, pt = tool
    M, b, J, p_out, R_out, dh = out
    n = q.shape[0]
    # S: motion subspaces; F: body wrenches I A + V x* I V (A without gravity); body: m, h (3),
    # I_O (9) of each body; o: joint origins
    S, F, body, o, R, R_new, pos, V, A, iv, comp, ftot, ics, grav, g_acc = work
    for r in range(3):
        pos[r] = 0.0
        for col in range(3):
            R[r, col] = 1.0 if r == col else 0.0
    for r in range(6):
        V[r] = 0.0
        A[r] = 0.0
    for i in range(n):
        # o_i = o_{i-1} + R_{i-1} pp_i; R_i = R_{i-1} Rp_i Rot(axis_i, q_i)
        for r in range(3):
            pos[r] += R[r, 0] * pp[i, 0] + R[r, 1] * pp[i, 1] + R[r, 2] * pp[i, 2]
        ux, uy, uz = axis[i, 0], axis[i, 1], axis[i, 2]
        c, s = math.cos(q[i]), math.sin(q[i])
        k1 = 1.0 - c
        E = (
            (c + k1 * ux * ux, k1 * ux * uy - s * uz, k1 * ux * uz + s * uy),
            (k1 * uy * ux + s * uz, c + k1 * uy * uy, k1 * uy * uz - s * ux),
            (k1 * uz * ux - s * uy, k1 * uz * uy + s * ux, c + k1 * uz * uz),
        )
        for r in range(3):
            w0 = R[r, 0] * Rp[i, 0, 0] + R[r, 1] * Rp[i, 1, 0] + R[r, 2] * Rp[i, 2, 0]
            w1 = R[r, 0] * Rp[i, 0, 1] + R[r, 1] * Rp[i, 1, 1] + R[r, 2] * Rp[i, 2, 1]
            w2 = R[r, 0] * Rp[i, 0, 2] + R[r, 1] * Rp[i, 1, 2] + R[r, 2] * Rp[i, 2, 2]
            for col in range(3):
                R_new[r, col] = w0 * E[0][col] + w1 * E[1][col] + w2 * E[2][col]
        R[:, :] = R_new
        zx = R[0, 0] * ux + R[0, 1] * uy + R[0, 2] * uz
        zy = R[1, 0] * ux + R[1, 1] * uy + R[1, 2] * uz
        zz = R[2, 0] * ux + R[2, 1] * uy + R[2, 2] * uz
        ox, oy, oz = pos[0], pos[1], pos[2]
        o[i, 0], o[i, 1], o[i, 2] = ox, oy, oz
        S[i, 0], S[i, 1], S[i, 2] = oy * zz - oz * zy, oz * zx - ox * zz, ox * zy - oy * zx
        S[i, 3], S[i, 4], S[i, 5] = zx, zy, zz
        # V_i = V_{i-1} + S_i v_i; A_i = A_{i-1} + (V_i x S_i) v_i
        for r in range(6):
            V[r] += S[i, r] * v[i]
        vl0, vl1, vl2, w0, w1, w2 = V[0], V[1], V[2], V[3], V[4], V[5]
        sl0, sl1, sl2, sa0, sa1, sa2 = S[i, 0], S[i, 1], S[i, 2], S[i, 3], S[i, 4], S[i, 5]
        vi = v[i]
        A[0] += vi * ((w1 * sl2 - w2 * sl1) + (vl1 * sa2 - vl2 * sa1))
        A[1] += vi * ((w2 * sl0 - w0 * sl2) + (vl2 * sa0 - vl0 * sa2))
        A[2] += vi * ((w0 * sl1 - w1 * sl0) + (vl0 * sa1 - vl1 * sa0))
        A[3] += vi * (w1 * sa2 - w2 * sa1)
        A[4] += vi * (w2 * sa0 - w0 * sa2)
        A[5] += vi * (w0 * sa1 - w1 * sa0)
        # the body's inertia about the world origin
        m = mass[i]
        cx = ox + R[0, 0] * lever[i, 0] + R[0, 1] * lever[i, 1] + R[0, 2] * lever[i, 2]
        cy = oy + R[1, 0] * lever[i, 0] + R[1, 1] * lever[i, 1] + R[1, 2] * lever[i, 2]
        cz = oz + R[2, 0] * lever[i, 0] + R[2, 1] * lever[i, 1] + R[2, 2] * lever[i, 2]
        body[i, 0] = m
        body[i, 1], body[i, 2], body[i, 3] = m * cx, m * cy, m * cz
        cc = cx * cx + cy * cy + cz * cz
        ctr = (cx, cy, cz)
        for r in range(3):  # R_new = R I_c (work), then I_O = R_new R^T + m (|c|^2 1 - c c^T)
            for k in range(3):
                R_new[r, k] = (
                    R[r, 0] * inertia[i, 0, k]
                    + R[r, 1] * inertia[i, 1, k]
                    + (R[r, 2] * inertia[i, 2, k])
                )
        for r in range(3):
            for col in range(r, 3):
                acc = R_new[r, 0] * R[col, 0] + R_new[r, 1] * R[col, 1] + R_new[r, 2] * R[col, 2]
                acc -= m * ctr[r] * ctr[col]
                if r == col:
                    acc += m * cc
                body[i, 4 + 3 * r + col] = acc
                body[i, 4 + 3 * col + r] = acc
        _inertia_times(body[i], A, F[i])
        _inertia_times(body[i], V, iv)
        # V x* (I V) = (w x f; w x n + v x f)
        fl0, fl1, fl2, fa0, fa1, fa2 = iv[0], iv[1], iv[2], iv[3], iv[4], iv[5]
        F[i, 0] += w1 * fl2 - w2 * fl1
        F[i, 1] += w2 * fl0 - w0 * fl2
        F[i, 2] += w0 * fl1 - w1 * fl0
        F[i, 3] += (w1 * fa2 - w2 * fa1) + (vl1 * fl2 - vl2 * fl1)
        F[i, 4] += (w2 * fa0 - w0 * fa2) + (vl2 * fl0 - vl0 * fl2)
        F[i, 5] += (w0 * fa1 - w1 * fa0) + (vl0 * fl1 - vl1 * fl0)
    # the tool
    for r in range(3):
        p_out[r] = pos[r] + R[r, 0] * pt[0] + R[r, 1] * pt[1] + R[r, 2] * pt[2]
        for col in range(3):
            R_out[r, col] = R[r, 0] * Rt[0, col] + R[r, 1] * Rt[1, col] + R[r, 2] * Rt[2, col]
    px, py, pz = p_out[0], p_out[1], p_out[2]
    for j in range(n):  # z_j x (p - o_j); z_j
        zx, zy, zz = S[j, 3], S[j, 4], S[j, 5]
        dx, dy, dz = px - o[j, 0], py - o[j, 1], pz - o[j, 2]
        J[0, j], J[1, j], J[2, j] = zy * dz - zz * dy, zz * dx - zx * dz, zx * dy - zy * dx
        J[3, j], J[4, j], J[5, j] = zx, zy, zz
    # backward: composite inertias, M, b and the momentum rate
    for r in range(13):
        comp[r] = 0.0
    for r in range(6):
        ftot[r] = 0.0
        g_acc[r] = -gravity[r] if r < 3 else 0.0
        dh[r] = 0.0
    for i in range(n - 1, -1, -1):
        for r in range(13):
            comp[r] += body[i, r]
        for r in range(6):
            ftot[r] += F[i, r]
        _inertia_times(comp, S[i], ics)
        for j in range(i + 1):
            acc = 0.0
            for r in range(6):
                acc += S[j, r] * ics[r]
            M[j, i] = acc
            M[i, j] = acc
        _inertia_times(comp, g_acc, grav)
        acc = 0.0
        for r in range(6):
            acc += S[i, r] * (ftot[r] + grav[r])
            dh[r] += ics[r] * a[i]
        b[i] = acc
    for r in range(6):
        dh[r] += ftot[r]


@njit(cache=True, nogil=True)
def frozen_period(
    chain: tuple,
    state: tuple,
    servo: tuple,
    rule: tuple,
    contact: tuple,
    sensor: tuple,
    log: tuple,
    span: tuple,
) -> tuple[int, float]:
    """Consecutive measurement steps of the fixed-base plant, all compiled: `frozen_step` with
    the arm's dynamics from `chain_dynamics`, the base wrench, the sensor's samples and the log.

    Step j runs from t = t0 + (k0 + j) dt to t + dt and writes row k0 + j of the log; its
    M, b, J and tool pose are `chain_dynamics` at its start, as `plant.FixedBasePlant.step`
    takes them from Pinocchio.

    Args:
        chain: `plant.chain_of(arm)`.
        state: (q, v, k_contact): joint state [rad, rad/s] (n,), updated in place, and the
            previous step's contact rate [N/m] in a (1,) array, updated.
        servo: (K, D, tau_ff, q_ref, v_ref, t_cmd): the held `servo.JointCommand` and the
            time its hold began [s]; regrouped here as `plant._hold` does (tau_c = tau_ff +
            K q_ref + D v_ref, K_v = K v_ref).
        rule: (dt, factor, max_substeps, mass, energy_limit, floor) as `frozen_step`'s rule, and the
            kinetic energy that counts as a blow-up [J].
        contact: `pack(environment)`.
        sensor: (limits, total, clipped) of `sensor.ForceSensor.buffers`: every step in contact
            adds its mean wrench in tool axes, clipped (`sense`).
        log: (q, v, tool_position, tool_rotation, contact_wrench, base_wrench, substeps,
            in_contact, contact_impulse, contact_peak) arrays with one row per step
            (`plant.StepRecord.compiled`: by name).
        span: (t0, k0, steps).

    Returns:
        (steps taken, the kinetic energy 1/2 v^T M v at the end of the last [J], NaN if the
        state is not finite): `steps` unless step j diverged (its energy not below the limit,
        NaN too): then j + 1, `state` holds that step's end and row k0 + j is not written.
    """
    q, v, k_contact = state
    K, D, tau_ff, q_ref, v_ref, t_cmd = servo
    dt, factor, max_substeps, mass, energy_limit, floor = rule
    n = q.shape[0]
    tau_c, Kv = np.empty(n), np.empty(n)
    for r in range(n):
        acc_c, acc_v = tau_ff[r], 0.0
        for c in range(n):
            acc_c += K[r, c] * q_ref[c] + D[r, c] * v_ref[c]
            acc_v += K[r, c] * v_ref[c]
        tau_c[r], Kv[r] = acc_c, acc_v
    limits, total, clipped = sensor
    lq, lv, lp, lR, lw, lb, lsub, ltouch, limp, lpeak = log
    t0, k0, steps = span
    M, b, J = np.empty((n, n)), np.empty(n), np.empty((6, n))
    p, R, dh = np.empty(3), np.empty((3, 3)), np.empty(6)
    dyn = (M, b, J, p, R, dh)
    a = np.zeros(n)
    q1, v1, wrench, impulse = np.empty(n), np.empty(n), np.empty(6), np.empty(6)
    chain_work, step_work = _chain_work(n), _step_work(n)
    _chain_dynamics(chain, q, v, a, dyn, chain_work)
    energy = 0.0
    for j in range(steps):
        k = k0 + j
        t = t0 + k * dt
        n_sub, touched, k_c, energy, f_peak = _frozen_step(
            (q, v), (M, b, J, p, R), (K, D, tau_c, Kv, t - t_cmd),
            (dt, k_contact[0], factor, max_substeps, mass, floor), contact,
            (q1, v1, wrench, impulse),
            step_work,
        )  # fmt: skip
        for i in range(n):
            a[i] = (v1[i] - v[i]) / dt
            q[i], v[i] = q1[i], v1[i]
        k_contact[0] = k_c
        if not energy < energy_limit:  # NaN too
            return j + 1, energy
        _chain_dynamics(chain, q, v, a, dyn, chain_work)
        # the arm's wrench on its base, about the world origin: f_tool - dh_O/dt
        fx, fy, fz = wrench[0], wrench[1], wrench[2]
        px, py, pz = p[0], p[1], p[2]
        lb[k, 0], lb[k, 1], lb[k, 2] = fx - dh[0], fy - dh[1], fz - dh[2]
        lb[k, 3] = wrench[3] + (py * fz - pz * fy) - dh[3]
        lb[k, 4] = wrench[4] + (pz * fx - px * fz) - dh[4]
        lb[k, 5] = wrench[5] + (px * fy - py * fx) - dh[5]
        lq[k, :] = q
        lv[k, :] = v
        lp[k, :] = p
        lR[k, :, :] = R
        lw[k, :] = wrench
        lsub[k] = n_sub
        ltouch[k] = touched
        limp[k, :] = impulse
        lpeak[k] = f_peak
        if touched:
            sense(R, wrench, limits, total, clipped)
    return steps, energy


@njit(cache=True, inline="always")
def _inertia_times(I: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """out = I x for a spatial inertia about the origin I = (m, h (3), I_O (9)) and a twist
    x = (v; w): (m v - h x w; h x v + I_O w)."""
    m, hx, hy, hz = I[0], I[1], I[2], I[3]
    vx, vy, vz, wx, wy, wz = x[0], x[1], x[2], x[3], x[4], x[5]
    out[0] = m * vx - (hy * wz - hz * wy)
    out[1] = m * vy - (hz * wx - hx * wz)
    out[2] = m * vz - (hx * wy - hy * wx)
    out[3] = (hy * vz - hz * vy) + I[4] * wx + I[5] * wy + I[6] * wz
    out[4] = (hz * vx - hx * vz) + I[7] * wx + I[8] * wy + I[9] * wz
    out[5] = (hx * vy - hy * vx) + I[10] * wx + I[11] * wy + I[12] * wz


# --- small dense helpers of the controllers ---------------------------------------------------


@njit(cache=True, nogil=True)
def right_pinv(A: np.ndarray) -> np.ndarray:
    """A^+ = A^T (A A^T)^-1 of a full-row-rank A (m, n), m <= n, by Cholesky; shape (n, m).

    For a full-row-rank matrix this is the Moore-Penrose inverse `numpy.linalg.pinv` computes
    by SVD, to rounding (`tests/test_control.py` compares them). Raises nothing: a
    rank-deficient A gives inf or NaN entries.
    """
    m, n = A.shape
    L = np.zeros((m, m))
    for i in range(m):  # A A^T = L L^T
        for j in range(i + 1):
            acc = 0.0
            for k in range(n):
                acc += A[i, k] * A[j, k]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = math.sqrt(acc) if i == j else acc / L[j, j]
    out = np.empty((n, m))
    y = np.empty(m)
    x = np.empty(m)
    for c in range(n):  # row c of A^+ = (A A^T)^-1 A[:, c]
        for i in range(m):
            acc = A[i, c]
            for k in range(i):
                acc -= L[i, k] * y[k]
            y[i] = acc / L[i, i]
        for i in range(m - 1, -1, -1):
            acc = y[i]
            for k in range(i + 1, m):
                acc -= L[k, i] * x[k]
            x[i] = acc / L[i, i]
        for i in range(m):
            out[c, i] = x[i]
    return out


# --- the controller's dense algebra -----------------------------------------------------------
# Compiled twins of numpy functions in `spacepeg.model` and `spacepeg.control`, for the
# controller's call every control period (`ServoParams.algebra = "compiled"`). Small dense
# products, Cholesky factors and a Jacobi eigen-solver in scalar loops: at 6 x 6 and 7 x 7 a
# LAPACK or BLAS call costs more in its set-up than in its arithmetic. Inputs are unchecked
# (the controller checked them), float64, any layout. `tests/test_kernels.py` compares every
# kernel with its numpy reference.

_JACOBI_SWEEPS = 50  # cyclic Jacobi converges quadratically: 6 x 6 takes 5-8 sweeps


@njit(cache=True, nogil=True)
def _dense_matmul(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A B of A (m, k) and B (k, n), shape (m, n)."""
    m, kk = A.shape
    n = B.shape[1]
    Bc = np.ascontiguousarray(B)  # rows of B contiguous: the inner loop vectorises
    out = np.zeros((m, n))
    for i in range(m):
        for k in range(kk):
            a = A[i, k]
            for j in range(n):
                out[i, j] += a * Bc[k, j]
    return out


@njit(cache=True, nogil=True)
def _dense_matvec(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A x of A (m, n) and x (n,), shape (m,)."""
    m, n = A.shape
    out = np.zeros(m)
    for i in range(m):
        acc = 0.0
        for j in range(n):
            acc += A[i, j] * x[j]
        out[i] = acc
    return out


@njit(cache=True, nogil=True)
def _dense_symmetrised(A: np.ndarray) -> np.ndarray:
    """(A + A^T) / 2 of a square A, a fresh array."""
    n = A.shape[0]
    out = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            out[i, j] = 0.5 * (A[i, j] + A[j, i])
    return out


@njit(cache=True, nogil=True)
def _dense_cholesky(A: np.ndarray) -> tuple[np.ndarray, bool]:
    """(L, ok): A = L L^T of a symmetric A (n, n), L lower triangular; ok False if A is not
    positive definite (L is then partial)."""
    n = A.shape[0]
    L = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1):
            acc = A[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                if not acc > 0.0:  # also NaN
                    return L, False
                L[i, i] = math.sqrt(acc)
            else:
                L[i, j] = acc / L[j, j]
    return L, True


@njit(cache=True, nogil=True)
def _dense_lower_inverse(L: np.ndarray) -> np.ndarray:
    """L^-1 of a lower-triangular L (n, n) with a non-zero diagonal, lower triangular."""
    n = L.shape[0]
    X = np.zeros((n, n))
    for j in range(n):
        X[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, n):
            acc = 0.0
            for k in range(j, i):
                acc -= L[i, k] * X[k, j]
            X[i, j] = acc / L[i, i]
    return X


@njit(cache=True, nogil=True)
def _dense_cholesky_solve(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """X with L L^T X = B, for L (n, n) lower triangular and B (n, m)."""
    n, m = B.shape
    X = np.empty((n, m))
    for c in range(m):
        for i in range(n):  # L y = b
            acc = B[i, c]
            for k in range(i):
                acc -= L[i, k] * X[k, c]
            X[i, c] = acc / L[i, i]
        for i in range(n - 1, -1, -1):  # L^T x = y
            acc = X[i, c]
            for k in range(i + 1, n):
                acc -= L[k, i] * X[k, c]
            X[i, c] = acc / L[i, i]
    return X


@njit(cache=True, nogil=True)
def jacobi_eigh(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues w and orthonormal eigenvectors V (columns) of a symmetric S (n, n).

    Cyclic Jacobi rotations until the off-diagonal part is below 1e-16 of the matrix's norm
    (relative accuracy at least that of `numpy.linalg.eigh`); the order of w is not sorted.
    Reads S's lower triangle and mirrors it.
    """
    n = S.shape[0]
    A = np.empty((n, n))
    for i in range(n):
        for j in range(i + 1):
            A[i, j] = A[j, i] = S[i, j]
    V = np.zeros((n, n))
    total = 0.0
    for i in range(n):
        V[i, i] = 1.0
        for j in range(n):
            total += A[i, j] * A[i, j]
    for _ in range(_JACOBI_SWEEPS):
        off = 0.0
        for p in range(n - 1):
            for q in range(p + 1, n):
                off += A[p, q] * A[p, q]
        if off <= 1e-32 * total:
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = A[p, q]
                if apq == 0.0:
                    continue
                theta = (A[q, q] - A[p, p]) / (2.0 * apq)
                if abs(theta) > 1e150:
                    t = 0.5 / theta
                else:
                    t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                    if theta < 0.0:
                        t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):  # A J
                    akp, akq = A[k, p], A[k, q]
                    A[k, p] = c * akp - s * akq
                    A[k, q] = s * akp + c * akq
                for k in range(n):  # J^T (A J)
                    apk, aqk = A[p, k], A[q, k]
                    A[p, k] = c * apk - s * aqk
                    A[q, k] = s * apk + c * aqk
                for k in range(n):  # V J
                    vkp, vkq = V[k, p], V[k, q]
                    V[k, p] = c * vkp - s * vkq
                    V[k, q] = s * vkp + c * vkq
    w = np.empty(n)
    for i in range(n):
        w[i] = A[i, i]
    return w, V


@njit(cache=True, nogil=True)
def operational_space_terms(
    M: np.ndarray, C: np.ndarray, J: np.ndarray, Jdot: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Operational-space dynamics of Eq. (3): (M_x, C_x, Jbar, bias).

    The compiled twin of `spacepeg.model.Arm._operational_space`'s algebra:
    M_x = (J M^-1 J^T)^-1 (symmetrised), Jbar = M^-1 J^T M_x, mu = Jbar^T C - M_x J_dot,
    C_x = mu Jbar, bias = mu v; M^-1 and (J M^-1 J^T)^-1 by Cholesky. A matrix that is not
    positive definite gives NaN entries.

    Args:
        M: joint-space inertia [kg m^2], shape (n, n), SPD; only its upper triangle is read
            (all `pinocchio.crba` fills), and it is mirrored into the lower one in place.
        C: Coriolis matrix [N m s/rad], shape (n, n).
        J: tool Jacobian (tool frame), shape (6, n), full row rank.
        Jdot: its time derivative, shape (6, n).
        v: joint velocities [rad/s], shape (n,).

    Returns:
        (M_x (6, 6), C_x (6, 6), Jbar (n, 6), bias (6,)).
    """
    m = J.shape[0]
    for i in range(M.shape[0]):  # as Arm.mass_matrix does
        for j in range(i):
            M[i, j] = M[j, i]
    L, ok = _dense_cholesky(M)
    if not ok:
        L[:, :] = np.nan
    Minv_JT = _dense_cholesky_solve(L, J.T)
    L6, ok = _dense_cholesky(_dense_symmetrised(_dense_matmul(J, Minv_JT)))
    if not ok:
        L6[:, :] = np.nan
    Mx = _dense_symmetrised(_dense_cholesky_solve(L6, np.eye(m)))
    Jbar = _dense_matmul(Minv_JT, Mx)
    mu = _dense_matmul(Jbar.T, C) - _dense_matmul(Mx, Jdot)
    return Mx, _dense_matmul(mu, Jbar), Jbar, _dense_matvec(mu, v)


@njit(cache=True, nogil=True)
def modal_damping(inertia: np.ndarray, stiffness: np.ndarray, ratio: float) -> np.ndarray:
    """Modal damping B_x = 2 zeta M^1/2 sqrtm(M^-1/2 K M^-1/2) M^1/2 (B_m of Eq. 25).

    The compiled twin of `spacepeg.control.task_damping`, with the Cholesky factor L of
    M = L L^T in place of the symmetric root M^1/2: L = M^1/2 Q for an orthogonal Q, so
    ``L sqrtm(L^-1 K L^-T) L^T`` is the same matrix, at one eigendecomposition
    (`jacobi_eigh`) instead of two. An M that is not positive definite gives NaN entries.

    Args:
        inertia: M_x, shape (6, 6), SPD.
        stiffness: K_m, shape (6, 6), SPD.
        ratio: zeta [-].

    Returns:
        B_x, shape (6, 6), symmetric.
    """
    n = inertia.shape[0]
    L, ok = _dense_cholesky(inertia)
    if not ok:
        return np.full((n, n), np.nan)
    Linv = _dense_lower_inverse(L)
    lam, U = jacobi_eigh(_dense_matmul(_dense_matmul(Linv, stiffness), Linv.T))
    scaled = np.empty((n, n))
    for j in range(n):
        root = math.sqrt(lam[j]) if lam[j] > 0.0 else 0.0
        for i in range(n):
            scaled[i, j] = U[i, j] * root
    LU = _dense_matmul(L, _dense_matmul(scaled, U.T))
    return _dense_symmetrised((2.0 * ratio) * _dense_matmul(LU, L.T))


@njit(cache=True, nogil=True)
def servo_gains(
    J: np.ndarray,
    task_stiffness: np.ndarray,
    task_damping_matrix: np.ndarray,
    null_stiffness: float,
    null_damping: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The servo's K_q = J^T K_m J + k_null P_N, D_q = J^T B_x J + d_null P_N (Eq. 26 mapped).

    The compiled twin of `spacepeg.control.joint_servo_gains` with the Cholesky pseudo-inverse
    (`right_pinv`): P_N = I - J^+ J, symmetrised, and both gains symmetrised.

    Args:
        J: tool Jacobian (tool frame), shape (6, n), full row rank.
        task_stiffness: K_m, shape (6, 6).
        task_damping_matrix: B_x, shape (6, 6).
        null_stiffness: k_null [N m/rad].
        null_damping: d_null [N m s/rad].

    Returns:
        (K_q [N m/rad], D_q [N m s/rad]), each shape (n, n).
    """
    Jc = np.ascontiguousarray(J)
    n = Jc.shape[1]
    P = -_dense_matmul(right_pinv(Jc), Jc)
    for i in range(n):
        P[i, i] += 1.0
    P = _dense_symmetrised(P)
    K = _dense_matmul(_dense_matmul(Jc.T, task_stiffness), Jc) + null_stiffness * P
    D = _dense_matmul(_dense_matmul(Jc.T, task_damping_matrix), Jc) + null_damping * P
    return _dense_symmetrised(K), _dense_symmetrised(D)


@njit(cache=True, nogil=True)
def controller_terms(
    M: np.ndarray,
    C: np.ndarray,
    J: np.ndarray,
    Jdot: np.ndarray,
    v: np.ndarray,
    task_stiffness: np.ndarray,
    ratio: float,
    null_stiffness: float,
    null_damping: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """`operational_space_terms`, `modal_damping` and `servo_gains` in one call.

    Returns:
        (M_x, C_x, Jbar, bias, K_q, D_q) as those kernels return them.
    """
    Mx, Cx, Jbar, bias = operational_space_terms(M, C, J, Jdot, v)
    B = modal_damping(Mx, task_stiffness, ratio)
    K, D = servo_gains(J, task_stiffness, B, null_stiffness, null_damping)
    return Mx, Cx, Jbar, bias, K, D


@njit(cache=True, nogil=True)
def null_space_step(J: np.ndarray, q: np.ndarray, q0: np.ndarray, pull: float) -> np.ndarray:
    """q + (I - J^+ J) pull (q0 - q): the joint reference's posture step [rad], shape (n,).

    J^+ is `right_pinv`'s; (I - J^+ J) d is evaluated as d - J^+ (J d).
    """
    n = q.shape[0]
    d = np.empty(n)
    for i in range(n):
        d[i] = pull * (q0[i] - q[i])
    back = _dense_matvec(right_pinv(J), _dense_matvec(J, d))
    out = np.empty(n)
    for i in range(n):
        out[i] = q[i] + (d[i] - back[i])
    return out


@njit(cache=True, nogil=True)
def gauss_newton_step(
    Jlog: np.ndarray, J: np.ndarray, err: np.ndarray, q: np.ndarray
) -> np.ndarray:
    """q + (Jlog J)^+ err: one Gauss-Newton step of the joint reference onto X_d [rad], (n,).

    Args:
        Jlog: Jlog6 of the pose error, shape (6, 6).
        J: tool Jacobian at q, shape (6, n).
        err: log6 of the pose error [m, rad], shape (6,).
        q: joint angles [rad], shape (n,).
    """
    return q + _dense_matvec(right_pinv(_dense_matmul(Jlog, J)), err)


@njit(cache=True, nogil=True)
def right_pinv_apply(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A^+ x with `right_pinv`'s A^+ of a full-row-rank A (m, n), shape (n,)."""
    return _dense_matvec(right_pinv(np.ascontiguousarray(A)), x)


@njit(cache=True, nogil=True)
def momentum_observer_step(
    T: float,
    gain: float,
    previous: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    command: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    current: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    integral: np.ndarray,
    residual: np.ndarray,
    filtered: np.ndarray,
) -> np.ndarray:
    """One control period of the generalized-momentum observer; returns the new residual r.

    The compiled twin of `spacepeg.control.DisturbanceObserverImpedance._observe`'s update
    (its class docstring has the equations), over a period T [s] with the held command:

        q_int = T/2 (q_a + q) + T^2/12 (v_a - v)
        impulse = tau_ff T + K (q_ref T + v_ref T^2/2 - q_int) + D (v_ref T - (q - q_a))
        integral += impulse + T/2 (C^T v_a + C^T v) + T r
        r = K_O (p - p0 - integral),   F += K_O T ((J^T w_a + J^T w) / 2 - F)

    `integral` and `filtered` (F[J^T wrench]) are updated in place.

    Args:
        T: the period [s]. gain: K_O [1/s].
        previous: (q_a, v_a, C^T v_a, J^T w_a) at the previous call.
        command: (tau_ff, K, D, q_ref, v_ref) of the command held over the period.
        current: (q, v, p, p0, C^T v, J^T w) now, p = M v and p0 its first value.
        integral: the integral of the model's torques [N m s], shape (n,).
        residual: r held over the period [N m], shape (n,).
        filtered: F[J^T wrench] [N m], shape (n,).
    """
    q_a, v_a, ctv_a, sensed_a = previous
    tau_ff, K, D, q_ref, v_ref = command
    q, v, p, p0, ctv, sensed = current
    n = q.shape[0]
    held = np.empty(n)
    rate = np.empty(n)
    for i in range(n):
        q_int = 0.5 * T * (q_a[i] + q[i]) + T * T / 12.0 * (v_a[i] - v[i])
        held[i] = q_ref[i] * T + 0.5 * v_ref[i] * T * T - q_int
        rate[i] = v_ref[i] * T - (q[i] - q_a[i])
    out = np.empty(n)
    for i in range(n):
        impulse = tau_ff[i] * T
        for j in range(n):
            impulse += K[i, j] * held[j] + D[i, j] * rate[j]
        integral[i] += impulse + 0.5 * T * (ctv_a[i] + ctv[i]) + T * residual[i]
        out[i] = gain * (p[i] - p0[i] - integral[i])
        filtered[i] += gain * T * (0.5 * (sensed_a[i] + sensed[i]) - filtered[i])
    return out


@njit(cache=True, nogil=True)
def rotation_log(R: np.ndarray) -> np.ndarray:
    """log3(R): the rotation vector [rad] of a rotation matrix R (3, 3), shape (3,).

    Through the unit quaternion (Shepperd's choice of the largest pivot, then
    w = 2 atan2(|xyz|, q_w) xyz / |xyz| with q_w >= 0): accurate at every angle, 0 and pi
    included; the angle lies in [0, pi]. `pinocchio.log3` is the reference.
    """
    t = R[0, 0] + R[1, 1] + R[2, 2]
    if t >= R[0, 0] and t >= R[1, 1] and t >= R[2, 2]:
        r = math.sqrt(1.0 + t)
        qw, qx, qy, qz = (
            0.5 * r,
            0.5 * (R[2, 1] - R[1, 2]) / r,
            0.5 * (R[0, 2] - R[2, 0]) / r,
            0.5 * (R[1, 0] - R[0, 1]) / r,
        )
    elif R[0, 0] >= R[1, 1] and R[0, 0] >= R[2, 2]:
        r = math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        qw, qx, qy, qz = (
            0.5 * (R[2, 1] - R[1, 2]) / r,
            0.5 * r,
            0.5 * (R[0, 1] + R[1, 0]) / r,
            0.5 * (R[0, 2] + R[2, 0]) / r,
        )
    elif R[1, 1] >= R[2, 2]:
        r = math.sqrt(1.0 - R[0, 0] + R[1, 1] - R[2, 2])
        qw, qx, qy, qz = (
            0.5 * (R[0, 2] - R[2, 0]) / r,
            0.5 * (R[0, 1] + R[1, 0]) / r,
            0.5 * r,
            0.5 * (R[1, 2] + R[2, 1]) / r,
        )
    else:
        r = math.sqrt(1.0 - R[0, 0] - R[1, 1] + R[2, 2])
        qw, qx, qy, qz = (
            0.5 * (R[1, 0] - R[0, 1]) / r,
            0.5 * (R[0, 2] + R[2, 0]) / r,
            0.5 * (R[1, 2] + R[2, 1]) / r,
            0.5 * r,
        )
    if qw < 0.0:
        qw, qx, qy, qz = -qw, -qx, -qy, -qz
    s = math.sqrt(qx * qx + qy * qy + qz * qz)
    out = np.empty(3)
    # 2 atan2(s, qw) / s -> 2 / qw as s -> 0 (qw -> 1)
    scale = 2.0 * math.atan2(s, qw) / s if s > 1e-300 else 2.0 / qw
    out[0], out[1], out[2] = scale * qx, scale * qy, scale * qz
    return out


@njit(cache=True, nogil=True)
def task_errors(
    H: np.ndarray,
    H_d: np.ndarray,
    twist: np.ndarray,
    accel: np.ndarray,
    J: np.ndarray,
    v: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(e, X_d_dot, X_d_ddot, e_dot) in the current tool frame (the controller's task state).

    With X_e = (R, p), X_d = (R_d, p_d) and rel = X_e^-1 X_d = (R^T R_d, R^T (p_d - p)):
    e = [R^T (p_d - p); log3(R^T R_d)] (`spacepeg.servo.pose_error`); the plan's tool-frame
    twist and acceleration carried to X_e by rel (a motion's SE3 action:
    w' = R_rel w, v' = R_rel v + p_rel x w'); e_dot = X_d_dot - J v.

    Args:
        H: X_e as a homogeneous matrix (4, 4) [m]. H_d: X_d, the same.
        twist, accel: X_d_dot [m/s, rad/s] and X_d_ddot in X_d's frame, shape (6,).
        J: tool Jacobian (tool frame), shape (6, n). v: joint velocities [rad/s], (n,).
    """
    R = np.ascontiguousarray(H[:3, :3])
    R_rel = _dense_matmul(R.T, np.ascontiguousarray(H_d[:3, :3]))
    dp = np.empty(3)
    for i in range(3):
        dp[i] = H_d[i, 3] - H[i, 3]
    p_rel = _dense_matvec(R.T, dp)
    error = np.empty(6)
    error[:3] = p_rel
    error[3:] = rotation_log(R_rel)
    moved = []
    for m in (twist, accel):
        w = _dense_matvec(R_rel, m[3:])
        lin = _dense_matvec(R_rel, m[:3])
        out = np.empty(6)
        out[0] = lin[0] + p_rel[1] * w[2] - p_rel[2] * w[1]
        out[1] = lin[1] + p_rel[2] * w[0] - p_rel[0] * w[2]
        out[2] = lin[2] + p_rel[0] * w[1] - p_rel[1] * w[0]
        out[3:] = w
        moved.append(out)
    rate = moved[0] - _dense_matvec(J, v)
    return error, moved[0], moved[1], rate


_SERIES = 0.1  # [rad] below it the SE(3) log's coefficients use their series (rel. < 1e-16)


@njit(cache=True, nogil=True)
def _log_coefficients(t: float) -> tuple[float, float, float]:
    """(a, b, c) of the SE(3) log at rotation angle t [rad]: a = t sin t / (2 (1 - cos t)),
    b = 1/t^2 - sin t / (2 t (1 - cos t)), c = b'(t) / t."""
    if t < _SERIES:  # a = (t/2) cot(t/2) and b = (1 - a) / t^2 from cot's series
        t2 = t * t
        t4 = t2 * t2
        return (
            1.0 - t2 / 12.0 - t4 / 720.0 - t4 * t2 / 30240.0 - t4 * t4 / 1209600.0,
            1.0 / 12.0 + t2 / 720.0 + t4 / 30240.0 + t4 * t2 / 1209600.0 + t4 * t4 / 47900160.0,
            1.0 / 360.0 + t2 / 7560.0 + t4 / 201600.0 + t4 * t2 / 5987520.0
            + t4 * t4 * 691.0 / 130767436800.0,
        )  # fmt: skip
    st, ct = math.sin(t), math.cos(t)
    half = 1.0 / (2.0 * (1.0 - ct))
    tinv2 = 1.0 / (t * t)
    return (
        t * st * half,
        tinv2 - st / t * half,
        -2.0 * tinv2 * tinv2 + (1.0 + st / t) * tinv2 * half,
    )


@njit(cache=True, nogil=True)
def se3_log(H: np.ndarray) -> np.ndarray:
    """log6 of a rigid transform H (4, 4): the twist [v; w] [m, rad], shape (6,).

    w = log3(R) (`rotation_log`); v = V(w)^-1 p = a p - 1/2 w x p + b (w . p) w with a, b
    of `_log_coefficients`. `pinocchio.log6` is the reference.
    """
    w = rotation_log(np.ascontiguousarray(H[:3, :3]))
    t = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    a, b, _ = _log_coefficients(t)
    p0, p1, p2 = H[0, 3], H[1, 3], H[2, 3]
    wp = w[0] * p0 + w[1] * p1 + w[2] * p2
    out = np.empty(6)
    out[0] = a * p0 - 0.5 * (w[1] * p2 - w[2] * p1) + b * wp * w[0]
    out[1] = a * p1 - 0.5 * (w[2] * p0 - w[0] * p2) + b * wp * w[1]
    out[2] = a * p2 - 0.5 * (w[0] * p1 - w[1] * p0) + b * wp * w[2]
    out[3:] = w
    return out


@njit(cache=True, nogil=True)
def se3_log_jacobian(H: np.ndarray) -> np.ndarray:
    """Jlog6 of a rigid transform H (4, 4), shape (6, 6): d log6(H exp(x)) / dx at x = 0.

    [[A, B], [0, A]] with A = Jlog3 = b w w^T + a I + 1/2 [w]x and
    B = (c (w . p) w w^T - (t^2 c + 2 b) p w^T + b w p^T + b (w . p) I + 1/2 [p]x) A
    (a, b, c of `_log_coefficients`). `pinocchio.Jlog6` is the reference.
    """
    w = rotation_log(np.ascontiguousarray(H[:3, :3]))
    t2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    a, b, c = _log_coefficients(math.sqrt(t2))
    p = np.empty(3)
    for i in range(3):
        p[i] = H[i, 3]
    wp = w[0] * p[0] + w[1] * p[1] + w[2] * p[2]
    A = np.empty((3, 3))
    G = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            A[i, j] = b * w[i] * w[j]
            G[i, j] = (c * wp * w[i] - (t2 * c + 2.0 * b) * p[i]) * w[j] + b * w[i] * p[j]
        A[i, i] += a
        G[i, i] += b * wp
    A[0, 1] -= 0.5 * w[2]
    A[1, 0] += 0.5 * w[2]
    A[0, 2] += 0.5 * w[1]
    A[2, 0] -= 0.5 * w[1]
    A[1, 2] -= 0.5 * w[0]
    A[2, 1] += 0.5 * w[0]
    G[0, 1] -= 0.5 * p[2]
    G[1, 0] += 0.5 * p[2]
    G[0, 2] += 0.5 * p[1]
    G[2, 0] -= 0.5 * p[1]
    G[1, 2] -= 0.5 * p[0]
    G[2, 1] += 0.5 * p[0]
    B = _dense_matmul(G, A)
    out = np.zeros((6, 6))
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, j]
            out[i, 3 + j] = B[i, j]
            out[3 + i, 3 + j] = A[i, j]
    return out


@njit(cache=True, inline="always")
def _compose(
    R: np.ndarray, p: np.ndarray, P: np.ndarray, R_out: np.ndarray, p_out: np.ndarray
) -> None:
    """(R_out, p_out) = (R, p) P: a rigid transform times a homogeneous one (4, 4)."""
    for r in range(3):
        p_out[r] = p[r]
        for k in range(3):
            p_out[r] += R[r, k] * P[k, 3]
        for c in range(3):
            acc = 0.0
            for k in range(3):
                acc += R[r, k] * P[k, c]
            R_out[r, c] = acc


@njit(cache=True, nogil=True)
def chain_kinematics(
    placements: np.ndarray, axes: np.ndarray, tool: np.ndarray, q: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Tool placement and tool-frame Jacobian of a serial chain of revolute joints.

    Joint i (0-based) sits at ``placements[i]`` (4, 4) in its parent's frame and turns about
    its own axis ``axes[i]`` (0, 1, 2: x, y, z) by q[i]; the tool sits at ``tool`` (4, 4) in the
    last joint's frame: X = prod_i (placements[i] Rot_axes[i](q[i])) tool. The Jacobian's column
    i is joint i's unit twist [p x w; w] in the tool frame (w = the axis, p = the joint's origin,
    both in tool coordinates): `pinocchio.computeFrameJacobian` with LOCAL. The references are
    `updateFramePlacement` and `computeFrameJacobian` (tests/test_control.py).

    Returns:
        (X as a homogeneous matrix (4, 4) [m], J (6, n)).
    """
    n = q.shape[0]
    Rs = np.empty((n, 3, 3))
    ps = np.empty((n, 3))
    R = np.eye(3)
    p = np.zeros(3)
    for i in range(n):
        # X_i = X_{i-1} P_i Rot(q_i)
        Rp = np.empty((3, 3))
        newp = np.empty(3)
        _compose(R, p, placements[i], Rp, newp)
        c_, s_ = math.cos(q[i]), math.sin(q[i])
        a = axes[i]
        u, w_ = (a + 1) % 3, (a + 2) % 3  # Rot about a: columns u, w_ turn in their plane
        for r in range(3):
            cu, cw = Rp[r, u], Rp[r, w_]
            Rp[r, u] = c_ * cu + s_ * cw
            Rp[r, w_] = -s_ * cu + c_ * cw
        R, p = Rp, newp
        Rs[i] = R
        ps[i] = p
    R_f = np.empty((3, 3))
    p_f = np.empty(3)
    _compose(R, p, tool, R_f, p_f)
    H = np.zeros((4, 4))
    H[:3, :3] = R_f
    H[:3, 3] = p_f
    H[3, 3] = 1.0
    J = np.empty((6, n))
    for i in range(n):
        a = axes[i]
        w = np.empty(3)
        d = np.empty(3)
        for r in range(3):
            acc_w = 0.0
            acc_d = 0.0
            for k in range(3):
                acc_w += R_f[k, r] * Rs[i, k, a]
                acc_d += R_f[k, r] * (ps[i, k] - p_f[k])
            w[r] = acc_w
            d[r] = acc_d
        J[0, i] = d[1] * w[2] - d[2] * w[1]
        J[1, i] = d[2] * w[0] - d[0] * w[2]
        J[2, i] = d[0] * w[1] - d[1] * w[0]
        J[3, i] = w[0]
        J[4, i] = w[1]
        J[5, i] = w[2]
    return H, J


@njit(cache=True, nogil=True)
def _relative(H: np.ndarray, H_d: np.ndarray) -> np.ndarray:
    """H^-1 H_d of two rigid transforms (4, 4)."""
    out = np.zeros((4, 4))
    for r in range(3):
        for c in range(3):
            acc = 0.0
            for k in range(3):
                acc += H[k, r] * H_d[k, c]
            out[r, c] = acc
        acc = 0.0
        for k in range(3):
            acc += H[k, r] * (H_d[k, 3] - H[k, 3])
        out[r, 3] = acc
    out[3, 3] = 1.0
    return out


@njit(cache=True, nogil=True)
def reference_ik(
    placements: np.ndarray,
    axes: np.ndarray,
    tool: np.ndarray,
    q_ref: np.ndarray,
    q0: np.ndarray,
    target: np.ndarray,
    twist: np.ndarray,
    pull: float,
    iterations: int,
    tolerance: float,
) -> tuple[np.ndarray, np.ndarray, float]:
    """The joint reference's differential IK onto X_d, for a serial chain (`chain_kinematics`).

    The compiled twin of `spacepeg.control.TaskImpedance._joint_reference`: a posture step
    (`null_space_step`) from q_ref towards q0, then up to `iterations` Gauss-Newton steps
    ``q <- q + (Jlog6(X^-1 X_d) J)^+ log6(X^-1 X_d)`` (`gauss_newton_step`, `se3_log`,
    `se3_log_jacobian`) until |log6| < tolerance, and v_ref = J(q)^+ X_d_dot.

    Args:
        placements, axes, tool: the chain (`chain_kinematics`).
        q_ref: the previous joint reference [rad], shape (n,). q0: the posture [rad], (n,).
        target: X_d as a homogeneous matrix (4, 4) [m]. twist: X_d_dot, tool frame, (6,).
        pull: the posture step's fraction [-]. tolerance: [m, rad].

    Returns:
        (q_ref [rad] (n,), v_ref [rad/s] (n,), |log6(X(q_ref)^-1 X_d)| [m, rad]).
    """
    _, J = chain_kinematics(placements, axes, tool, q_ref)
    q = null_space_step(J, q_ref, q0, pull)
    residual = np.inf
    converged = False
    for _ in range(iterations):
        H, J = chain_kinematics(placements, axes, tool, q)
        delta = _relative(H, target)
        err = se3_log(delta)
        residual = math.sqrt(np.sum(err * err))
        if residual < tolerance:
            converged = True
            break
        q = gauss_newton_step(se3_log_jacobian(delta), J, err, q)
    H, J = chain_kinematics(placements, axes, tool, q)
    if not converged:
        err = se3_log(_relative(H, target))
        residual = math.sqrt(np.sum(err * err))
    return q, _dense_matvec(right_pinv(J), twist), residual


@njit(cache=True, nogil=True)
def critic_terms(
    W: np.ndarray,
    b: np.ndarray,
    w: np.ndarray,
    x: np.ndarray,
    rate: float,
    A: float,
    kappa: float,
    learning_rate: float,
    epsilon: float,
    bound: float,
) -> tuple[np.ndarray, float, np.ndarray]:
    """One sample of the zero-sum critic: (d sigma/d s_n, H*, the trained weights).

    The compiled twin of `spacepeg.critic.ZeroSumCritic`'s `feature_gradient`, `hji_residual`
    and `update` (Eqs. 37, 40-42) at the normalised input x = (s_n, u_n, d_n):
    g = 1/2 W[:, 0] (tanh(b - W x)^2 - tanh(b + W x)^2), f = rate - u_n - d_n,
    L' = w . g, H* = A s_n^2 + L' f - kappa/4 L'^2, phi = g (f - kappa/2 L') and
    w <- clip(w - alpha H* phi / (epsilon + phi . phi), -bound, bound).

    Args:
        W: input weights (hidden, 3). b: biases (hidden,). w: output weights (hidden,).
        x: the normalised sample (3,). rate: ds_n/dt_n of the sample [-].
        A, kappa: the utility's weight and 1/B - 1/gamma^2. learning_rate: alpha.
        epsilon: the normalised step's regularisation. bound: the projection's box.
    """
    h = b.shape[0]
    g = np.empty(h)
    for i in range(h):
        z = W[i, 0] * x[0] + W[i, 1] * x[1] + W[i, 2] * x[2]
        plus = math.tanh(b[i] + z)
        minus = math.tanh(b[i] - z)
        g[i] = 0.5 * W[i, 0] * (minus * minus - plus * plus)
    drift = rate - x[1] - x[2]
    slope = 0.0
    for i in range(h):
        slope += w[i] * g[i]
    H = A * x[0] * x[0] + slope * drift - 0.25 * kappa * slope * slope
    phi = np.empty(h)
    norm = epsilon
    for i in range(h):
        phi[i] = g[i] * (drift - 0.5 * kappa * slope)
        norm += phi[i] * phi[i]
    trained = np.empty(h)
    for i in range(h):
        trained[i] = min(max(w[i] - learning_rate * H / norm * phi[i], -bound), bound)
    return g, H, trained


@njit(cache=True, nogil=True)
def task_force(
    Mx: np.ndarray,
    Cx: np.ndarray,
    accel: np.ndarray,
    rate: np.ndarray,
    force_d: np.ndarray,
    contact: np.ndarray,
    k_pf: float,
    s: np.ndarray,
    K: float,
    eta: float,
    epsilon: float,
) -> np.ndarray:
    """The slow task force of Eqs. (26)/(28) [N, N m], shape (6,).

    ``M_x accel + C_x rate + K s + eta tanh(s / epsilon) + F_d + k_pf (F_d - F_e)``: the
    compiled twin of `ImpedanceController._slow_force` (accel = X_d_ddot, rate = X_d_dot,
    K = eta = 0) and `SlidingModeImpedanceController._slow_force` (X_r_ddot, X_r_dot and the
    sliding variable s of Eq. 27) before the compensation.
    """
    out = _dense_matvec(Mx, accel) + _dense_matvec(Cx, rate)
    for i in range(6):
        if K != 0.0 or eta != 0.0:
            out[i] += K * s[i] + eta * math.tanh(s[i] / epsilon)
        out[i] += force_d[i] + k_pf * (force_d[i] - contact[i])
    return out
