"""Equivalent-stiffness optimisation of Section 3.2: a particle swarm over posture and gains.

The problem is Eq. (20): maximise the task-direction flexibility ||R|| (Eq. 19, the radius of
the position-compliance ellipsoid of C_A along the tool z-axis) over the decision vector
Theta = [q; k] of Eq. (21) (Dim = 2n), keeping the tool where the task puts it.

The swarm is pyswarms' backend driven by our own loop:

* `pyswarms.backend.swarms.Swarm` holds positions, velocities and the personal and global bests;
  `pyswarms.backend.compute_pbest` and `pyswarms.backend.topology.Star().compute_gbest` update
  the bests. pyswarms minimises, so the swarm's cost is the negated objective.
* The velocity of Eq. (22) is computed here from the swarm's arrays with a local
  `numpy.random.Generator` seeded by `seed`: pyswarms' `compute_velocity` draws from numpy's
  global random state and would make a run depend on (and change) the caller's global state.
  For the same reason the swarm is built as a `Swarm` directly rather than with `create_swarm`,
  whose initial velocities are global-state U(0, 1) draws in every dimension (1 rad for a joint,
  but 1 N m/rad for a gain). Our initial velocities are zero.
* The posture part of each velocity is projected into the null space of the task Jacobian at
  that particle's posture, N(J) = I - J^+ J (Eq. 23), and x <- x + zeta v (Eq. 24).
* The projection keeps the task only to first order (the paper's own q_ini2 drifts 4.4 mm), so
  after each update every posture is clipped to the joint limits and returned to the task by
  batched Gauss-Newton steps with the particle's own Jacobian. A particle whose correction does
  not converge inside the limits keeps its previous posture and loses its posture velocity.
* The run stops when every velocity is below `velocity_tol` (the paper's "the speed of each
  particle is zero") or after `iterations`.

`optimize_stiffness` checks its inputs, then runs three parts: the objective (`_SwarmCost`, the
values of p particles at once), the swarm (`_run_swarm`: `_initial_swarm`, then one
`_move_particles` per iteration, with the progress bar) and the result (`_optimum`, the
`StiffnessOptimum`).

pyswarms configures the root logger and opens ``report.log`` in the working directory whenever
its `Reporter` is built (on import and for every topology). `_pyswarms` prevents that by pointing
pyswarms' ``LOG_CFG`` at an empty incremental logging configuration while it imports and builds.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from . import _validate
from ._io import atomic_savefig, new_figure
from ._validate import as_vector, count, no_other_keywords, nonnegative_scalar, take_fields
from .errors import ConfigurationError
from .model import Arm
from .stiffness import (
    FLEXIBILITY_READINGS,
    Compliance,
    StructuralStiffness,
    TubeSection,
    compliance,
    compliance_batch,
    compliance_ellipsoid,
    task_flexibility,
)

__all__ = [
    "GainSensitivity",
    "LateralStiffnessPenalty",
    "Objective",
    "PSOSettings",
    "StiffnessOptimum",
    "StiffnessProblem",
    "gain_sensitivity",
    "lateral_stiffness_penalty",
    "null_space_projector",
    "optimize_stiffness",
    "plot_convergence",
    "plot_posture",
    "self_motion_postures",
]

if TYPE_CHECKING:
    from matplotlib.figure import Figure

Objective = Callable[[Arm, np.ndarray, np.ndarray, Compliance], np.ndarray]
"""``objective(arm, Q (p, n) [rad], KC (p, n) [N m/rad], C) -> (p,)`` values to MAXIMISE, where
C is `compliance_batch(arm, Q, KC)` (fields (p, 6, 6), tool frame)."""

Task = Literal["pose", "position"]

_TASK_ROWS = {"pose": 6, "position": 3}
_RANK_RCOND = 1e-10
"""Singular values below this fraction of the largest count as zero (a planar arm's Jacobian)."""
_POSE_TOL = 1e-12
"""Gauss-Newton stops below this task residual: |log6| [m, rad] or position [m]."""
_POSE_ACCEPT = 1e-10
"""A corrected posture farther than this from the task [m, rad] is rejected."""


_LATER = {"omitted_at_default": True}
"""Metadata of a result field added after set-ups were hashed (`task.LATER`)."""


# ------------------------------------------------------------------------------- settings
@dataclass(frozen=True)
class PSOSettings:
    """The swarm's settings of `optimize_stiffness` (Eqs. 22-24).

    Attributes:
        n_particles: swarm size (>= 1). Particle 0 starts at (q0, kc0).
        iterations: maximum number of iterations (>= 1).
        inertia: omega of Eq. (22) [-], >= 0.
        c1: cognitive factor of Eq. (22) [-], >= 0.
        c2: social factor of Eq. (22) [-], >= 0.
        constraint_factor: zeta of Eq. (24) [-], > 0.
        posture_spread: the initial postures lie along the self-motion manifold within this
            arc length of q0 in joint space [rad], >= 0.
        velocity_tol: stop when every posture velocity [rad] and every gain velocity divided by
            (upper - lower) is below this [-], >= 0.

    Raises:
        ConfigurationError: a setting outside its range (the message names it).
    """

    n_particles: int = 50
    iterations: int = 100
    inertia: float = 0.8
    c1: float = 0.5
    c2: float = 0.5
    constraint_factor: float = 1.0
    posture_spread: float = 0.5
    velocity_tol: float = 1e-9

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "n_particles", count(self.n_particles, "n_particles", 1))
        set_(self, "iterations", count(self.iterations, "iterations", 1))
        for name in ("inertia", "c1", "c2", "posture_spread", "velocity_tol"):
            set_(self, name, nonnegative_scalar(getattr(self, name), name))
        zeta = nonnegative_scalar(self.constraint_factor, "constraint_factor", strict=True)
        set_(self, "constraint_factor", zeta)

    @classmethod
    def paper(cls) -> PSOSettings:
        """The settings of Section 5.2 (`paper.PSO`): 50 particles, 100 iterations,
        omega = 0.8, c1 = c2 = 0.5."""
        from . import paper

        return cls(**paper.PSO)


