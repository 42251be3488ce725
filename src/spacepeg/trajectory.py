"""Reference trajectories of the tool origin (peg tip): approach, spiral hole search, insertion.

Section 5 of the paper: the peg moves straight down from x_ini to the plate ("trapezoidal speed
planning with arc transition", T = 10 s, dT = 0.01 s), searches for the hole along an
Archimedean ("vortex") spiral in the plate plane while pressing, and then moves straight into
the hole. Only positions are planned, in world coordinates [m, m/s, m/s^2]; the controller
holds the orientation (tool z along world -Z).

Time budget with the defaults (150 mm stroke = 130 mm to the plate surface + 20 mm insertion):

    approach   130 mm in APPROACH_DURATION                                 2.50 s
    spiral     pitch 2.5 mm, radius 8.32 mm, 12 mm/s, run to exhaustion    7.52 s
    insertion  20 mm in INSERTION_DURATION                                 2.00 s
    total                                                                 12.02 s

The spiral covers the paper's +-5 mm square ("an error of +-5 mm in x_dst", per axis): its
corners lie SEARCH_HALF_SIDE sqrt2 = 7.07 mm from x_dst, and the spiral ends pitch/2 beyond
them, so every point of the square lies within pitch/2 = 1.25 mm of the path, under half the
chamfer's 3.2 mm capture range. A search that runs to the corners no longer fits the paper's
T = 10 s: the run lasts until the peg is inserted or the search is exhausted, within
`TaskSettings.time_limit` (docs/paper-deviations.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

from ._validate import as_array, as_float_array, as_vector, finite_scalar, positive_scalar
from .errors import ConfigurationError

__all__ = [
    "SEARCH_HALF_SIDE",
    "SEARCH_RADIUS",
    "Arc",
    "PathPlan",
    "Plan",
    "Profile",
    "SpiralPlan",
    "approach_plan",
    "blended_path",
    "insertion_plan",
    "spiral_coverage_gap",
    "spiral_search",
    "straight_line",
    "trapezoid_profile",
]

# Defaults [s, m, m/s]; see the module docstring for the time budget they produce.
DEFAULT_DT = 0.01  # the paper's planning step dT
DEFAULT_ACCEL_TIME = 0.5  # trapezoid ramp time; durations <= 2x this become triangular
APPROACH_DURATION = 2.5  # 130 mm: 65 mm/s cruise, 0.13 m/s^2 ramps
INSERTION_DURATION = 2.0  # 20 mm: 13 mm/s cruise, slow for the 0.2 mm clearance
# Any disc point is <= pitch/2 = 1.25 mm from the spiral: below half the 3.2 mm capture range
# (1.6 mm) with 0.35 mm to spare for tracking error.
SPIRAL_PITCH = 2.5e-3
SEARCH_HALF_SIDE = 5e-3  # the paper's +-5 mm uncertainty of x_dst per axis: a square
SEARCH_RADIUS = SEARCH_HALF_SIDE * math.sqrt(2.0)  # the square's corners, 7.07 mm: disc to cover
SPIRAL_SPEED = 0.012  # tangential speed: the 87.8 mm default spiral takes 7.52 s
SPIRAL_RAMP_TIME = 0.2  # speed ramp from rest, and back to rest at the end
TOTAL_TIME = 10.0  # the paper's total planning time T
BUDGET_MARGIN = 1.0  # part of TOTAL_TIME reserved for pressing to 30 N and hole detection

_MIN_SEGMENT = 1e-9  # [m] waypoints closer than this are coincident (no direction defined)
_COLLINEAR = 1e-9  # [rad] turns below this need no fillet
_REVERSAL = 1e-6  # [rad] turns within this of pi cannot be filleted: the speed would have to vanish


@runtime_checkable
class Plan(Protocol):
    """What a simulator needs from any segment: its length in time and a sampler."""

    @property
    def duration(self) -> float: ...

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


@njit(cache=True)
def _sample_at(times: np.ndarray, stack: np.ndarray, x: float) -> np.ndarray:
    """`_SampledPlan.sample` at one finite time x [s]: the grid row pair around x (numpy's
    searchsorted, side="right") linearly blended, (9,) = (p, v, a); velocity and
    acceleration zero outside [0, duration]. The vector path's operations, one row."""
    n = times.shape[0]
    lo, hi = 0, n
    while lo < hi:  # the first index with times[i] > x
        mid = (lo + hi) // 2
        if x < times[mid]:
            hi = mid
        else:
            lo = mid + 1
    k = min(max(lo - 1, 0), n - 2)
    w = min(max((x - times[k]) / (times[k + 1] - times[k]), 0.0), 1.0)
    out = np.empty(stack.shape[1])
    for j in range(stack.shape[1]):
        out[j] = (1.0 - w) * stack[k, j] + w * stack[k + 1, j]
    if x < 0.0 or x > times[n - 1]:
        out[3:] = 0.0
    return out


