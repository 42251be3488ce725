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
from collections.abc import Callable
from typing import NamedTuple, Protocol, cast, runtime_checkable

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from . import paper
from ._kernels import frozen_period, frozen_step, pack, substeps
from ._validate import as_vector, positive_scalar
from .contact import Environment, contact_load
from .errors import ConfigurationError, SimulationDiverged
from .floating import FloatingArm, SpacecraftBase
from .model import Arm
from .sensor import ForceSensor
from .servo import JointCommand

__all__ = [
    "DYNAMICS",
    "INTEGRATORS",
    "MIN_SUBSTEPS",
    "FixedBasePlant",
    "FreeFloatingPlant",
    "Plant",
    "PlantState",
    "StepRecord",
    "chain_of",
    "perturbed_arm",
    "record_steps",
]

INTEGRATORS = ("frozen", "full")
MIN_SUBSTEPS = 4
"""The default floor of sub-steps per 1 ms step, in free flight too. The contact sets the
sub-steps in contact, but the arm's servo dynamics need them as well: against a floor of 64,
the paper scenario's transition peaks (experiments 1, 2, 3) were 5.0, 4.8 and 0.9 % off with
one sub-step in free flight, and 1.9, 0.2 and 2.8 % off with four, for about 1.5 crba calls
more per 1 ms step (docs/performance.md; tests/test_convergence.py)."""
DYNAMICS = ("compiled", "pinocchio")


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
        tool: tool placement in the world (a fixed-base plant's own object, current until its
            next step: copy it to keep it).
        contact_wrench: environment on peg, world axes, about the tool origin, the mean over
            the step's sub-steps [N; N m], (6,).
        base_wrench: the arm's wrench on its base (`Arm.base_wrench` convention: world axes,
            about the world origin) [N; N m], (6,).
        substeps: integration sub-steps taken in the step.
        in_contact: any sub-step of the step touched the plate.
        base: the base (bus) placement in the world; the identity for a fixed base.
        base_twist: the base's twist in its own frame [m/s; rad/s], (6,); zeros when fixed.
        contact_impulse: the contact's impulse on the peg over the step, world axes, about
            the world origin [N s; N m s], (6,).
        contact_peak: the largest contact force |f| of any sub-step of the step [N]: the
            instant value that the step's mean `contact_wrench` (the sensor's 1 ms mean)
            hides.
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
    contact_impulse: np.ndarray
    contact_peak: float = 0.0


@runtime_checkable
class Plant(Protocol):
    """What the loop of `spacepeg.simulate` steps: the physics under the joint servo.

    Attributes:
        n: number of arm joints. environment: the simulated peg and plate (true hole).
        q0: the initial joint angles [rad], (n,), that ``reset()`` starts from.
        floating: the base moves (the loop then logs its motion).
    """

    n: int
    environment: Environment
    q0: np.ndarray
    floating: bool

    def reset(self, q0: ArrayLike | None = None, v0: ArrayLike | None = None) -> PlantState:
        """Start at joint angles q0 [rad] (default: `self.q0`) with joint rates v0 [rad/s]
        (default: at rest), (n,) each; the state there."""

    def step(self, command: JointCommand, t: float, dt: float) -> PlantState:
        """Advance from t to t + dt [s] under `command` (held: a new command object starts
        its zero-order hold at the t of the first step it is given)."""

    def advance(
        self,
        command: JointCommand,
        k0: int,
        dt: float,
        steps: int,
        record: StepRecord,
        sensor: ForceSensor,
    ) -> PlantState:
        """`steps` measurement steps k0, k0 + 1, ... (step k from k dt to (k + 1) dt [s])
        under `command`, each written to row k of `record` and sampled by `sensor` (what
        `record_steps` does with `step`); the state after the last."""


