"""A frozen copy of the compiled contact kernel before it was made cheaper (issue 11).

`spacepeg._plant_kernels.contact_load` must return the same bits as this straightforward version
(`tests/test_kernels.py`): the optimised kernel skips work only where it provably changes
nothing. The code below is the kernel as it was, verbatim but for its name and the contact-events
issue's two changes of the model (marked), which the optimised kernel must make too
(`frozen_contact_load`); it reads the same `pack(env)` inputs (the index constants of
`spacepeg._plant_kernels`) and the refinement's parameters of `spacepeg.contact`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from spacepeg._plant_kernels import (
    BOTTOM,
    CK,
    CX,
    CY,
    HALF,
    HC,
    HOLE_RADIUS,
    INV_RHO,
    K_EDGE,
    L2,
    MU,
    PEG_LENGTH,
    PEG_RADIUS,
    RB,
    RE,
    REACH,
    RHO,
    RIM_RADIUS,
    SIDE,
    SURFACE_Z,
    UB,
    V_EPS,
    V_EPS2,
    ZC,
)
from spacepeg.contact import INV_PHI, REFINE_GAIN, REFINE_STEPS

_S2 = math.sqrt(2.0)
_INV_S2 = 1.0 / _S2  # the chamfer face's normal components, as contact._FACE_NR / _FACE_NZ
_MARGIN = 1e-9
"""Slack of the scalar skip bounds [m], far above their rounding (~1e-16 m)."""


@njit(cache=True, inline="always")
def _add_point(
    acc: np.ndarray,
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
) -> None:
    """Add one point's Hunt-Crossley normal force and regularised Coulomb friction (as
    contact._load) to acc = [force (3); m_xy, m_xz, m_yx, m_yz, m_zx, m_zy; stiffness; sum F_n],
    m_ij = sum arm_i force_j. n: the unit normal; a: the point's arm from the tool origin."""
    ux = vx + (az * wy - ay * wz)  # v + w x arm
    uy = vy + (ax * wz - az * wx)
    uz = vz + (ay * wx - ax * wy)
    vn = ux * nx + uy * ny + uz * nz  # minus the penetration rate
    sx, sy, sz = ux - vn * nx, uy - vn * ny, uz - vn * nz
    fn = max(stiff * depth * math.sqrt(depth) * (1.0 - hc * vn), 0.0)
    drag = mu * fn / math.sqrt(sx * sx + sy * sy + sz * sz + v_eps2)
    gx, gy, gz = fn * nx - drag * sx, fn * ny - drag * sy, fn * nz - drag * sz
    acc[0] += gx
    acc[1] += gy
    acc[2] += gz
    acc[3] += ax * gy
    acc[4] += ax * gz
    acc[5] += ay * gx
    acc[6] += ay * gz
    acc[7] += az * gx
    acc[8] += az * gy
    acc[9] += 1.5 * fn / max(depth, 1e-12)
    acc[10] += fn


@njit(cache=True, inline="always")
def _profile_depth(consts: np.ndarray, r: float, z: float) -> float:
    """Depth rho + r_e - dist of a rim sphere centre (r, z) from the eroded profile, as
    contact._profile_depth (inside: rho + r_e plus the depth below the nearest face)."""
    rb, zc, ub, l2, reach = consts[RB], consts[ZC], consts[UB], consts[L2], consts[REACH]
    u, s = r - rb, z - zc
    h = min(max(u + s, 0.0), l2) * 0.5
    nr, nz = min(u, ub) - h, max(s, 0.0) - h
    if nr > nz:
        return reach + max(s - ub, -u, (s - u) / _S2)
    return reach - math.sqrt(nr * nr + nz * nz)