# ------------------------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class StiffnessOptimum:
    """The result of `optimize_stiffness`.

    Attributes:
        q: optimised joint angles [rad], shape (n,).
        kc: optimised joint controller gains K_C [N m/rad], shape (n,).
        value: the objective at (q, kc); for the default objective it equals `flexibility`.
        flexibility: task flexibility ||R|| of Eq. (19) at (q, kc) along `axis` [m/N].
        flexibility_initial: ||R|| at q0 with the gains `kc_initial` [m/N].
        q0: the starting joint angles [rad], shape (n,); the tool pose to keep is q0's.
        kc_initial: the reference gains [N m/rad], shape (n,): the `kc0` argument, by default
            the upper gain bound on every joint (5000 N m/rad = `paper.KC_INITIAL` with the
            paper's bounds).
        history: the swarm's best objective value after each iteration, (iterations_run,).
        flexibility_history: ||R|| [m/N] of that best particle, (iterations_run,).
        pose_error: (position [m], orientation [rad]) distance of the tool at q from its pose
            at q0. With ``task="position"`` the orientation is free and its error is reported
            but not bounded.
        n_evaluations: objective evaluations (particles x (iterations_run + 1)).
        iterations_run: swarm iterations performed, at most `iterations`.
        converged: True if the run stopped because every velocity vanished (below
            `velocity_tol`), False if it reached the iteration limit.
        n_rejected: posture updates rejected because the pose correction failed.
        axis: the task direction in the tool frame, unit, shape (3,).
        task: "pose" (6-D task: position and orientation kept) or "position" (3-D).
        reading: the index's reading, "radius" (Eq. 19 literally) or "axial" (e_z^T C_ff e_z),
            of `stiffness.task_flexibility`; it defines `flexibility` and the optimised index.
        arm: the identity of the arm it was found on (`arms.arm_identity`); None: an optimum
            written before optima recorded their arm (taken for the paper's arm's). A set-up
            of another arm refuses it.
        posture_gain: what the posture contributed [-]: the objective at (q, kc) over its
            value at (q0, kc), the same gains at the start posture (1 when the self-motion
            found nothing better; None in optima written before).
        note: one line on what was optimised: the posture's self-motion and the gains, or, on
            an arm without self-motion (n <= 6 for the 6-D task), the gains alone.
    """

    q: np.ndarray
    kc: np.ndarray
    value: float
    flexibility: float
    flexibility_initial: float
    q0: np.ndarray
    kc_initial: np.ndarray
    history: np.ndarray
    flexibility_history: np.ndarray
    pose_error: tuple[float, float]
    n_evaluations: int
    iterations_run: int
    converged: bool
    n_rejected: int
    axis: np.ndarray
    task: str
    reading: str = "radius"
    # added later: left out of a set-up's identity at their defaults
    arm: dict | None = field(default=None, metadata=_LATER)
    posture_gain: float | None = field(default=None, metadata=_LATER)
    note: str = field(default="", metadata=_LATER)

    @property
    def ratio(self) -> float:
        """flexibility / flexibility_initial [-]."""
        return self.flexibility / self.flexibility_initial

    def __eq__(self, other: object) -> bool:
        """Field by field: arrays by value (NaN equal to NaN, as `save` and `load` keep it),
        so that ``StiffnessOptimum.load(path) == opt`` after ``opt.save(path)``."""
        if type(other) is not type(self):
            return NotImplemented
        for f in fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            if isinstance(a, np.ndarray | tuple) or isinstance(b, np.ndarray | tuple):
                a, b = np.asarray(a), np.asarray(b)
                if a.shape != b.shape or not np.array_equal(a, b, equal_nan=a.dtype.kind == "f"):
                    return False
            elif a != b:
                return False
        return True

    __hash__ = None  # type: ignore[assignment]  # holds arrays: equal by value, not hashable

    def save(self, path: str | Path) -> Path:
        """Write every field to `path` as JSON (arrays as lists, SI units), atomically.

        The file holds one object whose keys are the field names; `StiffnessOptimum.load`
        reads it back to equal values. Returns the path written.
        """
        from ._io import atomic_write_json, check_output_file, strict_json

        path = check_output_file(path)
        doc = {}
        for f in fields(self):
            v = getattr(self, f.name)
            doc[f.name] = np.asarray(v).tolist() if isinstance(v, np.ndarray | tuple) else v
        doc = {"format": "spacepeg.StiffnessOptimum", "version": 1, **doc}
        return atomic_write_json(path, strict_json(doc))

    @classmethod
    def load(cls, path: str | Path) -> StiffnessOptimum:
        """Read a `StiffnessOptimum` written by `save`.

        Raises:
            ConfigurationError: `path` is missing, not JSON, or lacks a field.
        """
        import json

        path = Path(path)
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
            if doc.get("format") != "spacepeg.StiffnessOptimum":
                raise ValueError("no 'format': 'spacepeg.StiffnessOptimum' entry")
            values = {}
            for f in fields(cls):
                if f.name not in doc and f.metadata.get("omitted_at_default"):
                    continue  # written before the field existed: its default
                v = doc[f.name]
                if f.name == "pose_error":
                    v = (float(v[0]), float(v[1]))
                elif isinstance(v, list) and f.name != "arm":
                    v = np.asarray([np.nan if x is None else x for x in v], dtype=float)
                values[f.name] = v
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            raise ConfigurationError(
                f"cannot load a stiffness optimum from {path}: {exc}; expected a file "
                "written by StiffnessOptimum.save"
            ) from None
        return cls(**values)


@dataclass(frozen=True)
class GainSensitivity:
    """Sensitivity of the task flexibility to each joint gain, by central differences.

    Attributes:
        derivative: d||R|| / dk_i [(m/N) / (N m/rad)], shape (n,).
        elasticity: (k_i / ||R||) d||R|| / dk_i [-], shape (n,): the relative change of the
            index per relative change of the gain.
    """

    derivative: np.ndarray
    elasticity: np.ndarray


# ------------------------------------------------------------------------------- objectives
@dataclass(frozen=True)
class LateralStiffnessPenalty:
    """Task flexibility minus a penalty on lateral flexibility above a bound (an `Objective`).

    f = ||R_axis|| - weight * sum_{l in lateral} max(0, ||R_l|| - max_lateral), with ||R_l|| the
    ellipsoid radius (Eq. 19) along each lateral tool axis. Maximising f makes the arm soft
    along the insertion axis but keeps it stiff enough sideways for an accurate hole search:
    a lateral radius up to `max_lateral` is free, beyond it each m/N costs `weight` m/N of the
    task index.

    Attributes:
        max_lateral: the lateral flexibility allowed without penalty [m/N].
        weight: penalty slope [-].
        axis: the task direction in the tool frame, shape (3,).
        lateral: the lateral directions in the tool frame, shape (k, 3) (default tool x, y).
    """

    max_lateral: float
    weight: float = 10.0
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    lateral: tuple[tuple[float, float, float], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))

    def __post_init__(self) -> None:
        for key in ("max_lateral", "weight"):
            value = float(getattr(self, key))
            if not np.isfinite(value) or value < 0 or (key == "max_lateral" and value == 0):
                raise ConfigurationError(
                    f"LateralStiffnessPenalty {key} = {value}; expected a finite number "
                    + ("> 0 [m/N]" if key == "max_lateral" else ">= 0")
                )
            object.__setattr__(self, key, value)

    def __call__(
        self, arm: Arm, Q: np.ndarray, KC: np.ndarray, C: Compliance
    ) -> NDArray[np.float64]:
        """The penalised index of each of the p postures, shape (p,) [m/N]."""
        value = np.asarray(task_flexibility(C.total, self.axis), dtype=float)
        for direction in self.lateral:
            excess = np.asarray(task_flexibility(C.total, direction)) - self.max_lateral
            value = value - self.weight * np.maximum(excess, 0.0)
        return value


