"""`Arm` (spacepeg.model): kinematics, Jacobians, operational-space dynamics, base wrench, IK."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from spacepeg import paper
from spacepeg.errors import ConfigurationError, ModelError, SpacepegError, UnreachablePoseError
from spacepeg.model import (
    PAPER_URDF,
    Arm,
    OperationalSpace,
    example_robot_package_dir,
    example_robot_urdf,
)

FRAMES = ["local", "world", "local_world_aligned"]
PANDA_TCP = pin.SE3(pin.utils.rotate("z", -np.pi / 4), np.array([0.0, 0.0, 0.1034]))
"""The `panda_arm` fixture's tool offset from panda_link8 (see conftest.py)."""


def standard_dh_tool(q) -> np.ndarray:
    """Table 1 evaluated from the standard-DH formula, times the peg: flange Rx(pi) Tz(0.092)."""

    def rz(t):
        return np.array(
            [
                [np.cos(t), -np.sin(t), 0, 0],
                [np.sin(t), np.cos(t), 0, 0],
                [0, 0, 1, 0],
                [0, 0, 0, 1],
            ]
        )

    def rx(t):
        return np.array(
            [
                [1, 0, 0, 0],
                [0, np.cos(t), -np.sin(t), 0],
                [0, np.sin(t), np.cos(t), 0],
                [0, 0, 0, 1],
            ]
        )

    def tr(x, z):
        T = np.eye(4)
        T[0, 3], T[2, 3] = x, z
        return T

    # Table 1 as printed, in mm and degrees
    alpha = np.deg2rad([-90, 90, 0, 0, 90, -90, 0])
    a = np.array([0, 0, 544.9, 500.9, 0, 0, 0]) * 1e-3
    d = np.array([166.8, 183.1, -52.0, 0, 0, -121.1, 0]) * 1e-3
    T = np.eye(4)
    for i in range(7):
        T = T @ rz(q[i]) @ tr(0, d[i]) @ tr(a[i], 0) @ rx(alpha[i])
    return T @ rx(np.pi) @ tr(0, 0.092)


def random_q(arm: Arm, rng, margin: float = 0.05) -> np.ndarray:
    lo, hi = np.maximum(arm.lower, -np.pi), np.minimum(arm.upper, np.pi)
    margin = np.minimum(margin, 0.25 * (hi - lo))  # narrow ranges, e.g. the Panda's fingers
    return rng.uniform(lo + margin, hi - margin)


def rotation_angle(R1, R2) -> float:
    return float(np.linalg.norm(pin.log3(R1.T @ R2)))


# ----------------------------------------------------------------------------- finite differences
def fd_jacobian(arm: Arm, q, frame: str, eps: float = 1e-6) -> np.ndarray:
    """Central differences of the tool pose, mapped to the twist that `frame` denotes."""
    J = np.zeros((6, arm.n))
    T = arm.tool_pose(q)
    for k in range(arm.n):
        step = np.zeros(arm.n)
        step[k] = eps
        Tp = arm.tool_pose(pin.integrate(arm.model, q, step))
        Tm = arm.tool_pose(pin.integrate(arm.model, q, -step))
        if frame == "local":  # body twist: T+ = T exp(V eps)
            col = pin.log6(T.actInv(Tp)).vector - pin.log6(T.actInv(Tm)).vector
        elif frame == "world":  # spatial twist at the world origin: T+ = exp(V eps) T
            col = pin.log6(Tp * T.inverse()).vector - pin.log6(Tm * T.inverse()).vector
        else:  # tool origin, world axes: dp and the world-frame rotation vector
            lin = Tp.translation - Tm.translation
            ang = pin.log3(Tp.rotation @ T.rotation.T) - pin.log3(Tm.rotation @ T.rotation.T)
            col = np.concatenate([lin, ang])
        J[:, k] = col / (2 * eps)
    return J


def fd_jacobian_derivative(arm: Arm, q, v, frame: str, dt: float = 1e-6) -> np.ndarray:
    Jp = arm.jacobian(pin.integrate(arm.model, q, v * dt), frame)
    Jm = arm.jacobian(pin.integrate(arm.model, q, -v * dt), frame)
    return (Jp - Jm) / (2 * dt)