@njit(cache=True)
def _rim_depth_at(
    consts: np.ndarray, R: np.ndarray, px: float, py: float, pz: float, phi: float
) -> float:
    """Depth of the rim sphere at angle phi [rad] of the tip circle (contact._rim_depth_at)."""
    rc, rho = consts[RIM_RADIUS], consts[RHO]
    a0, a1, a2 = rc * math.cos(phi), rc * math.sin(phi), -rho
    x = a0 * R[0, 0] + a1 * R[0, 1] + a2 * R[0, 2] + (px - consts[CX])
    y = a0 * R[1, 0] + a1 * R[1, 1] + a2 * R[1, 2] + (py - consts[CY])
    z = a0 * R[2, 0] + a1 * R[2, 1] + a2 * R[2, 2] + pz
    return _profile_depth(consts, math.sqrt(x * x + y * y), z)


@njit(cache=True)
def _edge_depth_at(
    consts: np.ndarray,
    px: float,
    py: float,
    pz: float,
    zx: float,
    zy: float,
    zz: float,
    psi: float,
) -> float:
    """Depth of the entry-edge sphere at angle psi [rad] against the peg side, -1 beyond the
    side's axial span (contact._edge_depth_at)."""
    qx = consts[CX] + consts[RB] * math.cos(psi) - px
    qy = consts[CY] + consts[RB] * math.sin(psi) - py
    qz = consts[ZC] - pz
    za = qx * zx + qy * zy + qz * zz
    if not (-consts[PEG_LENGTH] <= za <= -consts[RHO]):
        return -1.0
    return consts[SIDE] - math.sqrt(max(qx * qx + qy * qy + qz * qz - za * za, 1e-24))


@njit(cache=True)
def _golden(
    consts: np.ndarray,
    R: np.ndarray,
    px: float,
    py: float,
    pz: float,
    x0: float,
    f0: float,
    half: float,
    is_rim: bool,
) -> tuple[float, float]:
    """contact._golden over the rim (is_rim) or the edge depth: the best (x, f(x))."""
    zx, zy, zz = R[0, 2], R[1, 2], R[2, 2]
    a, b = x0 - half, x0 + half
    x1, x2 = b - INV_PHI * (b - a), a + INV_PHI * (b - a)
    if is_rim:
        f1, f2 = _rim_depth_at(consts, R, px, py, pz, x1), _rim_depth_at(consts, R, px, py, pz, x2)
    else:
        f1 = _edge_depth_at(consts, px, py, pz, zx, zy, zz, x1)
        f2 = _edge_depth_at(consts, px, py, pz, zx, zy, zz, x2)
    bx, bf = x0, f0
    for _ in range(REFINE_STEPS):
        if f1 > bf:
            bx, bf = x1, f1
        if f2 > bf:
            bx, bf = x2, f2
        if f1 < f2:
            a, x1, f1 = x1, x2, f2
            x2 = a + INV_PHI * (b - a)
            if is_rim:
                f2 = _rim_depth_at(consts, R, px, py, pz, x2)
            else:
                f2 = _edge_depth_at(consts, px, py, pz, zx, zy, zz, x2)
        else:
            b, x2, f2 = x2, x1, f1
            x1 = b - INV_PHI * (b - a)
            if is_rim:
                f1 = _rim_depth_at(consts, R, px, py, pz, x1)
            else:
                f1 = _edge_depth_at(consts, px, py, pz, zx, zy, zz, x1)
    if f1 > bf:
        bx, bf = x1, f1
    if f2 > bf:
        bx, bf = x2, f2
    return bx, bf


@njit(cache=True, inline="always")
def _candidate(f: np.ndarray, j: int, bound: np.ndarray) -> bool:
    """contact._candidates' test of sphere j of the cyclic depths f; bound[k] the bound of the
    depth between spheres k and k + 1."""
    n = f.shape[0]
    fm, f0, fp = f[j - 1 if j > 0 else n - 1], f[j], f[j + 1 if j + 1 < n else 0]
    # the contact-events issue: every local maximum near contact (was: a parabola's gain);
    # issue 35: "near" is where the bracket's bound may touch (was: within 50 um)
    return f0 >= fm and f0 > fp and max(bound[j], bound[j - 1 if j > 0 else n - 1]) > 0.0


