"""The compiled contact kernel against the numpy reference `spacepeg.contact.contact`."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest
from frozen_kernel import frozen_contact_load
from numba import njit

from spacepeg._plant_kernels import (
    N_CONSTS,
    contact_load,
    contact_load_compiled,
    contact_surfaces,
    pack,
)
from spacepeg.contact import (
    KINDS,
    SURFACES,
    Environment,
    HoleGeometry,
    PegGeometry,
    _contact_load,
    _contact_surfaces,
    contact,
    surface_mask,
    surface_name,
)
from spacepeg.errors import ConfigurationError

ENVS = {
    "centred": Environment.default(),
    "off-centre": Environment.default(center=(0.35, -0.62)),
    "coarse": Environment(  # other sizes, sphere counts and friction
        peg=PegGeometry(radius=0.012, length=0.05, edge_radius=0.6e-3),
        hole=HoleGeometry(
            center=(-0.04, 0.02),
            surface_z=0.3,
            clearance=0.1e-3,
            chamfer=2e-3,
            thickness=0.02,
            plate_half_size=0.04,
            insertion_depth=0.01,
            peg_radius=0.012,
            edge_radius=0.4e-3,
        ),
        friction=0.5,
        friction_velocity=2e-3,
        n_rim=17,
        n_edge=23,
    ),
}
DOWN = np.diag([1.0, -1.0, -1.0])  # tool z along world -Z


def rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def ry(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def orientation(lean: float, beta: float, spin: float) -> np.ndarray:
    """Tool z = (sin beta cos lean, sin beta sin lean, -cos beta); spin about the tool axis."""
    return np.ascontiguousarray(rz(lean) @ ry(-beta) @ DOWN @ rz(spin))


def rim_centres(env: Environment, R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Rim sphere centres, from the documented geometry (contact's module docstring)."""
    th = 2 * np.pi * np.arange(env.n_rim) / env.n_rim
    rc, rho = env.peg.radius - env.peg.edge_radius, env.peg.edge_radius
    local = np.column_stack([rc * np.cos(th), rc * np.sin(th), np.full(env.n_rim, -rho)])
    return p + local @ R.T