class StepRecord(NamedTuple):
    """The loop's log of the plant, one row per measurement step (`Plant.advance` writes it).

    Attributes:
        q, v: joint angles [rad] and velocities [rad/s], (N, n).
        tool_position: tool origin in the world [m], (N, 3); tool_rotation: (N, 3, 3).
        contact_wrench: environment on peg, world axes, about the tool origin [N; N m], (N, 6).
        base_wrench: the arm's wrench on its base [N; N m], (N, 6).
        substeps: integration sub-steps, (N,) int; in_contact: (N,) bool.
        contact_impulse: world axes, about the world origin [N s; N m s], (N, 6).
        contact_peak: the largest contact force |f| of any sub-step of each step [N], (N,).
        base_position, base_rotation, base_twist: a floating base's origin [m] (N, 3),
            orientation (N, 3, 3) and twist in its own frame (N, 6); None for a fixed base.
    """

    q: np.ndarray
    v: np.ndarray
    tool_position: np.ndarray
    tool_rotation: np.ndarray
    contact_wrench: np.ndarray
    base_wrench: np.ndarray
    substeps: np.ndarray
    in_contact: np.ndarray
    contact_impulse: np.ndarray
    contact_peak: np.ndarray
    base_position: np.ndarray | None = None
    base_rotation: np.ndarray | None = None
    base_twist: np.ndarray | None = None

    @classmethod
    def zeros(cls, steps: int, n: int, floating: bool = False) -> StepRecord:
        """A record of `steps` rows for an arm of n joints (with the base's rows if floating)."""
        z = np.zeros
        base = (z((steps, 3)), z((steps, 3, 3)), z((steps, 6))) if floating else (None,) * 3
        return cls(z((steps, n)), z((steps, n)), z((steps, 3)), z((steps, 3, 3)), z((steps, 6)),
                   z((steps, 6)), z(steps, dtype=int), z(steps, dtype=bool), z((steps, 6)),
                   z(steps), *base)  # fmt: skip

    def compiled(self) -> tuple:
        """The arm's columns in the order `_kernels.frozen_period` writes them, taken by
        name (a new field anywhere in the record cannot shift them)."""
        return (self.q, self.v, self.tool_position, self.tool_rotation, self.contact_wrench,
                self.base_wrench, self.substeps, self.in_contact, self.contact_impulse,
                self.contact_peak)  # fmt: skip


def record_steps(
    plant: Plant,
    command: JointCommand,
    k0: int,
    dt: float,
    steps: int,
    record: StepRecord,
    sensor: ForceSensor,
) -> PlantState:
    """`Plant.advance` by `plant.step`: one Python call per measurement step (the reference
    path, and the one of plants without a compiled period)."""
    state = None
    for k in range(k0, k0 + steps):
        state = plant.step(command, k * dt, dt)
        tool = state.tool
        record.q[k], record.v[k] = state.q, state.v
        record.tool_position[k], record.tool_rotation[k] = tool.translation, tool.rotation
        record.contact_wrench[k], record.base_wrench[k] = state.contact_wrench, state.base_wrench
        record.substeps[k], record.in_contact[k] = state.substeps, state.in_contact
        record.contact_impulse[k] = state.contact_impulse
        record.contact_peak[k] = state.contact_peak
        if record.base_position is not None:
            assert record.base_rotation is not None and record.base_twist is not None
            record.base_position[k] = state.base.translation
            record.base_rotation[k] = state.base.rotation
            record.base_twist[k] = state.base_twist
        sensor.sample(tool.rotation, state.contact_wrench if state.in_contact else None)
    if state is None:
        raise ConfigurationError(f"steps = {steps}; expected at least 1")
    return state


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
        self.com = data.com[0]  # a view of the data's centre of mass, updated by `rate`

    def __getstate__(self) -> dict:  # a copy's view must look at the copy's data
        return {"model": self.model, "data": self.data}

    def __setstate__(self, state: dict) -> None:
        self.model, self.data = state["model"], state["data"]
        self.rate = pin.computeCentroidalMomentumTimeVariation
        self.com = self.data.com[0]

    def __call__(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray, wrench: np.ndarray, tool: list[float]
    ) -> np.ndarray:
        lx, ly, lz, ax, ay, az = self.rate(self.model, self.data, q, v, a).vector.tolist()
        cx, cy, cz = self.com.tolist()
        fx, fy, fz, tx, ty, tz = wrench.tolist()
        px, py, pz = tool
        return np.array([
            fx - lx, fy - ly, fz - lz,
            tx + (py * fz - pz * fy) - ax - (cy * lz - cz * ly),
            ty + (pz * fx - px * fz) - ay - (cz * lx - cx * lz),
            tz + (px * fy - py * fx) - az - (cx * ly - cy * lx),
        ])  # fmt: skip


_solve: Callable[[np.ndarray, np.ndarray], np.ndarray]
try:  # np.linalg.solve's own kernel, without its per-call checks: same LAPACK call, same bits
    from numpy.linalg import _umath_linalg

    _solve = _umath_linalg.solve1
except (ImportError, AttributeError):  # pragma: no cover - other numpy layouts
    _solve = np.linalg.solve


class _Held(NamedTuple):
    """The servo terms of a `JointCommand` that stay constant while it is held.

    tau = tau_c + K_v (t - t_cmd) - K q - D v with tau_c = tau_ff + K q_ref + D v_ref and
    K_v = K v_ref: `JointCommand.torque` (the reference definition) regrouped so that the
    integrators can take K and D implicitly. For a floating base every term is padded with
    zeros over the six base coordinates (the base is not actuated).
    """

    K: np.ndarray
    D: np.ndarray
    tau_c: np.ndarray
    Kv: np.ndarray
    t_cmd: float

    def servo(self, t: float) -> tuple:
        """(K, D, tau_c, Kv, elapsed) of a step that starts at t [s] (`frozen_step`'s servo)."""
        return (self.K, self.D, self.tau_c, self.Kv, t - self.t_cmd)


