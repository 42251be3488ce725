"""Issue 34: any serial URDF arm runs the paper's method and its three experiments.

xarm7 and the Franka Panda (7 joints, example-robot-data) and UR5 (6 joints): the set-up's
identity, the task placed from the tool pose, the design posture, the relative guards, the
gains' rule, the optimum's arm, and the closed loop (slow) at the paper-like scenario and at
the four corners of the +-5 mm square, fixed base and bus.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import spacepeg as sp
from spacepeg import paper
from spacepeg.arms import (
    AXIS_TOLERANCE,
    arm_gains,
    arm_identity,
    design_posture,
    manipulability,
    place_task,
    self_motion_inertia,
    task_mass,
)
from spacepeg.campaign import RunSpec, params_hash
from spacepeg.errors import ConfigurationError
from spacepeg.model import Arm, example_robot_package_dir, example_robot_urdf
from spacepeg.simulate import MANIPULABILITY_LIMIT, MANIPULABILITY_RATIO, ReachGuard

PANDA_TCP = pin.SE3(pin.utils.rotate("z", -np.pi / 4), np.array([0.0, 0.0, 0.1034]))
FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]


def _xarm7() -> Arm:
    return Arm.from_urdf(example_robot_urdf("xarm_description/urdf/xarm7.urdf"), "link_eef",
                         package_dirs=[example_robot_package_dir()])  # fmt: skip


def _panda() -> Arm:
    return Arm.from_urdf(example_robot_urdf("panda_description/urdf/panda.urdf"), "panda_link8",
                         tool_offset=PANDA_TCP, locked_joints=FINGERS,
                         package_dirs=[example_robot_package_dir()])  # fmt: skip


def _ur5() -> Arm:
    return Arm.from_urdf(example_robot_urdf("ur_description/urdf/ur5_robot.urdf"), "tool0",
                         package_dirs=[example_robot_package_dir()])  # fmt: skip


ARMS = {"xarm7": _xarm7, "panda": _panda}


@pytest.fixture(scope="module", params=list(ARMS))
def own_arm(request) -> Arm:
    return ARMS[request.param]()


# --------------------------------------------------------------------------- identity
def test_the_arm_enters_the_setups_identity_and_the_papers_hashes_stay():
    xarm, again = _xarm7(), _xarm7()
    paper_setup = sp.ExperimentSetup.paper(2)
    assert sp.ExperimentSetup.paper(2, arm=Arm.paper()) == paper_setup  # the paper's: None
    assert sp.ExperimentSetup.paper(2, arm=Arm.paper()).arm is None
    h_paper = params_hash(RunSpec("2", paper_setup))
    h_xarm = params_hash(RunSpec("2", sp.ExperimentSetup.paper(2, arm=xarm)))
    assert h_xarm != h_paper
    assert params_hash(RunSpec("2", sp.ExperimentSetup.paper(2, arm=again))) == h_xarm
    identity = arm_identity(xarm)
    assert identity["tool_frame"] == "link_eef" and identity["locked_joints"] == []
    assert len(identity["urdf_sha256"]) == 64
    panda = arm_identity(_panda())
    assert panda["locked_joints"] == FINGERS and panda["tool_frame"] == "panda_link8"
    np.testing.assert_allclose(panda["tool_offset"][9:], [0.0, 0.0, 0.1034])
    # another tool frame is another arm
    other = Arm.from_urdf(example_robot_urdf("xarm_description/urdf/xarm7.urdf"), "link7")
    assert arm_identity(other) != identity


def test_an_optimum_belongs_to_its_arm():
    xarm = _xarm7()
    q = design_posture(xarm)
    optimum = sp.arm_optimum(xarm, q)
    assert optimum.arm == arm_identity(xarm)
    with pytest.raises(ConfigurationError, match=r"xarm7.*the paper's arm|paper's arm.*xarm7"):
        sp.ExperimentSetup(2, optimum=optimum)
    with pytest.raises(ConfigurationError, match=r"paper's arm.*xarm7"):
        sp.ExperimentSetup(2, arm=xarm, optimum=sp.paper_optimum())
    assert sp.ExperimentSetup(2, arm=xarm, optimum=optimum).optimum is optimum
    # the paper's design does not start xarm7's tool where its task starts
    with pytest.raises(ConfigurationError, match="ill-placed task: the design q0's tool"):
        sp.ExperimentSetup(2, arm=xarm, design=(paper.Q_INI1, paper.KC_INITIAL))
    with pytest.raises(ConfigurationError, match=r"design q0 of xarm7\.urdf.*joint limits"):
        sp.ExperimentSetup(2, arm=xarm, design=(np.full(7, 4.0), paper.KC_INITIAL))
    with pytest.raises(ConfigurationError, match="design kc"):
        sp.ExperimentSetup(2, arm=xarm, design=(q, np.full(6, 1000.0)))
    assert sp.ExperimentSetup(2, arm=xarm, design=(optimum.q, optimum.kc)).design is not None


def test_an_optimum_saved_and_loaded_keeps_its_arm(tmp_path):
    xarm = _xarm7()
    optimum = sp.arm_optimum(xarm, design_posture(xarm))
    back = sp.StiffnessOptimum.load(optimum.save(tmp_path / "o.json"))
    assert back.arm == optimum.arm and back.note == optimum.note
    # an optimum written before optima recorded their arm reads as the paper's arm's
    import json

    doc = json.loads((tmp_path / "o.json").read_text())
    for key in ("arm", "posture_gain", "note"):
        doc.pop(key)
    (tmp_path / "old.json").write_text(json.dumps(doc))
    old = sp.StiffnessOptimum.load(tmp_path / "old.json")
    assert old.arm is None and old.note == ""


def test_an_arm_without_its_meshes_is_the_same_arm_and_light_to_ship():
    import pickle

    panda = _panda()
    light = sp.without_geometry(panda)
    assert panda.visual_model is not None  # example-robot-data's meshes were found
    assert light.visual_model is None and light.collision_model is None
    assert arm_identity(light) == arm_identity(panda)
    q = design_posture(panda)
    np.testing.assert_array_equal(light.tool_pose(q).homogeneous, panda.tool_pose(q).homogeneous)
    np.testing.assert_array_equal(light.mass_matrix(q), panda.mass_matrix(q))
    # measured: 255 MB with the meshes, 0.25 MB without
    assert len(pickle.dumps(light)) < 1e6 < 100 * 1e6 < len(pickle.dumps(panda))
    assert light.model is not panda.model and light.data is not panda.data  # nothing shared


# --------------------------------------------------------------------------- the task
def test_design_posture_points_the_tool_at_the_plate(own_arm):
    q = design_posture(own_arm)
    assert np.all(q >= own_arm.lower) and np.all(q <= own_arm.upper)
    axis = own_arm.tool_pose(q).rotation[:, 2]
    assert np.arccos(min(-axis[2], 1.0)) < 1e-6
    np.testing.assert_array_equal(design_posture(own_arm), q)  # the rule is deterministic
    placement = place_task(own_arm, q)
    np.testing.assert_allclose(placement.x_dst, own_arm.tool_pose(q).translation[:2])
    assert placement.surface_z == pytest.approx(own_arm.tool_pose(q).translation[2] - 0.13)


def test_an_ill_placed_or_unreachable_task_is_named(own_arm):
    q = design_posture(own_arm)
    tilted = q.copy()
    tilted[-2] += 0.2  # the wrist tilts the tool axis off the plate's normal
    with pytest.raises(ConfigurationError, match="ill-placed task: the tool axis"):
        sp.ExperimentSetup(1, arm=own_arm, posture=tilted)
    # near it, design_posture gives a posture with the tool down again
    fixed = design_posture(own_arm, near=tilted)
    axis = own_arm.tool_pose(fixed).rotation[:, 2]
    assert np.arccos(min(-axis[2], 1.0)) < AXIS_TOLERANCE
    with pytest.raises(ConfigurationError, match="unreachable task: the mid-stroke"):
        sp.ExperimentSetup(1, arm=own_arm, task=sp.TaskSettings(reach_margin=0.05))
    with pytest.raises(ConfigurationError, match="posture violates the joint limits"):
        sp.ExperimentSetup(1, arm=own_arm, posture=own_arm.upper + 0.1)


def test_the_guards_are_relative_to_the_start_posture(own_arm):
    # the paper's arm keeps its limit of 0.2 at q_ini1, to rounding
    plant = sp.FixedBasePlant(Arm.paper(), sp.Environment.default(), paper.Q_INI1)
    assert ReachGuard(plant).limit == pytest.approx(MANIPULABILITY_LIMIT, rel=1e-12)
    q = design_posture(own_arm)
    plant = sp.FixedBasePlant(own_arm, sp.Environment.default(), q)
    w = manipulability(own_arm, q)
    assert w < MANIPULABILITY_LIMIT  # the absolute limit would end every run at t = 0
    assert ReachGuard(plant).limit == pytest.approx(MANIPULABILITY_RATIO * w, rel=1e-12)
    assert ReachGuard(plant, manipulability_ratio=0.25).limit == pytest.approx(0.25 * w)


# --------------------------------------------------------------------------- the gains
def test_the_gains_rule_gives_the_papers_values_on_the_papers_arm():
    g = arm_gains(Arm.paper(), paper.Q_INI1)
    assert g.null_stiffness == pytest.approx(50.0, rel=1e-12)
    assert g.null_damping == pytest.approx(15.0, rel=1e-12)
    assert g.K == pytest.approx(paper.SMC["K"], rel=1e-12)
    assert (g.eta, g.force_scale) == (paper.SMC["eta"], 10.0)
    assert g.task_mass == pytest.approx(8.0977, abs=1e-4)
    assert g.self_motion_inertia == pytest.approx(1.0545, abs=1e-4)


def test_the_task_mass_is_the_tool_response_to_a_force(own_arm):
    """Independent check of the rule's task mass: the tool's axial acceleration under a unit
    axial force at rest (forward dynamics, ABA) is (M_x^-1)_zz = 1 / task_mass."""
    q = design_posture(own_arm)
    pose = own_arm.tool_pose(q)
    f = np.concatenate([pose.rotation[:, 2], np.zeros(3)])  # 1 N along the tool axis
    a = own_arm.forward_dynamics(q, np.zeros(own_arm.n), np.zeros(own_arm.n), f)
    accel = (own_arm.jacobian(q) @ a)[2]  # LOCAL: along the tool z-axis (no velocity term)
    # the two paths agree to 1e-9 relative in float64 on either BLAS kernel (measured
    # 1e-14); 1e-9 is the margin
    assert 1.0 / accel == pytest.approx(task_mass(own_arm, q), rel=1e-9)
    null = np.linalg.svd(own_arm.jacobian(q))[2][-1]
    assert self_motion_inertia(own_arm, q) == pytest.approx(
        null @ own_arm.mass_matrix(q) @ null, rel=1e-9
    )


# --------------------------------------------------------------------------- the optimiser
def test_the_swarm_reports_what_the_posture_gives(own_arm):
    """At the mid-range posture (mirror-symmetric) the index is stationary along the
    self-motion and largest there: the swarm returns the posture (posture_gain 1); from the
    design posture the self-motion raises it."""
    mid = np.clip(0.5 * (own_arm.lower + own_arm.upper), -np.pi, np.pi)
    at_mid = sp.arm_optimum(own_arm, mid)
    assert at_mid.posture_gain == pytest.approx(1.0, abs=1e-6)
    Q = sp.self_motion_postures(own_arm, mid, 100, spread=1.0, seed=3)
    from spacepeg.stiffness import compliance_batch, task_flexibility

    C = compliance_batch(own_arm, Q, np.tile(at_mid.kc, (len(Q), 1)))
    flex = task_flexibility(C.total, np.array([0.0, 0.0, 1.0]), reading="radius")
    assert np.abs(Q - mid).max() > 0.5  # the self-motion was explored, far
    assert flex.max() <= at_mid.flexibility * (1 + 1e-9)  # and nothing beats the start
    # from a posture without the mirror symmetry, the self-motion raises the index
    asymmetric = mid + np.where(np.arange(own_arm.n) % 2 == 0, 0.4, 0.0)
    moved = sp.arm_optimum(own_arm, design_posture(own_arm, near=asymmetric))
    assert moved.posture_gain > 1.001 and "self-motion" in moved.note


def test_a_six_joint_arm_optimises_the_gains_alone():
    ur5 = _ur5()
    optimum = sp.arm_optimum(ur5, design_posture(ur5))
    assert "no self-motion, the gains alone are optimised" in optimum.note
    assert optimum.posture_gain == pytest.approx(1.0, abs=1e-9)


# --------------------------------------------------------------------------- closed loop
CORNERS = [(0.005, 0.005), (-0.005, 0.005), (-0.005, -0.005), (0.005, -0.005)]


@pytest.mark.slow
@pytest.mark.parametrize("base", ["fixed", "floating"])
@pytest.mark.parametrize("name", list(ARMS))
def test_own_arm_inserts_in_every_experiment(name, base):
    """Experiments 1-3 on xarm7 and Panda at the paper-like scenario and the four corners
    of the +-5 mm square: each inserts, with a landing peak under 100 N."""
    arm = ARMS[name]()
    for hole in ["paper", *CORNERS]:
        for n in (1, 2, 3):
            r = sp.run_experiment(n, arm=arm, hole_offset=hole, base=base)
            m = r.metrics
            where = (name, base, hole, n)
            assert m.outcome == "inserted", (where, m.outcome)
            assert m.landing_peak < 100.0, (where, m.landing_peak)


@pytest.mark.slow
def test_an_own_arm_run_reads_back_with_its_plate(tmp_path):
    """Saved and loaded, a Panda run keeps the plate its task was placed on (not the paper's
    x_dst): the loaded log's environment is the plant's, and its metrics recomputed from the
    loaded log are the run's."""
    from spacepeg.experiments import experiment_metrics, load_experiment

    arm = _panda()
    r = sp.run_experiment(2, arm=arm, seed=3)
    loaded = load_experiment(r.save(tmp_path / "panda.npz"))
    assert loaded.log.environment == r.log.environment
    # the paper's placement would put the hole elsewhere: the fix is not a no-op here
    assert np.linalg.norm(np.subtract(r.log.environment.hole.center,
                                      paper.X_DST_POSITION[:2])) > 0.05  # fmt: skip
    # the first impact's mass, speed and push need the run's arm (experiment_metrics(arm=))
    assert experiment_metrics(loaded.log, arm=arm).as_json() == r.metrics.as_json()
    assert loaded.metrics.as_json() == r.metrics.as_json()


