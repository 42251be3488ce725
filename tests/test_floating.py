"""`spacepeg.floating`: the arm on a free-floating bus — momentum, GJM, fixed-base limits."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from spacepeg import paper
from spacepeg.errors import ConfigurationError, ModelError
from spacepeg.floating import DEFAULT_BUS_SIDE, FloatingArm, SpacecraftBase
from spacepeg.free_flight import JointInterpolation, paper_approach, simulate_free_floating
from spacepeg.model import Arm

HUGE = 1e9
"""Bus mass [kg] standing in for a fixed base."""


@pytest.fixture(scope="module")
def farm(paper_arm) -> FloatingArm:
    """The paper's arm on the default 500 kg bus."""
    return FloatingArm.from_arm(paper_arm)


@pytest.fixture(scope="module")
def heavy(paper_arm) -> FloatingArm:
    """The paper's arm on a 1e9 kg bus (inertia scaled with the mass)."""
    return FloatingArm.from_arm(paper_arm, SpacecraftBase(mass=HUGE))


@pytest.fixture(scope="module")
def motion() -> JointInterpolation:
    """A large joint motion of 2.5 s from Q_INI1, every joint moving."""
    dq = np.deg2rad([25.0, -20.0, 30.0, -35.0, 40.0, 30.0, -45.0])
    return JointInterpolation(paper.Q_INI1, paper.Q_INI1 + dq, 2.5)


@pytest.fixture(scope="module")
def floating_run(farm, motion):
    """3 s free-floating run: 2.5 s of motion, then 0.5 s of holding."""
    return simulate_free_floating(farm, motion.q_start, motion, t_end=3.0)


def random_state(farm: FloatingArm, rng) -> tuple[np.ndarray, np.ndarray]:
    """A random base placement, joint angles near Q_INI1 and a random velocity."""
    base = pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-1, 1, 3)), rng.uniform(-1, 1, 3))
    q = farm.configuration(base, paper.Q_INI1 + 0.3 * rng.standard_normal(farm.n))
    return q, rng.standard_normal(farm.model.nv)


# ---------------------------------------------------------------- model and packing
@pytest.mark.parametrize("robot", ["paper_arm", "panda_arm"])
def test_model_matches_the_fixed_base_arm_at_the_identity_base(request, robot):
    arm: Arm = request.getfixturevalue(robot)
    farm = FloatingArm.from_arm(arm)
    assert (farm.model.nq, farm.model.nv, farm.n) == (7 + arm.n, 6 + arm.n, arm.n)
    q_j = 0.5 * (arm.lower + arm.upper)
    q = farm.configuration(pin.SE3.Identity(), q_j)
    assert farm.tool_pose(q).isApprox(arm.tool_pose(q_j), 1e-12)
    # the bus joins the arm's base_link on the root body; the moving links are unchanged
    bus_and_base = farm.model.inertias[1].mass
    assert bus_and_base == pytest.approx(500.0 + arm.model.inertias[0].mass)
    np.testing.assert_allclose(farm.mass_matrix(q)[6:, 6:], arm.mass_matrix(q_j), atol=1e-12)


def test_configuration_and_velocity_round_trip(farm, rng):
    base = pin.SE3(pin.rpy.rpyToMatrix(0.4, -0.3, 1.2), np.array([1.0, -2.0, 0.5]))
    q_j = rng.standard_normal(farm.n)
    q = farm.configuration(base, q_j)
    assert q.shape == (farm.model.nq,)
    back, q_j2 = farm.split_configuration(q)
    assert back.isApprox(base, 1e-12)
    np.testing.assert_array_equal(q_j2, q_j)
    twist, rates = rng.standard_normal(6), rng.standard_normal(farm.n)
    tw2, r2 = farm.split_velocity(farm.velocity(twist, rates))
    np.testing.assert_array_equal(tw2, twist)
    np.testing.assert_array_equal(r2, rates)
    # the base twist is LOCAL: its linear part, seen in the world, is R v
    v = farm.velocity(np.r_[1.0, 0, 0, 0, 0, 0], np.zeros(farm.n))
    dp = pin.integrate(farm.model, q, 1e-6 * v)[:3] - q[:3]
    np.testing.assert_allclose(dp / 1e-6, base.rotation[:, 0], atol=1e-9)


def test_default_bus_is_a_uniform_cube():
    bus = SpacecraftBase()
    np.testing.assert_allclose(bus.inertia, np.eye(3) * 500.0 * DEFAULT_BUS_SIDE**2 / 6)
    assert bus.mass == 500.0 and bus.inertia[0, 0] == pytest.approx(120.0)
    with pytest.raises(ValueError):
        bus.com[0] = 1.0  # frozen arrays