def _hold(command: JointCommand, t: float, pad: int = 0) -> _Held:
    K, D = command.stiffness, command.damping
    tau_c, Kv = command.tau_ff + K @ command.q_ref + D @ command.v_ref, K @ command.v_ref
    if pad:
        n = K.shape[0] + pad
        K2, D2 = np.zeros((n, n)), np.zeros((n, n))
        K2[pad:, pad:], D2[pad:, pad:] = K, D
        K, D = K2, D2
        tau_c, Kv = np.concatenate([np.zeros(pad), tau_c]), np.concatenate([np.zeros(pad), Kv])
    return _Held(K, D, tau_c, Kv, t)


def _check_settings(
    environment: object,
    integrator: object,
    substep_factor: float,
    max_substeps: float,
    energy_limit: float,
) -> tuple[float, int, float]:
    if not isinstance(environment, Environment):
        raise ConfigurationError(f"environment = {environment!r}; expected an Environment")
    if integrator not in INTEGRATORS:
        raise ConfigurationError(f"integrator = {integrator!r}; expected one of {INTEGRATORS}")
    if int(max_substeps) != max_substeps or max_substeps < 1:
        raise ConfigurationError(f"max_substeps = {max_substeps!r}; expected an integer >= 1")
    return (
        positive_scalar(substep_factor, "substep_factor"),
        int(max_substeps),
        positive_scalar(energy_limit, "energy_limit"),
    )


def _check_floor(min_substeps: object, max_substeps: int) -> int:
    if not isinstance(min_substeps, int | np.integer) or not 1 <= min_substeps <= max_substeps:
        raise ConfigurationError(
            f"min_substeps = {min_substeps!r}; expected an integer in [1, max_substeps ="
            f" {max_substeps}]"
        )
    return int(min_substeps)


def _diverged(energy: float, limit: float, t: float, q: np.ndarray, v: np.ndarray) -> None:
    if not energy < limit:  # NaN too
        raise SimulationDiverged(
            f"kinetic energy {energy:.3g} J (limit {limit} J) or non-finite state",
            time=t,
            state={"q": q.copy(), "v": v.copy()},
        )


# the strict lower-triangle indices (rows, columns) of `np.tril_indices`
_Lower = tuple[np.ndarray, np.ndarray]


def _symmetric_crba(
    model: pin.Model, data: pin.Data, q: np.ndarray, lower: _Lower | None
) -> np.ndarray:
    """M(q) with both triangles filled (older Pinocchio fills only the upper one)."""
    M = pin.crba(model, data, q)
    if lower is not None:
        M[lower] = M.T[lower]
    return M


def _lower_if_needed(model: pin.Model, data: pin.Data) -> _Lower | None:
    """The strict lower-triangle indices if this Pinocchio's crba leaves them empty, else None
    (probed at a generic configuration)."""
    probe = pin.integrate(model, pin.neutral(model), np.linspace(0.3, 0.9, model.nv))
    M = pin.crba(model, data, probe)
    return None if np.array_equal(M, M.T) else np.tril_indices(model.nv, -1)


def chain_of(arm: Arm) -> tuple | None:
    """`arm` packed for `_kernels.chain_dynamics`, or None if it is not a serial chain of
    one-degree-of-freedom revolute joints (joint i on joint i - 1) carrying the tool on its
    last joint: the model's joint placements, axes, inertias, tool placement and gravity,
    read from Pinocchio (the section comment of `_kernels.chain_dynamics` gives the layout).
    """
    model = arm.model
    n = model.njoints - 1
    if model.nq != n or model.nv != n or model.frames[arm.tool_id].parentJoint != n:
        return None
    data = model.createData()
    q0 = pin.neutral(model)
    Rp, pp, axis = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    mass, lever, inertia = np.empty(n), np.empty((n, 3)), np.empty((n, 3, 3))
    for i in range(1, n + 1):
        joint = model.joints[i]
        if model.parents[i] != i - 1 or joint.nq != 1 or joint.nv != 1:
            return None
        jacobian = pin.computeJointJacobian(model, data, q0, i).reshape(6, -1)  # (6,) if nv = 1
        column = jacobian[:, joint.idx_v]
        if np.abs(column[:3]).max() > 1e-12 or abs(np.linalg.norm(column[3:]) - 1.0) > 1e-12:
            return None  # not a revolute joint about an axis through the joint's origin
        placement, body = model.jointPlacements[i], model.inertias[i]
        Rp[i - 1], pp[i - 1], axis[i - 1] = placement.rotation, placement.translation, column[3:]
        mass[i - 1], lever[i - 1], inertia[i - 1] = body.mass, body.lever, body.inertia
    tool = model.frames[arm.tool_id].placement
    return (Rp, pp, axis, mass, lever, inertia,
            (np.ascontiguousarray(tool.rotation), tool.translation.copy()),
            model.gravity.linear.copy())  # fmt: skip


