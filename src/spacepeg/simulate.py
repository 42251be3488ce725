"""The closed loop of Section 5: a multi-rate simulation of the arm, its peg and the plate.

* Plant: Pinocchio dynamics of the true arm and peg (gravity off), the contact wrench of
  `spacepeg.contact` as an external force on the tool, and the drive-level joint servo of
  `spacepeg.servo` evaluated at every integration step.
* Rates: the controller at 100 Hz with zero-order hold, the force sensor, the plant output and
  the log at 1000 Hz. The sensor saturates at its range (Section 5.2: 100 N; 10 N m for the
  torques, a Gamma-class 6-axis sensor) and the controller receives the mean of the 1 kHz
  samples over the last control period: the anti-aliasing a multi-rate loop needs, since a
  Hertz impact lasts less than a millisecond and a single sample of it, fed back through
  k_pf for 10 ms, would throw the peg off the plate again. Inside a 1 ms measurement step the
  plant takes as many sub-steps as the stiffest contact met in it needs (omega_c h <=
  `Scenario.substep_factor`, omega_c = sqrt(k_contact / m_peg)), redoing a step that met a
  stiffer contact than its sub-steps resolved; `tests/test_simulate.py` shows that halving the
  factor changes the peak contact force of a reference run by less than 2 %.
* Integration: semi-implicit Euler with the servo's stiffness and damping taken implicitly,
  (M + h D + h^2 K) v+ = M v + h (tau_ff + K (q_ref - q) + D v_ref + J^T w_c - b(q, v)), which
  is stable for the stiff joint impedances a 100 Hz controller hands to the drives. The
  default "frozen" integrator evaluates Pinocchio (M, b, the tool Jacobian and placement)
  once per 1 ms step and takes the contact sub-steps compiled, with those held and the tool
  pose linearised about the step's start (`spacepeg._kernels`: the arm moves micrometres
  in a millisecond); ``Scenario(integrator="full")`` re-evaluates Pinocchio at every
  sub-step, and `tests/test_simulate.py` shows the two agree.
* A `Supervisor` runs the task: "approach" (straight down from the start pose to the nominal
  plate surface), "settle" (a guarded move down at `guard_speed` until the sensor feels the
  plate, then F_d ramps to 30 N; a peg over the hole goes on into it), "search" (spiral in
  the plate plane), "insertion" (the hole is found when the tip is `found_depth` below the
  surface: F_d is released and the tip moves straight down to the insertion depth) and "done".

Divergence (NaN, inf, or kinetic energy above `Scenario.energy_limit`) raises
`SimulationDiverged` with the time and the state.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from . import paper
from ._kernels import frozen_step, pack, sense, substeps
from ._validate import as_vector, positive_scalar
from .contact import Environment, _contact_load
from .errors import ConfigurationError, SimulationDiverged
from .model import Arm
from .servo import Controller, JointCommand, Observation, Reference
from .trajectory import approach_plan, insertion_plan, spiral_search

__all__ = [
    "INTEGRATORS",
    "PHASES",
    "Scenario",
    "SimulationLog",
    "Supervisor",
    "perturbed_arm",
    "simulate_assembly",
]

PHASES = ("approach", "settle", "search", "insertion", "done")
INTEGRATORS = ("frozen", "full")


def perturbed_arm(arm: Arm, error: float = paper.MODEL_ERROR, seed: int = 0) -> Arm:
    """A copy of `arm` whose link masses and inertias are off by +-`error` (random signs).

    This is the controller's model (Section 5.2: "an error of 5% is added to the dynamics
    parameters"); kinematics are unchanged. The centre of mass is kept.
    """
    if not 0.0 <= error < 1.0:
        raise ConfigurationError(f"model error {error} must lie in [0, 1)")
    rng = np.random.default_rng(seed)
    model = copy.deepcopy(arm.model)
    signs = rng.choice([-1.0, 1.0], size=model.njoints - 1)
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        k = 1.0 + error * signs[j - 1]
        model.inertias[j] = pin.Inertia(inertia.mass * k, inertia.lever, inertia.inertia * k)
    out = Arm(model, arm.tool_frame, dh=arm.dh, urdf_path=arm.urdf_path, gravity=arm.gravity)
    out.visual_model, out.collision_model = arm.visual_model, arm.collision_model
    return out


@dataclass(frozen=True)
class Scenario:
    """One assembly run.

    Attributes:
        q0: initial joint angles [rad], shape (n,). The start pose is tool_pose(q0).
        environment: peg, plate and hole; its hole centre is the TRUE hole position.
        nominal_xy: where the plan believes the hole is (the paper's x_dst) [m], shape (2,).
        t_end: simulated time [s] (the paper's T = 10 s).
        control_dt, measure_dt: controller and measurement periods [s].
        force: desired pressing force F_d along the tool z-axis [N].
        settle_time: duration of the "settle" phase after first contact, F_d ramping up over
            its first 60 % [s].
        guard_speed: speed of the guarded move down when the approach ends without contact:
            F_d is applied only once the sensor feels the plate [m/s].
        release_time: once the hole is found, the press F_d is released over this time and
            the insertion is a straight position-controlled line [s].
        found_depth: the hole counts as found when the tip is this far below the surface [m].
        contact_threshold: sensor force that counts as first contact [N].
        sensor_range: saturation of each force channel of the sensor [N].
        sensor_torque_range: saturation of each torque channel [N m].
        lateral_follow: time constant with which the insertion's lateral reference follows
            the measured tip, so that the bore, not the servo, centres the peg [s].
        substep_factor: omega_c h bound for contact sub-steps [-].
        max_substeps: upper bound of sub-steps per measurement step.
        energy_limit: kinetic energy that counts as a blow-up [J].
        integrator: "frozen" (default) holds M, b and the tool Jacobian over each 1 ms step
            and takes its contact sub-steps compiled (`spacepeg._kernels`); "full"
            re-evaluates Pinocchio at every sub-step: the reference the tests compare with.
    """

    q0: np.ndarray
    environment: Environment
    nominal_xy: np.ndarray = field(default_factory=lambda: paper.X_DST_POSITION[:2].copy())
    t_end: float = paper.PLANNING_TIME
    control_dt: float = 1.0 / paper.CONTROL_RATE
    measure_dt: float = 1.0 / paper.MEASUREMENT_RATE
    force: float = float(paper.FORCE_DESIRED[2])
    settle_time: float = 0.5
    guard_speed: float = 0.005
    release_time: float = 0.2
    found_depth: float = 1.0e-3
    contact_threshold: float = 2.0
    sensor_range: float = paper.SENSOR_RANGE
    sensor_torque_range: float = 10.0
    lateral_follow: float = 0.05
    substep_factor: float = 0.075
    max_substeps: int = 256
    energy_limit: float = 50.0
    integrator: str = "frozen"

    def __post_init__(self) -> None:
        object.__setattr__(self, "q0", as_vector(self.q0, "q0"))
        object.__setattr__(self, "nominal_xy", as_vector(self.nominal_xy, "nominal_xy", 2))
        for name in (
            "t_end",
            "control_dt",
            "measure_dt",
            "settle_time",
            "guard_speed",
            "release_time",
            "found_depth",
            "substep_factor",
            "energy_limit",
            "contact_threshold",
            "lateral_follow",
            "sensor_range",
            "sensor_torque_range",
        ):
            positive_scalar(getattr(self, name), f"scenario {name}")
        ratio = self.control_dt / self.measure_dt
        if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
            raise ConfigurationError(
                f"control_dt {self.control_dt} s must be a whole multiple of measure_dt "
                f"{self.measure_dt} s"
            )
        if self.integrator not in INTEGRATORS:
            raise ConfigurationError(
                f"integrator = {self.integrator!r}; expected one of {INTEGRATORS}"
            )
        if self.force < 0 or not np.isfinite(self.force):
            raise ConfigurationError(f"scenario force {self.force} N must be finite and >= 0")


class Supervisor:
    """The task's phase logic and plan: turns measurements into the controller's `Reference`.

    The orientation reference is the start pose's; positions come from `spacepeg.trajectory`.
    """

    def __init__(self, scenario: Scenario, start: pin.SE3) -> None:
        self.s = scenario
        self.rotation = start.rotation.copy()
        hole = scenario.environment.hole
        self.surface_z = hole.surface_z
        self.depth = hole.insertion_depth
        self.phase = "approach"
        self.t_phase = 0.0
        self.approach = approach_plan(start.translation, self.surface_z)
        self.hold = start.translation.copy()
        self.plan = self.approach
        self.hole_found_time: float | None = None
        self.inserted = False
        self.search_exhausted = False
        self.lateral = np.zeros(2)
        self.t_done = np.inf
        self.t_touch: float | None = None
        self.force_at_found = 0.0

    def _enter(self, phase: str, t: float) -> None:
        self.phase, self.t_phase = phase, t

    def update(self, t: float, tool: pin.SE3, force_world: np.ndarray) -> Reference:
        """Advance the phase machine with the measured tool pose and sensed force; plan at t.

        Args:
            t: time [s]. tool: measured tool placement.
            force_world: the sensor's force (environment on tool) in world axes [N], (3,).
        """
        s, z = self.s, tool.translation[2]
        pressing = float(np.linalg.norm(force_world[:3])) > s.contact_threshold
        if self.phase == "approach" and (pressing or t - self.t_phase > self.approach.duration):
            self.hold = np.array(
                [*self.approach.sample(self.approach.duration)[0][:2], self.surface_z]
            )
            self._enter("settle", t)
            self.t_touch = t if pressing else None
        elif self.phase == "settle" and self.t_touch is None and pressing:
            # the guarded move felt the plate: hold where it is and start pressing
            self.hold = self.reference(t).pose.translation.copy()
            self.t_touch = t
        elif self.phase == "settle" and self.t_touch is not None:
            if t - self.t_touch >= s.settle_time:
                centre = np.array([*s.nominal_xy, self.surface_z])
                self.plan = spiral_search(centre, start_radius=0.0)
                self._enter("search", t)
        if self.phase in ("settle", "search") and z < self.surface_z - s.found_depth:
            self.hole_found_time = t
            self.force_at_found = float(self.reference(t).force[2])
            start = np.array([tool.translation[0], tool.translation[1], self.surface_z])
            self.plan = insertion_plan(start, self.depth)
            self.lateral = start[:2].copy()
            self._enter("insertion", t)
        if self.phase == "insertion":
            # the bore guides the peg: the lateral reference follows the measured tip with time
            # constant `lateral_follow`, so the servo does not drag the peg against the wall
            gain = min(1.0, s.control_dt / s.lateral_follow)
            self.lateral += gain * (tool.translation[:2] - self.lateral)
            if z <= self.surface_z - self.depth + 0.5e-3:
                self.inserted = True
                self.t_done = t
                self.phase = "done"
        return self.reference(t)

    def reference(self, t: float) -> Reference:
        """The `Reference` of the current phase at time t [s]."""
        tau = t - self.t_phase
        v = a = np.zeros(3)
        force = 0.0
        if self.phase == "approach":
            p, v, a = self.approach.sample(tau)
        elif self.phase == "settle" and self.t_touch is None:
            # guarded move: creep down until the sensor feels the plate; F_d waits for contact,
            # since Eq. (26)'s F_d pushed in free space would throw the peg at whatever is below
            v = np.array([0.0, 0.0, -self.s.guard_speed])
            p = self.hold + v * tau
        elif self.phase == "settle":
            p = self.hold
            ramp = min((t - self.t_touch) / (0.6 * self.s.settle_time), 1.0)
            force = self.s.force * ramp * ramp * (3.0 - 2.0 * ramp)
        elif self.phase == "search":
            p, v, a = self.plan.sample(tau)
            self.search_exhausted = bool(self.plan.exhausted(tau))
            force = self.s.force
        else:  # insertion and done: a straight line into the hole (Section 5.2), the press of
            # the search released over `release_time` (nothing is left to press against)
            p, v, a = self.plan.sample(tau)
            p = np.array([*self.lateral, p[2]])
            ramp = min(tau / self.s.release_time, 1.0)
            force = self.force_at_found * (1.0 - ramp * ramp * (3.0 - 2.0 * ramp))
        R = self.rotation
        wrench = np.array([0.0, 0.0, force, 0.0, 0.0, 0.0])
        return Reference(
            pose=pin.SE3(R, np.asarray(p, float)),
            twist=np.concatenate([R.T @ v, np.zeros(3)]),
            accel=np.concatenate([R.T @ a, np.zeros(3)]),
            force=wrench,
            phase=self.phase,
        )


@dataclass(frozen=True)
class SimulationLog:
    """Everything sampled at the measurement rate (N samples).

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

    def phase_mask(self, *names: str) -> np.ndarray:
        """Boolean mask of the samples in any of the named phases."""
        return np.isin(self.phase, names)


class _BaseWrench:
    """`Arm.base_wrench` without input checks, for the simulator's hot loop.

    Newton-Euler on the whole arm (gravity off): the base's wrench on the arm plus the tool
    wrench equals the rate of the arm's momentum, so the arm's wrench ON the base, about the
    world origin, is f_tool - dh_O/dt with dh_O/dt = [dp/dt; dk_G/dt + c x dp/dt] from
    Pinocchio's centroidal momentum rate (about the centre of mass c). `wrench` is world
    axes about the tool origin `tool` [m] (a list); same convention as `Arm.base_wrench`.
    """

    def __init__(self, arm: Arm, data: pin.Data) -> None:
        self.model, self.data = arm.model, data
        self.rate = pin.computeCentroidalMomentumTimeVariation

    def __call__(self, q, v, a, wrench, tool) -> np.ndarray:
        lx, ly, lz, ax, ay, az = self.rate(self.model, self.data, q, v, a).vector.tolist()
        cx, cy, cz = self.data.com[0].tolist()
        fx, fy, fz, tx, ty, tz = wrench.tolist()
        px, py, pz = tool
        return np.array([
            fx - lx, fy - ly, fz - lz,
            tx + (py * fz - pz * fy) - ax - (cy * lz - cz * ly),
            ty + (pz * fx - px * fz) - ay - (cz * lx - cx * lz),
            tz + (px * fy - py * fx) - az - (cx * ly - cy * lx),
        ])  # fmt: skip


try:  # np.linalg.solve's own kernel, without its per-call checks: same LAPACK call, same bits
    from numpy.linalg import _umath_linalg

    _solve = _umath_linalg.solve1
except (ImportError, AttributeError):  # pragma: no cover - other numpy layouts
    _solve = np.linalg.solve


def _full_step(arm, data, env, q0, v0, K, D, tau_c, Kv, elapsed, dt, n_sub, factor, max_sub,
               symmetrise):  # fmt: skip
    """`_kernels.frozen_step` with Pinocchio and the numpy contact model at every sub-step.

    The reference integrator (``Scenario(integrator="full")``): same scheme, same sub-step
    rule, nothing held over the step. Returns (q, v, mean contact wrench, sub-steps, touched,
    the last sub-step's contact rate k [N/m], kinetic energy [J], NaN if not finite).
    """
    model, tool_id, world = arm.model, arm.tool_id, pin.LOCAL_WORLD_ALIGNED
    lower = np.tril_indices(arm.n, -1)
    peg_mass = paper.PEG_MASS
    while True:
        q, v = q0, v0
        h = dt / n_sub
        hD, h2K = h * D, (h * h) * K
        w_sum = np.zeros(6)
        k_max, touched = 0.0, False
        for i in range(n_sub):
            pin.forwardKinematics(model, data, q, v)
            tool = pin.updateFramePlacement(model, data, tool_id)
            vel = pin.getFrameVelocity(model, data, tool_id, world)
            w, k_contact, c_friction = _contact_load(
                env, tool.rotation, tool.translation, vel.linear, vel.angular
            )
            # the regularised friction is a stiff viscous element, rate c/m: resolve it like a
            # spring of the same rate, k = c^2 / m
            k_contact = max(k_contact, c_friction * c_friction / peg_mass)
            k_max = max(k_max, k_contact)
            M = pin.crba(model, data, q)
            if symmetrise:
                M[lower] = M.T[lower]
            b = pin.nonLinearEffects(model, data, q, v)
            tau = tau_c + Kv * (elapsed + i * h) - K @ q - b
            if w is not None:  # in contact
                w_sum += w
                touched = True
                J = pin.computeFrameJacobian(model, data, q, tool_id, world)
                tau = tau + J.T @ w
            A = M + hD
            A += h2K
            v = _solve(A, M @ v + h * tau)
            q = q + h * v
        needed = substeps(k_max, peg_mass, dt, factor, max_sub)
        if needed <= n_sub or n_sub >= max_sub:
            break
        n_sub = needed
    energy = 0.5 * v @ (M @ v)
    if not (np.isfinite(q).all() and np.isfinite(v).all()):
        energy = math.nan
    return q, v, w_sum / n_sub, n_sub, touched, k_contact, energy


def simulate_assembly(
    arm: Arm,
    controller: Controller,
    scenario: Scenario,
    *,
    progress: bool = False,
) -> SimulationLog:
    """Run one assembly: the plant `arm` under `controller` in `scenario`.

    Args:
        arm: the TRUE arm (the plant). The controller holds its own (perturbed) model.
        controller: called every `scenario.control_dt` with an `Observation`.
        scenario: initial posture, environment (true hole), timing and thresholds.
        progress: show a tqdm progress bar over simulated time.

    Returns:
        The `SimulationLog` at the measurement rate.

    Raises:
        SimulationDiverged: NaN, inf or kinetic energy above the scenario's limit.
    """
    s = scenario
    model, data, tool_id = arm.model, arm.model.createData(), arm.tool_id
    n = arm.n
    q = arm.check_q(s.q0, "scenario.q0", limits=True).copy()
    v = np.zeros(n)
    env = s.environment
    steps = round(s.t_end / s.measure_dt)
    per_control = round(s.control_dt / s.measure_dt)
    peg_mass = paper.PEG_MASS

    log_q, log_v = np.zeros((steps, n)), np.zeros((steps, n))
    log_p, log_pd = np.zeros((steps, 3)), np.zeros((steps, 3))
    log_R = np.zeros((steps, 3, 3))
    log_w, log_b = np.zeros((steps, 6)), np.zeros((steps, 6))
    log_phase = np.empty(steps, dtype=object)
    log_sub = np.zeros(steps, dtype=int)
    internals: dict[str, list] = {}

    # older Pinocchio fills only the upper triangle of M; probe at a generic configuration
    probe = pin.integrate(model, pin.neutral(model), np.linspace(0.3, 0.9, model.nv))
    M = pin.crba(model, data, probe)
    symmetrise = not np.array_equal(M, M.T)
    pin.framesForwardKinematics(model, data, q)
    tool_pose = data.oMf[tool_id]
    supervisor = Supervisor(s, tool_pose.copy())
    controller.reset(q.copy())
    cmd = JointCommand(np.zeros(n), q.copy(), np.zeros(n), np.zeros((n, n)), np.zeros((n, n)))
    ref = supervisor.reference(0.0)
    base = _BaseWrench(arm, data)
    lower = np.tril_indices(n, -1)
    t_cmd = 0.0
    wrench_world = np.zeros(6)
    sensor_sum = np.zeros(6)
    limits = np.array([s.sensor_range] * 3 + [s.sensor_torque_range] * 3)
    k_contact = 0.0
    dt, factor, max_sub = s.measure_dt, s.substep_factor, s.max_substeps
    energy_limit = s.energy_limit
    frozen = s.integrator == "frozen"
    consts, rim, edge = pack(env) if frozen else (None, None, None)
    # the hot loop's callables, bound once
    fk, place = pin.forwardKinematics, pin.updateFramePlacement
    frame_jacobian, crba, nle = pin.computeFrameJacobian, pin.crba, pin.nonLinearEffects
    world = pin.LOCAL_WORLD_ALIGNED
    bar = None
    if progress:
        from tqdm.auto import tqdm

        # in simulated seconds, out of the plan's T
        fmt = "{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s simulated [{elapsed}]"
        bar = tqdm(total=steps * dt, desc="simulate", bar_format=fmt, leave=False)
    last = steps
    for k in range(steps):
        t = k * dt
        if k % per_control == 0:
            # data.oMf[tool_id] is current for q: set at the start, then after every step
            sensor = sensor_sum / per_control
            sensor_sum = np.zeros(6)
            ref = supervisor.update(t, tool_pose, tool_pose.rotation @ sensor[:3])
            cmd = controller(Observation(t, q.copy(), v.copy(), sensor, ref, s.control_dt))
            t_cmd = t
            plan_position = ref.pose.translation
            # the servo's terms that stay constant while the command is held
            K, D = cmd.stiffness, cmd.damping
            servo_const = cmd.tau_ff + K @ cmd.q_ref + D @ cmd.v_ref
            Kv = K @ cmd.v_ref
        # sub-steps from the stiffest contact met; a step that meets a stiffer contact than its
        # sub-steps resolve is taken again from its start with enough of them
        n_sub = substeps(k_contact, peg_mass, dt, factor, max_sub)
        q_start, v_start = q, v  # never modified in place: each update makes new arrays
        if frozen:
            J = frame_jacobian(model, data, q, tool_id, world)
            M = crba(model, data, q)
            if symmetrise:
                M[lower] = M.T[lower]
            b = nle(model, data, q, v)
            q, v = np.empty(n), np.empty(n)
            n_sub, touched, k_contact, energy = frozen_step(
                q_start, v_start, M, b, J, tool_pose.translation, tool_pose.rotation, K, D,
                servo_const, Kv, t - t_cmd, dt, n_sub, factor, max_sub, peg_mass,
                consts, rim, edge, q, v, wrench_world,
            )  # fmt: skip
        else:
            q, v, wrench_world, n_sub, touched, k_contact, energy = _full_step(
                arm, data, env, q_start, v_start, K, D, servo_const, Kv, t - t_cmd, dt, n_sub,
                factor, max_sub, symmetrise,
            )  # fmt: skip
        accel = (v - v_start) / dt
        if not energy < energy_limit:  # NaN too
            raise SimulationDiverged(
                f"kinetic energy {energy:.3g} J (limit {s.energy_limit} J) or non-finite state",
                time=t,
                state={"q": q.copy(), "v": v.copy()},
            )
        fk(model, data, q)
        tool_pose = place(model, data, tool_id)
        R, p = tool_pose.rotation, tool_pose.translation
        log_q[k], log_v[k] = q, v
        log_p[k] = p
        log_R[k] = R
        log_pd[k] = plan_position
        if touched:  # else the wrench is +0 (as the log's zeros): nothing adds to the sensor
            log_w[k] = wrench_world
            sense(R, wrench_world, limits, sensor_sum)
        log_b[k] = base(q, v, accel, wrench_world, p.tolist())
        log_phase[k] = supervisor.phase
        log_sub[k] = n_sub
        for key, value in cmd.internals.items():
            column = internals.get(key)
            if column is None:  # not setdefault: its [None] * steps would be built every step
                column = internals[key] = [None] * steps
            column[k] = value
        if bar is not None and k % 100 == 0:
            bar.update(100 * dt)
        if supervisor.phase == "done" and t - supervisor.t_done > 0.5:
            last = k + 1
            break
    if bar is not None:  # a run that stopped early ends at 100 % of what it simulated
        bar.total = bar.n = last * dt
        bar.refresh()
        bar.close()
    sl = slice(0, last)
    packed = {}
    for key, values in internals.items():
        filled = [np.nan if x is None else x for x in values[:last]]
        try:
            packed[key] = np.asarray(filled, dtype=float)
        except (TypeError, ValueError):
            packed[key] = np.asarray(filled, dtype=object)
    return SimulationLog(
        t=np.arange(last) * s.measure_dt,
        q=log_q[sl],
        v=log_v[sl],
        tool_position=log_p[sl],
        tool_rotation=log_R[sl],
        plan_position=log_pd[sl],
        contact_wrench=log_w[sl],
        base_wrench=log_b[sl],
        phase=log_phase[sl].astype(str),
        substeps=log_sub[sl],
        internals=packed,
        hole_found_time=supervisor.hole_found_time,
        inserted=supervisor.inserted,
        search_exhausted=supervisor.search_exhausted,
        environment=env,
    )
