"""Tests for spacepeg.contact: Hertz law, Hunt-Crossley restitution, hole geometry, wrenches."""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_oracle import fast_overlaps, overlaps
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import spacepeg.contact as contact_module
from spacepeg.contact import (
    ALUMINIUM_6061,
    KINDS,
    STEEL,
    ContactState,
    Environment,
    HoleGeometry,
    Material,
    PegGeometry,
    contact,
    damping_from_restitution,
    effective_modulus,
    hertz_penetration,
    hertz_stiffness,
    hunt_crossley_force,
    restitution_from_damping,
)
from spacepeg.errors import ConfigurationError

ENV = Environment.default()
S = ENV.hole.surface_z
RHO = ENV.peg.edge_radius
RE = ENV.hole.edge_radius
DOWN = np.diag([1.0, -1.0, -1.0])  # tool z along world -Z, tool x along world +X
ZERO = np.zeros(3)
K_PLANE = hertz_stiffness(STEEL, ALUMINIUM_6061, RHO)  # one rim sphere on the flat top


def ry(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def tilted(beta: float) -> np.ndarray:
    """Tool z = (sin beta, 0, -cos beta): the tip leans toward +X."""
    return ry(-beta) @ DOWN


def state(pos, rot=DOWN, v=ZERO, w=ZERO, env=ENV) -> ContactState:
    return contact(env, rot, np.asarray(pos, float), v, w)


def press(xy, force, rot=DOWN, env=ENV) -> tuple[float, ContactState]:
    """Tip height at which the static normal forces sum to `force` [N], and that state."""
    x, y = xy

    def excess(z: float) -> float:
        return state([x, y, z], rot, env=env).normal_force_total - force

    z = brentq(excess, env.hole.surface_z - 4e-3, env.hole.surface_z + 2e-3, xtol=1e-15)
    return z, state([x, y, z], rot, env=env)


def rim_centre(rot, pos, i, env=ENV) -> np.ndarray:
    """Centre of rim sphere i, computed here from the documented geometry."""
    th = 2 * math.pi * i / env.n_rim
    rc = env.peg.radius - env.peg.edge_radius
    return pos + rot @ np.array([rc * math.cos(th), rc * math.sin(th), -env.peg.edge_radius])


# --- Hertz law -------------------------------------------------------------------------------


def test_defaults_are_the_documented_values():
    peg, hole = ENV.peg, ENV.hole
    assert (peg.radius, peg.length, peg.edge_radius) == (0.020, 0.092, 1e-3)
    assert (hole.clearance, hole.chamfer, hole.thickness, hole.plate_half_size) == (
        0.2e-3, 3e-3, 0.030, 0.060,
    )  # fmt: skip
    assert hole.radius == pytest.approx(0.0202, abs=1e-15)
    assert hole.destination_z == pytest.approx(0.4697, abs=1e-12)
    assert hole.capture_range == pytest.approx(3.2e-3, abs=1e-15)
    assert (ENV.friction, ENV.friction_velocity, ENV.restitution) == (0.2, 1e-3, 0.8)
    assert 0.08 <= ENV.damping <= 0.32  # Hunt & Crossley's measured range for metals [s/m]
    e_star = 1 / ((1 - 0.3**2) / 200e9 + (1 - 0.33**2) / 69e9)
    assert effective_modulus(STEEL, ALUMINIUM_6061) == pytest.approx(e_star, rel=1e-12)


@pytest.mark.parametrize("force", [1.0, 30.0, 300.0])
def test_hertz_penetration_matches_textbook_formula(force):
    e_star = effective_modulus(STEEL, ALUMINIUM_6061)
    # Johnson, Contact Mechanics, ch. 4: delta = (9 F^2 / (16 R E*^2))^(1/3), from E* directly
    textbook = (9 * force**2 / (16 * RHO * e_star**2)) ** (1 / 3)
    assert hertz_penetration(force, K_PLANE) == pytest.approx(textbook, rel=1e-12)
    # a concave partner (a bore) conforms: R_eff and K grow
    assert hertz_stiffness(STEEL, ALUMINIUM_6061, RHO, -0.02) > K_PLANE


@pytest.mark.parametrize("force", [2.0, 30.0, 200.0])
def test_single_rim_sphere_static_penetration_is_hertzian(force):
    rot = tilted(math.radians(5.0))  # rim sphere 12 (at -X) is lowest, its neighbours 0.1 mm up
    x = -0.035  # well on the flat top, far from the hole
    z, st = press((x, 0.0), force, rot)
    assert st.kinds == ("rim-plane",)
    centre = rim_centre(rot, np.array([x, 0.0, z]), ENV.n_rim // 2)
    delta = S - (centre[2] - RHO)  # geometric overlap of that sphere with the plane
    assert st.depths[0] == pytest.approx(delta, rel=1e-9)
    assert delta == pytest.approx(hertz_penetration(force, K_PLANE), rel=0.01)
    np.testing.assert_allclose(st.normals[0], [0, 0, 1], atol=1e-12)
    # the point is midway through the overlap, below the sphere centre
    np.testing.assert_allclose(st.points[0], [*centre[:2], S - delta / 2], rtol=0, atol=1e-12)
    np.testing.assert_allclose(st.wrench[:3], [0, 0, force], atol=1e-9 * force)


def test_normal_force_derivative_is_one_and_a_half_k_sqrt_delta():
    rot, x = tilted(math.radians(5.0)), -0.035
    z0, st = press((x, 0.0), 30.0, rot)
    delta, h = st.depths[0], 1e-3 * st.depths[0]
    f_lo, f_hi = (state([x, 0.0, z0 + dz], rot).normal_forces[0] for dz in (h, -h))
    assert (f_hi - f_lo) / (2 * h) == pytest.approx(1.5 * K_PLANE * math.sqrt(delta), rel=1e-5)


def test_bore_and_edge_stiffness_and_finite_differences():
    # a vertical peg pushed 1 um past the clearance touches the bore with rim sphere 0 and the
    # entry edge with edge point 0, both 1 um deep; every point has the fillet's K on a plane
    # (the contact is then conservative: contact.py)
    delta = 1e-6
    ck = 4 / 3 * effective_modulus(STEEL, ALUMINIUM_6061)
    k_bore = k_edge = ck * RHO**0.5
    pos = np.array([ENV.hole.clearance + delta, 0.0, S - 0.010])
    st = state(pos)
    assert st.kinds == ("rim-bore", "edge-side")
    np.testing.assert_allclose(st.depths, delta, rtol=1e-6)
    k = np.array([k_bore, k_edge])
    np.testing.assert_allclose(st.normal_forces, k * delta**1.5, rtol=1e-5)
    step = np.array([1e-9, 0.0, 0.0])
    lo, hi = state(pos - step), state(pos + step)
    np.testing.assert_allclose(
        (hi.normal_forces - lo.normal_forces) / (2 * step[0]),
        1.5 * k * math.sqrt(delta),
        rtol=1e-4,
    )
    # the torque responds through the lever arms (the contact points move by only step / 2)
    arm = st.points - pos
    dforce = (hi.forces - lo.forces) / (2 * step[0])
    np.testing.assert_allclose(
        (hi.wrench[3:] - lo.wrench[3:]) / (2 * step[0]),
        np.cross(arm, dforce).sum(axis=0),
        rtol=1e-3,
    )


# --- Hunt-Crossley damping -------------------------------------------------------------------


def _drop(accel, v0: float, scale: float) -> float:
    """Integrate a free impact delta'' = accel(delta, delta') from delta = 0, delta' = v0."""

    def leave(t, y):
        return y[0]

    leave.terminal, leave.direction = True, -1
    sol = solve_ivp(lambda t, y: [y[1], accel(y[0], y[1])], (0, 1.0), [0.0, v0],
                    method="DOP853", rtol=1e-11, atol=[1e-9 * scale, 1e-9 * v0],
                    events=leave, max_step=scale / v0 / 20)  # fmt: skip
    assert sol.status == 1, "the mass never left the contact"
    return -sol.y_events[0][0][1] / v0


@pytest.mark.parametrize("v0", [0.005, 0.05, 1.0, 3.0])
def test_drop_restitution_matches_exact_relation(v0):
    mass, alpha = 5.0, ENV.damping
    scale = (1.25 * mass * v0**2 / K_PLANE) ** 0.4  # maximum penetration without damping
    e = _drop(lambda d, dd: -hunt_crossley_force(K_PLANE, d, dd, alpha) / mass, v0, scale)
    # the closed form is exact: the tolerance covers the integration error only
    assert e == pytest.approx(restitution_from_damping(alpha, v0), rel=2e-4)
    if v0 >= 1.0:  # Hunt & Crossley's linear law e = 1 - alpha v is visibly different here
        assert abs(e - (1 - alpha * v0)) > 0.03


def test_reference_restitution_and_round_trip():
    assert restitution_from_damping(ENV.damping, ENV.restitution_speed) == pytest.approx(0.8)
    for e, v in [(0.05, 1.0), (0.5, 0.1), (0.8, 0.01), (0.999, 2.0), (1.0, 1.0)]:
        alpha = damping_from_restitution(e, v)
        assert restitution_from_damping(alpha, v) == pytest.approx(e, rel=1e-9)
    # e -> 1 at low speed, to first order 1 - alpha v
    assert 1 - restitution_from_damping(0.25, 1e-4) == pytest.approx(0.25e-4, rel=1e-3)


def test_flat_peg_dropped_on_plate_rebounds_with_predicted_restitution():
    # the whole contact function in the loop: all rim spheres on the plate share one law, so
    # the 5 kg peg (no gravity, in space) must rebound with the single-contact restitution
    mass, v0, x = 5.0, 0.05, 0.038

    def accel(d, dd):
        pos, vel = np.array([x, 0.0, S - d]), np.array([0.0, 0.0, -dd])
        return -state(pos, v=vel).wrench[2] / mass

    e = _drop(accel, v0, scale=2e-6)
    assert e == pytest.approx(restitution_from_damping(ENV.damping, v0), rel=5e-4)


# --- geometry --------------------------------------------------------------------------------


def test_centred_peg_descends_to_insertion_depth_without_touching():
    heights = np.arange(S + 0.010, ENV.hole.destination_z - 1e-9, -5e-5)
    vel = np.array([0.0, 0.0, -0.013])
    for z in heights:
        st = state([0.0, 0.0, z], v=vel)
        assert not st.in_contact, f"contact at tip height {z}"
        np.testing.assert_array_equal(st.wrench, 0.0)
    # the 0.2 mm clearance is resolved: 0.19 mm off-axis still passes, 0.21 mm touches
    for ang in np.linspace(0, 2 * np.pi, 7):
        off = 0.19e-3 * np.array([math.cos(ang), math.sin(ang)])
        assert not any(state([*off, z]).in_contact for z in heights[::10])
    assert state([0.21e-3, 0.0, S - 0.010]).in_contact


@pytest.mark.parametrize("direction", [(1.0, 0.0), (0.0, -1.0)])
def test_offset_beyond_capture_range_lands_on_plate(direction):
    env = ENV.with_center((0.012, -0.007))
    offset = env.capture_range + 1e-3
    xy = np.array(env.hole.center) + offset * np.array(direction)
    _, st = press(xy, 30.0, env=env)
    assert st.in_contact and set(st.kinds) == {"rim-plane"}
    assert st.wrench[2] == pytest.approx(30.0)
    np.testing.assert_allclose(st.wrench[:2], 0.0, atol=1e-9)


@pytest.mark.parametrize("angle", [0.0, 0.5])
def test_offset_inside_capture_range_is_pushed_back_to_axis(angle):
    u = np.array([math.cos(angle), math.sin(angle)])
    _, st = press((ENV.hole.capture_range - 1.2e-3) * u, 30.0)  # 2 mm off-axis
    assert set(st.kinds) == {"rim-chamfer"}
    lateral = st.wrench[:2]
    assert lateral @ u < 0  # back toward the hole axis
    assert -(lateral @ u) > ENV.friction * st.wrench[2]  # outside the friction cone: it slides


def test_capture_range_is_where_the_contact_leaves_the_friction_cone():
    assert ENV.capture_range > ENV.hole.capture_range
    for offset, slides in [(ENV.capture_range - 5e-5, True), (ENV.capture_range + 5e-5, False)]:
        _, st = press((offset, 0.0), 1.0)
        assert st.kinds in {("rim-chamfer",), ("rim-plane",)}
        lean = -st.normals[0][0] / st.normals[0][2]  # tangent of the normal's lean to the axis
        assert bool(lean > ENV.friction) == slides


def _jam_pose(delta: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Tip 10 mm deep, tilted in XZ: rim sphere 0 on the +X bore wall and the -X entry edge."""
    peg, hole = ENV.peg, ENV.hole
    rc, rb = peg.radius - RHO, hole.radius + RE
    zc = S - hole.chamfer - (math.sqrt(2) - 1) * RE

    def pose(beta):
        px = hole.radius - RHO + delta - rc * math.cos(beta) + RHO * math.sin(beta)
        return np.array([px, 0.0, S - 0.010])

    def edge_depth(beta):
        wv, zt = np.array([-rb, 0.0, zc]) - pose(beta), tilted(beta)[:, 2]
        return peg.radius + RE - np.linalg.norm(wv - (wv @ zt) * zt) - delta

    beta = brentq(edge_depth, 0.0, 0.2)
    return tilted(beta), pose(beta)


def test_tilted_peg_in_bore_jams_on_two_points():
    rot, pos = _jam_pose()
    st = state(pos, rot)
    assert st.kinds == ("rim-bore", "edge-side")
    n_bore, n_edge = st.normals[:, :2]
    assert n_bore[0] < 0 < n_edge[0]  # bore wall at +X pushes -X; the edge at -X pushes +X
    assert n_bore @ n_edge / (np.linalg.norm(n_bore) * np.linalg.norm(n_edge)) < -0.999
    np.testing.assert_allclose(st.depths, 1e-6, rtol=1e-6)
    # the edge normal leans up with the peg's side: perpendicular to the peg axis
    assert abs(st.normals[1] @ rot[:, 2]) < 1e-9


def test_entry_edge_hands_over_from_fillet_to_side_without_double_counting():
    # peg leaning on the +X entry edge (tip toward -X), moved along its own axis: the edge
    # passes from the tip fillet (rim sphere 0) onto the cylindrical side (edge point 0). At
    # 8 degrees the side leaves the bore wall right below the edge (at ~2 degrees it genuinely
    # overlaps the wall too, and the rim touches the bore as well).
    rot = tilted(math.radians(-8.0))
    zt, depth = rot[:, 2], 2e-6
    q = np.array([ENV.hole.radius + RE, 0.0, S - ENV.hole.chamfer - (math.sqrt(2) - 1) * RE])
    perp = np.array([-zt[2], 0.0, zt[0]])  # unit, perpendicular to the axis, toward +X
    p0 = q - (ENV.peg.radius + RE - depth) * perp + RHO * zt  # the edge at z_tool = -rho
    for shift in np.linspace(-1e-4, 4e-4, 250):  # 0 excluded: both sides agree there
        st = state(p0 + shift * zt, rot)
        assert len(st.kinds) <= 1
        if st.in_contact:
            assert st.kinds == (("edge-side",) if shift >= 0 else ("rim-chamfer",))
            assert st.depths[0] <= depth * (1 + 1e-9)
    # on the side the depth is the lateral overlap itself, and every point has the same K:
    # the force does not step at the hand-over (the contact stays conservative)
    fillet, side = state(p0 - 1e-9 * zt, rot), state(p0 + 1e-9 * zt, rot)
    assert fillet.depths[0] == pytest.approx(depth, rel=1e-3)
    assert fillet.normal_forces[0] == pytest.approx(side.normal_forces[0], rel=2e-3)


def test_deep_overlap_still_pushes_out_and_plate_has_edges():
    # rim sphere centres above / below the eroded top line, and deeper than rho + r_e below it
    for sink in (1.4e-3, 2.0e-3, 3.5e-3):
        st = state([-0.035, 0.035, S - sink])
        assert set(st.kinds) == {"rim-plane"}
        np.testing.assert_allclose(st.depths, sink, rtol=1e-9)
        np.testing.assert_allclose(st.normals, np.tile([0, 0, 1.0], (len(st.kinds), 1)))
    half = ENV.hole.plate_half_size
    st = state([half, 0.0, S - 2e-6])
    centres = np.array([rim_centre(DOWN, np.array([half, 0, S]), i) for i in range(ENV.n_rim)])
    assert len(st.kinds) == np.count_nonzero(centres[:, 0] <= half)
    assert np.all(st.points[:, 0] <= half)
    assert not state([half + 0.03, 0.0, S - 1e-4]).in_contact  # beside the plate


def _true_profile(step: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Densely sampled rounded hole profile (r, z), built here; and which samples lie on the
    entry-edge arc."""
    hole, re = ENV.hole, RE
    a, zc, k = hole.radius, S - hole.chamfer - (math.sqrt(2) - 1) * RE, 1 / math.sqrt(2)
    v1, v2 = np.array([hole.outer_radius, S - re]), np.array([a + re, zc])  # arc centres

    def line(p0, p1):
        return np.linspace(p0, p1, max(int(np.linalg.norm(p1 - p0) / step), 2))

    def arc(c, ang0, ang1):
        ang = np.linspace(ang0, ang1, max(int(abs(ang1 - ang0) * re / step), 2))
        return c + re * np.column_stack([np.cos(ang), np.sin(ang)])

    parts = [
        line(np.array([a, S - 0.012]), np.array([a, zc])),
        arc(v2, math.pi, 0.75 * math.pi),
        line(v2 + re * np.array([-k, k]), v1 + re * np.array([-k, k])),
        arc(v1, 0.75 * math.pi, 0.5 * math.pi),
        line(np.array([hole.outer_radius, S]), np.array([0.040, S])),
    ]
    on_edge = np.concatenate([np.full(len(x), i == 1) for i, x in enumerate(parts)])
    return np.vstack(parts), on_edge


def _segment_distance(q: np.ndarray, prof: np.ndarray, near: np.ndarray) -> np.ndarray:
    """Distance of points q from the polyline prof, refined on the segments next to `near`."""
    best = np.full(len(q), np.inf)
    for lo in (near - 1, near):
        a, b = prof[np.clip(lo, 0, len(prof) - 2)], prof[np.clip(lo, 0, len(prof) - 2) + 1]
        t = np.clip(((q - a) * (b - a)).sum(1) / np.maximum(((b - a) ** 2).sum(1), 1e-300), 0, 1)
        best = np.minimum(best, np.linalg.norm(q - a - t[:, None] * (b - a), axis=1))
    return best


def test_rim_contacts_match_brute_force_distance_to_the_rounded_profile(rng):
    prof, on_edge = _true_profile()
    checked = 0
    for _ in range(200):
        beta, phi = rng.uniform(-0.15, 0.15), rng.uniform(0, 2 * np.pi)
        spin = np.array([[math.cos(phi), -math.sin(phi), 0], [math.sin(phi), math.cos(phi), 0],
                         [0, 0, 1]])  # fmt: skip
        rot = spin @ tilted(beta)
        off = rng.uniform(0, 6e-3) * np.array([math.cos(phi + 1), math.sin(phi + 1)])
        pos = np.array([*off, S + rng.uniform(-6e-3, 1e-3)])
        st = state(pos, rot)
        centres = np.array([rim_centre(rot, pos, i) for i in range(ENV.n_rim)])
        rz = np.column_stack([np.hypot(centres[:, 0], centres[:, 1]), centres[:, 2]])
        chamfer_z = S - ENV.hole.chamfer + rz[:, 0] - ENV.hole.radius
        if np.any((rz[:, 0] > ENV.hole.radius) & (rz[:, 1] < np.minimum(S, chamfer_z))):
            continue  # a centre inside the plate: unsigned distances cannot judge it
        d2 = ((rz[:, None, :] - prof[None]) ** 2).sum(-1)
        near = d2.argmin(axis=1)
        gap = _segment_distance(rz, prof, near) - RHO
        found = set()
        tip = pos - RHO * rot[:, 2]  # centre of the rim spheres' circle
        step = 2 * np.pi / ENV.n_rim
        for j in [j for j, kind in enumerate(st.kinds) if kind != "edge-side"]:
            centre = st.points[j] + (RHO - st.depths[j] / 2) * st.normals[j]
            i = int(np.argmin(np.linalg.norm(centres - centre, axis=1)))
            if np.linalg.norm(centres[i] - centre) < 1e-12:  # a fixed rim sphere
                assert st.depths[j] == pytest.approx(-gap[i], abs=1e-9)
                found.add(i)
                continue
            # a sphere moved along the circle to its maximum of depth (contact's refinement)
            local = rot.T @ (centre - tip)
            assert abs(local[2]) < 1e-12 and math.hypot(*local[:2]) == pytest.approx(
                ENV.peg.radius - RHO, abs=1e-12
            )
            q = np.array([[math.hypot(*centre[:2]), centre[2]]])
            moved_gap = _segment_distance(q, prof, ((prof - q) ** 2).sum(1).argmin()[None])[0]
            assert st.depths[j] == pytest.approx(RHO - moved_gap, abs=1e-9)
            k = math.floor((math.atan2(local[1], local[0]) % (2 * np.pi)) / step)
            bracket = {k % ENV.n_rim, (k + 1) % ENV.n_rim}
            assert st.depths[j] > max(-gap[b] for b in bracket) - 1e-9  # deeper than both
            found |= bracket
        for i in set(np.flatnonzero(gap < -2e-9)) - found:
            # only spheres on the entry-edge arc whose normal points up the peg are handed over
            r_hat = np.array([*(centres[i, :2] / rz[i, 0]), 0.0])
            normal = (rz[i, 0] - prof[near[i], 0]) * r_hat + [0, 0, rz[i, 1] - prof[near[i], 1]]
            assert on_edge[near[i]] and normal @ rot[:, 2] > -1e-9
        checked += len(found)
    assert checked > 100


# --- wrench, friction, damping ---------------------------------------------------------------


def _mixed_states(rng):
    """Jammed (bore + edge), tilted on the chamfer, flat on the plate; random twists."""
    z_ch, _ = press((2e-3, 1e-3), 40.0, tilted(0.03))
    poses = [_jam_pose(3e-6), (tilted(0.03), np.array([2e-3, 1e-3, z_ch]))]
    poses.append((DOWN, np.array([0.038, 0.0, S - 2e-6])))
    for rot, pos in poses:
        v, w = rng.normal(0, 0.01, 3), rng.normal(0, 0.05, 3)
        yield pos, v, w, state(pos, rot, v, w)


def test_wrench_is_sum_of_point_forces_and_friction_is_coulomb(rng):
    for pos, v, w, st in _mixed_states(rng):
        assert st.in_contact
        np.testing.assert_allclose(st.wrench[:3], st.forces.sum(axis=0), atol=1e-12)
        torque = np.cross(st.points - pos, st.forces).sum(axis=0)
        np.testing.assert_allclose(st.wrench[3:], torque, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(st.normals, axis=1), 1.0, rtol=1e-12)
        assert np.all(st.normal_forces >= 0) and np.all(st.depths > 0)
        assert set(st.kinds) <= set(KINDS)
        normal = np.einsum("ij,ij->i", st.forces, st.normals)
        np.testing.assert_allclose(normal, st.normal_forces, rtol=1e-12)
        friction = st.forces - normal[:, None] * st.normals
        vel = v + np.cross(w, st.points - pos)
        slip = vel - np.einsum("ij,ij->i", vel, st.normals)[:, None] * st.normals
        assert np.all(np.linalg.norm(friction, axis=1) < ENV.friction * st.normal_forces)
        cosine = np.einsum("ij,ij->i", friction, slip) / (
            np.linalg.norm(friction, axis=1) * np.linalg.norm(slip, axis=1)
        )
        np.testing.assert_allclose(cosine, -1.0, atol=1e-9)  # opposes the slip


def test_damping_vanishes_without_penetration_rate_and_never_adheres():
    pos = np.array([0.038, 0.0, S - 2e-6])
    static = state(pos)
    hertz = K_PLANE * static.depths**1.5
    np.testing.assert_allclose(static.normal_forces, hertz, rtol=1e-12)
    sliding = state(pos, v=np.array([0.01, -0.004, 0.0]), w=np.array([0.0, 0.0, 0.3]))
    np.testing.assert_allclose(sliding.normal_forces, hertz, rtol=1e-12)
    closing = state(pos, v=np.array([0.0, 0.0, -0.01]))
    np.testing.assert_allclose(
        closing.normal_forces, hertz * (1 + 1.5 * ENV.damping * 0.01), rtol=1e-12
    )
    opening = state(pos, v=np.array([0.0, 0.0, 5.0]), w=np.array([0.1, 0.0, 0.0]))
    assert opening.in_contact
    np.testing.assert_array_equal(opening.normal_forces, 0.0)  # clipped: no pull
    assert np.all(opening.wrench[:3] == 0.0)


# --- values and inputs -----------------------------------------------------------------------


def test_environment_copies_and_center():
    env = Environment.default(center=(0.05, 0.8))
    moved = env.with_center((0.06, 0.81))
    assert env.hole.center == (0.05, 0.8) and moved.hole.center == (0.06, 0.81)
    assert moved.damping == env.damping and moved.peg is env.peg
    assert not state([0.06, 0.81, S - 0.01], env=moved).in_contact
    assert state([0.06, 0.81, S - 0.01], env=env).in_contact  # 10 mm off: on the plate


@pytest.mark.parametrize(
    "build",
    [
        lambda: HoleGeometry(clearance=-1e-4),
        lambda: HoleGeometry(clearance=0.0),
        lambda: HoleGeometry(plate_half_size=0.022),  # hole larger than the plate
        lambda: HoleGeometry(chamfer=0.031),
        lambda: HoleGeometry(surface_z=float("nan")),
        lambda: HoleGeometry(center=(0.0, float("inf"))),
        lambda: PegGeometry(edge_radius=0.0),
        lambda: PegGeometry(edge_radius=0.03),
        lambda: Material(200e9, 0.5),
        lambda: Environment(friction=-0.1),
        lambda: Environment(restitution=0.0),
        lambda: Environment(restitution=1.2),
        lambda: Environment(n_rim=2),
        lambda: Environment(peg=PegGeometry(radius=0.021)),  # hole made for another peg
        lambda: hertz_stiffness(STEEL, STEEL, 0.01, -0.005),
        lambda: hertz_penetration(-1.0, K_PLANE),
    ],
)
def test_invalid_values_raise(build):
    with pytest.raises(ConfigurationError):
        build()


@pytest.mark.parametrize(
    "args",
    [
        (DOWN, [0.0, 0.0, float("nan")], ZERO, ZERO),
        (DOWN[:2], [0.0, 0.0, S], ZERO, ZERO),
        (DOWN, [0.0, 0.0], ZERO, ZERO),
        (DOWN, [0.0, 0.0, S], np.zeros(4), ZERO),
        (DOWN, [0.0, 0.0, S], ZERO, [0.0, float("inf"), 0.0]),
    ],
)
def test_invalid_contact_inputs_raise(args):
    with pytest.raises(ConfigurationError, match=r"rotation|position|velocity"):
        contact(ENV, *args)


# --- independent geometric oracle: no blind spots ----------------------------------------------


def _oracle_poses(rng, n_uniform: int, n_near: int):
    """Tilts <= 3 deg, tip depths 0-20 mm, tip offsets up to 4 mm (bore and chamfer): n_uniform
    uniform poses, then n_near poses whose offset is scaled toward the axis (bisection on the
    oracle's coarse overlap) until they barely touch: overlaps of 0-30 um, the onset of contact
    where gaps between spheres would show."""
    n = n_uniform + n_near
    lean, beta = rng.uniform(0, 2 * np.pi, n), rng.uniform(0, math.radians(3.0), n)
    spin = rng.uniform(0, 2 * np.pi, n)
    rots = np.array([rz_(a) @ tilted(b) @ rz_(c) for a, b, c in zip(lean, beta, spin, strict=True)])
    ang, off = rng.uniform(0, 2 * np.pi, n), rng.uniform(0, 4e-3, n)
    pos = np.column_stack([off * np.cos(ang), off * np.sin(ang), S - rng.uniform(0, 0.02, n)])
    near = slice(n_uniform, n)
    target = rng.uniform(0.0, 30e-6, n_near)
    lo, hi = np.zeros(n_near), np.ones(n_near)
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        trial = pos[near].copy()
        trial[:, :2] *= mid[:, None]
        over = fast_overlaps(ENV, rots[near], trial, refine=0) > target
        hi, lo = np.where(over, mid, hi), np.where(over, lo, mid)
    pos[near, :2] *= hi[:, None]
    return rots, pos


def _onset_poses(rng, n: int, max_tilt: float = math.radians(10.0)):
    """Tilts 0-10 deg in any direction, each peg lowered onto the plate until it barely touches
    (overlaps of 0-30 um, the onset of contact): half with the axis up to 8 mm off the hole's
    (bore, chamfer, the rounded corners), half anywhere out to the plate's edge (the tip disc
    inside the plate square: |x|, |y| <= plate half-size - peg radius). The height comes from
    five steps z += overlap - target on the oracle's coarse overlap: the overlap changes by at
    most the height's change, so the steps never overshoot the target."""
    lean, beta = rng.uniform(0, 2 * np.pi, n), rng.uniform(0, max_tilt, n)
    spin = rng.uniform(0, 2 * np.pi, n)
    rots = np.array([rz_(a) @ tilted(b) @ rz_(c) for a, b, c in zip(lean, beta, spin, strict=True)])
    edge = ENV.hole.plate_half_size - ENV.peg.radius
    half = n // 2
    ang, off = rng.uniform(0, 2 * np.pi, half), rng.uniform(0, 8e-3, half)
    xy = np.concatenate([np.column_stack([off * np.cos(ang), off * np.sin(ang)]),
                         rng.uniform(-edge, edge, (n - half, 2))])  # fmt: skip
    target = rng.uniform(0.0, 30e-6, n)
    pos = np.column_stack([xy, S + ENV.peg.radius * np.sin(beta) + 1e-3])
    for _ in range(5):
        over = fast_overlaps(ENV, rots, pos, refine=0)
        pos[:, 2] = np.maximum(pos[:, 2] + (over - target), S - 0.02)
    return rots, pos


def rz_(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _blind_spots(rots, pos):
    """(overlap [m], the model's deepest point [m] or -1, its total normal force [N]) per pose."""
    depth, force = [], []
    for R, p in zip(rots, pos, strict=True):
        st = contact(ENV, R, p, np.zeros(3), np.zeros(3))
        depth.append(st.depths.max() if st.in_contact else -1.0)
        force.append(st.normal_force_total)
    return fast_overlaps(ENV, rots, pos), np.array(depth), np.array(force)


def _assert_no_blind_spot(over, depth, force):
    # no overlap of more than 0.1 um without a contact force (the oracle is a lower bound of
    # the true overlap: a flagged pose is a real blind spot)
    blind = (over > 1e-7) & (force == 0.0)
    assert not blind.any(), (over[blind].max(), np.flatnonzero(blind)[:5])
    # where the solids barely overlap the two depth measures agree to second order: the model's
    # deepest point is never more than 1 um shallower than the true overlap (measured: 1 nm
    # over 8000 onset poses; the oracle's own sampling error is a fraction of a micrometre)
    shallow = (over > 0.0) & (over < 50e-6)
    assert np.all(depth[shallow] > over[shallow] - 1e-6), (over - depth)[shallow].max()
    return int(shallow.sum())


def _old_reach_rule(f, bound):
    """The refinement's trigger before issue 35: a discrete local maximum within 50 um."""
    fm, fp = np.roll(f, 1), np.roll(f, -1)
    return ((f >= fm) & (f > fp) & (f > -50e-6)).nonzero()[0].tolist()


def test_fast_oracle_is_the_oracle():
    """The compiled oracle takes the numpy oracle's grids and stages: the same overlaps."""
    rots, pos = _onset_poses(np.random.default_rng(30), 40)
    for refine in (0, 4):
        a, b = fast_overlaps(ENV, rots, pos, refine), overlaps(ENV, rots, pos, refine)
        # the same samples in the same order: equal up to the rounding of the rotation products
        # (einsum against scalar sums; measured 3e-18 m), far below the 0.1 um criterion
        assert np.abs(a - b).max() < 1e-12


def test_no_blind_spot_at_the_onset_of_contact(monkeypatch):
    rots, pos = _oracle_poses(np.random.default_rng(31), 0, 250)
    tr, tp = _onset_poses(np.random.default_rng(33), 400)
    rots, pos = np.concatenate([rots, tr]), np.concatenate([pos, tp])
    over, depth, force = _blind_spots(rots, pos)
    assert _assert_no_blind_spot(over, depth, force) > 450
    # the oracle sees the blind spots of the 50 um reach the bound replaced: tilted rims over
    # the rounded top corner (measured: 605 of 8000 onset poses, up to 71 um deep)
    with monkeypatch.context() as m:
        m.setattr(contact_module, "_candidates", _old_reach_rule)
        _, _, force_old = _blind_spots(tr, tp)
    assert np.count_nonzero((over[250:] > 1e-6) & (force_old == 0.0)) >= 5
    # the oracle sees the gaps the refinement closes: fixed spheres alone miss micrometres
    monkeypatch.setattr(contact_module, "REFINE_GAIN", math.inf)
    _, depth0, force0 = _blind_spots(rots, pos)
    shallow = (over > 0.0) & (over < 50e-6)
    assert (over - depth0)[shallow].max() > 5e-6
    assert np.count_nonzero((over > 1e-6) & (force0 == 0.0)) >= 1


@pytest.mark.slow
def test_no_blind_spot_over_twelve_thousand_poses():
    """8000 onset poses at tilts 0-10 deg out to the plate's edge, 2000 at the onset in the
    bore and on the chamfer (tilts 0-3 deg, tips 0-20 mm deep), 2000 at random depths there."""
    rots, pos = _onset_poses(np.random.default_rng(34), 8000)
    br, bp = _oracle_poses(np.random.default_rng(32), 2000, 2000)
    rots, pos = np.concatenate([rots, br]), np.concatenate([pos, bp])
    assert len(pos) >= 10_000
    over, depth, force = _blind_spots(rots, pos)
    assert _assert_no_blind_spot(over, depth, force) > 8000
    assert np.count_nonzero(over > 50e-6) > 1000  # deep overlaps: always a contact force
