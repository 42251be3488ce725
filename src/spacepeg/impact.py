"""Impact measures: the effective mass an impact meets and the Hertz peak it produces.

Over a 1 ms impact neither the servo nor the controller can act: the first force peak is set
by the arm's inertia along the impact direction and the approach speed (Khatib's operational
space; Walker's impact measures; Yoshida's virtual mass on a free-floating base).

* `effective_mass`: m_u = 1 / (u^T J_v M^-1 J_v^T u) [kg], J_v the translational Jacobian
  (world axes) of the contact point, u the unit impact direction (world axes), M the inertia
  of the whole system (the joints' on a fixed `Arm`; bus and joints on a `FloatingArm`). The
  rotation of the tool is free: an impulse along u at the point turns it as the inertia
  dictates, only the point's velocity along u is measured. ``locked=True`` locks the joints.
* `hertz_peak`, `impact_peak`: the first peak of a free impact of that mass at that speed on
  the contact law of `spacepeg.contact`, F = K delta^1.5 (elastic, closed form
  F_peak = K^(2/5) (5/4 m v^2)^(3/5), an upper bound), optionally with its Hunt-Crossley
  damping.
* `event_peak`: the per-run model of a measured impact (`experiments.ExperimentMetrics`'
  impact_normal_mass, impact_normal_speed, impact_normal_push): Hertz along the actual
  contact normal with the effective mass at the contact point, the point's normal speed
  before onset and the closed loop's push along the normal held over the impact.

Conventions as in `spacepeg.model` and `spacepeg.floating`: SI units, world axes; a point on
the tool is given in the tool frame [m].
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

from ._validate import as_vector, count, nonnegative_scalar, positive_scalar
from .contact import Environment, hertz_stiffness
from .errors import ConfigurationError
from .floating import FloatingArm
from .model import Arm

__all__ = [
    "contact_stiffness",
    "effective_mass",
    "event_peak",
    "hertz_peak",
    "impact_peak",
]


def effective_mass(
    arm: Arm | FloatingArm,
    q: ArrayLike,
    direction: ArrayLike,
    point: ArrayLike | None = None,
    *,
    locked: bool = False,
) -> float:
    """The mass [kg] an impact along `direction` at a point of the tool meets.

    m_u = 1 / (u^T J_v M^-1 J_v^T u): the ratio of an impulse along u at the point to the
    point's velocity change along u (the tool's rotation free). u = direction / |direction|;
    the sign of `direction` does not matter.

    * A fixed-base `Arm`: M the joint-space inertia, J_v the point's translational Jacobian.
      ``locked=True`` (joints and base locked, the base bolted to the world) is the
      infinite-mass limit: inf.
    * A `FloatingArm` (q its full configuration, nq = 7 + n): M the inertia of bus and arm
      together and J_v the point's Jacobian over the bus twist and the joints: Yoshida's
      virtual mass of the free-floating system, 1 / (u^T G* u) with his extended inverse
      inertia tensor G* = J_b H_b^-1 J_b^T + J* H*^-1 J*^T (`FloatingArm.generalized_jacobian`
      J*, `generalized_inertia` H*). The second term alone, the one of the Generalized
      Jacobian at zero momentum, leaves out that an external impulse also moves the bus: it
      gives a larger mass. ``locked=True``: the joints locked, bus and arm one rigid body of
      total mass m and inertia I_c about its centre c: 1 / m_u = 1 / m + (r x u)^T I_c^-1
      (r x u), r = point - c.

    Free-floating <= fixed (a base that gives way can only lower the mass), and locked >=
    free: `tests/test_impact.py`. Where the arm cannot move the point along u at all (a
    singular direction, J_v^T u = 0), the mass is inf.

    Args:
        arm: the arm, on a fixed base (`Arm`) or free-floating (`FloatingArm`).
        q: joint angles [rad], (n,); for a `FloatingArm` its configuration (7 + n,).
        direction: the impact direction in world axes, (3,), nonzero.
        point: the contact point in the tool frame [m], (3,); default the tool origin (the
            peg tip's centre).
        locked: lock the joints (above).

    Raises:
        ConfigurationError: a bad q, a zero or non-finite direction or point, or an arm that
            is neither an `Arm` nor a `FloatingArm`.
    """
    u = _unit(direction)
    offset = np.zeros(3) if point is None else as_vector(point, "point [m]", 3)
    if isinstance(arm, FloatingArm):
        return _floating_mass(arm, arm.check_q(q), u, offset, bool(locked))
    if not isinstance(arm, Arm):
        raise ConfigurationError(
            f"arm = {type(arm).__name__}; expected a spacepeg Arm or FloatingArm"
        )
    q = arm.check_q(q)
    if locked:
        return math.inf  # the base bolted to the world, the joints locked: nothing moves
    r = arm._tool_pose(q).rotation @ offset  # the point from the tool origin, world axes
    J = arm._jacobian(q, pin.LOCAL_WORLD_ALIGNED)
    return _free_mass(arm._mass_matrix(q), _point_jacobian(J, r), u)


def contact_stiffness(environment: Environment) -> float:
    """K [N/m^1.5] of one Hertz contact point of `environment`: (4/3) E* sqrt(rho), the peg
    tip's fillet (radius rho) on a plane, the one K every point of `spacepeg.contact` uses.

    Raises:
        ConfigurationError: not an `Environment`.
    """
    if not isinstance(environment, Environment):
        raise ConfigurationError(f"environment = {environment!r}; expected an Environment")
    peg, hole = environment.peg, environment.hole
    return hertz_stiffness(peg.material, hole.material, peg.edge_radius)


def hertz_peak(mass: float, speed: float, stiffness: float, *, damping: float = 0.0) -> float:
    """The first force peak [N] of a free impact m x'' = -F(x, x') at speed v on a Hertz
    contact F = K x^1.5 (1 + 1.5 alpha x'), x the penetration.

    Elastic (alpha = 0): the closed form F_peak = K^(2/5) (5/4 m v^2)^(3/5), at the largest
    penetration, where (2/5) K x^2.5 = m v^2 / 2. With Hunt-Crossley damping alpha > 0 the
    energy integral v dv / (1 + c v) = -(K/m) x^1.5 dx (c = 1.5 alpha) gives the path
    x(x')^2.5 = (5 m / 2 K) (phi(c v) - phi(c x')) / c^2, phi(y) = y - ln(1 + y), and the
    peak lies before the largest penetration, where the path's dF/dx' = 0:
    (5 c / 3) (phi(c v) - phi(c x')) / c^2 = x' (one root in (0, v), found by Brent). The
    damping lowers the peak, by about 0.6 alpha v relative at the assembly's speeds (0.2 % at
    13 mm/s with the default alpha = 0.249 s/m; 8 % at 1 m/s): the elastic value is an upper
    bound (`tests/test_impact.py`, 2 mm/s to 1 m/s).

    Args:
        mass: the effective mass m [kg] > 0; inf gives inf (a rigid, bolted structure).
        speed: the approach speed v [m/s] > 0.
        stiffness: K [N/m^1.5] > 0.
        damping: Hunt-Crossley alpha [s/m] >= 0 (`Environment.damping`); 0: elastic.

    Raises:
        ConfigurationError: a non-positive or non-finite speed or stiffness, a mass that is
            not > 0, a negative damping.
    """
    v = positive_scalar(speed, "speed [m/s]")
    K = positive_scalar(stiffness, "stiffness [N/m^1.5]")
    alpha = nonnegative_scalar(damping, "damping [s/m]")
    if isinstance(mass, int | float | np.floating) and mass == math.inf:
        return math.inf
    m = positive_scalar(mass, "mass [kg]")
    c = 1.5 * alpha
    if c * v == 0.0:
        return K**0.4 * (1.25 * m * v * v) ** 0.6
    top = _phi(c * v)

    def slope(w: float) -> float:  # dF/dx' up to a positive factor: zero at the peak
        return 5.0 * (top - _phi(c * w)) / (3.0 * c) - w

    w = brentq(slope, 0.0, v, xtol=1e-15 * v, rtol=4 * np.finfo(float).eps)
    depth = (2.5 * m / K * (top - _phi(c * w)) / (c * c)) ** 0.4
    return K * depth**1.5 * (1.0 + c * w)


def impact_peak(
    arm: Arm | FloatingArm,
    q: ArrayLike,
    direction: ArrayLike,
    speed: float,
    environment: Environment,
    *,
    point: ArrayLike | None = None,
    locked: bool = False,
    contacts: int = 1,
    damping: bool = False,
) -> float:
    """The first contact-force peak [N] of the tool striking `environment` along `direction`
    at `speed`: `hertz_peak` of the `effective_mass` there on the environment's contact law.

    The elastic Hertz value by default (the contact's damping left out: the closed form, an
    upper bound); ``damping=True`` adds the environment's Hunt-Crossley damping
    (`Environment.damping`), which lowers it by about 0.6 alpha v relative at the assembly's
    speeds (`hertz_peak`). Over the impact the arm moves as a free body: the servo's and the
    controller's forces (tens of newtons, and a servo stiffness far below the contact's) are
    left out, so the figure is the impact's own, not the closed loop's.

    Args:
        arm, q, direction, point, locked: as `effective_mass`.
        speed: the approach speed along `direction` [m/s] > 0.
        environment: the contact law (`contact_stiffness` per point).
        contacts: identical points that share the impact, >= 1: one for a tilted peg landing
            on its rim (the default), ``environment.n_rim`` for a flat peg landing on the
            plate with its whole rim at once (K becomes contacts x K).
        damping: include the Hunt-Crossley damping.

    Raises:
        ConfigurationError: a non-positive speed, fewer than one contact, or what
            `effective_mass` and `contact_stiffness` refuse.
    """
    v = positive_scalar(speed, "speed [m/s]")
    k = count(contacts, "contacts", 1) * contact_stiffness(environment)
    m = effective_mass(arm, q, direction, point, locked=locked)
    return hertz_peak(m, v, k, damping=environment.damping if damping else 0.0)


def event_peak(
    mass: float, speed: float, push: float = 0.0, stiffness: float | None = None
) -> float:
    """The peak [N] of an impact along the contact normal with the closed loop pushing: one
    Hertz point F = K x^1.5 struck by the effective mass m at normal speed v while a constant
    force P (the push of arm and controller along the normal into the contact) acts.

    m x'' = P - K x^1.5 from x = 0, x' = v: at the largest penetration x_m the energy gives
    (2/5) K x_m^2.5 = m v^2 / 2 + P x_m (one root x_m > 0: the left side minus the right is
    convex in x and negative at 0), and the peak is K x_m^1.5. P = 0 is `hertz_peak`'s
    elastic closed form; v = 0 is the suddenly applied load's 2.5 P. Elastic: the contact's
    damping lowers the peak by about 0.6 alpha v relative (0.2 % at 13 mm/s, `hertz_peak`).

    Args:
        mass: the effective mass along the normal at the contact point [kg] > 0
            (`effective_mass`); inf gives inf.
        speed: the contact point's normal speed before onset [m/s] >= 0 (approaching).
        push: the force along the normal into the contact over the impact [N] (negative:
            pulling away); the loop's, e.g. the effective mass times the point's normal
            acceleration before onset.
        stiffness: K [N/m^1.5] > 0; None: `contact_stiffness` of `Environment.default()`.

    Returns:
        The peak [N]; 0 where nothing reaches the contact (v = 0 and P <= 0).

    Raises:
        ConfigurationError: a mass not > 0, a negative or non-finite speed, a non-finite
            push or a bad stiffness.
    """
    v = nonnegative_scalar(speed, "speed [m/s]")
    P = float(push)
    if not math.isfinite(P):
        raise ConfigurationError(f"push = {push!r} N; expected a finite force")
    K = (
        contact_stiffness(Environment.default())
        if stiffness is None
        else positive_scalar(stiffness, "stiffness [N/m^1.5]")
    )
    if isinstance(mass, int | float | np.floating) and mass == math.inf:
        return math.inf
    m = positive_scalar(mass, "mass [kg]")
    energy = 0.5 * m * v * v
    if energy == 0.0 and P <= 0.0:
        return 0.0
    if P == 0.0:
        return K**0.4 * (2.5 * energy) ** 0.6

    def gap(x: float) -> float:  # stored elastic energy minus the work in
        return 0.4 * K * x**2.5 - P * x - energy

    hi = max((2.5 * max(P, 0.0) / K) ** (2.0 / 3.0), (2.5 * energy / K) ** 0.4, 1e-300)
    while gap(hi) <= 0.0:
        hi *= 2.0
    lo = 0.0 if energy > 0.0 else hi * 1e-12  # v = 0: the root x = 0 left out
    x = brentq(gap, lo, hi, xtol=1e-18, rtol=4 * np.finfo(float).eps)
    return K * x**1.5


# --------------------------------------------------------------------------- helpers
def _unit(direction: ArrayLike) -> NDArray[np.float64]:
    """`direction` (3,) normalised; ConfigurationError for a zero or non-finite one."""
    u = as_vector(direction, "direction", 3)
    norm = math.sqrt(float(u @ u))
    if not norm > 0.0:
        raise ConfigurationError(f"direction = {u.tolist()}; expected a nonzero vector")
    return u / norm


def _point_jacobian(J: np.ndarray, r: np.ndarray) -> NDArray[np.float64]:
    """The translational Jacobian (world axes) of the point r [m] (world axes) away from the
    origin of the LOCAL_WORLD_ALIGNED Jacobian J (6, nv): v + w x r = J_v - [r]x J_w."""
    rx, ry, rz = r
    skew = np.array([[0.0, -rz, ry], [rz, 0.0, -rx], [-ry, rx, 0.0]])
    return J[:3] - skew @ J[3:]


def _free_mass(M: np.ndarray, Jv: np.ndarray, u: np.ndarray) -> float:
    """1 / (u^T Jv M^-1 Jv^T u) [kg]; inf where Jv^T u = 0."""
    a = Jv.T @ u
    inverse = float(a @ np.linalg.solve(M, a))
    return 1.0 / inverse if inverse > 0.0 else math.inf


def _floating_mass(
    farm: FloatingArm, q: np.ndarray, u: np.ndarray, offset: np.ndarray, locked: bool
) -> float:
    """`effective_mass` of a free-floating arm at its configuration q (7 + n,)."""
    model, data = farm.model, farm.data
    tool = farm.tool_pose(q)
    r = tool.rotation @ offset  # the point from the tool origin, world axes
    if not locked:
        J = pin.computeFrameJacobian(model, data, q, farm.tool_id, pin.LOCAL_WORLD_ALIGNED)
        return _free_mass(farm.mass_matrix(q), _point_jacobian(J, r), u)
    pin.ccrba(model, data, q, np.zeros(model.nv))  # the centroidal composite inertia
    body = data.Ig  # the whole system about its centre of mass, world axes
    lever = tool.translation + r - pin.centerOfMass(model, data, q)
    w = np.cross(lever, u)
    return 1.0 / (1.0 / body.mass + float(w @ np.linalg.solve(body.inertia, w)))


def _phi(y: float) -> float:
    """y - ln(1 + y), accurate for small y (the series to y^6 below 1e-3)."""
    if abs(y) < 1e-3:
        return y * y * (0.5 - y * (1 / 3 - y * (0.25 - y * (0.2 - y / 6))))
    return y - math.log1p(y)
