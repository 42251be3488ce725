"""A spacecraft that behaves like one: the plate on the bus, the momentum bookkeeping, the
reaction wheels and runs that end with an outcome (issue 24)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from spread import assert_close, assert_rel

from spacepeg import paper
from spacepeg.contact import Environment, HoleGeometry
from spacepeg.errors import ConfigurationError
from spacepeg.experiment_setup import ExperimentSetup
from spacepeg.model import Arm, perturbed_arm
from spacepeg.plant import (
    AttitudeControl,
    BusTarget,
    ComposedPlant,
    FixedBasePlant,
    FloatingBase,
    FreeFloatingPlant,
)
from spacepeg.servo import JointCommand
from spacepeg.simulate import MANIPULABILITY_LIMIT, OUTCOMES, simulate_assembly
from spacepeg.stiffness import compliance

FAR = Environment(hole=HoleGeometry(surface_z=-10.0))


@pytest.fixture(scope="module")
def arm():
    return Arm.paper()


def _carried(plant):
    """The momentum the plant's state carries [kg m/s; kg m^2/s], world axes, about the world
    origin, from Pinocchio's M v."""
    q, v = plant.configuration()
    model, data = plant.model, plant.model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    pin.forwardKinematics(model, data, q)
    return data.oMi[1].act(pin.Force(M[:6] @ v)).vector


def _press_on_the_bus(arm, attitude=None, t_end=None):
    from fixture_control import LANDING, FixtureImpedance

    Km = compliance(arm, paper.Q_INI1, 5000.0).stiffness
    env = Environment.default(center=paper.X_DST_POSITION[:2] + np.array([0.004, 0.002]))
    plant = FreeFloatingPlant(arm, env, paper.Q_INI1, target="bus", attitude_control=attitude)
    controller = FixtureImpedance(perturbed_arm(arm, seed=0), Km)
    t_end = paper.PLANNING_TIME + LANDING if t_end is None else t_end
    return plant, simulate_assembly(plant, controller, t_end=t_end)


@pytest.mark.slow
def test_a_plate_on_the_bus_keeps_the_momentum(arm):
    """The contact with a bus-mounted plate is internal: the system's momentum stays zero to
    1e-9 through the press (the state carries it), while the contact is tens of newtons."""
    plant, log = _press_on_the_bus(arm)
    assert log.contact_peak.max() > 10.0 and log.inserted
    np.testing.assert_allclose(plant.momentum, 0.0, atol=1e-12)
    np.testing.assert_allclose(_carried(plant), 0.0, atol=1e-9)
    # the plate moves with the bus: the tool's depth in the bus frame is the insertion's
    assert np.abs(log.base_twist).max() > 0  # the bus does move


@pytest.mark.slow
def test_a_free_target_body_keeps_the_momentum_of_the_two(arm):
    """A plate on a free 500 kg body: the contact is internal to bus, arm and body; their
    momenta stay opposite to 1e-9 while the press pushes them apart."""
    from fixture_control import LANDING, FixtureImpedance

    from spacepeg.plant import TargetBody

    Km = compliance(arm, paper.Q_INI1, 5000.0).stiffness
    env = Environment.default(center=paper.X_DST_POSITION[:2] + np.array([0.004, 0.002]))
    plant = FreeFloatingPlant(arm, env, paper.Q_INI1, target=TargetBody(500.0))
    controller = FixtureImpedance(perturbed_arm(arm, seed=0), Km)
    log = simulate_assembly(plant, controller, t_end=paper.PLANNING_TIME + LANDING)
    assert log.contact_peak.max() > 10.0
    q, v = plant.configuration()
    model, data = plant.model, plant.model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    pin.forwardKinematics(model, data, q)
    bus = data.oMi[1].act(pin.Force(M[:6] @ v)).vector
    body = data.oMi[plant.base.body_joint].act(pin.Force(M[6 + plant.n :] @ v)).vector
    assert np.linalg.norm(body) > 1.0  # the body was pushed
    np.testing.assert_allclose(bus + body, 0.0, atol=1e-9)
    moved = log.sections["target"].position
    assert np.linalg.norm(moved[-1] - moved[0]) > 1e-3
    with pytest.raises(ConfigurationError, match="free target body"):
        FreeFloatingPlant(arm, env, paper.Q_INI1, target=TargetBody(), joints="flexible")
    with pytest.raises(ConfigurationError, match="target mass"):
        TargetBody(mass=0.0)


