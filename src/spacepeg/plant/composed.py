"""One plant assembled from its parts: a base, a joint model and a target.

`ComposedPlant` owns what every plant shares: the Pinocchio model and data, the sub-step
policy (`substeps.SubstepPolicy`), the integrator ("frozen" or "full", `integrators`), the held
command and the contact state carried from one step to the next. The parts decide the rest:
the base the coordinates and the work around each step (`bases`), the joint model the servo's
terms (`joints`), the target the contact geometry (`targets`). `FixedBasePlant` and
`FreeFloatingPlant` (`plant.presets`) are its two presets.

On a fixed base with rigid joints and a world target, a serial chain of revolute joints runs a
whole control period as one compiled call (`_plant_kernels.frozen_period`: the arm's dynamics
by `_plant_kernels.chain_dynamics`): `dynamics="compiled"`. So does a floating base with rigid
joints and the plate on the bus or in the world (`_plant_kernels.floating_period`: the bus a
free-flyer root of the chain, the momentum projection compiled too); a free target body, a
base without the projection and elastic joints on a floating base step through Pinocchio.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import cast

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._plant_kernels import floating_period, frozen_period, frozen_step
from .._validate import as_vector
from ..contact import Environment
from ..errors import ConfigurationError
from ..floating import FloatingArm
from ..model import Arm, chain_of, floating_chain_of
from ..sensor import ForceSensor
from ..servo import JointCommand
from .bases import FixedBase, FloatingBase, _cross
from .integrators import INTEGRATORS, full_step, lower_if_needed
from .joints import FlexibleJoints, Held, JointColumns, RigidJoints, joint_model
from .state import NO_SECTIONS, PlantState, StepRecord, record_steps
from .substeps import SubstepPolicy
from .targets import WorldTarget

__all__ = ["DYNAMICS", "ComposedPlant"]

DYNAMICS = ("compiled", "pinocchio")

_ZERO6 = np.zeros(6)
_ZERO6.flags.writeable = False
_NONE, _NO_LOG = np.zeros(0), np.zeros((0, 0))
_RIGID = (_NONE, _NONE, _NONE, _NONE, _NONE, _NO_LOG, _NO_LOG)
"""`frozen_period`'s joints for rigid joints: all empty."""


