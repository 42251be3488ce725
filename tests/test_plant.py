"""`spacepeg.plant`: the free-floating plant's momentum balance, its fixed-base limit, the
servo law and the integration settings of both plants."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
from fixture_control import LANDING, FixtureImpedance
from spread import assert_close, assert_rel

from spacepeg import paper
from spacepeg.contact import Environment, HoleGeometry, PegGeometry
from spacepeg.errors import ConfigurationError
from spacepeg.floating import SpacecraftBase
from spacepeg.model import perturbed_arm
from spacepeg.plant import FixedBasePlant, FreeFloatingPlant, Plant
from spacepeg.servo import JointCommand
from spacepeg.simulate import simulate_assembly
from spacepeg.stiffness import compliance

OFFSET = np.array([0.004, 0.002])
"""The test fixture's reference hole offset from x_dst [m]: a search, then insertion."""


@pytest.fixture(scope="module")
def arm(paper_arm):
    return paper_arm


@pytest.fixture(scope="module")
def fixture(arm):
    Km = compliance(arm, paper.Q_INI1, 5000.0).stiffness
    return lambda: FixtureImpedance(perturbed_arm(arm, seed=0), Km)


@pytest.fixture(scope="module")
def env():
    return Environment.default(center=paper.X_DST_POSITION[:2] + OFFSET)


@pytest.fixture(scope="module")
def floating_run(arm, fixture, env):
    """4 s on the default 500 kg bus: approach, landing, settle, into the search."""
    plant = FreeFloatingPlant(arm, env, paper.Q_INI1)
    return plant, simulate_assembly(plant, fixture(), t_end=4.0 + LANDING)


def _momentum(plant: FreeFloatingPlant, log) -> np.ndarray:
    """Pinocchio's momentum of bus + arm + peg at every logged state, world axes, about the
    world origin [kg m/s; kg m^2/s], (N, 6): from the logged base and joint states alone."""
    farm, out = plant.farm, []
    for k in range(len(log.t)):
        q = farm.configuration(pin.SE3(log.base_rotation[k], log.base_position[k]), log.q[k])
        v = np.concatenate([log.base_twist[k], log.v[k]])
        hg = pin.computeCentroidalMomentum(farm.model, farm.data, q, v)
        c = farm.data.com[0]
        out.append(np.concatenate([hg.linear, hg.angular + np.cross(c, hg.linear)]))
    return np.array(out)


def test_plants_follow_the_protocol(arm, env):
    assert isinstance(FixedBasePlant(arm, env, paper.Q_INI1), Plant)
    assert isinstance(FreeFloatingPlant(arm, env, paper.Q_INI1), Plant)


def test_floating_momentum_changes_by_the_contact_impulse(floating_run):
    """Total momentum of bus + arm + peg = the sum of the contact impulses, to 1e-9 relative."""
    plant, log = floating_run
    assert np.abs(log.contact_wrench[:, 2]).max() > 20.0  # it pressed on the plate
    h = _momentum(plant, log)
    impulse = np.cumsum(log.contact_impulse, axis=0)
    scale = np.abs(impulse).max(axis=0)
    assert scale[2] > 1.0  # [N s]: the press moved the system
    np.testing.assert_allclose(h, impulse, rtol=0, atol=1e-9 * np.abs(impulse).max())
    # the linear impulse is the logged mean contact force times the step, independently
    dt = log.t[1] - log.t[0]
    force = np.cumsum(log.contact_wrench[:, :3] * dt, axis=0)
    np.testing.assert_allclose(impulse[:, :3], force, rtol=0, atol=1e-12 * scale[:3].max())
    # and the angular one is that force's moment about the world origin, to the tool's motion
    # within a step (micrometres)
    moment = np.cumsum(
        (log.contact_wrench[:, 3:] + np.cross(log.tool_position, log.contact_wrench[:, :3])) * dt,
        axis=0,
    )
    np.testing.assert_allclose(impulse[:, 3:], moment, rtol=0, atol=1e-4 * scale[3:].max())
    # the bus did move and turn
    assert np.linalg.norm(log.base_position - log.base_position[0], axis=1).max() > 1e-3
    assert np.linalg.norm(log.base_twist[:, 3:], axis=1).max() > np.deg2rad(0.05)