class Poses:
    """Seeded random poses and twists near the hole, on and beside the plate, below it."""

    def __init__(self, env: Environment, rng: np.random.Generator) -> None:
        self.env, self.rng = env, rng
        hole, peg = env.hole, env.peg
        self.ctr = np.array([*hole.center, 0.0])
        self.S, self.a, self.rho, self.re = (
            hole.surface_z,
            hole.radius,
            peg.edge_radius,
            (hole.edge_radius),
        )
        self.zc = self.S - hole.chamfer - (math.sqrt(2) - 1) * self.re  # entry-edge arc centre

    @staticmethod
    def up(z: float) -> np.ndarray:
        return np.array([0.0, 0.0, z])

    def rotation(self, max_tilt: float = math.radians(10.0)) -> np.ndarray:
        rng = self.rng
        if rng.random() < 0.1:  # exactly vertical, rim sphere 0 toward +X: symmetric poses
            return DOWN.copy()
        return orientation(rng.uniform(0, 2 * np.pi), rng.uniform(0, max_tilt),
                           rng.uniform(0, 2 * np.pi))  # fmt: skip

    def resting(self, R: np.ndarray, xy, sink: float) -> np.ndarray:
        """Tip position over world (x, y) whose lowest rim sphere sinks `sink` below the top."""
        p = np.array([*xy, 0.0])
        low = rim_centres(self.env, R, p)[:, 2].min() - self.rho
        p[2] = self.S - sink - low
        return p

    def near_hole(self):
        """Tip over the chamfer and bore, up to 6 mm off-axis: plane, chamfer, bore, deep."""
        rng, R = self.rng, self.rotation()
        off = rng.uniform(0, 6e-3) * rz(rng.uniform(0, 2 * np.pi))[:, 0]
        return R, self.ctr + off + self.up(self.S + rng.uniform(-6e-3, 1e-3))

    def in_bore(self):
        """Tip deep in the bore, tilted toward the wall: rim-bore, often with edge-side."""
        rng, env = self.rng, self.env
        rc, rho = env.peg.radius - self.rho, self.rho
        beta = 0.0 if rng.random() < 0.25 else rng.uniform(0.0, 0.08)
        lean = rng.uniform(0, 2 * np.pi)
        # a rim sphere near the leaning side: spin by whole sphere steps, jittered
        spin = 2 * np.pi * rng.integers(env.n_rim) / env.n_rim + rng.uniform(-0.02, 0.02)
        R = orientation(lean, beta, lean - spin)
        delta = rng.uniform(-1e-5, 3e-5)  # overlap of the wall-side sphere
        reach = self.a - rho + delta - rc * math.cos(beta) + rho * math.sin(beta)
        depth = rng.uniform(2e-3, env.hole.insertion_depth + 5e-3)
        return R, self.ctr + reach * rz(lean)[:, 0] + self.up(self.S - depth)

    def on_entry_edge(self):
        """Peg side leaning on the entry edge, moved along its axis: the fillet-side handover."""
        rng, env = self.rng, self.env
        beta = rng.choice([-1.0, 1.0]) * rng.uniform(0.02, 0.17)
        lean = rng.uniform(0, 2 * np.pi)
        R = orientation(lean, beta, lean - 2 * np.pi * rng.integers(env.n_rim) / env.n_rim)
        zt = R[:, 2]
        radial = rz(lean)[:, 0]
        q = self.ctr + (self.a + self.re) * radial + self.up(self.zc)  # arc centre
        perp = radial - (radial @ zt) * zt
        perp /= np.linalg.norm(perp)
        depth = rng.uniform(-1e-6, 5e-6)
        p0 = q - (env.peg.radius + self.re - depth) * perp + self.rho * zt
        return R, p0 + rng.uniform(-1e-4, 4e-4) * zt

    def on_plate(self, sink_lo: float = -1e-5, sink_hi: float = 4e-5):
        """Resting on the flat top, anywhere up to and beyond the plate's edges."""
        rng, hole = self.rng, self.env.hole
        R, half = self.rotation(), hole.plate_half_size
        if rng.random() < 0.5:  # across an edge or a corner of the square
            xy = rng.uniform(-half - 0.02, half + 0.02, 2)
            xy[rng.integers(2)] = rng.choice([-1.0, 1.0]) * (half + rng.uniform(-0.02, 0.02))
        else:
            r = rng.uniform(hole.outer_radius + self.env.peg.radius, half * math.sqrt(2) + 0.01)
            xy = r * rz(rng.uniform(0, 2 * np.pi))[:2, 0]
        return R, self.resting(R, self.ctr[:2] + xy, rng.uniform(sink_lo, sink_hi))

    def deep_in_plate(self):
        """Rim centres around and below the eroded top line (`ins`: pushed out along a face)."""
        return self.on_plate(1.0e-3, 4e-3)

    def below_plate(self):
        """Tip below the plate bottom: through the bore, or (unphysically) through the plate."""
        rng, env = self.rng, self.env
        bottom = self.S - env.hole.thickness
        if rng.random() < 0.5:
            R, p = self.in_bore()
            p[2] = bottom + rng.uniform(-3e-3, 2e-3)
            return R, p
        R = self.rotation()
        r = rng.uniform(self.a, 1.5 * env.hole.outer_radius)
        xy = self.ctr[:2] + r * rz(rng.uniform(0, 2 * np.pi))[:2, 0]
        return R, np.array([*xy, bottom + self.rho + rng.uniform(-2e-3, 2e-3)])

    def free(self):
        """Above the plate, or centred in the bore: no contact (or barely)."""
        rng, R = self.rng, self.rotation(math.radians(2.0))
        if rng.random() < 0.5:
            xy = self.ctr[:2] + rng.uniform(-0.08, 0.08, 2)
            return R, np.array([*xy, self.S + rng.uniform(1e-4, 0.05)])
        xy = self.ctr[:2] + rng.uniform(-1e-4, 1e-4, 2)
        return DOWN.copy(), np.array([*xy, self.S - rng.uniform(0.0, 0.02)])

    def twist(self):
        rng = self.rng
        v, w = rng.normal(0, 0.01, 3), rng.normal(0, 0.05, 3)
        if rng.random() < 0.1:  # separating fast: Hunt-Crossley clips the normal forces to 0
            v[2] += 5.0
        return v, w