class FixedBasePlant:
    """The paper's plant: the true arm bolted to a fixed base, its peg against the plate.

    Args:
        arm: the TRUE arm (the controller holds its own, perturbed, model).
        environment: peg, plate and hole; its hole centre is the TRUE hole position.
        q0: initial joint angles [rad], (n,), inside the joint limits.
        integrator: "frozen" (default) holds M, b and the tool Jacobian over each 1 ms step
            and takes its contact sub-steps compiled (`spacepeg._kernels.frozen_step`); "full"
            re-evaluates Pinocchio at every sub-step: the reference the tests compare with.
        dynamics: where the "frozen" integrator takes the arm's M, b, tool Jacobian and pose
            and base wrench: "compiled" (`_kernels.chain_dynamics`; a control period runs as
            one compiled call, `advance`) or "pinocchio" (one Pinocchio evaluation per step:
            the reference). None: "compiled" for the "frozen" integrator on a serial chain of
            revolute joints, else "pinocchio".
        substep_factor: omega_c h bound for contact sub-steps [-].
        max_substeps: upper bound of sub-steps per step.
        energy_limit: kinetic energy that counts as a blow-up [J].
        min_substeps: lower bound of sub-steps per step, in free flight too (`MIN_SUBSTEPS`;
            more: a fine reference for convergence tests).
    """

    floating = False

    def __init__(
        self,
        arm: Arm,
        environment: Environment,
        q0: ArrayLike,
        *,
        integrator: str = "frozen",
        dynamics: str | None = None,
        substep_factor: float = 0.075,
        max_substeps: int = 256,
        energy_limit: float = 50.0,
        min_substeps: int = MIN_SUBSTEPS,
    ) -> None:
        self.substep_factor, self.max_substeps, self.energy_limit = _check_settings(
            environment, integrator, substep_factor, max_substeps, energy_limit
        )
        self.min_substeps = _check_floor(min_substeps, self.max_substeps)
        self.arm, self.environment, self.n = arm, environment, arm.n
        self.q0 = arm.check_q(q0, "q0", limits=True).copy()
        self.integrator = integrator
        # the compiled period's packed chain, read only where it may be used
        chain = chain_of(arm) if integrator == "frozen" and dynamics != "pinocchio" else None
        if dynamics is None:
            dynamics = "pinocchio" if chain is None else "compiled"
        if dynamics not in DYNAMICS:
            raise ConfigurationError(f"dynamics = {dynamics!r}; expected one of {DYNAMICS}")
        if dynamics == "compiled" and chain is None:
            raise ConfigurationError(
                'dynamics = "compiled" needs the "frozen" integrator and a serial chain of '
                f"revolute joints carrying the tool (integrator = {integrator!r})"
            )
        self.dynamics, self._chain = dynamics, chain
        self.peg_mass = environment.peg.mass
        self._model, self._tool_id = arm.model, arm.tool_id
        self._data = arm.model.createData()
        self._lower = _lower_if_needed(arm.model, self._data)
        self._base = _BaseWrench(arm, self._data)
        self._packed = pack(environment) if integrator == "frozen" else None
        self._wrench, self._impulse = np.zeros(6), np.zeros(6)
        self.reset()

    def reset(self, q0: ArrayLike | None = None, v0: ArrayLike | None = None) -> PlantState:
        """Start at q0 [rad] (default: the constructor's) with joint rates v0 [rad/s]
        (default: at rest), (n,) each; returns the state there."""
        q = self.q0 if q0 is None else self.arm.check_q(q0, "q0", limits=True)
        self._q = q.copy()
        self._v = np.zeros(self.n) if v0 is None else as_vector(v0, "v0", self.n).copy()
        self._k_contact = 0.0
        self._k_array = np.zeros(1)  # the compiled path's k_contact
        self._command: JointCommand | None = None
        self._held: _Held | None = None
        self._t_cmd = 0.0
        model, data = self.arm.model, self._data
        pin.framesForwardKinematics(model, data, self._q)
        self._tool = data.oMf[self.arm.tool_id]
        zero = np.zeros(6)
        return PlantState(self._q.copy(), self._v.copy(), self._tool.copy(), zero, zero.copy(),
                          0, False, pin.SE3.Identity(), np.zeros(6), np.zeros(6))  # fmt: skip

    def step(self, command: JointCommand, t: float, dt: float) -> PlantState:
        """One measurement step from t to t + dt [s] under the held `command`.

        The state's `tool` is the plant's own placement object, current until the next step
        (copy it to keep it).

        Raises:
            SimulationDiverged: NaN, inf or kinetic energy above `energy_limit`.
        """
        if command is not self._command:  # a new command: its hold starts at t
            self._command, self._t_cmd = command, t
            self._held = _hold(command, t) if self._chain is None else None
        if self._chain is not None:
            record = StepRecord.zeros(1, self.n)
            scratch = ForceSensor()
            return self._period(command, self._t_cmd, (t, 0, 1), record, scratch, dt)
        held = self._held
        assert held is not None  # set with the command on this path
        model, data, tool_id = self._model, self._data, self._tool_id
        q_start, v_start = self._q, self._v  # never modified in place
        wrench, impulse = self._wrench, self._impulse
        if self._packed is not None:
            tool = self._tool  # data.oMf[tool_id], current for q_start
            J = pin.computeFrameJacobian(model, data, q_start, tool_id, pin.LOCAL_WORLD_ALIGNED)
            M = pin.crba(model, data, q_start)
            if self._lower is not None:
                M[self._lower] = M.T[self._lower]
            b = pin.nonLinearEffects(model, data, q_start, v_start)
            q, v = np.empty(self.n), np.empty(self.n)
            # sub-steps from the stiffest contact met; a step that meets a stiffer contact than
            # its sub-steps resolve is taken again from its start with enough of them
            n_sub, touched, k_contact, energy, peak = frozen_step(
                (q_start, v_start),
                (M, b, J, tool.translation, tool.rotation),
                (held.K, held.D, held.tau_c, held.Kv, t - held.t_cmd),
                _step_rule(self, dt),
                self._packed,
                (q, v, wrench, impulse),
            )
        else:
            q, v, wrench, impulse, n_sub, touched, k_contact, energy, peak = _full_step(
                self, q_start, v_start, held.servo(t), _step_rule(self, dt)
            )
        if not energy < self.energy_limit:  # NaN too
            _diverged(energy, self.energy_limit, t, q, v)
        self._q, self._v, self._k_contact = q, v, k_contact
        pin.forwardKinematics(model, data, q)
        tool = self._tool = pin.updateFramePlacement(model, data, tool_id)
        accel = v - v_start
        accel /= dt
        base = self._base(q, v, accel, wrench, tool.translation.tolist())
        return PlantState(q, v, tool, wrench.copy(), base, n_sub, touched, _IDENTITY, _ZERO6,
                          impulse.copy(), peak)  # fmt: skip

    def advance(
        self,
        command: JointCommand,
        k0: int,
        dt: float,
        steps: int,
        record: StepRecord,
        sensor: ForceSensor,
    ) -> PlantState:
        """Steps k0 ... k0 + steps - 1 (step k from k dt to (k + 1) dt [s]) under `command`
        into rows k of `record`, sampled by `sensor` (`Plant.advance`); with compiled
        dynamics, one call of `_kernels.frozen_period`.

        Raises:
            SimulationDiverged: NaN, inf or kinetic energy above `energy_limit`.
        """
        if self._chain is None:
            return record_steps(self, command, k0, dt, steps, record, sensor)
        if command is not self._command:  # a new command: its hold starts at step k0
            self._command, self._t_cmd = command, k0 * dt
        return self._period(command, self._t_cmd, (0.0, k0, steps), record, sensor, dt)

    def _period(
        self,
        command: JointCommand,
        t_cmd: float,
        span: tuple,
        record: StepRecord,
        sensor: ForceSensor,
        dt: float,
    ) -> PlantState:
        """Run `_kernels.frozen_period` over span = (t0, k0, steps) of dt [s] each under
        `command`, held since t_cmd [s]; the state at the end."""
        t0, k0, _ = span
        chain, packed = self._chain, self._packed
        assert chain is not None and packed is not None  # the compiled path's own state
        q, v = self._q.copy(), self._v.copy()
        self._k_array[0] = self._k_contact
        taken, energy = frozen_period(
            chain,
            (q, v, self._k_array),
            (
                command.stiffness,
                command.damping,
                command.tau_ff,
                command.q_ref,
                command.v_ref,
                t_cmd,
            ),
            (
                dt,
                self.substep_factor,
                self.max_substeps,
                self.peg_mass,
                self.energy_limit,
                self.min_substeps,
            ),
            packed,
            sensor.buffers(),
            record.compiled(),
            span,
        )
        self._q, self._v, self._k_contact = q, v, float(self._k_array[0])
        last = k0 + taken - 1
        if not energy < self.energy_limit:  # NaN too
            _diverged(energy, self.energy_limit, t0 + last * dt, q, v)
        sensor.counted(taken)
        tool = self._tool = pin.SE3(record.tool_rotation[last], record.tool_position[last])
        # q, v: fresh arrays the plant never changes in place (the next period copies them);
        # the wrenches: rows of the record, each written once
        return PlantState(q, v, tool, record.contact_wrench[last], record.base_wrench[last],
                          int(record.substeps[last]), bool(record.in_contact[last]), _IDENTITY,
                          _ZERO6, record.contact_impulse[last],
                          float(record.contact_peak[last]))  # fmt: skip


