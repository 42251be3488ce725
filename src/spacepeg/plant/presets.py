"""The two plants of the paper's set-up and its free-floating variant, as presets of
`ComposedPlant`: the arguments they have always taken, the parts chosen for them."""

from __future__ import annotations

from typing import Any, cast

import pinocchio as pin
from numpy.typing import ArrayLike

from .._validate import no_other_keywords, take_fields
from ..contact import Environment
from ..errors import ConfigurationError
from ..floating import FloatingArm, SpacecraftBase
from ..model import Arm
from .bases import FixedBase, FloatingBase
from .composed import ComposedPlant
from .joints import RigidJoints
from .substeps import SubstepPolicy
from .targets import TargetBody, WorldTarget, target_part

__all__ = ["FixedBasePlant", "FreeFloatingPlant"]


class FixedBasePlant(ComposedPlant):
    """The paper's plant: the true arm bolted to a fixed base, its peg against the plate.

    Pinocchio dynamics of the true arm and peg (gravity off unless `gravity`), the contact
    wrench of `spacepeg.contact` as an external force on the tool, and the drive-level joint
    servo of `spacepeg.servo` evaluated at every integration step: `ComposedPlant` with a
    `FixedBase`, `RigidJoints` and a `WorldTarget`.

    Args:
        arm: the TRUE arm (the controller holds its own, perturbed, model).
        environment: peg, plate and hole; its hole centre is the TRUE hole position.
        q0: initial joint angles [rad], (n,), inside the joint limits.
        integrator: "frozen" (default) holds M, b and the tool Jacobian over each 1 ms step
            and takes its contact sub-steps compiled (`_plant_kernels.frozen_step`); "full"
            re-evaluates Pinocchio at every sub-step: the reference the tests compare with.
        dynamics: where the "frozen" integrator takes the arm's M, b, tool Jacobian and pose
            and base wrench: "compiled" (`_plant_kernels.chain_dynamics`; a control period
            runs as one compiled call, `advance`) or "pinocchio" (one Pinocchio evaluation per
            step: the reference). None: "compiled" for the "frozen" integrator on a serial
            chain of revolute joints, else "pinocchio".
        policy: the `SubstepPolicy` (None: its defaults).
        joints: "rigid" (the paper's), "flexible" (`FlexibleJoints()`: elastic joints, the
            servo on the motors) or a joint model.
        gravity: None (the arm's own: none in orbit), True (1 g along world -Z), False or a
            (3,) vector [m/s^2], world axes (`ComposedPlant`); `arm` is then the plant's copy
            under it, and the base wrench carries the arm's and peg's weight.
        **shorthands: fields of the `SubstepPolicy` replacing those of `policy`:
            substep_factor (the omega_c h bound [-]), max_substeps and min_substeps (sub-steps
            per step, at most and at least), energy_limit (the kinetic energy that counts as
            a blow-up [J]).
    """

    def __init__(
        self,
        arm: Arm,
        environment: Environment,
        q0: ArrayLike,
        *,
        integrator: str = "frozen",
        dynamics: str | None = None,
        policy: SubstepPolicy | None = None,
        joints: str | RigidJoints = "rigid",
        gravity: bool | ArrayLike | None = None,
        **shorthands: Any,
    ) -> None:
        target = WorldTarget(environment)
        policy = _policy(policy, shorthands)
        no_other_keywords("FixedBasePlant", shorthands, SubstepPolicy)
        super().__init__(arm, target, q0, base=FixedBase(), joints=joints, integrator=integrator,
                         dynamics=dynamics, policy=policy, gravity=gravity)  # fmt: skip
        self.arm = cast(FixedBase, self.base).arm  # `arm`, or its copy under `gravity`


