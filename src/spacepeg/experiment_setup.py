"""An experiment's whole set-up, checked in one place, and the one builder that wires it.

`ExperimentSetup` holds everything that defines a run of Section 5.2 (the experiment, its
seed, the hole, the design, the controller's options, the task, the environment, the base, the
plant's settings); constructing one runs every check, so a set-up that exists can be built.
`build_assembly` turns it into the plant, controller, task and sensor of the closed loop
(`simulate.simulate_assembly`); `experiments.run_experiment` runs it, and `campaign.RunSpec`,
the study's arms and the command line are made of set-ups.
"""

from __future__ import annotations

import copy
import dataclasses
import json
from collections.abc import Callable, Hashable, Iterable
from dataclasses import KW_ONLY, dataclass
from typing import Any, NamedTuple, cast

import numpy as np
from numpy.typing import ArrayLike

from . import paper
from ._validate import as_vector, check_seed
from .arms import (
    ArmGains,
    arm_gains,
    arm_identity,
    arm_name,
    design_posture,
    is_paper_arm,
    place_task,
)
from .contact import Environment
from .control import (
    DisturbanceObserverImpedance,
    DisturbanceObserverParams,
    ImpedanceController,
    ImpedanceParams,
    ServoParams,
    SlidingModeImpedanceController,
    SlidingModeParams,
)
from .critic import CriticParams, ZeroSumCritic
from .errors import ConfigurationError
from .floating import SpacecraftBase
from .model import Arm, perturbed_arm
from .optimize import PSOSettings, StiffnessOptimum, optimize_stiffness
from .plant import (
    REGISTRY,
    AttitudeControl,
    FixedBasePlant,
    FreeFloatingPlant,
    Plant,
    RigidJoints,
    TargetBody,
)
from .scenarios import EXPERIMENTS, paper_arm, paper_optimum, resolve_hole_offset
from .sensor import ForceSensor
from .servo import Controller
from .stiffness import compliance
from .task import TaskSettings

__all__ = [
    "DESIGN_SOURCES",
    "JOINTS",
    "TARGETS",
    "Assembly",
    "ExperimentSetup",
    "build_assembly",
    "placed_environment",
]

JOINTS = REGISTRY["joints"].names
"""The arm's joints an experiment can run with, by name (`plant.REGISTRY`): rigid (the
paper's) or flexible (elastic joints with the servo on the motors, `plant.FlexibleJoints`)."""

TARGETS = REGISTRY["target"].names
"""What can carry the hole, by name (`plant.REGISTRY`): the world (the plate fixed in it,
under either base) or the bus (the plate on the arm's own spacecraft, a floating base only)."""

DESIGN_SOURCES = {1: "q_ini1", 2: "optimum", 3: "optimum"}
"""Where each experiment's posture and gains come from when its set-up gives no `design`:
"q_ini1" (`paper.Q_INI1` with K_C = `paper.KC_INITIAL`, 5000 N m/rad) or "optimum" (the
set-up's `optimum`, else `experiments.paper_optimum()`)."""


