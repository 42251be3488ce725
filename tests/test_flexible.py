"""Elastic joints in the plant (`plant.FlexibleJoints`): held against the stiffness model,
energy, the tool wrench, the sensed side, and bad input."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from spread import assert_close

from spacepeg import paper
from spacepeg.contact import Environment, HoleGeometry
from spacepeg.errors import ConfigurationError
from spacepeg.model import Arm
from spacepeg.plant import (
    SENSED,
    FixedBasePlant,
    FlexibleJoints,
    FreeFloatingPlant,
    JointSample,
    joint_model,
)
from spacepeg.servo import JointCommand
from spacepeg.simulate import ClosedLoop
from spacepeg.stiffness import DEFAULT_TORSIONAL, compliance

FAR = Environment(hole=HoleGeometry(surface_z=-10.0))  # the plate out of reach
POSTURES = {
    "a": np.array([0.3, -0.4, 0.2, 1.2, -0.3, 0.6, 0.1]),
    "b": np.array([-0.5, 0.3, -0.6, 1.8, 0.4, -0.2, 0.8]),
    "c": np.array([0.9, 0.6, 0.4, 0.9, -0.7, 0.9, -0.5]),
}
GAINS = {
    "uniform": np.full(7, 3000.0),
    "graded": np.array([8000.0, 6000.0, 5000.0, 3000.0, 1500.0, 1200.0, 1000.0]),
}


@pytest.fixture(scope="module")
def arm():
    return Arm.paper()


def _hold(q, kc, damping=150.0):
    n = q.size
    return JointCommand(np.zeros(n), q.copy(), np.zeros(n), np.diag(kc), np.eye(n) * damping)


def _settled_deflection(plant, q, kc, wrench, steps=4000):
    """The tool's settled twist [m; rad] (world axes) under `wrench` with the servo holding
    q, and the largest joint rate at the end [rad/s]."""
    start = plant.reset(q).tool.copy()
    plant.set_tool_wrench(wrench)
    cmd = _hold(q, kc)
    for k in range(steps):
        state = plant.step(cmd, k * 1e-3, 1e-3)
    tool = state.tool
    rotation = pin.log3(tool.rotation @ start.rotation.T)
    return np.concatenate([tool.translation - start.translation, rotation]), start


@pytest.mark.slow
@pytest.mark.parametrize("posture", sorted(POSTURES))
@pytest.mark.parametrize("gains", sorted(GAINS))
def test_settled_deflection_is_the_stiffness_models(arm, posture, gains):
    """Under a constant tool wrench the flexible plant settles where C = C_C + C_J predicts
    (torsion only: bending very large, no links), the rigid plant where C_C does: within 2 %
    of the deflection's size, at postures and gains other than the paper's."""
    q, kc = POSTURES[posture], GAINS[gains]
    wrench = np.array([6.0, -8.0, 15.0, 0.4, -0.3, 0.2])
    for joints, torsional in (("flexible", DEFAULT_TORSIONAL), ("rigid", 1e15)):
        plant = FixedBasePlant(arm, FAR, q, joints=joints)
        twist, start = _settled_deflection(plant, q, kc, wrench)
        model = compliance(arm, q, kc, torsional=torsional, bending=1e15, links={})
        predicted = model.expressed_in(start.rotation).total @ wrench
        error = np.linalg.norm(twist[:3] - predicted[:3]) / np.linalg.norm(predicted[:3])
        assert error < 0.02, (joints, twist[:3], predicted[:3])
        error = np.linalg.norm(twist[3:] - predicted[3:]) / np.linalg.norm(predicted[3:])
        assert error < 0.02, (joints, twist[3:], predicted[3:])


def test_the_joint_springs_add_the_torsion_compliance(arm):
    """The flexible plant is softer than the rigid one by C_J (one posture, fast)."""
    q, kc = POSTURES["a"], GAINS["uniform"]
    wrench = np.array([0.0, 0.0, 20.0, 0.0, 0.0, 0.0])
    rigid, _ = _settled_deflection(FixedBasePlant(arm, FAR, q), q, kc, wrench, 2500)
    flexible, start = _settled_deflection(
        FixedBasePlant(arm, FAR, q, joints="flexible"), q, kc, wrench, 2500
    )
    joint = compliance(arm, q, kc, bending=1e15, links={}).expressed_in(start.rotation).joint
    extra = flexible[:3] - rigid[:3]
    np.testing.assert_allclose(extra, (joint @ wrench)[:3], rtol=0.03, atol=2e-7)


def _passive_energy(plant, steps, wind=0.5e-3):
    """Kinetic (links and motors) plus spring energy [J] over `steps` 1 ms steps of a
    passive flexible arm released with the motors `wind` [rad] ahead of the links (0.5 mrad:
    25 N m on each spring, link rates up to 2 rad/s), zero command."""
    joints = plant.joints
    n = plant.n
    zero = JointCommand(np.zeros(n), np.zeros(n), np.zeros(n), np.zeros((n, n)), np.zeros((n, n)))
    q0 = plant.q0
    plant.reset()
    joints.theta = q0 + wind  # wound-up springs: the motors ahead of the links
    model, data = plant.model, plant.data
    out = []
    for k in range(steps):
        state = plant.step(zero, k * 1e-3, 1e-3)
        q, v = state.sections["joints"]
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        motors = 0.5 * np.sum(joints.rotor_inertia * state.v**2)
        out.append(0.5 * v @ M @ v + motors + joints.energy(q))
    return np.array(out)


@pytest.mark.slow
def test_a_passive_flexible_arm_keeps_its_energy(arm):
    """Zero command, no contact, no damping: the energy of links, motors and springs stays
    within 1 % of its start over 2 s, drift included (the trapezoidal rule
    keeps the springs' energy at any sub-step; what drifts is the arm's M and b held over each
    1 ms step, as the square of the rates: docs/stiffness.md)."""
    plant = FixedBasePlant(arm, FAR, POSTURES["a"], joints=FlexibleJoints(damping=0.0))
    energy = _passive_energy(plant, 2000)
    assert energy[0] > 0.04  # the wound-up springs carry 0.044 J
    spread = (energy.max() - energy.min()) / energy[0]
    assert spread < 0.01, spread
    drift = abs(energy[-200:].mean() - energy[:200].mean()) / energy[0]
    assert drift < 0.01, drift


def test_structural_damping_takes_energy_out(arm):
    plant = FixedBasePlant(arm, FAR, POSTURES["a"], joints="flexible")
    energy = _passive_energy(plant, 300)
    assert energy[-1] < 0.5 * energy[0]
    assert np.all(np.diff(energy) < 1e-9 * energy[0])  # a passive damped system never gains


def test_the_servo_sees_the_motor_side(arm):
    """SENSED: the state's q, v are the motors'; the links' are the "joints" section; under a
    tool load the two differ by the springs' twist tau / K_T."""
    assert SENSED == "motor"
    q, kc = POSTURES["b"], GAINS["uniform"]
    plant = FixedBasePlant(arm, FAR, q, joints="flexible")
    state = plant.reset(q)
    assert isinstance(state.sections["joints"], JointSample)
    np.testing.assert_array_equal(state.q, state.sections["joints"].link_angle)
    wrench = np.array([0.0, 0.0, 20.0, 0.0, 0.0, 0.0])
    plant.set_tool_wrench(wrench)
    cmd = _hold(q, kc)
    for k in range(2500):
        state = plant.step(cmd, k * 1e-3, 1e-3)
    links = state.sections["joints"].link_angle
    J = arm.jacobian(links, frame="local_world_aligned")
    np.testing.assert_allclose(links - state.q, J.T @ wrench / DEFAULT_TORSIONAL, atol=2e-7)
    np.testing.assert_allclose(state.q - q, J.T @ wrench / kc, rtol=0.02, atol=2e-7)


