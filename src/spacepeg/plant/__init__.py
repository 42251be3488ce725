"""The plant of the closed loop: the true arm, its peg and the plate, stepped 1 ms at a time.

A `Plant` is what the loop of `spacepeg.simulate` drives: ``reset(q0)`` once, then
``step(command, t, dt)`` every measurement step (or ``advance`` over a control period) with
the controller's held `JointCommand`; it returns a `PlantState`. A plant is assembled from
parts, one module each:

* `plant.state`: the `Plant` protocol, `PlantState` and the `StepRecord` (per-part sections);
* `plant.substeps`: the sub-step policy, one rule for both integrators (`SubstepPolicy`);
* `plant.integrators`: the "frozen" and the "full" (reference) integrator;
* `plant.bases`: the base, fixed (`FixedBase`) or floating on a bus (`FloatingBase`);
* `plant.joints`: the joint model (`RigidJoints`, `FlexibleJoints`: elastic joints);
* `plant.targets`: where the plate is (`WorldTarget`, `BusTarget`);
* `plant.attitude`: the bus's reaction-wheel attitude control (`AttitudeControl`);
* `plant.composed`: `ComposedPlant`, one plant from those parts;
* `plant.presets`: `FixedBasePlant` (the paper's) and `FreeFloatingPlant`;
* `plant.registry`: the parts' names a set-up speaks of (`REGISTRY`).

Divergence (NaN, inf, or kinetic energy above the policy's `energy_limit`) raises
`SimulationDiverged` with the time and the state. docs/loop.md shows how a new part plugs in.
"""

from .attitude import AttitudeControl, WheelColumns, WheelSample
from .bases import (
    BASES,
    BaseColumns,
    BaseSample,
    FixedBase,
    FloatingBase,
    MomentumColumns,
    MomentumSample,
)
from .composed import DYNAMICS, ComposedPlant
from .integrators import INTEGRATORS
from .joints import (
    JOINT_MODELS,
    SENSED,
    FlexibleJoints,
    Held,
    JointColumns,
    JointSample,
    RigidJoints,
    joint_model,
)
from .presets import FixedBasePlant, FreeFloatingPlant
from .registry import REGISTRY, Vocabulary
from .state import Plant, PlantState, StepRecord, StepwisePlant, record_steps
from .substeps import MIN_SUBSTEPS, SubstepPolicy
from .targets import (
    TARGETS,
    BusTarget,
    FreeBodyTarget,
    TargetBody,
    TargetSample,
    WorldTarget,
    target_part,
)

__all__ = [
    "BASES",
    "DYNAMICS",
    "INTEGRATORS",
    "JOINT_MODELS",
    "MIN_SUBSTEPS",
    "REGISTRY",
    "SENSED",
    "TARGETS",
    "AttitudeControl",
    "BaseColumns",
    "BaseSample",
    "BusTarget",
    "ComposedPlant",
    "FixedBase",
    "FixedBasePlant",
    "FlexibleJoints",
    "FloatingBase",
    "FreeBodyTarget",
    "FreeFloatingPlant",
    "Held",
    "JointColumns",
    "JointSample",
    "MomentumColumns",
    "MomentumSample",
    "Plant",
    "PlantState",
    "RigidJoints",
    "StepRecord",
    "StepwisePlant",
    "SubstepPolicy",
    "TargetBody",
    "TargetSample",
    "Vocabulary",
    "WheelColumns",
    "WheelSample",
    "WorldTarget",
    "joint_model",
    "record_steps",
    "target_part",
]