def test_floating_momentum_is_conserved_without_contact(arm, fixture):
    """The plate 1 m to the side: no contact, and the momentum stays zero to 1e-12."""
    far = Environment.default(center=paper.X_DST_POSITION[:2] + np.array([1.0, 0.0]))
    plant = FreeFloatingPlant(arm, far, paper.Q_INI1)
    log = simulate_assembly(plant, fixture(), t_end=2.0)
    assert not np.any(log.contact_wrench) and not np.any(log.contact_impulse)
    h = _momentum(plant, log)
    # the momentum scale of the motion: what the joint rates carry with the base held still
    farm = plant.farm
    arm_h = [
        pin.computeCentroidalMap(farm.model, farm.data, farm.configuration(pin.SE3.Identity(), q))[
            :, 6:
        ]
        @ v
        for q, v in zip(log.q, log.v, strict=True)
    ]
    scale = np.abs(arm_h).max()
    assert scale > 0.5  # [kg m/s or kg m^2/s]: the approach is a real motion
    assert np.abs(h).max() < 1e-12 * scale
    assert np.linalg.norm(log.base_position - log.base_position[0], axis=1).max() > 1e-4


def test_heavy_bus_recovers_the_fixed_base_plant(arm, fixture, env):
    """On a 1e9 kg bus the floating plant is the fixed-base plant: same path, same peaks."""
    fixed = simulate_assembly(
        FixedBasePlant(arm, env, paper.Q_INI1), fixture(), t_end=4.0 + LANDING
    )
    heavy = FreeFloatingPlant(arm, env, paper.Q_INI1, spacecraft=SpacecraftBase(mass=1e9))
    log = simulate_assembly(heavy, fixture(), t_end=4.0 + LANDING)
    np.testing.assert_array_equal(log.phase, fixed.phase)
    assert np.abs(log.tool_position - fixed.tool_position).max() < 1e-6
    f_fixed, f_heavy = (np.linalg.norm(x.contact_wrench[:, :3], axis=1) for x in (fixed, log))
    assert f_heavy.max() == pytest.approx(f_fixed.max(), rel=1e-3)
    b_fixed, b_heavy = (np.linalg.norm(x.base_wrench[:, :3], axis=1) for x in (fixed, log))
    assert b_heavy.max() == pytest.approx(b_fixed.max(), rel=1e-3)
    assert fixed.base_position is None and not fixed.floating


@pytest.mark.slow
def test_floating_frozen_matches_full(arm, fixture, env, floating_run):
    """The frozen sub-steps in the base's tangent space agree with Pinocchio at every one."""
    full = FreeFloatingPlant(arm, env, paper.Q_INI1, integrator="full")
    ref = simulate_assembly(full, fixture(), t_end=4.0 + LANDING)
    log = floating_run[1]
    np.testing.assert_array_equal(ref.phase, log.phase)
    # With the contact refinement (golden-section search of each sphere's deepest point) the
    # two integrators part by 6.4 um at the tool and 14 um at the bus over these 4 s, while the
    # bus moves 28 mm: 5e-4 of its motion. The bound is 1e-3 of the bus's displacement; the
    # peaks and the momentum balance below stay tight.
    scale = np.abs(ref.base_position - ref.base_position[0]).max()
    assert np.abs(ref.tool_position - log.tool_position).max() < 1e-3 * scale
    assert np.abs(ref.base_position - log.base_position).max() < 1e-3 * scale
    f_ref, f_log = (np.linalg.norm(x.contact_wrench[:, :3], axis=1) for x in (ref, log))
    assert f_log.max() == pytest.approx(f_ref.max(), rel=1e-3)
    h = _momentum(full, ref)
    impulse = np.cumsum(ref.contact_impulse, axis=0)
    np.testing.assert_allclose(h, impulse, rtol=0, atol=1e-9 * np.abs(impulse).max())


def test_sub_steps_use_the_simulated_peg_mass(arm, fixture):
    """A heavier peg has a slower contact mode: fewer sub-steps resolve it."""
    centre = tuple(paper.X_DST_POSITION[:2] + np.array([0.03, 0.0]))  # lands on the plate
    runs = []
    for mass in (5.0, 80.0):
        env = Environment(peg=PegGeometry(mass=mass), hole=HoleGeometry(center=centre))
        plant = FixedBasePlant(arm, env, paper.Q_INI1)
        assert plant.peg_mass == mass
        runs.append(simulate_assembly(plant, fixture(), t_end=3.5 + LANDING).substeps)
    light, heavy = runs
    assert light.max() > 1
    # omega_c = sqrt(k / m): 16 times the mass, a quarter of the sub-steps (to rounding up)
    assert heavy.max() <= np.ceil(light.max() / 4) + 1


