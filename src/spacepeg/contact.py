"""Peg against a plate with a chamfered round hole: Hertz point contacts, Hunt-Crossley damping.

The paper says only that "the contact force model is obtained according to Hertz theory"; this
module fills that gap once (every parameter, value and source: docs/environment.md).

Geometry (world Z up): plate top z = surface_z, plate surface_z - thickness <= z <= surface_z,
|x - cx|, |y - cy| <= plate_half_size; a through-hole of radius a = peg_radius + clearance about
the vertical axis (cx, cy) with a 45-degree chamfer from radius a + chamfer at the top to a at
depth chamfer, both corners rounded with the hole's edge radius r_e (underside and exit are not
modelled). The peg is a cylinder along tool z; the tool origin is the centre of its flat tip,
tool +z points out of the tip, the body spans -length <= z_tool <= 0, the tip edge has a fillet
of the peg's edge radius rho.

Contacts, each a Hertz sphere-on-surface point contact F = K delta^1.5, K = (4/3) E* sqrt(R_eff):

* "rim-plane", "rim-chamfer", "rim-bore": the tip's fillet torus is discretised into n_rim
  spheres of radius rho centred on the circle of radius (peg radius - rho) at z_tool = -rho,
  i.e. the torus' line contact becomes n_rim point contacts. In any meridian half-plane (r, z)
  the hole's material is convex, bounded by the top, chamfer and bore lines joined by the two
  corner arcs: it is the sharp polygon eroded by r_e and dilated by r_e. A sphere therefore
  touches the real surface iff its centre is closer than rho + r_e to the eroded polygon, and
  the closest point, found in the centre's own meridian plane, is exact in 3-D. Contacts on the
  corner arcs count as "rim-chamfer".
* "edge-side": the entry-edge arc is discretised into n_edge spheres of radius r_e on its centre
  circle, against the peg's cylindrical side (-length <= z_tool <= -rho). A rim sphere on the
  same arc hands over to "edge-side" exactly where the arc leaves the fillet: its contact is
  dropped once the normal points up the peg (n . z_tool > 0), so nothing is counted twice.

Refinement (no blind spots between spheres): the penetration of a sphere, as a function of its
angle on its circle (rim spheres on the tip circle, edge spheres on the entry-edge circle),
has its maxima between the fixed spheres in general: up to ~18 um above the nearest sphere's on
the chamfer with 24 rim spheres, and hundreds of micrometres where a rim tilted by a few
degrees crosses the rounded top corner (the depth peaks sharply there). Every sphere that is a
discrete local maximum of that function (strictly above its next neighbour, at least its
previous one) and whose bracket may touch is moved, within +-1 sphere spacing, to the maximum
found by `REFINE_STEPS` golden-section steps, when that is at least REFINE_GAIN (1 nm) deeper.
"May touch" is a guaranteed bound, not a reach: the depth is a 1-Lipschitz distance in the
sphere centre's meridian plane, so along the circle |f'| <= sqrt(r'^2 + z'^2) <= L, with L
from the tilt and the circle's offset from the hole axis (`_rim_slopes`, `_edge_slopes`), and
between two spheres a step h apart f <= (f_a + f_b + L h) / 2 (`_interval_bounds`); a bracket
whose bound on both intervals is <= 0 cannot touch and is skipped. The bound also keeps the
force continuous: the refinement sets in only where the bound, hence the true maximum, is still
below contact. A 50 um reach (`REFINE_REACH`, before issue 35) missed contacts up to 71 um deep
at tilts above 1.1 deg (605 of 8000 onset poses, tests/test_contact.py). The moved sphere keeps
its kind rules and filters. A flat peg (equal depths) is left as it is; where the maximum
crosses the midpoint between two spheres, the moved sphere hands over to its neighbour (equal
depths, mirrored positions). An earlier rule refined only where a parabola through the
neighbours predicted a gain: a tilted peg over the top corner has two maxima 4 degrees either
side of its lowest sphere and a minimum between, the parabola saw none, and the depth jumped
by 2.2 um when the refinement set in, making energy (tests/test_contact_events.py). At the
maximum the depth's derivative along the circle is zero, so the moved sphere's force is still
the gradient of its potential.
tests/test_contact.py checks the model against an independent geometric oracle over 12,000
poses (tilts 0-10 deg, the tip disc anywhere on the plate): no pose whose solids overlap by
more than 0.1 um without a contact force, and no contact depth more than 1 um below the solids'
true overlap. Not modelled: a peg hanging over the plate's outer edge (sphere centres off the
plate square are dropped).

Stiffness: every contact point, rim or edge, has one Hertz constant K = (4/3) E* sqrt(rho),
that of the tip fillet's sphere on a plane. Since the depth of a sphere is a distance (to a
convex profile, or to the peg's side) whose gradient is the contact normal, each point's force
K delta^1.5 n is the gradient of (2/5) K delta^2.5, and the hand-over of a rim sphere to
"edge-side" (below) keeps the depth and K: the elastic contact is conservative, and a rebound
returns exactly the energy the Hunt-Crossley damping leaves it (tests/test_contact_events.py).
A K that followed the local curvatures (Johnson's equivalent radius R_eff from the hole's
curvatures at the contact point) is not: the top corner's meridian curvature 1/r_e drops to 0
where the arc meets the flat top, K jumps by 25 % there, and a peg that lands on the arc and
leaves from the flat rebounded with 27 % more kinetic energy than it arrived with (measured at
10 mm/s before this choice). The price is in K where R_eff differs from rho: on the corner arcs
(R_eff 0.57 mm: K 1.32 times Hertz's), for the entry edge against the peg side (R_eff 0.49
mm: 1.42 times) and on the bore (1.3 % off); a Hertz peak grows as K^(2/5), by 12-15 % there.

Damping (Hunt & Crossley 1975, in Marhefka & Orin's 1999 form lambda = 1.5 alpha K):
F_n = max(0, K delta^1.5 (1 + 1.5 alpha delta_dot)), never adhesive. A free impact
m delta'' = -F_n integrates in closed form, v dv / (1 + 1.5 alpha v) = -(K/m) delta^1.5 d delta,
and the exact restitution, independent of m, K and the exponent, solves (x = 1.5 alpha v_in)
x - ln(1 + x) = -e x - ln(1 - e x); to first order e = 1 - alpha v_in (Hunt & Crossley's law).

Friction: regularised Coulomb F_t = -mu F_n v_t / sqrt(|v_t|^2 + v_eps^2) on the slip velocity
v_t of the contact point, so |F_t| < mu F_n.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

from ._validate import as_array, as_vector, count, finite_scalar, positive_scalar
from .errors import ConfigurationError

__all__ = [
    "ALUMINIUM_6061",
    "KINDS",
    "REFINE_GAIN",
    "REFINE_STEPS",
    "STEEL",
    "SURFACES",
    "ContactState",
    "Environment",
    "HoleGeometry",
    "Material",
    "PegGeometry",
    "contact",
    "contact_load",
    "damping_from_restitution",
    "effective_modulus",
    "hertz_penetration",
    "hertz_stiffness",
    "hunt_crossley_force",
    "restitution_from_damping",
    "surface_mask",
    "surface_name",
]

KINDS = ("rim-plane", "rim-chamfer", "rim-bore", "edge-side")
"""Contact kinds; a point's kind code indexes this tuple."""
SURFACES = ("face", "corner", "chamfer", "entry edge", "bore")
"""The hole's surfaces a contact point can be on, in the order of their bits in a surfaces' bit
set (`surface_mask`, bit i for SURFACES[i]): the plate's flat top ("face"), the rounded top
corner between top and chamfer ("corner"), the 45-degree chamfer line, the rounded entry edge
between chamfer and bore, touched by the peg's side ("edge-side") or by its tip's fillet
("entry edge" both), and the bore."""
_SURFACE_TOLERANCE = 1e-9
"""Relative slack of the chamfer's 45-degree normal in `surface_mask` [-] (its two components
are rounded apart by ~1e-15)."""
REFINE_GAIN = 1e-9
"""Least depth gain [m] for which a sphere is moved to the maximum of its circle's penetration."""
REFINE_STEPS = 16
"""Golden-section steps of that refinement: bracket 2 spacings x 0.618^16 (~3e-4 rad)."""
INV_PHI = (math.sqrt(5.0) - 1.0) / 2.0
_S2 = math.sqrt(2.0)
_EMPTY3, _EMPTY, _ZERO6 = np.zeros((0, 3)), np.zeros(0), np.zeros(6)
for _a in (_EMPTY3, _EMPTY, _ZERO6):
    _a.flags.writeable = False  # shared by every no-contact state
