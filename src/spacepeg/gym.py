"""The assembly as a Gymnasium environment: one step is one control period of the closed loop.

`PegInHoleEnv` steps the `simulate.ClosedLoop` of the assembly that
`experiment_setup.build_assembly` wires from an `ExperimentSetup`, on a fixed or a
free-floating base. Importing this module registers it as `ENV_ID`::

    import gymnasium
    import spacepeg.gym  # registers "spacepeg/PegInHole-v0"

    env = gymnasium.make("spacepeg/PegInHole-v0", experiment=3, base="floating")
    obs, info = env.reset(seed=7)  # the episode of ExperimentSetup(3, seed=7, ...)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

* Action (`ACTION_NAMES`, a Box in [-1, 1]^4): a = (a_k, a_d, a_x, a_y) sets, for the next
  control period, the impedance stiffness along the tool axis times 2^a_k and the modal
  damping ratio times 2^a_d (x0.5 ... x2 each), and shifts the plan's pose by
  (a_x, a_y) * `OFFSET_RANGE` (+-1 mm) along the tool's x and y axes (`ActionController`).
  The zero action leaves the controller exactly as the experiment builds it: the episode is
  `experiments.run_experiment`'s, bit for bit.
* Observation (a Dict, float64, `observation_space`): the force sensor's mean over the last
  period [N; N m], the tool's pose in the nominal hole's frame [m; rad], the phase
  (one-hot over `task.PHASES`), the joint state [rad; rad/s] and, on a floating base, the
  bus's attitude change [rad] and angular rate [rad/s].
* Reward (`RewardWeights`): insertion depth gained, minus the contact force above the
  sensor's range, minus the base's disturbance (the base force on a fixed base, the bus's
  angular rate on a floating one).
* The episode ends when the loop does (`AFTER_DONE` after the task's end, as in
  `run_experiment`): terminated for any end of the task (inserted, jammed, search exhausted,
  or a divergence of the simulation), truncated at the time limit.

gymnasium is the optional extra ``gym`` (``pip install "spacepeg[gym]"``); without it this
module raises `errors.MissingDependencyError` on import, and ``import spacepeg`` never
imports it. docs/gym.md describes the environment with its measured speed.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import pinocchio as pin

from . import paper
from ._validate import check_seed, nonnegative_scalar, positive_scalar
from .errors import ConfigurationError, MissingDependencyError, SimulationDiverged
from .experiment_setup import Assembly, ExperimentSetup, build_assembly
from .plant import PlantState, StepRecord
from .sensor import ForceSensor
from .servo import JointCommand, Observation, pose_error
from .simulate import ClosedLoop, SimulationLog, tool_in_plan_frame
from .task import PHASES, TaskSettings

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as err:  # the optional extra "gym"
    raise MissingDependencyError("spacepeg.gym", "gymnasium", "gym") from err

__all__ = [
    "ACTION_NAMES",
    "ENV_ID",
    "EXPERIMENT_CHOICES",
    "OFFSET_RANGE",
    "SCALE_RANGE",
    "ActionController",
    "PegInHoleEnv",
    "RewardWeights",
    "decode_action",
]

ENV_ID = "spacepeg/PegInHole-v0"
"""The id under which importing this module registers `PegInHoleEnv`."""

ACTION_NAMES = ("stiffness", "damping", "offset_x", "offset_y")
"""The action's entries, each in [-1, 1]: the log2 scale of the tool-axis stiffness and of
the damping ratio, and the plan's shift along the tool's x and y axes in `OFFSET_RANGE`."""

SCALE_RANGE = 2.0
"""The largest factor of the stiffness and damping actions [-]: a = +-1 scales by 2^+-1."""

OFFSET_RANGE = 1.0e-3
"""The largest shift of the plan's pose along each of the tool's x and y axes [m]."""

EXPERIMENT_CHOICES = (1, 2, 3, "impedance")
"""The controllers an environment runs: experiments 1-3 of Section 5.2, or "impedance",
experiment 2's impedance controller without its optimum (at `paper.Q_INI1` with
K_C = `paper.KC_INITIAL`, 5000 N m/rad)."""

_TASK_AXIS = 2  # tool z: the insertion direction
_Q_BOUND = 4.0 * math.pi  # [rad] the observation's joint-angle bound (wide: clipped beyond)
_V_BOUND = 50.0  # [rad/s] the observation's joint-rate bound
_POSITION_BOUND = 1.0  # [m] the observation's pose-error bound
_RATE_BOUND = 10.0  # [rad/s] the observation's bus-rate bound
_SETUP_FIELDS = tuple(
    f.name
    for f in dataclasses.fields(ExperimentSetup)
    if f.init and f.name not in ("experiment", "_", "seed", "hole_offset", "base")
)


@dataclass(frozen=True)
class RewardWeights:
    """The reward of one step (one control period, 10 ms)::

        r = depth (d_k+1 - d_k) - force max(0, f_peak - range) - base_force |F_base|
            - base_rate |omega_base|,

    d the tip's depth below the true plate surface [m], clipped to [0, the hole's insertion
    depth] (the sum over an episode telescopes to depth x the depth reached), f_peak the
    largest contact force |f| of any integration sub-step of the period [N] and range the
    sensor's force range [N], |F_base| the mean over the period of the arm's force on a fixed
    base [N], |omega_base| the mean of a floating bus's angular rate [rad/s] (each base term
    only on its own base). A simulation that diverges ends the episode with -diverged.

    The defaults weigh a full 20 mm insertion (+10) against the base disturbance of
    experiment 3 under the zero action (over an episode about -0.6 for seed 0 on either
    base, -6 for seed 3 on the fixed base) and make 10 N above the range in one period cost
    0.5.

    Attributes:
        depth: per metre of insertion depth gained [1/m].
        force: per newton above the sensor's force range, per step [1/N].
        base_force: per newton of the fixed base's force, per step [1/N].
        base_rate: per rad/s of the floating bus's angular rate, per step [s/rad].
        diverged: the penalty of a diverged simulation [-].
    """

    depth: float = 500.0
    force: float = 0.05
    base_force: float = 1.0e-3
    base_rate: float = 0.3
    diverged: float = 10.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            nonnegative_scalar(getattr(self, f.name), f"reward weight {f.name}")


def decode_action(action: object) -> tuple[float, float, np.ndarray]:
    """(stiffness factor [-], damping factor [-], plan shift along tool x, y [m] (2,)) of an
    action (4,), each entry clipped to [-1, 1]: factors 2^a_k and 2^a_d, shift
    (a_x, a_y) `OFFSET_RANGE`. The zero action is (1.0, 1.0, (0.0, 0.0)) exactly.

    Raises:
        ConfigurationError: not 4 numbers, or a NaN entry.
    """
    try:
        a = np.asarray(action, dtype=float)
    except (TypeError, ValueError):
        raise ConfigurationError(f"action = {action!r}; expected 4 numbers in [-1, 1]") from None
    if a.shape != (len(ACTION_NAMES),) or np.isnan(a).any():
        raise ConfigurationError(
            f"action = {action!r}; expected 4 numbers {ACTION_NAMES} in [-1, 1]"
        )
    a = np.clip(a, -1.0, 1.0)
    return (
        float(SCALE_RANGE ** a[0]),
        float(SCALE_RANGE ** a[1]),
        a[2:] * OFFSET_RANGE,
    )


class ActionController:
    """An experiment's controller with the environment's action applied before each call.

    The action (`decode_action`) scales the impedance stiffness K_m along the tool axis by
    s_k, as the congruence S K_m S with S = diag(1, 1, sqrt(s_k), 1, 1, 1) (so K_zz times
    s_k, its couplings times sqrt(s_k), K_m stays SPD), sets the modal damping ratio to s_d
    times the experiment's (`control.ServoParams.damping_ratio`: the controllers derive B_x
    from K_m and the ratio every period, so the damping along the axis follows both), and
    shifts the plan's pose X_d by the offset along its own x and y axes (the tool's, in
    any base frame). A factor of exactly 1 and a zero offset leave the controller's
    matrices and the plan untouched.

    Args:
        controller: a `control.TaskImpedance` (the controllers of all three experiments).

    Raises:
        ConfigurationError: a controller without a task stiffness and servo parameters.
    """

    def __init__(self, controller: Any) -> None:
        if not (hasattr(controller, "stiffness") and hasattr(controller, "servo")):
            raise ConfigurationError(
                f"{type(controller).__name__} has no impedance stiffness and servo to act "
                "on; expected a spacepeg.control.TaskImpedance"
            )
        self.controller = controller
        self.stiffness = controller.stiffness  # the experiment's K_m, (6, 6)
        self.servo = controller.servo  # the experiment's ServoParams
        self.offset = np.zeros(2)  # [m]
        self._action = (1.0, 1.0)

    def act(self, action: object) -> None:
        """Apply `action` (4,) from the next call on (`decode_action`)."""
        k, d, self.offset = decode_action(action)
        if (k, d) == self._action:
            return
        self._action = (k, d)
        inner = self.controller
        if k == 1.0:
            inner.stiffness = self.stiffness
        else:
            scale = np.ones(6)
            scale[_TASK_AXIS] = math.sqrt(k)
            inner.stiffness = scale[:, None] * self.stiffness * scale[None, :]
        ratio = self.servo.damping_ratio
        inner.servo = (
            self.servo if d == 1.0 else dataclasses.replace(self.servo, damping_ratio=ratio * d)
        )

    def reset(self, q0: np.ndarray) -> None:
        """Start a run at q0 [rad] (the controller's own reset)."""
        self.controller.reset(q0)

    def __call__(self, obs: Observation) -> JointCommand:
        """The controller's command for `obs`, its plan shifted by the offset."""
        if self.offset.any():
            ref = obs.reference
            shift = pin.SE3(np.eye(3), np.array([self.offset[0], self.offset[1], 0.0]))
            obs = dataclasses.replace(
                obs, reference=dataclasses.replace(ref, pose=ref.pose * shift)
            )
        command: JointCommand = self.controller(obs)
        return command


class PegInHoleEnv(gymnasium.Env[dict[str, Any], np.ndarray]):
    """The peg-in-hole assembly of Section 5.2, one control period (10 ms) per step.

    Each `reset` builds the episode's assembly from ``ExperimentSetup(experiment,
    seed=..., hole_offset=hole_offset, base=base, **setup)`` and starts its `ClosedLoop`;
    each `step` applies the action (`ActionController`) and runs one `ClosedLoop.step`.

    Action: Box [-1, 1]^4, float64, `ACTION_NAMES`: stiffness along the tool axis times
    2^a_k, damping ratio times 2^a_d, the plan shifted by (a_x, a_y) x 1 mm along the
    tool's x and y; held until the next step; entries beyond [-1, 1] are clipped.

    Observation: a Dict of float64 Boxes, each value clipped to its bounds:

    * "wrench": the force sensor's mean over the last period (what the controller reads
      next), environment on tool, tool frame [N; N m], (6,), within the sensor's range;
    * "pose_error": the tool in the nominal hole's frame (the plan's hole at x_dst, the
      orientation of `paper.X_RPY`, its z along the insertion), `servo.pose_error` of the
      hole to the tool: position [m] (z: depth below the nominal surface), rotation vector
      [rad], (6,), within +-1 m and +-pi;
    * "phase": one-hot over `task.PHASES`, (6,);
    * "q", "v": joint angles [rad] and rates [rad/s], (7,) each, within +-4 pi rad and
      +-50 rad/s;
    * on a floating base, "base_attitude": the bus's rotation since the episode's start,
      world axes, rotation vector [rad] (3,), within +-pi, and "base_rate": its angular rate
      in its own frame [rad/s] (3,), within +-10 rad/s.

    Reward: `RewardWeights`. The episode ends with the loop (`ClosedLoop.done`): terminated
    when the task ended (inserted, jammed, search exhausted, any other end the loop names,
    or "diverged": a `SimulationDiverged` of the plant), truncated at `time_limit`. ``info``
    holds "outcome", "phase", "t" [s], "depth" [m] and "reward_terms".

    Seeding: ``reset(seed=s)`` runs the set-up of seed s (its hole offset, the controller
    model's errors, the critic's weights); ``reset()`` draws the next seed from the
    environment's generator (`np_random`). The same seed gives the same episode, bit for bit.

    Args:
        experiment: one of `EXPERIMENT_CHOICES`: 1, 2, 3 or "impedance".
        base: "fixed" or "floating" (`experiments.BASES`).
        hole_offset: the true hole's offset from x_dst [m], (x, y) or (x, y, z), or a
            scenario, "seed" or None (drawn from the episode's seed) or "paper"
            (`ExperimentSetup.hole_offset`).
        transition: "hold" or "release" (`task.TaskSettings.transition`); None: the task's.
        sensor_range: the force sensor's range per force channel [N] (`ForceSensor`).
        time_limit: the longest episode [s]; None: the task's (25 s), as `run_experiment`.
        reward: the `RewardWeights`; None: the defaults.
        **setup: further fields of `ExperimentSetup` (spacecraft, compensation, task,
            environment, design, sliding_mode, substep_factor, min_substeps, optimum, ...).

    Raises:
        ConfigurationError: an unknown experiment or setup field, a bad value of any option
            (named by `ExperimentSetup` or here).
    """

    # gymnasium reads it from the class (gymnasium.make) and declares it so on its Env
    metadata = {"render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        experiment: int | str = 3,
        *,
        base: str = "fixed",
        hole_offset: Any = None,
        transition: str | None = None,
        sensor_range: float = paper.SENSOR_RANGE,
        time_limit: float | None = None,
        reward: RewardWeights | None = None,
        **setup: Any,
    ) -> None:
        unknown = sorted(set(setup) - set(_SETUP_FIELDS))
        if unknown:
            raise ConfigurationError(
                f"unknown option(s) {', '.join(map(repr, unknown))}; expected experiment, "
                "base, hole_offset, transition, sensor_range, time_limit, reward or a field "
                f"of ExperimentSetup: {', '.join(_SETUP_FIELDS)}"
            )
        if not isinstance(experiment, int | str) or experiment not in EXPERIMENT_CHOICES:
            raise ConfigurationError(
                f"experiment = {experiment!r}; expected one of {EXPERIMENT_CHOICES}"
            )
        if experiment == "impedance":
            setup.setdefault("design", (paper.Q_INI1, paper.KC_INITIAL))
        if transition is not None:
            task = setup.get("task") or TaskSettings()
            if not isinstance(task, TaskSettings):
                raise ConfigurationError(f"task = {task!r}; expected a TaskSettings")
            setup["task"] = dataclasses.replace(task, transition=transition)
        number = 2 if experiment == "impedance" else int(experiment)
        # every check of the set-up now, not at the first reset
        self.template = ExperimentSetup(number, hole_offset=hole_offset, base=base, **setup)
        self.sensor_range = positive_scalar(sensor_range, "sensor_range [N]")
        self.time_limit = (
            None if time_limit is None else positive_scalar(time_limit, "time_limit [s]")
        )
        if reward is not None and not isinstance(reward, RewardWeights):
            raise ConfigurationError(f"reward = {reward!r}; expected a RewardWeights")
        self.reward_weights = reward if reward is not None else RewardWeights()
        self.experiment = experiment
        self.floating = base == "floating"
        self.action_space = spaces.Box(-1.0, 1.0, (len(ACTION_NAMES),), np.float64)
        self._bounds = self._observation_bounds()
        self.observation_space = spaces.Dict(
            {key: spaces.Box(lo, hi, dtype=np.float64) for key, (lo, hi) in self._bounds.items()}
        )
        self.setup: ExperimentSetup | None = None  # the episode's, set by reset
        self.assembly: Assembly | None = None
        self.controller: ActionController | None = None
        self.loop: ClosedLoop | None = None
        self._ended = True

    # ------------------------------------------------------------------- spaces
    def _observation_bounds(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """(low, high) of each observation entry (the class docstring's bounds)."""
        limits = ForceSensor(force_range=self.sensor_range).limits  # [N; N m]
        pose = np.array([_POSITION_BOUND] * 3 + [math.pi] * 3)  # [m; rad]
        n = paper.Q_INI1.size  # the paper's arm, 7 joints
        high = {
            "wrench": limits,
            "pose_error": pose,
            "phase": np.ones(len(PHASES)),
            "q": np.full(n, _Q_BOUND),
            "v": np.full(n, _V_BOUND),
        }
        if self.floating:
            high |= {"base_attitude": np.full(3, math.pi), "base_rate": np.full(3, _RATE_BOUND)}
        low = {key: np.zeros_like(h) if key == "phase" else -h for key, h in high.items()}
        return {key: (low[key], high[key]) for key in high}

    # ------------------------------------------------------------------- the episode
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode: the set-up of `seed` (None: drawn from `np_random`).

        Args:
            seed: the episode's `ExperimentSetup.seed`, an integer >= 0; it also seeds
                `np_random`, from which later resets without a seed draw theirs.
            options: {"hole_offset": ...} replaces the hole offset for this episode.

        Returns:
            (observation, info).

        Raises:
            ConfigurationError: a bad seed, an unknown option or a hole offset the set-up
                refuses.
        """
        if seed is not None:  # before gymnasium's own check, which raises its own error
            seed = check_seed(seed)
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**31 - 1))
        changes: dict[str, Any] = {"seed": seed}
        for key, value in (options or {}).items():
            if key != "hole_offset":
                raise ConfigurationError(f"reset option {key!r} is unknown; expected hole_offset")
            changes[key] = value
        self.setup = setup = dataclasses.replace(self.template, **changes)
        self.assembly = a = build_assembly(setup)
        self.controller = controller = ActionController(a.controller)
        sensor = ForceSensor(force_range=self.sensor_range)
        t_end = a.task.time_limit if self.time_limit is None else self.time_limit
        self.loop = loop = ClosedLoop(a.plant, controller, a.task, sensor, t_end)
        state = loop.reset()
        hole = a.plant.environment.hole
        self._surface, self._full_depth = hole.surface_z, hole.insertion_depth
        nominal_z = a.task.nominal_surface_z
        self._hole = pin.SE3(
            pin.rpy.rpyToMatrix(paper.X_RPY),
            np.array([*a.task.nominal_xy, hole.surface_z if nominal_z is None else nominal_z]),
        )
        self._base0 = state.base.rotation.copy()
        self._depth = self._depth_of(state)
        self._ended = False
        return self._observe(state), self._info("running", {})

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """One control period under `action`: (observation, reward, terminated, truncated,
        info).

        Raises:
            ConfigurationError: no episode is running (call `reset`), or a bad action.
        """
        loop, controller = self.loop, self.controller
        if loop is None or controller is None or self._ended:
            raise ConfigurationError("no episode is running; call reset() first")
        controller.act(action)
        w = self.reward_weights
        try:
            state = loop.step()
        except SimulationDiverged:
            self._ended = True
            terms = {"diverged": -w.diverged}
            obs, info = self._observe(loop.state), self._info("diverged", terms)
            return obs, -w.diverged, True, False, info
        terms = self._reward_terms(state, loop.period())
        done = loop.done
        outcome = loop.outcome
        self._ended = done
        terminated = done and outcome != "time limit"
        truncated = done and outcome == "time limit"
        reward = float(sum(terms.values()))
        return self._observe(state), reward, terminated, truncated, self._info(outcome, terms)

    def log(self) -> SimulationLog:
        """The episode's `SimulationLog` so far (`ClosedLoop.log`): what
        `experiments.experiment_metrics` reads.

        Raises:
            ConfigurationError: before the first `reset`.
        """
        if self.loop is None:
            raise ConfigurationError("no episode yet; call reset() first")
        return self.loop.log()

    # ------------------------------------------------------------------- pieces
    def _tool(self, state: PlantState) -> pin.SE3:
        """The tool in the plate's frame: the world's, or the bus's where the plate is on the
        bus (`simulate.tool_in_plan_frame`), so that depth and pose error follow the plate."""
        return tool_in_plan_frame(state, cast(ClosedLoop, self.loop).frame)

    def _depth_of(self, state: PlantState) -> float:
        """The tip's depth below the true plate surface [m], clipped to [0, insertion depth],
        in the plate's frame (on a floating base the plate may move with the bus)."""
        depth = self._surface - float(self._tool(state).translation[2])
        return min(max(depth, 0.0), self._full_depth)

    def _reward_terms(self, state: PlantState, period: StepRecord) -> dict[str, float]:
        w = self.reward_weights
        depth = self._depth_of(state)
        gained, self._depth = depth - self._depth, depth
        peak = float(period.contact_peak.max()) if len(period.contact_peak) else 0.0
        terms = {
            "depth": w.depth * gained,
            "force": 0.0 - w.force * max(peak - self.sensor_range, 0.0),  # never -0.0
        }
        if self.floating:
            twist = period.sections["base"].twist  # type: ignore[attr-defined]
            rate = float(np.linalg.norm(twist[:, 3:], axis=1).mean()) if len(twist) else 0.0
            terms["base"] = -w.base_rate * rate
        else:
            forces = period.base_wrench[:, :3]
            force = float(np.linalg.norm(forces, axis=1).mean()) if len(forces) else 0.0
            terms["base"] = -w.base_force * force
        return terms

    def _observe(self, state: PlantState) -> dict[str, np.ndarray]:
        loop = cast(ClosedLoop, self.loop)  # set by reset
        bounds = self._bounds
        one_hot = np.zeros(len(PHASES))
        one_hot[PHASES.index(loop.supervisor.phase)] = 1.0
        obs = {
            "wrench": loop.sensor.peek(),
            "pose_error": pose_error(self._hole, self._tool(state)),
            "phase": one_hot,
            "q": state.q,
            "v": state.v,
        }
        if self.floating:
            base = state.base
            obs["base_attitude"] = pin.log3(base.rotation @ self._base0.T)
            obs["base_rate"] = state.base_twist[3:]
        return {key: np.clip(value, *bounds[key]).astype(np.float64) for key, value in obs.items()}

    def _info(self, outcome: str, terms: dict[str, float]) -> dict[str, Any]:
        loop = cast(ClosedLoop, self.loop)  # set by reset
        return {
            "outcome": outcome,
            "phase": loop.supervisor.phase,
            "t": loop.t,
            "depth": self._depth,
            "reward_terms": terms,
        }


if ENV_ID not in gymnasium.registry:  # a re-import (importlib.reload) registers once
    gymnasium.register(id=ENV_ID, entry_point="spacepeg.gym:PegInHoleEnv")
