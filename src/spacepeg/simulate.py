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

The run ends at `t_end` (default `TaskSettings.time_limit`), or 0.5 s after the task is done.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ._validate import positive_scalar
from .contact import Environment
from .errors import ConfigurationError
from .plant import Plant, StepRecord, record_steps
from .sensor import ForceSensor
from .servo import Controller, Observation
from .task import Supervisor, TaskSettings

__all__ = ["SimulationLog", "simulate_assembly"]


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
    base_position: np.ndarray | None = None
    base_rotation: np.ndarray | None = None
    base_twist: np.ndarray | None = None

    @property
    def floating(self) -> bool:
        """The base moved freely (its motion is logged)."""
        return self.base_position is not None

    def phase_mask(self, *names: str) -> np.ndarray:
        """Boolean mask of the samples in any of the named phases."""
        return np.isin(self.phase, names)


def simulate_assembly(
    plant: Plant,
    controller: Controller,
    task: TaskSettings | None = None,
    sensor: ForceSensor | None = None,
    t_end: float | None = None,
    progress: bool = False,
) -> SimulationLog:
    """Run one assembly: `plant` under `controller`, the task's phases driving the plan.

    Args:
        plant: the physics (e.g. `FixedBasePlant`), reset to its `q0` at the start; its
            environment's hole is the TRUE hole. The controller holds its own model.
        controller: called every `task.control_dt` with an `Observation`.
        task: the phases' settings (default `TaskSettings()`).
        sensor: the force sensor (default `ForceSensor()`); its sample period is the plant's
            step and must divide `task.control_dt`.
        t_end: the longest simulated time [s]; None: `task.time_limit`. The run ends 0.5 s
            after the task is done (inserted, jammed or the search exhausted).
        progress: show a tqdm progress bar over simulated time.

    Returns:
        The `SimulationLog` at the sensor's rate.

    Raises:
        ConfigurationError: t_end not positive, or control_dt not a whole multiple of the
            sensor's period.
        SimulationDiverged: from the plant (NaN, inf or kinetic energy above its limit).
    """
    task = TaskSettings() if task is None else task
    sensor = ForceSensor() if sensor is None else sensor
    t_end = positive_scalar(task.time_limit if t_end is None else t_end, "t_end")
    dt, control_dt = sensor.dt, task.control_dt
    ratio = control_dt / dt
    if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
        raise ConfigurationError(
            f"control_dt {control_dt} s must be a whole multiple of the sensor period {dt} s"
        )
    n, env = plant.n, plant.environment
    steps = round(t_end / dt)
    per_control = round(ratio)

    floating = bool(getattr(plant, "floating", False))
    rec = StepRecord.zeros(steps, n, floating)
    # per command: (first step, internals, plan position, phase), spread over its steps at the end
    issued: list[tuple[int, dict, np.ndarray, str]] = []
    advance = getattr(plant, "advance", None)
    if advance is None:  # a plant with `step` only

        def advance(command, k0, dt, count, record, sensor):  # type: ignore[no-untyped-def]
            return record_steps(plant, command, k0, dt, count, record, sensor)

    state = plant.reset()
    supervisor = Supervisor(task, env.hole, state.tool)
    controller.reset(state.q.copy())
    sensor.reset()
    bar = None
    if progress:
        from tqdm.auto import tqdm

        from ._first_run import announce_compilation

        announce_compilation()  # else the bar sits at 0.1 s while the kernels compile
        # in simulated seconds, out of the plan's T
        fmt = "{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s simulated [{elapsed}]"
        bar = tqdm(total=steps * dt, desc="simulate", bar_format=fmt, leave=False)
    last = steps
    for k in range(0, steps, per_control):  # one control period: the plant runs its steps
        t = k * dt
        mean = sensor.read()
        tool = state.tool
        ref = supervisor.update(t, tool, tool.rotation @ mean[:3])
        plan_position = ref.pose.translation.copy()  # kept until the end: not a view of the plan
        if floating:  # the controller's model stands on the base: the plan in its frame
            ref = replace(ref, pose=state.base.actInv(ref.pose))
        # `saturated` is the sensor's last period's array, replaced (never changed) by each read
        obs = Observation(t, state.q.copy(), state.v.copy(), mean, ref, control_dt,
                          sensor.saturated)  # fmt: skip
        cmd = controller(obs)
        count = min(per_control, steps - k)
        state = advance(cmd, k, dt, count, rec, sensor)
        issued.append((k, cmd.internals, plan_position, supervisor.phase))
        if bar is not None and (k + count) // 100 > k // 100:
            bar.update(((k + count) // 100 - k // 100) * 100 * dt)
        if supervisor.phase == "done":  # the run ends 0.5 s after the task is done
            ends = [j for j in range(k, k + count) if j * dt - supervisor.t_done > 0.5]
            if ends:
                last = ends[0] + 1
                break
    if bar is not None:  # a run that stopped early ends at 100 % of what it simulated
        bar.total = bar.n = last * dt
        bar.refresh()
        bar.close()
    sl = slice(0, last)
    # the controller's internals, the plan and the phase are held between control steps: each
    # command's over its steps
    counts = np.diff([k0 for k0, *_ in issued] + [last])
    plan_positions = np.repeat(np.reshape([pd for *_, pd, _ in issued], (-1, 3)), counts, axis=0)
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
    return SimulationLog(
        t=np.arange(last) * dt,
        q=rec.q[sl],
        v=rec.v[sl],
        tool_position=rec.tool_position[sl],
        tool_rotation=rec.tool_rotation[sl],
        plan_position=plan_positions,
        contact_wrench=rec.contact_wrench[sl],
        base_wrench=rec.base_wrench[sl],
        phase=phases,
        substeps=rec.substeps[sl],
        internals=packed,
        hole_found_time=supervisor.hole_found_time,
        inserted=supervisor.inserted,
        search_exhausted=supervisor.search_exhausted,
        environment=env,
        jammed=supervisor.jammed,
        jam_retries=supervisor.jam_retries,
        contact_impulse=rec.contact_impulse[sl],
        contact_peak=rec.contact_peak[sl],
        base_position=None if rec.base_position is None else rec.base_position[sl],
        base_rotation=None if rec.base_rotation is None else rec.base_rotation[sl],
        base_twist=None if rec.base_twist is None else rec.base_twist[sl],
    )
