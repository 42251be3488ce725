"""The plant's compiled hot paths (numba): the contact kernel, the sub-steps, the arm's dynamics.

One call graph, compiled with ``@njit(cache=True)``: `frozen_period` (a control period of the
fixed-base plant) calls `_frozen_step` (one measurement step's contact sub-steps), which calls
`contact_load` (the contact model) and the sub-step helpers, then `chain_dynamics` (the arm's
M, b, J and momentum rate) and `sense` (the force sensor's samples); `floating_period` (a
control period of the free-floating plant) calls `_frozen_step` and `sense` too, with the
bus a free-flyer root of the chain (`floating_dynamics`). numba's on-disk cache
checks only the file that defines a function, so a compiled caller in another file would keep
running a stale copy of an edited kernel: every compiled dependency of a function here lives in
this file. The controllers' kernels (`spacepeg._control_kernels`) are a second call graph:
neither file calls the other's functions.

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
consts as laid out by the index constants below (SURFACE_Z, ..., R2_TOP: `pack` writes them).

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
~ 1e-10 m against micrometre penetrations).

## The arm's dynamics and the period

`chain_dynamics` is a compiled twin of Pinocchio's rigid-body algorithms for a serial chain
(the section comment above it); `frozen_period` runs consecutive measurement steps with it, so
that a control period of the fixed-base plant is one compiled call. `floating_period` does the
same for the free-floating plant (rigid joints, the plate on the bus or in the world): the
bus's free flyer as the chain's root (`_floating_kinematics`, `_floating_bias`), the free
flyer's retraction, the centre-of-mass shift, the momentum projection and the reaction
wheels of `plant.bases.FloatingBase` (the section comment above `floating_period`).

## The references each kernel is tested against

- `contact_load`, `contact_load_compiled`: the numpy contact model, `contact.contact` and
  `contact._contact_load`, over random poses of every contact family, and bit for bit the
  straightforward kernel of `tests/frozen_kernel.py` (`tests/test_kernels.py`).
- `frozen_step`, `frozen_period` (the "frozen" integrator): the "full" integrator
  `plant._full_step`, which calls Pinocchio and the numpy contact model at every sub-step
  (`tests/test_simulate.py::test_frozen_integrator_matches_full_pinocchio_sub_steps`,
  `tests/test_plant.py::test_floating_frozen_matches_full`); `frozen_period` with
  `chain_dynamics` against the plant on Pinocchio's dynamics
  (`tests/test_plant.py::test_compiled_plant_matches_the_pinocchio_plant`) and against
  `FixedBasePlant.step` (`test_compiled_step_is_one_step_of_advance`).
- `chain_dynamics`: Pinocchio's crba, nonLinearEffects, computeFrameJacobian and
  computeCentroidalMomentumTimeVariation at random states
  (`tests/test_plant.py::test_compiled_dynamics_match_pinocchio`,
  `test_chain_of_a_one_joint_arm_matches_pinocchio`).
- `floating_dynamics` (the floating chain's H, b, tool Jacobian and pose, centre of mass):
  Pinocchio's crba, nonLinearEffects, computeFrameJacobian and centerOfMass on the free flyer
  at random states (`tests/test_floating.py::test_compiled_floating_dynamics_match_pinocchio`);
  `_free_flyer_integrate`, `_log3`: `pinocchio.integrate`, `pinocchio.log3`
  (`test_compiled_free_flyer_helpers_match_pinocchio`); `floating_period` against the
  floating plant on Pinocchio's dynamics (`tests/test_spacecraft.py`, the compiled floating
  period's tests: every log column to 1e-9 of its scale).
- `_rotation`, `substeps`, `sense`: `pinocchio.exp3`, the sub-step rule omega_c h <= factor
  and R^T w clipped per channel (`tests/test_simulate.py::test_compiled_sub_step_helpers`);
  `_implicit_factor`, `_implicit_velocity`: `numpy.linalg.solve` of the implicit system
  (`test_compiled_implicit_step_solves_the_implicit_system`).

Units: SI throughout (rad, rad/s, N m, m, N, s).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .contact import INV_PHI, REFINE_GAIN, REFINE_STEPS, SURFACES, Environment

__all__ = [
    "N_CONSTS",
    "chain_dynamics",
    "contact_load",
    "contact_load_compiled",
    "contact_surfaces",
    "floating_dynamics",
    "floating_period",
    "frozen_period",
    "frozen_step",
    "pack",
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
_FACE, _CORNER, _CHAMFER, _EDGE, _BORE = 1, 2, 4, 8, 16
assert SURFACES == ("face", "corner", "chamfer", "entry edge", "bore")  # their bits, in order
"""The bits of `contact.SURFACES` in a surfaces' bit set (`contact_surfaces`)."""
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
def _candidate(fm: float, f0: float, fp: float, um: float, up: float) -> bool:
    """contact._candidates' test of a sphere of depth f0 between its neighbours' fm and fp,
    um and up the bounds of the depth over the intervals before and after it [m]."""
    return f0 >= fm and f0 > fp and max(up, um) > 0.0


@njit(cache=True, inline="always")
def _bound(fa: float, fb: float, slope: float, step: float) -> float:
    """contact._interval_bounds of one interval: (fa + fb + slope step) / 2 [m]."""
    return 0.5 * (fa + fb + slope * step)


@njit(cache=True, inline="always")
def _rim_slope(
    consts: np.ndarray, ra: float, rb_: float, za: float, zb: float, lz: float, a: float,
    step: float,
) -> float:  # fmt: skip
    """contact._rim_slopes of one interval between centres at radii ra, rb_ and heights za, zb
    [m]; lz = rc sin(tilt), a = rc o + rc^2 sin^2(tilt) / 2 (pose scalars) [m/rad]."""
    rc = consts[RIM_RADIUS]
    r_lo = min(ra, rb_) - 0.5 * rc * step
    z_lo = min(za, zb) - 0.5 * lz * step
    lr = a / max(r_lo, 1e-300) if r_lo * rc > a else rc
    if r_lo >= consts[RB] + consts[UB] and z_lo >= consts[ZC] + consts[UB]:
        return lz
    return math.sqrt(lr * lr + lz * lz)


@njit(cache=True, inline="always")
def _edge_slope(consts: np.ndarray, da: float, db: float, b: float, step: float) -> float:
    """contact._edge_slopes of one interval between spheres at distances da, db from the peg
    axis [m]; b = rb (e0 + rb sin^2(tilt) / 2) (pose scalar) [m^2/rad]."""
    rb = consts[RB]
    d_lo = min(da, db) - 0.5 * rb * step
    return b / max(d_lo, 1e-300) if d_lo * rb > b else rb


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
) -> tuple[float, bool, float, float]:
    """(depth, inside) of fixed rim sphere i (`_rim_depth`), its centre's squared radius from
    the hole axis [m^2] and its height [m]."""
    x, y, z = _rim_centre(rim, i, R, ox, oy, oz)
    r2 = x * x + y * y
    f, ins = _rim_depth(consts, r2, z)
    return f, ins, r2, z