@dataclass(frozen=True, eq=False)
class Profile:
    """A 1-D trapezoidal speed profile sampled on t = 0, dt, ..., duration.

    Attributes:
        t: (N,) sample times [s].
        s: (N,) travelled distance [m].
        s_dot: (N,) speed [m/s].
        s_ddot: (N,) tangential acceleration [m/s^2] (one-sided +-peak_accel at the ends).
        distance: total distance [m].
        duration: total time [s].
        accel_time: ramp time of each of the two ramps [s].
        peak_speed: cruise speed [m/s].
        peak_accel: magnitude of the ramp acceleration [m/s^2].
    """

    t: np.ndarray
    s: np.ndarray
    s_dot: np.ndarray
    s_ddot: np.ndarray
    distance: float
    duration: float
    accel_time: float
    peak_speed: float
    peak_accel: float


def _time_grid(duration: float, dt: float) -> np.ndarray:
    # The tolerance keeps 2.5 / 0.01 = 250.00000000000003 from adding a spurious sample; the
    # last sample is clamped onto `duration` so the grid always ends exactly there.
    n = max(int(np.ceil(duration / dt - 1e-9)), 1)
    return np.minimum(np.arange(n + 1) * dt, duration)


def trapezoid_profile(
    distance: float, duration: float, *, accel_time: float | None = None, dt: float = DEFAULT_DT
) -> Profile:
    """Accelerate, cruise, decelerate over `distance` in exactly `duration`.

    Args:
        distance: distance to travel [m], >= 0.
        duration: total time T [s], > 0.
        accel_time: duration of each ramp [s], 0 < accel_time <= T/2 (T/2: triangular profile).
            Default min(DEFAULT_ACCEL_TIME, T/2), i.e. triangular for T <= 1 s.
        dt: sampling step [s].

    Returns:
        The sampled profile; peak speed D/(T - ta), peak acceleration D/((T - ta) ta).

    Raises:
        ConfigurationError: a value is non-finite or out of range.
    """
    distance = finite_scalar(distance, "distance", minimum=0.0)
    duration = positive_scalar(duration, "duration")
    dt = positive_scalar(dt, "dt")
    ta = min(DEFAULT_ACCEL_TIME, duration / 2) if accel_time is None else accel_time
    ta = positive_scalar(ta, "accel_time")
    if ta > duration / 2 * (1 + 1e-12):
        raise ConfigurationError(
            f"accel_time = {ta} s exceeds duration/2 = {duration / 2} s; expected 0 < accel_time"
            " <= duration/2 (the two ramps cannot overlap)"
        )
    ta = min(ta, duration / 2)
    v_max = distance / (duration - ta)
    a_max = v_max / ta
    t = _time_grid(duration, dt)
    rem = duration - t  # exactly 0 at the last sample, so s(T) = distance and s'(T) = 0
    ramp_up, ramp_down = t < ta, rem < ta
    s = np.where(
        ramp_up,
        0.5 * a_max * t**2,
        np.where(ramp_down, distance - 0.5 * a_max * rem**2, 0.5 * v_max * ta + v_max * (t - ta)),
    )
    s_dot = np.where(ramp_up, a_max * t, np.where(ramp_down, a_max * rem, v_max))
    s_ddot = np.where(ramp_up, a_max, np.where(ramp_down, -a_max, 0.0))
    return Profile(t, s, s_dot, s_ddot, distance, duration, ta, v_max, a_max)


