"""The joint model: how the drive's servo torque reaches the links.

`RigidJoints` (the paper's plant): each joint's servo torque acts on its link directly,
tau = tau_ff + K (q_ref + v_ref (t - t_cmd) - q) + D (v_ref - v) (`servo.JointCommand.torque`),
with K and D taken implicitly by the integrators.

`FlexibleJoints` (Spong's elastic-joint model): each joint is a motor, its rotor inertia
reflected through the gear, B = N^2 J_m, behind a torsional spring K_T (the stiffness model's
`stiffness.DEFAULT_TORSIONAL`) with a structural damping D_T:

    M(q) q'' + b(q, q') = K_T (theta - q) + D_T (theta' - q') + J^T w     (links)
    B theta''          = tau_servo(theta, theta') - K_T (theta - q) - D_T (theta' - q')

The servo acts on the motor side and the joint encoders are the motors' (`SENSED`): the
controllers see theta, theta' (reflected to the link side), as a real arm's servo loop
does; the tool moves with the links. The motors' coordinates follow the plant's own (the
base's, then the links') in the integrators' state; the springs are taken explicitly at each
sub-step (symplectic Euler: their energy is kept, not damped away by the implicit step the
servo's stiffness gets), the servo's K and D and the joints' D_T implicitly. As in Spong's
model, the rotors' own spin momentum (J_m N theta' = B theta' / N, 1 % of B theta' at N = 100)
and their gyroscopic coupling to the links are left out. docs/environment.md gives the
values and their sources.

A joint model hands the integrators the servo terms that stay constant while a command is
held (`Held`), padded with zeros over coordinates that are not actuated (a floating base's
six), and the dynamics terms of its own coordinates (`augment`); one with a state of its own
adds a section ("joints") to the plant's state and record.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from .._validate import as_vector
from ..errors import ConfigurationError
from ..servo import JointCommand
from ..stiffness import DEFAULT_TORSIONAL
from .state import NO_SECTIONS

__all__ = [
    "DEFAULT_GEAR_RATIO",
    "DEFAULT_JOINT_DAMPING_RATIO",
    "DEFAULT_MOTOR_INERTIA",
    "JOINT_MODELS",
    "SENSED",
    "FlexibleJoints",
    "Held",
    "JointColumns",
    "JointSample",
    "RigidJoints",
    "joint_model",
]

JOINT_MODELS = ("rigid", "flexible")
"""The joint models a plant can carry, by name (`RigidJoints`, `FlexibleJoints`)."""

SENSED = "motor"
"""Where the joint encoders of `FlexibleJoints` are, the one place this is chosen: on the
motor side (before the spring), so the servo and the controllers see the motor's angle and
rate; the link's are in the state's "joints" section. With the encoders there, the servo's
and the springs' compliances add in series, as the stiffness model's C_C + C_J."""

DEFAULT_GEAR_RATIO = 100.0
"""The joints' gear ratio N [-]: a strain-wave gear of size 25-32 (Harmonic Drive CSF/CSG
ratios 50-160; docs/environment.md)."""
DEFAULT_MOTOR_INERTIA = 1.2e-4
"""A joint's rotor inertia on the motor shaft J_m [kg m^2]: a 100 W-class flat brushless
motor with the gear's wave generator (docs/environment.md). Reflected: B = N^2 J_m = 1.2 kg m^2."""
DEFAULT_JOINT_DAMPING_RATIO = 0.05
"""The joints' structural damping as a ratio of the motor-on-spring mode [-]:
D_T = 2 zeta sqrt(K_T B), the hysteresis loss of a strain-wave gear (docs/environment.md)."""

_EMPTY = np.zeros((0, 0))
_EMPTY.flags.writeable = False


class Held(NamedTuple):
    """The servo terms of a `JointCommand` that stay constant while it is held.

    tau = tau_c + K_v (t - t_cmd) - K q - D v with tau_c = tau_ff + K q_ref + D v_ref and
    K_v = K v_ref: `JointCommand.torque` (the reference definition) regrouped so that the
    integrators can take K and D implicitly, over the plant's velocity coordinates.
    """

    K: np.ndarray
    D: np.ndarray
    tau_c: np.ndarray
    Kv: np.ndarray
    t_cmd: float

    def servo(self, t: float) -> tuple:
        """(K, D, tau_c, Kv, elapsed) of a step that starts at t [s] (`frozen_step`'s servo)."""
        return (self.K, self.D, self.tau_c, self.Kv, t - self.t_cmd)


class JointSample(NamedTuple):
    """The links' side of elastic joints after a step (the "joints" section of the state).

    Attributes:
        link_angle: the links' joint angles q [rad], (n,).
        link_rate: their rates q' [rad/s], (n,).
    """

    link_angle: np.ndarray
    link_rate: np.ndarray