@dataclass(frozen=True, eq=False)
class ExperimentSetup:
    """Everything that defines one run of an experiment of Section 5.2, checked on construction.

    Frozen and picklable (dask ships it). Two set-ups are equal, and hash alike, when every
    field has the same value (settings objects and arrays compared by value), so a set-up is
    a dictionary key. `ExperimentSetup.paper` is the paper's set-up of an experiment.

    Attributes:
        experiment: 1 (disturbance-observer impedance), 2 (impedance) or 3 (sliding-mode
            impedance with zero-sum compensation), `experiments.EXPERIMENTS`.
        seed: draws the hole offset (unless given), the controller model's 5 % errors and the
            critic's initial weights, an integer >= 0; the same seed gives the same draws in
            all experiments.
        hole_offset: the true hole's offset from x_dst [m], (x, y) or (x, y, z), kept as a
            tuple of floats (z raises the plate above its nominal height, at most +-5 mm, the
            paper's uncertainty of x_dst); or a scenario of `experiments.SCENARIOS`: "seed" or
            None draws all three from `seed` (`experiments.draw_hole_offset`), "paper" is the
            paper's scenario (`experiments.paper_hole_offset`). Checked by
            `experiments.resolve_hole_offset` against the plate of `environment`.
        design: (q0 [rad], kc [N m/rad]), 7 floats each as tuples, overriding the
            experiment's posture and gains; None keeps its own (`DESIGN_SOURCES`). Experiment
            2 at (Q_INI1, K_C = 5000) isolates the stiffness optimisation from the controller.
        compensation: experiment 3 with (True) or without (False) the zero-sum term (the
            ablation); experiments 1 and 2 have none.
        sliding_mode: experiment 3's `control.SlidingModeParams` (gains K [N s/m], eta [N],
            Lambda [1/s], boundary layer epsilon [m/s]); None: the paper's, `paper.SMC`.
        task: the `task.TaskSettings` (forces [N], durations [s], distances [m], the reading
            of the transition); None: the defaults, the paper's reading "hold". Its
            nominal_surface_z, when None, becomes the environment's plate height before the
            offset (the plan does not know the offset's z).
        environment: the simulated peg, plate and contact law (`contact.Environment`:
            lengths [m], friction [-], restitution [-] at restitution_speed [m/s]); None:
            `Environment.default()`. The run places its hole at x_dst + hole_offset (centre
            and plate height).
        base: "fixed" (the paper's) or "floating": the arm on a free-floating bus
            (`plant.FreeFloatingPlant`), `experiments.BASES`.
        spacecraft: the floating base's bus (`floating.SpacecraftBase`: mass [kg], inertia
            [kg m^2], COM [m]); None: `SpacecraftBase()`, 500 kg. Only with base="floating".
        joints: the arm's joints: a part, `plant.RigidJoints()` (the paper's) or
            `plant.FlexibleJoints(stiffness=K_T [N m/rad], ...)` (elastic joints, the servo
            and the encoders on the motors), or its name, one of `JOINTS` ("rigid",
            "flexible": the part with its defaults, the stiffness model's K_T). A part with
            its name's defaults is stored as the name (the same set-up and `params_hash`).
        target: what carries the hole, one of `TARGETS`: "world" (the plate fixed in the
            world), "bus" (the plate on the arm's own bus, `plant.BusTarget`; a floating base
            only) or a `plant.TargetBody` (the plate on a second free body: mass [kg], inertia
            [kg m^2], centre of mass [m]); None (the default): "world" on the fixed base, "bus"
            on the floating one (`target_name`: "body" for a `TargetBody`).
        attitude_control: the bus's reaction-wheel attitude control
            (`plant.AttitudeControl`, gains [N m/rad, N m s/rad], limits [N m, N m s]), or None
            (the default): the bus floats free. A floating base only.
        substep_factor: the plant's contact sub-step bound omega_c h [-]; None: the plant's
            default, 0.075 (the plant checks the value when `build_assembly` makes it).
        min_substeps: a floor on the plant's sub-steps per 1 ms step [-]; None: the plant's,
            `plant.MIN_SUBSTEPS` (checked by the plant, as `substep_factor`).
        optimum: the posture [rad] and gains [N m/rad] of the experiments that run at the
            optimum (`DESIGN_SOURCES`) when `design` is None; None: `paper_optimum()`.
        gravity: run under 1 g along world -Z (9.81 m/s^2): the plant's arm and peg have
            weight and its base force carries it, and the controller's model knows the same
            gravity (it feeds its own g(q) forward). False (default): in orbit, the paper's
            stated set-up. Fixed base only (docs/paper-deviations.md, "The paper's base
            force and gravity").
        arm: the arm that runs the experiment, any serial `model.Arm` (docs/own-arm.md); None
            (or the paper's arm itself): the paper's. Its identity (`arms.arm_identity`: the
            URDF's SHA-256, tool frame and offset, locked joints) is part of the set-up's.
            Another arm's task is placed from its start posture (`arms.place_task`) and its
            controllers' settings follow it (`arms.arm_gains`).
        posture: the start posture [rad], n floats as a tuple: experiment 1 runs there with
            K_C = 5000 N m/rad, experiments 2 and 3 at the optimum the paper's swarm finds
            from it; the task is placed from the tool's pose there (`arms.place_task`). None:
            q_ini1 for the paper's arm, `arms.design_posture(arm)` for another.

    Raises:
        ConfigurationError: an unknown experiment, base, joints, target or attitude control;
            a bad seed; a spacecraft without the floating base; gravity that is not a bool,
            or on the floating base; a task, environment,
            spacecraft, sliding mode or optimum of the wrong type; a design that is not two
            vectors of 7 within the joint limits and with gains > 0; a hole offset that puts
            x_dst off the plate or out of the search's reach (`experiments.hole_offset_range`);
            an arm that is not an `Arm`, a posture outside its joint limits, a task the arm
            cannot reach or whose tool axis is not along the plate's normal
            (`arms.place_task`), or an optimum of another arm (both arms named).
    """

    experiment: int
    _: KW_ONLY
    seed: int = 0
    hole_offset: ArrayLike | str | None = None
    design: tuple[ArrayLike, ArrayLike] | None = None
    compensation: bool = True
    sliding_mode: SlidingModeParams | None = None
    task: TaskSettings | None = None
    environment: Environment | None = None
    base: str = "fixed"
    spacecraft: SpacecraftBase | None = None
    joints: str | RigidJoints = "rigid"
    target: str | TargetBody | None = None
    attitude_control: AttitudeControl | None = None
    substep_factor: float | None = None
    min_substeps: int | None = None
    optimum: StiffnessOptimum | None = None
    gravity: bool = False
    arm: Arm | None = None
    posture: ArrayLike | None = None

    def __post_init__(self) -> None:
        REGISTRY["base"].check(self.base)
        if self.spacecraft is not None and self.base != "floating":
            raise ConfigurationError(
                'a spacecraft is given but base = "fixed"; expected "floating"'
            )
        if not isinstance(self.experiment, Hashable) or self.experiment not in EXPERIMENTS:
            raise ConfigurationError(
                f"experiment {self.experiment!r} is unknown; expected one of 1, 2, 3"
            )
        _set(self, seed=check_seed(self.seed))
        _check_type(self.arm, Arm, "arm")
        if self.arm is not None and is_paper_arm(self.arm):
            _set(self, arm=None)  # the paper's arm is the default: the paper's set-ups' hashes
        if self.posture is not None:
            q = self.model_arm.check_q(self.posture, "posture", limits=True)
            _set(self, posture=tuple(q.tolist()))
        _check_type(self.task, TaskSettings, "task")
        _check_type(self.environment, Environment, "environment")
        _set(self, hole_offset=_checked_hole(self.hole_offset, self.seed, self.environment))
        _set(self, design=_checked_design(self.design, self.model_arm))
        _check_type(self.spacecraft, SpacecraftBase, "spacecraft")
        _check_type(self.sliding_mode, SlidingModeParams, "sliding_mode")
        _check_type(self.optimum, StiffnessOptimum, "optimum")
        if self.optimum is not None:
            _check_optimum_arm(self.optimum, self.arm)
        if self.own_task:  # placed from the arm's start posture: checked now
            guards = _DEFAULT_TASK if self.task is None else self.task
            placement = place_task(self.model_arm, self.start_posture,
                                   environment=self.environment,
                                   manipulability_ratio=guards.manipulability_ratio,
                                   reach_margin=guards.reach_margin)  # fmt: skip
            if self.design is not None:
                _check_design_pose(self.model_arm, self.design[0], placement.start)
        _set(self, joints=_checked_joints(self.joints, self.model_arm))
        if self.target is not None and not isinstance(self.target, TargetBody):
            REGISTRY["target"].check(self.target)
        if self.target_name in ("bus", "body") and self.base != "floating":
            raise ConfigurationError(
                f'target = "{self.target_name}" needs base = "floating"; the base is fixed'
            )
        if not isinstance(self.gravity, bool) or (self.gravity and self.base != "fixed"):
            raise ConfigurationError(
                f"gravity = {self.gravity!r} with base = {self.base!r}; expected True or False,"
                ' and True only on the "fixed" base (a free-floating system falls as a whole)'
            )
        _check_type(self.attitude_control, AttitudeControl, "attitude_control")
        if self.attitude_control is not None and self.base != "floating":
            raise ConfigurationError(
                'attitude_control is given but base = "fixed"; expected "floating"'
            )

    @classmethod
    def paper(cls, n: int, seed: int = 0, **changes: Any) -> ExperimentSetup:
        """The paper's set-up of experiment `n`: its controller and design (`DESIGN_SOURCES`)
        on the fixed base, the paper's scenario (hole_offset="paper") and every other field at
        its default (the paper's values); `changes` replace fields."""
        return cls(**{"experiment": n, "seed": seed, "hole_offset": "paper", **changes})

    @property
    def model_arm(self) -> Arm:
        """The arm the set-up runs: `arm`, else the paper's (shared: do not modify it)."""
        return paper_arm() if self.arm is None else self.arm

    @property
    def own_task(self) -> bool:
        """The task is placed from the arm's start posture (another arm, or a posture given),
        not the paper's x_dst."""
        return self.arm is not None or self.posture is not None

    @property
    def start_posture(self) -> np.ndarray:
        """The posture [rad] the task is placed from (experiment 1's, the optimum's start):
        `posture`, else q_ini1 for the paper's arm, `arms.design_posture(arm)` for another."""
        if self.posture is not None:
            return np.array(self.posture, float)
        if self.arm is None:
            return paper.Q_INI1.copy()
        return design_posture(self.arm)

    @property
    def joints_name(self) -> str:
        """The joints' name in `JOINTS` (a part's: its class's)."""
        if isinstance(self.joints, str):
            return self.joints
        return cast(str, REGISTRY["joints"].name_of(self.joints))

    @property
    def target_name(self) -> str:
        """The target the run uses: `target`, else "bus" on a floating base, "world" on the
        fixed one."""
        if isinstance(self.target, TargetBody):
            return "body"
        if self.target is not None:
            return self.target
        return "bus" if self.base == "floating" else "world"

    @property
    def transition(self) -> str:
        """The reading of the transition the run uses: its task's, "hold" without one."""
        return (self.task or _DEFAULT_TASK).transition

    def pinned_design(self, optimum: StiffnessOptimum) -> tuple[ArrayLike, ArrayLike] | None:
        """The design the set-up runs with, made explicit where it is an optimum's: `design`
        if given; else `optimum`'s posture [rad] and gains [N m/rad] as tuples if the
        experiment runs at the optimum (`DESIGN_SOURCES`); else None (Q_INI1 is a constant).
        Campaigns and the study pin their optimum so, and their `params_hash` covers it."""
        if self.design is not None or DESIGN_SOURCES[self.experiment] != "optimum":
            return self.design
        if self.own_task and self.optimum is None:
            optimum = arm_optimum(self.model_arm, self.start_posture)
        return tuple(float(x) for x in optimum.q), tuple(float(x) for x in optimum.kc)

    def changes(self) -> dict[str, Any]:
        """The fields other than `experiment` whose values differ from their defaults, as
        JSON-ready data: a settings object as a dict of its fields, arrays and tuples as
        lists."""
        out = {}
        for f in dataclasses.fields(self)[1:]:
            value = getattr(self, f.name)
            if value is not f.default and (plain := _plain(value)) != _plain(f.default):
                out[f.name] = plain
        return out

    def _identity(self) -> str:
        fields = {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self)}
        return json.dumps(fields, sort_keys=True, default=repr)

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return self._identity() == other._identity()

    def __hash__(self) -> int:
        return hash(self._identity())