FAMILIES = ("near_hole", "in_bore", "on_entry_edge", "on_plate", "deep_in_plate", "below_plate",
            "free")  # fmt: skip


def _check(env, R, p, v, w) -> tuple[tuple[str, ...], np.ndarray]:
    """Kernel, wrapper and reference agree on one pose; returns the reference's kinds, depths."""
    consts, rim, edge = pack(env)
    st = contact(env, R, p, v, w)
    ref_wrench, ref_stiff, ref_damp = _contact_load(env, R, p, v, w)
    out = np.full(6, np.nan)
    count, stiffness, damping = contact_load(consts, rim, edge, R, p, v, w, out)
    assert count == len(st.kinds)
    wrapped = contact_load_compiled(env, R, p, v, w)
    if not st.in_contact:
        assert ref_wrench is None and wrapped == (None, 0.0, 0.0)
        assert (stiffness, damping) == (0.0, 0.0) and math.copysign(1.0, stiffness) == 1.0
        np.testing.assert_array_equal(out, np.zeros(6))
        return st.kinds, st.depths
    # the kernel sums the same products as contact._load in another order (scalar loops; numpy
    # uses BLAS and pairwise sums), so only the rounding differs: a few ulps of the largest term
    tol = 1e-9 * max(1.0, float(np.linalg.norm(st.wrench)))
    np.testing.assert_allclose(out, st.wrench, rtol=0.0, atol=tol)
    assert stiffness == pytest.approx(ref_stiff, rel=1e-9, abs=1e-300)
    assert damping == pytest.approx(ref_damp, rel=1e-9, abs=1e-300)
    # the wrapper is the kernel, bit for bit
    np.testing.assert_array_equal(wrapped[0], out)
    assert wrapped[1:] == (stiffness, damping)
    return st.kinds, st.depths


@pytest.mark.parametrize("name", list(ENVS))
@pytest.mark.parametrize("seed", [11, 12])
def test_kernel_matches_reference_over_random_poses(name, seed):
    env = ENVS[name]
    rng = np.random.default_rng(seed)
    poses = Poses(env, rng)
    hole, rho, re = env.hole, env.peg.edge_radius, env.hole.edge_radius
    ctr, half, bottom = poses.ctr, hole.plate_half_size, hole.surface_z - hole.thickness
    edge_arc = np.array([hole.radius + re, poses.zc])
    kinds, seen = Counter(), Counter()
    for i in range(700):
        family = FAMILIES[i % len(FAMILIES)]
        R, p = getattr(poses, family)()
        v, w = poses.twist()
        found, depths = _check(env, R, p, v, w)
        kinds.update(found)
        seen["contact" if found else "no contact"] += 1
        seen["two-point"] += {"rim-bore", "edge-side"} <= set(found)
        rim_depths = depths[[k != "edge-side" for k in found]]
        seen["ins"] += bool(np.any(rim_depths > rho + re))  # centre inside the eroded profile
        centres = rim_centres(env, R, p)
        rel = centres - ctr
        on_top = centres[:, 2] - rho < hole.surface_z  # would touch an unbounded plate
        off = (np.abs(rel[:, 0]) > half) | (np.abs(rel[:, 1]) > half)
        seen["beyond plate edge"] += bool(np.any(off & on_top) and np.any(~off & on_top))
        radial = np.hypot(rel[:, 0], rel[:, 1])
        seen["below plate"] += bool(np.any((centres[:, 2] <= bottom) & (radial > hole.radius)))
        if family == "on_entry_edge":  # a rim sphere on the entry-edge arc, handed to the side
            gap = np.hypot(radial - edge_arc[0], centres[:, 2] - edge_arc[1])
            handed = np.any(gap < rho + re) and "rim-chamfer" not in found
            seen["handover"] += bool(handed and "edge-side" in found)
    for kind in KINDS:
        assert kinds[kind] >= 10, (kind, kinds)
    for case in ("contact", "no contact", "two-point", "ins", "beyond plate edge", "below plate",
                 "handover"):  # fmt: skip
        assert seen[case] >= 5, (case, seen)