def test_servo_terms_are_the_joint_command_law(rng):
    """The integrators' held terms tau_c + K_v t - K q - D v are `JointCommand.torque`."""
    from spacepeg.plant import RigidJoints

    n = 7
    X, Y = rng.normal(size=(2, n, n))
    cmd = JointCommand(rng.normal(size=n), rng.normal(size=n), rng.normal(size=n), X @ X.T,
                       Y @ Y.T)  # fmt: skip
    for pad in (0, 6):
        held = RigidJoints().hold(cmd, 0.3, pad=pad)
        for _ in range(5):
            q, v, t = rng.normal(size=n), rng.normal(size=n), rng.uniform(0.3, 0.31)
            qp, vp = np.concatenate([np.zeros(pad), q]), np.concatenate([np.zeros(pad), v])
            K, D, tau_c, Kv, elapsed = held.servo(t)
            tau = tau_c + Kv * elapsed - K @ qp - D @ vp
            np.testing.assert_allclose(tau[pad:], cmd.torque(q, v, t - 0.3), rtol=1e-12,
                                       atol=1e-12)  # fmt: skip
            assert not np.any(tau[:pad])  # the base is not actuated


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"spacecraft": "bus"}, "SpacecraftBase"),
        ({"base_pose": np.eye(4)}, "SE3"),
        ({"integrator": "rk4"}, "integrator"),
        ({"substep_factor": -1.0}, "substep_factor"),
        ({"q0": np.full(7, 9.0)}, "joint limits"),
    ],
)
def test_bad_floating_plant_settings(arm, env, kwargs, match):
    q0 = kwargs.pop("q0", paper.Q_INI1)
    with pytest.raises(ConfigurationError, match=match):
        FreeFloatingPlant(arm, env, q0, **kwargs)


@pytest.mark.parametrize("integrator", ["frozen", "full"])
def test_a_free_step_applies_the_joint_command_law(arm, rng, integrator):
    """Both integrators take `JointCommand.torque` (the reference servo law) implicitly: out
    of contact one 1 ms step is M (v+ - v) = h (torque(q + h v+, v+, elapsed) - b(q, v))."""
    far = Environment.default(center=paper.X_DST_POSITION[:2] + np.array([1.0, 0.0]))
    # one sub-step: the law of a single implicit step (the default takes plant.MIN_SUBSTEPS)
    plant = FixedBasePlant(arm, far, paper.Q_INI1, integrator=integrator, min_substeps=1)
    n, h = arm.n, 1e-3
    X, Y = rng.normal(size=(2, n, n))
    q_ref = paper.Q_INI1 + rng.normal(0.0, 0.01, n)
    cmd = JointCommand(rng.normal(0.0, 5.0, n), q_ref, rng.normal(0.0, 0.1, n),
                       X @ X.T * 100.0, Y @ Y.T)  # fmt: skip
    first = plant.step(cmd, 0.0, h)  # the command's hold starts here
    q, v = first.q.copy(), first.v.copy()
    state = plant.step(cmd, h, h)
    assert state.substeps == 1 and not state.in_contact
    M, b = arm.mass_matrix(q), arm.inverse_dynamics(q, v, np.zeros(n))
    np.testing.assert_allclose(state.q, q + h * state.v, rtol=0, atol=1e-15)
    tau = cmd.torque(state.q, state.v, h)  # elapsed since the command at the step's start
    np.testing.assert_allclose(M @ (state.v - v), h * (tau - b), rtol=0, atol=1e-12)


# --- the compiled dynamics of the fixed-base plant ------------------------------------------