def lateral_stiffness_penalty(
    max_lateral: float, *, weight: float = 10.0, axis: ArrayLike = (0.0, 0.0, 1.0)
) -> LateralStiffnessPenalty:
    """An optional secondary criterion for `optimize_stiffness`: keep lateral stiffness.

    Args:
        max_lateral: lateral (tool x and y) flexibility allowed without penalty [m/N], e.g.
            the value at the initial posture and gains.
        weight: penalty per m/N of lateral flexibility above the bound [-].
        axis: the task direction in the tool frame (default z).
    """
    return LateralStiffnessPenalty(max_lateral, weight, tuple(as_vector(axis, "axis", 3)))


# ------------------------------------------------------------------------------- kinematics
def _task_residuals(
    arm: Arm, Q: np.ndarray, pose0: pin.SE3, task: str
) -> tuple[np.ndarray, np.ndarray]:
    """Task residual e (p, m) and its Jacobian de/dq (p, m, n) at each posture of Q (p, n).

    "pose": e = log6(T(q)^-1 T0) and J = Jlog6 Ad(T0^-1 T) J_local, so dq = J^+ e is Newton's
    step; "position": e = p0 - p(q) in world axes, J = R J_local[:3].
    """
    model, data, fid = arm.model, arm.data, arm.tool_id
    p, n = Q.shape
    m = _TASK_ROWS[task]
    E, J = np.empty((p, m)), np.empty((p, m, n))
    for i, q in enumerate(Q):
        # computeJointJacobians stores oMi at q (computeFrameJacobian leaves oMi, oMf as they
        # were, so the tool placement would be stale)
        pin.computeJointJacobians(model, data, q)
        T = pin.updateFramePlacement(model, data, fid)
        J_local = pin.getFrameJacobian(model, data, fid, pin.LOCAL)
        if task == "pose":
            M = T.actInv(pose0)
            E[i] = pin.log6(M).vector
            J[i] = pin.Jlog6(M) @ M.inverse().toActionMatrix() @ J_local
        else:
            E[i] = pose0.translation - T.translation
            J[i] = T.rotation @ J_local[:3]
    return E, J


def _projector(J: np.ndarray) -> NDArray[np.float64]:
    """N(J) = I - J^+ J of Eq. (23) for a stack J (p, m, n), rank-revealing."""
    n = J.shape[-1]
    return np.eye(n) - np.linalg.pinv(J, rcond=_RANK_RCOND) @ J


def null_space_projector(arm: Arm, Q: ArrayLike, *, task: Task = "pose") -> NDArray[np.float64]:
    """Null-space projector N(J) = I - J^+ J of Eq. (23) at each posture, shape (p, n, n).

    Args:
        arm: the arm.
        Q: joint angles [rad], shape (n,) or (p, n).
        task: "pose" (J: the 6 x n tool Jacobian) or "position" (its 3 linear rows).

    Returns:
        The orthogonal projectors, shape (p, n, n), or (n, n) for a single posture.
    """
    task = _check_task(task)
    Q = _validate.as_float_array(Q, "Q")
    single = Q.ndim == 1
    Q2 = np.atleast_2d(Q)
    if Q2.ndim != 2 or Q2.shape[1] != arm.n or not np.all(np.isfinite(Q2)):
        raise ConfigurationError(
            f"Q has shape {Q.shape}; expected finite ({arm.n},) or (p, {arm.n})"
        )
    _, J = _task_residuals(arm, Q2, arm.tool_pose(Q2[0]), task)
    N = _projector(J)
    return N[0] if single else N