class JointColumns(NamedTuple):
    """The "joints" columns of a `StepRecord` (fields as `JointSample`'s), (N, n)."""

    link_angle: np.ndarray
    link_rate: np.ndarray

    @classmethod
    def zeros(cls, steps: int, n: int) -> JointColumns:
        """Empty columns of `steps` rows."""
        return cls(np.zeros((steps, n)), np.zeros((steps, n)))


class RigidJoints:
    """Rigid joints: the servo torque on the link, no state of its own."""

    name = "rigid"
    section: str | None = None
    extra = 0  # coordinates of its own

    def parameters(self) -> dict[str, object]:
        """The values it was made with, by argument name (what identifies it in a set-up):
        none."""
        return {}

    def attach(self, n: int, pad: int = 0) -> None:
        """Bind to an arm of n joints behind `pad` base coordinates (nothing to bind)."""

    def start(self, q: np.ndarray, v: np.ndarray) -> None:
        """Start with the links at (q [rad], v [rad/s]) (no state of its own)."""

    def augment(
        self, x0: np.ndarray, v0: np.ndarray, terms: tuple
    ) -> tuple[np.ndarray, np.ndarray, tuple]:
        """The integrators' start and dynamics with this model's coordinates: as given, no
        explicit springs."""
        return x0, v0, (*terms, _EMPTY)

    def split(self, x: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The plant's own coordinates of the integrators' end state: all of them."""
        return x, v

    def sensed(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """What the joint encoders read, given the links' (q, v): the links'."""
        return q, v

    def columns(self, steps: int, n: int) -> Mapping[str, tuple]:
        """The joints' sections of a record: none."""
        return NO_SECTIONS

    def sections(self, q: np.ndarray, v: np.ndarray) -> Mapping[str, tuple]:
        """The joints' state sections: none."""
        return NO_SECTIONS

    def hold(self, command: JointCommand, t: float, pad: int = 0) -> Held:
        """The held terms of `command` from t [s], zero over the first `pad` (unactuated)
        velocity coordinates."""
        K, D = command.stiffness, command.damping
        tau_c, Kv = command.tau_ff + K @ command.q_ref + D @ command.v_ref, K @ command.v_ref
        if pad:
            n = K.shape[0] + pad
            K2, D2 = np.zeros((n, n)), np.zeros((n, n))
            K2[pad:, pad:], D2[pad:, pad:] = K, D
            K, D = K2, D2
            tau_c = np.concatenate([np.zeros(pad), tau_c])
            Kv = np.concatenate([np.zeros(pad), Kv])
        return Held(K, D, tau_c, Kv, t)


class FlexibleJoints(RigidJoints):
    """Elastic joints (Spong): a motor with its reflected rotor inertia behind a torsional
    spring and a structural damper, per joint; the servo on the motor side.

    Args:
        stiffness: K_T per joint [N m/rad], a scalar or (n,) (default the stiffness model's
            `stiffness.DEFAULT_TORSIONAL`).
        rotor_inertia: the reflected rotor inertia B = N^2 J_m per joint [kg m^2], a scalar
            or (n,); None: `DEFAULT_GEAR_RATIO`^2 x `DEFAULT_MOTOR_INERTIA`.
        damping: D_T per joint [N m s/rad], a scalar or (n,), >= 0; None:
            2 `DEFAULT_JOINT_DAMPING_RATIO` sqrt(K_T B).
    """

    name = "flexible"
    section = "joints"

    def __init__(
        self,
        stiffness: ArrayLike = DEFAULT_TORSIONAL,
        rotor_inertia: ArrayLike | None = None,
        damping: ArrayLike | None = None,
    ) -> None:
        self._given = (stiffness, rotor_inertia, damping)

    def parameters(self) -> dict[str, object]:
        """The values it was made with, by argument name (None: the default; what identifies
        it in a set-up): stiffness [N m/rad], rotor_inertia [kg m^2], damping [N m s/rad]."""
        return dict(zip(("stiffness", "rotor_inertia", "damping"), self._given, strict=True))

    def attach(self, n: int, pad: int = 0) -> None:
        """Bind to an arm of n joints behind `pad` base coordinates: the per-joint values,
        checked, and the integrators' buffers."""
        stiffness, rotor_inertia, damping = self._given
        if rotor_inertia is None:
            rotor_inertia = DEFAULT_GEAR_RATIO**2 * DEFAULT_MOTOR_INERTIA
        self.extra = n
        self.stiffness = _per_joint(stiffness, "stiffness", n, "N m/rad")
        self.rotor_inertia = _per_joint(rotor_inertia, "rotor_inertia", n, "kg m^2")
        if damping is None:
            modal = np.sqrt(self.stiffness * self.rotor_inertia)  # [N m s/rad]
            damping = 2.0 * DEFAULT_JOINT_DAMPING_RATIO * modal
        self.damping = _per_joint(damping, "damping", n, "N m s/rad", zero=True)
        self.theta, self.theta_rate = np.zeros(n), np.zeros(n)
        m = pad + n  # the plant's own velocity coordinates
        size = m + n
        self._M, self._b, self._J = np.zeros((size, size)), np.zeros(size), np.zeros((6, size))
        self._M[m:, m:] = np.diag(self.rotor_inertia)
        self._springs = np.zeros((size, size))
        _couple(self._springs, slice(pad, m), slice(m, size), self.stiffness)

    @property
    def frequency(self) -> float:
        """The highest natural frequency of a joint's motor on its spring, sqrt(K_T / B)
        [rad/s] (the links, heavier, are slower)."""
        return float(np.sqrt(self.stiffness / self.rotor_inertia).max())

    def start(self, q: np.ndarray, v: np.ndarray) -> None:
        """Start with the motors where the links are, the springs relaxed."""
        n = self.extra
        self.theta, self.theta_rate = q[-n:].copy(), v[-n:].copy()

    def hold(self, command: JointCommand, t: float, pad: int = 0) -> Held:
        """The held terms over (base, links, motors): the servo on the motors, the springs'
        damping D_T between links and motors (implicit; the springs are `augment`'s)."""
        n = self.extra
        size = pad + 2 * n
        links, motors = slice(pad, pad + n), slice(pad + n, size)
        K, D = np.zeros((size, size)), np.zeros((size, size))
        tau_c, Kv = np.zeros(size), np.zeros(size)
        Kc, Dc = command.stiffness, command.damping
        K[motors, motors] = Kc
        D[motors, motors] = Dc
        tau_c[motors] = command.tau_ff + Kc @ command.q_ref + Dc @ command.v_ref
        Kv[motors] = Kc @ command.v_ref
        _couple(D, links, motors, self.damping)
        return Held(K, D, tau_c, Kv, t)

    def augment(
        self, x0: np.ndarray, v0: np.ndarray, terms: tuple
    ) -> tuple[np.ndarray, np.ndarray, tuple]:
        """The start and dynamics with the motors appended: M = diag(M, B), b = (b, 0),
        J = (J, 0) (the motors do not move the tool); the springs explicit."""
        M, b, J, p, R = terms
        m = M.shape[0]
        Ma, ba, Ja = self._M, self._b, self._J  # the motors' blocks stay as attach set them
        Ma[:m, :m] = M
        ba[:m] = b
        Ja[:, :m] = J
        x = np.concatenate([x0, self.theta])
        v = np.concatenate([v0, self.theta_rate])
        return x, v, (Ma, ba, Ja, p, R, self._springs)

    def split(self, x: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Keep the motors' end state; the plant's own coordinates (all but the motors')."""
        n = self.extra
        self.theta, self.theta_rate = x[-n:].copy(), v[-n:].copy()
        return x[:-n], v[:-n]

    def sensed(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """What the joint encoders read (`SENSED`): the motors' angle and rate."""
        return self.theta.copy(), self.theta_rate.copy()

    def columns(self, steps: int, n: int) -> Mapping[str, tuple]:
        """The "joints" section of a record of `steps` rows (`JointColumns`)."""
        return {"joints": JointColumns.zeros(steps, n)}

    def sections(self, q: np.ndarray, v: np.ndarray) -> Mapping[str, tuple]:
        """The "joints" section: the links' (q [rad], v [rad/s]) (copies)."""
        return {"joints": JointSample(q.copy(), v.copy())}

    def energy(self, q: np.ndarray) -> float:
        """The springs' elastic energy [J] at the links' angles q [rad]."""
        d = self.theta - q
        return float(0.5 * np.sum(self.stiffness * d * d))


def _couple(matrix: np.ndarray, links: slice, motors: slice, values: np.ndarray) -> None:
    """Add one spring (or damper) per joint between link and motor coordinates in place."""
    pair = np.diag(values)
    matrix[links, links] += pair
    matrix[motors, motors] += pair
    matrix[links, motors] -= pair
    matrix[motors, links] -= pair


def _per_joint(value: ArrayLike, name: str, n: int, unit: str, zero: bool = False) -> np.ndarray:
    """A scalar or (n,) of finite values > 0 (>= 0 if `zero`) as (n,) [unit]."""
    array = (
        np.broadcast_to(np.asarray(value, float), (n,)).copy()
        if np.ndim(value) == 0
        else (as_vector(value, name, n).copy())
    )
    bad = ~np.isfinite(array) | ((array < 0) if zero else (array <= 0))
    if bad.any():
        expected = ">= 0" if zero else "> 0"
        raise ConfigurationError(f"{name} = {array} {unit}; expected finite values {expected}")
    return array


def joint_model(joints: str | RigidJoints) -> RigidJoints:
    """A joint model from its name (`JOINT_MODELS`) or itself."""
    if isinstance(joints, RigidJoints):
        return joints
    if joints == "rigid":
        return RigidJoints()
    if joints == "flexible":
        return FlexibleJoints()
    raise ConfigurationError(
        f"joints = {joints!r}; expected one of {JOINT_MODELS} or a joint model"
    )