_DEFAULT_TASK = TaskSettings()
"""The task of a set-up without one (read only, never run: `build_assembly` makes its own)."""


def _set(setup: ExperimentSetup, **values: Any) -> None:
    """Store checked, normalised values on the frozen set-up."""
    for name, value in values.items():
        object.__setattr__(setup, name, value)


def _check_type(value: object, kind: type, name: str) -> None:
    """ConfigurationError unless `value` is None or a `kind`."""
    if value is not None and not isinstance(value, kind):
        article = "an" if kind.__name__[0] in "AEIOU" else "a"
        raise ConfigurationError(f"{name} = {value!r}; expected {article} {kind.__name__}")


def _checked_joints(joints: object, arm: Arm) -> str | RigidJoints:
    """`joints` checked against `plant.REGISTRY`: a name as given; a registered part as its
    name if it has that name's defaults, else itself, its values checked on `arm`'s joints."""
    vocabulary = REGISTRY["joints"]
    if isinstance(joints, str):
        return vocabulary.check(joints)
    name = vocabulary.name_of(joints)
    if name is None:
        kinds = ", ".join(c.__name__ for c in vocabulary.parts.values())
        raise ConfigurationError(
            f"joints = {joints!r}; expected one of {vocabulary.names} or a part of {kinds}"
        )
    if vocabulary.parameters(joints) == vocabulary.parameters(vocabulary.parts[name]()):
        return name
    part = cast(RigidJoints, joints)
    copy.copy(part).attach(arm.n)  # checks its values per joint (ConfigurationError)
    return part