# ---------------------------------------------------------------- momentum
def test_momentum_is_conserved_and_the_com_stays_put(farm, motion, floating_run):
    log = floating_run
    # the arm's own momentum scale: what its joint rates carry with the base held still
    arm_h = []
    for q_j, qdot in zip(log.joint_angles, log.joint_rates, strict=True):
        q = farm.configuration(pin.SE3.Identity(), q_j)
        arm_h.append(pin.computeCentroidalMap(farm.model, farm.data, q)[:, 6:] @ qdot)
    arm_h = np.array(arm_h)
    lin_scale = np.linalg.norm(arm_h[:, :3], axis=1).max()
    ang_scale = np.linalg.norm(arm_h[:, 3:], axis=1).max()
    assert lin_scale > 1.0 and ang_scale > 1.0  # [kg m/s], [kg m^2/s]: a real motion
    assert np.linalg.norm(log.linear_momentum, axis=1).max() < 1e-6 * lin_scale
    assert np.linalg.norm(log.angular_momentum, axis=1).max() < 1e-6 * ang_scale
    drift = np.linalg.norm(log.center_of_mass - log.center_of_mass[0], axis=1)
    assert drift.max() < 1e-6
    # ... while the base did move and turn, and the joints followed their plan
    assert log.base_displacement.max() > 1e-3
    assert log.base_rotation_angle.max() > np.deg2rad(0.1)
    q_d = np.array([motion(t)[0] for t in log.t])
    assert np.abs(log.joint_angles - q_d).max() < 1e-4


def test_compiled_floating_dynamics_match_pinocchio(farm, paper_arm, panda_arm):
    """`_plant_kernels.floating_dynamics` (the bus a free-flyer root of the chain, what the
    compiled floating period steps with): Pinocchio's crba, nonLinearEffects, the tool's
    LOCAL_WORLD_ALIGNED Jacobian and pose, the centre of mass and the bus placement at random
    states, to 1e-12 of each term's scale."""
    from spacepeg._plant_kernels import floating_dynamics
    from spacepeg.model import floating_chain_of

    model, data = farm.model, farm.model.createData()
    chain = floating_chain_of(model, farm.tool_id)
    assert chain is not None
    rng = np.random.default_rng(11)
    for _ in range(10):
        q, v = random_state(farm, rng)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        b = pin.nonLinearEffects(model, data, q, v)
        J = pin.computeFrameJacobian(model, data, q, farm.tool_id, pin.LOCAL_WORLD_ALIGNED)
        tool = pin.updateFramePlacement(model, data, farm.tool_id)
        com = pin.centerOfMass(model, data, q) * data.mass[0]
        want = (M, b, J, tool.translation, tool.rotation, com, data.oMi[1].rotation,
                data.oMi[1].translation)  # fmt: skip
        for got, term in zip(floating_dynamics(chain, q, v), want, strict=True):
            scale = max(1.0, np.abs(term).max())
            np.testing.assert_allclose(got, term, rtol=0, atol=1e-12 * scale)
    # not a free flyer then a serial revolute chain: the Pinocchio path (the Panda's fingers
    # are prismatic joints)
    assert floating_chain_of(paper_arm.model, paper_arm.tool_id) is None
    panda = FloatingArm.from_arm(panda_arm)
    assert floating_chain_of(panda.model, panda.tool_id) is None
    heavy = pin.Model(model)  # a floating model under gravity: not the kernel's
    heavy.gravity = pin.Motion(np.array([0.0, 0.0, -9.81, 0.0, 0.0, 0.0]))
    assert floating_chain_of(heavy, farm.tool_id) is None


def test_compiled_free_flyer_helpers_match_pinocchio(farm, rng):
    """The compiled period's retraction and attitude error: `pinocchio.integrate` on the free
    flyer (to 1e-15) and `pinocchio.log3`, near zero, in general and near pi (to 1e-9)."""
    from spacepeg._plant_kernels import _free_flyer_integrate, _log3

    work = (np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty(4))
    out = np.empty(farm.model.nq)
    for scale in (1e-9, 1e-4, 1e-2, 1.0, 3.0):
        q, _ = random_state(farm, rng)
        dx = scale * rng.standard_normal(farm.model.nv)
        _free_flyer_integrate(q, dx, out, work)
        np.testing.assert_allclose(out, pin.integrate(farm.model, q, dx), rtol=0, atol=1e-15)
    for angle in (0.0, 1e-9, 1e-5, 0.3, 2.0, np.pi - 1e-4, np.pi - 1e-7):
        axis = rng.standard_normal(3)
        R = pin.exp3(angle * axis / np.linalg.norm(axis))
        np.testing.assert_allclose(_log3(R), pin.log3(R), rtol=0, atol=1e-9)