def _step_rule(plant: FixedBasePlant | FreeFloatingPlant, dt: float) -> tuple:
    """The sub-step rule of one step of `plant` (`_kernels.frozen_step`'s ``rule``): (dt [s],
    the previous step's contact rate [N/m], substep_factor, max_substeps, the peg's mass [kg],
    min_substeps); the compiled and the reference integrator take the same."""
    return (dt, plant._k_contact, plant.substep_factor, plant.max_substeps, plant.peg_mass,
            plant.min_substeps)  # fmt: skip


def _full_step(
    plant: FixedBasePlant | FreeFloatingPlant,
    q0: np.ndarray,
    v0: np.ndarray,
    servo: tuple,
    rule: tuple,
    floating: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int, bool, float, float, float]:
    """`_kernels.frozen_step` with Pinocchio and the numpy contact model at every sub-step.

    The reference integrator (``integrator="full"``): same scheme, same sub-step rule,
    nothing held over the step (`rule`: `_step_rule`, the compiled step's). For a floating
    base q0 is the full configuration (nq,), v0
    and the servo terms have nv = 6 + n entries and q advances on the manifold. Returns (q,
    v, mean contact wrench, contact impulse about the world origin, sub-steps, touched, the
    end state's contact rate k [N/m], kinetic energy [J], NaN if not finite, the largest
    sub-step contact force |f| [N]). Like the compiled step, a step whose sub-steps or end
    state meet a stiffer contact than its sub-steps resolve is taken again.
    """
    model, data, env, tool_id = plant._model, plant._data, plant.environment, plant._tool_id
    world = pin.LOCAL_WORLD_ALIGNED
    K, D, tau_c, Kv, elapsed = servo
    dt, k_previous, factor, max_sub, peg_mass, floor = rule
    n_sub = max(floor, substeps(k_previous, peg_mass, dt, factor, max_sub))
    while True:
        q, v = q0, v0
        h = dt / n_sub
        hD, h2K = h * D, (h * h) * K
        w_sum, impulse = np.zeros(6), np.zeros(6)
        k_max, touched, peak = 0.0, False, 0.0
        for i in range(n_sub + 1):
            pin.forwardKinematics(model, data, q, v)
            tool = pin.updateFramePlacement(model, data, tool_id)
            vel = pin.getFrameVelocity(model, data, tool_id, world)
            w, k_contact, c_friction = contact_load(
                env, tool.rotation, tool.translation, vel.linear, vel.angular
            )
            # the regularised friction is a stiff viscous element, rate c/m: resolve it like a
            # spring of the same rate, k = c^2 / m
            k_contact = max(k_contact, c_friction * c_friction / peg_mass)
            k_max = max(k_max, k_contact)
            if i == n_sub:  # the end state: a contact begun inside the step (compiled twin)
                break
            M = _symmetric_crba(model, data, q, plant._lower)
            b = pin.nonLinearEffects(model, data, q, v)
            stiff = K[:, 6:] @ q[7:] if floating else K @ q
            tau = tau_c + Kv * (elapsed + i * h) - stiff - b
            if w is not None:  # in contact
                peak = max(peak, math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]))
                w_sum += w
                impulse += h * np.concatenate([w[:3], w[3:] + np.cross(tool.translation, w[:3])])
                touched = True
                J = pin.computeFrameJacobian(model, data, q, tool_id, world)
                tau = tau + J.T @ w
            A = M + hD
            A += h2K
            v = _solve(A, M @ v + h * tau)
            q = pin.integrate(model, q, h * v) if floating else q + h * v
        needed = max(floor, substeps(k_max, peg_mass, dt, factor, max_sub))
        if needed <= n_sub or n_sub >= max_sub:
            break
        n_sub = needed
    M = _symmetric_crba(model, data, q, plant._lower)
    energy = 0.5 * v @ (M @ v)
    if not (np.isfinite(q).all() and np.isfinite(v).all()):
        energy = math.nan
    return q, v, w_sum / n_sub, impulse, n_sub, touched, k_contact, energy, peak


