"""DH tables and the URDF they generate (spacepeg.dh), checked against independent oracles."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from spacepeg import paper
from spacepeg.dh import DHTable, build_urdf, dh_transform, paper_dh_table, write_urdf
from spacepeg.errors import ConfigurationError, ModelError, SpacepegError
from spacepeg.model import PAPER_URDF, Arm

REPO = Path(__file__).resolve().parents[1]
COMMITTED_URDF = REPO / "urdf" / "space_manipulator.urdf"


# ----------------------------------------------------------------------------- oracles
# Elementary homogeneous transforms, composed explicitly: an evaluation of the DH formulas that
# shares no code with spacepeg.dh.dh_transform's closed-form matrices.
def rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[1:3, 1:3] = [[c, -s], [s, c]]
    return T


def rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[0:2, 0:2] = [[c, -s], [s, c]]
    return T


def trans(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = [x, y, z]
    return T


def standard_dh_fk(q, a, alpha, d, offset=None) -> np.ndarray:
    """Frame n in frame 0: prod_i Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)."""
    offset = np.zeros(len(q)) if offset is None else offset
    T = np.eye(4)
    for qi, ai, al, di, oi in zip(q, a, alpha, d, offset, strict=True):
        T = T @ rot_z(qi + oi) @ trans(z=di) @ trans(x=ai) @ rot_x(al)
    return T


def modified_dh_fk(q, a, alpha, d, offset) -> np.ndarray:
    """Frame n in frame 0: prod_i Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)."""
    T = np.eye(4)
    for qi, ai, al, di, oi in zip(q, a, alpha, d, offset, strict=True):
        T = T @ rot_x(al) @ trans(x=ai) @ rot_z(qi + oi) @ trans(z=di)
    return T


TOOL = rot_x(np.pi) @ trans(z=paper.TOOL_OFFSET)
"""Flange -> peg tip: Rx(pi) Tz(0.092 m)."""


def random_q(rng, n: int, span: float = np.pi) -> np.ndarray:
    return rng.uniform(-span, span, n)


def small_table(rng, convention: str, n: int = 4) -> DHTable:
    """A random DH table with non-zero theta offsets and every parameter exercised."""
    return DHTable(
        a=rng.uniform(-0.4, 0.4, n),
        alpha=rng.uniform(-np.pi, np.pi, n),
        d=rng.uniform(-0.3, 0.3, n),
        theta_offset=rng.uniform(-np.pi, np.pi, n),
        convention=convention,
        masses=rng.uniform(0.5, 3.0, n),
        coms=rng.uniform(-0.1, 0.1, (n, 3)),
        name=f"test_{convention}",
    )


# ----------------------------------------------------------------------------- the URDF file
def test_regenerated_urdf_matches_committed_and_packaged_copy(tmp_path):
    out = write_urdf(build_urdf(paper_dh_table()), tmp_path / "space_manipulator.urdf")
    regenerated = out.read_text()
    assert '<robot name="space_manipulator">' in regenerated
    assert regenerated == COMMITTED_URDF.read_text()
    assert regenerated == PAPER_URDF.read_text()


def test_urdf_loads_in_yourdfpy_and_pinocchio_with_the_paper_masses():
    urdf = yourdfpy.URDF.load(str(PAPER_URDF), load_meshes=False, build_scene_graph=True)
    assert urdf.actuated_joint_names == [f"joint{i}" for i in range(1, 8)]
    link_mass = sum(link.inertial.mass for link in urdf.robot.links if link.inertial is not None)
    moving = paper.LINK_MASSES.sum() + paper.PEG_MASS
    assert link_mass == pytest.approx(moving + paper.BASE_MASS, abs=1e-12)

    model = pin.buildModelFromUrdf(str(PAPER_URDF))
    assert model.nq == model.nv == paper.N_JOINTS
    assert sum(inertia.mass for inertia in model.inertias[1:]) == pytest.approx(moving, abs=1e-12)
    # the peg is rigidly fixed to link 7: Pinocchio merges it into joint 7's body
    assert model.inertias[7].mass == pytest.approx(paper.LINK_MASSES[6] + paper.PEG_MASS)
    assert Arm.paper().total_mass == pytest.approx(moving, abs=1e-12)


def test_link_centres_of_mass_are_table2_in_dh_frames(rng):
    """Each body's COM, seen from DH frame i, is Table 2's r_i (link 7's is merged with the peg)."""
    arm = Arm.paper()
    q = random_q(rng, 7)
    pin.forwardKinematics(arm.model, arm.data, q)
    frames = arm.dh_frames(q)
    for i in range(1, 7):
        com_world = arm.data.oMi[i].act(arm.model.inertias[i].lever)
        np.testing.assert_allclose(frames[i].actInv(com_world), paper.LINK_COMS[i - 1], atol=1e-12)


def test_yourdfpy_and_pinocchio_agree_on_the_urdf_kinematics(rng):
    urdf = yourdfpy.URDF.load(str(PAPER_URDF), load_meshes=False, build_scene_graph=True)
    arm = Arm.paper()
    for _ in range(20):
        q = random_q(rng, 7)
        urdf.update_cfg(q)
        np.testing.assert_allclose(
            urdf.get_transform("tool", "base_link"), arm.tool_pose(q).homogeneous, atol=1e-12
        )


# ----------------------------------------------------------------------------- forward kinematics
def test_dh_table_forward_matches_the_standard_dh_formula(rng):
    table = paper_dh_table()
    for _ in range(50):
        q = random_q(rng, 7)
        expected = standard_dh_fk(q, paper.DH_A, paper.DH_ALPHA, paper.DH_D)
        np.testing.assert_allclose(table.forward(q), expected, atol=1e-12)


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_dh_transform_with_offsets_matches_the_formula(rng, convention):
    table = small_table(rng, convention)
    oracle = standard_dh_fk if convention == "standard" else modified_dh_fk
    for _ in range(20):
        q = random_q(rng, table.n)
        expected = oracle(q, table.a, table.alpha, table.d, table.theta_offset)
        np.testing.assert_allclose(table.forward(q), expected, atol=1e-12)
    # one row on its own
    T = dh_transform(0.3, 0.1, 0.2, -0.7, modified=convention == "modified")
    row = oracle([0.3], [0.2], [-0.7], [0.1], [0.0])
    np.testing.assert_allclose(T, row, atol=1e-15)


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_generated_urdf_reproduces_dh_kinematics_in_pinocchio(tmp_path, rng, convention):
    """A random table (non-zero theta offsets) -> URDF -> Pinocchio equals the DH product."""
    table = small_table(rng, convention)
    path = write_urdf(build_urdf(table), tmp_path / f"{convention}.urdf")
    arm = Arm.from_urdf(path, "tool")
    assert arm.n == table.n
    oracle = standard_dh_fk if convention == "standard" else modified_dh_fk
    for _ in range(50):
        q = random_q(rng, table.n)
        flange = oracle(q, table.a, table.alpha, table.d, table.theta_offset)
        np.testing.assert_allclose(arm.tool_pose(q).homogeneous, flange @ TOOL, atol=1e-12)
        n = table.n
        np.testing.assert_allclose(arm.frame_pose(q, f"frame{n}").homogeneous, flange, atol=1e-12)


def test_generated_urdf_places_link_inertia_at_the_table_com(tmp_path, rng):
    """COMs are given in DH frame i; the URDF must put them there for either convention."""
    for convention in ("standard", "modified"):
        table = small_table(rng, convention)
        arm = Arm.from_urdf(write_urdf(build_urdf(table), tmp_path / "t.urdf"), "tool")
        q = random_q(rng, table.n)
        pin.forwardKinematics(arm.model, arm.data, q)
        for i in range(1, table.n):  # the last body also carries the peg
            com_world = arm.data.oMi[i].act(arm.model.inertias[i].lever)
            frame_i = arm.frame_pose(q, f"frame{i}")
            np.testing.assert_allclose(frame_i.actInv(com_world), table.coms[i - 1], atol=1e-12)
            assert arm.model.inertias[i].mass == pytest.approx(table.masses[i - 1])


def test_roboticstoolbox_oracle_matches_paper_arm(rng):
    import roboticstoolbox as rtb  # declared in [test]: missing is a failure, not a skip

    robot = rtb.DHRobot(
        [
            rtb.RevoluteDH(d=d, a=a, alpha=alpha)
            for a, alpha, d in zip(paper.DH_A, paper.DH_ALPHA, paper.DH_D, strict=True)
        ],
        name="space_manipulator",
    )
    arm = Arm.paper()
    for q in [paper.Q_INI1, paper.Q_INI2, *(random_q(rng, 7) for _ in range(30))]:
        expected = np.asarray(robot.fkine(q).A) @ TOOL
        pose = arm.tool_pose(q)
        np.testing.assert_allclose(pose.translation, expected[:3, 3], atol=1e-9)
        np.testing.assert_allclose(pose.rotation, expected[:3, :3], atol=1e-9)


# ----------------------------------------------------------------------------- bad tables
def _paper_columns(**overrides) -> dict:
    columns = {
        "a": paper.DH_A,
        "alpha": paper.DH_ALPHA,
        "d": paper.DH_D,
        "theta_offset": np.zeros(7),
        "masses": paper.LINK_MASSES,
    }
    columns.update(overrides)
    return columns


def test_the_reference_columns_are_valid():
    """The bad-table tests below change one thing each from this valid table."""
    assert DHTable(**_paper_columns()).n == 7


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"d": paper.DH_D[:6]}, r"DH column d has shape \(6,\); expected shape \(7,\)"),
        ({"alpha": np.append(paper.DH_ALPHA, 0.0)}, r"DH column alpha has shape \(8,\)"),
        ({"a": np.zeros((7, 1))}, r"DH table column a has shape \(7, 1\)"),
        ({"masses": np.ones(5)}, r"masses has shape \(5,\)"),
        ({"d": np.full(7, np.nan)}, r"DH column d .*NaN"),
        ({"convention": "craig"}, r"DH convention 'craig' is unknown; valid choices: standard"),
        (
            {"lower": np.zeros(7), "upper": np.r_[np.ones(6), -1.0]},
            r"lower \[0\. 0\. 0\. 0\. 0\. 0\. 0\.\] must lie below upper .*-1\.",
        ),
        ({"masses": np.r_[paper.LINK_MASSES[:3], 0.0, paper.LINK_MASSES[4:]]}, r"masses .* 0\. "),
        ({"masses": -paper.LINK_MASSES}, r"-8\.5 .* must be > 0 kg"),
        (
            {"inertias": np.stack([np.eye(3)] * 3 + [np.diag([1.0, -1.0, 1.0])] + [np.eye(3)] * 3)},
            r"inertia of link 4 .*not symmetric positive definite.*-1\.",
        ),
        (
            {"inertias": np.stack([np.eye(3)] * 6 + [np.triu(np.ones((3, 3)))])},
            r"inertia of link 7 .*not symmetric positive definite",
        ),
    ],
    ids=[
        "short-d",
        "long-alpha",
        "2d-a",
        "short-masses",
        "nan-d",
        "convention",
        "inverted-limits",
        "zero-mass",
        "negative-mass",
        "indefinite-inertia",
        "asymmetric-inertia",
    ],
)
def test_bad_dh_table_raises_model_error(overrides, message):
    with pytest.raises(ModelError, match=message) as info:
        DHTable(**_paper_columns(**overrides))
    assert isinstance(info.value, SpacepegError)