def test_the_projection_is_second_order_in_the_step(arm):
    """Each step's correction (the integrated state's momentum minus the exact one) shrinks
    as dt^2: a quarter per halving of the step, in free motion."""
    n, q0 = 7, paper.Q_INI1
    cmd = JointCommand(np.zeros(n), q0 + 0.3, np.zeros(n), 400.0 * np.eye(n), 40.0 * np.eye(n))
    means = []
    for dt in (1e-3, 5e-4, 2.5e-4):
        plant = ComposedPlant(arm, FAR, q0, base=FloatingBase())
        plant.reset()
        steps = round(0.5 / dt)
        corrections = [
            np.linalg.norm(plant.step(cmd, k * dt, dt).sections["momentum"].correction)
            for k in range(steps)
        ]
        means.append(np.mean(corrections))
    ratios = np.array(means[:-1]) / np.array(means[1:])
    np.testing.assert_allclose(ratios, 4.0, rtol=0.1)


def test_the_integrators_own_drift_without_the_projection(arm):
    """Zero torque, no contact, the projection off (FloatingBase(project=False)): the
    integrator's own momentum drifts by less than 1e-3 of the arm's momentum scale over 1 s
    and its kinetic energy by less than 1 % (docs/floating.md gives the figures)."""
    n, q0 = 7, paper.Q_INI1
    zero = JointCommand(np.zeros(n), q0, np.zeros(n), np.zeros((n, n)), np.zeros((n, n)))
    plant = ComposedPlant(arm, FAR, q0, base=FloatingBase(project=False))
    v0 = np.linspace(0.2, -0.2, n)  # joint rates [rad/s], the bus at zero momentum
    plant.reset(v0=v0)
    start = _carried(plant)
    q, v = plant.configuration()
    model, data = plant.model, plant.model.createData()

    def energy():
        q, v = plant.configuration()
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        return 0.5 * v @ M @ v

    e0 = energy()
    for k in range(1000):
        plant.step(zero, k * 1e-3, 1e-3)
    drift = np.linalg.norm(_carried(plant) - start)
    scale = np.linalg.norm(pin.crba(model, data, q)[6:, 6:] @ v[6:])  # the joints' momentum
    assert drift < 1e-3 * scale, (drift, scale)
    assert abs(energy() - e0) < 0.01 * e0, (energy(), e0)


@pytest.mark.slow
def test_reaction_wheels_hold_the_bus_within_their_limits(arm):
    control = AttitudeControl()
    _, free = _press_on_the_bus(arm)
    plant, held = _press_on_the_bus(arm, control)
    wheels = held.sections["wheels"]
    assert np.abs(wheels.torque).max() <= control.torque_limit + 1e-12
    assert np.abs(wheels.momentum).max() <= control.momentum_capacity + 1e-12

    def attitude(log):
        R0 = log.base_rotation[0]
        return max(np.linalg.norm(pin.log3(R0.T @ R)) for R in log.base_rotation)

    assert attitude(held) < attitude(free)
    # the wheels are inside the spacecraft: bus + arm + wheels keep their momentum (the
    # plant's state at its last step: the log stops inside the last control period)
    now = plant.base.sections(plant)
    total = plant.momentum[3:] + now["base"].rotation @ now["wheels"].momentum
    np.testing.assert_allclose(total, 0.0, atol=1e-9)


def test_wheel_limits_saturate():
    control = AttitudeControl(torque_limit=0.1, momentum_capacity=0.05)
    tau, held = control.torque(np.array([1.0, 0, 0]), np.zeros(3), np.array([0.049, 0, 0]), 0.1)
    assert held and tau[0] == pytest.approx(-0.01)  # only down to the capacity
    tau, held = control.torque(np.array([0.0, 1.0, 0]), np.zeros(3), np.zeros(3), 1e-3)
    assert not held and tau[1] == pytest.approx(-0.1)  # the torque limit


