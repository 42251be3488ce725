"""The plant of the closed loop: the true arm, its peg and the plate, stepped 1 ms at a time.

A `Plant` is what the multi-rate loop of `spacepeg.simulate` drives: ``reset(q0)`` once, then
``step(command, t, dt)`` every measurement step with the controller's held `JointCommand`; it
returns a `PlantState` (joint state, tool pose, contact wrench, the arm's wrench on its base,
sub-steps). Integration settings (`substep_factor`, `max_substeps`, `energy_limit`) belong to
the plant.

`FixedBasePlant` is the paper's set-up: Pinocchio dynamics of the true arm and peg (gravity
off), the contact wrench of `spacepeg.contact` as an external force on the tool, and the
drive-level joint servo of `spacepeg.servo` evaluated at every integration step.

* Sub-steps: inside a 1 ms step the plant takes as many sub-steps as the stiffest contact met
  in it needs (omega_c h <= `substep_factor`, omega_c = sqrt(k_contact / m_peg), m_peg the
  simulated environment's `PegGeometry.mass`), redoing a step that met a stiffer contact than
  its sub-steps resolved; `tests/test_simulate.py` shows that halving the factor changes the
  peak contact force of a reference run by less than 2 %.
* Integration: semi-implicit Euler with the servo's stiffness and damping taken implicitly,
  (M + h D + h^2 K) v+ = M v + h (tau_ff + K (q_ref - q) + D v_ref + J^T w_c - b(q, v)), which
  is stable for the stiff joint impedances a 100 Hz controller hands to the drives. The
  default "frozen" strategy evaluates Pinocchio (M, b, the tool Jacobian and placement) once
  per 1 ms step and takes the contact sub-steps compiled, with those held and the tool pose
  linearised about the step's start (`spacepeg._kernels`: the arm moves micrometres in a
  millisecond); ``integrator="full"`` re-evaluates Pinocchio and the numpy contact model at
  every sub-step, and `tests/test_simulate.py` shows the two agree.

Divergence (NaN, inf, or kinetic energy above `energy_limit`) raises `SimulationDiverged` with
the time and the state.
"""

from __future__ import annotations

import copy
import math
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from . import paper
from ._kernels import frozen_step, pack, substeps
from ._validate import positive_scalar
from .contact import Environment, contact_load
from .errors import ConfigurationError, SimulationDiverged
from .model import Arm
from .servo import JointCommand

__all__ = [
    "INTEGRATORS",
    "FixedBasePlant",
    "Plant",
    "PlantState",
    "perturbed_arm",
]

INTEGRATORS = ("frozen", "full")


def perturbed_arm(arm: Arm, error: float = paper.MODEL_ERROR, seed: int = 0) -> Arm:
    """A copy of `arm` whose link masses and inertias are off by +-`error` (random signs).

    This is the controller's model (Section 5.2: "an error of 5% is added to the dynamics
    parameters"); kinematics are unchanged. The centre of mass is kept.
    """
    if not 0.0 <= error < 1.0:
        raise ConfigurationError(f"model error {error} must lie in [0, 1)")
    rng = np.random.default_rng(seed)
    model = copy.deepcopy(arm.model)
    signs = rng.choice([-1.0, 1.0], size=model.njoints - 1)
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        k = 1.0 + error * signs[j - 1]
        model.inertias[j] = pin.Inertia(inertia.mass * k, inertia.lever, inertia.inertia * k)
    out = Arm(model, arm.tool_frame, dh=arm.dh, urdf_path=arm.urdf_path, gravity=arm.gravity)
    out.visual_model, out.collision_model = arm.visual_model, arm.collision_model
    return out