@pytest.mark.parametrize("name", list(ENVS))
def test_kernel_names_the_surfaces_as_the_numpy_model(name):
    """The kernel's surfaces (classified by the branch of the eroded profile its centre is
    nearest: bore line, entry-edge arc, top line, top corner arc, chamfer line) equal
    `surface_mask` of `contact` (classified from each point's kind and normal angle) and the
    full integrator's `_contact_surfaces`, over random poses; every surface and a two-point
    wedge occur."""
    env = ENVS[name]
    rng = np.random.default_rng(21)
    poses = Poses(env, rng)
    consts, rim, edge = pack(env)
    seen: Counter = Counter()
    for i in range(1400):
        R, p = getattr(poses, FAMILIES[i % len(FAMILIES)])()
        v, w = poses.twist()
        out = np.empty(6)
        count, stiffness, damping, mask = contact_surfaces(consts, rim, edge, R, p, v, w, out)
        assert (count, stiffness, damping) == contact_load(consts, rim, edge, R, p, v, w, out)
        st = contact(env, R, p, v, w)
        assert mask == surface_mask(st), (surface_name(mask), surface_name(surface_mask(st)))
        assert mask == _contact_surfaces(env, R, p, v, w)[3]
        assert (mask == 0) == (not st.in_contact)
        for b, surface in enumerate(SURFACES):
            seen[surface] += mask >> b & 1
        seen["wedge"] += bin(mask).count("1") == 2
    assert all(seen[s] >= 10 for s in (*SURFACES, "wedge")), seen


def test_surface_names():
    assert surface_name(0) == "none" and surface_name(1) == "face"
    assert surface_name(8 | 16) == "entry edge + bore"
    assert surface_name(np.int64(4)) == "chamfer"
    for bad in (-1, 32, 1.0, True):
        with pytest.raises(ConfigurationError, match="mask"):
            surface_name(bad)


def test_known_poses():
    """The benchmark's and test_contact's poses, including several points and none."""
    env = ENVS["centred"]
    S, v, w = env.hole.surface_z, np.array([0.004, -0.002, -0.013]), np.array([0.01, -0.02, 0.005])
    for pos in ([0.0, 0.0, S + 0.05], [0.0, 0.0, S - 0.010], [0.038, 0.0, S - 2e-6],
                [0.002, 0.0, S - 1.79e-3], [0.205e-3, 0.0, S - 0.010], [0.06, 0.0, S - 2e-6],
                [-0.035, 0.035, S - 3.5e-3], [0.09, 0.0, S - 1e-4]):  # fmt: skip
        _check(env, DOWN.copy(), np.array(pos), v, w)
    assert contact_load_compiled(env, DOWN, np.array([0.0, 0.0, S + 0.05]), v, w) == (
        None, 0.0, 0.0,
    )  # fmt: skip


def test_pack_layout_and_cache():
    env = ENVS["off-centre"]
    consts, rim, edge = pack(env)
    assert pack(env)[0] is consts  # cached per Environment object
    assert consts.shape == (N_CONSTS,) and consts.dtype == np.float64
    np.testing.assert_array_equal(rim[:, :3], env.derived.rim)  # then the refinement's table
    np.testing.assert_array_equal(edge[:, :3], env.derived.edge)
    assert rim.flags.c_contiguous and edge.flags.c_contiguous
    assert not (consts.flags.writeable or rim.flags.writeable or edge.flags.writeable)
    other = env.with_center((0.0, 0.0))  # equal but for the centre: its own constants
    assert pack(other)[0][0] == 0.0 and consts[0] == 0.35


@njit
def _calls(consts, rim, edge, R, p, v, w, n):
    """n kernel calls from compiled code over a pose sinking by 1 nm per call."""
    out, total = np.zeros(6), np.zeros(6)
    q = p.copy()
    counts = 0
    for _ in range(n):
        q[2] -= 1e-9
        c, _, _ = contact_load(consts, rim, edge, R, q, v, w, out)
        counts += c
        total += out
    return counts, total, out, q