def _checked_hole(
    hole_offset: ArrayLike | str | None, seed: int, environment: Environment | None
) -> tuple[float, ...] | str | None:
    """`hole_offset` checked by `resolve_hole_offset`: a scenario as given, an offset [m] as
    a tuple of floats ((x, y) stays two)."""
    resolve_hole_offset(hole_offset, seed, environment)
    if hole_offset is None or isinstance(hole_offset, str):
        return hole_offset
    return tuple(np.asarray(hole_offset, float).tolist())


def _checked_design(design: object, arm: Arm) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
    """`design` checked: (q0 [rad] within `arm`'s joint limits, kc [N m/rad] > 0), n floats
    each, as tuples."""
    if design is None:
        return None
    try:
        parts: tuple[Any, ...] = tuple(cast(Iterable[Any], design))
    except TypeError:
        raise ConfigurationError(f"design = {design!r}; expected (q0, kc)") from None
    if len(parts) != 2:
        raise ConfigurationError(f"design has {len(parts)} parts; expected (q0, kc)")
    name = "design q0" if is_paper_arm(arm) else f"design q0 of {arm_name(arm)}"
    q0 = arm.check_q(parts[0], name, limits=True)
    kc = as_vector(parts[1], "design kc", arm.n)
    if np.any(kc <= 0):
        raise ConfigurationError(f"design kc = {kc} N m/rad; expected gains > 0")
    return tuple(q0.tolist()), tuple(kc.tolist())