@njit(cache=True, inline="always")
def _edge_sphere_depth(
    consts: np.ndarray, edge: np.ndarray, j: int, px: float, py: float, pz: float, zx: float,
    zy: float, zz: float,
) -> tuple[float, float]:  # fmt: skip
    """Depth of fixed entry-edge sphere j against the peg side, -1 beyond its axial span, and
    its centre's distance from the peg axis [m]."""
    qx, qy, qz = edge[j, 0] - px, edge[j, 1] - py, edge[j, 2] - pz
    za = qx * zx + qy * zy + qz * zz
    d = math.sqrt(max(qx * qx + qy * qy + qz * qz - za * za, 1e-24))
    return (consts[SIDE] - d if za <= -consts[RHO] and za >= -consts[PEG_LENGTH] else -1.0), d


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

    `contact_surfaces` without the surfaces: (count, stiffness, friction damping).
    """
    count, stiffness, damping, _ = contact_surfaces(consts, rim, edge, R, p, v, w, wrench_out)
    return count, stiffness, damping


@njit(cache=True, nogil=True, error_model="numpy")
def contact_surfaces(
    consts: np.ndarray,
    rim: np.ndarray,
    edge: np.ndarray,
    R: np.ndarray,
    p: np.ndarray,
    v: np.ndarray,
    w: np.ndarray,
    wrench_out: np.ndarray,
) -> tuple[int, float, float, int]:
    """`contact_load` and the surfaces its points are on: (count, stiffness, friction damping,
    surfaces), surfaces a bit set of `contact.SURFACES` (bit i: SURFACES[i] holds a point;
    `contact.surface_mask` is its numpy twin). Nothing checked.

    Args:
        consts, rim, edge: `pack(env)`.
        R: (3, 3) tool orientation in world; p: (3,) tool origin (tip centre) [m].
        v: (3,) velocity of the tool origin [m/s]; w: (3,) angular velocity [rad/s]; world axes.
        wrench_out: (6,) written: [force N; torque N m about p] on the peg, world axes; zeros
            without a contact point.

    Returns:
        (number of contact points, stiffness sum(1.5 F_n / max(delta, 1e-12)) [N/m],
        friction damping mu sum(F_n) / v_eps [N s/m], the surfaces' bit set), the first three
        as `contact._contact_load`.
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
        return 0, 0.0, 0.0, 0
    vx, vy, vz, wx, wy, wz = v[0], v[1], v[2], w[0], w[1], w[2]
    hc, mu, v_eps2 = consts[HC], consts[MU], consts[V_EPS2]
    count, surfaces = 0, 0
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
        # the slope bound's pose scalars (contact._rim_slopes)
        rc = consts[RIM_RADIUS]
        sin2 = max(0.0, 1.0 - zz * zz)
        lz = rc * math.sqrt(sin2)
        a_r = rc * math.hypot(px - rho * zx - cx, py - rho * zy - cy) + 0.5 * rc * rc * sin2
        # one pass in sphere order, the fixed depths of i - 1, i, i + 1 at hand (cyclic)
        f_last, ins_last, r2_last, z_last = _rim_sphere_depth(consts, rim, n_rim - 1, R, ox, oy,
                                                              oz)  # fmt: skip
        f_first, ins_first, r2_first, z_first = _rim_sphere_depth(consts, rim, 0, R, ox, oy, oz)
        fm, f0, ins0 = f_last, f_first, ins_first
        r2m, r20, zm, z0 = r2_last, r2_first, z_last, z_first
        for i in range(n_rim):
            if i + 2 < n_rim:
                fp, ins_p, r2p, zp = _rim_sphere_depth(consts, rim, i + 1, R, ox, oy, oz)
            elif i + 2 == n_rim:
                fp, ins_p, r2p, zp = f_last, ins_last, r2_last, z_last
            else:
                fp, ins_p, r2p, zp = f_first, ins_first, r2_first, z_first
            f_i, ins_i = f0, ins0
            candidate = f0 >= fm and f0 > fp
            if candidate:  # may its bracket touch? (the bound over the two intervals)
                rm_, r0_, rp_ = math.sqrt(r2m), math.sqrt(r20), math.sqrt(r2p)
                um = _bound(fm, f0, _rim_slope(consts, rm_, r0_, zm, z0, lz, a_r, step), step)
                up = _bound(f0, fp, _rim_slope(consts, r0_, rp_, z0, zp, lz, a_r, step), step)
                candidate = _candidate(fm, f0, fp, um, up)
            fm, f0, ins0 = f0, fp, ins_p
            r2m, r20, zm, z0 = r20, r2p, z0, zp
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
                surface = _FACE
            else:
                dist = math.sqrt(nr * nr + nz * nz)
                ins = nr > nz
                if not (dist < reach or ins):
                    continue
                if ins:  # more than rho + r_e deep: push out along the nearest face
                    g0, g1, g2 = s - ub, -u, (s - u) / _S2
                    if g1 > g0 and g1 >= g2:  # argmax: the first of equal maxima
                        nr, nz, dist, surface = -1.0, 0.0, g1, _BORE
                    elif g2 > g0 and g2 > g1:
                        nr, nz, dist, surface = -_INV_S2, _INV_S2, g2, _CHAMFER
                    else:
                        nr, nz, dist, surface = 0.0, 1.0, g0, _FACE
                    v2 = False
                else:
                    nr, nz = nr / dist, nz / dist
                    bore = s <= 0.0
                    v2 = t2 <= 0.0 and not bore  # on the entry-edge arc
                    # the profile's part nearest the centre: bore line, entry-edge arc, top
                    # line, top corner arc or chamfer line (contact.surface_mask)
                    if bore:
                        surface = _BORE
                    elif v2:
                        surface = _EDGE
                    elif u >= ub:
                        surface = _FACE
                    elif t2 >= l2:
                        surface = _CORNER
                    else:
                        surface = _CHAMFER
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
            surfaces |= surface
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
            # the slope bound's pose scalar (contact._edge_slopes)
            rb = consts[RB]
            b_e = rb * (e0 + 0.5 * rb * max(0.0, 1.0 - zz * zz))
            # one pass in sphere order, as the rim's
            f_last, d_last = _edge_sphere_depth(consts, edge, n_edge - 1, px, py, pz, zx, zy, zz)
            f_first, d_first = _edge_sphere_depth(consts, edge, 0, px, py, pz, zx, zy, zz)
            fm, f0, dm, d0 = f_last, f_first, d_last, d_first
            for j in range(n_edge):
                if j + 2 < n_edge:
                    fp, dp = _edge_sphere_depth(consts, edge, j + 1, px, py, pz, zx, zy, zz)
                elif j + 2 == n_edge:
                    fp, dp = f_last, d_last
                else:
                    fp, dp = f_first, d_first
                f_j = f0
                candidate = f0 >= fm and f0 > fp
                if candidate:  # the bound from the unfiltered depths side - d
                    um = _bound(side - dm, side - d0, _edge_slope(consts, dm, d0, b_e, step), step)
                    up = _bound(side - d0, side - dp, _edge_slope(consts, d0, dp, b_e, step), step)
                    candidate = _candidate(fm, f0, fp, um, up)
                fm, f0, dm, d0 = f0, fp, d0, dp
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
                surfaces |= _EDGE
    if count == 0:
        return 0, 0.0, 0.0, 0
    wrench_out[0], wrench_out[1], wrench_out[2] = acc[0], acc[1], acc[2]
    # torque = sum arm x force: (m_yz - m_zy, m_zx - m_xz, m_xy - m_yx)
    wrench_out[3], wrench_out[4], wrench_out[5] = acc[6] - acc[8], acc[7] - acc[4], acc[3] - acc[5]
    return count, acc[9], mu * acc[10] / consts[V_EPS], surfaces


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
def substep_count(rule: tuple, k_contact: float) -> int:
    """The sub-steps of a step whose stiffest contact has rate k_contact [N/m], under `rule` =
    (dt [s], k_previous, factor, max_substeps, mass [kg], floor): `substeps`, never fewer
    than the floor. The one sub-step rule of both integrators (`plant.substeps`)."""
    dt, _, factor, max_substeps, mass, floor = rule
    return max(floor, substeps(k_contact, mass, dt, factor, max_substeps))


@njit(cache=True, nogil=True)
def redo_count(rule: tuple, k_max: float, n_sub: int) -> int:
    """The sub-steps to take a step again with, having met a contact of rate k_max [N/m]
    with n_sub of them; 0 if the step stands (enough of them, or already at the most)."""
    needed = substep_count(rule, k_max)
    if needed <= n_sub or n_sub >= rule[3]:
        return 0
    return needed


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
) -> tuple[int, bool, float, float, float, int]:
    """One measurement step of dt [s] from (q0, v0) with M, b, J frozen at its start.

    The arguments are plain tuples (a numba call with tuples costs a third of one with named
    tuples), laid out as:

    Args:
        start: (q0, v0), the joint state at the step's start [rad, rad/s], (n,) each
            (tangent coordinates for a floating base).
        dynamics: (M, b, J, p0, R0, S) at q0: joint-space inertia (n, n) [kg m^2], bias forces
            (n,) [N m], tool Jacobian LOCAL_WORLD_ALIGNED (6, n), tool origin (3,) [m] and
            orientation (3, 3), and the stiffness S of elastic joints' springs (n, n) [N m/rad]
            (`plant.joints.FlexibleJoints`), or (0, 0) for none. With springs, the sub-steps
            take S, the servo's K and D by the trapezoidal rule (Newmark's average
            acceleration: q+ = q + h (v + v+) / 2, the forces at the mean state), which keeps
            a linear passive system's energy at any step; without, K and D implicitly
            (backward Euler in them, q+ = q + h v+), the paper's plant as it always stepped.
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
        largest contact force |f| of any sub-step [N]: the instant peak the 1 ms mean hides,
        the surfaces in contact at that sub-step: a bit set of `contact.SURFACES`, 0 without
        contact (`contact_surfaces`)).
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
) -> tuple[int, bool, float, float, float, int]:
    """`frozen_step` in the work arrays of `_step_work` (no allocation)."""
    q0, v0 = start
    M, b, J, p0, R0, S = dynamics
    K, D, tau_c, Kv, elapsed = servo
    dt, k_previous, _, _, mass, _ = rule
    springs = S.shape[0] > 0  # elastic joints: the trapezoidal rule (`frozen_step`)
    KS, v_old = K, v0
    if springs:
        KS = K + S
        v_old = np.empty(q0.size)
    consts, rim, edge = contact
    q_out, v_out, wrench_out, impulse_out = out
    w, L, inv_diag, q, v, tau, y, R, p, lin, ang, rot, Mv = work
    n_sub = substep_count(rule, k_previous)
    n = q0.size
    for i in range(6):
        w[i] = 0.0
    while True:
        h = dt / n_sub
        if springs:  # M + (h/2) D + (h/2)^2 (K + S)
            _implicit_factor(M, D, KS, 0.5 * h, L, inv_diag)
        else:
            _implicit_factor(M, D, K, h, L, inv_diag)
        q[:] = q0
        v[:] = v0
        for i in range(6):
            wrench_out[i] = 0.0
            impulse_out[i] = 0.0
        k_max, touched, peak, kind = 0.0, False, 0.0, 0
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
            points, k_c, c_f, surfaces = contact_surfaces(consts, rim, edge, R, p, lin, ang, w)
            k_c = max(k_c, c_f * c_f / mass)  # friction's viscous rate, as a spring's
            k_max = max(k_max, k_c)
            if s == n_sub:
                # the step's end state: a contact that began inside the step must have been
                # integrated with the sub-steps its stiffness needs (else the state enters the
                # next step inside the plate with elastic energy no sub-step paid for)
                break
            f2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
            if f2 > peak:
                peak, kind = f2, surfaces
            t_s = elapsed + s * h
            for r in range(n):  # tau = tau_c + K_v t - K q - b (+ J^T w)
                acc = tau_c[r] + Kv[r] * t_s - b[r]
                if springs:  # - (K + S) (q + h v / 4) - D v / 2: the trapezoidal rule's
                    for c in range(n):
                        acc -= KS[r, c] * (q[c] + 0.25 * h * v[c]) + 0.5 * D[r, c] * v[c]
                else:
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
            if springs:
                v_old[:] = v
                _implicit_velocity(L, inv_diag, M, v, h, tau, y, v)
                for i in range(n):
                    q[i] += 0.5 * h * (v_old[i] + v[i])
            else:
                _implicit_velocity(L, inv_diag, M, v, h, tau, y, v)
                for i in range(n):
                    q[i] += h * v[i]
        needed = redo_count(rule, k_max, n_sub)
        if needed == 0:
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
    return n_sub, touched, k_c, energy, math.sqrt(peak), kind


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
# and under gravity `dh` is dh_O/dt - W, W = Ic_0 (g; 0) the arm's weight about the origin
# (what RNEA's root wrench gives): the wrench base and tool exert on the arm, so that the
# arm's wrench on its base, f_tool - dh, carries its weight;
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
            the arm's momentum about the world origin, world axes, less the wrench of its weight
            under gravity (with gravity off: the momentum rate) [N; N m].
    """
    _chain_dynamics(chain, q, v, a, out, _chain_work(q.shape[0]))


