"""Tests of spacepeg.optimize: the null-space particle swarm of Section 3.2 (Eqs. 20-24)."""

from __future__ import annotations

import dataclasses
import json
import logging

import numpy as np
import pytest

from spacepeg import paper
from spacepeg.dh import DHTable, build_urdf, write_urdf
from spacepeg.errors import ConfigurationError
from spacepeg.model import Arm
from spacepeg.optimize import (
    LateralStiffnessPenalty,
    PSOSettings,
    StiffnessOptimum,
    StiffnessProblem,
    gain_sensitivity,
    lateral_stiffness_penalty,
    null_space_projector,
    optimize_stiffness,
    plot_convergence,
    plot_posture,
)
from spacepeg.stiffness import (
    StructuralStiffness,
    TubeSection,
    compliance,
    compliance_batch,
    task_flexibility,
)

PSO = {"pso": PSOSettings.paper()}
SMALL = {"pso": PSOSettings(n_particles=12, iterations=15)}


def flexibility(arm: Arm, q, kc, axis=(0.0, 0.0, 1.0)) -> float:
    return task_flexibility(compliance(arm, q, kc).total, axis)


@pytest.fixture(scope="module")
def paper_run(paper_arm):
    """The paper's experiment 2: 50 particles x 100 iterations from q_ini1, seed 0."""
    return optimize_stiffness(
        paper_arm, paper.Q_INI1, kc_bounds=paper.KC_BOUNDS, seed=0, progress=False, **PSO
    )


# ------------------------------------------------------------------------------- paper settings
@pytest.mark.slow
def test_paper_run_beats_the_papers_own_solution(paper_arm, paper_run):
    ours = paper_run.flexibility
    theirs = flexibility(paper_arm, paper.Q_INI2, paper.KC_PAPER_OPTIMUM)
    assert ours >= theirs
    # measured: 5.18e-4 m/N against 4.27e-4 m/N (x1.21) in this model
    assert ours / theirs > 1.1


@pytest.mark.slow
def test_paper_run_is_over_four_times_the_initial_flexibility(paper_arm, paper_run):
    initial = flexibility(paper_arm, paper.Q_INI1, paper.KC_INITIAL)
    assert paper_run.flexibility_initial == pytest.approx(initial, rel=1e-12)
    np.testing.assert_array_equal(paper_run.kc_initial, paper.KC_INITIAL)
    assert paper_run.ratio >= 4.0
    # and the paper's own solution, in this model, is itself over 4x (4.46x)
    assert flexibility(paper_arm, paper.Q_INI2, paper.KC_PAPER_OPTIMUM) / initial >= 4.0


@pytest.mark.slow
def test_paper_run_keeps_the_tool_pose(paper_arm, paper_run):
    position, orientation = paper_run.pose_error
    assert position <= 1e-4
    assert np.rad2deg(orientation) <= 0.01
    # in fact to numerical precision, unlike the paper's q_ini2 (4.4 mm off)
    assert position < 1e-9 and orientation < 1e-9
    drift, _ = paper_arm.pose_error(paper.Q_INI2, paper_arm.tool_pose(paper.Q_INI1))
    assert drift > 4e-3


@pytest.mark.slow
def test_paper_run_result_fields(paper_arm, paper_run):
    r = paper_run
    n = paper_arm.n
    assert r.q.shape == r.kc.shape == (n,)
    assert r.history.shape == r.flexibility_history.shape == (paper.PSO["iterations"],)
    assert r.iterations_run == paper.PSO["iterations"] and not r.converged
    assert r.n_evaluations == paper.PSO["n_particles"] * (paper.PSO["iterations"] + 1)
    assert np.all(np.diff(r.history) >= 0)  # the global best never gets worse
    assert r.history[-1] == r.value == r.flexibility  # default objective
    assert r.flexibility == pytest.approx(flexibility(paper_arm, r.q, r.kc), rel=1e-12)
    lo, hi = paper.KC_BOUNDS
    assert np.all((r.kc >= lo) & (r.kc <= hi))
    assert np.all((r.q >= paper_arm.lower) & (r.q <= paper_arm.upper))


