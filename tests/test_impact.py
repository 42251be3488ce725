"""`spacepeg.impact`: the effective mass against independent computations (forward dynamics
and finite differences of the kinematics, the kinetic energy of an impulse, a two-link arm's
closed form, the rigid-body limit), its ordering over bases, and the Hertz peak against a
numerical integration of the impact."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from spacepeg import paper
from spacepeg.contact import Environment
from spacepeg.errors import ConfigurationError
from spacepeg.floating import FloatingArm, SpacecraftBase
from spacepeg.impact import (
    contact_stiffness,
    effective_mass,
    event_peak,
    hertz_peak,
    impact_peak,
)
from spacepeg.model import Arm

RIM = np.array([0.019, 0.0, -0.001])
"""A rim sphere's centre in the tool frame [m]: where a tilted peg lands."""


@pytest.fixture(scope="module")
def farm(paper_arm: Arm) -> FloatingArm:
    return FloatingArm.from_arm(paper_arm)


def _random_state(arm: Arm, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    q = paper.Q_INI1 + rng.uniform(-0.6, 0.6, arm.n)
    u = rng.normal(size=3)
    return q, u / np.linalg.norm(u)


def _point(model: pin.Model, data: pin.Data, q: np.ndarray, frame: int, offset: np.ndarray):
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[frame].act(offset)


def _mass_by_forward_dynamics(model, frame, q, u, offset, integrate):
    """F / (u . a_p): a force F along u at the point, from rest, by ABA; the point's
    acceleration a_p by central differences of its position (forward kinematics) along the
    motion q(t) = q + a t^2 / 2 (exact to O(t^4) from rest)."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    placement = data.oMf[frame]
    p = placement.act(offset)
    joint = model.frames[frame].parentJoint
    force = 10.0 * u  # [N] on the point, world axes
    wrench = pin.Force(force, np.cross(p, force))  # about the world origin
    fext = [pin.Force.Zero() for _ in range(model.njoints)]
    fext[joint] = data.oMi[joint].actInv(wrench)
    a = pin.aba(model, data, q, np.zeros(model.nv), np.zeros(model.nv), fext).copy()
    half_t2 = 1e-6  # t^2 / 2 [s^2]
    ahead = _point(model, data, integrate(q, half_t2 * a), frame, offset)
    behind = _point(model, data, integrate(q, -half_t2 * a), frame, offset)
    accel = u @ (ahead - behind) / (2.0 * half_t2)
    return 10.0 / accel


def test_effective_mass_is_the_force_over_the_forward_dynamics_acceleration(paper_arm, rng):
    model = paper_arm.model
    for _ in range(5):
        q, u = _random_state(paper_arm, rng)
        for offset in (np.zeros(3), RIM):
            want = _mass_by_forward_dynamics(model, paper_arm.tool_id, q, u, offset,
                                             lambda q, dq: q + dq)  # fmt: skip
            got = effective_mass(paper_arm, q, u, offset)
            assert got == pytest.approx(want, rel=1e-7)


def test_floating_virtual_mass_is_the_force_over_the_forward_dynamics_acceleration(
    paper_arm, farm, rng
):
    """The free-floating system, bus included, pushed at the point by ABA on the free flyer."""
    turn = pin.utils.rotate("x", 0.3) @ pin.utils.rotate("z", -0.7)
    base = pin.SE3(turn, np.array([0.2, -0.1, 0.4]))

    def integrate(q, dq):
        return pin.integrate(farm.model, q, dq)

    for _ in range(5):
        q, u = _random_state(paper_arm, rng)
        qf = farm.configuration(base, q)
        for offset in (np.zeros(3), RIM):
            want = _mass_by_forward_dynamics(farm.model, farm.tool_id, qf, u, offset, integrate)
            assert effective_mass(farm, qf, u, offset) == pytest.approx(want, rel=1e-7)


def test_an_impulse_gives_kinetic_energy_half_m_dv_squared(paper_arm, rng):
    """An impulse s along u at the point: qdot = M^-1 J^T u s, T = 1/2 qdot^T M qdot, the
    point's speed change dv along u from finite differences of its position; s = m dv and
    T = 1/2 m dv^2."""
    model, data = paper_arm.model, paper_arm.model.createData()
    for _ in range(5):
        q, u = _random_state(paper_arm, rng)
        s = 0.7  # [N s]
        pin.framesForwardKinematics(model, data, q)
        p = data.oMf[paper_arm.tool_id].act(RIM)
        wrench = pin.Force(s * u, np.cross(p, s * u))
        joint = model.frames[paper_arm.tool_id].parentJoint
        local = data.oMi[joint].actInv(wrench)  # the impulse in the joint's frame
        J_joint = pin.computeJointJacobian(model, data, q, joint)  # LOCAL
        impulse = J_joint.T @ local.vector  # generalized impulse
        M = paper_arm.mass_matrix(q)
        qdot = np.linalg.solve(M, impulse)
        energy = 0.5 * qdot @ M @ qdot
        eps = 1e-6
        ahead = _point(model, data, q + eps * qdot, paper_arm.tool_id, RIM)
        behind = _point(model, data, q - eps * qdot, paper_arm.tool_id, RIM)
        dv = u @ (ahead - behind) / (2 * eps)
        m = effective_mass(paper_arm, q, u, RIM)
        assert s / dv == pytest.approx(m, rel=1e-8)
        assert energy == pytest.approx(0.5 * m * dv * dv, rel=1e-8)


def _two_link(m1: float, m2: float, l1: float, l2: float) -> Arm:
    """A planar arm of two revolute joints about z, massless links with point masses m1 at
    the elbow and m2 at the tip [kg], lengths l1, l2 [m]; the tool at the tip."""
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "joint1")
    here, point = pin.SE3.Identity(), np.zeros((3, 3))  # bodies at the joint frames, no spin
    model.appendBodyToJoint(j1, pin.Inertia(m1, np.array([l1, 0, 0]), point), here)
    j2 = model.addJoint(j1, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([l1, 0, 0])), "joint2")
    model.appendBodyToJoint(j2, pin.Inertia(m2, np.array([l2, 0, 0]), point), here)
    tip = pin.SE3(np.eye(3), np.array([l2, 0, 0]))
    model.addFrame(pin.Frame("tool", j2, 0, tip, pin.FrameType.OP_FRAME))
    model.lowerPositionLimit, model.upperPositionLimit = -np.full(2, 4.0), np.full(2, 4.0)
    return Arm(model, "tool")


def test_two_link_arm_has_the_closed_form_effective_mass():
    """Point masses on massless links: the link-2 rod carries only its axial force, so an
    impulse across it meets the tip mass alone and one along it also the elbow mass through
    the elbow's constraint: m_u = m2 / (1 - (u . e2)^2 / (1 + (m2 / m1) sin^2 q2)), e2 the
    unit vector of link 2 (m2 + m1 / sin^2 q2 along it)."""
    m1, m2, l1, l2 = 3.0, 1.7, 0.6, 0.45
    arm = _two_link(m1, m2, l1, l2)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-3.0, 3.0, 2)
        phi = rng.uniform(0, 2 * np.pi)
        u = np.array([np.cos(phi), np.sin(phi), 0.0])
        e2 = np.array([np.cos(q[0] + q[1]), np.sin(q[0] + q[1]), 0.0])
        want = m2 / (1.0 - (u @ e2) ** 2 / (1.0 + m2 / m1 * np.sin(q[1]) ** 2))
        assert effective_mass(arm, q, u) == pytest.approx(want, rel=1e-10)
        # the same from the 2 x 2 M and J written out
        c1, s1, c2 = np.cos(q[0]), np.sin(q[0]), np.cos(q[1])
        c12, s12 = np.cos(q.sum()), np.sin(q.sum())
        m12 = m2 * (l2**2 + l1 * l2 * c2)
        M = np.array([[m1 * l1**2 + m2 * (l1**2 + l2**2 + 2 * l1 * l2 * c2), m12],
                      [m12, m2 * l2**2]])  # fmt: skip
        J = np.array([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12]])
        a = J.T @ u[:2]
        det = M[0, 0] * M[1, 1] - M[0, 1] ** 2
        inverse = (M[1, 1] * a[0] ** 2 - 2 * M[0, 1] * a[0] * a[1] + M[0, 0] * a[1] ** 2) / det
        assert effective_mass(arm, q, u) == pytest.approx(1.0 / inverse, rel=1e-10)
    # across link 2: the tip mass alone; along a straight arm: nothing gives (inf or huge)
    q = np.array([0.4, 1.1])
    across = np.array([-np.sin(q.sum()), np.cos(q.sum()), 0.0])
    assert effective_mass(arm, q, across) == pytest.approx(m2, rel=1e-12)
    assert effective_mass(arm, np.array([0.4, 0.0]), [np.cos(0.4), np.sin(0.4), 0]) > 1e12


def test_floating_base_gives_way_and_locking_the_joints_stiffens(paper_arm, farm, rng):
    """free-floating virtual mass <= fixed-base mass; joints locked >= free; fixed and locked:
    inf; the virtual mass tends to the fixed base's as the bus grows."""
    heavy = FloatingArm.from_arm(paper_arm, SpacecraftBase(mass=1e9, inertia=np.eye(3) * 1e9))
    for _ in range(10):
        q, u = _random_state(paper_arm, rng)
        qf = farm.configuration(pin.SE3.Identity(), q)
        fixed = effective_mass(paper_arm, q, u, RIM)
        free = effective_mass(farm, qf, u, RIM)
        locked = effective_mass(farm, qf, u, RIM, locked=True)
        assert free <= fixed * (1 + 1e-12)
        assert locked >= free
        assert effective_mass(paper_arm, q, u, RIM, locked=True) == math.inf
        assert effective_mass(heavy, qf, u, RIM) == pytest.approx(fixed, rel=1e-6)
        assert effective_mass(paper_arm, q, -3.0 * u, RIM) == pytest.approx(fixed, rel=1e-12)


def test_virtual_mass_is_yoshidas_extended_inverse_inertia(paper_arm, farm, rng):
    """1 / m = u^T (J_b H_b^-1 J_b^T + J* H*^-1 J*^T) u with the Generalized Jacobian J* and
    inertia H* of `FloatingArm`; the GJM term alone (zero momentum) gives a larger mass."""
    for _ in range(5):
        q, u = _random_state(paper_arm, rng)
        qf = farm.configuration(pin.SE3(pin.utils.rotate("y", 0.4), np.zeros(3)), q)
        J = pin.computeFrameJacobian(farm.model, farm.data, qf, farm.tool_id,
                                     pin.LOCAL_WORLD_ALIGNED)[:3]  # fmt: skip
        H = farm.mass_matrix(qf)
        Js, Hs = farm.generalized_jacobian(qf)[:3], farm.generalized_inertia(qf)
        base = J[:, :6] @ np.linalg.solve(H[:6, :6], J[:, :6].T)
        gjm = Js @ np.linalg.solve(Hs, Js.T)
        m = effective_mass(farm, qf, u)
        assert 1.0 / m == pytest.approx(u @ (base + gjm) @ u, rel=1e-10)
        assert 1.0 / (u @ gjm @ u) > m


def test_locked_floating_mass_is_the_rigid_body_limit(paper_arm, rng):
    """Joints locked = joints with a huge rotor inertia (Pinocchio's armature in crba)."""
    farm = FloatingArm.from_arm(paper_arm)
    stiff = FloatingArm.from_arm(paper_arm)
    armature = np.zeros(stiff.model.nv)
    armature[6:] = 1e12
    stiff.model.armature = armature
    for _ in range(5):
        q, u = _random_state(paper_arm, rng)
        qf = farm.configuration(pin.SE3.Identity(), q)
        locked = effective_mass(farm, qf, u, RIM, locked=True)
        assert effective_mass(stiff, qf, u, RIM) == pytest.approx(locked, rel=1e-8)
    # a push through the centre of mass meets the whole mass
    c = farm.center_of_mass(qf)
    tip = farm.tool_pose(qf)
    towards = c - tip.translation
    total = sum(i.mass for i in farm.model.inertias)
    assert effective_mass(farm, qf, towards, locked=True) == pytest.approx(total, rel=1e-10)


def test_the_paper_arms_mass_along_the_tool_axis(paper_arm, farm):
    """The figures of docs/environment.md ("Impact measures"): 8.10 kg along the tool
    axis at q_ini1 on the fixed base (the issue's figure), 8.10 kg free-floating on the 500 kg
    bus, 185 kg with the joints locked."""
    q = paper.Q_INI1
    axis = paper_arm.tool_pose(q).rotation[:, 2]
    qf = farm.configuration(pin.SE3.Identity(), q)
    assert effective_mass(paper_arm, q, axis) == pytest.approx(8.0977, abs=1e-4)
    assert effective_mass(farm, qf, axis) == pytest.approx(8.0969, abs=1e-4)
    assert effective_mass(farm, qf, axis, locked=True) == pytest.approx(185.32, abs=1e-2)


# --------------------------------------------------------------------------- Hertz peak
def _integrated_peak(m: float, v: float, K: float, alpha: float = 0.0) -> float:
    """The largest K x^1.5 (1 + 1.5 alpha x') of m x'' = -K x^1.5 (1 + 1.5 alpha x'), x(0) = 0,
    x'(0) = v, until the contact opens (x back to 0), by DOP853 at rtol 1e-12."""

    def rhs(_t, y):
        x = max(y[0], 0.0)
        return [y[1], -K * x**1.5 * (1 + 1.5 * alpha * y[1]) / m]

    def opened(_t, y):
        return y[0] + 1e-15

    opened.terminal, opened.direction = True, -1
    scale = (1.25 * m * v * v / K) ** 0.4 / v  # the impact's time scale [s]
    sol = solve_ivp(rhs, (0, 20 * scale), [0.0, v], method="DOP853", rtol=1e-12, atol=1e-18,
                    events=opened, dense_output=True)  # fmt: skip
    t = np.linspace(0, sol.t[-1], 20001)
    x, xd = sol.sol(t)
    force = K * np.maximum(x, 0) ** 1.5 * (1 + 1.5 * alpha * xd)
    k = int(np.argmax(force))  # refine around the sampled maximum
    fine = np.linspace(t[max(k - 1, 0)], t[min(k + 1, len(t) - 1)], 20001)
    x, xd = sol.sol(fine)
    return float((K * np.maximum(x, 0) ** 1.5 * (1 + 1.5 * alpha * xd)).max())


@pytest.mark.parametrize("speed", [0.002, 0.013, 0.065, 1.0])
def test_hertz_peak_matches_the_integrated_impact(speed):
    env = Environment.default()
    K, m = contact_stiffness(env), 8.1
    elastic = hertz_peak(m, speed, K)
    assert elastic == pytest.approx(_integrated_peak(m, speed, K), rel=1e-7)
    damped = hertz_peak(m, speed, K, damping=env.damping)
    assert damped == pytest.approx(_integrated_peak(m, speed, K, env.damping), rel=1e-7)
    assert damped < elastic  # the elastic value bounds it
    # the closed form as printed: K^(2/5) (5/4 m v^2)^(3/5)
    assert elastic == pytest.approx(K**0.4 * (1.25 * m * speed**2) ** 0.6, rel=1e-14)


def test_lossy_hertz_peak_matches_the_integrated_impact():
    """A lossy contact (alpha = 95.5 s/m, the study's e = 0.5 at 10 mm/s) at 50 mm/s."""
    K = contact_stiffness(Environment.default())
    assert hertz_peak(5.0, 0.05, K, damping=95.5) == pytest.approx(
        _integrated_peak(5.0, 0.05, K, 95.5), rel=1e-7
    )


def test_contact_stiffness_is_the_contact_models_k():
    env = Environment.default()
    assert contact_stiffness(env) == pytest.approx(env.derived.k_edge[0], rel=1e-14)
    assert contact_stiffness(env) == pytest.approx(2.414e9, rel=1e-3)  # docs/environment.md


def test_impact_peak_is_the_hertz_peak_of_the_effective_mass(paper_arm, farm):
    env = Environment.default()
    q = paper.Q_INI1
    down = np.array([0.0, 0.0, -1.0])
    K = contact_stiffness(env)
    m = effective_mass(paper_arm, q, down)
    peak = impact_peak(paper_arm, q, down, 0.013, env)
    assert peak == pytest.approx(hertz_peak(m, 0.013, K), rel=1e-14)
    assert peak == pytest.approx(123.88, abs=0.01)
    # a flat landing on the whole rim: K x 24, the peak x 24^(2/5)
    flat = impact_peak(paper_arm, q, down, 0.013, env, contacts=env.n_rim)
    assert flat == pytest.approx(peak * env.n_rim**0.4, rel=1e-12)
    damped = impact_peak(paper_arm, q, down, 0.013, env, damping=True)
    assert damped == pytest.approx(hertz_peak(m, 0.013, K, damping=env.damping), rel=1e-14)
    qf = farm.configuration(pin.SE3.Identity(), q)
    assert impact_peak(farm, qf, down, 0.013, env) <= peak
    assert impact_peak(paper_arm, q, down, 0.013, env, locked=True) == math.inf


# --------------------------------------------------------------------------- bad inputs
def test_bad_inputs_raise_configuration_errors(paper_arm, farm):
    q, env = paper.Q_INI1, Environment.default()
    down = [0.0, 0.0, -1.0]
    for bad in ([0.0, 0.0, 0.0], [np.nan, 0.0, 1.0], [1.0, 0.0], "down"):
        with pytest.raises(ConfigurationError, match="direction"):
            effective_mass(paper_arm, q, bad)
    with pytest.raises(ConfigurationError, match="point"):
        effective_mass(paper_arm, q, down, [0.0, np.inf, 0.0])
    with pytest.raises(ConfigurationError, match="q"):
        effective_mass(paper_arm, q[:6], down)
    with pytest.raises(ConfigurationError, match="q"):
        effective_mass(farm, q, down)  # a floating arm takes its full configuration
    with pytest.raises(ConfigurationError, match="Arm or FloatingArm"):
        effective_mass(paper_arm.model, q, down)  # type: ignore[arg-type]
    for speed in (0.0, -0.01, np.nan, np.inf):
        with pytest.raises(ConfigurationError, match="speed"):
            impact_peak(paper_arm, q, down, speed, env)
    with pytest.raises(ConfigurationError, match="contacts"):
        impact_peak(paper_arm, q, down, 0.01, env, contacts=0)
    with pytest.raises(ConfigurationError, match="Environment"):
        impact_peak(paper_arm, q, down, 0.01, "plate")  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="mass"):
        hertz_peak(0.0, 0.01, 1e9)
    with pytest.raises(ConfigurationError, match="damping"):
        hertz_peak(8.0, 0.01, 1e9, damping=-1.0)
    with pytest.raises(ConfigurationError, match="stiffness"):
        hertz_peak(8.0, 0.01, 0.0)


