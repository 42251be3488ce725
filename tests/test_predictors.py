"""`spacepeg.predictors`: the approach speed against a numerical integration of the closed
loop, each index against its definition computed another way (the rigid apparent stiffness is
the axial flexibility's inverse; the flexible one the static deflection of joint springs in
series; the predicted peak the Hertz closed form of the two), the impact objectives against
the indices, and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from spacepeg import paper
from spacepeg.contact import Environment
from spacepeg.control import task_damping
from spacepeg.errors import ConfigurationError
from spacepeg.impact import contact_stiffness, effective_mass, hertz_peak
from spacepeg.predictors import (
    IMPACT_OBJECTIVES,
    INDICES,
    PRESS_FORCE,
    approach_speed,
    design_indices,
)
from spacepeg.stiffness import compliance, compliance_batch, task_flexibility


def _spd(rng: np.random.Generator, scale: float, spread: float) -> np.ndarray:
    A = rng.normal(size=(6, 6))
    Q, _ = np.linalg.qr(A)
    return scale * (Q * np.geomspace(1.0, spread, 6)) @ Q.T


def _integrated_peak_speed(M, K, f, ratio, axis) -> float:
    """max |axis . e'| of M e'' + B e' + K e = f from rest, by RK45 to 1e-11."""
    B = task_damping(M, K, ratio)
    Minv = np.linalg.inv(M)
    w = np.sqrt(np.linalg.eigvals(np.linalg.solve(M, K)).real)

    def rhs(_t, y):
        e, de = y[:6], y[6:]
        return np.concatenate([de, Minv @ (f - B @ de - K @ e)])

    t_end = 20.0 / w.min()
    sol = solve_ivp(rhs, (0.0, t_end), np.zeros(12), rtol=1e-11, atol=1e-14, dense_output=True)
    t = np.linspace(0.0, t_end, 200_001)
    return float(np.abs(axis @ sol.sol(t)[6:9]).max())


@pytest.mark.parametrize("ratio", [0.4, 1.0, 1.7])
def test_approach_speed_is_the_integrated_step_response_peak(rng, ratio):
    M = _spd(rng, 2.0, 30.0)
    K = _spd(rng, 1e3, 50.0)
    f = rng.normal(size=6) * 20.0
    axis = np.array([0.0, 0.0, 1.0])
    got = approach_speed(M, K, f, axis, ratio=ratio)
    want = _integrated_peak_speed(M, K, f, ratio, axis)
    assert got == pytest.approx(want, rel=1e-6)


def test_approach_speed_of_one_mode_is_the_closed_form():
    """Decoupled and critically damped along z: e' = (f/m) t exp(-w t), largest at t = 1/w:
    v* = f / (m w e)."""
    m, k, f = 3.0, 1200.0, 40.5
    M, K = np.eye(6) * m, np.eye(6) * k
    force = np.zeros(6)
    force[2] = f
    w = np.sqrt(k / m)
    assert approach_speed(M, K, force) == pytest.approx(f / (m * w * np.e), rel=1e-12)


def test_design_indices_against_their_definitions(paper_arm):
    q, kc = paper.Q_INI1, paper.KC_INITIAL
    rigid = design_indices(paper_arm, q, kc)
    assert list(rigid) == list(INDICES)
    C = compliance(paper_arm, q, kc).total
    assert rigid["flexibility_radius"] == pytest.approx(task_flexibility(C, reading="radius"))
    assert rigid["apparent_stiffness"] == pytest.approx(1.0 / rigid["flexibility_axial"])
    # the effective mass along the tool axis, and the Hertz peak of that mass and speed
    axis = paper_arm.tool_pose(q).rotation[:, 2]
    assert rigid["effective_mass"] == pytest.approx(effective_mass(paper_arm, q, axis))
    k = contact_stiffness(Environment.default())
    want = hertz_peak(rigid["effective_mass"], rigid["approach_speed"], k)
    assert rigid["predicted_peak"] == pytest.approx(want)
    # the approach speed of the loop's own M_x, K_m and the press (1 + k_pf) F_d along z
    ops = paper_arm.operational_space(q, np.zeros(7))
    press = np.zeros(6)
    press[2] = (1.0 + paper.SMC["k_pf"]) * PRESS_FORCE
    K_m = compliance(paper_arm, q, kc).stiffness
    assert rigid["approach_speed"] == pytest.approx(approach_speed(ops.inertia, K_m, press))
    assert rigid["apparent_damping"] == pytest.approx(task_damping(ops.inertia, K_m)[2, 2])
    assert 7.0 < rigid["effective_mass"] < 10.0  # the arm's links along the tool axis


def test_flexible_apparent_stiffness_is_the_springs_in_series(paper_arm):
    """Under a static force f along the tool z-axis, the joint springs K_T deflect by
    K_T^-1 J^T f behind the servo: the tool moves C_A f + J K_T^-1 J^T f, the two
    compliances in series (tool frame)."""
    q, kc = paper.Q_INI1, paper.KC_INITIAL
    kt = np.full(7, 2.0e4)
    flexible = design_indices(paper_arm, q, kc, joints="flexible", torsional=kt)
    rigid = design_indices(paper_arm, q, kc)
    J = paper_arm.operational_space(q, np.zeros(7)).jacobian
    f = np.zeros(6)
    f[2] = 1.0
    deflection = compliance(paper_arm, q, kc).total @ f + J @ ((J.T @ f) / kt)
    assert flexible["apparent_stiffness"] == pytest.approx(1.0 / deflection[2], rel=1e-12)
    assert flexible["apparent_stiffness"] < rigid["apparent_stiffness"]
    # springs a million times stiffer: the rigid figure
    stiff = design_indices(paper_arm, q, kc, joints="flexible", torsional=kt * 1e6)
    assert stiff["apparent_stiffness"] == pytest.approx(rigid["apparent_stiffness"], rel=1e-5)
    for name in INDICES:  # only the apparent stiffness is of the plant's joints
        if name != "apparent_stiffness":
            assert flexible[name] == rigid[name], name


def test_impact_objectives_minimise_their_index(paper_arm):
    Q = np.stack([paper.Q_INI1, paper.Q_INI2])
    KC = np.stack([paper.KC_INITIAL, np.asarray(paper.KC_PAPER_OPTIMUM, float)])
    C = compliance_batch(paper_arm, Q, KC)
    for index, objective in IMPACT_OBJECTIVES.items():
        got = objective(paper_arm, Q, KC, C)
        want = [design_indices(paper_arm, q, kc)[index] for q, kc in zip(Q, KC, strict=True)]
        np.testing.assert_allclose(-got, want, rtol=1e-9)  # batched against one by one
    # the stiffer gains at q_ini1 carry the press less far: a slower approach, a lower peak
    a = design_indices(paper_arm, paper.Q_INI1, paper.KC_INITIAL)
    b = design_indices(paper_arm, paper.Q_INI2, paper.KC_PAPER_OPTIMUM)
    assert a["approach_speed"] < b["approach_speed"] and a["predicted_peak"] < b["predicted_peak"]


def test_bad_input_is_named(paper_arm):
    M, K = np.eye(6), np.eye(6)
    with pytest.raises(ConfigurationError, match="expected"):
        approach_speed(np.eye(5), K, np.zeros(6))
    with pytest.raises(ConfigurationError, match="axis"):
        approach_speed(M, K, np.ones(6), (0.0, 0.0, 0.0))
    with pytest.raises(ConfigurationError, match="ratio"):
        approach_speed(M, K, np.ones(6), ratio=0.0)
    with pytest.raises(ConfigurationError, match="positive definite"):
        approach_speed(M, -K, np.ones(6))
    with pytest.raises(ConfigurationError, match="joints"):
        design_indices(paper_arm, paper.Q_INI1, paper.KC_INITIAL, joints="elastic")
    with pytest.raises(ConfigurationError, match="q0"):
        design_indices(paper_arm, np.full(7, np.nan), paper.KC_INITIAL)