@pytest.mark.slow
def test_paper_run_is_a_constrained_optimum_in_the_gains(paper_arm, paper_run):
    """KKT in the gains: no admissible gain change raises ||R|| to first order."""
    r = paper_run
    s = gain_sensitivity(paper_arm, r.q, r.kc)
    lo, hi = paper.KC_BOUNDS
    at_lo, at_hi = np.isclose(r.kc, lo), np.isclose(r.kc, hi)
    assert np.all(s.elasticity[at_lo] <= 1e-3)
    assert np.all(s.elasticity[at_hi] >= -1e-3)
    assert np.all(np.abs(s.elasticity[~at_lo & ~at_hi]) <= 1e-3)
    # joint 4 dominates the index; joint 7 moves the tool along no direction at all
    assert np.argmin(s.elasticity) == 3 and np.isclose(r.kc[3], lo)
    assert s.derivative[6] == 0.0


@pytest.mark.slow
def test_index_is_not_monotone_in_the_gains(paper_arm, paper_run):
    """Joint 3's gain has an interior optimum: the lower bound is not automatically best."""
    r = paper_run
    lo, hi = paper.KC_BOUNDS
    assert lo + 500 < r.kc[2] < hi - 500
    for k3 in (lo, hi):
        kc = r.kc.copy()
        kc[2] = k3
        assert flexibility(paper_arm, r.q, kc) < 0.99 * r.flexibility


@pytest.mark.slow
def test_five_seeds_agree_within_one_percent(paper_arm, paper_run):
    values = [paper_run.flexibility]
    for seed in range(1, 5):
        r = optimize_stiffness(
            paper_arm, paper.Q_INI1, kc_bounds=paper.KC_BOUNDS, seed=seed, progress=False, **PSO
        )
        values.append(r.flexibility)
    values = np.array(values)
    assert values.max() / values.min() - 1.0 < 0.01