@pytest.mark.slow
def test_a_six_joint_arm_runs_experiment_2():
    r = sp.run_experiment(2, arm=_ur5(), hole_offset="paper")
    assert r.metrics.outcome == "inserted"
    assert r.metrics.landing_peak < 100.0
    assert r.q0.shape == (6,)


def test_the_command_line_takes_the_arm():
    from spacepeg.cli import _arm_fields, _parser

    urdf = str(example_robot_urdf("panda_description/urdf/panda.urdf"))
    args = _parser().parse_args(
        ["simulate", "--experiment", "2", "--urdf", urdf, "--tool", "panda_link8",
         "--lock", *FINGERS, "--posture", "0", "0", "0", "-90", "0", "90", "45"]
    )  # fmt: skip
    fields = _arm_fields(args)
    assert fields["arm"].n == 7 and arm_identity(fields["arm"])["locked_joints"] == FINGERS
    np.testing.assert_allclose(fields["posture"], np.deg2rad([0, 0, 0, -90, 0, 90, 45]))
    for command in ("optimize", "campaign"):
        parsed = _parser().parse_args([command, "--urdf", urdf, "--tool", "panda_link8"])
        assert parsed.urdf == urdf and parsed.tool == "panda_link8"
    # a campaign ships the arm to its workers without its meshes, as the same arm
    shipped = _arm_fields(parsed, shipped=True)["arm"]
    assert shipped.visual_model is None
    assert arm_identity(shipped) == arm_identity(_arm_fields(parsed)["arm"])
    with pytest.raises(ConfigurationError, match="needs --tool FRAME"):
        _arm_fields(_parser().parse_args(["simulate", "--experiment", "1", "--urdf", urdf]))
    with pytest.raises(ConfigurationError, match="give it"):
        _arm_fields(_parser().parse_args(["simulate", "--experiment", "1", "--tool", "x"]))


@pytest.mark.slow
@pytest.mark.parametrize("experiment", [2, 3])
def test_panda_inserts_the_seeds_whose_peg_rested_on_the_chamfer(experiment):
    # seeds 0, 4 and 9 (holes 1.3-2.4 mm off x_dst) ended "time limit" before the resumed
    # guarded move kept its press: the peg met the chamfer, the touch held it at the tip and
    # the chamfer lifted it off, a 0.7 s cycle of touch and lost contact until 25 s
    panda = _panda()
    q = design_posture(panda)
    optimum = sp.arm_optimum(panda, q)
    for seed in (0, 4, 9):
        setup = sp.ExperimentSetup(experiment, arm=panda, posture=q, optimum=optimum, seed=seed)
        r = sp.run_experiment(setup)
        assert r.metrics.outcome == "inserted", (seed, r.metrics.outcome)
        assert r.metrics.landing_peak < 100.0