DESIGN_POSE_TOLERANCE = 1.0e-3
"""How far a design's tool may start from the task's start [m] (the tool axis within
`arms.AXIS_TOLERANCE`): the optimiser keeps the pose to 1e-12."""


def _check_design_pose(arm: Arm, q: ArrayLike, start: np.ndarray) -> None:
    """ConfigurationError for a design whose tool does not start where the task does."""
    from .arms import AXIS_TOLERANCE

    pose = arm.tool_pose(q)
    gap = float(np.linalg.norm(pose.translation - start))
    angle = float(np.arccos(np.clip(-pose.rotation[2, 2], -1.0, 1.0)))
    if gap > DESIGN_POSE_TOLERANCE or angle > AXIS_TOLERANCE:
        raise ConfigurationError(
            f"ill-placed task: the design q0's tool starts {gap * 1e3:.1f} mm from the task's"
            f" start {np.round(start, 4).tolist()} m with its axis {np.rad2deg(angle):.2f} deg"
            f" off the plate's normal; expected within {DESIGN_POSE_TOLERANCE * 1e3:g} mm and"
            " 1 mrad of the start posture's tool (a posture on its self-motion)"
        )


def _check_optimum_arm(optimum: StiffnessOptimum, arm: Arm | None) -> None:
    """ConfigurationError, naming both arms, for an optimum found on another arm than `arm`
    (None: the paper's). An optimum without a recorded arm (written before optima recorded
    theirs) is taken for the paper's arm's."""
    recorded = optimum.arm
    if is_paper_arm(recorded) and arm is None:
        return
    if recorded is not None and arm is not None and recorded == arm_identity(arm):
        return
    raise ConfigurationError(
        f"the optimum belongs to {arm_name(recorded)}, but the set-up's arm is"
        f" {arm_name(arm)}; expected an optimum of the same arm (optimize_stiffness on it)"
    )