_FACE_NR, _FACE_NZ = np.array([0.0, -1.0, -1.0 / _S2]), np.array([1.0, 0.0, 1.0 / _S2])
try:  # what np.einsum calls (optimize=False), without its Python wrapper: same kernel, same bits
    from numpy._core.multiarray import c_einsum as _einsum
except ImportError:  # pragma: no cover - numpy < 2
    _einsum = np.einsum


def _set(obj: object, **values: object) -> None:
    for key, val in values.items():
        object.__setattr__(obj, key, val)


def _material(value: object, name: str) -> None:
    if not isinstance(value, Material):
        raise ConfigurationError(f"{name} = {value!r}; expected a Material")


@dataclass(frozen=True)
class Material:
    """Isotropic elastic material: Young's modulus [Pa] > 0, Poisson ratio [-] in (-1, 0.5)."""

    youngs_modulus: float
    poisson: float

    def __post_init__(self) -> None:
        nu = finite_scalar(self.poisson, "poisson")
        e = positive_scalar(self.youngs_modulus, "youngs_modulus")
        if not -1.0 < nu < 0.5:
            raise ConfigurationError(f"poisson = {nu}; expected -1 < poisson < 0.5")
        _set(self, youngs_modulus=e, poisson=nu)


STEEL = Material(200e9, 0.30)
"""Peg: structural/stainless steel (E 193-210 GPa, nu 0.27-0.30)."""
ALUMINIUM_6061 = Material(69e9, 0.33)
"""Plate: aluminium 6061-T6 (E 68.9 GPa, nu 0.33), as paper.ALUMINIUM_E."""


@dataclass(frozen=True)
class PegGeometry:
    """Cylindrical peg: radius, tip-to-flange length and tip-edge fillet radius [m].

    `mass` [kg] (the paper's 5 kg) does not enter the contact law; the plant's contact
    sub-steps resolve omega_c = sqrt(k_contact / mass) with it.
    """

    radius: float = 0.020
    length: float = 0.092
    edge_radius: float = 1.0e-3
    material: Material = STEEL
    mass: float = 5.0

    def __post_init__(self) -> None:
        r, length = positive_scalar(self.radius, "radius"), positive_scalar(self.length, "length")
        rho = positive_scalar(self.edge_radius, "edge_radius")
        if rho >= min(r, length):
            raise ConfigurationError(
                f"edge_radius = {rho} m; expected below the radius {r} m and length {length} m"
            )
        _material(self.material, "material")
        _set(self, radius=r, length=length, edge_radius=rho)
        _set(self, mass=positive_scalar(self.mass, "mass"))


@dataclass(frozen=True)
class HoleGeometry:
    """Plate with a chamfered round through-hole; lengths [m], see the module docstring.

    The hole is made for a peg of radius `peg_radius` (radius = peg_radius + clearance, a radial
    clearance); `edge_radius` rounds both hole corners; `insertion_depth` is the tip depth below
    the surface at the end of the insertion (destination_z).
    """

    center: tuple[float, float] = (0.0, 0.0)
    surface_z: float = 0.4897
    clearance: float = 0.2e-3
    chamfer: float = 3.0e-3
    thickness: float = 0.030
    plate_half_size: float = 0.060
    insertion_depth: float = 0.020
    material: Material = ALUMINIUM_6061
    peg_radius: float = 0.020
    edge_radius: float = 0.5e-3

    def __post_init__(self) -> None:
        c = as_vector(self.center, "center", 2)
        _set(
            self,
            center=(float(c[0]), float(c[1])),
            surface_z=finite_scalar(self.surface_z, "surface_z"),
        )
        for name in ("clearance", "chamfer", "thickness", "plate_half_size", "insertion_depth",
                     "peg_radius", "edge_radius"):  # fmt: skip
            _set(self, **{name: positive_scalar(getattr(self, name), name)})
        if max(self.chamfer, self.insertion_depth) >= self.thickness:
            raise ConfigurationError(
                f"chamfer = {self.chamfer} m, insertion_depth = {self.insertion_depth} m;"
                f" expected both below the plate thickness {self.thickness} m"
            )
        if self.edge_radius > self.chamfer:
            raise ConfigurationError(
                f"edge_radius = {self.edge_radius} m; expected at most the chamfer {self.chamfer} m"
            )
        if self.outer_radius >= self.plate_half_size:
            raise ConfigurationError(
                f"hole outer radius {self.outer_radius} m; expected below plate_half_size ="
                f" {self.plate_half_size} m (the hole must lie inside the plate)"
            )
        _material(self.material, "material")

    @property
    def radius(self) -> float:
        """Bore radius a = peg_radius + clearance [m]."""
        return self.peg_radius + self.clearance

    @property
    def outer_radius(self) -> float:
        """Radius at which the flat top begins: a + chamfer + (sqrt2 - 1) edge_radius [m]."""
        return self.radius + self.chamfer + (_S2 - 1.0) * self.edge_radius

    @property
    def destination_z(self) -> float:
        """Tip height at full insertion, surface_z - insertion_depth [m]."""
        return self.surface_z - self.insertion_depth

    @property
    def capture_range(self) -> float:
        """Conservative capture range chamfer + clearance [m].

        Up to this lateral axis offset a flat, sharp-edged peg lands inside the chamfer's outer
        circle, where the 45-degree cone guides it in for any mu < 1. Both edge roundings widen
        the range; `Environment.capture_range` is the exact value of this contact model.
        """
        return self.chamfer + self.clearance