# ----------------------------------------------------------------------------- other robots
def _ur5() -> Arm:
    return Arm.from_urdf(
        example_robot_urdf("ur_description/urdf/ur5_robot.urdf"),
        "tool0",
        tool_offset=pin.SE3(pin.utils.rotate("x", 0.3), np.array([0.01, -0.02, 0.15])),
        package_dirs=[example_robot_package_dir()],
    )


def _xarm7() -> Arm:
    return Arm.from_urdf(
        example_robot_urdf("xarm_description/urdf/xarm7.urdf"),
        "link_eef",
        package_dirs=[example_robot_package_dir()],
    )


@pytest.fixture(scope="module", params=["paper", "panda", "ur5", "xarm7"])
def any_arm(request, paper_arm, panda_arm) -> Arm:
    return {"paper": lambda: paper_arm, "panda": lambda: panda_arm, "ur5": _ur5, "xarm7": _xarm7}[
        request.param
    ]()


# ----------------------------------------------------------------------------- forward kinematics
def test_tool_pose_at_q_ini1_is_x_ini(paper_arm):
    pose = paper_arm.tool_pose(paper.Q_INI1)
    assert np.linalg.norm(pose.translation - paper.X_INI_POSITION) < 1e-4
    np.testing.assert_allclose(pose.translation, [0.0520, 0.8051, 0.6197], atol=1e-4)
    target = pin.rpy.rpyToMatrix(*np.deg2rad([180.0, 0.0, 0.0]))
    assert np.rad2deg(rotation_angle(pose.rotation, target)) < 0.01
    # the tool's z-axis is the insertion direction, world -Z
    np.testing.assert_allclose(pose.rotation[:, 2], [0, 0, -1], atol=1e-12)
    dp, dr = paper_arm.pose_error(paper.Q_INI1, pin.SE3(target, paper.X_INI_POSITION))
    assert dp < 1e-4 and np.rad2deg(dr) < 0.01


def test_q_ini2_moves_the_tool_about_4_mm(paper_arm):
    """The paper's optimised posture drifts ~4.4 mm from X_INI but keeps the orientation."""
    target = pin.SE3(pin.rpy.rpyToMatrix(*paper.X_RPY), paper.X_INI_POSITION)
    dp, dr = paper_arm.pose_error(paper.Q_INI2, target)
    assert 0.003 < dp < 0.006
    assert np.rad2deg(dr) < 1.0


def test_fk_equals_standard_dh_at_random_configurations(paper_arm, rng):
    for _ in range(200):
        q = rng.uniform(-np.pi, np.pi, 7)
        expected = standard_dh_tool(q)
        pose = paper_arm.tool_pose(q)
        np.testing.assert_allclose(pose.translation, expected[:3, 3], atol=1e-9, rtol=0)
        np.testing.assert_allclose(pose.rotation, expected[:3, :3], atol=1e-9, rtol=0)


def test_dh_frames_and_axis_frames_of_the_paper_arm(paper_arm, rng):
    q = random_q(paper_arm, rng)
    frames = paper_arm.dh_frames(q)
    assert len(frames) == 8
    np.testing.assert_allclose(frames[0].homogeneous, np.eye(4), atol=1e-15)
    np.testing.assert_allclose(frames[7].homogeneous, paper_arm.dh.forward(q), atol=1e-12)
    axes = paper_arm.axis_frames(q)
    assert len(axes) == 7
    # joint i turns about z_{i-1}: its world axis is the LOCAL_WORLD_ALIGNED Jacobian's column
    J = paper_arm.jacobian(q, "local_world_aligned")
    for i, frame in enumerate(axes):
        np.testing.assert_allclose(frame.rotation[:, 2], J[3:, i], atol=1e-12)


# ----------------------------------------------------------------------------- Jacobians
@pytest.mark.parametrize("frame", FRAMES)
def test_jacobian_matches_finite_differences(paper_arm, rng, frame):
    for _ in range(5):
        q = random_q(paper_arm, rng)
        J = paper_arm.jacobian(q, frame)
        assert J.shape == (6, 7)
        np.testing.assert_allclose(J, fd_jacobian(paper_arm, q, frame), atol=1e-7, rtol=0)


def test_jacobian_frames_are_related_by_the_tool_adjoint(paper_arm, rng):
    q = random_q(paper_arm, rng)
    T = paper_arm.tool_pose(q)
    local = paper_arm.jacobian(q, "local")
    np.testing.assert_allclose(paper_arm.jacobian(q, "world"), T.action @ local, atol=1e-12)
    lwa = pin.SE3(T.rotation, np.zeros(3)).action @ local
    np.testing.assert_allclose(paper_arm.jacobian(q, "local_world_aligned"), lwa, atol=1e-12)