_OPTIMA: dict[tuple, StiffnessOptimum] = {}


def arm_optimum(arm: Arm, q0: ArrayLike, seed: int = 0) -> StiffnessOptimum:
    """The paper's swarm (Section 5.2: its bounds, swarm and null-space projection) run on
    `arm` from `q0` [rad], once per (arm, posture, seed) in a process; the paper's arm from
    q_ini1 is `experiments.paper_optimum`."""
    q = arm.check_q(q0, "q0", limits=True)
    if is_paper_arm(arm) and np.array_equal(q, paper.Q_INI1):
        return paper_optimum(seed)
    key = (json.dumps(arm_identity(arm), sort_keys=True), tuple(q.tolist()), int(seed))
    if key not in _OPTIMA:
        swarm = PSOSettings.paper()
        _OPTIMA[key] = optimize_stiffness(
            arm, q, kc_bounds=paper.KC_BOUNDS, pso=swarm, seed=seed, progress=False
        )
    return _OPTIMA[key]


def _later_at_default(f: dataclasses.Field, value: object) -> bool:
    """A field added after runs were hashed (`task.LATER`) that has its default."""
    return bool(f.metadata.get("omitted_at_default")) and _plain(value) == _plain(f.default)


def _plain(value: object) -> Any:
    """`value` as JSON-ready data: a dataclass as a dict of its init fields, arrays and tuples
    as lists, numpy scalars as Python numbers."""
    if value is None or isinstance(value, str | int | float):
        return value
    if isinstance(value, Arm):
        return arm_identity(value)
    if isinstance(value, RigidJoints):  # a registered joint part: its name and values
        vocabulary = REGISTRY["joints"]
        return {"name": vocabulary.name_of(value), **vocabulary.parameters(value)}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            f.name: _plain(getattr(value, f.name))
            for f in dataclasses.fields(value)
            if f.init and not _later_at_default(f, getattr(value, f.name))
        }
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


# --------------------------------------------------------------------------- the builder
class Assembly(NamedTuple):
    """A set-up wired for the closed loop (`simulate.simulate_assembly`).

    Attributes:
        plant: the simulated arm on its base, its plate's hole at x_dst + offset.
        controller: the experiment's controller, on the 5 %-off model of the arm.
        task: the `TaskSettings`, its nominal_surface_z filled in (the nominal plate's).
        sensor: the `ForceSensor`.
        critic: experiment 3's `ZeroSumCritic` when compensated, else None.
        q0: the initial posture [rad], (7,).
        kc: the joint gains [N m/rad], (7,).
        offset: the true hole offset from x_dst [m], (3,).
        scenario: where the offset came from: "paper", "seed" or "given".
    """

    plant: Plant
    controller: Controller
    task: TaskSettings
    sensor: ForceSensor
    critic: ZeroSumCritic | None
    q0: np.ndarray
    kc: np.ndarray
    offset: np.ndarray
    scenario: str


