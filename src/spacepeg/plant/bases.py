"""The base the arm stands on: bolted to the world, or a free-floating spacecraft bus.

A base decides the plant's coordinates and what happens around each integration step:

* `FixedBase` (the paper's set-up): q, v are the joints' (n,); the arm's wrench on the base is
  Newton-Euler's (`integrators.BaseWrench`); no state of its own.
* `FloatingBase`: the arm on a `floating.SpacecraftBase` (Pinocchio's free flyer first:
  q (7 + n,), v (6 + n,)); the bus is neither actuated nor controlled and there is no gravity,
  so only the contact changes the momentum h_O of bus + arm + peg. The base keeps h_O (world
  axes, about the world origin) as a state, adds each step's contact impulse to it exactly,
  and after each step sets the bus twist so that the system carries exactly h_O:
  v_b = H_b^-1 (h_b - H_bm qdot), h_b the momentum in the base frame (the first six rows of
  H v), and shifts the bus so that the system's centre of mass has moved by dt p / m, p the
  step's end linear momentum (as the semi-implicit scheme moves q). The integrator's own
  momentum error and centre-of-mass drift (second order in the step) are thereby removed.
  Its section ``"base"`` (`BaseSample`) is the bus pose and twist.

The methods are the plant's hooks (`composed.ComposedPlant` calls them in this order):
``attach`` once, ``start`` at each reset, then per step ``frozen_terms`` (or the reference
integrator's ``integrate``), ``retract`` and ``finish``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple, cast

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validate import as_vector
from ..errors import ConfigurationError
from ..floating import FloatingArm, SpacecraftBase
from ..model import Arm
from .attitude import AttitudeControl, WheelColumns, WheelSample
from .integrators import BaseWrench, solve, symmetric_crba
from .state import NO_SECTIONS
from .targets import TargetSample

if TYPE_CHECKING:
    from collections.abc import Mapping

    from .composed import ComposedPlant
    from .state import StepRecord

__all__ = ["BASES", "BaseColumns", "BaseSample", "FixedBase", "FloatingBase"]

BASES = ("fixed", "floating")
"""The bases a plant can stand on (`FixedBase`, `FloatingBase`)."""


class BaseSample(NamedTuple):
    """A floating base's state after a step (the ``"base"`` section of `PlantState`).

    Attributes:
        position: the bus frame's origin in the world [m], (3,).
        rotation: its orientation in the world, (3, 3).
        twist: its twist in its own frame [m/s; rad/s], (6,).
    """

    position: np.ndarray
    rotation: np.ndarray
    twist: np.ndarray


class BaseColumns(NamedTuple):
    """A floating base's columns of the `StepRecord` (fields as `BaseSample`'s), (N, ...)."""

    position: np.ndarray
    rotation: np.ndarray
    twist: np.ndarray

    @classmethod
    def zeros(cls, steps: int) -> BaseColumns:
        """Empty columns of `steps` rows."""
        return cls(np.zeros((steps, 3)), np.zeros((steps, 3, 3)), np.zeros((steps, 6)))


class MomentumSample(NamedTuple):
    """A floating base's momentum bookkeeping after a step (the "momentum" section).

    Attributes:
        correction: the integrated state's momentum minus the exact one, before the
            projection (`FloatingBase.project`) [kg m/s; kg m^2/s], world axes, about the
            world origin, (6,).
    """

    correction: np.ndarray


class MomentumColumns(NamedTuple):
    """The "momentum" columns of a `StepRecord`, (N, 6)."""

    correction: np.ndarray


def _relative_to(J: np.ndarray, tool: pin.SE3, bus: pin.SE3, at: int = 0) -> tuple:
    """(J_rel, p_rel, R_rel): the tool's Jacobian [m; rad per coordinate], origin [m] and
    orientation relative to a free-flying frame (the bus, or a free target body whose
    velocity columns start at `at`), in that frame, for the contact with a plate on it.

    The tool's twist relative to the bus, at the tool, world axes: (v_t - v_b + [r]x w_b,
    w_t - w_b), r = p_t - p_b, with the bus's (v_b, w_b) = (R_b v[0:3], R_b v[3:6]) from its
    LOCAL twist; then in bus axes (R_b^T). The contact's generalized force J_rel^T w then
    acts on the tool and, opposite, on the bus: an internal pair.
    """
    R = bus.rotation
    r = tool.translation - bus.translation
    rel = J.copy()  # the frame's free flyer at velocity columns at .. at + 6 (0: the bus)
    rel[:3, at : at + 3] -= R
    rel[:3, at + 3 : at + 6] += _skew(r) @ R
    rel[3:, at + 3 : at + 6] -= R
    out = np.empty_like(rel)
    out[:3], out[3:] = R.T @ rel[:3], R.T @ rel[3:]
    return out, R.T @ r, R.T @ tool.rotation


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two (3,) vectors (np.cross's checks cost more than the product here)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _skew(r: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


class FixedBase:
    """The arm's base bolted to the world frame (the paper's set-up)."""

    name = "fixed"
    floating = False
    pad = 0  # unactuated velocity coordinates ahead of the joints
    tail = 0  # and after them (a free target body's)
    section: str | None = None
    target_part: object = None  # the plant's target (the world's, always)

    def attach(self, arm: Arm) -> tuple[pin.Model, int]:
        """The plant's dynamics model and tool frame id: the arm's own."""
        self.arm = arm
        return arm.model, arm.tool_id

    def check_joints(self, q0: ArrayLike) -> np.ndarray:
        """Joint angles [rad] (n,), finite and inside the joint limits (a copy)."""
        return self.arm.check_q(q0, "q0", limits=True).copy()

    def columns(self, steps: int) -> Mapping[str, tuple]:
        """The base's sections of a record of `steps` rows: none."""
        return NO_SECTIONS

    def start(
        self, plant: ComposedPlant, joints: np.ndarray, v0: ArrayLike | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The configuration and velocity at joint angles `joints` [rad] and joint rates v0
        [rad/s] (None: at rest); the tool placed there."""
        v = np.zeros(plant.n) if v0 is None else as_vector(v0, "v0", plant.n).copy()
        self._data = plant.data
        self._wrench = BaseWrench(self.arm, plant.data)
        pin.framesForwardKinematics(plant.model, plant.data, joints)
        self._tool = plant.data.oMf[plant.tool_id]
        return joints, v

    def frozen_terms(
        self, plant: ComposedPlant, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, tuple]:
        """(x0, (M, b, J, tool position, tool rotation)) at the step's start, as
        `_plant_kernels.frozen_step` takes them; x0 = q."""
        model, data, tool_id = plant.model, plant.data, plant.tool_id
        tool = self._tool  # data.oMf[tool_id], current for q
        J = pin.computeFrameJacobian(model, data, q, tool_id, pin.LOCAL_WORLD_ALIGNED)
        M = pin.crba(model, data, q)
        if plant.lower is not None:
            M[plant.lower] = M.T[plant.lower]
        b = pin.nonLinearEffects(model, data, q, v)
        return q, (M, b, J, tool.translation, tool.rotation)

    @staticmethod
    def retract(model: pin.Model, q_start: np.ndarray, x: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """The configuration at the compiled step's end coordinates x: x itself."""
        return x

    @staticmethod
    def to_world(
        plant: ComposedPlant, wrench: np.ndarray, impulse: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """The step's contact wrench and impulse in world axes: as the kernel gave them."""
        return wrench, impulse

    @staticmethod
    def integrate(model: pin.Model, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """q + dq [rad]."""
        return q + dq

    def finish(
        self,
        plant: ComposedPlant,
        v_start: np.ndarray,
        q: np.ndarray,
        v: np.ndarray,
        wrench: np.ndarray,
        impulse: np.ndarray,
        dt: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, Mapping[str, tuple]]:
        """After the step to (q, v): (q, v, the arm's wrench on the base [N; N m], sections)."""
        model, data = plant.model, plant.data
        pin.forwardKinematics(model, data, q)
        tool = self._tool = pin.updateFramePlacement(model, data, plant.tool_id)
        accel = v - v_start
        accel /= dt
        base = self._wrench(q, v, accel, wrench, tool.translation.tolist())
        return q, v, base, NO_SECTIONS

    def joint_state(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The joints' (q [rad], v [rad/s]) of the plant's state: q, v themselves."""
        return q, v

    def tool(self, plant: ComposedPlant) -> pin.SE3:
        """The tool placement after the last step: the plant's own object."""
        return self._tool

    def placed(self, tool: pin.SE3) -> None:
        """The tool placement after a compiled period (which keeps Pinocchio's data stale)."""
        self._tool = tool

    def sections(self, plant: ComposedPlant) -> Mapping[str, tuple]:
        """The base's state sections now: none."""
        return NO_SECTIONS


class FloatingBase:
    """The arm's base on a free-floating spacecraft bus.

    Args:
        spacecraft: the bus (default `SpacecraftBase()`: 500 kg, 1.2 m cube); None with a
            `FloatingArm` (which carries its bus).
        pose: the bus frame's initial placement in the world (default: the world frame,
            where the fixed base stands).
        attitude: `attitude.AttitudeControl` (reaction wheels on the bus), or None: a free
            bus (the default).
        project: after each step set the bus twist and position so that the system carries
            exactly its momentum (the default); False leaves the integrator's own state (its
            momentum error then accumulates: for tests of the integrator). Either way the
            "momentum" section logs each step's correction, the integrated state's momentum
            minus the exact one [kg m/s; kg m^2/s], world axes, about the world origin.
    """

    name = "floating"
    floating = True
    pad = 6
    tail = 0  # 6 with a free target body (`attach`)
    section = "base"
    target_part: object = None  # the plant's target, set before `attach`

    def __init__(
        self,
        spacecraft: SpacecraftBase | None = None,
        pose: pin.SE3 | None = None,
        attitude: AttitudeControl | None = None,
        project: bool = True,
    ):
        if spacecraft is not None and not isinstance(spacecraft, SpacecraftBase):
            raise ConfigurationError(f"spacecraft = {spacecraft!r}; expected a SpacecraftBase")
        if pose is not None and not isinstance(pose, pin.SE3):
            raise ConfigurationError(f"base_pose = {pose!r}; expected a pinocchio.SE3")
        if attitude is not None and not isinstance(attitude, AttitudeControl):
            raise ConfigurationError(
                f"attitude_control = {attitude!r}; expected an AttitudeControl or None"
            )
        self.spacecraft = spacecraft
        self.pose = pin.SE3.Identity() if pose is None else pose.copy()
        self.attitude, self.project = attitude, bool(project)

    def attach(self, arm: Arm | FloatingArm) -> tuple[pin.Model, int]:
        """The plant's dynamics model (the bus's free flyer, then the arm) and tool frame."""
        if isinstance(arm, FloatingArm):
            if self.spacecraft is not None:
                raise ConfigurationError("a FloatingArm carries its bus: expected spacecraft=None")
            self.arm, self.farm = None, arm
        else:
            self.arm, self.farm = arm, FloatingArm.from_arm(arm, self.spacecraft)
        self.spacecraft = self.farm.base
        body = getattr(self.target_part, "body", None)
        if body is None:
            return self.farm.model, self.farm.tool_id
        # a free target body: a second free flyer after the arm (v = bus 6, joints, body 6)
        model = pin.Model(self.farm.model)
        joint = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "target_root")
        model.appendBodyToJoint(joint, body.spatial_inertia(), pin.SE3.Identity())
        self.tail, self.body_joint = 6, joint
        return model, self.farm.tool_id

    def check_joints(self, q0: ArrayLike) -> np.ndarray:
        """Joint angles [rad] (n,), finite and inside the joint limits (a copy)."""
        if self.arm is not None:
            return self.arm.check_q(q0, "q0", limits=True).copy()
        q = as_vector(q0, "q0", self.farm.n).copy()
        lower = self.farm.model.lowerPositionLimit[7:]
        upper = self.farm.model.upperPositionLimit[7:]
        if np.any(q < lower - 1e-9) or np.any(q > upper + 1e-9):
            raise ConfigurationError(f"q0 = {np.round(q, 4)} rad violates the joint limits")
        return q

    def columns(self, steps: int) -> Mapping[str, tuple]:
        """The base's sections of a record of `steps` rows: "base" (`BaseColumns`),
        "momentum" (`MomentumColumns`), with a free target body "target" (its pose and twist,
        `BaseColumns`' layout) and, with attitude control, "wheels"."""
        out: dict[str, tuple] = {
            "base": BaseColumns.zeros(steps),
            "momentum": MomentumColumns(np.zeros((steps, 6))),
        }
        if self.tail:
            out["target"] = BaseColumns.zeros(steps)
        if self.attitude is not None:
            out["wheels"] = WheelColumns.zeros(steps)
        return out

    def start(
        self, plant: ComposedPlant, joints: np.ndarray, v0: ArrayLike | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The configuration and velocity at joint angles `joints` [rad], the bus at `pose`.

        v0: None (all at rest); joint rates [rad/s] (n,), the bus moving so that the system's
        momentum is zero (an arm that starts moving on a bus at rest in its own
        centre-of-mass frame); or the full velocity (6 + n,): the bus twist in its own frame
        [m/s; rad/s] then the joint rates, whose momentum is kept.
        """
        model, data = plant.model, plant.data
        q = self.farm.configuration(self.pose, joints)
        if self.tail:  # the body at rest where the world frame is at the start
            q = np.concatenate([q, pin.SE3ToXYZQUAT(pin.SE3.Identity())])
        nv = model.nv
        v = np.zeros(nv)
        joint_rates = v0 is not None and np.shape(v0) == (plant.n,)
        if joint_rates:
            v[6 : 6 + plant.n] = as_vector(v0, "v0", plant.n)
        elif v0 is not None:
            v[: 6 + plant.n] = as_vector(v0, "v0", 6 + plant.n)
        self._bus = model.inertias[1]  # the bus and the arm's base_link
        self._com = pin.centerOfMass(model, data, q).copy()
        self._mass = float(data.mass[0])
        pin.framesForwardKinematics(model, data, q)
        M = self._M = symmetric_crba(model, data, q, plant.lower)
        if joint_rates:
            v[:6] = solve(M[:6, :6], -M[:6, 6:] @ v[6:])  # zero momentum
        bus = data.oMi[1]
        self._h = self._carried(plant, M, v)  # world axes, about the origin
        self._bus_momentum = bus.act(self._bus * pin.Motion(v[:6])).vector
        self._twist = v[:6].copy()
        self._attitude0 = bus.rotation.copy()  # the attitude control's reference
        self._wheel_torque, self._wheel_momentum = np.zeros(3), np.zeros(3)
        self._wheel_stored, self._wheel_start = np.zeros(3), np.zeros(3)
        self._saturated = 0.0
        self._correction = np.zeros(6)
        return q, v

    @property
    def momentum(self) -> np.ndarray:
        """The system's momentum [kg m/s; kg m^2/s], world axes, about the world origin, (6,)."""
        return self._h.copy()

    def frozen_terms(
        self, plant: ComposedPlant, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, tuple]:
        """(x0, (M, b, J, tool position, tool rotation)) at the step's start in the tangent
        space at q: x0 = (base displacement 0 (6), joint angles (n))."""
        model, data, tool_id = plant.model, plant.data, plant.tool_id
        J = pin.computeFrameJacobian(model, data, q, tool_id, pin.LOCAL_WORLD_ALIGNED)
        tool = data.oMf[tool_id]
        b = pin.nonLinearEffects(model, data, q, v)
        x0 = np.concatenate([np.zeros(6), q[7 : 7 + plant.n], np.zeros(self.tail)])
        if self.attitude is not None:  # the wheels' torque on the bus, held over the step
            b = b.copy()
            b[3:6] -= self._wheels(data.oMi[1].rotation, v[3:6], plant.dt_hint)
            self._wheel_start = data.oMi[1].rotation @ self._wheel_stored  # world, this step's
        if self.tail:  # the plate on the free body: the tool relative to it
            at = 6 + plant.n
            return x0, (self._M, b, *_relative_to(J, tool, data.oMi[self.body_joint], at))
        if plant.target.internal:  # the plate on the bus: the tool relative to the bus
            return x0, (self._M, b, *_relative_to(J, tool, data.oMi[1]))
        return x0, (self._M, b, J, tool.translation.copy(), tool.rotation.copy())

    def _wheels(self, rotation: np.ndarray, rate: np.ndarray, dt: float) -> np.ndarray:
        """The wheels' load on the bus for this step [N m], bus axes: their motors' torque
        (`AttitudeControl`) less the gyroscopic w x h_w of the momentum they carry with the
        bus (w the bus's rate)."""
        assert self.attitude is not None
        error = pin.log3(self._attitude0.T @ rotation)
        stored = self._wheel_momentum
        tau, held = self.attitude.torque(error, rate, stored, dt)
        self._wheel_torque, self._saturated = tau, float(held)
        self._wheel_stored, self._wheel_momentum = stored, stored - tau * dt
        return tau - _cross(rate, stored)

    def to_world(
        self, plant: ComposedPlant, wrench: np.ndarray, impulse: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """The step's mean contact wrench (about the tool origin) and impulse (about the
        world origin) in world axes: as the kernel gave them for a world target; rotated out
        of the bus frame (the bus's attitude at the step's start) for a plate on the bus."""
        if not plant.target.internal:
            return wrench, impulse
        R = plant.data.oMi[self.body_joint if self.tail else 1].rotation
        f, tau = R @ wrench[:3], R @ wrench[3:]
        p = plant.data.oMf[plant.tool_id].translation
        return np.concatenate([f, tau]), dt * np.concatenate([f, tau + _cross(p, f)])

    @staticmethod
    def retract(model: pin.Model, q_start: np.ndarray, x: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """The configuration at the tangent-space coordinates x (about q_start)."""
        return pin.integrate(model, q_start, x - x0)

    @staticmethod
    def integrate(model: pin.Model, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """q moved by the velocity increment dq on the configuration manifold."""
        return pin.integrate(model, q, dq)

    def finish(
        self,
        plant: ComposedPlant,
        v_start: np.ndarray,
        q: np.ndarray,
        v: np.ndarray,
        wrench: np.ndarray,
        impulse: np.ndarray,
        dt: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, Mapping[str, tuple]]:
        """The momentum projection after the step to (q, v): (q, v with the bus carried to
        the exact momentum, the arm's wrench on the bus [N; N m], world axes, about the world
        origin (the rate of the bus's own momentum), sections)."""
        model, data, tool_id = plant.model, plant.data, plant.tool_id
        # the momentum changes by the external impulses and by nothing else: the contact's
        # with a world target (a plate on the bus is inside the system), the wheels' torque
        bus = data.oMi[1]  # still at the step's start
        if not plant.target.internal:
            self._h = self._h + impulse
        elif plant.loaded:  # the tool wrench alone, with a plate on the bus
            self._h = self._h + plant.tool_wrench_impulse(dt)
        wheels = self.attitude is not None
        # the centre of mass moves with the linear momentum, c' = p / m, stepped as the
        # integrator steps q (semi-implicit: the step's end momentum); the base carries it
        com = self._com + dt * self._h[:3] / self._mass
        q = q.copy()
        shift = com - pin.centerOfMass(model, data, q)
        if self.project and not self.tail:  # a free body: the velocities are projected only
            q[:3] += shift
            self._com = com
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacement(model, data, tool_id)
        M = self._M = symmetric_crba(model, data, q, plant.lower)
        bus = data.oMi[1]
        if wheels:  # bus + arm take what the wheels give up, in world axes at each end
            given = self._wheel_start - bus.rotation @ self._wheel_momentum
            self._h = self._h + np.concatenate([np.zeros(3), given])
        carried = self._carried(plant, M, v)  # the integrated state's momentum
        self._correction = carried - self._h
        v = v.copy()
        if self.project:
            own = self._h  # the bus's tree's share: all of it, or less a free body's
            if self.tail:
                own = own - (carried - bus.act(pin.Force(M[:6] @ v)).vector)
            h_b = bus.actInv(pin.Force(own)).vector
            v[:6] = solve(M[:6, :6], h_b - M[:6, 6:] @ v[6:])
        else:  # the integrator's own state: its momentum is the one it carries
            self._h = carried
            self._com = pin.centerOfMass(model, data, q).copy()
        bus_momentum = bus.act(self._bus * pin.Motion(v[:6])).vector
        base_wrench = (bus_momentum - self._bus_momentum) / dt
        self._bus_momentum = bus_momentum
        return q, v, base_wrench, self.sections(plant, v)

    @property
    def compiles(self) -> bool:
        """A compiled period (`_plant_kernels.floating_period`) can step this base: the
        projection on and no free target body (its second free flyer stays on Pinocchio)."""
        return type(self) is FloatingBase and self.project and not self.tail

    def compiled(self, plant: ComposedPlant) -> tuple:
        """The base's state for `_plant_kernels.floating_period` (`base`): copies, which
        `adopt` takes back after the call."""
        attitude = self.attitude
        gains = (
            np.zeros(0)
            if attitude is None
            else np.array([attitude.kp, attitude.kd, attitude.torque_limit,
                           attitude.momentum_capacity])
        )  # fmt: skip
        wheels = (np.ascontiguousarray(self._attitude0), gains, self._wheel_torque.copy(),
                  self._wheel_momentum.copy(), self._wheel_stored.copy(),
                  self._wheel_start.copy(), np.array([self._saturated]))  # fmt: skip
        nv = plant.model.nv
        return (self._h.copy(), self._com.copy(), self._bus_momentum.copy(),
                self._correction.copy(), np.empty((nv, nv)), self._mass,
                bool(plant.target.internal), wheels)  # fmt: skip

    def adopt(self, plant: ComposedPlant, state: tuple, q: np.ndarray) -> None:
        """Take back the state `floating_period` left in `compiled`'s arrays, and place
        Pinocchio's data at the plant's configuration q (the next step's start)."""
        self._h, self._com, self._bus_momentum, self._correction, self._M = state[:5]
        wheels = state[7]
        self._wheel_torque, self._wheel_momentum = wheels[2], wheels[3]
        self._wheel_stored, self._wheel_start = wheels[4], wheels[5]
        self._saturated = float(wheels[6][0])
        pin.forwardKinematics(plant.model, plant.data, q)
        pin.updateFramePlacement(plant.model, plant.data, plant.tool_id)

    def compiled_log(self, record: StepRecord) -> tuple:
        """The record's sections in the order `floating_period` writes them (`base_log`)."""
        base = cast(BaseColumns, record.sections["base"])
        correction = cast(MomentumColumns, record.sections["momentum"]).correction
        wheels = record.sections.get("wheels")
        if wheels is None:
            wheels = WheelColumns(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
        wheels = cast(WheelColumns, wheels)
        return (base.position, base.rotation, base.twist, correction, wheels.torque,
                wheels.momentum, wheels.saturated)  # fmt: skip

    def joint_state(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The joints' (q [rad], v [rad/s]) of the full state (copies)."""
        n = q.size - 7 - (7 if self.tail else 0)
        return q[7 : 7 + n].copy(), v[6 : 6 + n].copy()

    def _carried(self, plant: ComposedPlant, M: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The momentum the state (M at q, v) carries [kg m/s; kg m^2/s], world axes, about
        the world origin: the bus's tree's and, with a free target body, the body's."""
        data = plant.data
        h = bus_h = data.oMi[1].act(pin.Force(M[:6] @ v)).vector
        if self.tail:
            at = 6 + plant.n
            h = bus_h + data.oMi[self.body_joint].act(pin.Force(M[at : at + 6] @ v)).vector
        return h.copy()

    def tool(self, plant: ComposedPlant) -> pin.SE3:
        """The tool placement after the last step (a copy)."""
        return plant.data.oMf[plant.tool_id].copy()

    def sections(self, plant: ComposedPlant, v: np.ndarray | None = None) -> Mapping[str, tuple]:
        """The sections now: "base" (`BaseSample`), "momentum" (`MomentumSample`) and, with
        attitude control, "wheels" (`attitude.WheelSample`); v: the plant's velocity (default
        its current one)."""
        bus = plant.data.oMi[1]
        twist = (plant.velocity if v is None else v)[:6].copy()
        out: dict[str, tuple] = {
            "base": BaseSample(bus.translation.copy(), bus.rotation.copy(), twist),
            "momentum": MomentumSample(self._correction.copy()),
        }
        if self.tail:
            body = plant.data.oMi[self.body_joint]
            at = 6 + plant.n
            rate = (plant.velocity if v is None else v)[at : at + 6].copy()
            out["target"] = TargetSample(body.translation.copy(), body.rotation.copy(), rate)
        if self.attitude is not None:
            out["wheels"] = WheelSample(
                self._wheel_torque.copy(), self._wheel_momentum.copy(), self._saturated
            )
        return out