class _Cache:
    """Constants of `contact`, derived once per Environment."""

    __slots__ = (
        "alpha", "bottom", "ck", "code_edge", "ctr", "cx", "cy", "edge", "k", "k_edge",
        "l2", "rb", "rim", "rim_radius", "ub", "v_eps2", "zc",
    )  # fmt: skip

    alpha: float
    bottom: float
    ck: float
    code_edge: np.ndarray
    ctr: np.ndarray
    cx: float
    cy: float
    edge: np.ndarray
    k: _Constants
    k_edge: np.ndarray
    l2: float
    rb: float
    rim: np.ndarray
    rim_radius: float
    ub: float
    v_eps2: float
    zc: float


class _Constants:
    """The scalars of the vectorised hot paths as read-only 0-d float64 arrays.

    numpy combines an array with a 0-d array faster than with a Python float (no conversion
    per call); the values, hence every result, are the same.
    """

    def __init__(self, **values: float) -> None:
        for key, val in values.items():
            a = np.array(val, dtype=float)
            a.flags.writeable = False
            setattr(self, key, a)

    if TYPE_CHECKING:  # the attributes are set from the keyword names

        def __getattr__(self, name: str) -> np.ndarray: ...


@dataclass(frozen=True)
class Environment:
    """Peg, plate and contact-law parameters (defaults: docs/environment.md).

    Attributes:
        peg, hole: the two bodies; hole.peg_radius must equal peg.radius.
        friction: Coulomb coefficient mu [-] >= 0.
        friction_velocity: slip speed v_eps of the friction regularisation [m/s] > 0.
        restitution: coefficient of restitution e in (0, 1] of a free impact at
            `restitution_speed` [m/s]; it fixes the Hunt-Crossley alpha (`damping` [s/m]).
        n_rim, n_edge: number of rim / entry-edge spheres (>= 3).
    """

    peg: PegGeometry = field(default_factory=PegGeometry)
    hole: HoleGeometry = field(default_factory=HoleGeometry)
    friction: float = 0.2
    friction_velocity: float = 1.0e-3
    restitution: float = 0.8
    restitution_speed: float = 1.0
    n_rim: int = 24
    n_edge: int = 36
    _c: _Cache = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.peg, PegGeometry) or not isinstance(self.hole, HoleGeometry):
            raise ConfigurationError("peg, hole must be a PegGeometry and a HoleGeometry")
        mu, e = (
            finite_scalar(self.friction, "friction"),
            finite_scalar(self.restitution, "restitution"),
        )
        if mu < 0 or not 0.0 < e <= 1.0:
            raise ConfigurationError(f"friction = {mu}, restitution = {e}; expected mu >= 0 and"
                                     " 0 < e <= 1")  # fmt: skip
        v_eps = positive_scalar(self.friction_velocity, "friction_velocity")
        v_ref = positive_scalar(self.restitution_speed, "restitution_speed")
        _set(self, friction=mu, restitution=e, friction_velocity=v_eps, restitution_speed=v_ref)
        _set(self, n_rim=count(self.n_rim, "n_rim", 3), n_edge=count(self.n_edge, "n_edge", 3))
        peg, hole = self.peg, self.hole
        if abs(hole.peg_radius - peg.radius) > 1e-12:
            raise ConfigurationError(
                f"hole.peg_radius = {hole.peg_radius} m differs from peg.radius = {peg.radius} m;"
                " expected the hole to be made for this peg"
            )
        rho, re, a, (cx, cy) = peg.edge_radius, hole.edge_radius, hole.radius, hole.center
        c = _Cache()
        c.cx, c.cy, c.ctr, c.v_eps2 = cx, cy, np.array([cx, cy, 0.0]), v_eps**2
        c.alpha = damping_from_restitution(e, v_ref)
        c.ck = 4.0 / 3.0 * effective_modulus(peg.material, hole.material)
        # every contact point has the fillet's K on a plane, rim and edge alike (module
        # docstring: the elastic contact is then conservative, hand-overs included)
        k_edge = c.ck / math.sqrt(math.sqrt((1.0 / rho) * (0.0 + 1.0 / rho)))
        c.k_edge, c.code_edge = np.full(self.n_edge, k_edge), np.full(self.n_edge, 3, np.int8)
        c.rim_radius = peg.radius - rho
        th = 2.0 * np.pi * np.arange(self.n_rim) / self.n_rim
        c.rim = np.column_stack([(peg.radius - rho) * np.cos(th), (peg.radius - rho) * np.sin(th),
                                 np.full(self.n_rim, -rho)])  # fmt: skip
        # eroded profile: bore line r = rb up to the entry-edge arc centre (rb, zc), a 45-degree
        # segment to the top arc centre (rb + ub, zc + ub), then the top line; l2 = 2 ub
        c.rb, c.zc = a + re, hole.surface_z - hole.chamfer - (_S2 - 1.0) * re
        c.ub = hole.outer_radius - c.rb
        c.l2, c.bottom = 2.0 * c.ub, hole.surface_z - hole.thickness
        ph = 2.0 * np.pi * np.arange(self.n_edge) / self.n_edge
        c.edge = np.column_stack([cx + c.rb * np.cos(ph), cy + c.rb * np.sin(ph),
                                  np.full(self.n_edge, c.zc)])  # fmt: skip
        c.k = _Constants(
            zero=0.0, half=0.5, one=1.0, quarter=-0.25, tiny=1e-24, min_depth=1e-12, stiff=1.5,
            rb=c.rb, zc=c.zc, ub=c.ub, l2=c.l2, reach=rho + re, rho=rho, re=re,
            inv_rho=1.0 / rho, inv_re=1.0 / re, ck=c.ck, side=peg.radius + re,
            neg_rho=-rho, neg_length=-peg.length, hc=1.5 * c.alpha, mu=mu, v_eps2=c.v_eps2,
        )  # fmt: skip
        _set(self, _c=c)

    @classmethod
    def default(cls, center: tuple[float, float] = (0.0, 0.0)) -> Environment:
        """The project's environment with the hole axis at `center` [m]."""
        return cls(hole=HoleGeometry(center=center))

    def with_center(self, xy: tuple[float, float]) -> Environment:
        """A copy with the hole axis moved to `xy` [m] (world XY)."""
        return replace(self, hole=replace(self.hole, center=xy))

    @property
    def derived(self) -> _Cache:
        """The constants derived once from the geometry and materials (stiffnesses, sphere
        centres, ...), for the compiled contact kernels. Read-only."""
        return self._c

    @property
    def damping(self) -> float:
        """Hunt-Crossley alpha [s/m] that gives `restitution` at `restitution_speed`."""
        return self._c.alpha

    @property
    def capture_range(self) -> float:
        """Largest axis offset [m] from which a flat peg pressed straight down slides in.

        The outermost rim sphere rests on the rounded top corner of the chamfer; the peg slides
        inward while the contact normal leans more than atan(mu) toward the axis (outside the
        friction cone): offset < clearance + chamfer + (sqrt2 - 1) r_e + rho - (rho + r_e)
        sin(atan mu). For mu >= 1 the 45-degree chamfer cannot guide: the range is the clearance.
        """
        mu, hole, rho = self.friction, self.hole, self.peg.edge_radius
        if mu >= 1.0:
            return hole.clearance
        lean = (rho + hole.edge_radius) * mu / math.sqrt(1.0 + mu * mu)
        return hole.outer_radius - hole.peg_radius + rho - lean