@njit(cache=True, nogil=True)
def _chain_work(n: int) -> tuple:
    """The work arrays of `_chain_dynamics` for n joints (allocated once per period)."""
    e = np.empty
    return (e((n, 6)), e((n, 6)), e((n, 13)), e((n, 3)), e((3, 3)), e((3, 3)), e(3), e(6),
            e(6), e(6), e(13), e(6), e(6), e(6), e(6))  # fmt: skip


@njit(cache=True, inline="always")
def _body_wrench(
    I: np.ndarray, V: np.ndarray, A: np.ndarray, out: np.ndarray, iv: np.ndarray
) -> None:
    """out = I A + V x* (I V): a body's wrench [N; N m] from its inertia about the world origin
    I (13,), twist V and acceleration A (6,), world axes (iv: scratch, left holding I V)."""
    _inertia_times(I, A, out)
    _inertia_times(I, V, iv)
    # V x* (I V) = (w x f; w x n + v x f)
    vl0, vl1, vl2, w0, w1, w2 = V[0], V[1], V[2], V[3], V[4], V[5]
    fl0, fl1, fl2, fa0, fa1, fa2 = iv[0], iv[1], iv[2], iv[3], iv[4], iv[5]
    out[0] += w1 * fl2 - w2 * fl1
    out[1] += w2 * fl0 - w0 * fl2
    out[2] += w0 * fl1 - w1 * fl0
    out[3] += (w1 * fa2 - w2 * fa1) + (vl1 * fl2 - vl2 * fl1)
    out[4] += (w2 * fa0 - w0 * fa2) + (vl2 * fl0 - vl0 * fl2)
    out[5] += (w0 * fa1 - w1 * fa0) + (vl0 * fl1 - vl1 * fl0)


@njit(cache=True, inline="always")
def _joint_frame(
    chain: tuple,
    i: int,
    qi: float,
    R: np.ndarray,
    R_new: np.ndarray,
    pos: np.ndarray,
    o: np.ndarray,
    S: np.ndarray,
) -> None:
    """Joint i of the packed chain at angle qi [rad]: moves (R, pos) from joint i - 1's frame
    to joint i's (o_i = o_{i-1} + R_{i-1} pp_i; R_i = R_{i-1} Rp_i Rot(axis_i, qi)) and writes
    its origin o[i] [m] and world motion subspace S[i] = (o_i x z_i; z_i) (R_new: scratch)."""
    Rp, pp, axis = chain[0], chain[1], chain[2]
    for r in range(3):
        pos[r] += R[r, 0] * pp[i, 0] + R[r, 1] * pp[i, 1] + R[r, 2] * pp[i, 2]
    ux, uy, uz = axis[i, 0], axis[i, 1], axis[i, 2]
    c, s = math.cos(qi), math.sin(qi)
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