def test_targets_and_attitude_reject_bad_input(arm):
    with pytest.raises(ConfigurationError, match="floating base"):
        ComposedPlant(arm, BusTarget(FAR), paper.Q_INI1)
    with pytest.raises(ConfigurationError, match="frozen"):
        FreeFloatingPlant(arm, FAR, paper.Q_INI1, target="bus", integrator="full")
    with pytest.raises(ConfigurationError, match="target"):
        FreeFloatingPlant(arm, FAR, paper.Q_INI1, target="moon")
    with pytest.raises(ConfigurationError, match="attitude_control"):
        FloatingBase(attitude="wheels")
    with pytest.raises(ConfigurationError, match="kp"):
        AttitudeControl(kp=-1.0)
    with pytest.raises(ConfigurationError, match="bus"):
        ExperimentSetup(2, target="bus")
    with pytest.raises(ConfigurationError, match="attitude_control"):
        ExperimentSetup(2, attitude_control=AttitudeControl())
    assert ExperimentSetup(2, base="floating").target_name == "bus"
    assert ExperimentSetup(2).target_name == "world"
    assert FixedBasePlant(arm, FAR, paper.Q_INI1).target.name == "world"


@pytest.mark.slow
def test_a_world_target_run_ends_with_a_named_outcome():
    """Issue 24: the free bus pushed away by a world-fixed plate ends with an outcome, not an
    exception (it raised SimulationDiverged at 11-14 s before)."""
    from spacepeg.experiments import run_experiment

    r = run_experiment(2, hole_offset="paper", base="floating", target="world")
    assert r.metrics.outcome in OUTCOMES and r.metrics.outcome != "inserted"
    assert not r.metrics.inserted
    assert MANIPULABILITY_LIMIT == 0.2


@pytest.mark.slow
@pytest.mark.parametrize("n", [1, 2, 3])
def test_the_experiments_insert_with_the_plate_on_the_bus(n):
    """Issue 24: each experiment inserts in the paper's scenario with the plate on the bus,
    free and attitude-controlled, and the bus turns by less than a degree."""
    from spacepeg.experiments import run_experiment

    for control in (None, AttitudeControl()):
        r = run_experiment(n, hole_offset="paper", base="floating", attitude_control=control)
        assert r.metrics.inserted and r.metrics.outcome == "inserted"
        assert r.metrics.peak_base_attitude_error < 1.0
        if control is not None:
            assert r.metrics.peak_wheel_torque <= control.torque_limit + 1e-12


# --- the compiled floating period (`_plant_kernels.floating_period`) against Pinocchio's -------
def _columns(record):
    """Every log column of a `StepRecord` or `SimulationLog` by name, sections included."""
    out = {name: np.asarray(getattr(record, name), float)
           for name in ("q", "v", "tool_position", "tool_rotation", "contact_wrench",
                        "base_wrench", "substeps", "contact_impulse", "contact_peak")}  # fmt: skip
    for section, columns in record.sections.items():
        for name, column in columns._asdict().items():
            out[f"{section}.{name}"] = np.asarray(column, float)
    return out


def _assert_same_logs(fast, ref, rel, rows=None):
    """Every column of `fast` equals `ref`'s to `rel` of the column's largest value (at least
    1) over its first `rows` rows (all by default)."""
    a, b = _columns(fast), _columns(ref)
    assert a.keys() == b.keys()
    for name, want in b.items():
        assert_close(name, a[name][:rows], want[:rows], rel)


def _press(arm, dynamics, target, attitude, steps=400, load=None):
    """The tool pushed 20 N down (and 5 N sideways) from 1 mm above the plate, near the hole's
    rim, under a joint servo holding Q_INI1: 400 steps of 1 ms by control periods of 10,
    a tool wrench `load` (N; N m) over steps 200-250 if given; (plant, record)."""
    from spacepeg.sensor import ForceSensor

    q0, n = paper.Q_INI1, arm.n
    p = arm.tool_pose(q0).translation
    env = Environment(hole=HoleGeometry(center=(p[0] + 0.004, p[1] + 0.002), surface_z=p[2] - 1e-3))
    plant = FreeFloatingPlant(arm, env, q0, target=target, attitude_control=attitude,
                              dynamics=dynamics)  # fmt: skip
    J = arm.jacobian(q0, "local_world_aligned")
    cmd = JointCommand(J.T @ np.array([5.0, 0.0, -20.0, 0.0, 0.0, 0.0]), q0.copy(), np.zeros(n),
                       300.0 * np.eye(n), 20.0 * np.eye(n))  # fmt: skip
    record, sensor = plant.record(steps), ForceSensor()
    for k0 in range(0, steps, 10):
        if load is not None:
            plant.set_tool_wrench(load if 200 <= k0 < 250 else np.zeros(6))
        plant.advance(cmd, k0, 1e-3, 10, record, sensor)
    return plant, record