class _Stepwise:
    """A plant whose `advance` is `record_steps`: one `step` call per measurement step."""

    def advance(
        self,
        command: JointCommand,
        k0: int,
        dt: float,
        steps: int,
        record: StepRecord,
        sensor: ForceSensor,
    ) -> PlantState:
        """`Plant.advance` by `step` (`record_steps`)."""
        return record_steps(cast(Plant, self), command, k0, dt, steps, record, sensor)


class FreeFloatingPlant(_Stepwise):
    """The arm on a free-floating spacecraft bus (`floating.SpacecraftBase`), its peg against
    the plate: the same contact, servo, sub-step rule and integrators as `FixedBasePlant`.

    The bus is neither actuated nor controlled and there is no gravity: only the contact
    changes the momentum of bus + arm + peg. The plant keeps that momentum h_O (world axes,
    about the world origin) as a state, adds each step's contact impulse to it exactly, and
    after each step sets the bus twist so that the system carries exactly h_O:
    v_b = H_b^-1 (h_b - H_bm qdot), h_b the momentum in the base frame (the first six rows of
    H v), and shifts the bus so that the system's centre of mass has moved by dt p / m, p the
    step's end linear momentum (as the semi-implicit scheme moves q). The integrator's own
    momentum error and centre-of-mass drift (second order in the step) are thereby removed.
    `base_wrench` is the arm's wrench on the bus, the rate of the bus's own momentum (world
    axes, about the world origin), as `FixedBasePlant`'s.

    Args:
        arm: the TRUE arm, loaded from a URDF (`FloatingArm.from_arm`), or a `FloatingArm`
            (which carries its bus).
        environment: peg, plate and hole in the world frame (the TRUE hole).
        q0: initial joint angles [rad], (n,), inside the joint limits; all at rest.
        spacecraft: the bus (default `SpacecraftBase()`: 500 kg, 1.2 m cube).
        base_pose: the bus frame's initial placement in the world (default: the world frame,
            where the fixed base stands).
        integrator, substep_factor, max_substeps, energy_limit, min_substeps: as
            `FixedBasePlant`'s (the
            "frozen" strategy in the base's tangent space at the step's start).
    """

    floating = True

    def __init__(
        self,
        arm: Arm | FloatingArm,
        environment: Environment,
        q0: ArrayLike,
        *,
        spacecraft: SpacecraftBase | None = None,
        base_pose: pin.SE3 | None = None,
        integrator: str = "frozen",
        substep_factor: float = 0.075,
        max_substeps: int = 256,
        energy_limit: float = 50.0,
        min_substeps: int = MIN_SUBSTEPS,
    ) -> None:
        self.substep_factor, self.max_substeps, self.energy_limit = _check_settings(
            environment, integrator, substep_factor, max_substeps, energy_limit
        )
        self.min_substeps = _check_floor(min_substeps, self.max_substeps)
        if spacecraft is not None and not isinstance(spacecraft, SpacecraftBase):
            raise ConfigurationError(f"spacecraft = {spacecraft!r}; expected a SpacecraftBase")
        if base_pose is not None and not isinstance(base_pose, pin.SE3):
            raise ConfigurationError(f"base_pose = {base_pose!r}; expected a pinocchio.SE3")
        if isinstance(arm, FloatingArm):
            if spacecraft is not None:
                raise ConfigurationError("a FloatingArm carries its bus: expected spacecraft=None")
            self.arm, self.farm = None, arm
        else:
            self.arm, self.farm = arm, FloatingArm.from_arm(arm, spacecraft)
        self.environment, self.n = environment, self.farm.n
        self.q0 = self._check_joints(q0)
        self.spacecraft = self.farm.base
        self.base_pose = pin.SE3.Identity() if base_pose is None else base_pose.copy()
        self.integrator = integrator
        self.peg_mass = environment.peg.mass
        self._model, self._tool_id = self.farm.model, self.farm.tool_id
        self._data = self._model.createData()
        self._lower = _lower_if_needed(self._model, self._data)
        self._bus = self._model.inertias[1]  # the bus and the arm's base_link
        self._packed = pack(environment) if integrator == "frozen" else None
        self._wrench, self._impulse = np.zeros(6), np.zeros(6)
        self.reset()

    def _check_joints(self, q0: ArrayLike) -> np.ndarray:
        """Joint angles [rad] (n,), finite and inside the joint limits."""
        if self.arm is not None:
            return self.arm.check_q(q0, "q0", limits=True).copy()
        q = as_vector(q0, "q0", self.n).copy()
        lower = self.farm.model.lowerPositionLimit[7:]
        upper = self.farm.model.upperPositionLimit[7:]
        if np.any(q < lower - 1e-9) or np.any(q > upper + 1e-9):
            raise ConfigurationError(f"q0 = {np.round(q, 4)} rad violates the joint limits")
        return q

    @property
    def momentum(self) -> np.ndarray:
        """The system's momentum [kg m/s; kg m^2/s], world axes, about the world origin, (6,)."""
        return self._h.copy()

    def configuration(self) -> tuple[np.ndarray, np.ndarray]:
        """The full state (q (7 + n,), v (6 + n,)) in `floating.FloatingArm`'s conventions."""
        return self._q.copy(), self._v.copy()

    def reset(self, q0: ArrayLike | None = None, v0: ArrayLike | None = None) -> PlantState:
        """Start at joint angles q0 [rad] (default: the constructor's), the bus at
        `base_pose`; returns the state there.

        Args:
            q0: joint angles [rad], (n,).
            v0: None (all at rest); joint rates [rad/s] (n,), the bus moving so that the
                system's momentum is zero (an arm that starts moving on a bus at rest in its
                own centre-of-mass frame); or the full velocity (6 + n,): the bus twist in
                its own frame [m/s; rad/s] then the joint rates, whose momentum is kept.
        """
        joints = self.q0 if q0 is None else self._check_joints(q0)
        self._q = self.farm.configuration(self.base_pose, joints)
        model, data = self._model, self._data
        nv = model.nv
        v = np.zeros(nv)
        joint_rates = v0 is not None and np.shape(v0) == (self.n,)
        if joint_rates:
            v[6:] = as_vector(v0, "v0", self.n)
        elif v0 is not None:
            v = as_vector(v0, "v0", nv).copy()
        self._k_contact = 0.0
        self._command: JointCommand | None = None
        self._held: _Held | None = None
        self._com = pin.centerOfMass(model, data, self._q).copy()
        self._mass = float(data.mass[0])
        pin.framesForwardKinematics(model, data, self._q)
        M = self._M = _symmetric_crba(model, data, self._q, self._lower)
        if joint_rates:
            v[:6] = _solve(M[:6, :6], -M[:6, 6:] @ v[6:])  # zero momentum
        self._v = v
        bus = data.oMi[1]
        self._h = bus.act(pin.Force(M[:6] @ v)).vector.copy()  # world axes, about the origin
        self._bus_momentum = bus.act(self._bus * pin.Motion(v[:6])).vector
        return self._state(0, False, np.zeros(6), np.zeros(6), np.zeros(6))

    def _state(
        self,
        n_sub: int,
        touched: bool,
        wrench: np.ndarray,
        base_wrench: np.ndarray,
        impulse: np.ndarray,
        peak: float = 0.0,
    ) -> PlantState:
        data = self._data
        return PlantState(self._q[7:].copy(), self._v[6:].copy(),
                          data.oMf[self._tool_id].copy(), wrench, base_wrench, n_sub, touched,
                          data.oMi[1].copy(), self._v[:6].copy(), impulse, peak)  # fmt: skip

    def step(self, command: JointCommand, t: float, dt: float) -> PlantState:
        """One measurement step from t to t + dt [s] under the held `command`.

        Raises:
            SimulationDiverged: NaN, inf or kinetic energy above `energy_limit`.
        """
        held = self._held
        if command is not self._command or held is None:
            self._command, held = command, _hold(command, t, pad=6)
            self._held = held
        model, data, tool_id = self._model, self._data, self._tool_id
        q_start, v_start = self._q, self._v
        if self._packed is not None:
            # in the tangent space at q_start: base displacement (6) and joint angles (n)
            J = pin.computeFrameJacobian(model, data, q_start, tool_id, pin.LOCAL_WORLD_ALIGNED)
            tool = data.oMf[tool_id]
            b = pin.nonLinearEffects(model, data, q_start, v_start)
            x0 = np.concatenate([np.zeros(6), q_start[7:]])
            x, v = np.empty(model.nv), np.empty(model.nv)
            wrench, impulse = self._wrench, self._impulse
            n_sub, touched, k_contact, energy, peak = frozen_step(
                (x0, v_start),
                (self._M, b, J, tool.translation.copy(), tool.rotation.copy()),
                held.servo(t),
                _step_rule(self, dt),
                self._packed,
                (x, v, wrench, impulse),
            )
            _diverged(energy, self.energy_limit, t, x, v)
            q = pin.integrate(model, q_start, x - x0)
        else:
            q, v, wrench, impulse, n_sub, touched, k_contact, energy, peak = _full_step(
                self, q_start, v_start, held.servo(t), _step_rule(self, dt), floating=True
            )
            _diverged(energy, self.energy_limit, t, q, v)
        self._k_contact = k_contact
        # the momentum changes by the contact impulse and by nothing else
        self._h = self._h + impulse
        # the centre of mass moves with the linear momentum, c' = p / m, stepped as the
        # integrator steps q (semi-implicit: the step's end momentum); the base carries it
        com = self._com + dt * self._h[:3] / self._mass
        q = q.copy()
        q[:3] += com - pin.centerOfMass(model, data, q)
        self._com = com
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacement(model, data, tool_id)
        M = self._M = _symmetric_crba(model, data, q, self._lower)
        bus = data.oMi[1]
        h_b = bus.actInv(pin.Force(self._h)).vector
        v = v.copy()
        v[:6] = _solve(M[:6, :6], h_b - M[:6, 6:] @ v[6:])
        self._q, self._v = q, v
        bus_momentum = bus.act(self._bus * pin.Motion(v[:6])).vector
        base_wrench = (bus_momentum - self._bus_momentum) / dt
        self._bus_momentum = bus_momentum
        return self._state(n_sub, touched, wrench.copy(), base_wrench, impulse.copy(), peak)


_IDENTITY = pin.SE3.Identity()
"""The fixed base's placement (shared by every state: do not modify it)."""
_ZERO6 = np.zeros(6)
_ZERO6.flags.writeable = False