def test_jacobian_has_full_rank_at_q_ini1(paper_arm):
    assert np.linalg.matrix_rank(paper_arm.jacobian(paper.Q_INI1), tol=1e-8) == 6


@pytest.mark.parametrize("frame", FRAMES)
def test_jacobian_derivative_matches_finite_differences(paper_arm, rng, frame):
    for _ in range(5):
        q = random_q(paper_arm, rng)
        v = rng.normal(0.0, 1.0, 7)
        Jdot = paper_arm.jacobian_derivative(q, v, frame)
        expected = fd_jacobian_derivative(paper_arm, q, v, frame)
        assert np.abs(expected).max() > 1e-2  # the check is not vacuous
        np.testing.assert_allclose(Jdot, expected, atol=1e-6, rtol=0)


def test_tool_velocity_is_jacobian_times_v(paper_arm, rng):
    q, v = random_q(paper_arm, rng), rng.normal(size=7)
    for frame in FRAMES:
        np.testing.assert_allclose(
            paper_arm.tool_velocity(q, v, frame), paper_arm.jacobian(q, frame) @ v, atol=1e-14
        )


# ----------------------------------------------------------------------------- dynamics
def test_mass_matrix_is_symmetric_and_matches_kinetic_energy(paper_arm, rng):
    q, v = random_q(paper_arm, rng), rng.normal(size=7)
    M = paper_arm.mass_matrix(q)
    np.testing.assert_array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0
    energy = pin.computeKineticEnergy(paper_arm.model, paper_arm.data, q, v)
    assert 0.5 * v @ M @ v == pytest.approx(energy, rel=1e-12)


def test_coriolis_matrix_makes_mdot_minus_2c_skew(paper_arm, rng):
    q, v = random_q(paper_arm, rng), rng.normal(size=7)
    dt = 1e-6
    Mdot = (
        paper_arm.mass_matrix(pin.integrate(paper_arm.model, q, v * dt))
        - paper_arm.mass_matrix(pin.integrate(paper_arm.model, q, -v * dt))
    ) / (2 * dt)
    C = paper_arm.coriolis_matrix(q, v)
    S = Mdot - 2 * C
    np.testing.assert_allclose(S, -S.T, atol=1e-6)
    zero = np.zeros(7)
    np.testing.assert_allclose(C @ v, paper_arm.inverse_dynamics(q, v, zero), atol=1e-10)


def test_operational_space_inertia_is_spd(paper_arm, rng):
    for _ in range(10):
        q, v = random_q(paper_arm, rng), rng.normal(size=7)
        ops = paper_arm.operational_space(q, v)
        assert isinstance(ops, OperationalSpace)
        Mx = ops.inertia
        assert Mx.shape == (6, 6)
        np.testing.assert_allclose(Mx, Mx.T, atol=0)
        assert np.linalg.eigvalsh(Mx).min() > 0
        # definition: M_x = (J M^-1 J^T)^-1
        M = paper_arm.mass_matrix(q)
        J = paper_arm.jacobian(q)
        np.testing.assert_allclose(Mx @ (J @ np.linalg.solve(M, J.T)), np.eye(6), atol=1e-8)


def test_operational_space_is_dynamically_consistent(paper_arm, rng):
    for _ in range(10):
        q = random_q(paper_arm, rng)
        F = rng.normal(0.0, 20.0, 6)
        xdot = rng.normal(0.0, 0.5, 6)
        # Jbar does not depend on v: get it at v = 0, then pick v without self-motion
        Jbar = paper_arm.operational_space(q, np.zeros(7)).dyn_inverse
        v = Jbar @ xdot
        ops = paper_arm.operational_space(q, v)
        J, Jdot = ops.jacobian, ops.jacobian_derivative
        np.testing.assert_allclose(J @ v, xdot, atol=1e-10)  # J Jbar = I
        tau = J.T @ F  # no null-space torque
        a = paper_arm.forward_dynamics(q, v, tau)
        xddot = J @ a + Jdot @ v
        lhs = ops.inertia @ xddot + ops.coriolis @ xdot
        np.testing.assert_allclose(lhs, F, rtol=0, atol=1e-8 * max(1.0, np.abs(F).max()))
        np.testing.assert_allclose(ops.bias, ops.coriolis @ xdot, atol=1e-9)
        assert np.abs(ops.bias).max() > 1e-3  # velocity terms are present