@pytest.mark.paths
@pytest.mark.parametrize("target", ["bus", "world"])
@pytest.mark.parametrize("wheels", [False, True])
def test_the_compiled_floating_period_is_the_pinocchio_plant(arm, target, wheels):
    """A press on the plate (hundreds of newtons at the impact, then sliding on the rim) on
    the compiled period and on Pinocchio's dynamics each step: every log column the same to
    1e-7 of its scale, and the momentum kept as on the reference path: zero with the plate
    on the bus, the contact's impulse with the plate in the world, the wheels' share taken
    by the wheels.

    Tolerance: about 10x the largest drift over the BLAS kernels (benchmarks/
    kernel_spread.py: the contact wrench's 1.0e-8 of its scale with wheels under SkylakeX,
    8e-9 with the plate in the world under Prescott; 4e-11 under Haswell; joint angles 2e-11
    rad at most)."""
    attitude = AttitudeControl() if wheels else None
    fast, a = _press(arm, "compiled", target, attitude)
    slow, b = _press(arm, "pinocchio", target, attitude)
    assert (fast.dynamics, slow.dynamics) == ("compiled", "pinocchio")
    assert b.in_contact.sum() > 200 and b.contact_peak.max() > 100.0
    _assert_same_logs(a, b, 1e-7)
    np.testing.assert_array_equal(a.in_contact, b.in_contact)
    np.testing.assert_allclose(fast.momentum, slow.momentum, rtol=0, atol=1e-9)
    np.testing.assert_allclose(_carried(fast), fast.momentum, rtol=0, atol=1e-9)
    # what the contact takes out: nothing with the plate on the bus (internal), its impulse
    # with the plate in the world; the wheels hold the rest of the angular momentum
    expected = np.zeros(6) if target == "bus" else a.contact_impulse.sum(axis=0)
    now = fast.base.sections(fast)
    held = now["base"].rotation @ now["wheels"].momentum if wheels else np.zeros(3)
    np.testing.assert_allclose(fast.momentum[:3], expected[:3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.momentum[3:] + held, expected[3:], rtol=0, atol=1e-9)
    if wheels:
        assert np.abs(held).max() > 1e-3  # the wheels did take some
    for name, section in slow.base.sections(slow).items():
        for got, want in zip(now[name], section, strict=True):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9, err_msg=name)


@pytest.mark.paths
def test_a_tool_wrench_hands_the_floating_period_over_to_pinocchio_and_back(arm):
    """While a tool wrench is set the compiled plant steps through Pinocchio (`set_tool_wrench`):
    the base's state passes from the compiled period to Pinocchio's steps and back, and the
    run stays the reference's to 3e-9 of each column's scale (about 10x the largest drift
    over the BLAS kernels, benchmarks/kernel_spread.py: 2.1e-10, the base wrench)."""
    load = np.array([0.0, 3.0, -10.0, 0.2, 0.0, 0.0])
    attitude = AttitudeControl()
    fast, a = _press(arm, "compiled", "bus", attitude, load=load)
    slow, b = _press(arm, "pinocchio", "bus", attitude, load=load)
    _assert_same_logs(a, b, 3e-9)
    np.testing.assert_allclose(fast.momentum, slow.momentum, rtol=0, atol=1e-9)