def test_tool_wrench_on_a_floating_base_changes_the_momentum(arm):
    """An external tool wrench is the system's only load: the momentum grows by its impulse."""
    plant = FreeFloatingPlant(arm, FAR, POSTURES["a"], joints="flexible")
    plant.reset()
    force = np.array([2.0, 0.0, 0.0])
    plant.set_tool_wrench(np.concatenate([force, np.zeros(3)]))
    n = plant.n
    zero = JointCommand(np.zeros(n), POSTURES["a"], np.zeros(n), np.eye(n) * 500, np.eye(n) * 50)
    for k in range(200):
        plant.step(zero, k * 1e-3, 1e-3)
    np.testing.assert_allclose(plant.momentum[:3], 0.2 * force, rtol=1e-9, atol=1e-12)


def test_a_closed_loop_on_flexible_joints_logs_the_links(arm):
    from fixture_control import FixtureImpedance

    from spacepeg.model import perturbed_arm

    Km = compliance(arm, paper.Q_INI1, 5000.0).stiffness
    env = Environment.default(center=paper.X_DST_POSITION[:2] + np.array([0.004, 0.002]))
    plant = FixedBasePlant(arm, env, paper.Q_INI1, joints="flexible")
    loop = ClosedLoop(plant, FixtureImpedance(perturbed_arm(arm, seed=0), Km), t_end=1.0)
    loop.reset()
    while not loop.done:
        loop.step()
    log = loop.log()
    assert log.sections["joints"].link_angle.shape == log.q.shape
    assert set(log.section_arrays()) == {"joints_link_angle", "joints_link_rate"}