def test_operational_space_bias_with_self_motion(paper_arm, rng):
    for _ in range(10):
        q, v = random_q(paper_arm, rng), rng.normal(0.0, 1.0, 7)
        F = rng.normal(0.0, 20.0, 6)
        ops = paper_arm.operational_space(q, v)
        null_motion = v - ops.dyn_inverse @ (ops.jacobian @ v)
        assert np.linalg.norm(null_motion) > 1e-3  # v really has self-motion
        a = paper_arm.forward_dynamics(q, v, ops.jacobian.T @ F)
        xddot = ops.jacobian @ a + ops.jacobian_derivative @ v
        np.testing.assert_allclose(ops.inertia @ xddot + ops.bias, F, atol=1e-8 * 20)
        # with self-motion, C_x xdot alone does not account for the velocity terms
        assert not np.allclose(ops.bias, ops.coriolis @ (ops.jacobian @ v), atol=1e-6)
        # null-space torques do not accelerate the task
        tau0 = ops.null_space @ rng.normal(size=7)
        a0 = paper_arm.forward_dynamics(q, v, ops.jacobian.T @ F + tau0)
        np.testing.assert_allclose(ops.jacobian @ (a0 - a), 0.0, atol=1e-9)


def test_forward_and_inverse_dynamics_with_a_tool_wrench(paper_arm, rng):
    q, v, a = random_q(paper_arm, rng), rng.normal(size=7), rng.normal(size=7)
    f = rng.normal(0.0, 10.0, 6)
    tau = paper_arm.inverse_dynamics(q, v, a, f)
    np.testing.assert_allclose(paper_arm.forward_dynamics(q, v, tau, f), a, atol=1e-9)
    # a wrench on the tool (world axes, about the tool origin) costs -J^T f in joint torques
    T = paper_arm.tool_pose(q)
    wrench_lwa = np.concatenate([T.rotation.T @ f[:3], T.rotation.T @ f[3:]])  # in tool axes
    expected = paper_arm.inverse_dynamics(q, v, a) - paper_arm.jacobian(q).T @ wrench_lwa
    np.testing.assert_allclose(tau, expected, atol=1e-9)


# ----------------------------------------------------------------------------- base wrench
def _momentum_about_origin(arm: Arm, q, v) -> np.ndarray:
    """Total momentum [p; L_O] of the moving bodies, about the world origin, world axes."""
    pin.computeCentroidalMomentum(arm.model, arm.data, q, v)
    pin.centerOfMass(arm.model, arm.data, q, v)
    p, L_G = arm.data.hg.linear.copy(), arm.data.hg.angular.copy()
    c = arm.data.com[0].copy()
    return np.concatenate([p, L_G + np.cross(c, p)])


@pytest.mark.parametrize("with_tool_wrench", [False, True])
def test_base_wrench_is_minus_momentum_rate_plus_tool_wrench(paper_arm, rng, with_tool_wrench):
    q0 = random_q(paper_arm, rng, margin=0.2)
    v0, a0 = rng.normal(0.0, 0.8, 7), rng.normal(0.0, 2.0, 7)

    def state(t):
        return q0 + v0 * t + 0.5 * a0 * t**2, v0 + a0 * t

    h = 1e-5
    dhdt = (
        _momentum_about_origin(paper_arm, *state(h)) - _momentum_about_origin(paper_arm, *state(-h))
    ) / (2 * h)
    f_tool = rng.normal(0.0, 30.0, 6) if with_tool_wrench else None
    expected = -dhdt
    if f_tool is not None:
        p_tool = paper_arm.tool_pose(q0).translation
        expected = expected + np.concatenate(
            [f_tool[:3], f_tool[3:] + np.cross(p_tool, f_tool[:3])]
        )
    wrench = paper_arm.base_wrench(q0, v0, a0, f_tool)
    assert np.abs(dhdt).max() > 1.0  # the motion is not trivial
    np.testing.assert_allclose(wrench, expected, rtol=0, atol=1e-6 * max(1, np.abs(expected).max()))