# ------------------------------------------------------------------------------- determinism
def test_same_seed_same_result_and_no_global_side_effects(paper_arm, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level
    # the legacy global state is what pyswarms' own operators would draw from
    np.random.seed(123)  # noqa: NPY002
    state = np.random.get_state()  # noqa: NPY002
    a = optimize_stiffness(paper_arm, paper.Q_INI1, seed=7, progress=False, **SMALL)
    b = optimize_stiffness(paper_arm, paper.Q_INI1, seed=7, progress=False, **SMALL)
    c = optimize_stiffness(paper_arm, paper.Q_INI1, seed=8, progress=False, **SMALL)
    for key in ("q", "kc", "history", "flexibility_history"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    assert not np.array_equal(a.kc, c.kc)
    after = np.random.get_state()  # noqa: NPY002
    assert after[0] == state[0] and np.array_equal(after[1], state[1]) and after[2:] == state[2:]
    assert list(root.handlers) == handlers and root.level == level
    assert not (tmp_path / "report.log").exists()  # pyswarms' Reporter was kept quiet


def test_zero_velocities_terminate_the_run(paper_arm):
    r = optimize_stiffness(
        paper_arm, paper.Q_INI1, progress=False,
        pso=PSOSettings(n_particles=12, iterations=15, inertia=0.0, c1=0.0, c2=0.0),
    )  # fmt: skip
    assert r.converged and r.iterations_run == 1 and r.history.shape == (1,)


# ------------------------------------------------------------------------------- null space
def test_null_space_projector(paper_arm, rng):
    Q = paper.Q_INI1 + 0.2 * rng.standard_normal((4, paper_arm.n))
    N = null_space_projector(paper_arm, Q)
    for q, Nq in zip(Q, N, strict=True):
        J = paper_arm.jacobian(q)
        np.testing.assert_allclose(J @ Nq, 0.0, atol=1e-12)
        np.testing.assert_allclose(Nq @ Nq, Nq, atol=1e-12)
        np.testing.assert_allclose(Nq, Nq.T, atol=1e-12)
        assert np.trace(Nq) == pytest.approx(1.0)  # the 7-DOF arm's 1-D self-motion
    Np = null_space_projector(paper_arm, paper.Q_INI1, task="position")
    assert Np.shape == (7, 7) and np.trace(Np) == pytest.approx(4.0)


# ------------------------------------------------------------------------------- known optimum
PLANAR_LENGTHS = np.array([0.5, 0.4, 0.3])
PLANAR_Q0 = np.array([-0.8, 1.7, 0.9])
PLANAR_AXIS = np.array([0.0, 1.0, 0.0])  # tool y: in the arm's plane, normal to the last link


@pytest.fixture(scope="module")
def planar_arm(tmp_path_factory):
    """A planar 3R arm, elbow-up only (q2 in [0.1, 2.8] rad): for the 2-D position task its
    self-motion is 1-D, parametrised by the tool's angle phi = q1 + q2 + q3."""
    table = DHTable(
        a=PLANAR_LENGTHS,
        alpha=np.zeros(3),
        d=np.zeros(3),
        theta_offset=np.zeros(3),
        lower=np.array([-np.pi, 0.1, -np.pi]),
        upper=np.array([np.pi, 2.8, np.pi]),
        name="planar3r",
    )
    path = write_urdf(build_urdf(table), tmp_path_factory.mktemp("planar") / "planar3r.urdf")
    return Arm.from_urdf(path, "tool")


def _self_motion(arm: Arm, q0: np.ndarray, step_deg: float) -> np.ndarray:
    """Closed-form IK along phi, the connected piece of the self-motion that holds q0, (m, 3)."""
    l1, l2, l3 = PLANAR_LENGTHS
    target = arm.tool_pose(q0).translation[:2]
    phi = q0.sum() + np.deg2rad(np.arange(-180.0, 180.0, step_deg))
    w = target[:, None] - l3 * np.array([np.cos(phi), np.sin(phi)])
    c2 = (np.sum(w**2, axis=0) - l1**2 - l2**2) / (2 * l1 * l2)
    q2 = np.arccos(np.clip(c2, -1.0, 1.0))
    q1 = np.arctan2(w[1], w[0]) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
    Q = np.stack([q1, q2, phi - q1 - q2], axis=1)
    Q = (Q + np.pi) % (2 * np.pi) - np.pi
    ok = (np.abs(c2) <= 1) & np.all((Q >= arm.lower) & (Q <= arm.upper), axis=1)
    cut = ~ok[:-1] | ~ok[1:] | np.any(np.abs(np.diff(Q, axis=0)) > 0.2, axis=1)
    i0 = int(np.argmin(np.abs(phi - q0.sum())))
    before, after = np.flatnonzero(cut[:i0]), np.flatnonzero(cut[i0:])
    start = before.max() + 1 if before.size else 0
    stop = i0 + after.min() if after.size else len(phi) - 1
    return Q[start : stop + 1]


def _grid(arm: Arm, Q: np.ndarray, gains: np.ndarray, axis) -> np.ndarray:
    """||R|| at every (posture, gain vector): C_ff = C_rest + J_v diag(1/k) J_v^T, (m, g)."""
    rest = compliance_batch(arm, Q, np.inf).total[:, :3, :3]  # K_C = inf: no control part
    Jv = np.array([arm.jacobian(q)[:3] for q in Q])
    C = rest[:, None] + np.einsum("pik,gk,pjk->pgij", Jv, 1.0 / gains, Jv)
    u = np.linalg.solve(C, np.broadcast_to(np.asarray(axis)[:, None], (*C.shape[:-1], 1)))
    return 1.0 / np.linalg.norm(u[..., 0], axis=-1)


def _cube(lo, hi, count):
    g = [np.linspace(a, b, count) for a, b in zip(lo, hi, strict=True)]
    return np.array(np.meshgrid(*g, indexing="ij")).reshape(len(g), -1).T


def test_known_optimum_of_a_planar_arm(planar_arm):
    arm, lo, hi = planar_arm, 1000.0, 5000.0
    # dense grid: phi every 0.5 deg along the self-motion, 9 levels per gain ...
    Q = _self_motion(arm, PLANAR_Q0, 0.5)
    K = _cube([lo] * 3, [hi] * 3, 9)
    F = _grid(arm, Q, K, PLANAR_AXIS)
    i, k = np.unravel_index(np.argmax(F), F.shape)
    # ... refined around its best: phi every 0.02 deg within +-1 deg, gains every 50 N m/rad
    phi_best = Q[i].sum()
    Qf = _self_motion(arm, PLANAR_Q0, 0.02)
    Qf = Qf[np.abs(Qf.sum(axis=1) - phi_best) <= np.deg2rad(1.0)]
    Kf = _cube(np.clip(K[k] - 500, lo, hi), np.clip(K[k] + 500, lo, hi), 11)
    Ff = _grid(arm, Qf, Kf, PLANAR_AXIS)
    i, k = np.unravel_index(np.argmax(Ff), Ff.shape)
    q_grid, kc_grid, f_grid = Qf[i], Kf[k], Ff[i, k]
    # the decomposition used by the grid is the compliance model itself
    assert flexibility(arm, q_grid, kc_grid, PLANAR_AXIS) == pytest.approx(f_grid, rel=1e-10)
    assert abs(q_grid.sum() - PLANAR_Q0.sum()) > 0.5  # the optimum is far from q0 ...
    assert 0.1 + 0.05 < q_grid[1] < 2.8 - 0.05  # ... and not on a joint limit

    r = optimize_stiffness(
        arm, PLANAR_Q0, kc_bounds=(lo, hi), task="position", axis=PLANAR_AXIS,
        pso=PSOSettings(n_particles=20, iterations=50), seed=0, progress=False,
    )  # fmt: skip
    assert r.flexibility == pytest.approx(f_grid, rel=1e-4)
    assert np.rad2deg(abs(r.q.sum() - q_grid.sum())) < 0.2
    np.testing.assert_allclose(r.q, q_grid, atol=np.deg2rad(0.5))
    np.testing.assert_allclose(r.kc, kc_grid, atol=10.0)
    assert r.pose_error[0] < 1e-9  # the position task is kept; the tool angle is free
    assert r.task == "position"


# ------------------------------------------------------------------------------- objectives
def test_lateral_stiffness_penalty(paper_arm):
    """Keep the lateral flexibility within 10% of the initial: the index barely suffers, as
    joints 1, 2 and 6 set the lateral stiffness but hardly touch the task direction."""
    x, y = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)  # tool x is the softer lateral axis
    bound = 1.1 * task_flexibility(compliance(paper_arm, paper.Q_INI1, paper.KC_INITIAL), x)
    penalty = lateral_stiffness_penalty(bound, weight=100.0)
    assert isinstance(penalty, LateralStiffnessPenalty)
    free = optimize_stiffness(paper_arm, paper.Q_INI1, seed=1, progress=False)
    kept = optimize_stiffness(paper_arm, paper.Q_INI1, seed=1, progress=False, objective=penalty)
    Cf = compliance(paper_arm, free.q, free.kc)
    Ck = compliance(paper_arm, kept.q, kept.kc)
    assert task_flexibility(Cf, x) > 1.5 * bound  # unconstrained: soft sideways
    assert task_flexibility(Ck, x) <= 1.001 * bound
    assert task_flexibility(Ck, y) <= 1.001 * bound
    assert kept.flexibility > 0.9 * free.flexibility
    assert kept.value <= kept.flexibility
    with pytest.raises(ConfigurationError, match="max_lateral"):
        lateral_stiffness_penalty(0.0)


def test_custom_objective_of_wrong_shape_raises(paper_arm):
    def bad(arm, Q, KC, C):
        return np.zeros(3)

    with pytest.raises(ConfigurationError, match=r"objective returned shape \(3,\)"):
        optimize_stiffness(paper_arm, paper.Q_INI1, objective=bad, progress=False, **SMALL)


# ------------------------------------------------------------------------------- sensitivity
def test_gain_sensitivity_of_a_pure_control_compliance(paper_arm):
    """Rigid joints and links: ||R|| is homogeneous of degree -1 in K_C, sum(elasticity) = -1."""
    q, kc = paper.Q_INI2, paper.KC_PAPER_OPTIMUM
    s = gain_sensitivity(paper_arm, q, kc, torsional=np.inf, bending=np.inf, links={})
    assert s.elasticity.sum() == pytest.approx(-1.0, abs=1e-6)
    h, step = 0.1, np.eye(7)[3]
    rigid = {"torsional": np.inf, "bending": np.inf, "links": {}}
    f = [
        task_flexibility(compliance(paper_arm, q, kc + d, **rigid).total)
        for d in (h * step, -h * step)
    ]
    assert s.derivative[3] == pytest.approx((f[0] - f[1]) / (2 * h), rel=1e-5)


def test_structure_gives_the_optimum_and_sensitivity_of_the_keywords(paper_arm):
    """`structure=` in place of torsional=, bending=, links=: the same numbers, bit for bit."""
    kwargs = {
        "torsional": np.linspace(2e4, 8e4, 7),
        "bending": 3e5,
        "links": {3: TubeSection(0.05, 0.004, 0.45)},
    }
    structure = StructuralStiffness(**kwargs)
    small = {"pso": PSOSettings(n_particles=6, iterations=5), "seed": 3, "progress": False}
    got = optimize_stiffness(paper_arm, paper.Q_INI1, structure=structure, **small)
    want = optimize_stiffness(paper_arm, paper.Q_INI1, **kwargs, **small)
    assert got.flexibility != optimize_stiffness(paper_arm, paper.Q_INI1, **small).flexibility
    for field in dataclasses.fields(StiffnessOptimum):
        np.testing.assert_array_equal(getattr(got, field.name), getattr(want, field.name))
    q, kc = paper.Q_INI2, paper.KC_PAPER_OPTIMUM
    a = gain_sensitivity(paper_arm, q, kc, structure=StructuralStiffness.rigid())
    b = gain_sensitivity(paper_arm, q, kc, torsional=np.inf, bending=np.inf, links={})
    np.testing.assert_array_equal(a.derivative, b.derivative)
    np.testing.assert_array_equal(a.elasticity, b.elasticity)
    with pytest.raises(ConfigurationError, match="together with torsional"):
        optimize_stiffness(paper_arm, paper.Q_INI1, structure=structure, torsional=1e4, **small)


def test_a_stiffness_problem_or_its_keyword_shorthands_give_the_same_optimum(paper_arm):
    """``problem=StiffnessProblem(...)`` and its fields as keywords: the same optimum, bit for
    bit; a shorthand beside the value replaces its field; an unknown keyword is refused."""
    small = {"pso": PSOSettings(n_particles=6, iterations=5), "seed": 3, "progress": False}
    fields = {"reading": "axial", "kc_bounds": (1500.0, 4500.0), "kc0": 3000.0}
    got = optimize_stiffness(paper_arm, paper.Q_INI1, StiffnessProblem(**fields), **small)
    want = optimize_stiffness(paper_arm, paper.Q_INI1, **fields, **small)
    mixed = optimize_stiffness(
        paper_arm, paper.Q_INI1, StiffnessProblem(reading="axial"), kc_bounds=(1500.0, 4500.0),
        kc0=3000.0, **small,
    )  # fmt: skip
    default = optimize_stiffness(paper_arm, paper.Q_INI1, **small)
    assert got.flexibility != default.flexibility
    for field in dataclasses.fields(StiffnessOptimum):
        for other in (want, mixed):
            np.testing.assert_array_equal(getattr(got, field.name), getattr(other, field.name))
    with pytest.raises(ConfigurationError, match="'readings'"):
        optimize_stiffness(paper_arm, paper.Q_INI1, readings="axial", **small)
    with pytest.raises(ConfigurationError, match="problem"):
        optimize_stiffness(paper_arm, paper.Q_INI1, {"reading": "axial"}, **small)


# ------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kc_bounds": (5000.0, 1000.0)}, "kc_bounds"),
        ({"kc_bounds": (0.0, 5000.0)}, "kc_bounds"),
        ({"kc_bounds": (np.nan, 5000.0)}, "kc_bounds"),
        ({"kc_bounds": (1000.0,)}, "kc_bounds"),
        ({"axis": (0.0, 0.0, 0.0)}, "axis"),
        ({"task": "orientation"}, "orientation"),
        ({"kc0": -1.0}, "kc0"),
        ({"seed": 1.5}, "seed"),
        ({"objective": 3}, "objective"),
    ],
)
def test_bad_settings_raise(paper_arm, kwargs, match):
    with pytest.raises(ConfigurationError, match=match):
        optimize_stiffness(paper_arm, paper.Q_INI1, progress=False, **{**SMALL, **kwargs})


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_particles": 0}, "n_particles = 0"),
        ({"iterations": 0}, "iterations = 0"),
        ({"n_particles": 2.5}, "n_particles = 2.5"),
        ({"inertia": np.nan}, "inertia"),
        ({"c1": -0.5}, "c1 = -0.5"),
        ({"constraint_factor": 0.0}, "constraint_factor"),
        ({"velocity_tol": -1.0}, "velocity_tol"),
    ],
)
def test_bad_swarm_settings_raise(kwargs, match):
    with pytest.raises(ConfigurationError, match=match):
        PSOSettings(**kwargs)