def test_momentum_matches_its_definition(farm, rng):
    q, v = random_state(farm, rng)
    h = farm.momentum(q, v)
    # linear: sum of m_i times the COM velocity of each body; here via the total COM velocity
    pin.centerOfMass(farm.model, farm.data, q, v)
    mass = sum(farm.model.inertias[i].mass for i in range(1, farm.model.njoints))
    np.testing.assert_allclose(h.linear, mass * farm.data.vcom[0], atol=1e-10)
    # angular about the COM: sum over bodies of (c_i - c) x m_i v_ci + R_i I_i w_i
    pin.forwardKinematics(farm.model, farm.data, q, v)
    com = farm.center_of_mass(q)
    L = np.zeros(3)
    for i in range(1, farm.model.njoints):
        Y, oMi = farm.model.inertias[i], farm.data.oMi[i]
        vi = farm.data.v[i]  # body twist in joint frame i
        c_w = oMi.act(Y.lever)
        v_c = oMi.rotation @ (vi.linear + np.cross(vi.angular, Y.lever))
        L += Y.mass * np.cross(c_w - com, v_c) + oMi.rotation @ Y.inertia @ vi.angular
    np.testing.assert_allclose(h.angular, L, atol=1e-10)


def test_momentum_rate_is_the_tool_wrench(farm, rng):
    """Newton-Euler of the whole system: dh/dt = f_tool (moved to the COM), whatever tau."""
    q, v = random_state(farm, rng)
    f_tool = np.array([5.0, -3.0, 30.0, 1.0, 0.5, -0.2])
    a = farm.forward_dynamics(q, v, 40 * rng.standard_normal(farm.n), f_tool)
    pin.computeCentroidalMomentumTimeVariation(farm.model, farm.data, q, v, a)
    r = farm.tool_pose(q).translation - farm.center_of_mass(q)
    np.testing.assert_allclose(farm.data.dhg.linear, f_tool[:3], atol=1e-9)
    np.testing.assert_allclose(
        farm.data.dhg.angular, f_tool[3:] + np.cross(r, f_tool[:3]), atol=1e-9
    )


def test_inverse_dynamics_inverts_forward_dynamics(farm, rng):
    q, v = random_state(farm, rng)
    a_j, f_tool = rng.standard_normal(farm.n), rng.standard_normal(6)
    tau = farm.inverse_dynamics(q, v, a_j, f_tool)
    np.testing.assert_allclose(farm.forward_dynamics(q, v, tau, f_tool)[6:], a_j, atol=1e-9)


# ---------------------------------------------------------------- generalized Jacobian
def test_generalized_jacobian_against_finite_differences(farm, rng):
    q, _ = random_state(farm, rng)
    qdot = rng.standard_normal(farm.n)
    # zero momentum from the centroidal map (CCRBA), independent of the crba blocks
    A = pin.computeCentroidalMap(farm.model, farm.data, q)
    v_b = -np.linalg.solve(A[:, :6], A[:, 6:] @ qdot)
    v = np.concatenate([v_b, qdot])
    np.testing.assert_allclose(farm.zero_momentum_velocity(q, qdot), v, atol=1e-12)
    h = 1e-6
    plus = farm.tool_pose(pin.integrate(farm.model, q, h * v))
    minus = farm.tool_pose(pin.integrate(farm.model, q, -h * v))
    twist = np.concatenate(
        [
            (plus.translation - minus.translation) / (2 * h),
            pin.log3(plus.rotation @ minus.rotation.T) / (2 * h),
        ]
    )
    J = farm.generalized_jacobian(q)
    np.testing.assert_allclose(J @ qdot, twist, atol=1e-7)
    R = farm.tool_pose(q).rotation
    J_local = farm.generalized_jacobian(q, "local")
    np.testing.assert_allclose(J_local[:3], R.T @ J[:3], atol=1e-12)
    np.testing.assert_allclose(J_local[3:], R.T @ J[3:], atol=1e-12)