def test_base_wrench_at_rest_is_the_tool_wrench_moved_to_the_base(paper_arm, rng):
    q = random_q(paper_arm, rng)
    f = np.array([3.0, -4.0, 30.0, 0.5, -0.2, 1.0])
    zero = np.zeros(7)
    p = paper_arm.tool_pose(q).translation
    expected = np.concatenate([f[:3], f[3:] + np.cross(p, f[:3])])
    np.testing.assert_allclose(paper_arm.base_wrench(q, zero, zero, f), expected, atol=1e-10)
    np.testing.assert_allclose(paper_arm.base_wrench(q, zero, zero), 0.0, atol=1e-12)


def test_base_wrench_does_not_depend_on_earlier_calls(paper_arm, rng):
    """The result must use placements at q, not ones cached in `data` by an earlier call."""
    q, v, a = random_q(paper_arm, rng), rng.normal(size=7), rng.normal(size=7)
    paper_arm.tool_pose(q)
    fresh = paper_arm.base_wrench(q, v, a)
    paper_arm.tool_pose(random_q(paper_arm, rng))
    np.testing.assert_allclose(paper_arm.base_wrench(q, v, a), fresh, atol=1e-12)
    assert np.abs(fresh).max() > 1.0


def test_base_wrench_at_rest_with_gravity_is_the_arm_weight(rng):
    arm = Arm.paper(gravity=True)
    q, zero = random_q(arm, rng), np.zeros(7)
    c = pin.centerOfMass(arm.model, arm.data, q)
    weight = np.array([0.0, 0.0, -9.81 * arm.total_mass])  # the arm presses on its base
    expected = np.concatenate([weight, np.cross(c, weight)])
    np.testing.assert_allclose(arm.base_wrench(q, zero, zero), expected, atol=1e-9)


# ----------------------------------------------------------------------------- inverse kinematics
def test_ik_converges_to_the_initial_pose(paper_arm, rng):
    target = paper_arm.tool_pose(paper.Q_INI1)
    for _ in range(5):
        q0 = paper.Q_INI1 + rng.normal(0.0, 0.05, 7)
        assert paper_arm.pose_error(q0, target)[0] > 1e-3
        q = paper_arm.ik(target, q0)
        dp, dr = paper_arm.pose_error(q, target)
        assert dp < 1e-9 and dr < 1e-9
        assert np.linalg.norm(pin.log6(paper_arm.tool_pose(q).actInv(target)).vector) < 1e-9
        paper_arm.check_q(q, limits=True)


def test_ik_to_an_unreachable_pose_raises(paper_arm):
    start = paper_arm.tool_pose(paper.Q_INI1)
    far = pin.SE3(start.rotation, start.translation + np.array([5.0, 0.0, 0.0]))
    with pytest.raises(
        UnreachablePoseError, match=r"residual \d\.\d{3}e\+00 .*after 40 iter"
    ) as info:
        paper_arm.ik(far, paper.Q_INI1, max_iterations=40)
    assert info.value.iterations == 40
    assert info.value.residual > 3.0  # the arm reaches ~1.3 m; the target is ~5.8 m out
    assert f"{info.value.residual:.3e}" in str(info.value)


def test_ik_rejects_a_pose_that_is_not_se3(paper_arm):
    with pytest.raises(ConfigurationError, match=r"pose must be a pinocchio\.SE3, got ndarray"):
        paper_arm.ik(np.eye(4), paper.Q_INI1)


# ----------------------------------------------------------------------------- other robots
def test_panda_tool_offset_lands_on_the_hand_tcp(panda_arm, rng):
    assert panda_arm.tool_frame == "tool"
    tool = panda_arm.model.frames[panda_arm.tool_id]
    link8 = panda_arm.model.getFrameId("panda_link8")
    assert tool.parentJoint == panda_arm.model.frames[link8].parentJoint
    for _ in range(5):
        q = random_q(panda_arm, rng, margin=0.0)
        pose = panda_arm.tool_pose(q)
        # the URDF's own TCP frame, and link8 composed with the offset
        tcp = panda_arm.frame_pose(q, "panda_hand_tcp")
        np.testing.assert_allclose(pose.homogeneous, tcp.homogeneous, atol=1e-12)
        expected = (panda_arm.frame_pose(q, "panda_link8") * PANDA_TCP).homogeneous
        np.testing.assert_allclose(pose.homogeneous, expected, atol=1e-12)