def test_pso_settings_paper_are_section_5_2():
    s = PSOSettings.paper()
    assert (s.n_particles, s.iterations, s.inertia, s.c1, s.c2) == (50, 100, 0.8, 0.5, 0.5)
    assert s == PSOSettings()  # the defaults are the paper's


def test_pso_must_be_settings(paper_arm):
    with pytest.raises(ConfigurationError, match="PSOSettings"):
        optimize_stiffness(paper_arm, paper.Q_INI1, pso={"n_particles": 3}, progress=False)


@pytest.mark.parametrize(
    ("q0", "match"),
    [
        (np.zeros(6), r"shape \(6,\)"),
        (np.full(7, np.nan), "NaN"),
        (np.full(7, 4.0), "joint limits"),
    ],
)
def test_bad_q0_raises(paper_arm, q0, match):
    with pytest.raises(ConfigurationError, match=match):
        optimize_stiffness(paper_arm, q0, progress=False, **SMALL)


# ------------------------------------------------------------------------------- figures
@pytest.mark.slow
def test_figures_are_written_atomically(paper_arm, paper_run, tmp_path):
    ref = {"paper's solution": flexibility(paper_arm, paper.Q_INI2, paper.KC_PAPER_OPTIMUM)}
    a = plot_convergence(paper_run, tmp_path / "conv.png", references=ref)
    b = plot_posture(
        paper_arm, paper.Q_INI1, paper_run.q, paper.KC_INITIAL, paper_run.kc, tmp_path / "post.png"
    )
    for path in (a, b):
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["conv.png", "post.png"]
    with pytest.raises(ConfigurationError, match="format"):
        plot_convergence(paper_run, tmp_path / "conv.nope")
    with pytest.raises(ConfigurationError, match="does not exist"):
        plot_convergence(paper_run, tmp_path / "missing" / "conv.png")


