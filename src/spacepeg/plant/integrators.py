"""The step's integrators and the Pinocchio helpers they share.

Both integrate semi-implicit Euler with the servo's stiffness and damping taken implicitly,
(M + h D + h^2 K) v+ = M v + h (tau_c + K_v t - K q + J^T w_c - b(q, v)), with the sub-step
rule of `plant.substeps`:

* "frozen" (default): Pinocchio (M, b, the tool Jacobian and placement) once per 1 ms step,
  the contact sub-steps compiled with those held and the tool pose linearised about the
  step's start (`_plant_kernels.frozen_step`; the arm moves micrometres in a millisecond);
  on a fixed base and a serial chain, a whole control period compiled
  (`_plant_kernels.frozen_period`, the arm's dynamics by `_plant_kernels.chain_dynamics`);
  on a floating base with rigid joints and the plate on the bus or in the world too
  (`_plant_kernels.floating_period`).
* "full": `full_step`, Pinocchio and the numpy contact model at every sub-step: the
  reference the tests compare the compiled path with.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .._plant_kernels import redo_count, substep_count
from ..contact import _contact_surfaces
from ..model import Arm

if TYPE_CHECKING:
    from .composed import ComposedPlant

__all__ = ["INTEGRATORS", "BaseWrench", "full_step", "lower_if_needed", "symmetric_crba"]

INTEGRATORS = ("frozen", "full")

solve: Callable[[np.ndarray, np.ndarray], np.ndarray]
try:  # np.linalg.solve's own kernel, without its per-call checks: same LAPACK call, same bits
    from numpy.linalg import _umath_linalg

    solve = _umath_linalg.solve1
except (ImportError, AttributeError):  # pragma: no cover - other numpy layouts
    solve = np.linalg.solve

# the strict lower-triangle indices (rows, columns) of `np.tril_indices`
Lower = tuple[np.ndarray, np.ndarray]


def symmetric_crba(
    model: pin.Model, data: pin.Data, q: np.ndarray, lower: Lower | None
) -> np.ndarray:
    """M(q) with both triangles filled (older Pinocchio fills only the upper one)."""
    M = pin.crba(model, data, q)
    if lower is not None:
        M[lower] = M.T[lower]
    return M


def lower_if_needed(model: pin.Model, data: pin.Data) -> Lower | None:
    """The strict lower-triangle indices if this Pinocchio's crba leaves them empty, else None
    (probed at a generic configuration)."""
    probe = pin.integrate(model, pin.neutral(model), np.linspace(0.3, 0.9, model.nv))
    M = pin.crba(model, data, probe)
    return None if np.array_equal(M, M.T) else np.tril_indices(model.nv, -1)


class BaseWrench:
    """`Arm.base_wrench` without input checks, for the simulator's hot loop.

    Newton-Euler on the whole arm: the base's wrench on the arm, the tool wrench and the
    arm's weight W = (m g; c x m g) sum to the rate of the arm's momentum, so the arm's wrench
    ON the base, about the world origin, is f_tool - dh_O/dt + W with dh_O/dt = [dp/dt;
    dk_G/dt + c x dp/dt] from Pinocchio's centroidal momentum rate (about the centre of mass
    c; it leaves gravity out). W is zero with gravity off (the arm in orbit); under 1 g along
    world -Z an arm at rest presses on its base with F_z = -m 9.81 N. `wrench` is world axes
    about the tool origin `tool` [m] (a list); same convention as `Arm.base_wrench`.
    """

    def __init__(self, arm: Arm, data: pin.Data) -> None:
        self.model, self.data = arm.model, data
        self.rate = pin.computeCentroidalMomentumTimeVariation
        self.com = data.com[0]  # a view of the data's centre of mass, updated by `rate`
        self.weight = _weight(arm.model)

    def __getstate__(self) -> dict:  # a copy's view must look at the copy's data
        return {"model": self.model, "data": self.data}

    def __setstate__(self, state: dict) -> None:
        self.model, self.data = state["model"], state["data"]
        self.rate = pin.computeCentroidalMomentumTimeVariation
        self.com = self.data.com[0]
        self.weight = _weight(self.model)

    def __call__(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray, wrench: np.ndarray, tool: list[float]
    ) -> np.ndarray:
        lx, ly, lz, ax, ay, az = self.rate(self.model, self.data, q, v, a).vector.tolist()
        cx, cy, cz = self.com.tolist()
        fx, fy, fz, tx, ty, tz = wrench.tolist()
        px, py, pz = tool
        out = np.array([
            fx - lx, fy - ly, fz - lz,
            tx + (py * fz - pz * fy) - ax - (cy * lz - cz * ly),
            ty + (pz * fx - px * fz) - ay - (cz * lx - cx * lz),
            tz + (px * fy - py * fx) - az - (cx * ly - cy * lx),
        ])  # fmt: skip
        if self.weight is not None:  # the weight m g at the centre of mass
            wx, wy, wz = self.weight
            out += (wx, wy, wz, cy * wz - cz * wy, cz * wx - cx * wz, cx * wy - cy * wx)
        return out


def _weight(model: pin.Model) -> tuple[float, float, float] | None:
    """The arm's weight m g [N], world axes (the moving bodies' mass), or None without gravity."""
    g = model.gravity.linear
    if not g.any():
        return None
    mass = sum(model.inertias[i].mass for i in range(1, model.njoints))
    return (float(mass * g[0]), float(mass * g[1]), float(mass * g[2]))


def full_step(
    plant: ComposedPlant,
    q0: np.ndarray,
    v0: np.ndarray,
    servo: tuple,
    rule: tuple,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int, bool, float, float, float, int]:
    """`_plant_kernels.frozen_step` with Pinocchio and the numpy contact model at every
    sub-step.

    The reference integrator (``integrator="full"``): same scheme, same sub-step rule
    (`rule`: `SubstepPolicy.rule`, the compiled step's), nothing held over the step. q0 is the
    plant's configuration (the base's part of it first, `Base.pad` velocity coordinates), v0
    and the servo terms its velocity coordinates; q advances by the base's `integrate` (on
    the manifold for a floating base). Returns (q, v, mean contact wrench, contact impulse
    about the world origin, sub-steps, touched, the end state's contact rate k [N/m], kinetic
    energy [J], NaN if not finite, the largest sub-step contact force |f| [N], the surfaces
    in contact at that sub-step: `contact.surface_mask`'s bit set, 0 without). Like the
    compiled step, a step whose sub-steps or end state meet a stiffer contact than its
    sub-steps resolve is taken again.
    """
    model, data, tool_id = plant.model, plant.data, plant.tool_id
    env, base = plant.environment, plant.base
    world = pin.LOCAL_WORLD_ALIGNED
    pad, joints = base.pad, model.nq - plant.n  # the servo's columns and q's joint entries
    K, D, tau_c, Kv, elapsed = servo
    loaded, tool_wrench = plant.loaded, plant.tool_wrench
    dt, k_previous, _, _, peg_mass, _ = rule
    n_sub = substep_count(rule, k_previous)
    while True:
        q, v = q0, v0
        h = dt / n_sub
        hD, h2K = h * D, (h * h) * K
        w_sum, impulse = np.zeros(6), np.zeros(6)
        k_max, touched, peak, kind = 0.0, False, 0.0, 0
        for i in range(n_sub + 1):
            pin.forwardKinematics(model, data, q, v)
            tool = pin.updateFramePlacement(model, data, tool_id)
            vel = pin.getFrameVelocity(model, data, tool_id, world)
            w, k_contact, c_friction, surfaces = _contact_surfaces(
                env, tool.rotation, tool.translation, vel.linear, vel.angular
            )
            # the regularised friction is a stiff viscous element, rate c/m: resolve it like a
            # spring of the same rate, k = c^2 / m
            k_contact = max(k_contact, c_friction * c_friction / peg_mass)
            k_max = max(k_max, k_contact)
            if i == n_sub:  # the end state: a contact begun inside the step (compiled twin)
                break
            M = symmetric_crba(model, data, q, plant.lower)
            b = pin.nonLinearEffects(model, data, q, v)
            stiff = K[:, pad:] @ q[joints:] if pad else K @ q
            tau = tau_c + Kv * (elapsed + i * h) - stiff - b
            if w is not None:  # in contact
                f = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
                if f > peak:  # the compiled step's rule: the first sub-step of the largest |f|
                    peak, kind = f, surfaces
                w_sum += w
                impulse += h * np.concatenate([w[:3], w[3:] + np.cross(tool.translation, w[:3])])
                touched = True
                J = pin.computeFrameJacobian(model, data, q, tool_id, world)
                tau = tau + J.T @ w
            if loaded:  # the plant's tool wrench (`ComposedPlant.set_tool_wrench`)
                J = pin.computeFrameJacobian(model, data, q, tool_id, world)
                tau = tau + J.T @ tool_wrench
            A = M + hD
            A += h2K
            v = solve(A, M @ v + h * tau)
            q = base.integrate(model, q, h * v)
        needed = redo_count(rule, k_max, n_sub)
        if needed == 0:
            break
        n_sub = needed
    M = symmetric_crba(model, data, q, plant.lower)
    energy = 0.5 * v @ (M @ v)
    if not (np.isfinite(q).all() and np.isfinite(v).all()):
        energy = math.nan
    return q, v, w_sum / n_sub, impulse, n_sub, touched, k_contact, energy, peak, kind