ControllerFactory = Callable[
    [Arm, np.ndarray, ExperimentSetup], tuple[Controller, ZeroSumCritic | None]
]
"""Makes an experiment's controller (and critic) from the model arm, the impedance stiffness
K_m [N/m; N m/rad] (6, 6) and the set-up."""


def _observer(model: Arm, stiffness: np.ndarray, setup: ExperimentSetup) -> tuple[Controller, None]:
    gains = _gains(model, setup)
    if gains is None:
        return DisturbanceObserverImpedance(model, stiffness), None
    params = DisturbanceObserverParams(servo=_servo(gains))
    return DisturbanceObserverImpedance(model, stiffness, params), None


def _impedance(
    model: Arm, stiffness: np.ndarray, setup: ExperimentSetup
) -> tuple[Controller, None]:
    gains = _gains(model, setup)
    if gains is None:
        return ImpedanceController(model, stiffness), None
    return ImpedanceController(model, stiffness, ImpedanceParams(servo=_servo(gains))), None


def _sliding_mode(
    model: Arm, stiffness: np.ndarray, setup: ExperimentSetup
) -> tuple[Controller, ZeroSumCritic | None]:
    gains = _gains(model, setup)
    params, critic_params = setup.sliding_mode, None
    if gains is not None:
        critic_params = CriticParams(force_scale=gains.force_scale)
        if params is None:
            params = SlidingModeParams(K=gains.K, eta=gains.eta, servo=_servo(gains))
    critic = ZeroSumCritic(critic_params, seed=setup.seed) if setup.compensation else None
    controller = SlidingModeImpedanceController(model, stiffness, params=params, critic=critic)
    return controller, critic


def _gains(model: Arm, setup: ExperimentSetup) -> ArmGains | None:
    """Another arm's controller settings (`arms.arm_gains` of the nominal arm at the run's
    start); None for the paper's arm, which keeps the paper's settings exactly."""
    if setup.arm is None:
        return None
    q0, _ = _posture_and_gains(setup)
    force = (setup.task or _DEFAULT_TASK).force
    return arm_gains(setup.arm, q0, force)


def _servo(gains: ArmGains) -> ServoParams:
    return ServoParams(null_stiffness=gains.null_stiffness, null_damping=gains.null_damping)


_CONTROLLERS: dict[int, ControllerFactory] = {1: _observer, 2: _impedance, 3: _sliding_mode}
"""Each experiment's controller (`experiments.EXPERIMENTS`)."""


def build_assembly(setup: ExperimentSetup) -> Assembly:
    """Wire `setup`: the plant, the experiment's controller, the task and the sensor.

    The impedance stiffness is K_m = C_A^-1 of the run's own posture and gains (Eq. 25); the
    controller's model is the arm with the paper's 5 % errors drawn from the seed. Nothing is
    tuned per experiment. Another arm's task is placed from its start posture
    (`arms.place_task`: the hole under the tool, the plate 130 mm below it) and its
    controllers' settings follow it (`arms.arm_gains`).

    Raises:
        ConfigurationError: a plant setting the plant refuses (`substep_factor`,
            `min_substeps`).
    """
    nominal = Environment.default() if setup.environment is None else setup.environment
    offset, scenario = resolve_hole_offset(setup.hole_offset, setup.seed, nominal)
    arm = setup.model_arm
    q0, kc = _posture_and_gains(setup)
    task = TaskSettings() if setup.task is None else setup.task
    x_dst = None
    if setup.own_task:
        placement = place_task(arm, setup.start_posture, environment=nominal, check=False)
        x_dst = placement.x_dst
        nominal = dataclasses.replace(
            nominal, hole=dataclasses.replace(nominal.hole, surface_z=placement.surface_z)
        )
        if np.array_equal(task.nominal_xy, paper.X_DST_POSITION[:2]):  # the plan's x_dst
            task = dataclasses.replace(task, nominal_xy=x_dst.copy())
    stiffness = compliance(arm, q0, kc).stiffness
    plant = _plant(setup, arm, placed_environment(nominal, offset, x_dst), q0)
    # the controller's model knows the plant's gravity (none in orbit: the shared arm itself)
    model = perturbed_arm(arm.with_gravity(setup.gravity), paper.MODEL_ERROR, seed=setup.seed)
    _knows_the_motors(model, plant)
    controller, critic = _CONTROLLERS[setup.experiment](model, stiffness, setup)
    if task.nominal_surface_z is None:  # the plan believes in the nominal plate
        task = dataclasses.replace(task, nominal_surface_z=nominal.hole.surface_z)
    return Assembly(plant, controller, task, ForceSensor(), critic, q0, kc, offset, scenario)