def _integrated_push_peak(m: float, v: float, K: float, push: float) -> float:
    """The largest K x^1.5 of m x'' = P - K x^1.5 from x = 0, x' = v, by DOP853: stopped at
    the largest penetration (x' = 0 falling)."""

    def rhs(_t, y):
        return [y[1], (push - K * max(y[0], 0.0) ** 1.5) / m]

    def turned(_t, y):
        return y[1]

    turned.terminal, turned.direction = True, -1
    x_scale = max((1.25 * m * v * v / K) ** 0.4, (2.5 * abs(push) / K) ** (2 / 3))
    scale = x_scale / max(v, math.sqrt(abs(push) * x_scale / m))
    sol = solve_ivp(rhs, (0, 50 * scale), [0.0, v], method="DOP853", rtol=1e-12, atol=1e-18,
                    events=turned)  # fmt: skip
    return float(K * sol.y_events[0][0][0] ** 1.5)


@pytest.mark.parametrize(
    ("mass", "speed", "push"),
    [(6.4, 0.006, 21.0), (7.1, 0.0015, 5.7), (7.5, 0.0097, 2.9), (6.9, 0.004, -3.0),
     (6.9, 0.0, 12.0)],
)  # fmt: skip
def test_event_peak_is_the_integrated_pushed_impact(mass, speed, push):
    """event_peak against the integrated impact of a mass on one Hertz point under a constant
    push (the runs' range: 0-10 mm/s, -3 to 25 N); the elastic closed form without the push,
    and the suddenly applied load's 2.5 P without a speed."""
    K = contact_stiffness(Environment.default())
    got = event_peak(mass, speed, push, K)
    assert got == pytest.approx(_integrated_push_peak(mass, speed, K, push), rel=1e-7)
    if speed > 0:
        assert event_peak(mass, speed, 0.0, K) == pytest.approx(hertz_peak(mass, speed, K),
                                                                rel=1e-13)  # fmt: skip
        assert (got > hertz_peak(mass, speed, K)) == (push > 0)
    else:
        assert got == pytest.approx(2.5 * push, rel=1e-12)
    assert event_peak(mass, speed, push) == pytest.approx(got, rel=1e-14)  # the default K


def test_event_peak_refuses_bad_input():
    assert event_peak(7.0, 0.0, -5.0) == 0.0  # nothing reaches the contact
    assert event_peak(math.inf, 0.01, 1.0) == math.inf
    for kwargs, match in (
        ({"mass": 0.0, "speed": 0.01}, "mass"),
        ({"mass": 7.0, "speed": -0.01}, "speed"),
        ({"mass": 7.0, "speed": 0.01, "push": math.nan}, "push"),
        ({"mass": 7.0, "speed": 0.01, "stiffness": -1.0}, "stiffness"),
    ):
        with pytest.raises(ConfigurationError, match=match):
            event_peak(**kwargs)