class PlantState(NamedTuple):
    """The plant's output after one step (what the 1 kHz measurement sees).

    Attributes:
        q, v: joint angles [rad] and velocities [rad/s], (n,).
        tool: tool placement in the world.
        contact_wrench: environment on peg, world axes, about the tool origin, the mean over
            the step's sub-steps [N; N m], (6,).
        base_wrench: the arm's wrench on its base (`Arm.base_wrench` convention: world axes,
            about the world origin) [N; N m], (6,).
        substeps: integration sub-steps taken in the step.
        in_contact: any sub-step of the step touched the plate.
        base: the base (bus) placement in the world; the identity for a fixed base.
        base_twist: the base's twist in its own frame [m/s; rad/s], (6,); zeros when fixed.
    """

    q: np.ndarray
    v: np.ndarray
    tool: pin.SE3
    contact_wrench: np.ndarray
    base_wrench: np.ndarray
    substeps: int
    in_contact: bool
    base: pin.SE3
    base_twist: np.ndarray


@runtime_checkable
class Plant(Protocol):
    """What the loop of `spacepeg.simulate` steps: the physics under the joint servo.

    Attributes:
        n: number of arm joints. environment: the simulated peg and plate (true hole).
        q0: the initial joint angles [rad], (n,), that ``reset()`` starts from.
    """

    n: int
    environment: Environment
    q0: np.ndarray

    def reset(self, q0: ArrayLike | None = None) -> PlantState:
        """Start at rest at joint angles q0 [rad] (default: `self.q0`); the state there."""

    def step(self, command: JointCommand, t: float, dt: float) -> PlantState:
        """Advance from t to t + dt [s] under `command` (held: a new command object starts
        its zero-order hold at the t of the first step it is given)."""


class _BaseWrench:
    """`Arm.base_wrench` without input checks, for the simulator's hot loop.

    Newton-Euler on the whole arm (gravity off): the base's wrench on the arm plus the tool
    wrench equals the rate of the arm's momentum, so the arm's wrench ON the base, about the
    world origin, is f_tool - dh_O/dt with dh_O/dt = [dp/dt; dk_G/dt + c x dp/dt] from
    Pinocchio's centroidal momentum rate (about the centre of mass c). `wrench` is world
    axes about the tool origin `tool` [m] (a list); same convention as `Arm.base_wrench`.
    """

    def __init__(self, arm: Arm, data: pin.Data) -> None:
        self.model, self.data = arm.model, data
        self.rate = pin.computeCentroidalMomentumTimeVariation

    def __call__(self, q, v, a, wrench, tool) -> np.ndarray:
        lx, ly, lz, ax, ay, az = self.rate(self.model, self.data, q, v, a).vector.tolist()
        cx, cy, cz = self.data.com[0].tolist()
        fx, fy, fz, tx, ty, tz = wrench.tolist()
        px, py, pz = tool
        return np.array([
            fx - lx, fy - ly, fz - lz,
            tx + (py * fz - pz * fy) - ax - (cy * lz - cz * ly),
            ty + (pz * fx - px * fz) - ay - (cz * lx - cx * lz),
            tz + (px * fy - py * fx) - az - (cx * ly - cy * lx),
        ])  # fmt: skip


try:  # np.linalg.solve's own kernel, without its per-call checks: same LAPACK call, same bits
    from numpy.linalg import _umath_linalg

    _solve = _umath_linalg.solve1
except (ImportError, AttributeError):  # pragma: no cover - other numpy layouts
    _solve = np.linalg.solve


class _Held(NamedTuple):
    """The servo terms of a `JointCommand` that stay constant while it is held.

    tau = tau_c + K_v (t - t_cmd) - K q - D v with tau_c = tau_ff + K q_ref + D v_ref and
    K_v = K v_ref: `JointCommand.torque` (the reference definition) regrouped so that the
    integrators can take K and D implicitly.
    """

    K: np.ndarray
    D: np.ndarray
    tau_c: np.ndarray
    Kv: np.ndarray
    t_cmd: float


def _hold(command: JointCommand, t: float) -> _Held:
    K, D = command.stiffness, command.damping
    return _Held(K, D, command.tau_ff + K @ command.q_ref + D @ command.v_ref,
                 K @ command.v_ref, t)  # fmt: skip


