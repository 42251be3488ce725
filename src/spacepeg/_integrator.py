"""The plant's contact sub-steps inside one 1 ms measurement step, compiled with numba.

`spacepeg.simulate` integrates the arm with semi-implicit Euler, the joint servo's stiffness K
and damping D taken implicitly (its module docstring):

    (M + h D + h^2 K) v+ = M v + h (tau_c + K_v t - K q - b + J^T w_c(x, x_dot)),   q+ = q + h v+

A Hertz contact needs sub-steps of a few microseconds, but over one 1 ms step the arm moves
by micrometres: its inertia M, bias b and tool Jacobian J change by parts in 10^5. The
"frozen" integrator therefore evaluates Pinocchio once per measurement step and takes the
sub-steps here with M, b and J held and the tool pose linearised about the step's start,

    p = p0 + J_v (q - q0),   R = exp([J_w (q - q0)]x) R0,   twist = J v,

which leaves only the contact (`_contact_kernel.contact_load`) and 7x7 products per sub-step.
The neglected terms are second order in the step's joint motion (|dq| ~ 1e-5 rad: tool error
~ 1e-10 m against micrometre penetrations). `tests/test_simulate.py` compares it with the
"full" integrator, which calls Pinocchio at every sub-step.

Units: SI throughout (rad, rad/s, N m, m, N, s).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._contact_kernel import contact_load

__all__ = ["frozen_step", "sense", "substeps"]


@njit(cache=True)
def substeps(k_contact, mass, dt, factor, max_substeps):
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


@njit(cache=True)
def _rotation(rx, ry, rz, R0, out):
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


@njit(cache=True)
def _matvec(A, x, out):
    """out = A @ x for small dense A, without BLAS call overhead."""
    for r in range(A.shape[0]):
        acc = 0.0
        for c in range(A.shape[1]):
            acc += A[r, c] * x[c]
        out[r] = acc


@njit(cache=True)
def _implicit_maps(M, D, K, h, L, G, H):
    """G = A^-1 M and H = h A^-1 for the SPD A = M + h D + h^2 K (Cholesky, A = L L^T).

    L, G, H: (n, n) work and output arrays.
    """
    n = M.shape[0]
    for i in range(n):
        for j in range(i + 1):
            acc = M[i, j] + h * D[i, j] + (h * h) * K[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = math.sqrt(acc) if i == j else acc / L[j, j]
    y, x = np.empty(n), np.empty(n)
    for c in range(n):  # column c of A^-1 M (right-hand side M e_c), then of A^-1 (e_c)
        for rhs in range(2):
            for i in range(n):  # L y = b
                acc = M[i, c] if rhs == 0 else (1.0 if i == c else 0.0)
                for k in range(i):
                    acc -= L[i, k] * y[k]
                y[i] = acc / L[i, i]
            for i in range(n - 1, -1, -1):  # L^T x = y
                acc = y[i]
                for k in range(i + 1, n):
                    acc -= L[k, i] * x[k]
                x[i] = acc / L[i, i]
            for i in range(n):
                if rhs == 0:
                    G[i, c] = x[i]
                else:
                    H[i, c] = h * x[i]


@njit(cache=True)
def frozen_step(
    q0, v0, M, b, J, p0, R0, K, D, tau_c, Kv, elapsed, dt, n_sub, factor, max_substeps,
    mass, consts, rim, edge, q_out, v_out, wrench_out,
):  # fmt: skip
    """One measurement step of `dt` [s] from (q0, v0) with M, b, J frozen at its start.

    Args:
        q0, v0: joint state at the step's start [rad, rad/s], (n,).
        M: joint-space inertia (n, n) [kg m^2]; b: bias forces (n,) [N m].
        J: tool Jacobian, LOCAL_WORLD_ALIGNED, (6, n); p0, R0: tool placement at q0.
        K, D: the servo's joint stiffness and damping (n, n); tau_c, Kv: its held terms
            tau_ff + K q_ref + D v_ref and K v_ref (n,); elapsed: time since the command [s].
        n_sub: sub-steps to start with; a step meeting a stiffer contact than its sub-steps
            resolve (omega_c h > factor) is taken again from its start with enough of them,
            up to `max_substeps`. mass: the peg mass of omega_c [kg].
        consts, rim, edge: `_contact_kernel.pack(environment)`.
        q_out, v_out: (n,) the state at the end; wrench_out: (6,) the mean contact wrench
            over the sub-steps (world axes, about the tool origin, on the peg) [N, N m].

    Returns:
        (sub-steps taken, touched: any sub-step in contact, the last sub-step's contact rate
        k = max(k_normal, c_friction^2 / mass) [N/m] for the next step's sub-step count,
        the kinetic energy 1/2 v^T M v at the end [J], NaN if the state is not finite).
    """
    n = q0.size
    w = np.zeros(6)
    L, G, H = np.empty((n, n)), np.empty((n, n)), np.empty((n, n))
    q, v, tau, Gv, Ht = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    R = np.zeros((3, 3))
    p, lin, ang, rot = np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
    while True:
        h = dt / n_sub
        _implicit_maps(M, D, K, h, L, G, H)
        q[:] = q0
        v[:] = v0
        for i in range(6):
            wrench_out[i] = 0.0
        k_max, k_last, touched = 0.0, 0.0, False
        for s in range(n_sub):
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
            k_max, k_last = max(k_max, k_c), k_c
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
            _matvec(G, v, Gv)
            _matvec(H, tau, Ht)
            for i in range(n):
                v[i] = Gv[i] + Ht[i]
                q[i] += h * v[i]
        needed = substeps(k_max, mass, dt, factor, max_substeps)
        if needed <= n_sub or n_sub >= max_substeps:
            break
        n_sub = needed
    for i in range(6):
        wrench_out[i] /= n_sub
    q_out[:] = q
    v_out[:] = v
    _matvec(M, v, Gv)
    energy = 0.0
    for i in range(n):
        energy += 0.5 * v[i] * Gv[i]
        if not (math.isfinite(q[i]) and math.isfinite(v[i])):
            energy = math.nan
    return n_sub, touched, k_last, energy


@njit(cache=True)
def sense(R, wrench, limits, total):
    """total += the wrench (world axes) in tool axes R^T w, each channel clipped to +-limits."""
    for part in (0, 3):
        for j in range(3):
            x = R[0, j] * wrench[part] + R[1, j] * wrench[part + 1] + R[2, j] * wrench[part + 2]
            lim = limits[part + j]
            total[part + j] += min(max(x, -lim), lim)