@njit(cache=True, nogil=True)
def _chain_dynamics(
    chain: tuple, q: np.ndarray, v: np.ndarray, a: np.ndarray, out: tuple, work: tuple
) -> None:
    """`chain_dynamics` in the work arrays of `_chain_work` (no allocation)."""
    _, _, _, mass, lever, inertia, tool, gravity = chain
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
        _joint_frame(chain, i, q[i], R, R_new, pos, o, S)
        ox, oy, oz = o[i, 0], o[i, 1], o[i, 2]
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
        _body_wrench(body[i], V, A, F[i], iv)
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
    if gravity[0] != 0.0 or gravity[1] != 0.0 or gravity[2] != 0.0:
        for r in range(6):  # grav: the whole arm's Ic_0 (-g; 0) = -W, from the last pass
            dh[r] += grav[r]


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
    joints: tuple,
) -> tuple[int, float]:
    """Consecutive measurement steps of the fixed-base plant, all compiled: `frozen_step` with
    the arm's dynamics from `chain_dynamics`, the base wrench, the sensor's samples and the log.

    Step j runs from t = t0 + (k0 + j) dt to t + dt and writes row k0 + j of the log; its
    M, b, J and tool pose are `chain_dynamics` at its start, as `plant.FixedBasePlant.step`
    takes them from Pinocchio.

    Args:
        chain: `model.chain_of(arm)`.
        state: (q, v, k_contact): joint state [rad, rad/s] (n,), updated in place, and the
            previous step's contact rate [N/m] in a (1,) array, updated.
        servo: (K, D, tau_ff, q_ref, v_ref, t_cmd): the held `servo.JointCommand` and the
            time its hold began [s]; regrouped here as `plant.joints.RigidJoints.hold` does
            (tau_c = tau_ff + K q_ref + D v_ref, K_v = K v_ref).
        rule: (dt, factor, max_substeps, mass, energy_limit, floor) as `frozen_step`'s rule, and
            the kinetic energy that counts as a blow-up [J].
        contact: `pack(environment)`.
        sensor: (limits, total, clipped) of `sensor.ForceSensor.buffers`: every step in contact
            adds its mean wrench in tool axes, clipped (`sense`).
        log: (q, v, tool_position, tool_rotation, contact_wrench, base_wrench, substeps,
            in_contact, contact_impulse, contact_peak, contact_surfaces) arrays with one row
            per step
            (`plant.StepRecord.compiled`: by name).
        span: (t0, k0, steps).
        joints: elastic joints (`plant.joints.FlexibleJoints`): (B [kg m^2], K_T [N m/rad],
            D_T [N m s/rad], theta [rad], theta' [rad/s], link angles log, link rates log),
            (n,) each and (N, n) logs; theta, theta' updated in place. The servo then acts on
            the motors, `state` and the log's q, v are the motors' (the encoders'), the logs
            take the links'; all empty: rigid joints.

    Returns:
        (steps taken, the kinetic energy 1/2 v^T M v at the end of the last [J], NaN if the
        state is not finite): `steps` unless step j diverged (its energy not below the limit,
        NaN too): then j + 1, `state` holds that step's end and row k0 + j is not written.
    """
    B = joints[0]
    if B.shape[0] > 0:
        return _elastic_period(chain, state, servo, rule, contact, sensor, log, span, joints)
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
    t0, k0, steps = span
    M, b, J = np.empty((n, n)), np.empty(n), np.empty((6, n))
    p, R, dh = np.empty(3), np.empty((3, 3)), np.empty(6)
    no_springs = np.zeros((0, 0))  # the rigid chain
    dyn = (M, b, J, p, R, dh)
    a = np.zeros(n)
    q1, v1, wrench, impulse = np.empty(n), np.empty(n), np.empty(6), np.empty(6)
    chain_work, step_work = _chain_work(n), _step_work(n)
    _chain_dynamics(chain, q, v, a, dyn, chain_work)
    energy = 0.0
    for j in range(steps):
        k = k0 + j
        t = t0 + k * dt
        n_sub, touched, k_c, energy, f_peak, kind = _frozen_step(
            (q, v), (M, b, J, p, R, no_springs), (K, D, tau_c, Kv, t - t_cmd),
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
        _log_step(k, q, v, p, R, wrench, impulse, dh, n_sub, touched, (f_peak, kind), log)
        if touched:
            sense(R, wrench, limits, total, clipped)
    return steps, energy


@njit(cache=True, nogil=True)
def _log_step(
    k: int,
    q: np.ndarray,
    v: np.ndarray,
    p: np.ndarray,
    R: np.ndarray,
    wrench: np.ndarray,
    impulse: np.ndarray,
    dh: np.ndarray,
    n_sub: int,
    touched: bool,
    peak: tuple,
    log: tuple,
) -> None:
    """Row k of the log; the arm's wrench on its base about the world origin, f_tool - dh_O/dt.
    peak: (the step's largest sub-step |f| [N], the surfaces at that sub-step)."""
    lq, lv, lp, lR, lw, lb, lsub, ltouch, limp, lpeak, lkind = log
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
    lpeak[k], lkind[k] = peak


@njit(cache=True, nogil=True)
def _elastic_period(
    chain: tuple,
    state: tuple,
    servo: tuple,
    rule: tuple,
    contact: tuple,
    sensor: tuple,
    log: tuple,
    span: tuple,
    joints: tuple,
) -> tuple[int, float]:
    """`frozen_period` on elastic joints: the links' dynamics from `chain_dynamics`, the motors
    appended (`plant.joints.FlexibleJoints.augment`'s layout: M = diag(M, B), b = (b, 0),
    J = (J, 0), the springs K_T taken by `frozen_step`'s trapezoidal rule), the servo on the
    motors and the joints' damping D_T as `FlexibleJoints.hold` lays them out. `state`'s
    q, v are the links' here (updated in place), `joints`' theta, theta' the motors'."""
    B, KT, DT, theta, theta_rate, log_angle, log_rate = joints
    q, v, k_contact = state
    K, D, tau_ff, q_ref, v_ref, t_cmd = servo
    dt, factor, max_substeps, mass, energy_limit, floor = rule
    limits, total, clipped = sensor
    lq, lv = log[0], log[1]
    t0, k0, steps = span
    n = B.shape[0]
    m = 2 * n
    # the held terms over (links, motors)
    Ka, Da, S = np.zeros((m, m)), np.zeros((m, m)), np.zeros((m, m))
    tau_c, Kv = np.zeros(m), np.zeros(m)
    for r in range(n):
        acc_c, acc_v = tau_ff[r], 0.0
        for c in range(n):
            Ka[n + r, n + c] = K[r, c]
            Da[n + r, n + c] = D[r, c]
            acc_c += K[r, c] * q_ref[c] + D[r, c] * v_ref[c]
            acc_v += K[r, c] * v_ref[c]
        tau_c[n + r], Kv[n + r] = acc_c, acc_v
    for i in range(n):
        S[i, i] += KT[i]
        S[n + i, n + i] += KT[i]
        S[i, n + i] -= KT[i]
        S[n + i, i] -= KT[i]
        Da[i, i] += DT[i]
        Da[n + i, n + i] += DT[i]
        Da[i, n + i] -= DT[i]
        Da[n + i, i] -= DT[i]
    M, b, J = np.empty((n, n)), np.empty(n), np.empty((6, n))
    p, R, dh = np.empty(3), np.empty((3, 3)), np.empty(6)
    Ma, ba, Ja = np.zeros((m, m)), np.zeros(m), np.zeros((6, m))
    for i in range(n):
        Ma[n + i, n + i] = B[i]
    dyn = (M, b, J, p, R, dh)
    a = np.zeros(n)
    x, u = np.empty(m), np.empty(m)
    x1, u1, wrench, impulse = np.empty(m), np.empty(m), np.empty(6), np.empty(6)
    chain_work, step_work = _chain_work(n), _step_work(m)
    _chain_dynamics(chain, q, v, a, dyn, chain_work)
    energy = 0.0
    for j in range(steps):
        k = k0 + j
        t = t0 + k * dt
        for r in range(n):
            x[r], u[r], x[n + r], u[n + r] = q[r], v[r], theta[r], theta_rate[r]
            ba[r] = b[r]
            for c in range(n):
                Ma[r, c] = M[r, c]
        for r in range(6):
            for c in range(n):
                Ja[r, c] = J[r, c]
        n_sub, touched, k_c, energy, f_peak, kind = _frozen_step(
            (x, u), (Ma, ba, Ja, p, R, S), (Ka, Da, tau_c, Kv, t - t_cmd),
            (dt, k_contact[0], factor, max_substeps, mass, floor), contact,
            (x1, u1, wrench, impulse),
            step_work,
        )  # fmt: skip
        for i in range(n):
            a[i] = (u1[i] - v[i]) / dt
            q[i], v[i] = x1[i], u1[i]
            theta[i], theta_rate[i] = x1[n + i], u1[n + i]
        k_contact[0] = k_c
        if not energy < energy_limit:  # NaN too
            return j + 1, energy
        _chain_dynamics(chain, q, v, a, dyn, chain_work)
        _log_step(k, q, v, p, R, wrench, impulse, dh, n_sub, touched, (f_peak, kind), log)
        log_angle[k, :] = q  # the links'; the encoders' (the motors') in the log's q, v
        log_rate[k, :] = v
        lq[k, :] = theta
        lv[k, :] = theta_rate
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


# --- the free-floating plant: the bus as a free-flyer root of the chain ------------------------
#
# The bus is joint 1 of Pinocchio's model, a free flyer whose velocity coordinates are the bus's
# twist in its own frame (LOCAL), nu = (v_b; w_b); the arm's joints follow as in the fixed-base
# chain, placed on the bus. In the world-frame spatial algebra of `_chain_dynamics` the bus
# twist is Sb nu, Sb = Ad(oMb) = [[R, [p]x R], [0, R]] (its six motion subspaces), and spatial
# accelerations transform by Ad alone, so a bus at rest in its own frame has A = 0. Then
#
#   H = [[Sb^T Ic_0 Sb, Sb^T Ic_i S_i], [., M_ij]]  (Ic_0: the whole system's inertia),
#   b = (Sb^T sum_k F_k; S_i . sum_{k >= i} F_k),  F_k = I_k A_k + V_k x* I_k V_k  (bus too),
#
# Pinocchio's crba and nonLinearEffects on the free flyer (gravity off: a floating system falls
# as a whole); the tool Jacobian LOCAL_WORLD_ALIGNED has the bus's columns (R_j; 0) and
# (z_j x (p_t - p_b); z_j), z_j = R[:, j]. The momentum carried, about the world origin, is
# Ad^-T (H[:6] v) (`plant.bases.FloatingBase._carried`). `model.floating_chain_of` packs it.
#
# fchain = ((bus mass, lever (3,), inertia (3, 3)), chain) with `chain` as `chain_of`'s.
#
# `floating_period` is `plant.bases.FloatingBase` stepped by `plant.ComposedPlant.step`, all
# compiled: the wheels' load held over the step, the contact relative to the bus for a plate on
# it, `frozen_step`'s sub-steps in the tangent space at the step's start, the free flyer's
# retraction (Pinocchio's integrate: M exp6(dx), its quaternion renormalised to first order),
# the centre-of-mass shift and the momentum projection of `FloatingBase.finish`.


@njit(cache=True, nogil=True)
def _floating_work(n: int) -> tuple:
    """The work arrays of `_floating_kinematics` and `_floating_bias` for n arm joints."""
    e = np.empty
    nb = 6 + n
    return (e((3, 3)), e(3), e((n, 6)), e((n, 3)), e((n + 1, 13)), e(3), e((3, 3)),
            e((6, nb)), e((nb, nb)), e(3), e((6, 6)), e((3, 3)), e((3, 3)), e(3), e(13),
            e((n, 6)), e(6), e((n + 1, 6)), e(6), e(6), e(6), e(6))  # fmt: skip


@njit(cache=True, inline="always")
def _world_inertia(
    m: float, lever: np.ndarray, Ic: np.ndarray, R: np.ndarray, pos: np.ndarray,
    out: np.ndarray, RI: np.ndarray,
) -> None:  # fmt: skip
    """out = (m, m c, I_O) of a body (mass m, centre `lever` and inertia Ic about it in its
    frame) whose frame is at (R, pos) in the world; RI (3, 3) work."""
    cx = pos[0] + R[0, 0] * lever[0] + R[0, 1] * lever[1] + R[0, 2] * lever[2]
    cy = pos[1] + R[1, 0] * lever[0] + R[1, 1] * lever[1] + R[1, 2] * lever[2]
    cz = pos[2] + R[2, 0] * lever[0] + R[2, 1] * lever[1] + R[2, 2] * lever[2]
    out[0] = m
    out[1], out[2], out[3] = m * cx, m * cy, m * cz
    cc = cx * cx + cy * cy + cz * cz
    ctr = (cx, cy, cz)
    for r in range(3):
        for k in range(3):
            RI[r, k] = R[r, 0] * Ic[0, k] + R[r, 1] * Ic[1, k] + R[r, 2] * Ic[2, k]
    for r in range(3):
        for col in range(r, 3):
            acc = RI[r, 0] * R[col, 0] + RI[r, 1] * R[col, 1] + RI[r, 2] * R[col, 2]
            acc -= m * ctr[r] * ctr[col]
            if r == col:
                acc += m * cc
            out[4 + 3 * r + col] = acc
            out[4 + 3 * col + r] = acc


@njit(cache=True, inline="always")
def _quaternion_rotation(q: np.ndarray, R: np.ndarray) -> None:
    """R of the quaternion q[3:7] = (x, y, z, w) (Eigen's toRotationMatrix, unnormalised)."""
    x, y, z, w = q[3], q[4], q[5], q[6]
    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    R[0, 0], R[0, 1], R[0, 2] = 1.0 - (tyy + tzz), txy - twz, txz + twy
    R[1, 0], R[1, 1], R[1, 2] = txy + twz, 1.0 - (txx + tzz), tyz - twx
    R[2, 0], R[2, 1], R[2, 2] = txz - twy, tyz + twx, 1.0 - (txx + tyy)


@njit(cache=True, nogil=True)
def _floating_kinematics(fchain: tuple, q: np.ndarray, full: bool, work: tuple) -> None:
    """The floating chain at q (7 + n: bus position, quaternion (x, y, z, w), joint angles):
    the bus placement, the joints' motion subspaces and origins, the bodies' inertias about
    the world origin (bus first), the tool pose and the centre of mass times the mass; with
    `full`, the tool Jacobian (6, 6 + n) and H (6 + n, 6 + n) too (section comment above)."""
    bus, chain = fchain
    m_bus, lever_bus, inertia_bus = bus
    _, _, _, mass, lever, inertia, tool, _ = chain
    Rt, pt = tool
    (Rb, pb, S, o, body, p_out, R_out, J, H, mc, Sb, R, R_new, pos, comp, ics, tmp,
     _, _, _, _, _) = work  # fmt: skip
    n = q.shape[0] - 7
    _quaternion_rotation(q, Rb)
    for r in range(3):
        pb[r] = q[r]
        pos[r] = q[r]
        for col in range(3):
            R[r, col] = Rb[r, col]
    _world_inertia(m_bus, lever_bus, inertia_bus, Rb, pb, body[0], R_new)
    for i in range(n):
        _joint_frame(chain, i, q[7 + i], R, R_new, pos, o, S)
        _world_inertia(mass[i], lever[i], inertia[i], R, pos, body[1 + i], R_new)
    for r in range(3):
        p_out[r] = pos[r] + R[r, 0] * pt[0] + R[r, 1] * pt[1] + R[r, 2] * pt[2]
        for col in range(3):
            R_out[r, col] = R[r, 0] * Rt[0, col] + R[r, 1] * Rt[1, col] + R[r, 2] * Rt[2, col]
    for r in range(3):
        acc = 0.0
        for i in range(n + 1):
            acc += body[i, 1 + r]
        mc[r] = acc
    # the bus's motion subspaces, Sb[c] the twist of velocity coordinate c: (R_c; 0) then
    # (p_b x z; z), z = R[:, c - 3]
    for c in range(3):
        zx, zy, zz = Rb[0, c], Rb[1, c], Rb[2, c]
        Sb[c, 0], Sb[c, 1], Sb[c, 2], Sb[c, 3], Sb[c, 4], Sb[c, 5] = zx, zy, zz, 0.0, 0.0, 0.0
        Sb[3 + c, 0] = pb[1] * zz - pb[2] * zy
        Sb[3 + c, 1] = pb[2] * zx - pb[0] * zz
        Sb[3 + c, 2] = pb[0] * zy - pb[1] * zx
        Sb[3 + c, 3], Sb[3 + c, 4], Sb[3 + c, 5] = zx, zy, zz
    if not full:
        return
    px, py, pz = p_out[0], p_out[1], p_out[2]
    for c in range(3):
        zx, zy, zz = Rb[0, c], Rb[1, c], Rb[2, c]
        J[0, c], J[1, c], J[2, c], J[3, c], J[4, c], J[5, c] = zx, zy, zz, 0.0, 0.0, 0.0
        dx, dy, dz = px - pb[0], py - pb[1], pz - pb[2]
        J[0, 3 + c], J[1, 3 + c] = zy * dz - zz * dy, zz * dx - zx * dz
        J[2, 3 + c] = zx * dy - zy * dx
        J[3, 3 + c], J[4, 3 + c], J[5, 3 + c] = zx, zy, zz
    for j in range(n):  # z_j x (p - o_j); z_j
        zx, zy, zz = S[j, 3], S[j, 4], S[j, 5]
        dx, dy, dz = px - o[j, 0], py - o[j, 1], pz - o[j, 2]
        c = 6 + j
        J[0, c], J[1, c], J[2, c] = zy * dz - zz * dy, zz * dx - zx * dz, zx * dy - zy * dx
        J[3, c], J[4, c], J[5, c] = zx, zy, zz
    for r in range(13):
        comp[r] = 0.0
    for i in range(n - 1, -1, -1):
        for r in range(13):
            comp[r] += body[1 + i, r]
        _inertia_times(comp, S[i], ics[i])
        for j in range(i + 1):
            acc = 0.0
            for r in range(6):
                acc += S[j, r] * ics[i, r]
            H[6 + j, 6 + i] = acc
            H[6 + i, 6 + j] = acc
        for c in range(6):
            acc = 0.0
            for r in range(6):
                acc += Sb[c, r] * ics[i, r]
            H[c, 6 + i] = acc
            H[6 + i, c] = acc
    for r in range(13):
        comp[r] += body[0, r]
    for c in range(6):
        _inertia_times(comp, Sb[c], tmp)
        for c2 in range(c + 1):
            acc = 0.0
            for r in range(6):
                acc += Sb[c2, r] * tmp[r]
            H[c2, c] = acc
            H[c, c2] = acc


@njit(cache=True, nogil=True)
def _floating_bias(v: np.ndarray, b: np.ndarray, work: tuple) -> None:
    """b = Pinocchio's nonLinearEffects (6 + n,) at `_floating_kinematics`' q and velocity v
    (the bus's LOCAL twist, then the joint rates); work's V_bus (6,) the bus's world twist."""
    S, body, Sb = work[2], work[4], work[10]
    F, V, A, iv, Vbus = work[17], work[18], work[19], work[20], work[21]
    n = S.shape[0]
    for r in range(6):
        acc = 0.0
        for c in range(6):
            acc += Sb[c, r] * v[c]
        Vbus[r] = acc
        V[r] = acc
        A[r] = 0.0
    for i in range(n + 1):
        if i > 0:
            for r in range(6):
                V[r] += S[i - 1, r] * v[5 + i]
        vl0, vl1, vl2, w0, w1, w2 = V[0], V[1], V[2], V[3], V[4], V[5]
        if i > 0:
            sl0, sl1, sl2 = S[i - 1, 0], S[i - 1, 1], S[i - 1, 2]
            sa0, sa1, sa2 = S[i - 1, 3], S[i - 1, 4], S[i - 1, 5]
            vi = v[5 + i]
            A[0] += vi * ((w1 * sl2 - w2 * sl1) + (vl1 * sa2 - vl2 * sa1))
            A[1] += vi * ((w2 * sl0 - w0 * sl2) + (vl2 * sa0 - vl0 * sa2))
            A[2] += vi * ((w0 * sl1 - w1 * sl0) + (vl0 * sa1 - vl1 * sa0))
            A[3] += vi * (w1 * sa2 - w2 * sa1)
            A[4] += vi * (w2 * sa0 - w0 * sa2)
            A[5] += vi * (w0 * sa1 - w1 * sa0)
        _body_wrench(body[i], V, A, F[i], iv)
    for r in range(6):
        iv[r] = 0.0  # the wrench of the bodies outboard
    for i in range(n, -1, -1):
        for r in range(6):
            iv[r] += F[i, r]
        if i > 0:
            acc = 0.0
            for r in range(6):
                acc += S[i - 1, r] * iv[r]
            b[5 + i] = acc
    for c in range(6):
        acc = 0.0
        for r in range(6):
            acc += Sb[c, r] * iv[r]
        b[c] = acc


def floating_dynamics(fchain: tuple, q: np.ndarray, v: np.ndarray) -> tuple:
    """(H, b, J, tool position, tool rotation, centre of mass times the total mass,
    bus rotation, bus position) of the floating chain at (q, v) (`_floating_kinematics`,
    `_floating_bias`): copies, for tests against Pinocchio."""
    work = _floating_work(q.shape[0] - 7)
    _floating_kinematics(fchain, q, True, work)
    b = np.empty(v.shape[0])
    _floating_bias(v, b, work)
    return (work[8].copy(), b, work[7].copy(), work[5].copy(), work[6].copy(), work[9].copy(),
            work[0].copy(), work[1].copy())  # fmt: skip


@njit(cache=True, nogil=True)
def _free_flyer_integrate(q: np.ndarray, dx: np.ndarray, out: np.ndarray, work: tuple) -> None:
    """out = Pinocchio's integrate(q, dx) on the free flyer and the joints: the bus placement
    M exp6(dx[:6]) (dx[:6] its LOCAL twist displacement), its quaternion from the rotation
    (Eigen's), signed like q's and renormalised to first order; the joints q + dx[6:]. work:
    three (3, 3) and one (4,) arrays."""
    R0, E, R1, quat = work
    _quaternion_rotation(q, R0)
    vx, vy, vz, wx, wy, wz = dx[0], dx[1], dx[2], dx[3], dx[4], dx[5]
    t2 = wx * wx + wy * wy + wz * wz
    if t2 < 1e-6:  # series to the rounding level
        a_v = 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0)
        a_wxv = 0.5 - t2 / 24.0 * (1.0 - t2 / 30.0)
        a_w = 1.0 / 6.0 - t2 / 120.0 * (1.0 - t2 / 42.0)
    else:
        t = math.sqrt(t2)
        a_v = math.sin(t) / t
        a_wxv = 2.0 * math.sin(0.5 * t) ** 2 / t2
        a_w = (1.0 - a_v) / t2
    wv = wx * vx + wy * vy + wz * vz
    tx = a_v * vx + a_w * wv * wx + a_wxv * (wy * vz - wz * vy)
    ty = a_v * vy + a_w * wv * wy + a_wxv * (wz * vx - wx * vz)
    tz = a_v * vz + a_w * wv * wz + a_wxv * (wx * vy - wy * vx)
    for r in range(3):
        for c in range(3):
            E[r, c] = 1.0 if r == c else 0.0
    _rotation(wx, wy, wz, E, R1)  # exp3(w)
    for r in range(3):
        out[r] = q[r] + R0[r, 0] * tx + R0[r, 1] * ty + R0[r, 2] * tz
        for c in range(3):
            E[r, c] = R0[r, 0] * R1[0, c] + R0[r, 1] * R1[1, c] + R0[r, 2] * R1[2, c]
    # the quaternion of E (Eigen's Quaternion(const Matrix3&))
    tr = E[0, 0] + E[1, 1] + E[2, 2]
    # quat: (x, y, z, w)
    if tr > 0.0:
        t = math.sqrt(tr + 1.0)
        quat[3] = 0.5 * t
        t = 0.5 / t
        quat[0] = (E[2, 1] - E[1, 2]) * t
        quat[1] = (E[0, 2] - E[2, 0]) * t
        quat[2] = (E[1, 0] - E[0, 1]) * t
    else:
        i = 0
        if E[1, 1] > E[0, 0]:
            i = 1
        if E[2, 2] > E[i, i]:
            i = 2
        j, k = (i + 1) % 3, (i + 2) % 3
        t = math.sqrt(E[i, i] - E[j, j] - E[k, k] + 1.0)
        quat[i] = 0.5 * t
        t = 0.5 / t
        quat[3] = (E[k, j] - E[j, k]) * t
        quat[j] = (E[j, i] + E[i, j]) * t
        quat[k] = (E[k, i] + E[i, k]) * t
    dot = quat[0] * q[3] + quat[1] * q[4] + quat[2] * q[5] + quat[3] * q[6]
    sign = -1.0 if dot < 0.0 else 1.0
    n2 = quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3]
    alpha = (3.0 - n2) / 2.0
    for r in range(4):
        out[3 + r] = sign * quat[r] * alpha
    for r in range(7, q.shape[0]):
        out[r] = q[r] + dx[r - 1]