@dataclass(frozen=True, eq=False)
class ContactState:
    """Contacts of one configuration: k points, world axes. Arrays may be read-only.

    Attributes:
        wrench: (6,) [force N; torque N m] the environment applies on the peg, torque about
            the tool origin.
        points: (k, 3) contact points [m], midway through the overlap.
        normals: (k, 3) unit normals pointing from the environment into the peg.
        depths: (k,) penetrations [m] > 0.
        normal_forces: (k,) normal force magnitudes [N] >= 0.
        forces: (k, 3) force at each point, normal plus friction [N].
        kinds: the kind of each point, from `KINDS`.
    """

    wrench: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    depths: np.ndarray
    normal_forces: np.ndarray
    forces: np.ndarray
    kinds: tuple[str, ...]

    @property
    def in_contact(self) -> bool:
        """True if at least one point touches."""
        return len(self.kinds) > 0

    @property
    def normal_force_total(self) -> float:
        """Sum of the normal force magnitudes [N]."""
        return float(self.normal_forces.sum())


_NO_CONTACT = ContactState(_ZERO6, _EMPTY3, _EMPTY3, _EMPTY, _EMPTY, _EMPTY3, ())


def effective_modulus(material_a: Material, material_b: Material) -> float:
    """Hertz contact modulus E* = 1 / ((1 - nu_a^2)/E_a + (1 - nu_b^2)/E_b) [Pa]."""
    return 1.0 / (
        (1.0 - material_a.poisson**2) / material_a.youngs_modulus
        + (1.0 - material_b.poisson**2) / material_b.youngs_modulus
    )


def hertz_stiffness(
    material_a: Material, material_b: Material, radius_a: float, radius_b: float = math.inf
) -> float:
    """Hertz constant K = (4/3) E* sqrt(R_eff) [N/m^1.5], 1/R_eff = 1/radius_a + 1/radius_b.

    Radii of curvature [m] are negative for a concave surface and inf for a plane; the sum of
    curvatures must be > 0.
    """
    inv = 1.0 / finite_scalar(radius_a, "radius_a") + 1.0 / float(radius_b)
    if not inv > 0.0:
        raise ConfigurationError(
            f"1/radius_a + 1/radius_b = {inv} 1/m (radii {radius_a}, {radius_b} m); expected > 0"
        )
    return 4.0 / 3.0 * effective_modulus(material_a, material_b) / math.sqrt(inv)


def hertz_penetration(force: float, stiffness: float) -> float:
    """Static Hertz penetration delta = (F / K)^(2/3) [m] under a load F >= 0 [N], K [N/m^1.5]."""
    f = finite_scalar(force, "force")
    if f < 0:
        raise ConfigurationError(f"force = {f} N; expected >= 0")
    return (f / positive_scalar(stiffness, "stiffness")) ** (2.0 / 3.0)


def hunt_crossley_force(
    stiffness: float | NDArray[np.float64],
    delta: float | NDArray[np.float64],
    delta_dot: float | NDArray[np.float64],
    damping: float | NDArray[np.float64],
) -> float | NDArray[np.float64]:
    """Hunt-Crossley normal force max(0, K delta^1.5 (1 + 1.5 alpha delta_dot)) [N].

    All arguments are scalars or broadcastable arrays.

    Args:
        stiffness: K [N/m^1.5]. delta: penetration [m] (no force for delta <= 0).
        delta_dot: penetration rate [m/s], > 0 approaching. damping: alpha [s/m].
    """
    d = np.maximum(delta, 0.0)
    return np.maximum(stiffness * d * np.sqrt(d) * (1.0 + 1.5 * damping * delta_dot), 0.0)


def restitution_from_damping(damping: float, impact_speed: float) -> float:
    """Exact restitution of a free Hunt-Crossley impact, alpha [s/m] at `impact_speed` [m/s].

    Solves x - ln(1 + x) = -e x - ln(1 - e x), x = 1.5 alpha v_in (module docstring).
    """
    alpha = finite_scalar(damping, "damping")
    if alpha < 0:
        raise ConfigurationError(f"damping = {alpha} s/m; expected >= 0")
    x = 1.5 * alpha * positive_scalar(impact_speed, "impact_speed")
    if x < 1e-7:  # the series e = 1 - 2x/3 is exact to O(x^2) here
        return 1.0 - 2.0 * x / 3.0
    lhs = x - math.log1p(x)
    # with e x = 1 - exp(-s) the rebound side is s - 1 + exp(-s): finite and monotone in s
    s = brentq(lambda s: s + math.expm1(-s) - lhs, 0.0, lhs + 1.0, xtol=1e-18, rtol=1e-15)
    return -math.expm1(-s) / x