def test_stiffness_optimum_json_round_trip(paper_arm, tmp_path):
    opt = optimize_stiffness(paper_arm, paper.Q_INI1, seed=2, progress=False, **SMALL)
    path = opt.save(tmp_path / "optimum.json")
    assert json.loads(path.read_text())["format"] == "spacepeg.StiffnessOptimum"
    back = StiffnessOptimum.load(path)
    for f in dataclasses.fields(StiffnessOptimum):
        a, b = getattr(back, f.name), getattr(opt, f.name)
        if isinstance(b, np.ndarray):
            assert a.dtype == np.float64
            np.testing.assert_array_equal(a, b, err_msg=f.name)
        else:
            assert a == b and type(a) is type(b), f.name
    # issue 32, 4: equality works as for ExperimentSetup, by value, both ways
    assert back == opt and opt == back and not (back != opt)
    assert dataclasses.replace(opt, kc=opt.kc + 1e-9) != opt
    assert dataclasses.replace(opt, q=opt.q[:-1]) != opt  # another shape: unequal, no raise
    assert dataclasses.replace(opt, converged=not opt.converged) != opt
    assert opt != "optimum.json"
    with pytest.raises(TypeError):
        hash(opt)


def test_stiffness_optimum_load_rejects_other_files(tmp_path):
    (tmp_path / "a.json").write_text("{")
    (tmp_path / "b.json").write_text('{"q": [0.0]}')
    for name in ("a.json", "b.json", "missing.json"):
        with pytest.raises(ConfigurationError, match="cannot load a stiffness optimum"):
            StiffnessOptimum.load(tmp_path / name)