@njit(cache=True, inline="always")
def _rim_bounds(consts, f, rr, zz_, lz, a, step):  # contact._rim_slopes, _interval_bounds
    n = f.shape[0]
    rc = consts[RIM_RADIUS]
    out = np.empty(n)
    for k in range(n):
        q = k + 1 if k + 1 < n else 0
        r_lo = min(rr[k], rr[q]) - 0.5 * rc * step
        z_lo = min(zz_[k], zz_[q]) - 0.5 * lz * step
        lr = a / max(r_lo, 1e-300) if r_lo * rc > a else rc
        if r_lo >= consts[RB] + consts[UB] and z_lo >= consts[ZC] + consts[UB]:
            slope = lz
        else:
            slope = math.sqrt(lr * lr + lz * lz)
        out[k] = 0.5 * (f[k] + f[q] + slope * step)
    return out


@njit(cache=True, inline="always")
def _edge_bounds(consts, dd, b, step):  # contact._edge_slopes, _interval_bounds (unfiltered)
    n = dd.shape[0]
    rb, side = consts[RB], consts[SIDE]
    out = np.empty(n)
    for k in range(n):
        q = k + 1 if k + 1 < n else 0
        d_lo = min(dd[k], dd[q]) - 0.5 * rb * step
        slope = b / max(d_lo, 1e-300) if d_lo * rb > b else rb
        out[k] = 0.5 * (side - dd[k] + (side - dd[q]) + slope * step)
    return out


