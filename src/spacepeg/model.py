"""`Arm`: a Pinocchio model of a serial arm with a tool frame — kinematics and dynamics.

Everything downstream (stiffness, optimiser, controllers, simulator) asks an `Arm` for poses,
Jacobians and operational-space dynamics. Conventions:

* SI units and radians; twists and wrenches are ordered [linear; angular] like Pinocchio's.
* Gravity is off by default (the arm is in orbit); ``gravity=True`` turns on 9.81 m/s^2 along
  world -Z (`STANDARD_GRAVITY`), a (3,) vector [m/s^2] in world axes any other.
* Tool wrenches ``f_tool`` are [force; torque] applied BY THE ENVIRONMENT ON THE TOOL, in world
  axes, the torque taken about the tool frame's origin.

`arm_identity` says what makes an arm the same arm (its URDF's digest, tool frame and locked
joints): set-ups, campaigns and optima carry it.
"""

from __future__ import annotations

import contextlib
import copy
import functools
import hashlib
import os
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from . import _linalg, paper
from ._geometry import joint_axis, rotation_z_to
from ._validate import as_vector
from .errors import ConfigurationError, ModelError, UnreachablePoseError

if TYPE_CHECKING:
    from .dh import DHTable

__all__ = [
    "PAPER_URDF",
    "STANDARD_GRAVITY",
    "Arm",
    "OperationalSpace",
    "arm_identity",
    "chain_of",
    "example_robot_urdf",
    "gravity_vector",
    "perturbed_arm",
]

PAPER_URDF = Path(__file__).resolve().parent / "data" / "space_manipulator.urdf"
"""The committed URDF of the paper's arm (a copy of urdf/space_manipulator.urdf)."""

STANDARD_GRAVITY = (0.0, 0.0, -9.81)
"""The gravity of ``gravity=True`` [m/s^2], world axes: 1 g along world -Z."""

_FRAMES = {
    "local": pin.ReferenceFrame.LOCAL,
    "world": pin.ReferenceFrame.WORLD,
    "local_world_aligned": pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
}


@dataclass(frozen=True)
class OperationalSpace:
    """Operational-space dynamics of Eq. (3) at one state, in the tool (LOCAL) frame.

    With the dynamically consistent inverse Jbar = M^-1 J^T M_x and q_dot = Jbar x_dot (no
    self-motion), a task force F produces M_x x_ddot + C_x x_dot = F, where x_ddot = J q_ddot +
    J_dot q_dot. For a general q_dot, the velocity term is `bias` = (Jbar^T C - M_x J_dot) q_dot.

    Attributes:
        inertia: M_x = (J M^-1 J^T)^-1 [kg, kg m, kg m^2], shape (6, 6).
        coriolis: C_x = (Jbar^T C - M_x J_dot) Jbar, shape (6, 6).
        jacobian: J, the tool Jacobian, shape (6, n).
        jacobian_derivative: J_dot, shape (6, n).
        dyn_inverse: Jbar, shape (n, 6).
        bias: (Jbar^T C - M_x J_dot) q_dot [N, N m], shape (6,).
    """

    inertia: np.ndarray
    coriolis: np.ndarray
    jacobian: np.ndarray
    jacobian_derivative: np.ndarray
    dyn_inverse: np.ndarray
    bias: np.ndarray

    @property
    def null_space(self) -> NDArray[np.float64]:
        """Dynamically consistent null-space projector of torques, I - J^T Jbar^T, (n, n)."""
        n = self.jacobian.shape[1]
        return np.eye(n) - self.jacobian.T @ self.dyn_inverse.T


def example_robot_urdf(relative: str) -> Path:
    """Path of a URDF shipped by example-robot-data, e.g. ``"panda_description/urdf/panda.urdf"``.

    example-robot-data 6 installs its robots under ``<prefix>/share/example-robot-data/robots``.
    """
    import importlib.metadata as md

    try:
        dist = md.distribution("example-robot-data")
    except md.PackageNotFoundError as exc:
        raise ModelError(
            "example-robot-data is not installed (pip install example-robot-data)"
        ) from exc
    for f in dist.files or []:
        if str(f).replace("\\", "/").endswith("example-robot-data/robots/" + relative):
            return Path(str(dist.locate_file(f))).resolve()
    raise ModelError(f"example-robot-data has no file robots/{relative}")