def test_generalized_jacobian_predicts_a_short_free_floating_motion(farm, paper_arm):
    """Start with tiny joint rates and a reacting base (zero momentum), let it coast 20 ms."""
    q = farm.configuration(pin.SE3.Identity(), paper.Q_INI1)
    qdot = 1e-3 * np.array([1.0, -2.0, 1.5, 1.0, -1.0, 2.0, 0.5])
    v = farm.zero_momentum_velocity(q, qdot)
    q1, v1 = q, v
    for _ in range(20):
        q1, v1 = farm.step(q1, v1, np.zeros(farm.n), 1e-3)
    moved = farm.tool_pose(q1).translation - farm.tool_pose(q).translation
    predicted = 0.02 * farm.generalized_jacobian(q)[:3] @ qdot
    np.testing.assert_allclose(moved, predicted, rtol=0, atol=1e-4 * np.linalg.norm(predicted))
    fixed = 0.02 * paper_arm.jacobian(paper.Q_INI1, "local_world_aligned")[:3] @ qdot
    assert np.linalg.norm(moved - fixed) > 1e-2 * np.linalg.norm(fixed)  # the base matters


# ---------------------------------------------------------------- fixed-base limit
def test_heavy_bus_recovers_the_fixed_base_arm(farm, heavy, paper_arm, rng):
    q_j = paper.Q_INI1 + 0.3 * rng.standard_normal(7)
    qh = heavy.configuration(pin.SE3.Identity(), q_j)
    q5 = farm.configuration(pin.SE3.Identity(), q_j)
    J, M = paper_arm.jacobian(q_j, "local_world_aligned"), paper_arm.mass_matrix(q_j)
    np.testing.assert_allclose(heavy.generalized_jacobian(qh), J, atol=1e-5 * np.abs(J).max())
    np.testing.assert_allclose(heavy.generalized_inertia(qh), M, atol=1e-5 * np.abs(M).max())
    # ... which the 500 kg bus does not
    assert np.abs(farm.generalized_jacobian(q5) - J).max() > 1e-2 * np.abs(J).max()
    assert np.abs(farm.generalized_inertia(q5) - M).max() > 1e-2 * np.abs(M).max()


def test_heavy_bus_reaction_is_the_arm_base_wrench(heavy, paper_arm, rng):
    q_j = paper.Q_INI1 + 0.3 * rng.standard_normal(7)
    qdot, tau = rng.standard_normal(7), 50.0 * rng.standard_normal(7)
    f_tool = np.array([5.0, -3.0, 30.0, 1.0, 0.5, -0.2])
    q = heavy.configuration(pin.SE3.Identity(), q_j)
    a = heavy.forward_dynamics(q, heavy.velocity(np.zeros(6), qdot), tau, f_tool)
    a_fixed = paper_arm.forward_dynamics(q_j, qdot, tau, f_tool)
    np.testing.assert_allclose(a[6:], a_fixed, atol=1e-6 * np.abs(a_fixed).max())
    wrench = paper_arm.base_wrench(q_j, qdot, a[6:], f_tool)
    # the bus at rest: m a_com = force of the arm ON it (its twist is zero, so no w x terms)
    a_com = a[:3] + np.cross(a[3:6], heavy.base.com)
    force = heavy.base.mass * a_com
    np.testing.assert_allclose(force, wrench[:3], atol=1e-5 * np.abs(wrench[:3]).max())
    assert np.abs(wrench[:3]).max() > 10.0  # [N]
    # and the full spatial version, with the torque about the base origin
    reaction = heavy.model.inertias[1] * pin.Motion(a[:6])
    np.testing.assert_allclose(reaction.vector, wrench, atol=1e-5 * np.abs(wrench).max())


# ---------------------------------------------------------------- the paper's approach
def test_paper_approach_lowers_the_tool_130_mm(paper_arm):
    approach = paper_approach(paper_arm)
    start, end = (paper_arm.tool_pose(q) for q in (approach.q_start, approach.q_end))
    np.testing.assert_allclose(end.translation - start.translation, [0, 0, -0.13], atol=1e-9)
    q0, v0, _ = approach(0.0)
    q1, v1, a1 = approach(approach.duration + 1.0)
    np.testing.assert_allclose(q0, paper.Q_INI1)
    np.testing.assert_allclose(q1, approach.q_end)
    assert not np.any(v0) and not np.any(v1) and not np.any(a1)
    with pytest.raises(ValueError):
        approach.q_start[0] = 1.0  # frozen, and paper.Q_INI1 is not shared
    assert approach.q_start is not paper.Q_INI1