@njit(cache=True, error_model="numpy")
def frozen_contact_load(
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
    acc = np.zeros(11)  # force (3), m_ij = sum arm_i force_j (6), stiffness, sum F_n
    # rim: centres within (radius - rho) of the tip circle's centre; all inside the bore?
    reach_r = math.hypot(px - rho * zx - cx, py - rho * zy - cy) + peg_r - rho
    if reach_r > consts[HOLE_RADIUS] - rho - _MARGIN:
        rb, zc, ub, l2 = consts[RB], consts[ZC], consts[UB], consts[L2]
        half, bottom = consts[HALF], consts[BOTTOM]
        inv_rho, ck = consts[INV_RHO], consts[CK]
        r00, r01, r02 = R[0, 0], R[0, 1], R[0, 2]
        r10, r11, r12 = R[1, 0], R[1, 1], R[1, 2]
        r20, r21, r22 = R[2, 0], R[2, 1], R[2, 2]
        ox, oy, oz = px - cx, py - cy, pz - 0.0  # p - ctr
        stiff_top = ck / math.sqrt(math.sqrt(inv_rho * (0.0 + inv_rho)))
        n_rim = rim.shape[0]
        cen = np.empty((n_rim, 3))  # sphere centres; x, y relative to the hole axis
        f, rr = np.empty(n_rim), np.empty(n_rim)
        for i in range(n_rim):
            a0, a1, a2 = rim[i, 0], rim[i, 1], rim[i, 2]
            x = a0 * r00 + a1 * r01 + a2 * r02 + ox
            y = a0 * r10 + a1 * r11 + a2 * r12 + oy
            z = a0 * r20 + a1 * r21 + a2 * r22 + oz
            cen[i, 0], cen[i, 1], cen[i, 2] = x, y, z
            rr[i] = math.sqrt(x * x + y * y)
            f[i] = _profile_depth(consts, rr[i], z)
        # spheres at a discrete maximum of depth move to their circle's maximum (contact._rim)
        step = 2.0 * math.pi / n_rim
        rc = consts[RIM_RADIUS]
        sin2 = max(0.0, 1.0 - zz * zz)
        lz = rc * math.sqrt(sin2)
        a_r = rc * math.hypot(px - rho * zx - cx, py - rho * zy - cy) + 0.5 * rc * rc * sin2
        bound = _rim_bounds(consts, f, rr, cen[:, 2].copy(), lz, a_r, step)
        for i in range(n_rim):
            if _candidate(f, i, bound):
                phi, best = _golden(consts, R, px, py, pz, i * step, f[i], step, True)
                if best - f[i] >= REFINE_GAIN:
                    a0, a1, a2 = rc * math.cos(phi), rc * math.sin(phi), -rho
                    cen[i, 0] = a0 * r00 + a1 * r01 + a2 * r02 + ox
                    cen[i, 1] = a0 * r10 + a1 * r11 + a2 * r12 + oy
                    cen[i, 2] = a0 * r20 + a1 * r21 + a2 * r22 + oz
        for i in range(n_rim):
            x, y, z = cen[i, 0], cen[i, 1], cen[i, 2]
            r = math.sqrt(x * x + y * y)
            u, s = r - rb, z - zc
            # closest point of the eroded profile (contact._rim)
            t2 = u + s
            h = min(max(t2, 0.0), l2) * 0.5
            nr, nz = min(u, ub) - h, max(s, 0.0) - h
            if nr == 0.0 and nz > 0.0 and u >= ub:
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
                # the contact-events issue: one K for every point (was: the local curvature)
                # K = ck x^-0.25 as ck / sqrt(sqrt(x)): within 2 ulp of pow, a third of its time
                stiff = stiff_top
            # contact point, relative to the tool origin
            ax = ((x + cx) - lever * nx) - px
            ay = ((y + cy) - lever * ny) - py
            az = ((z + 0.0) - lever * nz) - pz
            _add_point(acc, stiff, depth, nx, ny, nz, ax, ay, az, vx, vy, vz, wx, wy, wz, hc, mu,
                       v_eps2)  # fmt: skip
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
            pts = np.empty((n_edge, 3))
            f, dd = np.empty(n_edge), np.empty(n_edge)
            for j in range(n_edge):
                ex, ey, ez = edge[j, 0], edge[j, 1], edge[j, 2]
                pts[j, 0], pts[j, 1], pts[j, 2] = ex, ey, ez
                qx, qy, qz = ex - px, ey - py, ez - pz
                za = qx * zx + qy * zy + qz * zz
                d = math.sqrt(max(qx * qx + qy * qy + qz * qz - za * za, 1e-24))
                dd[j] = d
                f[j] = side - d if za <= -rho and za >= -peg_len else -1.0
            # spheres at a discrete maximum of depth move to the circle's maximum (contact._edge)
            step = 2.0 * math.pi / n_edge
            b_e = consts[RB] * (e0 + 0.5 * consts[RB] * max(0.0, 1.0 - zz * zz))
            bound = _edge_bounds(consts, dd, b_e, step)
            for j in range(n_edge):
                if _candidate(f, j, bound):
                    psi, best = _golden(consts, R, px, py, pz, j * step, f[j], step, False)
                    if best - f[j] >= REFINE_GAIN:
                        pts[j, 0] = cx + consts[RB] * math.cos(psi)
                        pts[j, 1] = cy + consts[RB] * math.sin(psi)
                        pts[j, 2] = zc
            for j in range(n_edge):
                ex, ey, ez = pts[j, 0], pts[j, 1], pts[j, 2]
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
                _add_point(acc, k_edge, depth, nx, ny, nz, ax, ay, az, vx, vy, vz, wx, wy, wz, hc,
                           mu, v_eps2)  # fmt: skip
                count += 1
    if count == 0:
        return 0, 0.0, 0.0
    wrench_out[0], wrench_out[1], wrench_out[2] = acc[0], acc[1], acc[2]
    # torque = sum arm x force: (m_yz - m_zy, m_zx - m_xz, m_xy - m_yx)
    wrench_out[3], wrench_out[4], wrench_out[5] = acc[6] - acc[8], acc[7] - acc[4], acc[3] - acc[5]
    return count, acc[9], mu * acc[10] / consts[V_EPS]