def test_example_robot_meshes_are_found(panda_arm):
    assert panda_arm.visual_model is not None and panda_arm.visual_model.ngeoms > 0
    assert panda_arm.collision_model is not None and panda_arm.collision_model.ngeoms > 0


def test_ur5_tool_offset(rng):
    arm = _ur5()
    offset = pin.SE3(pin.utils.rotate("x", 0.3), np.array([0.01, -0.02, 0.15]))
    q = random_q(arm, rng)
    expected = arm.frame_pose(q, "tool0") * offset
    np.testing.assert_allclose(arm.tool_pose(q).homogeneous, expected.homogeneous, atol=1e-12)


@pytest.mark.parametrize("frame", FRAMES)
def test_any_arm_jacobian_matches_finite_differences(any_arm, rng, frame):
    for _ in range(3):
        q = random_q(any_arm, rng, margin=1e-3)
        np.testing.assert_allclose(
            any_arm.jacobian(q, frame), fd_jacobian(any_arm, q, frame), atol=1e-7, rtol=0
        )


def test_any_arm_operational_space_inertia_is_spd(any_arm, rng):
    for _ in range(5):
        q, v = random_q(any_arm, rng), rng.normal(size=any_arm.n)
        Mx = any_arm.operational_space(q, v).inertia
        np.testing.assert_allclose(Mx, Mx.T, atol=0)
        assert np.linalg.eigvalsh(Mx).min() > 0


def test_tool_offset_clashing_with_an_existing_tool_frame_raises():
    offset = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.5]))
    with pytest.raises(ModelError, match="already has a frame named 'tool'"):
        Arm.from_urdf(PAPER_URDF, "frame7", tool_offset=offset)


def test_example_robot_urdf_unknown_file():
    with pytest.raises(ModelError, match=r"has no file robots/nope_description/urdf/nope\.urdf"):
        example_robot_urdf("nope_description/urdf/nope.urdf")


# ----------------------------------------------------------------------------- errors
def test_error_classes_derive_from_spacepeg_error():
    for cls in (ModelError, ConfigurationError, UnreachablePoseError):
        assert issubclass(cls, SpacepegError)
    assert issubclass(ConfigurationError, ValueError)


def test_missing_urdf_raises_model_error(tmp_path):
    with pytest.raises(ModelError, match=r"URDF file .*missing\.urdf does not exist"):
        Arm.from_urdf(tmp_path / "missing.urdf", "tool")