def test_build_urdf_rejects_a_non_positive_peg():
    with pytest.raises(ConfigurationError, match=r"peg mass -1\.0 kg"):
        build_urdf(paper_dh_table(), peg_mass=-1.0)


def test_write_urdf_into_a_missing_folder_raises(tmp_path):
    with pytest.raises(ConfigurationError, match=r"folder .*nowhere does not exist"):
        write_urdf(build_urdf(paper_dh_table()), tmp_path / "nowhere" / "arm.urdf")
    assert not (tmp_path / "nowhere").exists()


def test_write_urdf_uses_a_unique_temporary_name_and_refuses_folders(tmp_path):
    urdf = build_urdf(paper_dh_table())
    # the old fixed temporary name: another writer's file there must survive
    other = tmp_path / ".arm.urdf.tmp"
    other.write_text("another writer's")
    path = write_urdf(urdf, tmp_path / "arm.urdf")
    assert other.read_text() == "another writer's"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".arm.urdf.tmp", "arm.urdf"]
    assert oct(path.stat().st_mode & 0o777) == "0o644"
    with pytest.raises(ConfigurationError, match="is a folder"):
        write_urdf(urdf, tmp_path)
    with pytest.raises(ConfigurationError, match="does not exist"):
        write_urdf(urdf, tmp_path / "missing" / "arm.urdf")