def test_bad_joint_input(arm):
    with pytest.raises(ConfigurationError, match="joints"):
        joint_model("springy")
    with pytest.raises(ConfigurationError, match="stiffness"):
        FixedBasePlant(arm, FAR, paper.Q_INI1, joints=FlexibleJoints(stiffness=-1.0))
    with pytest.raises(ConfigurationError, match="rotor_inertia"):
        FixedBasePlant(arm, FAR, paper.Q_INI1, joints=FlexibleJoints(rotor_inertia=np.nan))
    with pytest.raises(ConfigurationError, match="frozen"):
        FixedBasePlant(arm, FAR, paper.Q_INI1, joints="flexible", integrator="full")
    plant = FixedBasePlant(arm, FAR, paper.Q_INI1)
    with pytest.raises(ConfigurationError, match="tool wrench"):
        plant.set_tool_wrench([1.0, 2.0])
    with pytest.raises(ConfigurationError, match="tool wrench"):
        plant.set_tool_wrench([np.nan] * 6)


@pytest.mark.paths
def test_the_compiled_elastic_period_is_the_pinocchio_step(arm):
    """The compiled period on elastic joints (`_plant_kernels.frozen_period`) against one
    Pinocchio evaluation per step (`dynamics="pinocchio"`): the same run to 3e-9 rad, in contact
    too (the fixture's reference run, 3 s past the landing), and the base wrench to 3e-5 of its
    largest value (1 mN on 32 N).

    Tolerances: about 10x the largest drift over the BLAS kernels (benchmarks/kernel_spread.py:
    2.7e-10 rad and 2.4e-6 under Prescott and Nehalem, 1e-13 rad and 3e-10 under Haswell); the
    base wrench drifts most at contact onsets, where a 1e-10 m change in the peg's position
    moves the Hertz force by parts in 1e6."""
    from fixture_control import LANDING, FixtureImpedance

    from spacepeg.model import perturbed_arm
    from spacepeg.simulate import simulate_assembly

    Km = compliance(arm, paper.Q_INI1, 5000.0).stiffness
    env = Environment.default(center=paper.X_DST_POSITION[:2] + np.array([0.004, 0.002]))
    logs = []
    for dynamics in ("compiled", "pinocchio"):
        plant = FixedBasePlant(arm, env, paper.Q_INI1, joints="flexible", dynamics=dynamics)
        assert plant.dynamics == dynamics
        controller = FixtureImpedance(perturbed_arm(arm, seed=0), Km)
        logs.append(simulate_assembly(plant, controller, t_end=paper.PLANNING_TIME + LANDING))
    fast, ref = logs
    assert fast.contact_peak.max() > 10.0  # the run presses on the plate
    assert_close("q", fast.q, ref.q, 3e-9, scale=1.0)
    assert_close("link_angle", fast.sections["joints"].link_angle,
                 ref.sections["joints"].link_angle, 3e-9, scale=1.0)  # fmt: skip
    assert_close("base_wrench", fast.base_wrench, ref.base_wrench, 3e-5,
                 scale=np.abs(ref.base_wrench).max())  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("n", [1, 2, 3])
def test_the_experiments_insert_on_flexible_joints(n):
    """Issue 23: every experiment inserts on elastic joints in the paper's scenario and with
    the hole at the corners of the +-5 mm square (benchmarks/flexible_experiments.py)."""
    from spacepeg.experiments import run_experiment

    offsets = ["paper"] + [(x, y, 0.0) for x in (-5e-3, 5e-3) for y in (-5e-3, 5e-3)]
    for offset in offsets:
        r = run_experiment(n, hole_offset=offset, joints="flexible")
        assert r.metrics.inserted, offset
        assert r.log.sections["joints"].link_angle.shape == r.log.q.shape