def _pinocchio_terms(arm, q, v, a):
    """M, b, tool Jacobian (LOCAL_WORLD_ALIGNED), tool pose and the momentum rate about the
    world origin less the weight's wrench under gravity, from Pinocchio (what
    `_plant_kernels.chain_dynamics` must reproduce)."""
    model, data = arm.model, arm.model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    b = pin.nonLinearEffects(model, data, q, v)
    J = pin.computeFrameJacobian(model, data, q, arm.tool_id, pin.LOCAL_WORLD_ALIGNED)
    pin.forwardKinematics(model, data, q)
    tool = pin.updateFramePlacement(model, data, arm.tool_id)
    model_g = model.copy()
    model_g.gravity = pin.Motion.Zero()  # a momentum rate, not a weight
    data_g = model_g.createData()
    hg = pin.computeCentroidalMomentumTimeVariation(model_g, data_g, q, v, a).vector
    c = data_g.com[0]
    dh = np.concatenate([hg[:3], hg[3:] + np.cross(c, hg[:3])])
    weight = data_g.mass[0] * model.gravity.linear  # zero in orbit
    dh -= np.concatenate([weight, np.cross(c, weight)])
    return M, b, J, tool.translation.copy(), tool.rotation.copy(), dh


@pytest.mark.parametrize("gravity", [False, True])
def test_compiled_dynamics_match_pinocchio(arm, gravity):
    from spacepeg._plant_kernels import chain_dynamics
    from spacepeg.model import Arm, chain_of

    if gravity:  # the same arm under 1 g: b carries the weight (the space arm has none)
        model = arm.model.copy()
        model.gravity = pin.Motion(np.array([0.0, 0.0, -9.81, 0.0, 0.0, 0.0]))
        arm = Arm(model, arm.tool_frame, gravity=True)
    chain = chain_of(arm)
    rng = np.random.default_rng(7)
    n = arm.n
    for _ in range(20):
        q, v, a = rng.uniform(-3, 3, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n)
        out = (np.empty((n, n)), np.empty(n), np.empty((6, n)), np.empty(3), np.empty((3, 3)),
               np.empty(6))  # fmt: skip
        chain_dynamics(chain, q, v, a, out)
        for got, want in zip(out, _pinocchio_terms(arm, q, v, a), strict=True):
            scale = max(1.0, np.abs(want).max())
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * scale)


def test_chain_of_needs_a_serial_revolute_chain(arm, env):
    from spacepeg.floating import FloatingArm
    from spacepeg.model import chain_of

    assert chain_of(arm) is not None
    farm = FloatingArm.from_arm(arm, SpacecraftBase())  # a free-flyer root: not a chain
    assert chain_of(SimpleNamespace(model=farm.model, tool_id=farm.tool_id)) is None
    with pytest.raises(ConfigurationError, match="dynamics"):
        FixedBasePlant(arm, env, paper.Q_INI1, integrator="full", dynamics="compiled")
    with pytest.raises(ConfigurationError, match="dynamics"):
        FixedBasePlant(arm, env, paper.Q_INI1, dynamics="numpy")
    assert FixedBasePlant(arm, env, paper.Q_INI1).dynamics == "compiled"
    assert FixedBasePlant(arm, env, paper.Q_INI1, integrator="full").dynamics == "pinocchio"


def test_compiled_step_is_one_step_of_advance(arm, env):
    """`step` and `advance` take the same compiled path: one step equals a period of one."""
    from spacepeg.plant import StepRecord
    from spacepeg.sensor import ForceSensor

    q0 = paper.Q_INI1
    n = arm.n
    command = JointCommand(np.full(n, 0.3), q0 + 0.01, np.zeros(n), 400.0 * np.eye(n),
                           20.0 * np.eye(n))  # fmt: skip
    one, many = FixedBasePlant(arm, env, q0), FixedBasePlant(arm, env, q0)
    record = StepRecord.zeros(5, n)
    many.advance(command, 0, 1e-3, 5, record, ForceSensor())
    for k in range(5):
        state = one.step(command, k * 1e-3, 1e-3)
        np.testing.assert_array_equal(state.q, record.q[k])
        np.testing.assert_array_equal(state.base_wrench, record.base_wrench[k])
        np.testing.assert_array_equal(state.tool.translation, record.tool_position[k])
    assert np.abs(record.q[-1] - q0).max() > 1e-4  # it moved