def _floating_runs(n, monkeypatch, **fields):
    """Experiment n, seed 1, on a floating base with `fields`, on the compiled period and on
    Pinocchio's dynamics: ((plant, log, metrics) for each)."""
    from functools import partial

    from spacepeg import experiment_setup
    from spacepeg.experiments import experiment_metrics

    runs = []
    for dynamics in ("compiled", "pinocchio"):
        plant_of = partial(FreeFloatingPlant, dynamics=dynamics)
        monkeypatch.setattr(experiment_setup, "FreeFloatingPlant", plant_of)
        setup = ExperimentSetup(n, seed=1, base="floating", **fields)
        a = experiment_setup.build_assembly(setup)
        assert a.plant.dynamics == dynamics
        log = simulate_assembly(a.plant, a.controller, a.task, a.sensor, a.task.time_limit)
        runs.append((a.plant, log, experiment_metrics(log)))
    return runs


_METRICS = ("peak_contact_force", "peak_base_force", "transition_peak", "transition_base_force",
            "peak_after_found", "peak_base_displacement", "peak_base_rate",
            "peak_base_attitude_error", "hole_found_time")  # fmt: skip


@pytest.mark.paths
@pytest.mark.slow
@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("wheels", [False, True])
def test_the_experiments_on_the_compiled_floating_period(n, wheels, monkeypatch):
    """Experiments 1-3 with the plate on the bus (free, and held by reaction wheels) on the
    compiled period and on Pinocchio's dynamics: the same phases and outcome, every log column
    to 2e-5 of its scale, the metrics to 1e-6, the momentum zero (bus + arm + peg + wheels).

    Tolerances: about 10x the largest drift over the BLAS kernels (benchmarks/
    kernel_spread.py: the log's 2.1e-6, the base wrench of experiment 3 under Prescott,
    Nehalem and SkylakeX, at contact onsets where 1e-10 m moves the Hertz force by parts in
    1e6; 1e-9 under Haswell; metrics 1.3e-9; joint angles 3e-11 rad)."""
    attitude = AttitudeControl() if wheels else None
    (fast, a, ma), (_, b, mb) = _floating_runs(n, monkeypatch, attitude_control=attitude)
    np.testing.assert_array_equal(a.phase, b.phase)
    assert a.outcome == b.outcome == "inserted" and ma.outcome == mb.outcome
    assert ma.wheel_saturated == mb.wheel_saturated
    _assert_same_logs(a, b, 2e-5)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-9)
    names = _METRICS + (("peak_wheel_torque", "peak_wheel_momentum") if wheels else ())
    for name in names:
        assert_rel(name, getattr(ma, name), getattr(mb, name), 1e-6, 1e-9)
    # bus + arm + peg carry nothing but what the wheels gave up (to the state, 1e-9)
    now = fast.base.sections(fast)
    held = now["base"].rotation @ now["wheels"].momentum if wheels else np.zeros(3)
    np.testing.assert_allclose(fast.momentum[:3], 0.0, atol=1e-12)
    np.testing.assert_allclose(fast.momentum[3:] + held, 0.0, atol=1e-12)
    np.testing.assert_allclose(_carried(fast), fast.momentum, atol=1e-9)


@pytest.mark.paths
@pytest.mark.slow
def test_a_world_target_experiment_on_the_compiled_floating_period(monkeypatch):
    """Experiment 2 with the plate in the world: the same phases and outcome, and every log
    column to 3e-8 of its scale through the landing and the search's first 0.3 s (about 10x
    the largest drift over the BLAS kernels, benchmarks/kernel_spread.py: 2.3e-9, the contact
    wrench under Haswell; joint angles 3e-13 rad). Later in the search
    the two part, as the Pinocchio path parts from itself: the sliding contact on a bus pushed
    away amplifies round-off (q0 moved by 1e-15 rad on the Pinocchio path moves the joint
    angles by 2e-5 rad by the end); the momentum stays the contact's impulse on both."""
    (fast, a, ma), (slow, b, mb) = _floating_runs(2, monkeypatch, target="world")
    np.testing.assert_array_equal(a.phase, b.phase)
    assert a.outcome == b.outcome and ma.outcome == mb.outcome
    rows = int(np.argmax(b.phase == "search")) + 300
    assert (b.contact_peak[:rows] > 0).sum() > 300
    _assert_same_logs(a, b, 3e-8, rows)
    for plant, log in ((fast, a), (slow, b)):
        impulse = log.contact_impulse.sum(axis=0)
        np.testing.assert_allclose(plant.momentum[:3], impulse[:3], atol=1e-9)
