"""Your own arm in the paper's experiments: its identity, its task, its posture and its gains.

The paper's experiments were set up for one arm (Tables 1-2: 45 kg, 1.6 m). Everything here
derives the same set-up for any serial `Arm` from the arm's own quantities, by one rule each
(docs/own-arm.md):

* `arm_identity`: what makes an arm the same arm (the URDF's SHA-256, the tool frame and its
  offset, the locked joints); set-ups, campaigns and optima carry it.
* `place_task`: the plate, the hole and the approach placed from the tool's pose at the start
  posture, as the paper's are from x_ini: the hole under the tool, the plate surface `STROKE`
  below it, its normal along the tool axis; and the task's points checked for reach.
* `design_posture`: a start posture chosen by a stated rule when none is given.
* `arm_gains`: the controllers' settings scaled from the paper's by the arm's own task mass,
  self-motion inertia and F_d.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from . import paper
from .contact import Environment, HoleGeometry
from .errors import ConfigurationError, UnreachablePoseError
from .model import PAPER_URDF, Arm, arm_identity

__all__ = [
    "AXIS_TOLERANCE",
    "STROKE",
    "ArmGains",
    "TaskPlacement",
    "arm_gains",
    "arm_identity",
    "arm_name",
    "design_posture",
    "manipulability",
    "place_task",
    "self_motion_inertia",
    "without_geometry",
]

STROKE = float(paper.X_INI_POSITION[2] - HoleGeometry().surface_z)
"""How far the plate surface lies below the tool at the start posture [m]: the paper's x_ini
150 mm above x_dst, 20 mm of it in the hole, 130 mm."""

AXIS_TOLERANCE = 1.0e-3
"""The largest angle between the tool axis at the start posture and the plate's normal
(world -Z) [rad]. The supervisor holds the start orientation through the insertion: 1 mrad
tilts the peg by 0.02 mm over the 20 mm insertion, a tenth of the 0.2 mm clearance."""

_DOWN = np.array([0.0, 0.0, -1.0])


@functools.cache
def _paper_identity() -> str:
    return json.dumps(arm_identity(Arm.paper()), sort_keys=True)


def is_paper_arm(arm: Arm | dict | None) -> bool:
    """`arm` (an `Arm` or its `arm_identity`; None: the paper's) is the paper's arm."""
    if arm is None:
        return True
    identity = arm if isinstance(arm, dict) else arm_identity(arm)
    return json.dumps(identity, sort_keys=True) == _paper_identity()


def arm_name(arm: Arm | dict | None) -> str:
    """A short name of an arm (an `Arm` or its `arm_identity`) for messages: "the paper's
    arm", or the model's name, tool frame and the first 8 digits of its URDF's SHA-256."""
    if arm is None or is_paper_arm(arm):
        return f"the paper's arm ({PAPER_URDF.name})"
    identity = arm if isinstance(arm, dict) else arm_identity(arm)
    digest = identity.get("urdf_sha256") or identity.get("model_sha256") or ""
    locked = identity.get("locked_joints") or []
    extra = f", locked {', '.join(locked)}" if locked else ""
    label = identity.get("urdf") or identity.get("name")
    return f"{label!s} (tool {identity.get('tool_frame')}{extra}, {digest[:8]})"


def without_geometry(arm: Arm) -> Arm:
    """`arm` without its visual and collision meshes: the same arm (its `arm_identity`, model
    and tool), light to ship to a campaign's workers.

    An arm loaded with its meshes carries them into every pickle of every set-up it is in:
    example-robot-data's Panda pickles to 255 MB, 250 MB of it the visual meshes, and a
    worker took 8 s to unpickle each run's set-up. The runs never draw the arm; without the
    meshes it pickles to about 0.25 MB. The model is copied, so the two arms share nothing
    mutable.

    Raises:
        ConfigurationError: `arm` is not an `Arm`.
    """
    import copy

    if not isinstance(arm, Arm):
        raise ConfigurationError(f"arm = {arm!r}; expected a spacepeg Arm")
    out = Arm(copy.deepcopy(arm.model), arm.tool_frame, dh=arm.dh, urdf_path=arm.urdf_path,
              gravity=arm.model.gravity.linear)  # fmt: skip
    out._built_from(arm.locked_joints, arm.tool_offset, getattr(arm, "base_frame", arm.tool_frame))
    return out


# --------------------------------------------------------------------------- kinematics
def manipulability(arm: Arm, q: ArrayLike) -> float:
    """Yoshikawa's manipulability sqrt(det(J J^T)) of the tool Jacobian (LOCAL, 6 x n) at q
    [rad]: [m^3] for the paper's 7-DOF arm (three linear rows, three angular), the quantity
    `simulate.ReachGuard` watches."""
    J = arm.jacobian(q)
    return math.sqrt(max(float(np.linalg.det(J @ J.T)), 0.0))


def arm_reach(arm: Arm) -> tuple[NDArray[np.float64], float]:
    """(the shoulder's position [m] (3,), the reach [m]: the sum of the joint offsets from the
    shoulder to the tool), as `simulate.ReachGuard` measures it on a fixed base."""
    m = arm.model
    offsets = [m.jointPlacements[i].translation for i in range(2, m.njoints)]
    offsets.append(m.frames[arm.tool_id].placement.translation)
    return m.jointPlacements[1].translation.copy(), float(sum(np.linalg.norm(o) for o in offsets))


def self_motion_inertia(arm: Arm, q: ArrayLike) -> float:
    """The lightest self-motion mode's inertia with the tool held [kg m^2]: the smallest
    eigenvalue of N^T M N (N an orthonormal basis of the tool Jacobian's null space, M the
    joint inertia) at q [rad]; NaN for an arm without self-motion (n <= 6). The paper's arm:
    1.0545 kg m^2 at q_ini1."""
    J = arm.jacobian(q)
    _, s, vt = np.linalg.svd(J)
    rank = int(np.sum(s > 1e-10 * s[0]))
    N = vt[rank:].T
    if N.shape[1] == 0:
        return float("nan")
    return float(np.linalg.eigvalsh(N.T @ arm.mass_matrix(q) @ N)[0])


def task_mass(arm: Arm, q: ArrayLike) -> float:
    """The tool's effective inertia along its axis, 1 / (M_x^-1)_zz [kg], at q [rad] (the
    critic's and the sliding mode's input gain). The paper's arm: 8.10 kg at q_ini1."""
    q = arm.check_q(q)
    return float(1.0 / np.linalg.inv(arm.operational_space(q, np.zeros(arm.n)).inertia)[2, 2])


# --------------------------------------------------------------------------- the task
@dataclass(frozen=True)
class TaskPlacement:
    """Where the task lies for an arm at its start posture.

    Attributes:
        x_dst: the nominal hole's centre in the plate plane (world x, y) [m], (2,): under
            the tool at the start posture.
        surface_z: the nominal plate surface's height [m]: `STROKE` below the tool.
        start: the tool's position at the start posture [m], (3,).
        manipulability: at the start posture [-] (`manipulability`).
    """

    x_dst: np.ndarray
    surface_z: float
    start: np.ndarray
    manipulability: float


def place_task(
    arm: Arm,
    q0: ArrayLike,
    *,
    environment: Environment | None = None,
    manipulability_ratio: float | None = None,
    reach_margin: float | None = None,
    check: bool = True,
) -> TaskPlacement:
    """The task placed from the tool's pose at q0 [rad], its points checked for reach.

    The hole's axis is the tool's axis at q0, the plate surface `STROKE` (130 mm) below the
    tool, as the paper's plate is below x_ini. The plate is horizontal (its normal world +Z),
    so the tool axis at q0 must point along world -Z within `AXIS_TOLERANCE`
    (`design_posture` gives such a posture, also near one of yours).

    With `check`, the task's extreme points are reached by inverse kinematics from q0 with
    the start orientation: the four corners of the search's findable square (the largest
    hole offset, `experiments.hole_offset_range`) at full insertion into the lowest plate
    (`paper.X_DST_UNCERTAINTY` below nominal), and the mid-stroke. Each must converge inside
    the joint limits, keep a manipulability above `manipulability_ratio` of q0's and lie
    within `reach_margin` of the arm's reach from its shoulder: the `simulate.ReachGuard`
    limits (defaults: `simulate.MANIPULABILITY_RATIO`, `simulate.REACH_MARGIN`).

    Raises:
        ConfigurationError: the tool axis is not along world -Z; a point is out of reach,
            beyond the joint limits, too near a singularity or beyond the reach margin (the
            message names the point and what failed).
    """
    from .scenarios import hole_offset_range
    from .simulate import MANIPULABILITY_RATIO, REACH_MARGIN

    q0 = arm.check_q(q0, "posture", limits=True)
    ratio = MANIPULABILITY_RATIO if manipulability_ratio is None else manipulability_ratio
    margin = REACH_MARGIN if reach_margin is None else reach_margin
    env = Environment.default() if environment is None else environment
    tool = arm.tool_pose(q0)
    axis = tool.rotation[:, 2]
    angle = float(np.arccos(np.clip(axis @ _DOWN, -1.0, 1.0)))
    if angle > AXIS_TOLERANCE:
        raise ConfigurationError(
            f"ill-placed task: the tool axis at the posture {np.round(q0, 4).tolist()} rad points"
            f" {np.round(axis, 4).tolist()}, {np.rad2deg(angle):.2f} deg from the plate's normal"
            f" (world -Z); expected within {AXIS_TOLERANCE * 1e3:.1f} mrad"
            " (spacepeg.design_posture(arm, near=q) gives a posture with the tool pointing down)"
        )
    w0 = manipulability(arm, q0)
    start = tool.translation.copy()
    placement = TaskPlacement(start[:2].copy(), float(start[2] - STROKE), start, w0)
    if check:
        _check_reach(arm, q0, tool, placement, env, ratio * w0, margin, hole_offset_range(env)[1])
    return placement


def _check_reach(
    arm: Arm,
    q0: np.ndarray,
    tool: pin.SE3,
    placement: TaskPlacement,
    env: Environment,
    limit: float,
    margin: float,
    radius: float,
) -> None:
    """ConfigurationError naming the first of the task's extreme points that fails."""
    shoulder, reach = arm_reach(arm)
    bottom = placement.surface_z - paper.X_DST_UNCERTAINTY - env.hole.insertion_depth
    corner = radius / math.sqrt(2.0)
    x, y = placement.x_dst
    points = [("the mid-stroke", np.array([x, y, placement.start[2] - STROKE / 2]))]
    for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
        label = (
            f"the search's corner ({sx * corner * 1e3:+.1f}, {sy * corner * 1e3:+.1f}) mm at full"
            " insertion into the lowest plate"
        )
        points.append((label, np.array([x + sx * corner, y + sy * corner, bottom])))
    q = q0
    for label, position in points:
        where = f"{label} (tool at {np.round(position, 4).tolist()} m)"
        if np.linalg.norm(position - shoulder) > margin * reach:
            raise ConfigurationError(
                f"unreachable task: {where} lies {np.linalg.norm(position - shoulder):.3f} m from"
                f" the shoulder; expected within {margin:g} of the arm's reach {reach:.3f} m"
            )
        try:
            q = arm.ik(pin.SE3(tool.rotation, position), q, tol=1e-9, null_target=q0)
        except UnreachablePoseError as exc:
            raise ConfigurationError(
                f"unreachable task: {where} is out of the arm's reach inside its joint limits"
                f" from the posture (inverse kinematics residual {exc})"
            ) from None
        w = manipulability(arm, q)
        if w < limit:
            raise ConfigurationError(
                f"ill-placed task: {where} has a manipulability of {w:.4g}, below the guard's"
                f" {limit:.4g} (a fraction of the start posture's {placement.manipulability:.4g});"
                " expected a posture farther from a singularity"
            )


# --------------------------------------------------------------------------- the posture
DESIGN_CANDIDATES = 48
"""How many seeded postures `design_posture` turns tool-down and scores."""


def design_posture(
    arm: Arm, *, near: ArrayLike | None = None, seed: int = 0, candidates: int | None = None
) -> NDArray[np.float64]:
    """A start posture [rad], (n,), for the paper's task on `arm`, by one rule.

    The rule: take `candidates` postures (`DESIGN_CANDIDATES`): the middle of the joint
    limits (each range clipped to +-pi) and seeded uniform draws over the middle 80 % of the
    clipped ranges; or, with `near`, that posture and draws within +-0.2 rad of it. Turn each
    tool-down: inverse kinematics to the same tool position with the tool axis rotated onto
    world -Z by the smallest rotation. Keep those whose whole task `place_task` can reach
    (joint limits, manipulability and reach guards); return the one with the largest
    manipulability x limit distance, the limit distance being min over joints of
    1 - |q - middle| / (half range) (1 in the middle of every range, 0 at a limit).

    Raises:
        ConfigurationError: no candidate can reach the task (the last reason is named).
    """
    count = DESIGN_CANDIDATES if candidates is None else int(candidates)
    near_key = None if near is None else tuple(np.asarray(near, float).tolist())
    key = (json.dumps(arm_identity(arm), sort_keys=True), near_key, int(seed), count)
    cached = _DESIGNS.get(key)
    if cached is not None:
        return cached.copy()
    lower, upper = np.maximum(arm.lower, -np.pi), np.minimum(arm.upper, np.pi)
    middle, half = 0.5 * (lower + upper), 0.5 * (upper - lower)
    rng = np.random.default_rng([int(seed), 34])
    if near is None:
        draws = rng.uniform(middle - 0.8 * half, middle + 0.8 * half, (count - 1, arm.n))
        first = middle
    else:
        first = arm.check_q(near, "near", limits=True)
        draws = np.clip(first + rng.uniform(-0.2, 0.2, (count - 1, arm.n)), arm.lower, arm.upper)
    best, best_score, reason = None, -np.inf, "no candidate turned tool-down"
    for q in np.vstack([first, draws]):
        pose = arm.tool_pose(q)
        down = pin.SE3(_turn_down(pose.rotation), pose.translation)
        try:
            q_down = arm.ik(down, q, tol=1e-12)
            place_task(arm, q_down)
        except (UnreachablePoseError, ConfigurationError) as exc:
            reason = str(exc)
            continue
        distance = float(np.min(1.0 - np.abs(q_down - middle) / half))
        score = manipulability(arm, q_down) * max(distance, 0.0)
        if score > best_score:
            best, best_score = q_down, score
    if best is None:
        raise ConfigurationError(
            f"design_posture found no posture of {arm_name(arm)} that reaches the task among"
            f" {count} candidates; the last reason: {reason}"
        )
    _DESIGNS[key] = best.copy()
    return best


_DESIGNS: dict[tuple, np.ndarray] = {}


def _turn_down(R: np.ndarray) -> NDArray[np.float64]:
    """`R` rotated (in the world) by the smallest rotation that takes its z-axis to -Z."""
    z = R[:, 2]
    v = np.cross(z, _DOWN)
    s, c = float(np.linalg.norm(v)), float(z @ _DOWN)
    if s < 1e-12:
        return R.copy() if c > 0 else pin.utils.rotate("x", np.pi) @ R
    return pin.exp3(v / s * math.atan2(s, c)) @ R


# --------------------------------------------------------------------------- the gains
@dataclass(frozen=True)
class ArmGains:
    """The controllers' settings for an arm, scaled from the paper's (`arm_gains`).

    Attributes:
        null_stiffness: the servo's self-motion stiffness k_null [N m/rad].
        null_damping: its damping d_null [N m s/rad].
        K: the sliding gain of Eq. (28) [N s/m].
        eta: the switching amplitude of Eq. (28) [N].
        force_scale: the critic's force scale [N].
        task_mass: the tool's effective inertia along its axis at the posture [kg].
        self_motion_inertia: the lightest self-motion mode's inertia [kg m^2] (NaN: none).
    """

    null_stiffness: float
    null_damping: float
    K: float
    eta: float
    force_scale: float
    task_mass: float
    self_motion_inertia: float


@functools.cache
def _paper_reference() -> tuple[float, float]:
    """The paper's arm at q_ini1: (task mass [kg], self-motion inertia [kg m^2]), what its
    settings were set for."""
    arm = Arm.paper()
    return task_mass(arm, paper.Q_INI1), self_motion_inertia(arm, paper.Q_INI1)


def arm_gains(arm: Arm, q0: ArrayLike, force: float = 30.0) -> ArmGains:
    """The paper's controller settings carried to `arm` at posture q0 [rad], pressing with F_d
    = `force` [N], by one rule: each setting keeps the rate or the ratio it has on the paper's
    arm at q_ini1.

    * k_null, d_null (50 N m/rad, 15 N m s/rad) scale with the self-motion inertia
      (`self_motion_inertia`, 1.0545 kg m^2 on the paper's arm): the self-motion keeps its
      6.9 rad/s and its damping ratio. Without self-motion (n = 6) they act on nothing and stay.
    * the sliding gain K (2 N s/m) scales with the task mass (`task_mass`, 8.098 kg): the rate
      K / m stays.
    * eta (1.2 N) and the critic's force scale (10 N) scale with F_d (30 N).
    * Rates and speeds stay: Lambda (0.1 1/s), epsilon (0.5 m/s), the observer's gain (20 1/s),
      the posture gain (10 1/s), k_pf (0.35), the critic's s_scale (0.01 m/s); the critic takes
      its task mass from the controller's model at each reset already. The impedance K_m =
      C_A^-1 is the arm's own compliance model, and B_x its own critical damping of M_x.

    On the paper's arm at q_ini1 this gives the paper's values (to rounding); at its optimum
    K = 2.0002 N s/m and k_null = 49.91 N m/rad (docs/own-arm.md). The paper's own set-ups
    keep the paper's values.
    """
    m_ref, i_ref = _paper_reference()
    m = task_mass(arm, q0)
    inertia = self_motion_inertia(arm, q0)
    scale = inertia / i_ref if np.isfinite(inertia) else 1.0
    f = float(force) / float(paper.FORCE_DESIRED[2])
    return ArmGains(
        null_stiffness=50.0 * scale,
        null_damping=15.0 * scale,
        K=paper.SMC["K"] * m / m_ref,
        eta=paper.SMC["eta"] * f,
        force_scale=10.0 * f,
        task_mass=m,
        self_motion_inertia=inertia,
    )