def test_kernel_is_deterministic_and_callable_from_compiled_code():
    env = ENVS["centred"]
    consts, rim, edge = pack(env)
    S = env.hole.surface_z
    tilted = orientation(0.3, 0.05, 1.0)
    on_plate = Poses(env, np.random.default_rng(0)).resting(tilted, (-0.035, 0.01), 0.0)
    v, w = np.array([0.004, -0.002, -0.013]), np.array([0.01, -0.02, 0.005])
    for R, p in ((DOWN, np.array([0.205e-3, 0.0, S - 0.010])), (tilted, on_plate)):
        first = np.empty(6)
        r0 = contact_load(consts, rim, edge, R, p, v, w, first)
        for _ in range(5):
            again = np.empty(6)
            assert contact_load(consts, rim, edge, R, p, v, w, again) == r0
            assert again.tobytes() == first.tobytes()
        runs = [_calls(consts, rim, edge, R, p - [0.0, 0.0, 2e-6], v, w, 50) for _ in range(2)]
        assert runs[0][0] == runs[1][0] > 0
        assert runs[0][1].tobytes() == runs[1][1].tobytes()
        # the compiled caller sees what a Python caller sees
        last = contact_load_compiled(env, R, runs[0][3], v, w)[0]
        assert runs[0][2].tobytes() == last.tobytes()


def test_kernel_matches_reference_where_spheres_are_refined():
    """Tilted pegs on the chamfer, the plate and the entry edge: spheres moved to their circle's
    maximum of depth (contact's refinement), rim and edge, agree with the reference."""
    env = ENVS["centred"]
    rng = np.random.default_rng(5)
    poses = Poses(env, rng)
    moved = Counter()
    for i in range(300):
        R, p = (poses.near_hole, poses.on_entry_edge, poses.on_plate)[i % 3]()
        v, w = poses.twist()
        kinds, _ = _check(env, R, p, v, w)
        st = contact(env, R, p, v, w)
        fixed_rim = rim_centres(env, R, p)
        for k, point, n, d in zip(kinds, st.points, st.normals, st.depths, strict=True):
            if k == "edge-side":
                centre = point - (env.hole.edge_radius - d / 2) * n
                gap = np.linalg.norm(env._c.edge - centre, axis=1).min()
            else:
                centre = point + (env.peg.edge_radius - d / 2) * n
                gap = np.linalg.norm(fixed_rim - centre, axis=1).min()
            moved[k == "edge-side"] += bool(gap > 1e-9)
    assert moved[False] >= 20 and moved[True] >= 5, moved


def _bits(count: int, stiffness: float, damping: float, wrench: np.ndarray) -> bytes:
    """The kernel's whole result as bytes: equal bits, signed zeros and NaN payloads included."""
    return (
        np.array([count], np.int64).tobytes()
        + np.array([stiffness, damping]).tobytes()
        + (wrench.tobytes())
    )


@pytest.mark.parametrize("name", list(ENVS))
def test_kernel_is_bit_for_bit_the_frozen_kernel(name):
    """The optimised kernel returns the bits of the straightforward one it replaced
    (`frozen_kernel.py`) on thousands of seeded poses of every family: its shortcuts skip only
    work that cannot change the result."""
    env = ENVS[name]
    consts, rim, edge = pack(env)
    poses = Poses(env, np.random.default_rng(21))
    seen = Counter()
    for i in range(4200):
        family = FAMILIES[i % len(FAMILIES)]
        R, p = getattr(poses, family)()
        v, w = poses.twist()
        new, old = np.full(6, np.nan), np.full(6, np.nan)
        got = contact_load(consts, rim, edge, R, p, v, w, new)
        want = frozen_contact_load(consts, rim, edge, R, p, v, w, old)
        assert _bits(*got, new) == _bits(*want, old), (family, i, got, want, new, old)
        seen[family] += want[0] > 0
        seen["points"] += want[0]
    # every family but the free one touches in a third of its poses or more
    for family in FAMILIES[:-1]:
        assert seen[family] >= 200, (family, seen)
    assert seen["points"] >= 10_000, seen