class FreeFloatingPlant(ComposedPlant):
    """The arm on a free-floating spacecraft bus (`floating.SpacecraftBase`), its peg against
    the plate: the same contact, servo, sub-step rule and integrators as `FixedBasePlant`
    (`ComposedPlant` with a `FloatingBase`; the momentum kept exactly, `plant.bases`).

    `base_wrench` is the arm's wrench on the bus, the rate of the bus's own momentum (world
    axes, about the world origin), as `FixedBasePlant`'s.

    Args:
        arm: the TRUE arm, loaded from a URDF (`FloatingArm.from_arm`), or a `FloatingArm`
            (which carries its bus).
        environment: peg, plate and hole in the world frame (the TRUE hole).
        q0: initial joint angles [rad], (n,), inside the joint limits; all at rest.
        base: the `FloatingBase` (the plant steps a copy); None: the one the shorthands
            spacecraft, base_pose and attitude_control give.
        integrator, policy, joints: as `FixedBasePlant`'s (the "frozen" strategy in the
            base's tangent space at the step's start).
        target: "world" (the plate fixed in the world, the default here), "bus" (the plate
            on the bus, `targets.BusTarget`: `environment` then in the bus frame), a
            `targets.TargetBody` (the plate on a second free body, its frame the world's at
            the start; rigid joints only) or a target.
        dynamics: "compiled" (a control period as one compiled call,
            `_plant_kernels.floating_period`: rigid joints and the plate on the bus or in the
            world), "pinocchio" (Pinocchio each step: the reference) or None: "compiled"
            where it applies, else "pinocchio" (`ComposedPlant`).
        **shorthands: the `SubstepPolicy`'s fields, as `FixedBasePlant`'s; and the base's:
            spacecraft (the bus, default `SpacecraftBase()`: 500 kg, 1.2 m cube), base_pose
            (the bus frame's initial placement in the world, default: the world frame, where
            the fixed base stands) and attitude_control (`attitude.AttitudeControl`: reaction
            wheels; None: a free bus).
    """

    def __init__(
        self,
        arm: Arm | FloatingArm,
        environment: Environment,
        q0: ArrayLike,
        *,
        base: FloatingBase | None = None,
        integrator: str = "frozen",
        policy: SubstepPolicy | None = None,
        joints: str | RigidJoints = "rigid",
        target: str | WorldTarget | TargetBody = "world",
        dynamics: str | None = None,
        **shorthands: Any,
    ) -> None:
        target = target_part(target, environment)
        policy = _policy(policy, shorthands)
        base = _floating_base(base, shorthands)
        no_other_keywords("FreeFloatingPlant", shorthands, SubstepPolicy, extra=_BASE_KEYWORDS)
        super().__init__(arm, target, q0, base=base, joints=joints, integrator=integrator,
                         dynamics=dynamics, policy=policy)  # fmt: skip

    @property
    def _floating(self) -> FloatingBase:
        assert isinstance(self.base, FloatingBase)
        return self.base

    @property
    def arm(self) -> Arm | None:
        """The arm it was built from (None if given a `FloatingArm`)."""
        return self._floating.arm

    @property
    def farm(self) -> FloatingArm:
        """The floating arm: bus and arm as one Pinocchio model."""
        return self._floating.farm

    @property
    def spacecraft(self) -> SpacecraftBase:
        """The bus."""
        return self._floating.farm.base

    @property
    def base_pose(self) -> pin.SE3:
        """The bus frame's initial placement in the world."""
        return self._floating.pose


def _policy(policy: SubstepPolicy | None, shorthands: dict[str, Any]) -> SubstepPolicy:
    """`policy` (None: the defaults) with the shorthands that name its fields replaced."""
    if policy is not None and not isinstance(policy, SubstepPolicy):
        raise ConfigurationError(f"policy = {policy!r}; expected a SubstepPolicy or None")
    return take_fields(SubstepPolicy() if policy is None else policy, shorthands)


_BASE_KEYWORDS = ("spacecraft", "base_pose", "attitude_control")


def _floating_base(base: FloatingBase | None, shorthands: dict[str, Any]) -> FloatingBase:
    """`base`, or the `FloatingBase` of the shorthands spacecraft, base_pose and
    attitude_control (removed from `shorthands`)."""
    given = {k: shorthands.pop(k) for k in _BASE_KEYWORDS if k in shorthands}
    if base is None:
        return FloatingBase(
            given.get("spacecraft"), given.get("base_pose"), given.get("attitude_control")
        )
    if not isinstance(base, FloatingBase):
        raise ConfigurationError(f"base = {base!r}; expected a FloatingBase or None")
    if given:
        raise ConfigurationError(
            f"base = {base!r} is given together with {', '.join(sorted(given))}; expected one "
            "or the other (the keywords build a FloatingBase)"
        )
    return base