def test_joint_interpolation_derivatives_match_finite_differences():
    traj = JointInterpolation(np.zeros(2), np.array([1.0, -2.0]), 2.5)
    h = 1e-6
    for t in (0.2, 0.5 + 1e-3, 1.3, 2.2):
        _, v, a = traj(t)
        np.testing.assert_allclose((traj(t + h)[0] - traj(t - h)[0]) / (2 * h), v, atol=1e-6)
        np.testing.assert_allclose((traj(t + h)[1] - traj(t - h)[1]) / (2 * h), a, atol=1e-4)
    assert traj(1.25)[0] == pytest.approx([0.5, -1.0])


def test_paper_approach_moves_the_default_bus_by_millimetres(farm, paper_arm):
    approach = paper_approach(paper_arm)
    log = simulate_free_floating(farm, approach.q_start, approach, t_end=2.5)
    # measured 4.6 mm and 0.41 deg (docs/floating.md); bounds a factor ~2 around them
    assert 2e-3 < log.base_displacement[-1] < 1e-2
    assert np.deg2rad(0.2) < log.base_rotation_angle[-1] < np.deg2rad(0.8)
    planned = paper_arm.tool_pose(approach.q_end).translation
    assert np.linalg.norm(log.tool_position[-1] - planned) > 5e-3  # fixed-base IK misses


def test_fixed_base_feedforward_tracks_worse_but_keeps_momentum(farm, motion, floating_run):
    log = simulate_free_floating(
        farm, motion.q_start, motion, t_end=3.0, fixed_base_feedforward=True
    )
    q_d = np.array([motion(t)[0] for t in log.t])
    err_fixed = np.abs(log.joint_angles - q_d).max()
    err_floating = np.abs(floating_run.joint_angles - q_d).max()
    assert err_fixed > 3 * err_floating
    assert np.abs(log.linear_momentum).max() < 1e-9  # internal torques: still no momentum


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "kwargs",
    [
        {"mass": -1.0},
        {"mass": 0.0},
        {"mass": float("nan")},
        {"inertia": np.diag([1.0, 1.0, -1.0])},  # not positive definite
        {"inertia": np.diag([1.0, 1.0, 3.0])},  # I3 > I1 + I2: no rigid body
        {"inertia": np.array([[1.0, 0.5, 0], [0, 1.0, 0], [0, 0, 1.0]])},  # not symmetric
        {"inertia": np.eye(2)},
        {"inertia": np.full((3, 3), np.nan)},
        {"com": [0.0, 0.0]},
        {"com": [0.0, np.nan, 0.0]},
    ],
)
def test_bad_spacecraft_base_raises(kwargs):
    with pytest.raises(ConfigurationError):
        SpacecraftBase(**kwargs)


def test_bad_states_raise(farm):
    q = farm.configuration(pin.SE3.Identity(), paper.Q_INI1)
    v = np.zeros(farm.model.nv)
    bad_quat = q.copy()
    bad_quat[3:7] = [0.0, 0.0, 0.0, 2.0]
    nan_q = q.copy()
    nan_q[8] = np.nan
    cases = [
        lambda: farm.momentum(q[:-1], v),
        lambda: farm.momentum(nan_q, v),
        lambda: farm.center_of_mass(bad_quat),
        lambda: farm.forward_dynamics(q, v[:-1], np.zeros(farm.n)),
        lambda: farm.forward_dynamics(q, v, np.full(farm.n, np.nan)),
        lambda: farm.forward_dynamics(q, v, np.zeros(farm.n), f_tool=np.zeros(3)),
        lambda: farm.generalized_jacobian(q, "tool"),
        lambda: farm.configuration(np.eye(4), paper.Q_INI1),
        lambda: farm.configuration(pin.SE3.Identity(), paper.Q_INI1[:3]),
        lambda: JointInterpolation(paper.Q_INI1, paper.Q_INI1, 1.0, accel_time=0.6),
        lambda: JointInterpolation(paper.Q_INI1, paper.Q_INI1[:3], 1.0),
        lambda: simulate_free_floating(farm, paper.Q_INI1, lambda t: (0, 0, 0), t_end=-1.0),
        lambda: simulate_free_floating(farm, paper.Q_INI1, lambda t: (0, 0, 0), t_end=0.01),
    ]
    for case in cases:
        with pytest.raises(ConfigurationError):
            case()


def test_arm_without_urdf_raises(paper_arm):
    arm = Arm(paper_arm.model.copy(), "tool")
    with pytest.raises(ModelError):
        FloatingArm.from_arm(arm)
