"""What might predict the transition peak: the indices of a stiffness design (q0, K_C).

The paper's hypothesis (Section 3.2) is that a larger task-direction flexibility ||R|| lowers
the contact force when the contact state changes. Impact mechanics names two other causes:
the inertia the impact meets (Khatib's operational space, Walker's impact measures) and the
speed the closed loop carries into it. `design_indices` gives, for one design, every index the
study's section "What predicts the transition peak" ranks against the measured peak:

* ``flexibility_radius``, ``flexibility_axial`` [m/N]: Eq. (19) under its two readings
  (`stiffness.task_flexibility`).
* ``effective_mass`` [kg]: `impact.effective_mass` along the tool axis at the tool origin
  (rotation free), the arm's own links (the motors are behind the joint springs on the
  flexible plant and behind no spring on the rigid one: neither model carries rotor inertia
  on the link side, so the figure is one for both plants).
* ``apparent_stiffness`` [N/m]: what a force along the tool axis meets in the closed loop,
  1 / (e_z^T C e_z): C = C_A on the rigid plant (the servo realises K_m = C_A^-1, Eq. 25, so
  this is exactly 1 / ``flexibility_axial`` there) and C = C_A + J K_T^-1 J^T on the
  flexible-joint plant (the joint springs in series behind the motor-side servo).
* ``apparent_damping`` [N s/m]: e_z^T B_x e_z, B_x the controller's modal damping
  (`control.task_damping` of M_x and K_m at zeta = 1).
* ``approach_speed`` [m/s]: the largest speed along the tool axis of the closed loop
  M_x e'' + B_x e' + K_m e = dF (tool frame, from rest) when the support under a pressing
  tool vanishes: dF = (1 + k_pf) F_d along the axis (experiment 2's impedance, Eq. 26). The
  modes of (K_m, M_x) carry B_x's damping ratio each, so the response is a sum of
  critically damped modes; its peak is found on a fine time grid.
* ``predicted_peak`` [N]: the Hertz first peak (`impact.hertz_peak`, elastic closed form) of
  the effective mass striking one contact point of the environment at the approach speed: a
  head-on axial impact that the runs do not show (the transition's first impact strikes the
  chamfer, the entry edge or the bore along their normals, at a few mm/s). It is kept as it
  was, not redefined on the per-run model `impact.event_peak`: it is a design index known
  before any run, and the index the study's impact-aware design minimised
  (`scenarios.index_optimum("predicted_peak")`), so redefining it would move that design and
  the committed study's figures. `impact.event_peak` takes the impact's measured normal,
  effective mass, normal speed and the loop's push (`experiments.ExperimentMetrics`), which
  exist only after a run (benchmarks/event_peak.py ranks it against the measured peaks).

These are models, not fits: no index is tuned to the measured peaks. `IMPACT_OBJECTIVES` are
the two impact measures as `optimize.Objective` callables for the impact-aware design.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import paper
from ._validate import as_vector, positive_scalar
from .contact import Environment
from .control import task_damping
from .errors import ConfigurationError
from .impact import contact_stiffness, effective_mass, hertz_peak
from .model import Arm
from .plant.registry import REGISTRY
from .stiffness import DEFAULT_TORSIONAL, Compliance, compliance, task_flexibility

__all__ = [
    "IMPACT_OBJECTIVES",
    "INDICES",
    "PRESS_FORCE",
    "approach_speed",
    "design_indices",
]

INDICES = (
    "flexibility_radius",
    "flexibility_axial",
    "effective_mass",
    "apparent_stiffness",
    "apparent_damping",
    "approach_speed",
    "predicted_peak",
)
"""The indices `design_indices` returns, in the study's order (units in the module's text)."""

PRESS_FORCE = 30.0
"""F_d [N], the press the support holds before the transition (Section 5.2)."""

_GRID = 4000
"""Time samples of the approach-speed search (log-spaced over the modes' time scales)."""


def approach_speed(
    inertia: ArrayLike,
    stiffness: ArrayLike,
    force: ArrayLike,
    axis: ArrayLike = (0.0, 0.0, 1.0),
    *,
    ratio: float = 1.0,
) -> float:
    """The largest speed [m/s] along `axis` of M e'' + B e' + K e = f from rest, f a step.

    B = `control.task_damping`(M, K, ratio): every mode of (K, M) has damping ratio `ratio`,
    so in modal coordinates eta_i'' + 2 zeta w_i eta_i' + w_i^2 eta_i = phi_i^T f and the
    velocity is a sum of the modes' step responses. Its largest |value| along `axis` is found
    on a log-spaced grid from 1e-3 / w_max to 20 / w_min, then refined by golden section.

    Args:
        inertia: M, (6, 6) SPD [kg, kg m^2]; stiffness: K, (6, 6) SPD [N/m, N m/rad].
        force: the step f, (6,) [N, N m]; axis: the direction in the same frame, (3,), of the
            linear speed measured.
        ratio: the modal damping ratio zeta > 0 [-].
    """
    M = np.asarray(inertia, float)
    K = np.asarray(stiffness, float)
    if M.shape != (6, 6) or K.shape != (6, 6):
        raise ConfigurationError(f"inertia {M.shape}, stiffness {K.shape}; expected (6, 6) each")
    f = as_vector(force, "force", 6)
    a = as_vector(axis, "axis", 3)
    if not np.linalg.norm(a) > 0:
        raise ConfigurationError(f"axis = {a.tolist()}; expected a nonzero direction")
    zeta = positive_scalar(ratio, "ratio")
    u = np.concatenate([a / np.linalg.norm(a), np.zeros(3)])
    # K phi = w^2 M phi, phi^T M phi = I: by a Cholesky factor of M
    L = np.linalg.cholesky(M)
    Li = np.linalg.inv(L)
    w2, Y = np.linalg.eigh(Li @ K @ Li.T)
    if w2[0] <= 0:
        raise ConfigurationError(f"stiffness is not positive definite: eigenvalue {w2[0]:.3e}")
    Phi = Li.T @ Y
    w = np.sqrt(w2)
    c = (u @ Phi) * (Phi.T @ f)  # each mode's share of the axis velocity per unit response

    def speed(t: np.ndarray) -> np.ndarray:
        return np.abs(_mode_velocity(t[:, None], w[None, :], zeta) @ c)

    t = np.geomspace(1e-3 / w.max(), 20.0 / w.min(), _GRID)
    v = speed(t)
    i = int(np.argmax(v))
    lo, hi = t[max(i - 1, 0)], t[min(i + 1, t.size - 1)]
    g = (math.sqrt(5) - 1) / 2
    for _ in range(60):
        x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
        s1, s2 = speed(np.array([x1, x2]))
        lo, hi = (x1, hi) if s2 > s1 else (lo, x2)
    return float(max(v[i], speed(np.array([0.5 * (lo + hi)]))[0]))


def _mode_velocity(t: np.ndarray, w: np.ndarray, zeta: float) -> NDArray[np.float64]:
    """eta'(t) of eta'' + 2 zeta w eta' + w^2 eta = 1 from rest [m/s per unit force/mass]."""
    if abs(zeta - 1.0) < 1e-9:
        return t * np.exp(-w * t)
    if zeta < 1.0:
        wd = w * math.sqrt(1.0 - zeta * zeta)
        return np.exp(-zeta * w * t) * np.sin(wd * t) / wd
    r = w * math.sqrt(zeta * zeta - 1.0)
    return np.exp(-zeta * w * t) * np.sinh(r * t) / r


def design_indices(
    arm: Arm,
    q0: ArrayLike,
    kc: ArrayLike,
    *,
    joints: str = "rigid",
    environment: Environment | None = None,
    k_pf: float = paper.SMC["k_pf"],
    torsional: ArrayLike = DEFAULT_TORSIONAL,
) -> dict[str, float]:
    """Every index of `INDICES` for the design (q0 [rad] (n,), kc [N m/rad] (n,)).

    Args:
        arm: the arm (fixed base).
        q0: the design's posture [rad]; kc: its joint gains K_C [N m/rad].
        joints: "rigid" or "flexible": the plant the apparent stiffness is of.
        environment: the contact law of the predicted peak (default `Environment.default()`).
        k_pf: the impedance's force-feedback gain of Eq. (26) [-].
        torsional: the flexible plant's joint springs K_T [N m/rad], scalar or (n,).
    """
    REGISTRY["joints"].check(joints)
    q = arm.check_q(q0, "q0", limits=True)
    C = compliance(arm, q, kc)
    return _indices(arm, q, C, joints, environment or Environment.default(), k_pf, torsional)


def _indices(
    arm: Arm,
    q: np.ndarray,
    C: Compliance,
    joints: str,
    environment: Environment,
    k_pf: float,
    torsional: ArrayLike,
) -> dict[str, float]:
    K_m = C.stiffness
    ops = arm.operational_space(q, np.zeros(arm.n))
    B = task_damping(ops.inertia, K_m, 1.0)
    total = C.total
    if joints == "flexible":
        J = ops.jacobian  # tool frame
        kt = np.broadcast_to(np.asarray(torsional, float), (arm.n,))
        total = total + (J / kt) @ J.T
    axis_world = arm.tool_pose(q).rotation[:, 2]
    mass = effective_mass(arm, q, axis_world)
    press = np.zeros(6)
    press[2] = (1.0 + float(k_pf)) * PRESS_FORCE
    speed = approach_speed(ops.inertia, K_m, press)
    return {
        "flexibility_radius": float(task_flexibility(C.total, reading="radius")),
        "flexibility_axial": float(task_flexibility(C.total, reading="axial")),
        "effective_mass": float(mass),
        "apparent_stiffness": 1.0 / float(total[2, 2]),
        "apparent_damping": float(B[2, 2]),
        "approach_speed": speed,
        "predicted_peak": hertz_peak(mass, speed, contact_stiffness(environment)),
    }


_Objective = Callable[[Arm, np.ndarray, np.ndarray, Compliance], np.ndarray]


def _impact_objective(index: str) -> _Objective:
    """An `optimize.Objective` that MINIMISES `index` (the swarm maximises its negation)."""
    environment = Environment.default()

    def objective(arm: Arm, Q: np.ndarray, KC: np.ndarray, C: Compliance) -> np.ndarray:
        out = np.empty(Q.shape[0])
        for i in range(Q.shape[0]):
            one = Compliance(C.joint[i], C.link[i], C.control[i], C.total[i])
            out[i] = -_indices(arm, Q[i], one, "rigid", environment, paper.SMC["k_pf"],
                               DEFAULT_TORSIONAL)[index]  # fmt: skip
        return out

    objective.__name__ = f"minimise_{index}"
    return objective


IMPACT_OBJECTIVES = {
    "effective_mass": _impact_objective("effective_mass"),
    "predicted_peak": _impact_objective("predicted_peak"),
}
"""index -> `optimize.Objective` minimising it (effective mass, predicted first peak)."""