def test_broken_urdf_raises_model_error(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text("<robot name='x'><link name= this is not xml")
    with pytest.raises(ModelError, match=r"could not parse URDF .*broken\.urdf"):
        Arm.from_urdf(path, "tool")


def test_unknown_tool_frame_lists_the_valid_frames():
    with pytest.raises(
        ModelError, match=r"tool frame 'nope' is not in .*valid choices: .*frame7"
    ) as info:
        Arm.from_urdf(PAPER_URDF, "nope")
    assert "tool" in info.value.valid and "base_link" in info.value.valid
    model = pin.buildModelFromUrdf(str(PAPER_URDF))
    with pytest.raises(ModelError, match=r"tool frame 'nope' is not in the model; valid choices"):
        Arm(model, "nope")


def test_unknown_frames_raise_model_error(paper_arm):
    q = paper.Q_INI1
    match = r"Jacobian frame 'body' is unknown; valid choices: local, world, local_world_aligned"
    with pytest.raises(ModelError, match=match):
        paper_arm.jacobian(q, "body")
    with pytest.raises(ModelError, match=match):
        paper_arm.jacobian_derivative(q, np.zeros(7), "body")
    with pytest.raises(ModelError, match=r"frame 'flange' is unknown; valid choices: universe"):
        paper_arm.frame_pose(q, "flange")


@pytest.mark.parametrize(
    ("q", "message"),
    [
        (np.zeros(6), r"q has shape \(6,\); expected shape \(7,\)"),
        (np.zeros((7, 1)), r"q has shape \(7, 1\); expected shape \(7,\)"),
        (np.r_[np.zeros(6), np.nan], r"q = \[.*nan\] contains NaN or inf"),
        (np.r_[np.zeros(6), np.inf], r"q = \[.*inf\] contains NaN or inf"),
    ],
    ids=["short", "column", "nan", "inf"],
)
def test_bad_q_raises_configuration_error(paper_arm, q, message):
    with pytest.raises(ConfigurationError, match=message):
        paper_arm.tool_pose(q)
    with pytest.raises(ConfigurationError, match=message):
        paper_arm.jacobian(q)


def test_q_outside_limits(paper_arm):
    q = paper.Q_INI1.copy()
    q[2] = 4.0
    paper_arm.tool_pose(q)  # limits are only checked on request
    with pytest.raises(ConfigurationError) as info:
        paper_arm.check_q(q, limits=True)
    message = str(info.value)
    assert "violates the joint limits at joints [3]: joint 3 (joint3) = 4.0000 rad" in message
    assert "[" + "-3.1416, 3.1416]" in message and "array" not in message and "\n" not in message
    assert np.array_equal(paper_arm.check_q(paper.Q_INI1, limits=True), paper.Q_INI1)


def test_bad_velocity_raises_configuration_error(paper_arm):
    with pytest.raises(ConfigurationError, match=r"v has shape \(3,\)"):
        paper_arm.jacobian_derivative(paper.Q_INI1, np.zeros(3))
    with pytest.raises(ConfigurationError, match=r"f_tool has shape \(3,\)"):
        paper_arm.base_wrench(paper.Q_INI1, np.zeros(7), np.zeros(7), np.zeros(3))


# ----------------------------------------------------------------------------- gravity
def test_paper_arm_has_no_gravity(paper_arm, rng):
    zero = np.zeros(7)
    for _ in range(5):
        q = random_q(paper_arm, rng)
        np.testing.assert_array_equal(paper_arm.inverse_dynamics(q, zero, zero), zero)
    assert not paper_arm.gravity


def test_paper_arm_with_gravity_needs_the_potential_energy_gradient(paper_arm, rng):
    arm = Arm.paper(gravity=True)
    assert arm.gravity
    zero = np.zeros(7)
    q = random_q(arm, rng)
    tau = arm.inverse_dynamics(q, zero, zero)
    assert np.abs(tau).max() > 1.0
    # holding torque = dV/dq with V = m g z_com (finite differences of the COM height)
    eps = 1e-6
    grad = np.zeros(7)
    for k in range(7):
        dq = np.zeros(7)
        dq[k] = eps
        zp = pin.centerOfMass(arm.model, arm.data, q + dq)[2]
        zm = pin.centerOfMass(arm.model, arm.data, q - dq)[2]
        grad[k] = arm.total_mass * 9.81 * (zp - zm) / (2 * eps)
    np.testing.assert_allclose(tau, grad, atol=1e-6)
    assert abs(tau[0]) < 1e-9  # joint 1 turns about the vertical z0: gravity cannot load it
    # building a gravity arm leaves the shared zero-gravity arm alone
    np.testing.assert_array_equal(paper_arm.inverse_dynamics(q, zero, zero), zero)


def test_q_of_strings_is_a_configuration_error(paper_arm):
    with pytest.raises(ConfigurationError, match=r"q = \['a'.* is not an array of numbers"):
        paper_arm.check_q(["a"] * paper_arm.n)
    with pytest.raises(ConfigurationError, match="not an array of numbers"):
        paper_arm.tool_pose([0.0, "x", 0, 0, 0, 0, 0])


def test_malformed_urdf_is_a_model_error_without_native_stderr(tmp_path, capfd):
    bad = tmp_path / "bad.urdf"
    bad.write_text(
        '<robot name="x"><link name="a"/><joint name="j" type="revolute">'
        '<parent link="a"/></joint></robot>'
    )
    with pytest.raises(ModelError, match=r"could not parse URDF.*urdfdom: .*limits"):
        Arm.from_urdf(bad, "a")
    out, err = capfd.readouterr()
    assert err == "" and out == ""


def test_an_arm_prints_as_its_name_joints_tool_and_mass(paper_arm, panda_arm):
    """Issue 32, 4: print(arm) names the arm, not its address."""
    for arm in (paper_arm, panda_arm):
        text = repr(arm)
        assert str(arm) == text and "object at 0x" not in text
        assert text.startswith(f"<Arm {arm.model.name!r}: {arm.n} joints, tool {arm.tool_frame!r}")
        assert f"moving mass {arm.total_mass:.3f} kg" in text
    assert "45.430 kg" in repr(paper_arm) and "7 joints" in repr(paper_arm)