@njit(cache=True, nogil=True)
def _log3(R: np.ndarray) -> tuple[float, float, float]:
    """The rotation vector of R [rad] (Pinocchio's log3), world of R's own axes."""
    ax, ay, az = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    s = 0.5 * math.sqrt(ax * ax + ay * ay + az * az)
    theta = math.atan2(s, c)
    if theta < 1e-4:  # theta / (2 sin theta), series
        f = 0.5 * (1.0 + theta * theta / 6.0)
        return f * ax, f * ay, f * az
    if theta < math.pi - 1e-3:
        f = 0.5 * theta / s
        return f * ax, f * ay, f * az
    # near pi: the axis from the symmetric part, n_i^2 = (R_ii - c) / (1 - c)
    d = (R[0, 0], R[1, 1], R[2, 2])
    anti = (ax, ay, az)
    k = 0
    if d[1] > d[k]:
        k = 1
    if d[2] > d[k]:
        k = 2
    nk = math.sqrt(max((d[k] - c) / (1.0 - c), 0.0))
    if anti[k] < 0.0:
        nk = -nk
    axis = [0.0, 0.0, 0.0]
    axis[k] = nk
    for j in range(3):
        if j != k:
            axis[j] = (R[k, j] + R[j, k]) / (2.0 * (1.0 - c) * nk)
    return theta * axis[0], theta * axis[1], theta * axis[2]