@pytest.mark.paths
def test_compiled_plant_matches_the_pinocchio_plant(arm, fixture, env):
    """The fixture's reference run (approach, landing, search, insertion) on both dynamics:
    the compiled twin changes the state by rounding only (far inside the step-halving
    tests' 2 %): joint angles to 5e-9 rad, the peak contact force to 5e-6 relative, the base
    wrench to 1e-5 of its largest value.

    Tolerances: at least 10x the largest drift over the BLAS kernels (benchmarks/
    kernel_spread.py: 3.9e-10 rad, 4.5e-7 and 8.0e-7, under SkylakeX and Haswell)."""
    logs = {}
    for dynamics in ("compiled", "pinocchio"):
        plant = FixedBasePlant(arm, env, paper.Q_INI1, dynamics=dynamics)
        logs[dynamics] = simulate_assembly(plant, fixture(), t_end=paper.PLANNING_TIME + LANDING)
    fast, ref = logs["compiled"], logs["pinocchio"]
    assert fast.inserted and ref.inserted
    assert fast.hole_found_time == ref.hole_found_time
    np.testing.assert_array_equal(fast.phase, ref.phase)
    np.testing.assert_array_equal(fast.substeps, ref.substeps)
    assert_close("q", fast.q, ref.q, 5e-9, scale=1.0)
    f_fast = np.linalg.norm(fast.contact_wrench[:, :3], axis=1)
    f_ref = np.linalg.norm(ref.contact_wrench[:, :3], axis=1)
    assert_rel("peak contact force", f_fast.max(), f_ref.max(), 5e-6)
    # impacts amplify rounding to parts in 1e7 here
    assert_close("base_wrench", fast.base_wrench, ref.base_wrench, 1e-5,
                 scale=np.abs(ref.base_wrench).max())  # fmt: skip


def test_fixture_terms_compiled_match_numpy(arm):
    """The test fixture's compiled algebra against its numpy reference."""
    from fixture_control import _fixture_terms, fixture_terms

    rng = np.random.default_rng(3)
    Km = compliance(arm, paper.Q_INI1, 5000.0).stiffness
    X = rng.normal(size=(6, 6))
    Bx = X @ X.T
    for _ in range(10):
        q, q_ref = paper.Q_INI1 + rng.normal(0, 0.2, 7), paper.Q_INI1 + rng.normal(0, 0.2, 7)
        pose = arm.tool_pose(q_ref)
        goal = pose * pin.exp6(pin.Motion(rng.normal(0, 0.01, 6)))
        args = (pose.rotation, pose.translation, goal.rotation, goal.translation,
                arm.jacobian(q_ref), q_ref, paper.Q_INI1.copy(), arm.jacobian(q), Km, Bx,
                np.array([50.0, 5.0]), rng.normal(size=6), rng.normal(size=6))  # fmt: skip
        for got, want in zip(_fixture_terms(*args), fixture_terms(*args), strict=True):
            np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-9 * np.abs(want).max())


def test_chain_of_a_one_joint_arm_matches_pinocchio():
    """A single revolute joint (Pinocchio hands its Jacobians back as vectors): the packed
    chain's dynamics are Pinocchio's; a prismatic joint is refused."""
    from spacepeg._plant_kernels import chain_dynamics
    from spacepeg.model import Arm, chain_of

    for joint_model, revolute in ((pin.JointModelRY(), True), (pin.JointModelPZ(), False)):
        model = pin.Model()
        joint = model.addJoint(0, joint_model, pin.SE3(np.eye(3), np.array([0.1, 0, 0.2])), "j")
        model.addJointFrame(joint)
        model.appendBodyToJoint(joint, pin.Inertia.FromBox(2.0, 0.1, 0.2, 0.3), pin.SE3.Identity())
        tool = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.4]))
        model.addFrame(pin.Frame("tool", joint, tool, pin.FrameType.OP_FRAME))
        arm = Arm(model, "tool")
        chain = chain_of(arm)
        assert (chain is not None) == revolute
        if revolute:
            q, v, a = np.array([0.7]), np.array([-1.3]), np.array([2.0])
            out = (np.empty((1, 1)), np.empty(1), np.empty((6, 1)), np.empty(3),
                   np.empty((3, 3)), np.empty(6))  # fmt: skip
            chain_dynamics(chain, q, v, a, out)
            for got, want in zip(out, _pinocchio_terms(arm, q, v, a), strict=True):
                np.testing.assert_allclose(got, np.reshape(want, got.shape), rtol=0, atol=1e-12)