class FixedBasePlant:
    """The paper's plant: the true arm bolted to a fixed base, its peg against the plate.

    Args:
        arm: the TRUE arm (the controller holds its own, perturbed, model).
        environment: peg, plate and hole; its hole centre is the TRUE hole position.
        q0: initial joint angles [rad], (n,), inside the joint limits.
        integrator: "frozen" (default) holds M, b and the tool Jacobian over each 1 ms step
            and takes its contact sub-steps compiled (`spacepeg._kernels.frozen_step`); "full"
            re-evaluates Pinocchio at every sub-step: the reference the tests compare with.
        substep_factor: omega_c h bound for contact sub-steps [-].
        max_substeps: upper bound of sub-steps per step.
        energy_limit: kinetic energy that counts as a blow-up [J].
    """

    def __init__(
        self,
        arm: Arm,
        environment: Environment,
        q0: ArrayLike,
        *,
        integrator: str = "frozen",
        substep_factor: float = 0.075,
        max_substeps: int = 256,
        energy_limit: float = 50.0,
    ) -> None:
        if not isinstance(environment, Environment):
            raise ConfigurationError(f"environment = {environment!r}; expected an Environment")
        if integrator not in INTEGRATORS:
            raise ConfigurationError(f"integrator = {integrator!r}; expected one of {INTEGRATORS}")
        if int(max_substeps) != max_substeps or max_substeps < 1:
            raise ConfigurationError(f"max_substeps = {max_substeps!r}; expected an integer >= 1")
        self.arm, self.environment, self.n = arm, environment, arm.n
        self.q0 = arm.check_q(q0, "q0", limits=True).copy()
        self.integrator = integrator
        self.substep_factor = positive_scalar(substep_factor, "substep_factor")
        self.max_substeps = int(max_substeps)
        self.energy_limit = positive_scalar(energy_limit, "energy_limit")
        self.peg_mass = environment.peg.mass
        model = arm.model
        self._data = model.createData()
        # older Pinocchio fills only the upper triangle of M; probe at a generic configuration
        probe = pin.integrate(model, pin.neutral(model), np.linspace(0.3, 0.9, model.nv))
        M = pin.crba(model, self._data, probe)
        self._symmetrise = not np.array_equal(M, M.T)
        self._lower = np.tril_indices(arm.n, -1)
        self._base = _BaseWrench(arm, self._data)
        self._packed = pack(environment) if integrator == "frozen" else None
        self._wrench = np.zeros(6)
        self.reset()

    def reset(self, q0: ArrayLike | None = None) -> PlantState:
        """Start at rest at q0 [rad] (default: the constructor's); returns the state there."""
        q = self.q0 if q0 is None else self.arm.check_q(q0, "q0", limits=True)
        self._q, self._v = q.copy(), np.zeros(self.n)
        self._k_contact = 0.0
        self._command: JointCommand | None = None
        self._held: _Held | None = None
        model, data = self.arm.model, self._data
        pin.framesForwardKinematics(model, data, self._q)
        self._tool = data.oMf[self.arm.tool_id]
        zero = np.zeros(6)
        return PlantState(self._q.copy(), self._v.copy(), self._tool.copy(), zero, zero.copy(),
                          0, False, pin.SE3.Identity(), np.zeros(6))  # fmt: skip

    def step(self, command: JointCommand, t: float, dt: float) -> PlantState:
        """One measurement step from t to t + dt [s] under the held `command`.

        Raises:
            SimulationDiverged: NaN, inf or kinetic energy above `energy_limit`.
        """
        if command is not self._command:
            self._command, self._held = command, _hold(command, t)
        held = self._held
        model, data, tool_id = self.arm.model, self._data, self.arm.tool_id
        factor, max_sub = self.substep_factor, self.max_substeps
        # sub-steps from the stiffest contact met; a step that meets a stiffer contact than its
        # sub-steps resolve is taken again from its start with enough of them
        n_sub = substeps(self._k_contact, self.peg_mass, dt, factor, max_sub)
        q_start, v_start = self._q, self._v  # never modified in place
        if self._packed is not None:
            tool = self._tool  # data.oMf[tool_id], current for q_start
            world = pin.LOCAL_WORLD_ALIGNED
            J = pin.computeFrameJacobian(model, data, q_start, tool_id, world)
            M = pin.crba(model, data, q_start)
            if self._symmetrise:
                M[self._lower] = M.T[self._lower]
            b = pin.nonLinearEffects(model, data, q_start, v_start)
            q, v, wrench = np.empty(self.n), np.empty(self.n), self._wrench
            consts, rim, edge = self._packed
            n_sub, touched, k_contact, energy = frozen_step(
                q_start, v_start, M, b, J, tool.translation, tool.rotation, held.K, held.D,
                held.tau_c, held.Kv, t - held.t_cmd, dt, n_sub, factor, max_sub, self.peg_mass,
                consts, rim, edge, q, v, wrench,
            )  # fmt: skip
        else:
            q, v, wrench, n_sub, touched, k_contact, energy = self._full_step(
                q_start, v_start, held, t - held.t_cmd, dt, n_sub
            )
        if not energy < self.energy_limit:  # NaN too
            raise SimulationDiverged(
                f"kinetic energy {energy:.3g} J (limit {self.energy_limit} J) or non-finite state",
                time=t,
                state={"q": q.copy(), "v": v.copy()},
            )
        self._q, self._v, self._k_contact = q, v, k_contact
        pin.forwardKinematics(model, data, q)
        tool = self._tool = pin.updateFramePlacement(model, data, tool_id)
        p = tool.translation
        accel = (v - v_start) / dt
        base = self._base(q, v, accel, wrench, p.tolist())
        return PlantState(q, v, tool.copy(), wrench.copy(), base, n_sub, touched, _IDENTITY, _ZERO6)

    def _full_step(self, q0, v0, held: _Held, elapsed, dt, n_sub):
        """`_kernels.frozen_step` with Pinocchio and the numpy contact model at every sub-step.

        The reference integrator (``integrator="full"``): same scheme, same sub-step rule,
        nothing held over the step. Returns (q, v, mean contact wrench, sub-steps, touched,
        the last sub-step's contact rate k [N/m], kinetic energy [J], NaN if not finite).
        """
        arm, data, env = self.arm, self._data, self.environment
        model, tool_id, world = arm.model, arm.tool_id, pin.LOCAL_WORLD_ALIGNED
        K, D, tau_c, Kv = held.K, held.D, held.tau_c, held.Kv
        peg_mass, factor, max_sub = self.peg_mass, self.substep_factor, self.max_substeps
        while True:
            q, v = q0, v0
            h = dt / n_sub
            hD, h2K = h * D, (h * h) * K
            w_sum = np.zeros(6)
            k_max, touched = 0.0, False
            for i in range(n_sub):
                pin.forwardKinematics(model, data, q, v)
                tool = pin.updateFramePlacement(model, data, tool_id)
                vel = pin.getFrameVelocity(model, data, tool_id, world)
                w, k_contact, c_friction = contact_load(
                    env, tool.rotation, tool.translation, vel.linear, vel.angular
                )
                # the regularised friction is a stiff viscous element, rate c/m: resolve it like
                # a spring of the same rate, k = c^2 / m
                k_contact = max(k_contact, c_friction * c_friction / peg_mass)
                k_max = max(k_max, k_contact)
                M = pin.crba(model, data, q)
                if self._symmetrise:
                    M[self._lower] = M.T[self._lower]
                b = pin.nonLinearEffects(model, data, q, v)
                tau = tau_c + Kv * (elapsed + i * h) - K @ q - b
                if w is not None:  # in contact
                    w_sum += w
                    touched = True
                    J = pin.computeFrameJacobian(model, data, q, tool_id, world)
                    tau = tau + J.T @ w
                A = M + hD
                A += h2K
                v = _solve(A, M @ v + h * tau)
                q = q + h * v
            needed = substeps(k_max, peg_mass, dt, factor, max_sub)
            if needed <= n_sub or n_sub >= max_sub:
                break
            n_sub = needed
        energy = 0.5 * v @ (M @ v)
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            energy = math.nan
        return q, v, w_sum / n_sub, n_sub, touched, k_contact, energy


_IDENTITY = pin.SE3.Identity()
"""The fixed base's placement (shared by every state: do not modify it)."""
_ZERO6 = np.zeros(6)
_ZERO6.flags.writeable = False