@njit(cache=True, nogil=True)
def _solve_spd6(
    A: np.ndarray, rhs: np.ndarray, out: np.ndarray, L: np.ndarray, y: np.ndarray
) -> None:
    """out = A^-1 rhs for the SPD top-left 6 x 6 block of A (Cholesky); L (6, 6), y (6,) work."""
    for i in range(6):
        for j in range(i + 1):
            acc = A[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                L[i, i] = math.sqrt(acc)
            else:
                L[i, j] = acc / L[j, j]
    for i in range(6):
        acc = rhs[i]
        for k in range(i):
            acc -= L[i, k] * y[k]
        y[i] = acc / L[i, i]
    for i in range(5, -1, -1):
        acc = y[i]
        for k in range(i + 1, 6):
            acc -= L[k, i] * out[k]
        out[i] = acc / L[i, i]


@njit(cache=True, nogil=True)
def floating_period(
    fchain: tuple,
    state: tuple,
    servo: tuple,
    rule: tuple,
    contact: tuple,
    sensor: tuple,
    log: tuple,
    span: tuple,
    base: tuple,
    base_log: tuple,
) -> tuple[int, float]:
    """Consecutive measurement steps of the free-floating plant on rigid joints, all compiled:
    `plant.bases.FloatingBase`'s step (its `frozen_terms`, `to_world`, `retract`, `finish`)
    with the dynamics of `_floating_kinematics` and `_floating_bias` (section comment above).

    Args:
        fchain: `model.floating_chain_of(model, tool_id)`.
        state: (q (7 + n), v (6 + n), k_contact (1,)), Pinocchio's coordinates of bus and
            joints, updated in place, and the previous step's contact rate [N/m].
        servo, rule, contact, sensor, span: as `frozen_period`'s (the servo on the joints; the
            bus unactuated).
        log: the arm's columns as `frozen_period`'s; base_wrench the arm's wrench on the bus,
            the rate of the bus's own momentum (`FloatingBase.finish`).
        base: (h (6), com (3), bus momentum (6), correction (6), H (6 + n, 6 + n), mass,
            internal, wheels): the system's momentum about the world origin, its centre of
            mass [m], the bus's own momentum, the last projection's correction (updated in
            place; H written at the end state), the system's mass [kg], the plate on the bus
            (True) or in the world, and the reaction wheels: (R0 (3, 3), gains (kp, kd,
            torque limit, capacity) (4,) or (0,) for none, torque (3), momentum (3), stored
            (3), start (3), saturated (1,)), updated in place as `FloatingBase._wheels` does.
        base_log: the sections' columns: base position (N, 3), rotation (N, 3, 3), twist
            (N, 6), momentum correction (N, 6), wheel torque (N, 3) (or (0, 3)), momentum,
            saturated (N,).

    Returns:
        (steps taken, the kinetic energy at the end of the last step's integration [J]), as
        `frozen_period`'s.
    """
    q, v, k_contact = state
    K, D, tau_ff, q_ref, v_ref, t_cmd = servo
    dt, factor, max_substeps, mass, energy_limit, floor = rule
    h, com, bus_momentum, correction, H_out, m_total, internal, wheels = base
    R_att0, gains, w_torque, w_momentum, w_stored, w_start, w_saturated = wheels
    limits, total, clipped = sensor
    lq, lv, lp, lR, lw, lb, lsub, ltouch, limp, lpeak, lkind = log
    l_pos, l_rot, l_twist, l_corr, l_wt, l_wm, l_ws = base_log
    t0, k0, steps = span
    n = q.shape[0] - 7
    nb = 6 + n
    with_wheels = gains.shape[0] > 0
    # the servo on the joints, zero over the bus's six coordinates
    K6, D6 = np.zeros((nb, nb)), np.zeros((nb, nb))
    tau_c, Kv = np.zeros(nb), np.zeros(nb)
    for r in range(n):
        acc_c, acc_v = tau_ff[r], 0.0
        for c in range(n):
            K6[6 + r, 6 + c] = K[r, c]
            D6[6 + r, 6 + c] = D[r, c]
            acc_c += K[r, c] * q_ref[c] + D[r, c] * v_ref[c]
            acc_v += K[r, c] * v_ref[c]
        tau_c[6 + r], Kv[6 + r] = acc_c, acc_v
    work = _floating_work(n)
    Rb, pb, p_t, R_t, J, H, mc = work[0], work[1], work[5], work[6], work[7], work[8], work[9]
    Vbus, body = work[21], work[4]
    b = np.empty(nb)
    Jc, pc, Rc = np.zeros((6, nb)), np.empty(3), np.empty((3, 3))
    x0, x1, u1, dx = np.zeros(nb), np.empty(nb), np.empty(nb), np.empty(nb)
    wrench, impulse, w_world, i_world = np.empty(6), np.empty(6), np.empty(6), np.empty(6)
    q_new, rhs, twist, hb, bm = (np.empty(q.shape[0]), np.empty(6), np.empty(6), np.empty(6),
                                 np.empty(6))  # fmt: skip
    R_rel, tau, L6, y6 = np.empty((3, 3)), np.empty(3), np.empty((6, 6)), np.empty(6)
    integrate_work = (np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty(4))
    no_springs = np.zeros((0, 0))
    step_work = _step_work(nb)
    _floating_kinematics(fchain, q, True, work)
    _floating_bias(v, b, work)
    energy = 0.0
    for j in range(steps):
        k = k0 + j
        t = t0 + k * dt
        if with_wheels:  # the wheels' load on the bus, held over the step (`_wheels`)
            for r in range(3):
                for c in range(3):
                    R_rel[r, c] = (R_att0[0, r] * Rb[0, c] + R_att0[1, r] * Rb[1, c]
                                   + R_att0[2, r] * Rb[2, c])  # fmt: skip
            ex, ey, ez = _log3(R_rel)
            err = (ex, ey, ez)
            held = False
            lim, cap = gains[2], gains[3]
            for r in range(3):
                x = -gains[0] * err[r] - gains[1] * v[3 + r]
                x = min(max(x, -lim), lim)
                after = w_momentum[r] - x * dt
                if abs(after) > cap:
                    held = True
                    x = (w_momentum[r] - min(max(after, -cap), cap)) / dt
                tau[r] = x
            wx, wy, wz = v[3], v[4], v[5]
            sx, sy, sz = w_momentum[0], w_momentum[1], w_momentum[2]
            b[3] -= tau[0] - (wy * sz - wz * sy)
            b[4] -= tau[1] - (wz * sx - wx * sz)
            b[5] -= tau[2] - (wx * sy - wy * sx)
            for r in range(3):
                w_stored[r] = w_momentum[r]
                w_torque[r] = tau[r]
                w_start[r] = Rb[r, 0] * sx + Rb[r, 1] * sy + Rb[r, 2] * sz
            for r in range(3):
                w_momentum[r] = w_stored[r] - tau[r] * dt
            w_saturated[0] = 1.0 if held else 0.0
        if internal:  # the tool relative to the bus, in its frame (`bases._relative_to`)
            for r in range(3):
                pc[r] = (Rb[0, r] * (p_t[0] - pb[0]) + Rb[1, r] * (p_t[1] - pb[1])
                         + Rb[2, r] * (p_t[2] - pb[2]))  # fmt: skip
                for c in range(3):
                    Rc[r, c] = Rb[0, r] * R_t[0, c] + Rb[1, r] * R_t[1, c] + Rb[2, r] * R_t[2, c]
                for c in range(6, nb):
                    Jc[r, c] = Rb[0, r] * J[0, c] + Rb[1, r] * J[1, c] + Rb[2, r] * J[2, c]
                    Jc[3 + r, c] = Rb[0, r] * J[3, c] + Rb[1, r] * J[4, c] + Rb[2, r] * J[5, c]
        else:
            Jc[:, :] = J
            pc[:] = p_t
            Rc[:, :] = R_t
        for r in range(n):
            x0[6 + r] = q[7 + r]
        n_sub, touched, k_c, energy, f_peak, kind = _frozen_step(
            (x0, v), (H, b, Jc, pc, Rc, no_springs), (K6, D6, tau_c, Kv, t - t_cmd),
            (dt, k_contact[0], factor, max_substeps, mass, floor), contact,
            (x1, u1, wrench, impulse),
            step_work,
        )  # fmt: skip
        k_contact[0] = k_c
        if not energy < energy_limit:  # NaN too
            v[:] = u1
            return j + 1, energy
        if internal:  # out of the bus frame at the step's start (`FloatingBase.to_world`)
            for r in range(3):
                w_world[r] = Rb[r, 0] * wrench[0] + Rb[r, 1] * wrench[1] + Rb[r, 2] * wrench[2]
                w_world[3 + r] = (Rb[r, 0] * wrench[3] + Rb[r, 1] * wrench[4]
                                  + Rb[r, 2] * wrench[5])  # fmt: skip
            fx, fy, fz = w_world[0], w_world[1], w_world[2]
            px, py, pz = p_t[0], p_t[1], p_t[2]
            i_world[0], i_world[1], i_world[2] = dt * fx, dt * fy, dt * fz
            i_world[3] = dt * (w_world[3] + (py * fz - pz * fy))
            i_world[4] = dt * (w_world[4] + (pz * fx - px * fz))
            i_world[5] = dt * (w_world[5] + (px * fy - py * fx))
        else:
            w_world[:] = wrench
            i_world[:] = impulse
            for r in range(6):  # the contact's impulse leaves the system
                h[r] += impulse[r]
        # the retraction, then `FloatingBase.finish`
        for r in range(nb):
            dx[r] = x1[r] - x0[r]
        _free_flyer_integrate(q, dx, q_new, integrate_work)
        _floating_kinematics(fchain, q_new, False, work)
        for r in range(3):
            target = com[r] + dt * h[r] / m_total
            q_new[r] += target - mc[r] / m_total
            com[r] = target
        _floating_kinematics(fchain, q_new, True, work)
        if with_wheels:  # bus + arm take what the wheels give up, world axes at each end
            for r in range(3):
                h[3 + r] += w_start[r] - (Rb[r, 0] * w_momentum[0] + Rb[r, 1] * w_momentum[1]
                                          + Rb[r, 2] * w_momentum[2])  # fmt: skip
        # the carried momentum Ad^-T (H[:6] v), and the projection v_b = H_b^-1 (h_b - H_bm v_m)
        for r in range(6):
            acc = 0.0
            for c in range(nb):
                acc += H[r, c] * u1[c]
            hb[r] = acc
        fx = Rb[0, 0] * hb[0] + Rb[0, 1] * hb[1] + Rb[0, 2] * hb[2]
        fy = Rb[1, 0] * hb[0] + Rb[1, 1] * hb[1] + Rb[1, 2] * hb[2]
        fz = Rb[2, 0] * hb[0] + Rb[2, 1] * hb[1] + Rb[2, 2] * hb[2]
        correction[0], correction[1], correction[2] = fx - h[0], fy - h[1], fz - h[2]
        for r in range(3):
            nr = Rb[r, 0] * hb[3] + Rb[r, 1] * hb[4] + Rb[r, 2] * hb[5]
            cr = (pb[1] * fz - pb[2] * fy, pb[2] * fx - pb[0] * fz, pb[0] * fy - pb[1] * fx)[r]
            correction[3 + r] = nr + cr - h[3 + r]
        fx, fy, fz = h[0], h[1], h[2]
        nx = h[3] - (pb[1] * fz - pb[2] * fy)
        ny = h[4] - (pb[2] * fx - pb[0] * fz)
        nz = h[5] - (pb[0] * fy - pb[1] * fx)
        for r in range(3):
            acc_f = Rb[0, r] * fx + Rb[1, r] * fy + Rb[2, r] * fz
            acc_n = Rb[0, r] * nx + Rb[1, r] * ny + Rb[2, r] * nz
            rhs[r], rhs[3 + r] = acc_f, acc_n
        for r in range(6):
            acc = rhs[r]
            for c in range(6, nb):
                acc -= H[r, c] * u1[c]
            rhs[r] = acc
        _solve_spd6(H, rhs, twist, L6, y6)
        for r in range(6):
            u1[r] = twist[r]
        q[:] = q_new
        v[:] = u1
        _floating_bias(v, b, work)
        _inertia_times(body[0], Vbus, bm)  # the bus's own momentum, world, about the origin
        for r in range(6):
            lb[k, r] = (bm[r] - bus_momentum[r]) / dt
            bus_momentum[r] = bm[r]
        lq[k, :] = q[7:]
        lv[k, :] = v[6:]
        lp[k, :] = p_t
        lR[k, :, :] = R_t
        lw[k, :] = w_world
        lsub[k] = n_sub
        ltouch[k] = touched
        limp[k, :] = i_world
        lpeak[k] = f_peak
        lkind[k] = kind
        l_pos[k, :] = pb
        l_rot[k, :, :] = Rb
        l_twist[k, :] = v[:6]
        l_corr[k, :] = correction
        if with_wheels:
            l_wt[k, :] = w_torque
            l_wm[k, :] = w_momentum
            l_ws[k] = w_saturated[0]
        if touched:
            sense(R_t, w_world, limits, total, clipped)
    H_out[:, :] = H
    return steps, energy