def _restore_task(
    arm: Arm,
    Q: np.ndarray,
    pose0: pin.SE3,
    task: str,
    lower: np.ndarray,
    upper: np.ndarray,
    max_steps: int = 30,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Batched Gauss-Newton back to the task, clipping to the joint limits after each step.

    Returns:
        The corrected postures (p, n), the task Jacobians there (p, m, n) and the final
        residual norms (p,).
    """
    Q = Q.copy()
    E, J = _task_residuals(arm, Q, pose0, task)
    res = np.linalg.norm(E, axis=1)
    for _ in range(max_steps):
        act = np.flatnonzero(res > _POSE_TOL)
        if act.size == 0:
            break
        dq = (np.linalg.pinv(J[act], rcond=_RANK_RCOND) @ E[act, :, None])[..., 0]
        Q[act] = np.clip(Q[act] + dq, lower, upper)
        E[act], J[act] = _task_residuals(arm, Q[act], pose0, task)
        res[act] = np.linalg.norm(E[act], axis=1)
    return Q, J, res


def _self_motion_samples(
    arm: Arm,
    q0: np.ndarray,
    pose0: pin.SE3,
    task: str,
    spread: float,
    count: int,
    rng: np.random.Generator,
    substeps: int = 8,
) -> NDArray[np.float64]:
    """`count` postures on q0's self-motion manifold, each an arc of U(-spread, spread) [rad].

    Each walk follows a random direction projected into the null space, re-projected and
    returned to the task at each of `substeps` steps; a walk that leaves the task or the limits
    stops where it last was feasible.
    """
    lower, upper = arm.lower, arm.upper
    Q = np.tile(q0, (count, 1))
    direction = rng.standard_normal((count, arm.n))
    length = rng.uniform(-spread, spread, count) / substeps
    _, J = _task_residuals(arm, Q, pose0, task)
    for _ in range(substeps):
        d = np.einsum("pij,pj->pi", _projector(J), direction)
        norm = np.linalg.norm(d, axis=1, keepdims=True)
        d = np.divide(d, norm, out=np.zeros_like(d), where=norm > 1e-12)
        direction = d  # the next step continues along this tangent
        trial, J_trial, res = _restore_task(
            arm, np.clip(Q + length[:, None] * d, lower, upper), pose0, task, lower, upper
        )
        ok = res <= _POSE_ACCEPT
        Q[ok], J[ok] = trial[ok], J_trial[ok]
    return Q


def self_motion_postures(
    arm: Arm,
    q0: ArrayLike,
    count: int,
    *,
    spread: float = 0.5,
    seed: int = 0,
    task: Task = "pose",
) -> NDArray[np.float64]:
    """`count` seeded postures on q0's self-motion manifold (the optimiser's initial swarm).

    Each is a walk of arc length U(-spread, spread) [rad] along a random null-space direction
    that keeps the tool pose at q0 (the position only with ``task="position"``).

    Returns:
        Joint angles [rad], shape (count, n).
    """
    q0 = arm.check_q(q0, "q0", limits=True)
    count = _validate.count(count, "count", 1)
    spread = nonnegative_scalar(spread, "spread")
    task = _check_task(task)
    rng = np.random.default_rng([int(seed), 17])
    return _self_motion_samples(arm, q0, arm.tool_pose(q0), task, spread, count, rng)


# ------------------------------------------------------------------------------- pyswarms
@contextlib.contextmanager
def _quiet_pyswarms_logging() -> Iterator[None]:
    """Keep pyswarms' `Reporter` from reconfiguring logging and writing ./report.log.

    The Reporter loads the logging configuration named by $LOG_CFG, else a default that adds a
    stderr handler to the root logger and opens report.log in the working directory. An
    incremental configuration with no entries changes nothing. A LOG_CFG the user set is kept.
    """
    if os.environ.get("LOG_CFG"):
        yield
        return
    with tempfile.TemporaryDirectory() as folder:
        cfg = Path(folder) / "logging.yaml"
        cfg.write_text("version: 1\nincremental: true\n")
        os.environ["LOG_CFG"] = str(cfg)
        try:
            yield
        finally:
            os.environ.pop("LOG_CFG", None)


def _pyswarms() -> tuple[Any, Any, Any]:
    """(Swarm, compute_pbest, a new Star topology), imported and built without side effects."""
    with _quiet_pyswarms_logging():
        from pyswarms.backend import compute_pbest
        from pyswarms.backend.swarms import Swarm
        from pyswarms.backend.topology import Star

        return Swarm, compute_pbest, Star()


# ------------------------------------------------------------------------------- checks
def _check_task(task: object) -> Task:
    if task not in _TASK_ROWS:
        raise ConfigurationError(f"task = {task!r} is unknown; expected one of {list(_TASK_ROWS)}")
    return task  # type: ignore[return-value]  # one of _TASK_ROWS' keys


def _gain_bounds(kc_bounds: ArrayLike) -> tuple[float, float]:
    try:
        lo, hi = (float(b) for b in kc_bounds)  # type: ignore[union-attr, arg-type]
    except (TypeError, ValueError):
        raise ConfigurationError(
            f"kc_bounds = {kc_bounds!r}; expected two numbers (lower, upper) [N m/rad]"
        ) from None
    if not (np.isfinite(lo) and np.isfinite(hi)) or lo <= 0 or lo > hi:
        raise ConfigurationError(
            f"kc_bounds = ({lo}, {hi}) N m/rad; expected finite 0 < lower <= upper"
        )
    return lo, hi


# ------------------------------------------------------------------------------- optimiser
@dataclass(frozen=True, eq=False)
class StiffnessProblem:
    """What `optimize_stiffness` maximises, and within which bounds (Eqs. 20-24), apart from
    the arm, its start posture and the compliance model. The defaults are the paper's
    experiment 2. `optimize_stiffness` takes it as ``problem=`` and each field as a keyword
    shorthand (``reading="axial"`` is ``problem=StiffnessProblem(reading="axial")``); it
    checks the values.

    Attributes:
        kc_bounds: (lower, upper) gain bounds [N m/rad], 0 < lower <= upper (`paper.KC_BOUNDS`).
        kc0: the reference gains [N m/rad], scalar or (n,); None: the upper bound on every
            joint (the paper's K_C = 5000 E_7). They give `flexibility_initial`; particle 0
            starts with them clipped to the bounds.
        task: "pose" keeps the tool's position and orientation (6-D task, the paper's), or
            "position" keeps its position only (3-D task, larger null space).
        objective: None for the paper's index (||R|| of C_A along `axis`), or a callable
            `Objective` returning (p,) values to maximise, e.g. `lateral_stiffness_penalty`.
        axis: the task direction in the tool frame for ||R|| (default the tool z-axis).
        reading: the reading of the index, "radius" (||R|| of Eq. 19 literally, the default)
            or "axial" (e_z^T C_ff e_z, the paper's gloss); see `stiffness.task_flexibility`.
    """

    kc_bounds: tuple[float, float] = (1000.0, 5000.0)
    kc0: ArrayLike | None = None
    task: Task = "pose"
    objective: Objective | None = None
    axis: ArrayLike = (0.0, 0.0, 1.0)
    reading: str = "radius"


_STRUCTURE_KEYWORDS = ("torsional", "bending", "links")


def _structure(structure: StructuralStiffness | None, shorthands: dict[str, Any]) -> Any:
    """`StructuralStiffness.resolve` of `structure` and the shorthands ``torsional``,
    ``bending`` and ``links`` (removed from `shorthands`)."""
    given = {k: shorthands.pop(k) for k in _STRUCTURE_KEYWORDS if k in shorthands}
    return StructuralStiffness.resolve(structure, **given)


def optimize_stiffness(
    arm: Arm,
    q0: ArrayLike,
    problem: StiffnessProblem | None = None,
    *,
    pso: PSOSettings | None = None,
    seed: int = 0,
    progress: bool = True,
    structure: StructuralStiffness | None = None,
    **shorthands: Any,
) -> StiffnessOptimum:
    """Maximise the task flexibility over posture and gains with a null-space PSO, Eqs. (20-24).

    The defaults are the paper's experiment 2 (`PSOSettings.paper`, `StiffnessProblem()`:
    gain bounds `paper.KC_BOUNDS`).

    Args:
        arm: the arm; its tool frame defines the task.
        q0: starting joint angles [rad], shape (n,), inside the joint limits; the tool pose at
            q0 is kept (to ~1e-12 m, rad) by every particle.
        problem: the gain bounds and reference gains, the task kept, the index and its
            reading (`StiffnessProblem`; None: its defaults, the paper's).
        pso: the swarm's settings; None for `PSOSettings()` (the paper's, Section 5.2).
        seed: seeds the run's own random generator (initial swarm and Eq. 22's lambda, eta).
        progress: show a tqdm progress bar.
        structure: the compliance model (`stiffness.StructuralStiffness`; None: the default).
        **shorthands: fields of `StiffnessProblem` (kc_bounds, kc0, task, objective, axis,
            reading), replacing those of `problem`; and torsional, bending, links: the
            compliance model (see `stiffness.compliance`) in place of `structure`.

    Returns:
        The best particle found, as a `StiffnessOptimum`.

    Raises:
        ConfigurationError: a bad input (its message names the value), or q0 outside the limits.
    """
    if problem is not None and not isinstance(problem, StiffnessProblem):
        raise ConfigurationError(f"problem = {problem!r}; expected a StiffnessProblem or None")
    structure = _structure(structure, shorthands)
    p = take_fields(StiffnessProblem() if problem is None else problem, shorthands)
    no_other_keywords("optimize_stiffness", shorthands, StiffnessProblem, StructuralStiffness)
    task, reading, objective, kc0 = p.task, p.reading, p.objective, p.kc0
    n = arm.n
    q0 = arm.check_q(q0, "q0", limits=True)
    gains = _gain_bounds(p.kc_bounds)
    if pso is None:
        pso = PSOSettings()
    elif not isinstance(pso, PSOSettings):
        raise ConfigurationError(f"pso = {pso!r}; expected a PSOSettings or None")
    task = _check_task(task)
    if reading not in FLEXIBILITY_READINGS:
        raise ConfigurationError(
            f"reading = {reading!r} is unknown; expected one of {', '.join(FLEXIBILITY_READINGS)}"
        )
    unit = _unit_axis(p.axis)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise ConfigurationError(f"seed = {seed!r}; expected an integer")
    if objective is not None and not callable(objective):
        raise ConfigurationError(f"objective = {objective!r}; expected None or a callable")
    kc0 = _reference_gains(kc0, n, gains[1])
    cost = _SwarmCost(arm, unit, reading, objective, structure)
    pose0 = arm.tool_pose(q0)
    rng = np.random.default_rng(int(seed))
    run = _run_swarm(arm, q0, kc0, pose0, cost, pso, task, gains, rng, progress)
    return _optimum(arm, q0, kc0, pose0, cost, run, task)


def _unit_axis(axis: ArrayLike) -> NDArray[np.float64]:
    """The task direction `axis` (tool frame) as a unit vector, shape (3,).

    Raises:
        ConfigurationError: not three numbers, or zero.
    """
    direction = as_vector(axis, "axis", 3)
    if np.linalg.norm(direction) == 0:
        raise ConfigurationError(
            f"axis = {direction} is zero; expected a direction in the tool frame"
        )
    return direction / np.linalg.norm(direction)


def _reference_gains(kc0: ArrayLike | None, n: int, upper: float) -> NDArray[np.float64]:
    """The reference gains K_C [N m/rad], shape (n,): `kc0` broadcast, or `upper` on every joint.

    Raises:
        ConfigurationError: a gain that is not a finite number > 0.
    """
    if kc0 is None:
        return np.full(n, upper)
    gains = np.broadcast_to(_validate.as_float_array(kc0, "kc0"), (n,)).copy()
    if not np.all(np.isfinite(gains)) or np.any(gains <= 0):
        raise ConfigurationError(f"kc0 = {gains} N m/rad; expected finite gains > 0")
    return gains


# ------------------------------------------------------------------------------- the objective
@dataclass(frozen=True, eq=False)
class _SwarmCost:
    """The swarm's objective: the values to maximise at p particles, and their ||R||.

    The paper's objective (Eq. 20) is the task flexibility ||R|| of C_A (Eq. 19) along `axis`,
    in the reading `reading` (`stiffness.task_flexibility`); a custom `objective` replaces the
    values, and ||R|| is still what `StiffnessOptimum.flexibility` reports. pyswarms
    minimises: the swarm's cost is the negated values.

    Attributes:
        arm: the arm.
        axis: the task direction in the tool frame, unit, shape (3,).
        reading: "radius" or "axial" (`stiffness.FLEXIBILITY_READINGS`).
        objective: None for ||R||, or an `Objective` returning (p,) values to maximise.
        structure: the joints' and links' stiffness of the compliance model.
    """

    arm: Arm
    axis: np.ndarray
    reading: str
    objective: Objective | None
    structure: StructuralStiffness

    def __call__(self, Q: np.ndarray, KC: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(values to maximise (p,), ||R|| (p,) [m/N]) at postures Q (p, n) [rad] with gains
        KC (p, n) [N m/rad].

        Raises:
            ConfigurationError: `objective` returned another shape than (p,), or NaN.
        """
        C = compliance_batch(self.arm, Q, KC, structure=self.structure)
        flex = np.atleast_1d(task_flexibility(C.total, self.axis, reading=self.reading))
        if self.objective is None:
            return flex, flex
        values = np.asarray(self.objective(self.arm, Q, KC, C), dtype=float)
        if values.shape != (Q.shape[0],) or np.any(np.isnan(values)):
            raise ConfigurationError(
                f"objective returned shape {values.shape} (NaN: {bool(np.any(np.isnan(values)))});"
                f" expected ({Q.shape[0]},) values without NaN"
            )
        return values, flex

    def flexibility(self, q: np.ndarray, kc: np.ndarray) -> float:
        """||R|| [m/N] at one posture q [rad], (n,), with gains kc [N m/rad], (n,)."""
        C = compliance(self.arm, q, kc, structure=self.structure)
        return float(task_flexibility(C.total, self.axis, reading=self.reading))