def test_the_axial_reading_is_optimised_and_reported(paper_arm):
    opt = optimize_stiffness(paper_arm, paper.Q_INI1, seed=1, progress=False, reading="axial",
                             **SMALL)  # fmt: skip
    C = compliance(paper_arm, opt.q, opt.kc).total
    assert opt.reading == "axial"
    assert opt.flexibility == pytest.approx(task_flexibility(C, reading="axial"), rel=1e-12)
    C0 = compliance(paper_arm, paper.Q_INI1, paper.KC_INITIAL).total
    assert opt.flexibility_initial == pytest.approx(task_flexibility(C0, reading="axial"))
    assert opt.flexibility > opt.flexibility_initial
    with pytest.raises(ConfigurationError, match="reading"):
        optimize_stiffness(paper_arm, paper.Q_INI1, progress=False, reading="x", **SMALL)


@pytest.mark.parametrize(("iterations", "velocity_tol"), [(30, 0.0), (400, 1.0)])
def test_the_progress_bar_ends_at_the_iterations_run(paper_arm, capsys, iterations, velocity_tol):
    """Issue 26, 6: the bar's last frame shows every iteration that ran (all of them, or as many
    as a converged swarm needed), not the last one tqdm happened to draw."""
    pso = PSOSettings(n_particles=8, iterations=iterations, velocity_tol=velocity_tol)
    opt = optimize_stiffness(paper_arm, paper.Q_INI1, pso=pso, seed=0, progress=True)
    assert opt.converged == (velocity_tol > 0) and opt.iterations_run <= iterations
    frames = [f for f in capsys.readouterr().err.replace("\n", "\r").split("\r") if f.strip()]
    n = opt.iterations_run
    assert "100%" in frames[-1] and f" {n}/{n} " in frames[-1], frames[-3:]


def test_the_posture_figures_labels_do_not_overlap(paper_arm, tmp_path, monkeypatch):
    """Issue 26, 10: Fig. 8(b)'s 3-D panel keeps its "z [m]" clear of the middle panel's label."""
    from spacepeg import optimize

    drawn = []
    monkeypatch.setattr(optimize, "atomic_savefig", lambda fig, path, **_: drawn.append(fig))
    plot_posture(paper_arm, paper.Q_INI1, paper.Q_INI2, paper.KC_INITIAL,
                 paper.KC_PAPER_OPTIMUM, tmp_path / "f.png")  # fmt: skip
    (fig,) = drawn
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    z_label = fig.axes[0].zaxis.label
    assert z_label.get_text() == "z [m]"
    z_box = z_label.get_window_extent(renderer)
    y_box = fig.axes[1].yaxis.label.get_window_extent(renderer)
    assert z_box.x1 < y_box.x0, (z_box, y_box)
