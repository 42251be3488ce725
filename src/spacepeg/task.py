"""The assembly task of Section 5.2: its phases, and the plan they hand to the controller.

A `Supervisor` turns measurements (time, tool pose, sensed force) into the controller's
`Reference`; nothing else. Its phases:

* "approach": straight down from the start pose to `standoff` above the nominal plate surface
  (the plate may lie `surface_uncertainty` above or below it: the paper's +-5 mm of x_dst);
* "settle": a guarded move down at `TaskSettings.guard_speed` makes the first contact; the
  plan holds there, and once the peg has stayed on the plate (force felt, or the tip within
  `lift_tolerance` of the touch height) for `touch_persist`, F_d ramps to 30 N. The ramp
  advances only while the peg is on the plate and runs back while it is not, so a peg that
  bounces off is never pushed by a growing force, and one off the plate for
  `lost_contact_time` resumes the guarded move; the measured tip height at the (latest) first
  contact is the plate surface from then on. The first touch holds at the measured tip (a
  landing's rebound is not thrown back); a resumed guarded move's touch holds where it has
  crept to, keeping the press it felt: a soft arm (Panda at its optimum: about 1.5 N per mm of
  creep) whose peg met the hole's chamfer, held at the tip, lost that press, the chamfer
  lifted the peg off and the guarded move resumed, a touch-and-lose cycle in which F_d never
  ramped (docs/own-arm.md);
* "search": a spiral in the plate plane around the nominal hole position;
* "insertion": the hole is found when the tip is `found_depth` below the measured surface.
  ``transition="hold"`` (the paper's reading, Section 5.2: the contact force "is maintained at
  F_d", and "after finding the hole, the space manipulator moves in a straight line through
  the hole"): F_d is held and the tip moves straight down from where it is to the insertion
  depth. ``transition="release"`` (an engineered alternative): F_d is released over
  `release_time` and the straight line starts at the plate surface. In both the lateral
  reference follows the measured tip (`lateral_follow`) and the plan never commands the tip
  more than `windup_limit` below the measured tip: a stuck peg does not wind it up;
* "backoff": a jam is detected when the axial force exceeds `jam_force` while the tip gains
  less than `jam_progress` of depth for `jam_time`: the peg backs off by `jam_backoff` over
  `backoff_time`, re-centred on the measured tip, and the insertion starts again from there,
  at most `jam_retries` times; one more jam ends the run with ``inserted=False, jammed=True``;
* "done": inserted, jammed, or the spiral exhausted for `exhausted_hold` without finding the
  hole (``inserted=False``).

`TaskSettings` holds every threshold and duration of the phases, and the control period at
which the supervisor runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import cast

import numpy as np
import pinocchio as pin

from . import paper
from ._validate import as_vector, positive_scalar
from .contact import HoleGeometry
from .errors import ConfigurationError
from .servo import Reference
from .trajectory import PathPlan, SpiralPlan, approach_plan, insertion_plan, spiral_search

_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)

__all__ = ["PHASES", "TRANSITIONS", "Supervisor", "TaskSettings"]

LATER = {"omitted_at_default": True}
"""Metadata of a settings field added after runs were hashed: a set-up's identity
(`experiment_setup.ExperimentSetup.changes`) leaves it out while it has its default."""

PHASES = ("approach", "settle", "search", "insertion", "done", "backoff")
"""Phase names; a run without a jam passes through the first five in this order."""

TRANSITIONS = ("hold", "release")
"""Readings of the transition: "hold" keeps F_d through it (the paper's), "release" lets go."""


@dataclass(frozen=True)
class TaskSettings:
    """The phases' thresholds and durations (defaults: docs/paper-deviations.md).

    Attributes:
        nominal_xy: where the plan believes the hole is (the paper's x_dst) [m], shape (2,).
        control_dt: the period of the supervisor and the controller [s] (Section 5.1: 100 Hz).
        force: desired pressing force F_d along the tool z-axis [N].
        settle_time: time in contact of the "settle" phase once the contact has persisted, F_d
            ramping up over its first 60 % [s].
        guard_speed: speed of the guarded move that makes the first contact: slow enough
            that the landing's impact stays well inside the sensor range [m/s]
            (docs/paper-deviations.md).
        standoff: the approach stops this far above the nominal plate surface; more than
            `surface_uncertainty`, so a plate that high is met by the guarded move [m].
        surface_uncertainty: how far above or below `nominal_surface_z` the plate may lie
            [m] (the paper's +-5 mm of x_dst).
        nominal_surface_z: the plate surface height the plan believes in [m]; None: the
            simulated plate's own (a plan that knows the height).
        touch_persist: how long the peg must stay on the plate before F_d ramps [s].
        lift_tolerance: after the first contact, a tip more than this above the measured
            surface with no force felt has left the plate [m].
        lost_contact_time: a peg off the plate this long after its first contact resumes
            the guarded move from where the plan holds (a rebound, or a floating base that
            drifts away) [s].
        transition: "hold" (F_d kept through the transition, the insertion straight from
            the measured tip: the paper's reading) or "release" (F_d released over
            `release_time`, the insertion from the plate surface).
        release_time: the time over which F_d is released: at the hole ("release") or once
            the peg is inserted ("hold") [s].
        found_depth: the hole counts as found when the tip is this far below the measured
            surface [m].
        contact_threshold: sensor force that counts as first contact [N].
        lateral_follow: time constant with which the insertion's lateral reference follows
            the measured tip, so that the bore, not the servo, centres the peg [s].
        time_limit: the longest run [s]: the spiral through the corners of the +-5 mm square
            no longer fits the paper's T = 10 s, so a run lasts until the peg is inserted,
            jammed or the search exhausted, within this limit (docs/paper-deviations.md).
        exhausted_hold: how long the peg keeps pressing at the spiral's end before the run
            ends without the hole [s].
        windup_limit: the insertion never commands the tip more than this below the
            measured tip [m].
        jam_force: axial sensed force above which a stalled insertion is a jam [N].
        jam_progress: depth the tip must gain within `jam_time` not to be stalled [m].
        jam_time: how long a stall above `jam_force` lasts before it is a jam [s].
        jam_backoff: how far the peg backs off along the axis after a jam [m].
        backoff_time: duration of the back-off [s].
        jam_retries: insertions restarted after jams before the run gives up [-].
        manipulability_ratio: the singularity guard (`simulate.ReachGuard`): a run ends
            "singular" when the manipulability falls below this fraction of the start
            posture's [-]; None: `simulate.MANIPULABILITY_RATIO` (0.53, the paper's 0.2 at
            q_ini1).
        reach_margin: the reach guard: a plan beyond this fraction of the arm's reach ends
            the run "unreachable" [-]; None: `simulate.REACH_MARGIN` (0.95).
        keep_inserted_depth: under "hold", once the peg is in, hold the reference at the
            depth the tip reached while F_d is released. False (the default) follows the
            insertion's planned line, which lags the F_d-driven tip: the peg rises 7-8 mm back
            out within `simulate.RunEnd.AFTER_DONE` in experiments 2 and 3. Off by default only
            until the committed study is rerun with it (it moves the rows' post-insertion
            figures: docs/paper-deviations.md).
    """

    nominal_xy: np.ndarray = field(default_factory=lambda: paper.X_DST_POSITION[:2].copy())
    control_dt: float = 1.0 / paper.CONTROL_RATE
    force: float = float(paper.FORCE_DESIRED[2])
    settle_time: float = 0.5
    guard_speed: float = 0.002
    standoff: float = 0.006
    surface_uncertainty: float = paper.X_DST_UNCERTAINTY
    nominal_surface_z: float | None = None
    touch_persist: float = 0.05
    lift_tolerance: float = 1.0e-4
    lost_contact_time: float = 0.2
    transition: str = "hold"
    release_time: float = 0.2
    found_depth: float = 1.0e-3
    contact_threshold: float = 2.0
    lateral_follow: float = 0.05
    time_limit: float = 25.0
    exhausted_hold: float = 0.5
    windup_limit: float = 5.0e-3
    jam_force: float = 20.0
    jam_progress: float = 0.5e-3
    jam_time: float = 0.3
    jam_backoff: float = 2.0e-3
    backoff_time: float = 0.3
    jam_retries: int = 3
    # added later: a set-up's identity leaves them out at their default (`LATER`)
    manipulability_ratio: float | None = field(default=None, metadata=LATER)
    reach_margin: float | None = field(default=None, metadata=LATER)
    keep_inserted_depth: bool = field(default=False, metadata=LATER)

    def __post_init__(self) -> None:
        object.__setattr__(self, "nominal_xy", as_vector(self.nominal_xy, "nominal_xy", 2))
        for name in (
            "control_dt",
            "settle_time",
            "guard_speed",
            "standoff",
            "surface_uncertainty",
            "touch_persist",
            "lift_tolerance",
            "lost_contact_time",
            "release_time",
            "found_depth",
            "contact_threshold",
            "lateral_follow",
            "time_limit",
            "exhausted_hold",
            "windup_limit",
            "jam_force",
            "jam_progress",
            "jam_time",
            "jam_backoff",
            "backoff_time",
        ):
            object.__setattr__(self, name, positive_scalar(getattr(self, name), f"task {name}"))
        if int(self.jam_retries) != self.jam_retries or self.jam_retries < 0:
            raise ConfigurationError(
                f"task jam_retries = {self.jam_retries!r}; expected an integer >= 0"
            )
        object.__setattr__(self, "jam_retries", int(self.jam_retries))
        if self.force < 0 or not np.isfinite(self.force):
            raise ConfigurationError(f"task force {self.force} N must be finite and >= 0")
        if self.transition not in TRANSITIONS:
            raise ConfigurationError(
                f"task transition = {self.transition!r}; expected one of {TRANSITIONS}"
            )
        for name in ("manipulability_ratio", "reach_margin"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, positive_scalar(value, f"task {name}"))
        if self.reach_margin is not None and self.reach_margin > 1.0:
            raise ConfigurationError(
                f"task reach_margin = {self.reach_margin}; expected a fraction in (0, 1]"
            )
        if self.nominal_surface_z is not None:
            z = float(self.nominal_surface_z)
            if not np.isfinite(z):
                raise ConfigurationError(f"task nominal_surface_z = {z} m; expected finite")
            object.__setattr__(self, "nominal_surface_z", z)
        if self.standoff <= self.surface_uncertainty:
            raise ConfigurationError(
                f"task standoff = {self.standoff} m; expected above surface_uncertainty ="
                f" {self.surface_uncertainty} m (a plate that high would be struck at the"
                " approach's speed)"
            )


class Supervisor:
    """The task's phase logic and plan: turns measurements into the controller's `Reference`.

    The orientation reference is the start pose's; positions come from `spacepeg.trajectory`.

    Args:
        settings: the `TaskSettings`.
        hole: the simulated plate's hole: its insertion depth, and its surface height only when
            `settings.nominal_surface_z` is None (the plan's idea of the hole's position is
            `settings.nominal_xy`; after the first contact the plan uses the measured height).
        start: the tool placement at the start.
    """

    def __init__(self, settings: TaskSettings, hole: HoleGeometry, start: pin.SE3) -> None:
        self.s = settings
        self.rotation = start.rotation.copy()
        nominal = settings.nominal_surface_z
        self.nominal_z = hole.surface_z if nominal is None else float(nominal)
        self.surface_z = self.nominal_z  # the measured surface once the plate is felt [m]
        self.depth = hole.insertion_depth
        self.phase = "approach"
        self.t_phase = 0.0
        self.approach = approach_plan(start.translation, self.nominal_z, standoff=settings.standoff)
        self.hold = start.translation.copy()
        self.plan: PathPlan | SpiralPlan = self.approach
        self.hole_found_time: float | None = None
        self.search_start_time: float | None = None
        self.inserted = False
        self.search_exhausted = False
        self.lateral = np.zeros(2)
        self.t_done = np.inf
        self.t_touch: float | None = None  # the first contact [s]
        self._since: float | None = None  # when the present uninterrupted contact began [s]
        self._pressed = 0.0  # the settle phase's time in contact after touch_persist [s]
        self._t_last = 0.0
        self._last_on = 0.0  # the last update at which the peg was on the plate [s]
        # the guarded move was resumed after a lost contact: its next touch keeps the press
        # it felt (holds the crept reference), see `update`
        self._resumed = False
        self.force_at_found = 0.0
        self.tip = start.translation.copy()  # the measured tip at the last update [m]
        self.jammed = False
        self.jam_retries = 0
        self.jam_times: list[float] = []
        self._stall: tuple[float, float] | None = None  # (t, z) where a stall began
        self._backoff_z = (0.0, 0.0)  # back-off from, to [m]
        self._held: float | None = None  # inserted: the tip's height then, held [m]

    def _enter(self, phase: str, t: float) -> None:
        self.phase, self.t_phase = phase, t

    def _found(self, t: float, tool: pin.SE3) -> None:
        """The hole is found at t: the insertion's plan, by the transition's reading."""
        s = self.s
        self.hole_found_time = t
        self.force_at_found = float(self.reference(t).force[2])
        target = self.surface_z - self.depth
        if s.transition == "hold":  # straight on from the measured tip, F_d kept
            start = tool.translation.copy()
        else:  # from the plate surface, F_d released over release_time
            start = np.array([tool.translation[0], tool.translation[1], self.surface_z])
        self.plan = insertion_plan(start, max(float(start[2]) - target, 1e-4))
        self.lateral = start[:2].copy()
        self._enter("insertion", t)

    def update(self, t: float, tool: pin.SE3, force_world: np.ndarray) -> Reference:
        """Advance the phase machine with the measured tool pose and sensed force; plan at t.

        Args:
            t: time [s]. tool: measured tool placement.
            force_world: the sensor's force (environment on tool) in world axes [N], (3,).
        """
        s, tip = self.s, tool.translation.copy()
        self.tip, z = tip, float(tip[2])
        fx, fy, fz = force_world[:3].tolist()
        pressing = math.sqrt(fx * fx + fy * fy + fz * fz) > s.contact_threshold
        dt, self._t_last = t - self._t_last, t
        # on the plate: felt, or resting within lift_tolerance of the measured surface
        on_plate = pressing or (self.t_touch is not None and z - self.surface_z < s.lift_tolerance)
        if on_plate and self._since is None:
            self._since = t
        elif not on_plate:
            self._since = None
        if on_plate:
            self._last_on = t
        if self.phase == "approach" and (pressing or t - self.t_phase > self.approach.duration):
            self.hold = self.approach.sample(self.approach.duration)[0].copy()
            self._enter("settle", t)
            if pressing:  # met the plate before the standoff: hold at the measured tip
                self.hold = np.array([*self.hold[:2], z])
                self._touch(t, z)
        elif self.phase == "settle" and self.t_touch is None and pressing:
            # the guarded move felt the plate: hold at the measured tip, not where the plan
            # has crept to (a control period below the plate: its spring would throw the
            # rebounding peg back at the plate faster than it landed). A guarded move resumed
            # after a lost contact holds where it has crept to instead (`_resumed`)
            crept = self.reference(t).pose.translation
            self.hold = crept.copy() if self._resumed else np.array([*crept[:2], z])
            self._touch(t, z)
        elif self.phase == "settle" and self.t_touch is not None and self._off_too_long(t):
            # off the plate for lost_contact_time: creep down again from where the plan holds
            self.hold = self.reference(t).pose.translation.copy()
            self.t_touch = None
            self._resumed = True
            self._enter("settle", t)
        elif self.phase == "settle" and self.t_touch is not None:
            persisted = self._since is not None and t - self._since >= s.touch_persist
            # the press ramps only while the plate is felt, and runs back while it is not
            self._pressed = max(self._pressed + (dt if persisted else -dt), 0.0)
            if self._pressed >= s.settle_time:
                centre = np.array([*s.nominal_xy, self.surface_z])
                self.plan = spiral_search(centre, start_radius=0.0)
                self.search_start_time = t
                self._enter("search", t)
        if self.phase in ("settle", "search") and self.t_touch is not None:
            if z < self.surface_z - s.found_depth:
                self._found(t, tool)
        elif self.phase == "settle" and z < self.nominal_z - s.surface_uncertainty - s.found_depth:
            # below the lowest plate without touching it: the peg went straight into the hole
            self.surface_z = self.nominal_z
            self._found(t, tool)
        if (
            self.phase == "search"
            and self.search_exhausted
            and t - self.t_phase >= self.plan.duration + s.exhausted_hold
        ):
            held = self.reference(t).pose.translation
            self._backoff_z, self.lateral = (float(held[2]), float(held[2])), held[:2].copy()
            self.t_done = t
            self.phase = "done"  # the whole square searched: the hole is not there
        if self.phase == "backoff" and t - self.t_phase >= s.backoff_time:
            start = np.array([tool.translation[0], tool.translation[1], z])
            remaining = max(z - (self.surface_z - self.depth), 1e-4)
            self.plan = insertion_plan(start, remaining)
            self.lateral = start[:2].copy()
            self.force_at_found = 0.0
            self._stall = None
            self._enter("insertion", t)
        if self.phase == "insertion":
            # the bore guides the peg: the lateral reference follows the measured tip with time
            # constant `lateral_follow`, so the servo does not drag the peg against the wall
            gain = min(1.0, s.control_dt / s.lateral_follow)
            self.lateral += gain * (tool.translation[:2] - self.lateral)
            if z <= self.surface_z - self.depth + 0.5e-3:
                self.inserted = True
                self._held = z
                self.t_done = t
                self.phase = "done"
            else:
                self._watch_jam(t, z, -float(force_world[:3] @ tool.rotation[:, 2]))
        return self.reference(t)

    def _touch(self, t: float, z: float) -> None:
        """The first contact at t [s], the tip at height z [m]: the plate's measured surface."""
        self.t_touch = t
        self.surface_z = z
        self._last_on = t

    def _off_too_long(self, t: float) -> bool:
        """After the first contact, the peg has been off the plate for lost_contact_time."""
        return t - self._last_on > self.s.lost_contact_time

    def _watch_jam(self, t: float, z: float, axial: float) -> None:
        """Jam detection: `axial` [N] (sensed, resisting the insertion) above jam_force while
        the tip at height z [m] gains less than jam_progress of depth for jam_time."""
        s = self.s
        if axial <= s.jam_force:
            self._stall = None
            return
        if self._stall is None or z < self._stall[1] - s.jam_progress:
            self._stall = (t, z)  # a new stall, or the tip went on: start timing again
            return
        if t - self._stall[0] < s.jam_time:
            return
        self.jam_times.append(t)
        self._stall = None
        # from where the plan stands (no step in the reference) to jam_backoff above the tip
        self._backoff_z = (float(self.reference(t).pose.translation[2]), z + s.jam_backoff)
        self.lateral = self.tip[:2].copy()  # re-centred on the measured tip
        if self.jam_retries >= s.jam_retries:
            self.jammed = True
            self.t_done = t
            self.phase = "done"  # backs off once more and stays there
            return
        self.jam_retries += 1
        self._enter("backoff", t)

    def reference(self, t: float) -> Reference:
        """The `Reference` of the current phase at time t [s]."""
        s = self.s
        tau = t - self.t_phase
        v = a = _ZERO3
        force = 0.0
        if self.phase == "approach":
            p, v, a = self.approach.sample(tau)
        elif self.phase == "settle" and self.t_touch is None:
            # guarded move: creep down until the sensor feels the plate; F_d waits for contact,
            # since Eq. (26)'s F_d pushed in free space would throw the peg at whatever is below
            v = np.array([0.0, 0.0, -s.guard_speed])
            p = self.hold + v * tau
        elif self.phase == "settle":
            p = self.hold
            ramp = min(self._pressed / (0.6 * s.settle_time), 1.0)
            force = s.force * ramp * ramp * (3.0 - 2.0 * ramp)
        elif self.phase == "search":
            p, v, a = self.plan.sample(tau)
            # the search phase follows the spiral (set on entering it)
            self.search_exhausted = bool(cast(SpiralPlan, self.plan).exhausted(tau))
            force = s.force
        elif self.phase == "backoff" or (self.phase == "done" and not self.inserted):
            # smooth retreat along the axis from the stuck tip (and, done, stay there)
            tau = t - self.t_done if self.phase == "done" else tau
            u = min(tau / s.backoff_time, 1.0)
            (z0, z1), rate = self._backoff_z, 6.0 * u * (1.0 - u) / s.backoff_time
            p = np.array([*self.lateral, z0 + (z1 - z0) * u * u * (3.0 - 2.0 * u)])
            v = np.array([0.0, 0.0, (z1 - z0) * rate])
        else:  # insertion and done: a straight line into the hole (Section 5.2)
            p, v, a = self.plan.sample(tau)
            p = np.array([*self.lateral, p[2]])
            if s.transition == "hold":  # F_d kept until the peg is in, then released
                since = t - self.t_done if self.phase == "done" else 0.0
            else:  # the press released as the hole is found
                since = tau
            ramp = min(since / s.release_time, 1.0)
            force = self.force_at_found * (1.0 - ramp * ramp * (3.0 - 2.0 * ramp))
            held = self._held is not None and s.keep_inserted_depth
            if self.phase == "done" and held and s.transition == "hold":
                # inserted: the reference holds the depth the tip reached while F_d is released
                # (the plan's line, which may end above it, would pull the peg back out)
                p[2], v, a = cast(float, self._held), _ZERO3, _ZERO3
            floor = self.tip[2] - s.windup_limit
            if self.phase == "insertion" and p[2] < floor:  # no wind-up below the stuck tip
                p[2], v, a = floor, _ZERO3, _ZERO3
        RT = self.rotation.T
        twist, accel, wrench = np.zeros(6), np.zeros(6), np.zeros(6)
        twist[:3], accel[:3], wrench[2] = RT @ v, RT @ a, force
        return Reference(
            pose=pin.SE3(self.rotation, np.asarray(p, float)),
            twist=twist,
            accel=accel,
            force=wrench,
            phase=self.phase,
        )