class ComposedPlant:
    """The true arm on a base, its joints and its peg against a target, stepped 1 ms at a time.

    Args:
        arm: the TRUE arm (the controller holds its own, perturbed, model); a `FloatingArm`
            with a `FloatingBase` without a spacecraft.
        target: where the plate is (`WorldTarget(environment)`), or the `Environment` itself
            (the plate fixed in the world).
        q0: initial joint angles [rad], (n,), inside the joint limits.
        base: `FixedBase()` (default) or `FloatingBase(...)`; copied, so one value can set up
            many plants.
        joints: the joint model (default `RigidJoints()`); copied.
        integrator: "frozen" (default) or "full" (`plant.integrators`).
        dynamics: where the "frozen" integrator takes the arm's M, b, tool Jacobian and pose
            and base wrench (on a floating base also the momentum projection): "compiled" (a
            control period as one compiled call) or "pinocchio" (one Pinocchio evaluation per
            step: the reference). None: "compiled" where it applies (a fixed base; a
            floating one with rigid joints, the projection on and the plate on the bus or in
            the world), else "pinocchio".
        policy: the sub-step policy and energy limit (default `SubstepPolicy()`).
        gravity: None (default): the arm's own (none for an arm built without one: the
            paper's, in orbit); else True (1 g along world -Z, `model.STANDARD_GRAVITY`),
            False (none) or a (3,) vector [m/s^2], world axes: the plant then steps a copy of
            the arm under it (`Arm.with_gravity`), on the compiled and the Pinocchio path
            alike, and its base wrench carries the arm's and peg's weight. A fixed base only
            (a free-floating system falls as a whole).

    Attributes:
        n, environment, q0, floating, integrator, dynamics, policy, base, joints, target: as
        given; peg_mass: the environment's peg [kg], which sets the contact's sub-steps.
    """

    def __init__(
        self,
        arm: Arm | FloatingArm,
        target: WorldTarget | Environment,
        q0: ArrayLike,
        *,
        base: FixedBase | FloatingBase | None = None,
        joints: str | RigidJoints | None = None,
        integrator: str = "frozen",
        dynamics: str | None = None,
        policy: SubstepPolicy | None = None,
        gravity: bool | ArrayLike | None = None,
    ) -> None:
        target = WorldTarget(target) if isinstance(target, Environment) else target
        if not isinstance(target, WorldTarget):
            raise ConfigurationError(f"target = {target!r}; expected an Environment or a target")
        if target.internal and not isinstance(base, FloatingBase):
            raise ConfigurationError(
                f'target = "{target.name}" is on the bus: expected a floating base'
            )
        if target.internal and integrator != "frozen":
            raise ConfigurationError(
                f'target = "{target.name}" steps with the "frozen" integrator only'
                f" (integrator = {integrator!r})"
            )
        if integrator not in INTEGRATORS:
            raise ConfigurationError(f"integrator = {integrator!r}; expected one of {INTEGRATORS}")
        self.policy = SubstepPolicy() if policy is None else policy
        self.base = copy.copy(FixedBase() if base is None else base)
        self.joints = copy.copy(joint_model("rigid" if joints is None else joints))
        self.target = target
        self.environment = target.environment
        self.floating = self.base.floating
        self.integrator = integrator
        if gravity is not None:
            if not isinstance(arm, Arm) or self.floating:
                raise ConfigurationError(
                    f"gravity = {gravity!r} on a {self.base.name} base; expected a fixed base"
                    " and an Arm (a free-floating system falls as a whole)"
                )
            arm = arm.with_gravity(gravity)
        self.base.target_part = target  # a free target body adds its own coordinates
        self.model, self.tool_id = self.base.attach(arm)  # type: ignore[arg-type]
        self.n = self.model.nv - self.base.pad - self.base.tail
        self.q0 = self.base.check_joints(q0)
        self.joints.attach(self.n, self.base.pad)
        if self.base.tail and self.joints.extra:
            raise ConfigurationError(
                f'joints = "{self.joints.name}" with a free target body is not built yet;'
                ' expected joints = "rigid"'
            )
        if self.joints.extra and integrator != "frozen":
            raise ConfigurationError(
                f'joints = "{self.joints.name}" steps with the "frozen" integrator only'
                f" (integrator = {integrator!r})"
            )
        self._tool_wrench = np.zeros(6)
        self._loaded = False  # a tool wrench is set
        self.dt_hint = 1e-3  # [s], set by each step
        self._chain = self._compiled_chain(arm, dynamics)
        self.dynamics = "compiled" if self._chain is not None else "pinocchio"
        self.peg_mass = self.environment.peg.mass
        self.data = self.model.createData()
        self.lower = lower_if_needed(self.model, self.data)
        self._packed = target.packed() if integrator == "frozen" else None
        self._wrench, self._impulse = np.zeros(6), np.zeros(6)
        self.reset()

    def _compiled_chain(self, arm: Arm | FloatingArm, dynamics: str | None) -> tuple | None:
        """The packed chain of the compiled period, or None where it does not apply."""
        if dynamics is not None and dynamics not in DYNAMICS:
            raise ConfigurationError(f"dynamics = {dynamics!r}; expected one of {DYNAMICS}")
        base = self.base
        if isinstance(base, FloatingBase):
            applies = (
                base.compiles
                and type(self.joints) is RigidJoints  # the period's one joint model here
                and self.integrator == "frozen"
            )
            chain = None
            if applies and dynamics != "pinocchio":
                chain = floating_chain_of(self.model, self.tool_id)
        else:
            applies = (
                isinstance(arm, Arm)
                and isinstance(base, FixedBase)
                # a subclass may change the servo's terms; the two models the period knows
                and type(self.joints) in (RigidJoints, FlexibleJoints)
                and self.integrator == "frozen"
            )
            chain = chain_of(arm) if applies and dynamics != "pinocchio" else None  # type: ignore[arg-type]
        if dynamics == "compiled" and chain is None:
            raise ConfigurationError(
                'dynamics = "compiled" needs the "frozen" integrator and a serial chain of '
                "revolute joints carrying the tool (on a floating base: rigid joints, the "
                f"projection on, no free target body; integrator = {self.integrator!r})"
            )
        return chain

    # settings read by name (benchmarks, tests)
    @property
    def substep_factor(self) -> float:
        """The contact sub-step bound omega_c h [-] (`SubstepPolicy`)."""
        return self.policy.substep_factor

    @property
    def max_substeps(self) -> int:
        """The most sub-steps per measurement step (`SubstepPolicy`)."""
        return self.policy.max_substeps

    @property
    def min_substeps(self) -> int:
        """The fewest sub-steps per measurement step (`SubstepPolicy`)."""
        return self.policy.min_substeps

    @property
    def energy_limit(self) -> float:
        """The kinetic energy that counts as a blow-up [J] (`SubstepPolicy`)."""
        return self.policy.energy_limit

    def configuration(self) -> tuple[np.ndarray, np.ndarray]:
        """The plant's own state (q, v) now, copies: the joints' (n,) on a fixed base; on a
        floating base the full state (7 + n,), (6 + n,) in `floating.FloatingArm`'s
        conventions. Elastic joints' motors are the "joints" part's (`FlexibleJoints`)."""
        return self._q.copy(), self._v.copy()

    @property
    def momentum(self) -> np.ndarray:
        """A floating system's momentum [kg m/s; kg m^2/s], world axes, about the world
        origin, (6,) (`FloatingBase.momentum`); zeros on a fixed base, which holds it."""
        momentum = getattr(self.base, "momentum", None)
        return np.zeros(6) if momentum is None else momentum

    @property
    def gravity(self) -> np.ndarray:
        """The gravity of the plant's dynamics [m/s^2], world axes, (3,) (a copy)."""
        return self.model.gravity.linear.copy()

    @property
    def velocity(self) -> np.ndarray:
        """The plant's velocity coordinates now (the base's first), (nv,); its own array."""
        return self._v

    def record(self, steps: int) -> StepRecord:
        """An empty `StepRecord` of `steps` rows with this plant's sections."""
        sections = {**self.base.columns(steps), **self.joints.columns(steps, self.n)}
        return StepRecord.zeros(steps, self.n, sections)

    def set_tool_wrench(self, wrench: ArrayLike) -> None:
        """Apply a constant wrench to the tool origin until changed: [force [N]; torque [N m]],
        world axes, (6,), on the arm (as the environment's contact wrench is). Zeros remove it.

        Each 1 ms step holds it with the tool Jacobian of the step's start (as the contact's
        sub-steps hold M, b and J); the base's wrench and a floating system's momentum take
        it as an external load. While it is set, a compiled-period plant steps with Pinocchio
        once per step. The way to measure the plant's compliance (docs/stiffness.md), and a
        disturbance input.
        """
        w = as_vector(wrench, "tool wrench", 6).copy()
        self._tool_wrench, self._loaded = w, bool(np.any(w != 0.0))

    @property
    def loaded(self) -> bool:
        """A nonzero tool wrench is set (`set_tool_wrench`)."""
        return self._loaded

    @property
    def tool_wrench(self) -> np.ndarray:
        """The applied tool wrench [N; N m], world axes, (6,) (a copy)."""
        return self._tool_wrench.copy()

    def reset(self, q0: ArrayLike | None = None, v0: ArrayLike | None = None) -> PlantState:
        """Start at joint angles q0 [rad] (default: the constructor's) with joint rates v0
        [rad/s] (default: at rest; a floating base also takes its full velocity,
        `FloatingBase.start`); returns the state there."""
        joints = self.q0 if q0 is None else self.base.check_joints(q0)
        self._k_contact = 0.0
        self._k_array = np.zeros(1)  # the compiled path's k_contact
        self._command: JointCommand | None = None
        self._held: Held | None = None
        self._t_cmd = 0.0
        self._q, self._v = self.base.start(self, joints.copy(), v0)
        q, v = self.base.joint_state(self._q, self._v)
        self.joints.start(q, v)
        zero = np.zeros(6)
        sensed = self.joints.sensed(q.copy(), v.copy())
        sections = self._sections(self.base.sections(self), q, v)
        return PlantState(*sensed, self.base.tool(self).copy(), zero, zero.copy(), 0, False,
                          np.zeros(6), 0.0, sections)  # fmt: skip

    def _sections(
        self, base: Mapping[str, tuple], q: np.ndarray, v: np.ndarray
    ) -> Mapping[str, tuple]:
        """The parts' sections: the base's, then the joints' at the links' (q, v)."""
        joints = self.joints.sections(q, v)
        if not joints:
            return base if base else NO_SECTIONS
        return {**base, **joints}

    def step(self, command: JointCommand, t: float, dt: float) -> PlantState:
        """One measurement step from t to t + dt [s] under the held `command`.

        On a fixed base the state's `tool` is the plant's own placement object, current until
        the next step (copy it to keep it).

        Raises:
            SimulationDiverged: NaN, inf or kinetic energy above `energy_limit`.
        """
        if command is not self._command:  # a new command: its hold starts at t
            self._command, self._t_cmd, self._held = command, t, None
        if self._chain is not None and not self._loaded:
            return self._period(command, self._t_cmd, (t, 0, 1), self.record(1), ForceSensor(), dt)
        held = self._held
        if held is None:  # the first step of the command on this path
            held = self._held = self.joints.hold(command, self._t_cmd, self.base.pad)
            if self.base.tail:  # the free target body's coordinates: not actuated
                held = self._held = _padded(held, self.base.tail)
        base, joints, policy = self.base, self.joints, self.policy
        q_start, v_start = self._q, self._v  # never modified in place
        self.dt_hint = dt  # the step the parts' held loads (the wheels) are for
        rule = policy.rule(dt, self._k_contact, self.peg_mass)
        if self._packed is not None:
            x0, terms = base.frozen_terms(self, q_start, v_start)
            xa, va, terms = joints.augment(x0, v_start, terms)
            if self._loaded:  # the tool wrench, held over the step: b - J^T w
                terms = (terms[0], terms[1] - terms[2].T @ self._tool_wrench, *terms[2:])
            x, v = np.empty(xa.size), np.empty(xa.size)
            wrench, impulse = self._wrench, self._impulse
            # sub-steps from the stiffest contact met; a step that meets a stiffer contact than
            # its sub-steps resolve is taken again from its start with enough of them
            n_sub, touched, k_contact, energy, peak, surfaces = frozen_step(
                (xa, va), terms, held.servo(t), rule, self._packed, (x, v, wrench, impulse)
            )
            policy.check_energy(energy, t, x, v)
            x, v = joints.split(x, v)
            q = base.retract(self.model, q_start, x, x0)
            wrench, impulse = base.to_world(self, wrench, impulse, dt)
        else:
            q, v, wrench, impulse, n_sub, touched, k_contact, energy, peak, surfaces = full_step(
                self, q_start, v_start, held.servo(t), rule
            )
            policy.check_energy(energy, t, q, v)
        self._k_contact = k_contact
        load, load_impulse = wrench, impulse
        if self._loaded:  # the tool wrench joins the contact's as a load on the arm
            load, load_impulse = self._external(wrench, impulse, dt)
        q, v, base_wrench, sections = base.finish(self, v_start, q, v, load, load_impulse, dt)
        self._q, self._v = q, v
        q_links, v_links = base.joint_state(q, v)
        if joints.extra:
            sections = self._sections(sections, q_links, v_links)
        q_out, v_out = joints.sensed(q_links, v_links)
        return PlantState(q_out, v_out, base.tool(self), wrench.copy(), base_wrench, n_sub,
                          touched, impulse.copy(), peak, sections, surfaces)  # fmt: skip

    def tool_wrench_impulse(self, dt: float) -> np.ndarray:
        """The tool wrench's impulse over dt [s] about the world origin [N s; N m s], the tool
        where the step began."""
        w = self._tool_wrench
        p = self.base.tool(self).translation
        return dt * np.concatenate([w[:3], w[3:] + _cross(p, w[:3])])

    def _external(
        self, wrench: np.ndarray, impulse: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """The contact's mean wrench and impulse with the tool wrench added: about the tool
        origin, and over dt [s] about the world origin (the tool where the step began)."""
        return wrench + self._tool_wrench, impulse + self.tool_wrench_impulse(dt)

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
        dynamics, one call of `_plant_kernels.frozen_period`.

        Raises:
            SimulationDiverged: NaN, inf or kinetic energy above `energy_limit`.
        """
        if self._chain is None or self._loaded:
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
        """Run `_plant_kernels.frozen_period` over span = (t0, k0, steps) of dt [s] each under
        `command`, held since t_cmd [s]; the state at the end."""
        if self.floating:
            return self._floating_period(command, t_cmd, span, record, sensor, dt)
        t0, k0, _ = span
        chain, packed = self._chain, self._packed
        assert chain is not None and packed is not None  # the compiled path's own state
        q, v = self._q.copy(), self._v.copy()
        self._k_array[0] = self._k_contact
        servo = (command.stiffness, command.damping, command.tau_ff, command.q_ref,
                 command.v_ref, t_cmd)  # fmt: skip
        taken, energy = frozen_period(
            chain,
            (q, v, self._k_array),
            servo,
            self.policy.period_rule(dt, self.peg_mass),
            packed,
            sensor.buffers(),
            record.compiled(),
            span,
            self._elastic(record),
        )
        self._q, self._v, self._k_contact = q, v, float(self._k_array[0])
        last = k0 + taken - 1
        self.policy.check_energy(energy, t0 + last * dt, q, v)
        sections: Mapping[str, tuple] = NO_SECTIONS
        if self.joints.extra:  # the links' in the section, the encoders' (motors') in q, v
            sections = self._sections(NO_SECTIONS, q, v)
            q, v = self.joints.sensed(q, v)
        sensor.counted(taken)
        tool = pin.SE3(record.tool_rotation[last], record.tool_position[last])
        assert isinstance(self.base, FixedBase)  # the compiled period's base
        self.base.placed(tool)
        # q, v: fresh arrays the plant never changes in place (the next period copies them);
        # the wrenches: rows of the record, each written once
        return PlantState(q, v, tool, record.contact_wrench[last], record.base_wrench[last],
                          int(record.substeps[last]), bool(record.in_contact[last]),
                          record.contact_impulse[last],
                          float(record.contact_peak[last]), sections,
                          int(record.contact_surfaces[last]))  # fmt: skip

    def _floating_period(
        self,
        command: JointCommand,
        t_cmd: float,
        span: tuple,
        record: StepRecord,
        sensor: ForceSensor,
        dt: float,
    ) -> PlantState:
        """`_period` on a floating base: `_plant_kernels.floating_period` over span, the base's
        state handed over and taken back (`FloatingBase.compiled`, `adopt`)."""
        t0, k0, _ = span
        base = cast(FloatingBase, self.base)
        chain, packed = self._chain, self._packed
        assert chain is not None and packed is not None  # the compiled path's own state
        q, v = self._q.copy(), self._v.copy()
        self._k_array[0] = self._k_contact
        self.dt_hint = dt
        servo = (command.stiffness, command.damping, command.tau_ff, command.q_ref,
                 command.v_ref, t_cmd)  # fmt: skip
        state = base.compiled(self)
        taken, energy = floating_period(
            chain,
            (q, v, self._k_array),
            servo,
            self.policy.period_rule(dt, self.peg_mass),
            packed,
            sensor.buffers(),
            record.compiled(),
            span,
            state,
            base.compiled_log(record),
        )
        self._q, self._v, self._k_contact = q, v, float(self._k_array[0])
        last = k0 + taken - 1
        self.policy.check_energy(energy, t0 + last * dt, q, v)
        base.adopt(self, state, q)
        sensor.counted(taken)
        q_links, v_links = base.joint_state(q, v)
        return PlantState(q_links, v_links, base.tool(self), record.contact_wrench[last],
                          record.base_wrench[last], int(record.substeps[last]),
                          bool(record.in_contact[last]), record.contact_impulse[last],
                          float(record.contact_peak[last]), base.sections(self, v),
                          int(record.contact_surfaces[last]))  # fmt: skip

    def _elastic(self, record: StepRecord) -> tuple:
        """The compiled period's elastic joints: (B, K_T, D_T, theta, theta', the links' log
        columns), or all empty for rigid joints (`_plant_kernels.frozen_period`)."""
        joints = self.joints
        if not isinstance(joints, FlexibleJoints):
            return _RIGID
        columns = cast(JointColumns, record.sections["joints"])
        return (
            joints.rotor_inertia,
            joints.stiffness,
            joints.damping,
            joints.theta,
            joints.theta_rate,
            columns.link_angle,
            columns.link_rate,
        )


def _padded(held: Held, tail: int) -> Held:
    """`held` with zeros over `tail` unactuated coordinates after the joints'."""
    n = held.K.shape[0] + tail
    K, D = np.zeros((n, n)), np.zeros((n, n))
    m = held.K.shape[0]
    K[:m, :m], D[:m, :m] = held.K, held.D
    zeros = np.zeros(tail)
    return Held(K, D, np.concatenate([held.tau_c, zeros]), np.concatenate([held.Kv, zeros]),
                held.t_cmd)  # fmt: skip