@dataclass(frozen=True, eq=False)
class _SampledPlan:
    """Common base: a motion sampled on a time grid, starting at t = 0.

    Attributes:
        t: (N,) sample times [s], t[0] = 0.
        position: (N, 3) tool-origin position in world [m].
        velocity: (N, 3) velocity [m/s].
        acceleration: (N, 3) acceleration [m/s^2].
    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    def __post_init__(self) -> None:
        for name in ("t", "position", "velocity", "acceleration"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)  # frozen means frozen: no in-place edits of shared arrays
            object.__setattr__(self, name, arr)
        object.__setattr__(
            self, "_stack", np.hstack([self.position, self.velocity, self.acceleration])
        )

    @property
    def duration(self) -> float:
        """Time of the last sample [s]."""
        return float(self.t[-1])

    def sample(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration at time `t` [s] since the segment started.

        Linear interpolation between grid samples. Outside [0, duration] the plan holds its end
        point at rest (velocity and acceleration zero).

        Args:
            t: scalar or (M,) times [s].

        Returns:
            (p, v, a), each (3,) for scalar t or (M, 3).
        """
        if isinstance(t, float | int) and math.isfinite(t):  # the simulator's scalar path
            out = _sample_at(self.t, self._stack, float(t))  # type: ignore[attr-defined]
            return out[:3], out[3:6], out[6:]
        tq = as_float_array(t, "t")
        if not np.all(np.isfinite(tq)):
            raise ConfigurationError(f"t = {t!r} contains NaN or inf; expected finite times")
        flat = np.atleast_1d(tq).ravel()
        k = np.clip(np.searchsorted(self.t, flat, side="right") - 1, 0, len(self.t) - 2)
        span = self.t[k + 1] - self.t[k]
        w = np.clip((flat - self.t[k]) / span, 0.0, 1.0)[:, None]
        out = (1.0 - w) * self._stack[k] + w * self._stack[k + 1]  # type: ignore[attr-defined]
        out[(flat < 0.0) | (flat > self.t[-1]), 3:] = 0.0
        p, v, a = out[:, :3], out[:, 3:6], out[:, 6:]
        return (p[0], v[0], a[0]) if tq.ndim == 0 else (p, v, a)


@dataclass(frozen=True, eq=False)
class Arc:
    """A circular fillet joining two straight segments, tangent to both.

    Attributes:
        center: (3,) centre [m].
        radius: radius [m]; below the requested blend radius when clipped.
        entry: (3,) tangent point on the incoming segment [m].
        exit: (3,) tangent point on the outgoing segment [m].
        tangent_in: (3,) unit direction of the incoming segment.
        normal: (3,) unit vector from `entry` to `center`.
        angle: turning angle between the segments [rad].
        s_start: arc length along the path at `entry` [m].
        s_end: arc length along the path at `exit` [m].
    """

    center: np.ndarray
    radius: float
    entry: np.ndarray
    exit: np.ndarray
    tangent_in: np.ndarray
    normal: np.ndarray
    angle: float
    s_start: float
    s_end: float