def damping_from_restitution(restitution: float, impact_speed: float) -> float:
    """Hunt-Crossley alpha [s/m] whose free impact at `impact_speed` [m/s] rebounds with e."""
    e = finite_scalar(restitution, "restitution")
    if not 0.0 < e <= 1.0:
        raise ConfigurationError(f"restitution = {e}; expected 0 < e <= 1")
    v = positive_scalar(impact_speed, "impact_speed")
    if e > 1.0 - 1e-7:
        return (1.0 - e) / v

    def gap(s: float) -> float:  # same substitution e x = 1 - exp(-s)
        x = -math.expm1(-s) / e
        return x - math.log1p(x) - s - math.expm1(-s)

    # gap > 0 for small x (series (1 - e^2) x^2 / 2 - ...) and < 0 once s > 1/e + 1 > x
    lo = -math.log1p(-0.1 * e * (1.0 - e * e) / (1.0 + e**3))
    s = brentq(gap, lo, 1.0 / e + 2.0, xtol=1e-18, rtol=1e-15)
    return -math.expm1(-s) / e / (1.5 * v)


def _inputs(
    rotation: ArrayLike,
    position: ArrayLike,
    linear_velocity: ArrayLike,
    angular_velocity: ArrayLike,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    R = np.asarray(rotation, dtype=float)
    p, v, w = (np.asarray(x, dtype=float) for x in (position, linear_velocity, angular_velocity))
    # fast path: one shape and one finiteness test; on failure the validators raise with names
    if R.shape == (3, 3) and p.shape == v.shape == w.shape == (3,):
        if math.isfinite(sum(R.ravel().tolist() + p.tolist() + v.tolist() + w.tolist())):
            return R, p, v, w
    as_array(R, "rotation", (3, 3))
    for x, name in ((p, "position"), (v, "linear_velocity"), (w, "angular_velocity")):
        as_vector(x, name, 3)
    return R, p, v, w  # finite entries whose sum overflowed


def _golden(f: Callable[[float], float], x0: float, f0: float, half: float) -> tuple[float, float]:
    """Maximum of f on [x0 - half, x0 + half] by REFINE_STEPS golden-section steps.

    Returns the best evaluated (x, f(x)), (x0, f0) included. The kernel's twin
    (`_plant_kernels._golden_rim` / `_golden_edge`) takes the same steps in the same order.
    """
    a, b = x0 - half, x0 + half
    x1, x2 = b - INV_PHI * (b - a), a + INV_PHI * (b - a)
    f1, f2 = f(x1), f(x2)
    bx, bf = x0, f0
    for _ in range(REFINE_STEPS):
        if f1 > bf:
            bx, bf = x1, f1
        if f2 > bf:
            bx, bf = x2, f2
        if f1 < f2:
            a, x1, f1 = x1, x2, f2
            x2 = a + INV_PHI * (b - a)
            f2 = f(x2)
        else:
            b, x2, f2 = x2, x1, f1
            x1 = b - INV_PHI * (b - a)
            f1 = f(x1)
    if f1 > bf:
        bx, bf = x1, f1
    if f2 > bf:
        bx, bf = x2, f2
    return bx, bf


def _candidates(f: np.ndarray, bound: np.ndarray) -> list[int]:
    """Discrete local maxima of the cyclic depths f worth refining (module docstring): those
    whose bracket may touch, bound[k] > 0 on either side (bound: `_interval_bounds`)."""
    fm, fp = np.roll(f, 1), np.roll(f, -1)
    near = np.maximum(bound, np.roll(bound, 1)) > 0.0
    return ((f >= fm) & (f > fp) & near).nonzero()[0].tolist()


def _interval_bounds(f: np.ndarray, slope: np.ndarray | float, step: float) -> np.ndarray:
    """Upper bound [m] of the depth between spheres k and k + 1 (cyclic), (n,).

    f [m] the spheres' depths, slope [m/rad] a bound on |d depth / d angle| over each
    interval, step [rad] the spacing: a function of slope at most L between two samples
    f_a, f_b a step h apart never exceeds (f_a + f_b + L h) / 2.
    """
    return 0.5 * (f + np.roll(f, -1) + slope * step)


def _rim_slopes(
    c: _Cache, R: np.ndarray, p: np.ndarray, r: np.ndarray, z: np.ndarray
) -> np.ndarray:
    """Bound [m/rad] on |d depth / d phi| of a rim sphere between spheres k and k + 1, (n,).

    The depth is a distance in the sphere centre's meridian plane (r, z) (1-Lipschitz), so
    |f'| <= sqrt(r'^2 + z'^2) along the centre circle c(phi) = P + rc (cos e1 + sin e2). With
    beta the tilt and o the distance of P from the hole axis [m]: |z'| <= rc sin(beta) and
    r r' = c_xy . c_xy' = rc o_xy . t + rc^2 (terms of amplitude sin^2(beta) / 2), so
    |r'| <= min(rc, (rc o + rc^2 sin^2(beta) / 2) / r), r bounded below on the interval by
    min(r_a, r_b) - rc h / 2. Where the whole interval lies over the flat top (r >= rb + ub
    and z above the top line there), the depth depends on z alone: the bound is rc sin(beta).
    r, z: the spheres' centres' distances from the hole axis and heights [m].
    """
    rc, rho, n = c.rim_radius, float(c.k.rho), len(r)
    h = 2.0 * math.pi / n
    sin2 = max(0.0, 1.0 - float(R[2, 2]) ** 2)
    lz = rc * math.sqrt(sin2)
    o = math.hypot(float(p[0] - rho * R[0, 2]) - c.cx, float(p[1] - rho * R[1, 2]) - c.cy)
    a = rc * o + 0.5 * rc * rc * sin2
    r_lo = np.minimum(r, np.roll(r, -1)) - 0.5 * rc * h
    z_lo = np.minimum(z, np.roll(z, -1)) - 0.5 * lz * h
    lr = np.where(r_lo * rc > a, a / np.maximum(r_lo, 1e-300), rc)
    flat = (r_lo >= c.rb + c.ub) & (z_lo >= c.zc + c.ub)
    return np.where(flat, lz, np.sqrt(lr * lr + lz * lz))


def _edge_slopes(c: _Cache, p: np.ndarray, zt: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Bound [m/rad] on |d depth / d psi| of an entry-edge sphere between spheres k and k + 1.

    The depth is side - d, d the centre's distance from the peg axis; along the edge circle
    e(psi) = C + rb (cos, sin, 0): d d' = rb (w . t - rb (u . zt)(t . zt)), w the offset of C
    from the peg axis (|w| = e0), so |d'| <= min(rb, rb (e0 + rb sin^2(beta) / 2) / d), d
    bounded below on the interval by min(d_a, d_b) - rb h / 2. d: the spheres' distances [m].
    """
    rb, n = c.rb, len(d)
    h = 2.0 * math.pi / n
    zx, zy, zz = (float(x) for x in zt)
    sin2 = max(0.0, 1.0 - zz * zz)
    za0 = (c.cx - float(p[0])) * zx + (c.cy - float(p[1])) * zy + (c.zc - float(p[2])) * zz
    e0 = math.hypot(float(p[0]) + za0 * zx - c.cx, float(p[1]) + za0 * zy - c.cy,
                    float(p[2]) + za0 * zz - c.zc)  # fmt: skip
    b = rb * (e0 + 0.5 * rb * sin2)
    d_lo = np.minimum(d, np.roll(d, -1)) - 0.5 * rb * h
    return np.where(d_lo * rb > b, b / np.maximum(d_lo, 1e-300), rb)


def _rim_depth_at(c: _Cache, R: Sequence[Sequence[float]], p: Sequence[float], phi: float) -> float:
    """Depth [m] of the rim sphere at angle phi [rad] of the tip circle (scalar, as `_rim`)."""
    rc, rho = c.rim_radius, float(c.k.rho)
    a0, a1, a2 = rc * math.cos(phi), rc * math.sin(phi), -rho
    x = a0 * R[0][0] + a1 * R[0][1] + a2 * R[0][2] + (p[0] - c.cx)
    y = a0 * R[1][0] + a1 * R[1][1] + a2 * R[1][2] + (p[1] - c.cy)
    z = a0 * R[2][0] + a1 * R[2][1] + a2 * R[2][2] + p[2]
    return _profile_depth(c, math.sqrt(x * x + y * y), z)


def _profile_depth(c: _Cache, r: float, z: float) -> float:
    """Depth rho + r_e - dist of a sphere centre (r, z) from the eroded profile (scalar)."""
    reach = float(c.k.reach)
    u, s = r - c.rb, z - c.zc
    h = min(max(u + s, 0.0), c.l2) * 0.5
    nr, nz = min(u, c.ub) - h, max(s, 0.0) - h
    if nr > nz:  # inside: the nearest face
        return reach + max(s - c.ub, -u, (s - u) / _S2)
    return reach - math.sqrt(nr * nr + nz * nz)


def _refine_rim(
    c: _Cache,
    R: np.ndarray,
    p: np.ndarray,
    rel: np.ndarray,
    r: np.ndarray,
    u: np.ndarray,
    s: np.ndarray,
    dist: np.ndarray,
    ins: np.ndarray,
) -> bool:
    """Move rim sphere centres `rel` (in place) to their circle's local maxima of depth."""
    f = c.k.reach - dist
    if np.count_nonzero(ins):
        g = np.maximum(np.maximum(s - c.ub, -u), (s - u) / _S2)
        f = np.where(ins, c.k.reach + g, f)
    step = 2.0 * math.pi / len(f)
    slope = _rim_slopes(c, R, p, r, rel[:, 2])
    todo = _candidates(f, _interval_bounds(f, slope, step))
    if not todo:
        return False
    Rl, pl = R.tolist(), p.tolist()
    moved = False
    for j in todo:
        phi, best = _golden(lambda x: _rim_depth_at(c, Rl, pl, x), j * step, float(f[j]), step)
        if best - f[j] >= REFINE_GAIN:
            rc, rho = c.rim_radius, float(c.k.rho)
            local = np.array([rc * math.cos(phi), rc * math.sin(phi), -rho])
            rel[j] = np.dot(R, local) + (p - c.ctr)
            moved = True
    return moved


def _edge_depth_at(
    c: _Cache, p: Sequence[float], zt: Sequence[float], axial: bool, psi: float
) -> float:
    """Depth [m] of the entry-edge sphere at angle psi [rad] against the peg side (scalar)."""
    k = c.k
    qx = c.cx + c.rb * math.cos(psi) - p[0]
    qy = c.cy + c.rb * math.sin(psi) - p[1]
    qz = c.zc - p[2]
    za = qx * zt[0] + qy * zt[1] + qz * zt[2]
    if axial and not (float(k.neg_length) <= za <= float(k.neg_rho)):
        return -1.0
    return float(k.side) - math.sqrt(max(qx * qx + qy * qy + qz * qz - za * za, 1e-24))


def _rim_geometry(rel: np.ndarray, k: _Constants) -> tuple[np.ndarray, ...]:
    """Rim sphere centres `rel` (hole frame, (m, 3)) against the eroded profile: r their radius
    from the hole axis, (u, s) the radial and axial coordinates from the chamfer's corner,
    t2 = u + s, (nr, nz) the offset from the profile's closest point and its length dist [m],
    each (m,)."""
    r = np.hypot(rel[:, 0], rel[:, 1])
    u, s = r - k.rb, rel[:, 2] - k.zc
    # closest point of the eroded profile: (u + s) / 2 is the chamfer coordinate over sqrt2,
    # clipped to the segment; the min / max move it onto the bore (s < 0) or top (u > ub) line
    t2 = u + s
    h = np.minimum(np.maximum(t2, k.zero), k.l2) * k.half
    nr, nz = np.minimum(u, k.ub) - h, np.maximum(s, k.zero) - h
    return r, u, s, t2, nr, nz, np.hypot(nr, nz)


def _rim(
    c: _Cache, R: np.ndarray, p: np.ndarray, zt: np.ndarray, far: float, low: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """Rim spheres against the eroded hole profile -> (points, normals, depths, K, bore, top).

    `bore` and `top` mark the points on the bore and top lines (the kind codes, `_codes`).
    Constants come from `c.k` as 0-d arrays: cheaper operands than Python floats.
    """
    k = c.k
    rel = np.dot(c.rim, R.T)
    rel += p - c.ctr  # sphere centres; x, y relative to the hole axis
    r, u, s, t2, nr, nz, dist = _rim_geometry(rel, k)
    if _refine_rim(c, R, p, rel, r, u, s, dist, nr > nz):  # some centres moved: their geometry anew
        r, u, s, t2, nr, nz, dist = _rim_geometry(rel, k)
    # nr <= 0 <= nz for every centre outside the profile and nr > nz for every one inside
    j = ((dist < k.reach) | (nr > nz)).nonzero()[0]
    if not j.size:
        return None
    nr, nz, dist, r, u, s, t2 = nr[j], nz[j], dist[j], r[j], u[j], s[j], t2[j]
    rel, ins = rel.take(j, 0), nr > nz
    nr, nz, bore, top = nr / dist, nz / dist, s <= k.zero, u >= k.ub
    v2 = (t2 <= k.zero) > bore  # on the entry-edge arc
    if np.count_nonzero(ins):  # more than rho + r_e deep: push out along the nearest face
        g = np.stack([s - c.ub, -u, (s - u) / _S2])
        face = g.argmax(axis=0)
        nr, nz = np.where(ins, _FACE_NR[face], nr), np.where(ins, _FACE_NZ[face], nz)
        dist = np.where(ins, g.max(axis=0), dist)
        bore, top = np.where(ins, face == 1, bore), np.where(ins, face == 0, top)
        v2 = v2 & ~ins
    n = rel * (nr / r)[:, None]  # radial part; z replaced next
    n[:, 2] = nz
    if far or low or np.count_nonzero(v2):
        # the entry-edge arc beyond the fillet belongs to "edge-side"; the plate is a square
        # of half-size `far` (0: no sphere can be off it); nothing below the plate (`low`)
        keep = ~(v2 & (n @ zt > 0.0))
        if far:
            keep &= (np.abs(rel[:, 0]) <= far) & (np.abs(rel[:, 1]) <= far)
        if low:
            keep &= rel[:, 2] > c.bottom
        j = keep.nonzero()[0]
        if not j.size:
            return None
        n, rel, dist, nr, r, bore, top = [x[j] for x in (n, rel, dist, nr, r, bore, top)]
    depth = k.reach - dist
    lever = k.rho - k.half * depth
    # one K for every rim point, the fillet's on a plane (module docstring: conservative)
    stiff = np.broadcast_to(k.ck / np.sqrt(np.sqrt(k.inv_rho * (k.zero + k.inv_rho))), depth.shape)
    return (rel + c.ctr) - lever[:, None] * n, n, depth, stiff, bore, top


def _edge(
    c: _Cache, p: np.ndarray, zt: np.ndarray, axial: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """Entry-edge spheres against the peg side -> (points, normals, depths, K)."""
    k = c.k
    edge = c.edge
    wv = edge - p
    za = np.dot(wv, zt)
    d = np.sqrt(np.maximum(_einsum("ij,ij->i", wv, wv) - za * za, k.tiny))
    depth = k.side - d
    ok = (za <= k.neg_rho) & (za >= k.neg_length) if axial else None
    step = 2.0 * math.pi / len(depth)
    # the bound from the unfiltered depths: the filtered ones never exceed them
    bound = _interval_bounds(depth, _edge_slopes(c, p, zt, d), step)
    todo = _candidates(depth if ok is None else np.where(ok, depth, -1.0), bound)
    if todo:  # move edge spheres to their circle's local maxima of depth
        pl, zl = p.tolist(), zt.tolist()
        for i in todo:
            psi, best = _golden(lambda x: _edge_depth_at(c, pl, zl, axial, x), i * step,
                                float(depth[i]), step)  # fmt: skip
            if best - depth[i] >= REFINE_GAIN:
                if edge is c.edge:
                    edge = edge.copy()
                edge[i] = (c.cx + c.rb * math.cos(psi), c.cy + c.rb * math.sin(psi), c.zc)
        if edge is not c.edge:
            wv = edge - p
            za = np.dot(wv, zt)
            d = np.sqrt(np.maximum(_einsum("ij,ij->i", wv, wv) - za * za, k.tiny))
            depth = k.side - d
            ok = (za <= k.neg_rho) & (za >= k.neg_length) if axial else None
    hit = depth > k.zero
    if ok is not None:  # some edge points may lie beyond the peg's cylindrical side
        hit &= ok
    j = hit.nonzero()[0]
    if not j.size:
        return None
    depth, d, za = depth[j], d[j], za[j]
    n = (za[:, None] * zt - wv.take(j, 0)) / d[:, None]
    pts = edge.take(j, 0) + (k.re - k.half * depth)[:, None] * n
    return pts, n, depth, c.k_edge[: j.size]


def _points(env: Environment, R: np.ndarray, p: np.ndarray) -> tuple | None:
    """Contact points of a pose (unchecked inputs) -> (pts, normals, depths, K, parts) or None.

    `parts` lists each part's (size, bore, top) for `_codes`; bore is None for the edge part.
    """
    peg, hole, c = env.peg, env.hole, env._c
    (_, _, zx), (_, _, zy), (_, _, zz) = R.tolist()
    px, py, pz = p.tolist()
    sin_tilt = math.sqrt(max(0.0, 1.0 - zz * zz))
    # scalar bounds first: the sharp-edged cylinder's lowest point bounds the peg from below
    low = pz + min(0.0, -peg.length * zz) - peg.radius * sin_tilt
    if low >= hole.surface_z:
        return None
    zt, rho, re = R[:, 2], peg.edge_radius, hole.edge_radius
    rim = edge = None
    # rim centres lie within (radius - rho) of the tip circle's centre: all inside the bore?
    reach_r = math.hypot(px - rho * zx - c.cx, py - rho * zy - c.cy) + peg.radius - rho
    if reach_r > hole.radius - rho:
        far = hole.plate_half_size if reach_r > hole.plate_half_size else 0.0
        rim = _rim(c, R, p, zt, far, low <= c.bottom)
    if low < c.zc + re:  # the peg reaches down to the entry edge
        # edge point j = C + rb (cos, sin, 0), C the edge circle's centre: its axial coordinate
        # is za0 + rb (cos, sin) . zt_xy and its distance from the axis >= rb |zz| - e0, with
        # za0 and e0 the axial coordinate of C and its distance from the axis
        za0 = (c.cx - px) * zx + (c.cy - py) * zy + (c.zc - pz) * zz
        e0 = math.hypot(px + za0 * zx - c.cx, py + za0 * zy - c.cy, pz + za0 * zz - c.zc)
        if c.rb * abs(zz) - e0 < peg.radius + re:
            span = c.rb * sin_tilt
            axial = za0 + span > -rho or za0 - span < -peg.length
            edge = _edge(c, p, zt, axial)
    if rim is None:
        return None if edge is None else (*edge, ((len(edge[2]), None, None),))
    if edge is None:
        return (*rim[:4], ((len(rim[2]), rim[4], rim[5]),))
    parts = ((len(rim[2]), rim[4], rim[5]), (len(edge[2]), None, None))
    return (*[np.concatenate(x) for x in zip(rim[:4], edge, strict=True)], parts)


def _codes(c: _Cache, parts: tuple) -> np.ndarray:
    """KINDS indices of the points, from `_points`' parts."""
    codes = [
        c.code_edge[:size] if bore is None else bore.view(np.int8) - top.view(np.int8) + 1
        for size, bore, top in parts
    ]  # rim: plane, chamfer or bore
    return codes[0] if len(codes) == 1 else np.concatenate(codes)


def _load(
    env: Environment,
    pts: np.ndarray,
    n: np.ndarray,
    depth: np.ndarray,
    stiff: np.ndarray,
    p: np.ndarray,
    v: np.ndarray,
    w: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hunt-Crossley normal forces, friction and the wrench -> (fn, forces, wrench)."""
    k = env._c.k
    arm = pts - p
    wx, wy, wz = w.tolist()
    vel = v + np.dot(arm, np.array([[0.0, wz, -wy], [-wz, 0.0, wx], [wy, -wx, 0.0]]))  # v + w x arm
    vn = _einsum("ij,ij->i", vel, n)  # minus the penetration rate
    slip = vel - vn[:, None] * n
    fn = np.maximum(stiff * depth * np.sqrt(depth) * (k.one - k.hc * vn), k.zero)
    drag = k.mu * fn / np.sqrt(_einsum("ij,ij->i", slip, slip) + k.v_eps2)
    forces = fn[:, None] * n - drag[:, None] * slip
    m = np.dot(arm.T, forces).ravel().tolist()  # sum of arm_k forces_k^T; skew part: torque
    fx, fy, fz = np.add.reduce(forces, 0).tolist()
    return fn, forces, np.array([fx, fy, fz, m[5] - m[7], m[6] - m[2], m[1] - m[3]])


def contact(
    env: Environment,
    rotation: ArrayLike,
    position: ArrayLike,
    linear_velocity: ArrayLike,
    angular_velocity: ArrayLike,
) -> ContactState:
    """Contact state of the peg at a tool pose and twist.

    Args:
        env: the environment.
        rotation: (3, 3) tool orientation in world (assumed orthonormal, not checked).
        position: (3,) tool origin (tip centre) in world [m].
        linear_velocity: (3,) velocity of the tool origin, world axes [m/s].
        angular_velocity: (3,) angular velocity, world axes [rad/s]; the body point r moves
            with linear_velocity + angular_velocity x (r - position).

    Returns:
        ContactState; its wrench acts on the peg, the torque about `position`.

    Raises:
        ConfigurationError: an input has the wrong shape or a non-finite entry.
    """
    R, p, v, w = _inputs(rotation, position, linear_velocity, angular_velocity)
    found = _points(env, R, p)
    if found is None:
        return _NO_CONTACT
    pts, n, depth, stiff, parts = found
    fn, forces, wrench = _load(env, pts, n, depth, stiff, p, v, w)
    kinds = tuple(map(KINDS.__getitem__, _codes(env._c, parts).tolist()))
    return ContactState(wrench, pts, n, depth, fn, forces, kinds)


def contact_load(
    env: Environment, R: np.ndarray, p: np.ndarray, v: np.ndarray, w: np.ndarray
) -> tuple[np.ndarray | None, float, float]:
    """The simulator's `contact`: (wrench, stiffness, friction damping), nothing checked.

    R (3, 3), p, v, w (3,) as in `contact`, whose wrench this is, bit for bit; stiffness is
    the sum of the points' normal stiffnesses dF/d delta = 1.5 F / delta [N/m]; friction
    damping is the regularised friction's viscous coefficient below v_eps, mu sum(F_n) / v_eps
    [N s/m]. Without a contact point: (None, 0.0, 0.0).
    """
    return _contact_surfaces(env, R, p, v, w)[:3]


def _contact_surfaces(
    env: Environment, R: np.ndarray, p: np.ndarray, v: np.ndarray, w: np.ndarray
) -> tuple[np.ndarray | None, float, float, int]:
    """`contact_load` and the surfaces its points are on (`surface_mask`'s bit set, 0 without
    contact); the numpy twin of `_plant_kernels.contact_surfaces`."""
    found = _points(env, R, p)
    if found is None:
        return None, 0.0, 0.0, 0
    pts, n, depth, stiff, parts = found
    fn, _, wrench = _load(env, pts, n, depth, stiff, p, v, w)
    k = env._c.k
    stiffness = float(np.add.reduce(k.stiff * fn / np.maximum(depth, k.min_depth)))
    mask = _mask(_codes(env._c, parts), n)
    return wrench, stiffness, float(env.friction * np.add.reduce(fn) / env.friction_velocity), mask


def _mask(codes: np.ndarray, normals: np.ndarray) -> int:
    """The surfaces' bit set of points of kind codes `codes` (KINDS) with unit `normals`."""
    mask = 0
    for code, (nx, ny, nz) in zip(codes.tolist(), normals.tolist(), strict=True):
        if code == 0:
            mask |= 1  # rim-plane: the face
        elif code == 2:
            mask |= 16  # rim-bore
        elif code == 3:
            mask |= 8  # edge-side: the entry edge
        else:  # rim-chamfer: the corner arc, the chamfer line or the entry-edge arc
            lateral = math.hypot(nx, ny)
            if nz > lateral * (1.0 + _SURFACE_TOLERANCE):
                mask |= 2  # steeper than 45 degrees up: the top corner's arc
            elif nz < lateral * (1.0 - _SURFACE_TOLERANCE):
                mask |= 8  # flatter: the entry edge's arc under the fillet
            else:
                mask |= 4  # the chamfer's 45-degree normal
    return mask


def surface_mask(state: ContactState) -> int:
    """The hole's surfaces (`SURFACES`) the points of `state` are on, as a bit set (bit i:
    SURFACES[i]); 0 without contact.

    A "rim-plane" point is on the face, "rim-bore" on the bore, "edge-side" on the entry
    edge; a "rim-chamfer" point by its normal's angle from the vertical: below 45 degrees on
    the top corner's arc, 45 degrees on the chamfer line, above on the entry edge's arc (the
    profile's normal turns monotonically from the top's to the bore's).
    """
    codes = np.array([KINDS.index(kind) for kind in state.kinds], dtype=int)
    return _mask(codes, np.asarray(state.normals, float).reshape(-1, 3))


def surface_name(mask: int) -> str:
    """The words for a surfaces' bit set: "none" for 0, a surface's name (`SURFACES`), or the
    names joined by " + " in the order of `SURFACES` (two of them: a two-point wedge, e.g.
    "entry edge + bore").

    Raises:
        ConfigurationError: `mask` is not an integer in 0 ... 2^len(SURFACES) - 1.
    """
    if isinstance(mask, bool) or not isinstance(mask, int | np.integer):
        raise ConfigurationError(f"mask = {mask!r}; expected an integer bit set of SURFACES")
    m = int(mask)
    if not 0 <= m < 1 << len(SURFACES):
        raise ConfigurationError(f"mask = {m}; expected 0 ... {(1 << len(SURFACES)) - 1}")
    names = [name for i, name in enumerate(SURFACES) if m >> i & 1]
    return " + ".join(names) if names else "none"


_contact_load = contact_load
"""The former private name of `contact_load`, kept for existing callers."""