def _knows_the_motors(model: Arm, plant: Plant) -> None:
    """The controller's model holds the motors' reflected rotor inertia B of elastic joints as
    Pinocchio's armature (a datasheet value, without the links' 5 % error): a controller for a
    geared arm models its drives' inertia. Rigid joints: no armature, as the paper's."""
    joints = getattr(plant, "joints", None)
    rotor_inertia = getattr(joints, "rotor_inertia", None)
    if rotor_inertia is not None:
        model.model.armature = np.asarray(rotor_inertia, float).copy()


def _posture_and_gains(setup: ExperimentSetup) -> tuple[np.ndarray, np.ndarray]:
    """The run's q0 [rad] and kc [N m/rad], (n,) each: its design, else its experiment's own
    (another arm's, or a given posture's: the start posture with K_C = 5000 N m/rad, or the
    optimum from it)."""
    if setup.design is not None:
        return np.array(setup.design[0], float), np.array(setup.design[1], float)
    if not setup.own_task:
        if DESIGN_SOURCES[setup.experiment] == "q_ini1":
            return paper.Q_INI1.copy(), paper.KC_INITIAL.copy()
        opt = setup.optimum if setup.optimum is not None else paper_optimum()
        return np.asarray(opt.q, float), np.asarray(opt.kc, float)
    arm, start = setup.model_arm, setup.start_posture
    if DESIGN_SOURCES[setup.experiment] == "q_ini1":
        return start, np.full(arm.n, float(paper.KC_INITIAL[0]))
    opt = setup.optimum if setup.optimum is not None else arm_optimum(arm, start)
    return np.asarray(opt.q, float), np.asarray(opt.kc, float)


def _plant(setup: ExperimentSetup, arm: Arm, env: Environment, q0: np.ndarray) -> Plant:
    """The plant of the set-up's base, with its settings (the plant checks and names them)."""
    settings: dict[str, Any] = {}
    if setup.substep_factor is not None:
        settings["substep_factor"] = setup.substep_factor
    if setup.min_substeps is not None:
        settings["min_substeps"] = setup.min_substeps
    if setup.joints != "rigid":  # the default stays unsaid: the plants' own
        settings["joints"] = setup.joints
    if setup.gravity:
        settings["gravity"] = True
    if setup.base == "floating":
        return FreeFloatingPlant(arm, env, q0, spacecraft=setup.spacecraft,
                                 target=setup.target if isinstance(setup.target, TargetBody)
                                 else setup.target_name,
                                 attitude_control=setup.attitude_control, **settings)  # fmt: skip
    return FixedBasePlant(arm, env, q0, **settings)


def placed_environment(
    environment: Environment, offset: ArrayLike, x_dst: ArrayLike | None = None
) -> Environment:
    """`environment` with its hole at x_dst + offset[:2] and its plate offset[2] above its
    height (offset [m], (3,); x_dst [m], (2,): None, the paper's `paper.X_DST_POSITION`)."""
    offset = np.asarray(offset, float)
    centre = paper.X_DST_POSITION[:2] if x_dst is None else np.asarray(x_dst, float)
    hole = dataclasses.replace(
        environment.hole,
        center=(float(centre[0] + offset[0]), float(centre[1] + offset[1])),
        surface_z=environment.hole.surface_z + float(offset[2]),
    )
    return dataclasses.replace(environment, hole=hole)
