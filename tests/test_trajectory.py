"""Tests for spacepeg.trajectory: trapezoid, blended path, approach, spiral search, insertion."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from spacepeg.errors import ConfigurationError
from spacepeg.task import TaskSettings
from spacepeg.trajectory import (
    PathPlan,
    Plan,
    SpiralPlan,
    approach_plan,
    blended_path,
    insertion_plan,
    spiral_coverage_gap,
    spiral_search,
    straight_line,
    trapezoid_profile,
)

# Section 5 of the paper, restated here so the tests do not depend on the module's constants.
X_INI = np.array([0.0520, 0.8051, 0.6197])
SURFACE_Z = 0.4897
DEPTH = 0.020
CAPTURE_RANGE = 3.2e-3
PAPER_T = 10.0
MARGIN = 1.0  # reserved for the force build-up to 30 N and hole detection
SEARCH_DISC = 5e-3 * 2**0.5  # through the corners of the paper's +-5 mm square

WAYPOINTS = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.1, 0.1, 0.05], [0.2, 0.1, 0.05]])


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle [rad] between row vectors, robust near 0."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    cross = np.linalg.norm(np.cross(a, b), axis=1)
    return np.arctan2(cross, np.sum(a * b, axis=1))


def _derivative_mismatch(t, x, dx, keep):
    """Max |central difference of x - dx| over the interior samples selected by `keep`."""
    h = t[2:] - t[:-2]
    fd = (x[2:] - x[:-2]) / (h[:, None] if x.ndim == 2 else h)
    return np.max(np.abs(fd - dx[1:-1])[keep[1:-1]])


# ----------------------------------------------------------------------------- trapezoid
def test_trapezoid_boundary_values_and_grid():
    prof = trapezoid_profile(0.15, 10.0, accel_time=1.0, dt=0.01)
    assert len(prof.t) == 1001 and prof.t[0] == 0.0 and prof.t[-1] == 10.0
    assert prof.s[0] == 0.0 and prof.s[-1] == pytest.approx(0.15, abs=1e-15)
    assert prof.s_dot[0] == 0.0 and prof.s_dot[-1] == 0.0
    assert prof.peak_speed == pytest.approx(0.15 / 9.0)
    assert prof.peak_accel == pytest.approx(0.15 / 9.0)
    assert np.all(np.diff(prof.s) >= 0)


def test_trapezoid_continuous_and_bounded():
    prof = trapezoid_profile(0.13, 2.5, dt=0.01)
    a_max = prof.peak_accel
    assert np.max(np.abs(np.diff(prof.s_dot))) <= a_max * 0.01 * (1 + 1e-9)
    assert np.max(np.abs(prof.s_ddot)) <= a_max * (1 + 1e-12)
    assert np.max(prof.s_dot) == pytest.approx(prof.peak_speed)
    # The derivatives really are derivatives (away from the two switching instants).
    ta, T = prof.accel_time, prof.duration
    keep = (np.abs(prof.t - ta) > 0.02) & (np.abs(prof.t - (T - ta)) > 0.02)
    assert _derivative_mismatch(prof.t, prof.s, prof.s_dot, keep) < 1e-10
    assert _derivative_mismatch(prof.t, prof.s_dot, prof.s_ddot, keep) < 1e-10


def test_trapezoid_triangular_case():
    prof = trapezoid_profile(0.02, 2.0, accel_time=1.0)
    assert prof.peak_speed == pytest.approx(2 * 0.02 / 2.0)
    # No cruise: the speed peaks at the midpoint only, the acceleration is never zero elsewhere.
    assert np.argmax(prof.s_dot) == len(prof.t) // 2
    assert np.count_nonzero(prof.s_ddot == 0.0) <= 1
    assert prof.s[-1] == pytest.approx(0.02) and prof.s_dot[-1] == 0.0
    # Short durations default to the triangular profile.
    short = trapezoid_profile(0.01, 0.6)
    assert short.accel_time == pytest.approx(0.3)


def test_trapezoid_zero_distance_and_ragged_grid():
    still = trapezoid_profile(0.0, 1.0)
    assert np.all(still.s == 0) and np.all(still.s_dot == 0)
    ragged = trapezoid_profile(0.01, 0.105, dt=0.01)
    assert ragged.t[-1] == 0.105 and len(ragged.t) == 12
    assert ragged.s[-1] == pytest.approx(0.01)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"distance": 0.1, "duration": -1.0},
        {"distance": 0.1, "duration": 0.0},
        {"distance": 0.1, "duration": np.nan},
        {"distance": -0.1, "duration": 1.0},
        {"distance": np.nan, "duration": 1.0},
        {"distance": 0.1, "duration": 1.0, "accel_time": 0.6},
        {"distance": 0.1, "duration": 1.0, "accel_time": 0.0},
        {"distance": 0.1, "duration": 1.0, "dt": 0.0},
    ],
)
def test_trapezoid_rejects_bad_input(kwargs):
    with pytest.raises(ConfigurationError):
        trapezoid_profile(**kwargs)


# ----------------------------------------------------------------------------- blended path
@pytest.fixture(scope="module")
def path() -> PathPlan:
    return blended_path(WAYPOINTS, blend_radius=0.02, duration=10.0)


def test_blended_path_endpoints_exact(path):
    np.testing.assert_array_equal(path.position[0], WAYPOINTS[0])
    np.testing.assert_array_equal(path.position[-1], WAYPOINTS[-1])
    np.testing.assert_array_equal(path.velocity[[0, -1]], 0.0)
    assert path.duration == 10.0


def test_blended_path_length_matches_fillet_geometry(path):
    seg = np.diff(WAYPOINTS, axis=0)
    u = seg / np.linalg.norm(seg, axis=1)[:, None]
    theta = np.arccos(np.sum(u[:-1] * u[1:], axis=1))
    r = 0.02
    expected = np.linalg.norm(seg, axis=1).sum() - np.sum(2 * r * np.tan(theta / 2) - r * theta)
    assert path.length == pytest.approx(expected, rel=1e-12)
    assert path.s[-1] == pytest.approx(expected, rel=1e-12)


def test_blended_path_velocity_continuous_acceleration_bounded(path):
    prof = trapezoid_profile(path.length, 10.0)
    bound = np.hypot(prof.peak_accel, prof.peak_speed**2 / 0.02)
    assert path.accel_bound == pytest.approx(bound)
    dv = np.linalg.norm(np.diff(path.velocity, axis=0), axis=1)
    assert dv.max() <= bound * 0.01 * (1 + 1e-6)
    assert np.linalg.norm(path.acceleration, axis=1).max() <= bound * (1 + 1e-9)
    speed = np.linalg.norm(path.velocity, axis=1)
    np.testing.assert_allclose(speed, prof.s_dot, atol=1e-15)


def test_blended_path_derivatives_consistent():
    fine = blended_path(WAYPOINTS, blend_radius=0.02, duration=10.0, dt=1e-3)
    ta, T = 0.5, 10.0
    keep = (np.abs(fine.t - ta) > 3e-3) & (np.abs(fine.t - (T - ta)) > 3e-3)
    for arc in fine.arcs:  # curvature switches on/off at the arc ends
        keep &= (np.abs(fine.s - arc.s_start) > 1e-4) & (np.abs(fine.s - arc.s_end) > 1e-4)
    assert _derivative_mismatch(fine.t, fine.position, fine.velocity, keep) < 1e-7
    assert _derivative_mismatch(fine.t, fine.velocity, fine.acceleration, keep) < 1e-5


def test_blended_path_arcs_tangent_to_segments(path):
    seg = np.diff(WAYPOINTS, axis=0)
    u = seg / np.linalg.norm(seg, axis=1)[:, None]
    assert len(path.arcs) == 2
    for i, arc in enumerate(path.arcs):
        u_in, u_out, corner = u[i], u[i + 1], WAYPOINTS[i + 1]
        # Tangent points lie on the segments, the radius there is perpendicular to the segment.
        assert _angle(corner - arc.entry, u_in)[0] < 1e-9
        assert _angle(arc.exit - corner, u_out)[0] < 1e-9
        for point, direction in ((arc.entry, u_in), (arc.exit, u_out)):
            assert np.linalg.norm(point - arc.center) == pytest.approx(0.02, rel=1e-12)
            assert abs((point - arc.center) @ direction) < 1e-12
        # The path's direction of motion at arc entry/exit equals the segment direction.
        p, tau, _ = path.at_arclength([arc.s_start, arc.s_end])
        np.testing.assert_allclose(p, [arc.entry, arc.exit], atol=1e-12)
        assert _angle(tau[0], u_in)[0] < 1e-6 and _angle(tau[1], u_out)[0] < 1e-6
        # ... and so does the sampled velocity on the straight parts next to the arc.
        before = (path.s > arc.s_start - 0.01) & (path.s < arc.s_start) & (path.s > 0)
        after = (path.s > arc.s_end) & (path.s < arc.s_end + 0.01)
        assert before.any() and after.any()
        assert _angle(path.velocity[before], u_in).max() < 1e-6
        assert _angle(path.velocity[after], u_out).max() < 1e-6


def test_blended_path_arc_points_on_circle(path):
    for i, arc in enumerate(path.arcs):
        on = (path.s >= arc.s_start) & (path.s <= arc.s_end)
        assert on.sum() > 5
        rel = path.position[on] - arc.center
        np.testing.assert_allclose(np.linalg.norm(rel, axis=1), 0.02, rtol=1e-10)
        # In the plane of the two segments, with velocity perpendicular to the radius.
        normal = np.cross(WAYPOINTS[i + 1] - WAYPOINTS[i], WAYPOINTS[i + 2] - WAYPOINTS[i + 1])
        assert np.max(np.abs(rel @ normal)) < 1e-12
        assert np.max(np.abs(np.sum(rel * path.velocity[on], axis=1))) < 1e-12


def test_blended_path_clips_overlapping_fillets():
    pts = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.1, 0.01, 0.0], [0.2, 0.01, 0.0]])
    plan = blended_path(pts, blend_radius=0.02, duration=5.0)
    a0, a1 = plan.arcs
    assert a0.radius == pytest.approx(0.005) and a1.radius == pytest.approx(0.005)
    assert a0.s_end <= a1.s_start + 1e-12
    np.testing.assert_allclose(a0.exit, a1.entry, atol=1e-12)  # both use half the short segment
    dv = np.linalg.norm(np.diff(plan.velocity, axis=0), axis=1)
    prof = trapezoid_profile(plan.length, 5.0)
    assert plan.accel_bound == pytest.approx(np.hypot(prof.peak_accel, prof.peak_speed**2 / 0.005))
    assert dv.max() <= plan.accel_bound * 0.01 * (1 + 1e-6)


def test_collinear_waypoints_need_no_fillet():
    pts = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.1, 0.0, 0.0]])
    plan = blended_path(pts, blend_radius=0.01, duration=2.0)
    assert plan.arcs == () and plan.length == pytest.approx(0.1)
    assert np.max(np.abs(plan.position[:, 1:])) == 0.0


def test_straight_line():
    plan = straight_line([0.0, 0.0, 0.0], [0.03, 0.04, 0.0], 2.0)
    direction = np.array([0.6, 0.8, 0.0])
    moving = np.linalg.norm(plan.velocity, axis=1) > 0
    assert _angle(plan.velocity[moving], direction).max() < 1e-12
    np.testing.assert_array_equal(plan.position[-1], [0.03, 0.04, 0.0])


@pytest.mark.parametrize(
    "waypoints",
    [
        [[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0]],
        [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.1, 0.0, 0.0]],  # coincident
        [[0.0, 0.0, 0.0]],  # a single point
        [[0.0, 0.0], [1.0, 0.0]],  # 2-D
        [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.0, 0.0]],  # 180 deg reversal
    ],
)
def test_blended_path_rejects_bad_waypoints(waypoints):
    with pytest.raises(ConfigurationError):
        blended_path(waypoints, blend_radius=0.01, duration=1.0)


def test_blended_path_rejects_bad_radius_and_duration():
    with pytest.raises(ConfigurationError, match="blend_radius"):
        blended_path(WAYPOINTS, blend_radius=0.0, duration=1.0)
    with pytest.raises(ConfigurationError, match="duration"):
        blended_path(WAYPOINTS, blend_radius=0.01, duration=-1.0)
    with pytest.raises(ConfigurationError, match="coincide"):
        straight_line(X_INI, X_INI, 1.0)


# ----------------------------------------------------------------------------- approach, insertion
def test_approach_ends_at_surface_at_rest():
    plan = approach_plan(X_INI, SURFACE_Z)
    assert plan.position[-1, 2] == SURFACE_Z
    np.testing.assert_array_equal(plan.velocity[-1], 0.0)
    np.testing.assert_array_equal(plan.position[:, :2], np.tile(X_INI[:2], (len(plan.t), 1)))
    assert np.all(np.diff(plan.position[:, 2]) <= 0)  # only ever moves down
    assert plan.length == pytest.approx(0.130)
    stop = approach_plan(X_INI, SURFACE_Z, standoff=0.002)
    assert stop.position[-1, 2] == pytest.approx(SURFACE_Z + 0.002)
    with pytest.raises(ConfigurationError, match="above"):
        approach_plan(X_INI, X_INI[2] + 0.01)


def test_insertion_moves_depth_along_minus_z():
    start = np.array([0.0540, 0.8031, SURFACE_Z])
    plan = insertion_plan(start, DEPTH)
    np.testing.assert_allclose(plan.position[-1], start - [0, 0, DEPTH], atol=1e-15)
    np.testing.assert_array_equal(plan.position[:, :2], np.tile(start[:2], (len(plan.t), 1)))
    assert np.all(plan.velocity[:, 2] <= 0) and plan.velocity[-1, 2] == 0.0
    with pytest.raises(ConfigurationError, match="depth"):
        insertion_plan(start, -DEPTH)


# ----------------------------------------------------------------------------- spiral
@pytest.fixture(scope="module")
def spiral() -> SpiralPlan:
    return spiral_search(np.array([X_INI[0], X_INI[1], SURFACE_Z]))


def test_spiral_defaults_cover_the_uncertainty_disc(spiral):
    assert spiral.pitch <= CAPTURE_RANGE
    assert spiral.max_radius >= SEARCH_DISC + spiral.pitch / 2
    end = np.linalg.norm(spiral.position[-1, :2] - spiral.center[:2])
    assert end == pytest.approx(spiral.max_radius, rel=1e-12)
    np.testing.assert_allclose(spiral.position[0], spiral.center, atol=1e-15)


def test_spiral_coverage_gap_below_half_capture_range(spiral):
    gap = spiral_coverage_gap(spiral, SEARCH_DISC)
    print(f"\nspiral coverage gap over the 7.07 mm disc: {gap * 1e3:.3f} mm (limit 1.6 mm)")
    assert gap < CAPTURE_RANGE / 2
    assert gap <= spiral.pitch / 2 * 1.01  # the Archimedean spiral's theoretical bound
    assert gap > spiral.pitch / 2 * 0.9  # and the estimate is not trivially small


def test_spiral_coverage_gap_detects_holes():
    centre = np.zeros(3)
    too_wide = spiral_search(centre, pitch=4e-3)
    assert spiral_coverage_gap(too_wide, SEARCH_DISC) > CAPTURE_RANGE / 2
    too_small = spiral_search(centre, max_radius=3e-3)
    assert spiral_coverage_gap(too_small, SEARCH_DISC) > 1.5e-3


def test_spiral_is_archimedean_in_plane(spiral):
    rel = spiral.position - spiral.center
    assert np.max(np.abs(rel[:, 2])) == 0.0
    assert np.max(np.abs(spiral.velocity[:, 2])) == 0.0
    assert np.max(np.abs(spiral.acceleration[:, 2])) == 0.0
    phi = np.unwrap(np.arctan2(rel[1:, 1], rel[1:, 0]))  # skip the centre (angle undefined)
    r = np.linalg.norm(rel[1:, :2], axis=1)
    np.testing.assert_allclose(r, spiral.pitch * (phi - phi[0]) / (2 * np.pi) + r[0], atol=1e-9)
    assert np.all(np.diff(phi) > 0)  # counter-clockwise about +Z


def test_spiral_velocity_continuous_from_rest_and_constant_speed(spiral):
    np.testing.assert_array_equal(spiral.velocity[0], 0.0)
    dv = np.linalg.norm(np.diff(spiral.velocity, axis=0), axis=1)
    a_peak = np.linalg.norm(spiral.acceleration, axis=1).max()
    assert dv.max() <= 1.05 * a_peak * 0.01 and dv.max() < 0.2 * spiral.speed
    speed = np.linalg.norm(spiral.velocity, axis=1)
    cruise = (spiral.t >= 0.2) & (spiral.t <= spiral.duration - 0.2)
    np.testing.assert_allclose(speed[cruise], spiral.speed, rtol=1e-9)
    assert speed.max() <= spiral.speed * (1 + 1e-9)
    assert 7.0 <= spiral.duration <= 8.0  # 87.8 mm at 12 mm/s to the square's corners


def test_spiral_derivatives_consistent():
    fine = spiral_search(np.zeros(3), dt=1e-3)
    # Skip the speed-ramp switches and the ragged last grid step (one-sided differences there).
    keep = fine.t < fine.duration - 3e-3
    for t_switch in (0.2, fine.duration - 0.2):
        keep &= np.abs(fine.t - t_switch) > 3e-3
    # Central differences err by dt^2/6 |jerk|, up to ~6e-7 m/s near the tightly curved centre.
    assert _derivative_mismatch(fine.t, fine.position, fine.velocity, keep) < 2e-6
    assert _derivative_mismatch(fine.t, fine.velocity, fine.acceleration, keep) < 1e-4


def test_spiral_exhausted_and_sample_after_end(spiral):
    T = spiral.duration
    assert not spiral.exhausted(0.0) and not spiral.exhausted(T - 0.01)
    assert spiral.exhausted(T + 0.01)
    p, v, a = spiral.sample(T + 1.0)
    np.testing.assert_array_equal(p, spiral.position[-1])
    np.testing.assert_array_equal(v, 0.0)
    np.testing.assert_array_equal(a, 0.0)


def test_spiral_start_radius():
    plan = spiral_search(np.zeros(3), start_radius=2e-3)
    assert np.linalg.norm(plan.position[0, :2]) == pytest.approx(2e-3)
    np.testing.assert_array_equal(plan.velocity[0], 0.0)
    assert plan.duration < spiral_search(np.zeros(3)).duration


@pytest.mark.parametrize(
    "kwargs",
    [
        {"pitch": 0.0},
        {"pitch": -1e-3},
        {"speed": 0.0},
        {"max_radius": np.nan},
        {"start_radius": 9e-3},
        {"start_radius": -1e-3},
        {"ramp_time": 0.0},
    ],
)
def test_spiral_rejects_bad_input(kwargs):
    with pytest.raises(ConfigurationError):
        spiral_search(np.zeros(3), **kwargs)
    with pytest.raises(ConfigurationError, match="center"):
        spiral_search([0.0, np.nan, 0.0])


# ----------------------------------------------------------------------------- plan interface
def test_plans_share_the_sampling_interface(path, spiral):
    for plan in (path, spiral, approach_plan(X_INI, SURFACE_Z)):
        assert isinstance(plan, Plan)
        k = 37
        p, v, a = plan.sample(plan.t[k])
        np.testing.assert_allclose(p, plan.position[k], atol=1e-15)
        np.testing.assert_allclose(v, plan.velocity[k], atol=1e-15)
        np.testing.assert_allclose(a, plan.acceleration[k], atol=1e-15)
        mid = 0.5 * (plan.t[k] + plan.t[k + 1])
        p, _, _ = plan.sample(mid)
        np.testing.assert_allclose(p, 0.5 * (plan.position[k] + plan.position[k + 1]), atol=1e-15)
        p, v, a = plan.sample(-1.0)
        np.testing.assert_array_equal(p, plan.position[0])
        np.testing.assert_array_equal(v, 0.0)
        ps, vs, acc = plan.sample(np.array([0.0, 0.5, 1.0]))
        assert ps.shape == vs.shape == acc.shape == (3, 3)
        # the scalar fast path gives the vector path's values, bit for bit, in and outside
        times = np.concatenate([[-0.5, 0.0], np.linspace(0.0, plan.duration, 97), [1e3]])
        batch = plan.sample(times)
        for i, t in enumerate(times):
            for one, many in zip(plan.sample(float(t)), batch, strict=True):
                np.testing.assert_array_equal(one, many[i])
    with pytest.raises(ConfigurationError):
        path.sample(np.nan)


def test_plans_are_frozen(path):
    with pytest.raises(dataclasses.FrozenInstanceError):
        path.length = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        path.position[0, 0] = 1.0


# ----------------------------------------------------------------------------- time budget
def test_default_sequence_time_budget_reaches_the_corners():
    approach = approach_plan(X_INI, SURFACE_Z)
    # Worst case: the hole sits at a corner of the square and the spiral runs to exhaustion;
    # that no longer fits the paper's T (docs/paper-deviations.md), but the time limit holds it
    search = spiral_search(approach.position[-1])
    insertion = insertion_plan(search.position[-1], DEPTH)
    total = approach.duration + search.duration + insertion.duration
    print(
        f"\ntime budget: approach {approach.duration:.2f} s + spiral {search.duration:.2f} s + "
        f"insertion {insertion.duration:.2f} s = {total:.2f} s"
    )
    assert total > PAPER_T - MARGIN
    assert total + MARGIN <= TaskSettings().time_limit
    corner = np.array([5e-3, -5e-3])
    ends = search.position[:, :2] - search.center[:2]
    assert np.min(np.linalg.norm(ends - corner, axis=1)) < search.pitch / 2 + 1e-4
    assert approach.length + DEPTH == pytest.approx(0.150)  # the paper's 150 mm stroke