def _fillet_path(pts: np.ndarray, blend_radius: float) -> tuple[list, tuple[Arc, ...], float]:
    """Lines and arcs of the filleted polyline: ([(s0, length, p0, u) | Arc], arcs, length)."""
    seg = np.diff(pts, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    if np.any(lengths < _MIN_SEGMENT):
        i = int(np.argmin(lengths))
        raise ConfigurationError(
            f"waypoints {i} and {i + 1} coincide ({pts[i]} vs {pts[i + 1]}, distance "
            f"{lengths[i]:.3e} m); expected consecutive waypoints at least {_MIN_SEGMENT} m apart"
        )
    u = seg / lengths[:, None]
    n = len(lengths)
    d, theta = np.zeros(n + 1), np.zeros(n + 1)  # tangent length and turn angle per vertex
    for i in range(1, n):
        theta[i] = np.arccos(np.clip(u[i - 1] @ u[i], -1.0, 1.0))
        if theta[i] > np.pi - _REVERSAL:
            raise ConfigurationError(
                f"the path reverses at waypoint {i} ({pts[i]}); expected turns below 180 deg"
            )
        if theta[i] > _COLLINEAR:
            # A shared segment is split in half so neighbouring fillets never overlap; the first
            # and last segments carry only one fillet and may be used up entirely.
            avail_in = lengths[i - 1] if i == 1 else lengths[i - 1] / 2
            avail_out = lengths[i] if i == n - 1 else lengths[i] / 2
            d[i] = min(blend_radius * np.tan(theta[i] / 2), avail_in, avail_out)
    pieces: list = []
    arcs: list[Arc] = []
    s = 0.0
    for i in range(n):
        line = max(lengths[i] - d[i] - d[i + 1], 0.0)
        if line > 0.0:
            pieces.append((s, line, pts[i] + d[i] * u[i], u[i]))
            s += line
        if i + 1 < n and d[i + 1] > 0.0:
            th = theta[i + 1]
            rho = d[i + 1] / np.tan(th / 2)
            normal = u[i + 1] - np.cos(th) * u[i]
            normal /= np.linalg.norm(normal)
            entry = pts[i + 1] - d[i + 1] * u[i]
            arc = Arc(entry + rho * normal, rho, entry, pts[i + 1] + d[i + 1] * u[i + 1],
                      u[i], normal, th, s, s + rho * th)  # fmt: skip
            pieces.append(arc)
            arcs.append(arc)
            s += rho * th
    return pieces, tuple(arcs), s


def _evaluate(pieces: list, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Point, unit tangent and curvature vector (towards the centre, 1/m) at arc lengths s."""
    starts = np.array([pc.s_start if isinstance(pc, Arc) else pc[0] for pc in pieces])
    idx = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(pieces) - 1)
    p, tau, kappa = (np.zeros((len(s), 3)) for _ in range(3))
    for j, pc in enumerate(pieces):
        m = idx == j
        if isinstance(pc, Arc):
            phi = (np.clip(s[m], pc.s_start, pc.s_end) - pc.s_start)[:, None] / pc.radius
            c, sn = np.cos(phi), np.sin(phi)
            p[m] = pc.center + pc.radius * (pc.tangent_in * sn - pc.normal * c)
            tau[m] = pc.tangent_in * c + pc.normal * sn
            kappa[m] = (pc.normal * c - pc.tangent_in * sn) / pc.radius
        else:
            s0, length, p0, u = pc
            p[m] = p0 + np.clip(s[m] - s0, 0.0, length)[:, None] * u
            tau[m] = u
    return p, tau, kappa


@dataclass(frozen=True, eq=False)
class PathPlan(_SampledPlan):
    """A filleted polyline traversed with one trapezoidal speed profile.

    Attributes (besides t, position, velocity, acceleration):
        s: (N,) arc length along the path at each sample [m].
        length: total path length [m].
        peak_speed: cruise speed [m/s].
        accel_bound: analytic bound on |acceleration|, hypot(a_t, v_max^2 / r_min) [m/s^2].
        arcs: the fillets, in path order.
    """

    s: np.ndarray
    length: float
    peak_speed: float
    accel_bound: float
    arcs: tuple[Arc, ...]
    _pieces: list = field(repr=False)

    def at_arclength(self, s: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact geometry at arc lengths `s` [m]: point (M,3), unit tangent, curvature vector."""
        s = np.atleast_1d(as_float_array(s, "s"))
        return _evaluate(self._pieces, np.clip(s, 0, self.length))


def blended_path(
    waypoints: np.ndarray,
    *,
    blend_radius: float,
    duration: float,
    accel_time: float | None = None,
    dt: float = DEFAULT_DT,
) -> PathPlan:
    """Polyline through 3-D waypoints with circular-arc corners, one trapezoid along its length.

    Args:
        waypoints: (K, 3) points [m], K >= 2, consecutive ones distinct, no 180 deg reversals.
        blend_radius: fillet radius [m] > 0; reduced where the tangent length would exceed half a
            shared segment (or the whole first/last segment).
        duration: total time [s].
        accel_time: ramp time [s] (see `trapezoid_profile`).
        dt: sampling step [s].

    Returns:
        The plan; velocity continuous, |acceleration| <= plan.accel_bound.

    Raises:
        ConfigurationError: bad shapes, NaN, coincident waypoints, reversals or bad times.
    """
    pts = as_array(waypoints, "waypoints", (None, 3))
    if len(pts) < 2:
        raise ConfigurationError(f"waypoints has {len(pts)} point(s); expected at least 2")
    radius = positive_scalar(blend_radius, "blend_radius")
    pieces, arcs, length = _fillet_path(pts, radius)
    prof = trapezoid_profile(length, duration, accel_time=accel_time, dt=dt)
    p, tau, kappa = _evaluate(pieces, prof.s)
    p[0], p[-1] = pts[0], pts[-1]  # exact end points, free of accumulated rounding
    v = prof.s_dot[:, None] * tau
    a = prof.s_ddot[:, None] * tau + (prof.s_dot**2)[:, None] * kappa
    r_min = min((arc.radius for arc in arcs), default=np.inf)
    bound = float(np.hypot(prof.peak_accel, prof.peak_speed**2 / r_min))
    return PathPlan(prof.t, p, v, a, prof.s, length, prof.peak_speed, bound, arcs, pieces)


def straight_line(
    start: np.ndarray,
    end: np.ndarray,
    duration: float,
    *,
    accel_time: float | None = None,
    dt: float = DEFAULT_DT,
) -> PathPlan:
    """Straight segment from `start` to `end` [m] ((3,) each) with a trapezoid in `duration` [s]."""
    pts = np.vstack([as_vector(start, "start", 3), as_vector(end, "end", 3)])
    # Two waypoints have no corner, so the blend radius is irrelevant.
    return blended_path(pts, blend_radius=1.0, duration=duration, accel_time=accel_time, dt=dt)


def approach_plan(
    x_start: np.ndarray,
    surface_z: float,
    *,
    standoff: float = 0.0,
    duration: float = APPROACH_DURATION,
    accel_time: float | None = None,
    dt: float = DEFAULT_DT,
) -> PathPlan:
    """Straight descent along world -Z from `x_start` (3,) [m], stopping at rest at
    z = surface_z + standoff [m] with x, y unchanged; the controller then presses."""
    x0 = as_vector(x_start, "x_start", 3)
    z_end = finite_scalar(surface_z, "surface_z") + finite_scalar(standoff, "standoff", minimum=0.0)
    if x0[2] <= z_end:
        raise ConfigurationError(
            f"x_start z = {x0[2]} m is not above the stop height {z_end} m (surface_z + "
            "standoff); expected the approach to move down along world -Z"
        )
    end = x0.copy()
    end[2] = z_end
    return straight_line(x0, end, duration, accel_time=accel_time, dt=dt)


def insertion_plan(
    start: np.ndarray,
    depth: float,
    *,
    duration: float = INSERTION_DURATION,
    accel_time: float | None = None,
    dt: float = DEFAULT_DT,
) -> PathPlan:
    """Straight move from `start` (3,) [m] by `depth` [m] > 0 along world -Z in `duration` [s]."""
    x0 = as_vector(start, "start", 3)
    end = x0 - np.array([0.0, 0.0, positive_scalar(depth, "depth")])
    return straight_line(x0, end, duration, accel_time=accel_time, dt=dt)


@dataclass(frozen=True, eq=False)
class SpiralPlan(_SampledPlan):
    """An Archimedean spiral r = pitch * phi / (2 pi) in the world XY plane.

    Attributes (besides t, position, velocity, acceleration):
        center: (3,) spiral centre [m]; every point has z = center[2].
        pitch: radial distance between turns [m].
        max_radius: radius at which the spiral ends [m].
        speed: tangential cruise speed [m/s].
        start_radius: radius at which the spiral starts [m].
    """

    center: np.ndarray
    pitch: float
    max_radius: float
    speed: float
    start_radius: float

    def exhausted(self, t: float) -> bool:
        """True once the whole spiral has been searched (t >= duration [s]); `sample` then
        returns the last point at rest."""
        return float(t) >= self.duration


def _spiral_length(phi: np.ndarray | float, b: float) -> np.ndarray:
    """Arc length of r = b phi from phi = 0 [m]."""
    phi = np.asarray(phi, dtype=float)
    return 0.5 * b * (phi * np.sqrt(1.0 + phi**2) + np.arcsinh(phi))


def _spiral_angle(length: np.ndarray, b: float) -> np.ndarray:
    """Invert `_spiral_length` by Newton's method."""
    # L(phi) >= b phi^2 / 2, so this start lies right of the root; L is convex and increasing,
    # so Newton then converges monotonically without overshooting.
    phi = np.sqrt(2.0 * length / b)
    for _ in range(60):
        f = _spiral_length(phi, b) - length
        phi = phi - f / (b * np.sqrt(1.0 + phi**2))
        if np.max(np.abs(f)) < 1e-14:
            break
    return phi


def spiral_search(
    center: np.ndarray,
    *,
    pitch: float = SPIRAL_PITCH,
    max_radius: float | None = None,
    speed: float = SPIRAL_SPEED,
    dt: float = DEFAULT_DT,
    start_radius: float = 0.0,
    ramp_time: float = SPIRAL_RAMP_TIME,
) -> SpiralPlan:
    """Counter-clockwise (about world +Z) spiral search at constant tangential speed.

    Args:
        center: (3,) centre (nominal hole position at plate height) [m].
        pitch: radial distance between turns [m] > 0; every point of the covered disc lies within
            pitch/2 of the path, so choose pitch <= capture range.
        max_radius: final radius [m]; default SEARCH_RADIUS + pitch/2, which keeps the whole
            disc through the corners of the +-5 mm square within pitch/2 of the path.
        speed: tangential speed [m/s] > 0.
        dt: sampling step [s].
        start_radius: radius where the spiral starts [m], 0 <= start_radius < max_radius.
        ramp_time: time to ramp the speed from rest and back to rest at the end [s]; shortened
            (triangular speed) if the spiral is shorter than speed * ramp_time.

    Returns:
        The plan; duration = length / speed + ramp_time.

    Raises:
        ConfigurationError: a value is non-finite or out of range.
    """
    c = as_vector(center, "center", 3)
    pitch = positive_scalar(pitch, "pitch")
    r_max = positive_scalar(SEARCH_RADIUS + pitch / 2 if max_radius is None else max_radius,
                            "max_radius")  # fmt: skip
    speed = positive_scalar(speed, "speed")
    ramp_time = positive_scalar(ramp_time, "ramp_time")
    r0 = finite_scalar(start_radius, "start_radius", minimum=0.0)
    if r0 >= r_max:
        raise ConfigurationError(
            f"start_radius = {r0} m is not below max_radius = {r_max} m; expected r0 < max_radius"
        )
    b = pitch / (2.0 * np.pi)
    l0 = float(_spiral_length(r0 / b, b))
    total = float(_spiral_length(r_max / b, b)) - l0
    ta = min(ramp_time, total / speed)
    prof = trapezoid_profile(total, total / speed + ta, accel_time=ta, dt=dt)
    phi = np.minimum(_spiral_angle(l0 + prof.s, b), r_max / b)
    cs, sn = np.cos(phi), np.sin(phi)
    zero = np.zeros_like(phi)
    p = c + b * np.column_stack([phi * cs, phi * sn, zero])
    dp = b * np.column_stack([cs - phi * sn, sn + phi * cs, zero])  # d p / d phi
    ddp = b * np.column_stack([-2 * sn - phi * cs, 2 * cs - phi * sn, zero])
    g = b * np.sqrt(1.0 + phi**2)  # |d p / d phi| = d s / d phi
    phi_dot = prof.s_dot / g
    phi_ddot = (prof.s_ddot - b * phi / np.sqrt(1.0 + phi**2) * phi_dot**2) / g
    v = dp * phi_dot[:, None]
    a = ddp * (phi_dot**2)[:, None] + dp * phi_ddot[:, None]
    return SpiralPlan(prof.t, p, v, a, c, pitch, r_max, speed, r0)


def spiral_coverage_gap(
    plan: SpiralPlan, radius: float, *, grid_step: float | None = None
) -> float:
    """Largest distance [m] from a point of the disc of `radius` [m] about plan.center (in the
    XY plane) to the path, on a grid of `grid_step` [m] (default radius/200) plus the rim."""
    radius = positive_scalar(radius, "radius")
    step = positive_scalar(radius / 200 if grid_step is None else grid_step, "grid_step")
    xy = plan.position[:, :2] - plan.center[:2]
    # Grid samples can be speed*dt apart; resample the polyline far below the grid step so the
    # distance to the sampled points equals the distance to the path to within step/8.
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    sq = np.linspace(0.0, cum[-1], int(np.ceil(cum[-1] / (step / 4))) + 2)
    dense = np.column_stack([np.interp(sq, cum, xy[:, 0]), np.interp(sq, cum, xy[:, 1])])
    g = np.arange(-radius, radius + step / 2, step)
    gx, gy = (m.ravel() for m in np.meshgrid(g, g))
    inside = gx**2 + gy**2 <= radius**2
    ang = np.linspace(0.0, 2 * np.pi, int(np.ceil(2 * np.pi * radius / step)), endpoint=False)
    query = np.vstack([np.column_stack([gx[inside], gy[inside]]),
                       radius * np.column_stack([np.cos(ang), np.sin(ang)])])  # fmt: skip
    dist, _ = cKDTree(dense).query(query)
    return float(dist.max())