def example_robot_package_dir() -> Path:
    """The folder example-robot-data's ``package://`` mesh URIs resolve against.

    Its URDFs name meshes ``package://example-robot-data/robots/<robot>_description/...``, so
    this is the ``share`` folder that holds ``example-robot-data/robots``.
    """
    robots = example_robot_urdf("panda_description/urdf/panda.urdf").parents[2]
    return robots.parents[1]


class Arm:
    """A fixed-base serial arm in Pinocchio with a named tool frame.

    Build it with `Arm.paper()` (the paper's 7-DOF arm with its peg) or `Arm.from_urdf`.

    Attributes:
        model, data: Pinocchio model and data of the dynamics.
        visual_model, collision_model: geometry models (may be None).
        tool_frame: the tool frame's name; ``tool_id`` its Pinocchio frame index.
        dh: the `DHTable` this arm came from, if any.
        urdf_path: the URDF it was loaded from.
        locked_joints: the URDF's joints `from_urdf` froze at zero and removed, in order.
        tool_offset: the tool's placement in `base_frame` that `from_urdf` added, or None.
        base_frame: the URDF frame the tool was named from (`tool_frame` unless an offset
            added a ``tool`` frame to it).
    """

    def __init__(
        self,
        model: pin.Model,
        tool_frame: str,
        *,
        visual_model: pin.GeometryModel | None = None,
        collision_model: pin.GeometryModel | None = None,
        dh: DHTable | None = None,
        urdf_path: Path | None = None,
        gravity: bool | ArrayLike = False,
    ) -> None:
        if not model.existFrame(tool_frame):
            raise ModelError(
                f"tool frame {tool_frame!r} is not in the model",
                valid=[f.name for f in model.frames],
            )
        if model.nq != model.nv or any(j.nq != 1 for j in model.joints[1:]):
            raise ModelError("only serial arms of 1-DOF joints are supported (nq == nv)")
        g = gravity_vector(gravity)
        zero = pin.Motion.Zero()
        model.gravity = pin.Motion(np.concatenate([g, np.zeros(3)])) if g.any() else zero
        self.model = model
        self.data = model.createData()
        self.visual_model = visual_model
        self.collision_model = collision_model
        self.tool_frame = tool_frame
        self.tool_id = model.getFrameId(tool_frame)
        self.dh = dh
        self.urdf_path = urdf_path
        self.gravity = bool(g.any())
        self.locked_joints: tuple[str, ...] = ()
        self.tool_offset: pin.SE3 | None = None
        self.base_frame = tool_frame

    def __repr__(self) -> str:
        """One line: name, joint count, tool frame, moving mass [kg], and the URDF's file."""
        source = f", urdf={self.urdf_path.name!r}" if self.urdf_path is not None else ""
        return (
            f"<Arm {self.model.name!r}: {self.n} joints, tool {self.tool_frame!r}, moving mass "
            f"{self.total_mass:.3f} kg{', gravity on' if self.gravity else ''}{source}>"
        )

    # ---------------------------------------------------------------- construction
    @classmethod
    def paper(cls, *, gravity: bool = False) -> Arm:
        """The paper's 7-DOF arm (Tables 1-2) with its 5 kg peg and a ``tool`` frame at the tip."""
        from .dh import paper_dh_table

        arm = cls.from_urdf(PAPER_URDF, "tool", gravity=gravity)
        arm.dh = paper_dh_table()
        return arm

    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        tool_frame: str,
        tool_offset: pin.SE3 | None = None,
        package_dirs: list[str | Path] | None = None,
        *,
        locked_joints: list[str] | None = None,
        gravity: bool = False,
    ) -> Arm:
        """Load any serial arm from a URDF file.

        Args:
            path: the URDF file.
            tool_frame: an existing frame; with a non-identity `tool_offset`, a new frame named
                ``tool`` is added at ``tool_frame * tool_offset`` and becomes the tool.
            tool_offset: placement of the tool in `tool_frame` (default identity).
            package_dirs: folders searched for ``package://`` meshes (default: every folder
                above the URDF, which finds the packages of a ROS-style share/ tree such as
                example-robot-data's).
            locked_joints: joints frozen at zero and removed (e.g. a gripper's fingers), so
                that the arm left is a serial chain of revolute joints.
            gravity: include gravity (default off: the arm is in orbit).
        """
        path = Path(path)
        if not path.is_file():
            raise ModelError(f"URDF file {path} does not exist")
        dirs = [
            str(p) for p in (package_dirs if package_dirs is not None else path.resolve().parents)
        ]
        try:
            with _captured_stderr() as native:
                model = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as exc:
            detail = " ".join(native.text.split())
            raise ModelError(
                f"Pinocchio could not parse URDF {path}: {exc}"
                + (f" (urdfdom: {detail[:300]})" if detail else "")
            ) from exc
        visual = collision = None
        try:
            visual = pin.buildGeomFromUrdf(
                model, str(path), pin.GeometryType.VISUAL, package_dirs=dirs
            )
            collision = pin.buildGeomFromUrdf(
                model, str(path), pin.GeometryType.COLLISION, package_dirs=dirs
            )
        except (RuntimeError, ValueError):
            visual = collision = None  # meshes not found: kinematics and dynamics still work
        if locked_joints:
            unknown = [j for j in locked_joints if not model.existJointName(j)]
            if unknown:
                raise ModelError(
                    f"locked joints {unknown} are not in {path.name}", valid=list(model.names)[1:]
                )
            ids = [model.getJointId(j) for j in locked_joints]
            q_lock = pin.neutral(model)
            if visual is not None and collision is not None:
                model, (visual, collision) = pin.buildReducedModel(
                    model, [visual, collision], ids, q_lock
                )
            else:
                model = pin.buildReducedModel(model, ids, q_lock)
        if not model.existFrame(tool_frame):
            raise ModelError(
                f"tool frame {tool_frame!r} is not in {path.name}",
                valid=[f.name for f in model.frames],
            )
        if tool_offset is not None and not tool_offset.isIdentity():
            if model.existFrame("tool"):
                # Pinocchio would add a second frame "tool" and getFrameId("tool") would return
                # the URDF's one, not the offset one
                raise ModelError(
                    f"{path.name} already has a frame named 'tool'; pass tool_frame='tool' "
                    f"without tool_offset, or an offset from another frame than {tool_frame!r} "
                    "in a URDF without a 'tool' frame"
                )
            parent = model.frames[model.getFrameId(tool_frame)]
            placement = parent.placement * tool_offset
            model.addFrame(
                pin.Frame(
                    "tool",
                    parent.parentJoint,
                    model.getFrameId(tool_frame),
                    placement,
                    pin.FrameType.OP_FRAME,
                )
            )
            offset: pin.SE3 | None = tool_offset.copy()
            named, tool_frame = tool_frame, "tool"
        else:
            offset, named = None, tool_frame
        arm = cls(
            model,
            tool_frame,
            visual_model=visual,
            collision_model=collision,
            urdf_path=path,
            gravity=gravity,
        )
        arm._built_from(tuple(locked_joints or ()), offset, named)
        return arm

    def _built_from(
        self, locked_joints: tuple[str, ...], tool_offset: pin.SE3 | None, base_frame: str
    ) -> None:
        """Record how `from_urdf` built the arm (its identity, `arms.arm_identity`)."""
        self.locked_joints, self.tool_offset, self.base_frame = (
            locked_joints, tool_offset, base_frame
        )  # fmt: skip

    # ---------------------------------------------------------------- basics
    @property
    def n(self) -> int:
        """Number of joints."""
        return self.model.nv

    @property
    def lower(self) -> NDArray[np.float64]:
        """Lower joint limits [rad], shape (n,)."""
        return np.asarray(self.model.lowerPositionLimit).copy()

    @property
    def upper(self) -> NDArray[np.float64]:
        """Upper joint limits [rad], shape (n,)."""
        return np.asarray(self.model.upperPositionLimit).copy()

    @cached_property
    def _lower_indices(self) -> tuple[np.ndarray, np.ndarray]:
        """The strict lower triangle's indices of an (n, n) matrix."""
        return np.tril_indices(self.model.nv, -1)

    @cached_property
    def total_mass(self) -> float:
        """Mass of the moving bodies [kg] (a fixed base's own mass is not part of the model)."""
        return float(sum(self.model.inertias[i].mass for i in range(1, self.model.njoints)))

    def with_gravity(self, gravity: bool | ArrayLike) -> Arm:
        """This arm under `gravity`: True (`STANDARD_GRAVITY`), False (none) or a (3,) vector
        [m/s^2], world axes. The arm itself if its model has that gravity already, else a copy
        (model and data its own; geometry, DH table and URDF path shared).

        Raises:
            ConfigurationError: `gravity` is neither a bool nor three finite numbers.
        """
        g = gravity_vector(gravity)
        if np.array_equal(g, self.model.gravity.linear):
            return self
        out = Arm(copy.deepcopy(self.model), self.tool_frame, visual_model=self.visual_model,
                  collision_model=self.collision_model, dh=self.dh, urdf_path=self.urdf_path,
                  gravity=g)  # fmt: skip
        out._built_from(self.locked_joints, self.tool_offset, self.base_frame)
        return out

    def check_q(
        self, q: ArrayLike, name: str = "q", *, limits: bool = False
    ) -> NDArray[np.float64]:
        """Validate a joint vector [rad]; with `limits`, also the joint limits."""
        q = as_vector(q, name, self.n)
        if limits and (np.any(q < self.lower - 1e-9) or np.any(q > self.upper + 1e-9)):
            bad = np.flatnonzero((q < self.lower - 1e-9) | (q > self.upper + 1e-9))
            names = list(self.model.names)[1:]
            where = "; ".join(
                f"joint {i + 1} ({names[i]}) = {q[i]:.4f} rad, expected within "
                f"[{self.lower[i]:.4f}, {self.upper[i]:.4f}]"
                for i in bad
            )
            raise ConfigurationError(
                f"{name} violates the joint limits at joints {(bad + 1).tolist()}: {where}"
            )
        return q

    def _frame(self, frame: str) -> pin.ReferenceFrame:
        try:
            return _FRAMES[frame]
        except KeyError:
            raise ModelError(f"Jacobian frame {frame!r} is unknown", valid=list(_FRAMES)) from None

    # ---------------------------------------------------------------- kinematics
    def tool_pose(self, q: ArrayLike) -> pin.SE3:
        """World placement of the tool frame at joint angles q [rad]."""
        q = self.check_q(q)
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, self.tool_id).copy()

    def frame_pose(self, q: ArrayLike, frame: str) -> pin.SE3:
        """World placement of any named frame at q."""
        if not self.model.existFrame(frame):
            raise ModelError(
                f"frame {frame!r} is unknown", valid=[f.name for f in self.model.frames]
            )
        q = self.check_q(q)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.model.getFrameId(frame)].copy()

    def jacobian(self, q: ArrayLike, frame: str = "local") -> NDArray[np.float64]:
        """Tool Jacobian, shape (6, n), rows [linear; angular].

        Args:
            q: joint angles [rad], shape (n,).
            frame: "local" (tool frame), "world" (spatial, at the world origin) or
                "local_world_aligned" (tool origin, world axes).
        """
        return self._jacobian(self.check_q(q), self._frame(frame))

    def jacobian_derivative(
        self, q: ArrayLike, v: ArrayLike, frame: str = "local"
    ) -> NDArray[np.float64]:
        """Time derivative of `jacobian(q, frame)` along joint velocity v [rad/s], shape (6, n)."""
        ref = self._frame(frame)
        return self._jacobian_derivative(self.check_q(q), as_vector(v, "v", self.n), ref)

    def tool_velocity(
        self, q: ArrayLike, v: ArrayLike, frame: str = "local"
    ) -> NDArray[np.float64]:
        """Tool twist [m/s; rad/s] in the given frame, shape (6,)."""
        return self.jacobian(q, frame) @ as_vector(v, "v", self.n)

    # ---------------------------------------------------------------- dynamics
    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """Joint-space inertia M(q), shape (n, n)."""
        return self._mass_matrix(self.check_q(q))

    def coriolis_matrix(self, q: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
        """Coriolis matrix C(q, v) with C v the velocity torques and M_dot - 2C skew, (n, n)."""
        q, v = self.check_q(q), as_vector(v, "v", self.n)
        return pin.computeCoriolisMatrix(self.model, self.data, q, v).copy()

    # the public methods' bodies without input checks, for callers that checked already
    def _tool_pose(self, q: np.ndarray) -> pin.SE3:
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, self.tool_id).copy()

    def _jacobian(self, q: np.ndarray, ref: pin.ReferenceFrame) -> NDArray[np.float64]:
        return pin.computeFrameJacobian(self.model, self.data, q, self.tool_id, ref).copy()

    def _jacobian_derivative(
        self, q: np.ndarray, v: np.ndarray, ref: pin.ReferenceFrame
    ) -> NDArray[np.float64]:
        pin.computeJointJacobiansTimeVariation(self.model, self.data, q, v)
        pin.updateFramePlacement(self.model, self.data, self.tool_id)
        return pin.getFrameJacobianTimeVariation(self.model, self.data, self.tool_id, ref).copy()

    def _mass_matrix(self, q: np.ndarray) -> NDArray[np.float64]:
        M = pin.crba(self.model, self.data, q)  # a fresh array, its upper triangle filled
        lower = self._lower_indices
        M[lower] = M.T[lower]  # as np.triu(M) + np.triu(M, 1).T, bit for bit
        return M

    def operational_space(self, q: ArrayLike, v: ArrayLike) -> OperationalSpace:
        """M_x, C_x of Eq. (3) in the tool frame at (q [rad], v [rad/s])."""
        return self._operational_space(self.check_q(q), as_vector(v, "v", self.n))

    def _operational_space(self, q: np.ndarray, v: np.ndarray) -> OperationalSpace:
        J = self._jacobian(q, pin.LOCAL)
        Jdot = self._jacobian_derivative(q, v, pin.LOCAL)
        M = self._mass_matrix(q)
        C = pin.computeCoriolisMatrix(self.model, self.data, q, v).copy()
        Minv_JT = _linalg.solve(M, J.T)
        Mx = _linalg.inv(J @ Minv_JT)
        Mx = 0.5 * (Mx + Mx.T)
        Jbar = Minv_JT @ Mx
        mu = Jbar.T @ C - Mx @ Jdot
        return OperationalSpace(
            inertia=Mx,
            coriolis=mu @ Jbar,
            jacobian=J,
            jacobian_derivative=Jdot,
            dyn_inverse=Jbar,
            bias=mu @ v,
        )

    def forward_dynamics(
        self, q: ArrayLike, v: ArrayLike, tau: ArrayLike, f_tool: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Joint accelerations [rad/s^2] under torques tau [N m] and a tool wrench (ABA)."""
        q, v = self.check_q(q), as_vector(v, "v", self.n)
        tau = as_vector(tau, "tau", self.n)
        fext = self._external(q, f_tool)
        if fext is None:
            return pin.aba(self.model, self.data, q, v, tau).copy()
        return pin.aba(self.model, self.data, q, v, tau, fext).copy()

    def inverse_dynamics(
        self, q: ArrayLike, v: ArrayLike, a: ArrayLike, f_tool: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Joint torques [N m] for accelerations a under a tool wrench (RNEA)."""
        q, v, a = self.check_q(q), as_vector(v, "v", self.n), as_vector(a, "a", self.n)
        fext = self._external(q, f_tool)
        if fext is None:
            return pin.rnea(self.model, self.data, q, v, a).copy()
        return pin.rnea(self.model, self.data, q, v, a, fext).copy()

    def _external(self, q: np.ndarray, f_tool: ArrayLike | None) -> list[pin.Force] | None:
        """A tool wrench (world axes, about the tool origin) as Pinocchio's per-joint forces."""
        if f_tool is None:
            return None
        f = as_vector(f_tool, "f_tool", 6)
        pin.framesForwardKinematics(self.model, self.data, q)
        oMt = self.data.oMf[self.tool_id]
        joint = self.model.frames[self.tool_id].parentJoint
        # wrench about the world origin, then into the joint's local frame
        f_world = pin.Force(f[:3], f[3:] + np.cross(oMt.translation, f[:3]))
        fext = [pin.Force.Zero() for _ in range(self.model.njoints)]
        fext[joint] = self.data.oMi[joint].actInv(f_world)
        return fext

    def base_wrench(
        self, q: ArrayLike, v: ArrayLike, a: ArrayLike, f_tool: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Wrench the arm exerts ON its base, in the base (= world) frame, about its origin.

        Sign convention: by Newton-Euler on the arm, base_wrench = -dh/dt + f_tool, where h is
        the arm's total momentum about the base origin and f_tool the environment's wrench on
        the tool (moved to the base origin). Shape (6,): [force (N); torque (N m)].
        """
        q, v, a = self.check_q(q), as_vector(v, "v", self.n), as_vector(a, "a", self.n)
        fext = self._external(q, f_tool)
        if fext is None:
            pin.rnea(self.model, self.data, q, v, a)
        else:
            pin.rnea(self.model, self.data, q, v, a, fext)
        # data.f[j] of a root joint j: the wrench the base transmits to j's subtree, in joint j's
        # frame. RNEA updates liMi but not oMi, so move it to the base with liMi (the base is
        # the world frame); oMi may hold placements of an earlier q.
        total = pin.Force.Zero()
        for j in range(1, self.model.njoints):
            if self.model.parents[j] == 0:
                total += self.data.liMi[j].act(self.data.f[j])
        return -np.concatenate([total.linear, total.angular])

    # ---------------------------------------------------------------- inverse kinematics
    def ik(
        self,
        pose: pin.SE3,
        q0: ArrayLike,
        *,
        tol: float = 1e-10,
        max_iterations: int = 200,
        damping: float = 1e-6,
        null_target: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        """Damped least squares to a tool pose, starting from q0 [rad].

        Args:
            pose: the target tool placement in the world.
            q0: starting joint angles [rad], shape (n,).
            tol: convergence threshold on |log6(current^-1 target)| [m, rad].
            max_iterations: Newton steps before giving up.
            damping: Levenberg-Marquardt damping [-].
            null_target: joint angles the self-motion is drawn towards (default q0).

        Raises:
            UnreachablePoseError: not converged; holds the residual and the iterations.
        """
        if not isinstance(pose, pin.SE3):
            raise ConfigurationError(f"pose must be a pinocchio.SE3, got {type(pose).__name__}")
        q = self.check_q(q0, "q0").copy()
        anchor = q.copy() if null_target is None else self.check_q(null_target, "null_target")
        err = np.inf
        for _it in range(1, max_iterations + 1):
            pin.framesForwardKinematics(self.model, self.data, q)
            e = pin.log6(self.data.oMf[self.tool_id].actInv(pose)).vector
            err = float(np.linalg.norm(e))
            if err < tol:
                return q
            J = pin.computeFrameJacobian(self.model, self.data, q, self.tool_id, pin.LOCAL)
            J = pin.Jlog6(self.data.oMf[self.tool_id].actInv(pose)) @ J
            JJt = J @ J.T + damping * np.eye(6)
            dq = J.T @ np.linalg.solve(JJt, e)
            # keep the self-motion near the anchor so the solution is unique
            N = np.eye(self.n) - np.linalg.pinv(J) @ J
            dq += 0.1 * N @ (anchor - q)
            q = np.clip(q + dq, self.lower, self.upper)
        raise UnreachablePoseError(err, max_iterations)

    def pose_error(self, q: ArrayLike, target: pin.SE3) -> tuple[float, float]:
        """Position [m] and orientation [rad] distance of the tool at q from `target`."""
        pose = self.tool_pose(q)
        dR = pose.rotation.T @ target.rotation
        angle = float(np.linalg.norm(pin.log3(dR)))
        return float(np.linalg.norm(pose.translation - target.translation)), angle

    # ---------------------------------------------------------------- frames for stiffness
    def axis_frames(self, q: ArrayLike) -> list[pin.SE3]:
        """World placements of a frame carrying each joint's axis as its z-axis, n items.

        For a DH arm these are DH frames 0..n-1 (frame i-1 carries joint i). For any other arm,
        the joint frame rotated so that its z-axis is the joint axis.
        """
        q = self.check_q(q)
        pin.framesForwardKinematics(self.model, self.data, q)
        if self.dh is not None and self.dh.convention == "standard":
            names = ["base_link"] + [f"frame{i}" for i in range(1, self.n)]
            return [self.data.oMf[self.model.getFrameId(nm)].copy() for nm in names]
        out = []
        for j in range(1, self.model.njoints):
            axis = joint_axis(self.model.joints[j])
            out.append(self.data.oMi[j] * pin.SE3(rotation_z_to(axis), np.zeros(3)))
        return out

    def dh_frames(self, q: ArrayLike) -> list[pin.SE3] | None:
        """World placements of DH frames 0..n for a DH arm, else None."""
        if self.dh is None:
            return None
        q = self.check_q(q)
        pin.framesForwardKinematics(self.model, self.data, q)
        names = ["base_link"] + [f"frame{i}" for i in range(1, self.n + 1)]
        return [self.data.oMf[self.model.getFrameId(nm)].copy() for nm in names]

    def describe(self, q: ArrayLike | None = None) -> str:
        """A human-readable summary: joints, masses, tool pose at q [rad].

        The default q is Q_INI1 for the paper's arm, otherwise the middle of the joint limits.
        """
        if q is None:
            paper_arm = self.urdf_path is not None and self.urdf_path.resolve() == PAPER_URDF
            q = paper.Q_INI1 if paper_arm else 0.5 * (self.lower + self.upper)
        lines = [f"{self.model.name}: {self.n} joints, moving mass {self.total_mass:.3f} kg"]
        for j in range(1, self.model.njoints):
            m = self.model.inertias[j].mass
            lo, hi = np.rad2deg(
                [self.model.lowerPositionLimit[j - 1], self.model.upperPositionLimit[j - 1]]
            )
            lines.append(
                f"  {self.model.names[j]:<10} mass {m:7.3f} kg  limits [{lo:7.1f}, {hi:7.1f}] deg"
            )
        pose = self.tool_pose(q)
        rpy = np.rad2deg(pin.rpy.matrixToRpy(pose.rotation))
        lines.append(f"tool {self.tool_frame!r} at q = {np.round(np.rad2deg(q), 2)} deg:")
        lines.append(f"  position {np.round(pose.translation, 4)} m, RPY {np.round(rpy, 2)} deg")
        return "\n".join(lines)


def gravity_vector(gravity: bool | ArrayLike) -> NDArray[np.float64]:
    """A gravity setting as its vector [m/s^2], world axes, (3,): True is `STANDARD_GRAVITY`,
    False zero, a vector itself (checked finite).

    Raises:
        ConfigurationError: neither a bool nor three finite numbers.
    """
    if isinstance(gravity, bool | np.bool_):
        return np.array(STANDARD_GRAVITY if gravity else (0.0, 0.0, 0.0))
    return as_vector(gravity, "gravity [m/s^2]", 3).copy()


class _Captured:
    text = ""


@contextlib.contextmanager
def _captured_stderr() -> Iterator[_Captured]:
    """Capture what native code (urdfdom) writes to file descriptor 2 while the block runs.

    urdfdom prints its parse errors to the process's stderr from C++, past Python's sys.stderr;
    the text goes into the ModelError instead.
    """
    captured = _Captured()
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no usable fd 2 (an embedded interpreter): capture nothing
        yield captured
        return
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield captured
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            captured.text = sink.read().decode(errors="replace")


def perturbed_arm(arm: Arm, error: float = paper.MODEL_ERROR, seed: int = 0) -> Arm:
    """A copy of `arm` whose link masses and inertias are off by +-`error` (random signs).

    This is the controller's model (Section 5.2: "an error of 5% is added to the dynamics
    parameters"); kinematics are unchanged. The centre of mass is kept.
    """
    if not 0.0 <= error < 1.0:
        raise ConfigurationError(f"model error {error} must lie in [0, 1)")
    rng = np.random.default_rng(seed)
    model = copy.deepcopy(arm.model)
    signs = rng.choice([-1.0, 1.0], size=model.njoints - 1)
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        k = 1.0 + error * signs[j - 1]
        model.inertias[j] = pin.Inertia(inertia.mass * k, inertia.lever, inertia.inertia * k)
    gravity = arm.model.gravity.linear.copy()  # the arm's own, a custom vector too
    out = Arm(model, arm.tool_frame, dh=arm.dh, urdf_path=arm.urdf_path, gravity=gravity)
    out.visual_model, out.collision_model = arm.visual_model, arm.collision_model
    out._built_from(arm.locked_joints, arm.tool_offset, arm.base_frame)
    return out


def chain_of(arm: Arm) -> tuple | None:
    """`arm` packed for `_plant_kernels.chain_dynamics`, or None if it is not a serial chain of
    one-degree-of-freedom revolute joints (joint i on joint i - 1) carrying the tool on its
    last joint: the model's joint placements, axes, inertias, tool placement and gravity,
    read from Pinocchio (the section comment of `_plant_kernels.chain_dynamics` gives the layout).
    """
    model = arm.model
    n = model.njoints - 1
    if model.nq != n or model.nv != n:
        return None
    return _serial_chain(model, arm.tool_id, 1)


def floating_chain_of(model: pin.Model, tool_id: int) -> tuple | None:
    """A free-floating model (a free flyer as joint 1, the bus's body on it, then the arm)
    packed for `_plant_kernels.floating_period`: ((bus mass [kg], lever [m] (3,), inertia
    about its centre of mass [kg m^2] (3, 3), bus frame), the arm's chain as `chain_of`
    packs it, joint 2 on the bus), or None if the arm after the bus is not a serial chain of
    revolute joints carrying frame `tool_id` on its last joint (or more bodies follow), or
    the model has gravity (the kernel's free-floating dynamics has none)."""
    n = model.njoints - 2
    if n < 1 or model.joints[1].shortname() != "JointModelFreeFlyer":
        return None
    if np.any(model.gravity.linear != 0.0):
        return None
    if model.nq != 7 + n or model.nv != 6 + n or model.parents[1] != 0:
        return None
    chain = _serial_chain(model, tool_id, 2)
    if chain is None:
        return None
    bus = model.inertias[1]
    return (float(bus.mass), bus.lever.copy(), np.ascontiguousarray(bus.inertia)), chain


def _serial_chain(model: pin.Model, tool_id: int, first: int) -> tuple | None:
    """Joints first ... njoints - 1 of `model` packed as `chain_of`'s chain (joint `first`
    placed in joint first - 1's frame), or None if they are not a serial chain of revolute
    joints carrying frame `tool_id` on the last."""
    n = model.njoints - first
    if model.frames[tool_id].parentJoint != model.njoints - 1:
        return None
    data = model.createData()
    q0 = pin.neutral(model)
    Rp, pp, axis = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    mass, lever, inertia = np.empty(n), np.empty((n, 3)), np.empty((n, 3, 3))
    for i in range(first, first + n):
        joint = model.joints[i]
        if model.parents[i] != i - 1 or joint.nq != 1 or joint.nv != 1:
            return None
        jacobian = pin.computeJointJacobian(model, data, q0, i).reshape(6, -1)  # (6,) if nv = 1
        column = jacobian[:, joint.idx_v]  # in the joint's own frame
        if np.abs(column[:3]).max() > 1e-12 or abs(np.linalg.norm(column[3:]) - 1.0) > 1e-12:
            return None  # not a revolute joint about an axis through the joint's origin
        placement, body = model.jointPlacements[i], model.inertias[i]
        k = i - first
        Rp[k], pp[k], axis[k] = placement.rotation, placement.translation, column[3:]
        mass[k], lever[k], inertia[k] = body.mass, body.lever, body.inertia
    tool = model.frames[tool_id].placement
    return (Rp, pp, axis, mass, lever, inertia,
            (np.ascontiguousarray(tool.rotation), tool.translation.copy()),
            model.gravity.linear.copy())  # fmt: skip


def arm_identity(arm: Arm) -> dict[str, Any]:
    """What makes `arm` the same arm, JSON-ready.

    Keys: "name" (the model's), "urdf" (the URDF file's name), "urdf_sha256" (SHA-256 of
    the URDF file's bytes; None for an arm not loaded from a file, which then has
    "model_sha256", a digest of its joints' placements, limits and inertias),
    "tool_frame" (the URDF frame the tool was named from),
    "tool_offset" (the tool's placement in that frame as 12 numbers [m], rotation row-major
    then translation; None without an offset) and "locked_joints".

    Raises:
        ConfigurationError: `arm` is not an `Arm`.
    """
    if not isinstance(arm, Arm):
        raise ConfigurationError(f"arm = {arm!r}; expected a spacepeg Arm")
    offset = getattr(arm, "tool_offset", None)
    placement = None
    if offset is not None:  # rotation row-major, then translation
        placement = [*np.round(offset.rotation.ravel(), 15), *np.round(offset.translation, 15)]
    out: dict[str, Any] = {
        "name": str(arm.model.name),
        "urdf": None if arm.urdf_path is None else arm.urdf_path.name,
        "urdf_sha256": None,
        "tool_frame": getattr(arm, "base_frame", arm.tool_frame),
        "tool_offset": None if placement is None else [float(x) for x in placement],
        "locked_joints": list(getattr(arm, "locked_joints", ())),
    }
    if arm.urdf_path is not None and arm.urdf_path.is_file():
        out["urdf_sha256"] = _file_sha256(str(arm.urdf_path.resolve()))
    else:
        out["model_sha256"] = _model_sha256(arm)
    return out


@functools.lru_cache(maxsize=64)
def _file_sha256(path: str) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def _model_sha256(arm: Arm) -> str:
    """A digest of the model's joint placements, limits, inertias and tool placement."""
    m, h = arm.model, hashlib.sha256()
    for i in range(1, m.njoints):
        h.update(np.ascontiguousarray(m.jointPlacements[i].homogeneous).tobytes())
        inertia = m.inertias[i]
        h.update(np.array([inertia.mass, *inertia.lever, *inertia.inertia.ravel()]).tobytes())
    h.update(np.ascontiguousarray(m.lowerPositionLimit).tobytes())
    h.update(np.ascontiguousarray(m.upperPositionLimit).tobytes())
    h.update(np.ascontiguousarray(m.frames[arm.tool_id].placement.homogeneous).tobytes())
    return h.hexdigest()
