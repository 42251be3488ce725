"""The closed loop of Section 5: the multi-rate loop that joins plant, sensor, task and controller.

Every measurement step (1 ms, the sensor's period) the `Plant` advances under the held
`JointCommand` and the `ForceSensor` samples its contact wrench; every control period (10 ms,
`TaskSettings.control_dt`) the `Supervisor` turns the measured tool pose and the sensor's mean
over the period into a `Reference`, and the controller turns the `Observation` into the next
command (zero-order hold). The parts, one file each:

* `spacepeg.plant`: `FixedBasePlant` and `FreeFloatingPlant` (the physics, its integrators
  and their settings);
* `spacepeg.sensor`: `ForceSensor` (range per channel, averaging, sample rate);
* `spacepeg.task`: `Supervisor` and `TaskSettings` (phases, guarded move, press and release);
* `spacepeg.servo`: the controller interface and the joint servo law.

On a floating base (`FreeFloatingPlant`) the supervisor plans in the world, where the plate
is, and the controller, whose model of the arm stands on its base, receives the plan's pose
in the base frame, measured at the control rate (the bus's navigation: attitude and position
known, as a space manipulator's controller knows them); the twist, acceleration and force of
the plan are in the tool frame and pass unchanged.

`ClosedLoop` is that loop one control period at a time (``reset()``, ``step()``, ``done``,
``outcome``, ``log()``, ``period()``): what a learning environment steps (`spacepeg.gym`);
`simulate_assembly` runs it to the end. The run ends at `t_end` (default
`TaskSettings.time_limit`), or `AFTER_DONE` (0.5 s) after the task is done (`RunEnd`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import cast

import numpy as np
import pinocchio as pin

from ._validate import positive_scalar
from .contact import Environment
from .errors import ConfigurationError
from .plant import (
    BaseColumns,
    JointColumns,
    MomentumColumns,
    Plant,
    PlantState,
    StepRecord,
    WheelColumns,
)
from .sensor import ForceSensor
from .servo import Controller, Observation, Reference
from .task import Supervisor, TaskSettings

__all__ = [
    "AFTER_DONE",
    "MANIPULABILITY_LIMIT",
    "MANIPULABILITY_RATIO",
    "OUTCOMES",
    "REACH_MARGIN",
    "ClosedLoop",
    "ReachGuard",
    "RunEnd",
    "SimulationLog",
    "plan_in_base_frame",
    "simulate_assembly",
    "tool_in_plan_frame",
]

AFTER_DONE = 0.5
"""How long the run goes on after the task is done (inserted, jammed or the search exhausted)
[s]: the settling after the last event stays in the log."""

OUTCOMES = (
    "running", "inserted", "jammed", "search exhausted", "unreachable", "singular", "time limit",
)  # fmt: skip
"""What `ClosedLoop.outcome` names: still running; the task's three ends; the arm losing the
target (`ReachGuard`: out of reach, or near a singularity); or t_end reached."""

MANIPULABILITY_LIMIT = 0.2
"""The paper's arm's singularity limit: the manipulability sqrt(det(J J^T)) of the tool
Jacobian (LOCAL, 6 x 7) below which a run of the paper's arm ends "singular", about half the
working posture's (0.376 at q_ini1 and at the optimum). On the free bus with the plate in the
world (experiment 2, paper's scenario) it falls from 0.34-0.42 during the assembly to 0.19 at
14.0 s, as the elbow straightens, before the state diverges at 14.25 s (docs/floating.md).
Any arm's limit is `MANIPULABILITY_RATIO` of its start posture's manipulability."""

PAPER_START_MANIPULABILITY = 0.3763105900230193
"""The paper's arm's manipulability at q_ini1 [-] (`arms.manipulability`)."""

MANIPULABILITY_RATIO = MANIPULABILITY_LIMIT / PAPER_START_MANIPULABILITY
"""The guard's singularity limit relative to the run's start posture [-] (0.5315): a run
ends "singular" when the manipulability falls below this fraction of the start's, which is
`MANIPULABILITY_LIMIT` = 0.2 for the paper's arm at q_ini1 (0.20005 at the optimum). An
absolute limit would not carry to another arm: sqrt(det(J J^T)) scales with the cube of its
length (xarm7 and Panda reach 0.06-0.09 at their design postures)."""

REACH_MARGIN = 0.95
"""The fraction of the arm's reach (the sum of its joint offsets from the shoulder to the
tool, 1.61 m for the paper's arm) beyond which a planned tool position is "unreachable"."""

_SECTION_COLUMNS: dict[str, type] = {
    "base": BaseColumns,
    "joints": JointColumns,
    "momentum": MomentumColumns,
    "wheels": WheelColumns,
    "target": BaseColumns,
}
"""The columns type of each part section a log may carry (`SimulationLog.sections`)."""


@dataclass(frozen=True)
class SimulationLog:
    """Everything sampled at the measurement rate (N samples).

    Sample k holds the plant's state at the end of the step that starts at t[k].

    Attributes:
        t: time [s], (N,).
        q, v: joint angles [rad] and velocities [rad/s], (N, n).
        tool_position: tool origin in the world [m], (N, 3).
        tool_rotation: tool orientation in the world, (N, 3, 3).
        plan_position: the reference position X_d [m], (N, 3).
        contact_wrench: environment on peg, world axes, about the tool origin [N; N m], (N, 6).
        base_wrench: the arm's wrench on its base (`Arm.base_wrench`) [N; N m], (N, 6).
        phase: phase names, (N,).
        substeps: plant sub-steps taken in each measurement step, (N,).
        internals: the controller's logged internals, each (N, ...) (held between calls).
        hole_found_time: [s] or None. inserted: the peg reached its insertion depth.
        search_exhausted: the spiral ended without finding the hole.
        environment: the simulated peg and plate.
        jammed: the run ended on a jam after the task's last retry.
        jam_retries: insertions restarted after a jam (`TaskSettings.jam_retries` at most).
        contact_impulse: the contact's impulse on the peg in each step, world axes, about
            the world origin [N s; N m s], (N, 6).
        contact_peak: the largest contact force |f| of any integration sub-step of each step
            [N], (N,): the instant value beside `contact_wrench`'s 1 ms mean.
        contact_surfaces: the hole's surfaces in contact at that sub-step of each step, a bit
            set of `contact.SURFACES` (face, corner, chamfer, entry edge, bore; two bits: a
            two-point wedge), (N,) int, 0 without contact; `contact.surface_name` names one.
            None in a log written before it was recorded.
        sections: the plant's part sections by name (`plant.StepRecord.sections`), e.g.
            ``"base"``: a floating base's columns; flat as ``<section>_<field>``
            (`section_arrays`). The properties below read them.
        base_position, base_rotation, base_twist: a floating base's origin in the world [m]
            (N, 3), orientation (N, 3, 3) and twist in its own frame [m/s; rad/s] (N, 6);
            None for a fixed base.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tool_position: np.ndarray
    tool_rotation: np.ndarray
    plan_position: np.ndarray
    contact_wrench: np.ndarray
    base_wrench: np.ndarray
    phase: np.ndarray
    substeps: np.ndarray
    internals: dict
    hole_found_time: float | None
    inserted: bool
    search_exhausted: bool
    environment: Environment | None = None
    jammed: bool = False
    jam_retries: int = 0
    contact_impulse: np.ndarray | None = None
    contact_peak: np.ndarray | None = None
    sections: Mapping[str, tuple] = field(default_factory=dict)
    outcome: str = ""
    contact_surfaces: np.ndarray | None = None

    @property
    def base_position(self) -> np.ndarray | None:
        """A floating base's origin in the world [m], (N, 3); None for a fixed base."""
        base = self.sections.get("base")
        return None if base is None else base.position  # type: ignore[attr-defined]

    @property
    def base_rotation(self) -> np.ndarray | None:
        """A floating base's orientation in the world, (N, 3, 3); None for a fixed base."""
        base = self.sections.get("base")
        return None if base is None else base.rotation  # type: ignore[attr-defined]

    @property
    def base_twist(self) -> np.ndarray | None:
        """A floating base's twist in its own frame [m/s; rad/s], (N, 6); None if fixed."""
        base = self.sections.get("base")
        return None if base is None else base.twist  # type: ignore[attr-defined]

    def section_arrays(self) -> dict[str, np.ndarray]:
        """The sections' columns flat, keyed ``<section>_<field>`` (e.g. "base_twist")."""
        return {
            f"{name}_{key}": value
            for name, columns in self.sections.items()
            for key, value in columns._asdict().items()  # type: ignore[attr-defined]
        }

    @staticmethod
    def sections_from(arrays: Mapping[str, np.ndarray]) -> dict[str, tuple]:
        """The sections back from their flat columns (`section_arrays`); a section with any
        column missing is left out."""
        out = {}
        for name, columns in _SECTION_COLUMNS.items():
            keys = [f"{name}_{key}" for key in columns._fields]  # type: ignore[attr-defined]
            if all(key in arrays for key in keys):
                out[name] = columns(*(np.asarray(arrays[key]) for key in keys))
        return out

    @property
    def floating(self) -> bool:
        """The base moved freely (its motion is logged)."""
        return self.base_position is not None

    def phase_mask(self, *names: str) -> np.ndarray:
        """Boolean mask of the samples in any of the named phases."""
        return np.isin(self.phase, names)


def plan_in_base_frame(reference: Reference, state: PlantState, frame: str = "world") -> Reference:
    """The plan as a controller on a floating base takes it: its pose in the base frame.

    The supervisor plans in the target's frame, where the plate is (`frame`: its
    `targets.WorldTarget.frame`); the controller's model of the arm stands on its base, so
    with the plate in the world it receives the plan's pose in the base frame at the control
    rate (the bus's navigation: attitude and position known); with the plate on the bus the
    plan is in the base frame already. The twist, acceleration and force are in the tool frame
    and pass unchanged. On a fixed base the plan passes as it is.
    """
    if frame == "bus" or not state.sections.get("base"):
        return reference
    if frame == "body":  # planned on the free target body: into the world, then the base
        return replace(reference, pose=state.base.actInv(_body(state).act(reference.pose)))
    return replace(reference, pose=state.base.actInv(reference.pose))


def tool_in_plan_frame(state: PlantState, frame: str = "world") -> pin.SE3:
    """The measured tool placement in the frame the supervisor plans in (the target's)."""
    if frame == "body":
        return _body(state).actInv(state.tool)
    return state.base.actInv(state.tool) if frame == "bus" else state.tool


def _body(state: PlantState) -> pin.SE3:
    """A free target body's placement in the world (its "target" section)."""
    sample = state.sections["target"]
    return pin.SE3(sample.rotation, sample.position)  # type: ignore[attr-defined]


class ReachGuard:
    """Ends a run whose arm is losing the target: near a singularity (manipulability below
    its limit) or asked to reach beyond `reach_margin` of its reach.

    Args:
        plant: the plant (its Pinocchio model, tool frame and configuration are read; its
            data are not touched), at its start posture.
        manipulability_limit: an absolute limit [-]; None (default): `manipulability_ratio`
            of the manipulability at the plant's present (start) configuration.
        reach_margin: the fraction of the arm's reach a plan may ask for [-].
        manipulability_ratio: the relative limit [-] (default `MANIPULABILITY_RATIO`).
    """

    def __init__(
        self,
        plant: Plant,
        manipulability_limit: float | None = None,
        reach_margin: float = REACH_MARGIN,
        *,
        manipulability_ratio: float = MANIPULABILITY_RATIO,
    ) -> None:
        self.model = getattr(plant, "model", None)
        self.margin = reach_margin
        self.limit = manipulability_limit
        if self.model is None:  # a plant of one's own: not guarded
            return
        self.data = self.model.createData()
        self.tool_id, self.n = plant.tool_id, plant.n  # type: ignore[attr-defined]
        self.pad = getattr(getattr(plant, "base", None), "pad", self.model.nv - self.n)
        model, first = self.model, 2 if plant.floating else 1  # the arm's first joint
        last = first + self.n  # the arm's joints: first .. last - 1
        offsets = [model.jointPlacements[i].translation for i in range(first + 1, last)]
        offsets.append(model.frames[self.tool_id].placement.translation)
        self.reach = float(sum(np.linalg.norm(o) for o in offsets))
        self.shoulder = first
        if self.limit is None:
            self.start = self._manipulability(plant)
            self.limit = manipulability_ratio * self.start

    def _manipulability(self, plant: Plant) -> float:
        """sqrt(det(J J^T)) of the arm's tool Jacobian at the plant's configuration."""
        q = plant.configuration()[0]  # type: ignore[attr-defined]
        J = pin.computeFrameJacobian(self.model, self.data, q, self.tool_id, pin.LOCAL)
        J = J[:, self.pad : self.pad + self.n]
        return math.sqrt(max(np.linalg.det(J @ J.T), 0.0))

    def check(self, plant: Plant, plan: pin.SE3) -> str | None:
        """ "singular", "unreachable" or None for the plant's configuration now and the
        planned tool placement `plan` (world)."""
        if self.model is None:
            return None
        if self._manipulability(plant) < cast(float, self.limit):
            return "singular"
        shoulder = self.data.oMi[self.shoulder].translation  # placed by the Jacobian's pass
        if np.linalg.norm(plan.translation - shoulder) > self.margin * self.reach:
            return "unreachable"
        return None


@dataclass(frozen=True)
class RunEnd:
    """When a run ends: `after_done` [s] after the task is done, or at `steps` steps.

    `last(k, count, t_done, dt)` is the number of steps the log keeps if the run ends inside
    the control period of steps k ... k + count - 1 (None: it goes on).
    """

    steps: int
    after_done: float = AFTER_DONE

    def last(self, k: int, count: int, t_done: float | None, dt: float) -> int | None:
        """The log's length if the run ends in this period, else None."""
        if t_done is not None:
            ends = [j for j in range(k, k + count) if j * dt - t_done > self.after_done]
            if ends:
                return ends[0] + 1
        return self.steps if k + count >= self.steps else None


class ClosedLoop:
    """The closed loop of one assembly, one control period at a time.

    ``reset()`` starts the run (the plant at its `q0`, the controller, the sensor and the
    supervisor reset); each ``step()`` runs one control period: the sensor's mean and the
    tool pose to the supervisor, its reference (in the base frame on a floating base,
    `plan_in_base_frame`) to the controller, the command held over the period's plant steps.
    ``done`` says the run has ended (`RunEnd`), ``outcome`` why, ``log()`` gives the
    `SimulationLog` so far and ``period()`` the plant's rows of the last period.

    Args:
        plant: the physics, a `Plant` (e.g. `FixedBasePlant`; a plant of one's own that only
            steps subclasses `plant.StepwisePlant`); its environment's hole is the TRUE hole.
        controller: called every `task.control_dt` with an `Observation`.
        task: the phases' settings (default `TaskSettings()`).
        sensor: the force sensor (default `ForceSensor()`); its sample period is the plant's
            step and must divide `task.control_dt`.
        t_end: the longest simulated time [s]; None: `task.time_limit`.

    Raises:
        ConfigurationError: t_end not positive, or control_dt not a whole multiple of the
            sensor's period.
    """

    def __init__(
        self,
        plant: Plant,
        controller: Controller,
        task: TaskSettings | None = None,
        sensor: ForceSensor | None = None,
        t_end: float | None = None,
    ) -> None:
        self.task = task = TaskSettings() if task is None else task
        self.sensor = sensor = ForceSensor() if sensor is None else sensor
        t_end = positive_scalar(task.time_limit if t_end is None else t_end, "t_end")
        dt, control_dt = sensor.dt, task.control_dt
        ratio = control_dt / dt
        if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
            raise ConfigurationError(
                f"control_dt {control_dt} s must be a whole multiple of the sensor period {dt} s"
            )
        self.plant, self.controller = plant, controller
        self.dt, self.per_control = dt, round(ratio)
        self.end = RunEnd(round(t_end / dt))
        self._state: PlantState | None = None
        self._last: int | None = None
        self._lost: str | None = None
        self.k = 0
        self.frame = "world"

    def reset(self) -> PlantState:
        """Start the run; the plant's state at t = 0."""
        plant = self.plant
        self._record = plant.record(self.end.steps)
        # per command: (first step, internals, plan position, phase), spread at the end
        self._issued: list[tuple[int, dict, np.ndarray, str]] = []
        state = self._state = plant.reset()
        self.frame = getattr(getattr(plant, "target", None), "frame", "world")
        start = tool_in_plan_frame(state, self.frame)
        self.supervisor = Supervisor(self.task, plant.environment.hole, start)
        self.controller.reset(state.q.copy())
        self.sensor.reset()
        task = self.task
        ratio = (
            MANIPULABILITY_RATIO if task.manipulability_ratio is None else task.manipulability_ratio
        )
        margin = REACH_MARGIN if task.reach_margin is None else task.reach_margin
        self.guard = ReachGuard(plant, reach_margin=margin, manipulability_ratio=ratio)
        self.k, self._last, self._lost = 0, None, None
        return state

    @property
    def t(self) -> float:
        """The simulated time [s] (the start of the next control period)."""
        return self.k * self.dt

    @property
    def state(self) -> PlantState:
        """The plant's state after the last step."""
        if self._state is None:
            raise ConfigurationError("the loop is not started; call reset() first")
        return self._state

    @property
    def done(self) -> bool:
        """The run has ended (`RunEnd`): no further `step`."""
        return self._last is not None

    @property
    def outcome(self) -> str:
        """One of `OUTCOMES`: "running", or why the run ended."""
        sup = self.supervisor
        if sup.inserted:
            return "inserted"
        if sup.jammed:
            return "jammed"
        if sup.search_exhausted:
            return "search exhausted"
        if self._lost is not None:
            return self._lost
        return "time limit" if self.done else "running"

    def step(self) -> PlantState:
        """One control period: observe, command, and advance the plant over its steps.

        Raises:
            ConfigurationError: the loop is not started, or the run has ended.
            SimulationDiverged: from the plant (NaN, inf or kinetic energy above its limit).
        """
        state, k, dt = self.state, self.k, self.dt
        if self._last is not None:
            raise ConfigurationError(f"the run ended at t = {self._last * dt:.3f} s")
        sensor, supervisor = self.sensor, self.supervisor
        t = k * dt
        mean = sensor.read()
        tool = tool_in_plan_frame(state, self.frame)
        ref = supervisor.update(t, tool, tool.rotation @ mean[:3])
        plan = ref.pose  # in the world
        if self.frame == "bus":
            plan = state.base.act(ref.pose)
        elif self.frame == "body":
            plan = _body(state).act(ref.pose)
        plan_position = plan.translation.copy()  # kept until the end: not a view of the plan
        ref = plan_in_base_frame(ref, state, self.frame)
        # `saturated` is the sensor's last period's array, replaced (never changed) by each read
        obs = Observation(t, state.q.copy(), state.v.copy(), mean, ref, self.task.control_dt,
                          sensor.saturated)  # fmt: skip
        cmd = self.controller(obs)
        count = min(self.per_control, self.end.steps - k)
        state = self._state = self.plant.advance(cmd, k, dt, count, self._record, sensor)
        self._issued.append((k, cmd.internals, plan_position, supervisor.phase))
        t_done = supervisor.t_done if supervisor.phase == "done" else None
        self._last = self.end.last(k, count, t_done, dt)
        self.k = k + count
        lost = self.guard.check(self.plant, plan) if self._last is None else None
        if lost is not None:  # the arm is losing the target: the run ends here, named
            self._lost, self._last = lost, self.k
        return state

    def period(self) -> StepRecord:
        """The plant's rows of the last control period (views into the record, up to the
        run's end once `done`; none before the first `step`): what a learning environment
        reads after each `step` without building the whole `log`."""
        record = self._record
        if not self._issued:
            return record.rows(0)
        stop = self.k if self._last is None else self._last
        return record.rows(stop, self._issued[-1][0])

    def log(self) -> SimulationLog:
        """The `SimulationLog` of the run so far (up to its end once `done`)."""
        last = self.k if self._last is None else self._last
        issued = self._issued
        rec = self._record.rows(last)
        # the controller's internals, the plan and the phase are held between control steps:
        # each command's over its steps
        counts = np.diff([k0 for k0, *_ in issued] + [last])
        plan_positions = np.repeat(np.reshape([pd for *_, pd, _ in issued], (-1, 3)), counts,
                                   axis=0)  # fmt: skip
        phases = np.repeat(np.array([phase for *_, phase in issued], dtype=str), counts)
        keys = dict.fromkeys(key for _, held, *_ in issued for key in held)  # first-seen order
        packed = {}
        for key in keys:
            values = [held.get(key) for _, held, *_ in issued]
            filled = [np.nan if x is None else x for x in values]
            try:
                column = np.asarray(filled, dtype=float)
            except (TypeError, ValueError):
                column = np.asarray(filled, dtype=object)
            packed[key] = np.repeat(column, counts, axis=0)
        sup = self.supervisor
        return SimulationLog(
            t=np.arange(last) * self.dt,
            q=rec.q,
            v=rec.v,
            tool_position=rec.tool_position,
            tool_rotation=rec.tool_rotation,
            plan_position=plan_positions,
            contact_wrench=rec.contact_wrench,
            base_wrench=rec.base_wrench,
            phase=phases,
            substeps=rec.substeps,
            internals=packed,
            hole_found_time=sup.hole_found_time,
            inserted=sup.inserted,
            search_exhausted=sup.search_exhausted,
            environment=self.plant.environment,
            jammed=sup.jammed,
            jam_retries=sup.jam_retries,
            contact_impulse=rec.contact_impulse,
            contact_peak=rec.contact_peak,
            sections=dict(rec.sections),
            outcome=self.outcome,
            contact_surfaces=rec.contact_surfaces,
        )


def simulate_assembly(
    plant: Plant,
    controller: Controller,
    task: TaskSettings | None = None,
    sensor: ForceSensor | None = None,
    t_end: float | None = None,
    progress: bool = False,
) -> SimulationLog:
    """Run one assembly: `plant` under `controller`, the task's phases driving the plan.

    A `ClosedLoop` stepped until it is done.

    Args:
        plant: the physics (e.g. `FixedBasePlant`), reset to its `q0` at the start; its
            environment's hole is the TRUE hole. The controller holds its own model.
        controller: called every `task.control_dt` with an `Observation`.
        task: the phases' settings (default `TaskSettings()`).
        sensor: the force sensor (default `ForceSensor()`); its sample period is the plant's
            step and must divide `task.control_dt`.
        t_end: the longest simulated time [s]; None: `task.time_limit`. The run ends
            `AFTER_DONE` (0.5 s) after the task is done (inserted, jammed or the search
            exhausted).
        progress: show a tqdm progress bar over simulated time.

    Returns:
        The `SimulationLog` at the sensor's rate.

    Raises:
        ConfigurationError: t_end not positive, or control_dt not a whole multiple of the
            sensor's period.
        SimulationDiverged: from the plant (NaN, inf or kinetic energy above its limit).
    """
    loop = ClosedLoop(plant, controller, task, sensor, t_end)
    loop.reset()
    bar = None
    dt = loop.dt
    if progress:
        from tqdm.auto import tqdm

        from ._first_run import announce_compilation

        announce_compilation()  # else the bar sits at 0.1 s while the kernels compile
        # in simulated seconds, out of the plan's T
        fmt = "{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s simulated [{elapsed}]"
        bar = tqdm(total=loop.end.steps * dt, desc="simulate", bar_format=fmt, leave=False)
    while not loop.done:
        k = loop.k
        loop.step()
        if bar is not None and loop.k // 100 > k // 100:
            bar.update((loop.k // 100 - k // 100) * 100 * dt)
    log = loop.log()
    if bar is not None:  # a run that stopped early ends at 100 % of what it simulated
        bar.total = bar.n = len(log.t) * dt
        bar.refresh()
        bar.close()
    return log