# ------------------------------------------------------------------------------- the swarm
@dataclass(frozen=True)
class _SwarmRun:
    """What a swarm run found: its best particle and its record.

    Attributes:
        q: the best particle's joint angles [rad], shape (n,).
        kc: its gains [N m/rad], shape (n,).
        value: its objective value (the negated swarm cost).
        flexibility: its task flexibility ||R|| [m/N].
        history: the swarm's best value after each iteration.
        flexibility_history: ||R|| [m/N] of that best particle after each iteration.
        converged: the run stopped because every velocity fell below `velocity_tol`.
        rejected: posture updates rejected because the pose correction failed.
        evaluations: objective evaluations, particles x (iterations run + 1).
    """

    q: np.ndarray
    kc: np.ndarray
    value: float
    flexibility: float
    history: list[float]
    flexibility_history: list[float]
    converged: bool
    rejected: int
    evaluations: int


def _initial_swarm(
    arm: Arm,
    q0: np.ndarray,
    kc0: np.ndarray,
    pose0: pin.SE3,
    task: Task,
    pso: PSOSettings,
    gains: tuple[float, float],
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """The initial postures Q [rad] and gains K [N m/rad], (p, n) each.

    Particle 0 sits at (q0, kc0 clipped to the gain bounds); the others on q0's self-motion
    manifold within `pso.posture_spread` (`_self_motion_samples`), with gains U(lower, upper).
    """
    lo, hi = gains
    p = pso.n_particles
    Q = _self_motion_samples(arm, q0, pose0, task, pso.posture_spread, p, rng)
    Q[0] = q0
    K = rng.uniform(lo, hi, (p, arm.n))
    K[0] = np.clip(kc0, lo, hi)
    return Q, K


def _move_particles(
    arm: Arm,
    swarm: Any,
    J: np.ndarray,
    pose0: pin.SE3,
    task: Task,
    pso: PSOSettings,
    gains: tuple[float, float],
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """One move of every particle, Eqs. (22)-(24), back onto the task and inside the bounds.

    Args:
        swarm: the pyswarms `Swarm` (positions, velocities, personal and global bests).
        J: the task Jacobians at the particles' postures, (p, m, n).
        gains: the (lower, upper) gain bounds [N m/rad].

    Returns:
        (postures Q (p, n) [rad], gains K (p, n) [N m/rad], their task Jacobians (p, m, n),
        velocities (p, 2n), the number of posture updates rejected). A rejected particle keeps
        its posture and loses its posture velocity.
    """
    n, p = arm.n, pso.n_particles
    lower, upper = arm.lower, arm.upper
    x = swarm.position
    # Eq. (22), with the run's own generator
    lam, eta = rng.random((2, p, 2 * n))
    v = (
        pso.inertia * swarm.velocity
        + pso.c1 * lam * (swarm.pbest_pos - x)
        + pso.c2 * eta * (swarm.best_pos - x)
    )
    # Eq. (23): the posture velocity into the null space at each particle's posture
    v[:, :n] = np.einsum("pij,pj->pi", _projector(J), v[:, :n])
    # Eq. (24), then back onto the task and inside the bounds
    x_new = x + pso.constraint_factor * v
    Q, J_new, res = _restore_task(
        arm, np.clip(x_new[:, :n], lower, upper), pose0, task, lower, upper
    )
    bad = res > _POSE_ACCEPT
    if bad.any():
        Q[bad], J_new[bad], v[bad, :n] = x[bad, :n], J[bad], 0.0
    K = np.clip(x_new[:, n:], gains[0], gains[1])
    return Q, K, J_new, v, int(bad.sum())


def _run_swarm(
    arm: Arm,
    q0: np.ndarray,
    kc0: np.ndarray,
    pose0: pin.SE3,
    cost: _SwarmCost,
    pso: PSOSettings,
    task: Task,
    gains: tuple[float, float],
    rng: np.random.Generator,
    progress: bool,
) -> _SwarmRun:
    """The null-space particle swarm of Eqs. (22)-(24) on pyswarms' backend (module notes).

    Runs `pso.iterations` moves (`_move_particles`) from `_initial_swarm`, or fewer once every
    posture velocity [rad] and every gain velocity over the gain range is below
    `pso.velocity_tol`, with a tqdm progress bar if `progress`.
    """
    from tqdm import tqdm

    n, p = arm.n, pso.n_particles
    lo, hi = gains
    scale = np.concatenate([np.ones(n), np.full(n, hi - lo if hi > lo else hi)])
    Q, K = _initial_swarm(arm, q0, kc0, pose0, task, pso, gains, rng)
    _, J = _task_residuals(arm, Q, pose0, task)

    Swarm, compute_pbest, topology = _pyswarms()
    swarm = Swarm(
        position=np.hstack([Q, K]),
        velocity=np.zeros((p, 2 * n)),
        options={"w": pso.inertia, "c1": pso.c1, "c2": pso.c2},
    )
    values, flex = cost(Q, K)
    swarm.current_cost = -values
    swarm.pbest_cost = np.full(p, np.inf)
    swarm.pbest_pos, swarm.pbest_cost = compute_pbest(swarm)
    swarm.best_pos, swarm.best_cost = topology.compute_gbest(swarm)
    pbest_flex = flex.copy()

    history: list[float] = []
    flex_history: list[float] = []
    converged, rejected = False, 0
    with tqdm(total=pso.iterations, desc="stiffness PSO", disable=not progress) as bar:
        for _ in range(pso.iterations):
            Q, K, J, v, bad = _move_particles(arm, swarm, J, pose0, task, pso, gains, rng)
            rejected += bad
            swarm.position = np.hstack([Q, K])
            swarm.velocity = v

            values, flex = cost(Q, K)
            swarm.current_cost = -values
            improved = swarm.current_cost < swarm.pbest_cost
            swarm.pbest_pos, swarm.pbest_cost = compute_pbest(swarm)
            pbest_flex = np.where(improved, flex, pbest_flex)
            swarm.best_pos, swarm.best_cost = topology.compute_gbest(swarm)
            best = int(np.argmin(swarm.pbest_cost))
            history.append(-float(swarm.best_cost))
            flex_history.append(float(pbest_flex[best]))
            bar.set_postfix(best=f"{history[-1]:.4e}", refresh=False)
            bar.update()
            if np.max(np.abs(v) / scale) < pso.velocity_tol:
                converged = True
                break
        # tqdm draws at most every 0.1 s: the last iterations are drawn here, and a converged
        # swarm's bar ends full at the iterations it ran
        bar.total = len(history)
        bar.refresh()

    best = int(np.argmin(swarm.pbest_cost))
    return _SwarmRun(
        q=swarm.pbest_pos[best, :n].copy(),
        kc=swarm.pbest_pos[best, n:].copy(),
        value=-float(swarm.pbest_cost[best]),
        flexibility=float(pbest_flex[best]),
        history=history,
        flexibility_history=flex_history,
        converged=converged,
        rejected=rejected,
        evaluations=p * (len(history) + 1),
    )


# ------------------------------------------------------------------------------- the result
def _optimum(
    arm: Arm,
    q0: np.ndarray,
    kc0: np.ndarray,
    pose0: pin.SE3,
    cost: _SwarmCost,
    run: _SwarmRun,
    task: Task,
) -> StiffnessOptimum:
    """The `StiffnessOptimum` of a swarm run from (q0, kc0), q0's tool pose `pose0` kept."""
    from .model import arm_identity

    at_start, _ = cost(q0[None, :], run.kc[None, :])
    posture_gain = float(run.value / at_start[0]) if at_start[0] != 0 else float("nan")
    freedom = arm.n - _TASK_ROWS[task]
    if freedom <= 0:
        note = (f"{arm.n} joints for a {_TASK_ROWS[task]}-D task: no self-motion, the gains"
                " alone are optimised")  # fmt: skip
    else:
        moved = float(np.max(np.abs(run.q - q0)))
        note = (f"posture along its {freedom}-D self-motion and gains optimised: the posture moved"
                f" {moved:.3g} rad and contributes x{posture_gain:.6g} to the index")  # fmt: skip
    return StiffnessOptimum(
        q=run.q,
        kc=run.kc,
        value=run.value,
        flexibility=run.flexibility,
        flexibility_initial=cost.flexibility(q0, kc0),
        q0=q0.copy(),
        kc_initial=kc0,
        history=np.array(run.history),
        flexibility_history=np.array(run.flexibility_history),
        pose_error=arm.pose_error(run.q, pose0),
        n_evaluations=run.evaluations,
        iterations_run=len(run.history),
        converged=run.converged,
        n_rejected=run.rejected,
        axis=cost.axis,
        task=task,
        reading=cost.reading,
        arm=arm_identity(arm),
        posture_gain=posture_gain,
        note=note,
    )


# ------------------------------------------------------------------------------- analysis
def gain_sensitivity(
    arm: Arm,
    q: ArrayLike,
    kc: ArrayLike,
    *,
    axis: ArrayLike = (0.0, 0.0, 1.0),
    rel_step: float = 1e-4,
    torsional: ArrayLike | None = None,
    bending: ArrayLike | None = None,
    links: Mapping[int, TubeSection] | None = None,
    structure: StructuralStiffness | None = None,
) -> GainSensitivity:
    """Per-joint sensitivity of ||R|| (Eq. 19) to each gain at (q, kc), central differences.

    Args:
        arm: the arm. q: joint angles [rad], (n,). kc: gains [N m/rad], (n,).
        axis: the task direction in the tool frame.
        rel_step: the step of gain i is rel_step * kc_i [-].
        torsional, bending, links: the compliance model (see `stiffness.compliance`).
        structure: the compliance model as one value, in place of the three above.
    """
    q = arm.check_q(q)
    kc = as_vector(kc, "kc", arm.n)
    if np.any(kc <= 0):
        raise ConfigurationError(f"kc = {kc} N m/rad; expected gains > 0")
    h = nonnegative_scalar(rel_step, "rel_step", strict=True) * kc
    steps = np.diag(h)
    KC = np.vstack([kc, kc + steps, kc - steps])
    structure = StructuralStiffness.resolve(
        structure, torsional=torsional, bending=bending, links=links
    )
    C = compliance_batch(arm, np.tile(q, (KC.shape[0], 1)), KC, structure=structure)
    f = np.atleast_1d(task_flexibility(C.total, axis))
    n = arm.n
    derivative = (f[1 : n + 1] - f[n + 1 :]) / (2 * h)
    return GainSensitivity(derivative=derivative, elasticity=derivative * kc / f[0])


# ------------------------------------------------------------------------------- figures
def _save_figure(fig: Figure, path: str | Path) -> Path:
    """Write a matplotlib Figure to `path` atomically (temporary file + os.replace)."""
    return atomic_savefig(fig, path, dpi=150)


def _new_figure(size: tuple[float, float]) -> Figure:
    """A Figure on the Agg canvas, outside pyplot's global figure registry."""
    return new_figure(size)


def plot_convergence(
    opt: StiffnessOptimum, path: str | Path, *, references: Mapping[str, float] | None = None
) -> Path:
    """Fig. 8(a): the swarm's best task flexibility per iteration, written to `path`.

    Args:
        opt: a result of `optimize_stiffness`.
        path: the image file (its suffix sets the format, e.g. .png, .pdf).
        references: {label: flexibility [m/N]} drawn as horizontal lines (e.g. the paper's
            solution evaluated in this model). The initial flexibility is always drawn.

    Returns:
        The path written.
    """
    fig = _new_figure((6.0, 3.8))
    ax = fig.add_subplot()
    it = np.arange(1, opt.iterations_run + 1)
    ax.plot(it, opt.flexibility_history * 1e3, color="C3", lw=2, label="swarm best ||R||")
    if not np.allclose(opt.history, opt.flexibility_history):
        ax.plot(it, opt.history * 1e3, color="C0", ls="--", label="swarm best objective")
    ax.axhline(opt.flexibility_initial * 1e3, color="0.4", ls=":", label="initial (q0, kc0)")
    for k, (label, value) in enumerate((references or {}).items()):
        ax.axhline(float(value) * 1e3, color=f"C{k + 4}", ls="-.", label=label)
    ax.set_xlabel("iteration")
    ax.set_ylabel("task flexibility ||R|| [mm/N]")
    ax.set_title(f"Stiffness PSO: {opt.ratio:.2f}x the initial flexibility")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    return _save_figure(fig, path)


def _skeleton(arm: Arm, q: np.ndarray) -> NDArray[np.float64]:
    """Points of the arm's stick figure [m], (k, 3): DH frame origins, else joint origins."""
    frames = arm.dh_frames(q)
    if frames is not None:
        points = [f.translation for f in frames]
    else:
        pin.framesForwardKinematics(arm.model, arm.data, q)
        points = [np.zeros(3)] + [arm.data.oMi[j].translation for j in range(1, arm.model.njoints)]
    points.append(arm.tool_pose(q).translation)
    return np.array(points)


def _section(C_ff: np.ndarray, plane: np.ndarray, angles: np.ndarray) -> NDArray[np.float64]:
    """The ellipsoid {x : x^T C_ff^-2 x = 1} of Eq. (19) cut by span(plane) (3, 2), (m, 2) [m/N].

    Along a unit direction d of the plane the radius is 1 / ||C_ff^-1 P d|| (the ||R|| of d).
    """
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    radius = 1.0 / np.linalg.norm(np.linalg.solve(C_ff, plane @ d.T), axis=0)
    return d * radius[:, None]


def plot_posture(
    arm: Arm,
    q_before: ArrayLike,
    q_after: ArrayLike,
    kc_before: ArrayLike,
    kc_after: ArrayLike,
    path: str | Path,
    *,
    axis: ArrayLike = (0.0, 0.0, 1.0),
    force: float | None = None,
    structure: StructuralStiffness | None = None,
    **model: Any,
) -> Path:
    """Fig. 8(b): the arm before and after optimisation with its flexibility ellipsoids.

    Left, in 3-D: the stick figures and, at the tool, Eq. (19)'s position-compliance ellipsoid
    of C_ff drawn as the tool's deflection [m] under a force of `force` [N] in every direction.
    Middle: both ellipsoids cut by the plane of the task axis and the tool's softer lateral
    axis, in mm/N, with the task flexibility ||R|| marked on the task axis. Right: the change of
    each joint angle [deg] and both gain sets, since postures a fraction of a degree apart
    overlap in the 3-D view.

    Args:
        arm: the arm. q_before, q_after: joint angles [rad], (n,). kc_before, kc_after: gains
            [N m/rad], scalar or (n,).
        path: the image file.
        axis: the task direction in the tool frame (default z).
        force: drawing scale of the 3-D ellipsoids [N]; default: the larger ellipsoid's long
            semi-axis is 15% of the arm's reach.
        structure: the compliance model (`stiffness.StructuralStiffness`; None: the default).
        **model: torsional, bending, links: the compliance model (see
            `stiffness.compliance`) in place of `structure`.

    Returns:
        The path written.
    """
    structure = _structure(structure, model)
    no_other_keywords("plot_posture", model, StructuralStiffness)
    unit = _unit_axis(axis)
    postures = [arm.check_q(q_before, "q_before"), arm.check_q(q_after, "q_after")]
    blocks, totals, ells, tools = [], [], [], []
    for q, kc in zip(postures, (kc_before, kc_after), strict=True):
        C = compliance(arm, q, kc, structure=structure).total
        totals.append(C)
        blocks.append(C[:3, :3])
        ells.append(compliance_ellipsoid(C))
        tools.append(arm.tool_pose(q))
    skeletons = [_skeleton(arm, q) for q in postures]
    reach = float(np.max(np.linalg.norm(np.vstack(skeletons), axis=1)))
    if force is None:
        force = 0.15 * reach / max(e.radii[0] for e in ells)
    else:
        force = nonnegative_scalar(force, "force", strict=True)

    fig = _new_figure((15.0, 5.2))
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    u, s = np.meshgrid(np.linspace(0, 2 * np.pi, 36), np.linspace(0, np.pi, 18))
    sphere = np.stack([np.cos(u) * np.sin(s), np.sin(u) * np.sin(s), np.cos(s)])
    styles = (("0.35", "before", "--"), ("C3", "after", "-"))
    for pts, ell, tool, (color, label, ls) in zip(skeletons, ells, tools, styles, strict=True):
        ax.plot(*pts.T, ls, marker="o", color=color, lw=2.5, ms=3.5, label=label)
        axes_world = tool.rotation @ ell.axes
        surface = np.einsum("ij,jkl->ikl", axes_world * (ell.radii * force), sphere)
        surface += tool.translation[:, None, None]
        ax.plot_wireframe(*surface, color=color, lw=0.4, alpha=0.6)
        task = tool.rotation @ unit * 0.25 * reach
        ax.quiver(*tool.translation, *task, color=color, lw=1.2, arrow_length_ratio=0.15)
    every = np.vstack([*skeletons, *(t.translation for t in tools)])
    centre, half = every.mean(axis=0), 0.55 * np.ptp(every, axis=0).max() + 0.05
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=20, azim=-35)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(f"posture; ellipsoid: deflection under {force:.0f} N", fontsize=10)
    ax.legend(loc="upper left", fontsize=8)
    # the constrained layout does not see a 3-D panel's z label outside its box: room for it
    # beside the middle panel's y label
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    engine = fig.get_layout_engine()
    if isinstance(engine, ConstrainedLayoutEngine):
        engine.set(wspace=0.12)

    # the section plane: the task axis and the lateral direction of largest flexibility
    C_after = blocks[1]
    lateral = np.linalg.svd(np.eye(3) - np.outer(unit, unit))[0][:, :2]
    lat_flex = [1.0 / np.linalg.norm(np.linalg.solve(C_after, d)) for d in lateral.T]
    side = lateral[:, int(np.argmax(lat_flex))]
    plane = np.column_stack([side, unit])
    angles = np.linspace(0.0, 2.0 * np.pi, 361)
    ax2 = fig.add_subplot(1, 3, 2)
    for C_ff, C, (color, label, ls) in zip(blocks, totals, styles, strict=True):
        xy = _section(C_ff, plane, angles) * 1e3
        r_task = float(task_flexibility(C, unit)) * 1e3
        ax2.plot(*xy.T, ls, color=color, lw=2, label=f"{label}: ||R|| = {r_task:.3f} mm/N")
        ax2.plot([0, 0], [0, r_task], color=color, lw=1)
        ax2.plot(0, r_task, "o", color=color)
    ax2.set_aspect("equal")
    ax2.grid(alpha=0.3)
    ax2.set_xlabel(f"tool {np.round(side, 2).tolist()} (softer lateral) [mm/N]")
    ax2.set_ylabel(f"task axis, tool {np.round(unit, 2).tolist()} [mm/N]")
    ax2.set_title("compliance ellipsoids cut by the task plane (Eq. 19)")
    ax2.legend(loc="lower right", fontsize=8)

    # the postures may differ by a fraction of a degree (the stick figures then overlap):
    # the joint changes and both gain sets, joint by joint
    ax3 = fig.add_subplot(1, 3, 3)
    joints = np.arange(1, arm.n + 1)
    dq = np.rad2deg(postures[1] - postures[0])
    ax3.bar(joints, dq, color="C3", width=0.6, label="q after - q before [deg]")
    ax3.axhline(0.0, color="k", lw=0.6)
    ax3.set_xticks(joints)
    ax3.set_xlabel("joint")
    ax3.set_ylabel("joint change [deg]")
    ax3.set_title(f"posture change (largest {np.abs(dq).max():.3g} deg) and gains")
    gains = ax3.twinx()
    k_b = np.broadcast_to(np.asarray(kc_before, float), (arm.n,))
    k_a = np.broadcast_to(np.asarray(kc_after, float), (arm.n,))
    gains.plot(joints, k_b, "s--", color="0.35", ms=4, lw=1, label="K_C before")
    gains.plot(joints, k_a, "o-", color="C0", ms=4, lw=1, label="K_C after")
    gains.set_ylabel("K_C [N m/rad]")
    gains.set_ylim(0.0, 1.1 * max(k_b.max(), k_a.max()))
    handles = ax3.get_legend_handles_labels()
    more = gains.get_legend_handles_labels()
    ax3.legend(handles[0] + more[0], handles[1] + more[1], loc="lower left", fontsize=8)
    return _save_figure(fig, path)
