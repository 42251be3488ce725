"""DH tables and their URDF: Table 1/2 of the paper as data, written with yourdfpy's data model.

A `DHTable` holds one row per revolute joint in the standard (distal) or modified (proximal)
convention, with masses, centres of mass and inertia tensors. `build_urdf` turns it into a
`yourdfpy.URDF` whose links are:

* ``base_link``: DH frame 0 (the base, world-fixed);
* ``joint{i}_link`` (standard DH only): the frame right after joint i's rotation, i.e. DH frame
  i-1 turned by q_i about its z-axis. It carries the link's inertia and visuals;
* ``frame{i}``: DH frame i, fixed to the body moved by joint i (the cantilever end frame of
  link i in the stiffness model);
* ``peg`` and ``tool``: the peg body hanging from the flange (frame n) and the tool frame at its
  tip, ``flange * Rx(pi) * Tz(tool_offset)``.

Inertia tensors: Table 2 gives masses and centres of mass only. We model each link's mass as a
uniform cylinder the size of the link's envelope, about its centre of mass, axes aligned with
the link's DH frame: links with a tube section (links 3 and 4 of the paper) as a cylinder of the
tube's outer radius along the link axis x_i and length a_i; every other link as a solid cylinder
of radius 50 mm and length 150 mm along z_i (the motor housing of the next joint). The peg is a
uniform solid cylinder. The choice only shapes the dynamics; kinematics and stiffness are exact.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yourdfpy
from numpy.typing import ArrayLike, NDArray

from . import paper
from ._validate import as_array, as_vector
from .errors import ConfigurationError, ModelError

__all__ = [
    "DHTable",
    "build_urdf",
    "cylinder_inertia",
    "dh_transform",
    "paper_dh_table",
    "write_urdf",
]

HOUSING_RADIUS = 0.05
"""Radius of the joint housings drawn and used for the inertia of non-tube links [m]."""
HOUSING_LENGTH = 0.15
"""Length of a joint housing [m]."""


def dh_transform(
    theta: float, d: float, a: float, alpha: float, *, modified: bool = False
) -> NDArray[np.float64]:
    """Homogeneous transform of one DH row, shape (4, 4).

    Standard: Rz(theta) Tz(d) Tx(a) Rx(alpha). Modified: Rx(alpha) Tx(a) Rz(theta) Tz(d).
    Angles [rad], lengths [m].
    """
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    if modified:
        return np.array(
            [
                [ct, -st, 0.0, a],
                [st * ca, ct * ca, -sa, -sa * d],
                [st * sa, ct * sa, ca, ca * d],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def cylinder_inertia(
    mass: float, radius: float, length: float, axis: int = 2, inner_radius: float = 0.0
) -> NDArray[np.float64]:
    """Inertia tensor [kg m^2] of a uniform (hollow) cylinder about its centre, shape (3, 3).

    Args:
        mass: [kg]. radius, inner_radius: outer and inner radii [m]. length: [m].
        axis: 0, 1 or 2, the cylinder's axis among the frame's x, y, z.
    """
    r2 = radius**2 + inner_radius**2
    axial = 0.5 * mass * r2
    transverse = mass * (3.0 * r2 + length**2) / 12.0
    diag = np.full(3, transverse)
    diag[axis] = axial
    return np.diag(diag)


@dataclass(frozen=True)
class DHTable:
    """A serial arm of revolute joints described by DH parameters.

    Attributes:
        a: link lengths a_i [m], shape (n,).
        alpha: link twists alpha_i [rad], shape (n,).
        d: link offsets d_i [m], shape (n,).
        theta_offset: added to the joint variable, theta_i = q_i + offset [rad], shape (n,).
        convention: "standard" (distal: Rz Tz Tx Rx) or "modified" (proximal: Rx Tx Rz Tz).
        lower, upper: joint limits [rad], shape (n,).
        masses: link masses [kg], shape (n,).
        coms: centres of mass in each link's DH frame i [m], shape (n, 3).
        inertias: inertia tensors about the COM in frame i [kg m^2], shape (n, 3, 3).
        tube_sections: {link index (1-based): (outer diameter, wall)} [m], drawn as tubes.
        name: the robot's name in the URDF.
    """

    a: np.ndarray
    alpha: np.ndarray
    d: np.ndarray
    theta_offset: np.ndarray
    convention: str = "standard"
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    masses: np.ndarray | None = None
    coms: np.ndarray | None = None
    inertias: np.ndarray | None = None
    tube_sections: dict[int, tuple[float, float]] = field(default_factory=dict)
    name: str = "arm"

    def __post_init__(self) -> None:
        # a malformed table is a model error, whatever the column: re-raise shape/NaN errors
        try:
            self._check_and_normalise()
        except ConfigurationError as exc:
            raise ModelError(f"bad DH table {self.name!r}: {exc}") from exc

    def _check_and_normalise(self) -> None:
        n = np.asarray(self.a).shape[0] if np.ndim(self.a) == 1 else -1
        if n < 1:
            raise ModelError(f"DH table column a has shape {np.shape(self.a)}; expected (n,)")
        for key in ("a", "alpha", "d", "theta_offset"):
            object.__setattr__(self, key, as_vector(getattr(self, key), f"DH column {key}", n))
        if self.convention not in ("standard", "modified"):
            raise ModelError(
                f"DH convention {self.convention!r} is unknown", valid=["standard", "modified"]
            )
        lower = np.full(n, -np.pi) if self.lower is None else as_vector(self.lower, "lower", n)
        upper = np.full(n, np.pi) if self.upper is None else as_vector(self.upper, "upper", n)
        if np.any(lower >= upper):
            raise ModelError(f"joint limits lower {lower} must lie below upper {upper}")
        masses = np.ones(n) if self.masses is None else as_vector(self.masses, "masses", n)
        if np.any(masses <= 0):
            raise ModelError(f"link masses {masses} must be > 0 kg")
        coms = np.zeros((n, 3)) if self.coms is None else as_array(self.coms, "coms", (n, 3))
        if self.inertias is None:
            inertias = np.stack([self._default_inertia(i, masses[i]) for i in range(n)])
        else:
            inertias = as_array(self.inertias, "inertias", (n, 3, 3))
        for i, inertia in enumerate(inertias):
            eig = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
            if not np.allclose(inertia, inertia.T) or eig.min() <= 0:
                raise ModelError(
                    f"inertia of link {i + 1} = {inertia.tolist()} kg m^2 is not symmetric "
                    f"positive definite (eigenvalues of its symmetric part {eig})"
                )
        for key, value in (("lower", lower), ("upper", upper), ("masses", masses)):
            object.__setattr__(self, key, value)
        object.__setattr__(self, "coms", coms)
        object.__setattr__(self, "inertias", inertias)

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.a.shape[0])

    def _default_inertia(self, i: int, mass: float) -> NDArray[np.float64]:
        if i + 1 in self.tube_sections:
            outer, _wall = self.tube_sections[i + 1]
            return cylinder_inertia(mass, outer / 2, max(abs(self.a[i]), 1e-3), axis=0)
        return cylinder_inertia(mass, HOUSING_RADIUS, HOUSING_LENGTH, axis=2)

    def link_transform(self, i: int, q_i: float) -> NDArray[np.float64]:
        """Transform from DH frame i-1 to frame i (0-based row i) at joint angle q_i [rad]."""
        return dh_transform(
            q_i + self.theta_offset[i],
            self.d[i],
            self.a[i],
            self.alpha[i],
            modified=self.convention == "modified",
        )

    def forward(self, q: ArrayLike) -> NDArray[np.float64]:
        """Plain-numpy forward kinematics: DH frame n in frame 0, shape (4, 4)."""
        q = as_vector(q, "q", self.n)
        T = np.eye(4)
        for i in range(self.n):
            T = T @ self.link_transform(i, q[i])
        return T


def paper_dh_table() -> DHTable:
    """Table 1 and Table 2 of the paper as a standard-DH `DHTable` (joint limits +-180 deg)."""
    sections = {k: (paper.TUBE_OUTER_DIAMETER[k], paper.TUBE_WALL[k]) for k in (3, 4)}
    return DHTable(
        a=paper.DH_A,
        alpha=paper.DH_ALPHA,
        d=paper.DH_D,
        theta_offset=np.zeros(paper.N_JOINTS),
        convention="standard",
        masses=paper.LINK_MASSES,
        coms=paper.LINK_COMS,
        tube_sections=sections,
        name="space_manipulator",
    )


def _origin(
    xyz: ArrayLike = (0.0, 0.0, 0.0), rotation: np.ndarray | None = None
) -> NDArray[np.float64]:
    T = np.eye(4)
    if rotation is not None:
        T[:3, :3] = rotation
    T[:3, 3] = xyz
    return T


def _rx(angle: float) -> NDArray[np.float64]:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rz(angle: float) -> NDArray[np.float64]:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


_ALONG_X = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # cylinder z -> x


def _segment_visual(
    name: str, start: ArrayLike, end: ArrayLike, radius: float, material: yourdfpy.Material
) -> list[yourdfpy.Visual]:
    """A cylinder from `start` to `end` (in the link frame) of the given radius."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    axis = end - start
    length = float(np.linalg.norm(axis))
    if length < 1e-6:
        return []
    z = axis / length
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(z, x), z])
    geometry = yourdfpy.Geometry(cylinder=yourdfpy.Cylinder(radius=radius, length=length))
    return [
        yourdfpy.Visual(
            name=name, origin=_origin((start + end) / 2, R), geometry=geometry, material=material
        )
    ]


def _inertial(
    mass: float, com: ArrayLike, inertia: ArrayLike, frame: np.ndarray
) -> yourdfpy.Inertial:
    """Inertial of a body given in DH frame i, expressed in the link frame (frame = T_link_i)."""
    R, p = frame[:3, :3], frame[:3, 3]
    return yourdfpy.Inertial(
        origin=_origin(R @ np.asarray(com) + p, R), mass=float(mass), inertia=np.asarray(inertia)
    )


def build_urdf(
    table: DHTable,
    *,
    peg_mass: float = paper.PEG_MASS,
    peg_radius: float = 0.020,
    tool_offset: float = paper.TOOL_OFFSET,
    base_mass: float = paper.BASE_MASS,
    base_com: ArrayLike = paper.BASE_COM,
) -> yourdfpy.URDF:
    """The URDF of a DH arm with a cylindrical peg and a ``tool`` frame at the peg tip.

    Args:
        table: the arm's DH table.
        peg_mass: [kg]. peg_radius: [m]. tool_offset: peg length, flange to tip [m].
        base_mass: [kg], base_com: [m] in frame 0 (the base is fixed to the world).

    Returns:
        A `yourdfpy.URDF` built from its data model (no meshes).
    """
    if peg_mass <= 0 or peg_radius <= 0 or tool_offset <= 0:
        raise ConfigurationError(
            f"peg mass {peg_mass} kg, radius {peg_radius} m and tool offset {tool_offset} m "
            "must all be > 0"
        )
    grey = yourdfpy.Material(name="grey", color=yourdfpy.Color(rgba=np.array([0.7, 0.7, 0.72, 1])))
    blue = yourdfpy.Material(name="blue", color=yourdfpy.Color(rgba=np.array([0.2, 0.4, 0.8, 1])))
    steel = yourdfpy.Material(name="steel", color=yourdfpy.Color(rgba=np.array([0.9, 0.6, 0.2, 1])))
    housing = yourdfpy.Geometry(
        cylinder=yourdfpy.Cylinder(radius=HOUSING_RADIUS, length=HOUSING_LENGTH)
    )
    base_inertia = cylinder_inertia(base_mass, 0.08, 0.06)
    links = [
        yourdfpy.Link(
            name="base_link",
            inertial=_inertial(base_mass, base_com, base_inertia, np.eye(4)),
            visuals=[
                yourdfpy.Visual(
                    name="base",
                    origin=_origin((0, 0, 0.03)),
                    geometry=yourdfpy.Geometry(
                        cylinder=yourdfpy.Cylinder(radius=0.09, length=0.06)
                    ),
                    material=grey,
                )
            ],
        )
    ]
    joints = []
    parent = "base_link"
    standard = table.convention == "standard"
    # DHTable.__post_init__ fills every optional column
    assert table.lower is not None and table.upper is not None and table.masses is not None
    assert table.coms is not None and table.inertias is not None
    for i in range(table.n):
        k = i + 1
        a, d, alpha = table.a[i], table.d[i], table.alpha[i]
        offset = float(table.theta_offset[i])
        limit = yourdfpy.Limit(
            effort=200.0, velocity=1.0, lower=float(table.lower[i]), upper=float(table.upper[i])
        )
        radius = table.tube_sections.get(k, (2 * HOUSING_RADIUS * 0.8, 0))[0] / 2
        visuals = [
            yourdfpy.Visual(name=f"joint{k}", origin=_origin(), geometry=housing, material=blue)
        ]
        if standard:
            # joint k turns DH frame k-1 about its z; frame k = Rz(q) Tz(d) Tx(a) Rx(alpha)
            # (with a theta offset: Rz(q) Rz(offset) Tz(d) Tx(a) Rx(alpha))
            fixed = _origin((a, 0.0, d), _rx(alpha))
            if offset != 0.0:
                fixed = _origin(rotation=_rz(offset)) @ fixed
            visuals += _segment_visual(f"link{k}_d", (0, 0, 0), (0, 0, d), radius, grey)
            visuals += _segment_visual(f"link{k}_a", (0, 0, d), fixed[:3, 3], radius, grey)
            joint_origin = _origin(rotation=None)
            rotor = f"joint{k}_link"
            links.append(
                yourdfpy.Link(
                    name=rotor,
                    inertial=_inertial(table.masses[i], table.coms[i], table.inertias[i], fixed),
                    visuals=visuals,
                )
            )
            links.append(yourdfpy.Link(name=f"frame{k}"))
            joints.append(_revolute(f"joint{k}", parent, rotor, joint_origin, limit))
            joints.append(_fixed(f"frame{k}_fixed", rotor, f"frame{k}", fixed))
            parent = f"frame{k}"
        else:
            # frame k = Rx(alpha_{k-1}) Tx(a_{k-1}) Tz(d_k) Rz(offset_k) Rz(q_k): the joint's
            # child is frame k
            turn = _rx(alpha) if offset == 0.0 else _rx(alpha) @ _rz(offset)
            joint_origin = _origin((a, -np.sin(alpha) * d, np.cos(alpha) * d), turn)
            links.append(
                yourdfpy.Link(
                    name=f"frame{k}",
                    inertial=_inertial(
                        table.masses[i], table.coms[i], table.inertias[i], np.eye(4)
                    ),
                    visuals=visuals,
                )
            )
            joints.append(_revolute(f"joint{k}", parent, f"frame{k}", joint_origin, limit))
            parent = f"frame{k}"
    # the peg hangs from the flange: its axis is the flange's z, tip at tool_offset below
    peg_frame = _origin(rotation=_rx(np.pi))
    peg_com = (0.0, 0.0, tool_offset / 2)
    links.append(
        yourdfpy.Link(
            name="peg",
            inertial=yourdfpy.Inertial(
                origin=_origin(peg_com),
                mass=float(peg_mass),
                inertia=cylinder_inertia(peg_mass, peg_radius, tool_offset),
            ),
            visuals=[
                yourdfpy.Visual(
                    name="peg",
                    origin=_origin(peg_com),
                    geometry=yourdfpy.Geometry(
                        cylinder=yourdfpy.Cylinder(radius=peg_radius, length=tool_offset)
                    ),
                    material=steel,
                )
            ],
            collisions=[
                yourdfpy.Collision(
                    name="peg",
                    origin=_origin(peg_com),
                    geometry=yourdfpy.Geometry(
                        cylinder=yourdfpy.Cylinder(radius=peg_radius, length=tool_offset)
                    ),
                )
            ],
        )
    )
    links.append(yourdfpy.Link(name="tool"))
    joints.append(_fixed("peg_fixed", parent, "peg", peg_frame))
    joints.append(_fixed("tool_fixed", "peg", "tool", _origin((0.0, 0.0, tool_offset))))
    robot = yourdfpy.Robot(
        name=table.name, links=links, joints=joints, materials=[grey, blue, steel]
    )
    return yourdfpy.URDF(
        robot=robot,
        build_scene_graph=False,
        load_meshes=False,
        filename_handler=yourdfpy.filename_handler_null,
    )


def _revolute(
    name: str, parent: str, child: str, origin: np.ndarray, limit: yourdfpy.Limit
) -> yourdfpy.Joint:
    return yourdfpy.Joint(
        name=name,
        type="revolute",
        parent=parent,
        child=child,
        origin=origin,
        axis=np.array([0.0, 0.0, 1.0]),
        limit=limit,
    )


def _fixed(name: str, parent: str, child: str, origin: np.ndarray) -> yourdfpy.Joint:
    return yourdfpy.Joint(name=name, type="fixed", parent=parent, child=child, origin=origin)


def write_urdf(urdf: yourdfpy.URDF, path: str | Path) -> Path:
    """Write `urdf` to `path` atomically (a temporary file with a unique name, renamed).

    Raises:
        ConfigurationError: `path` is a folder, or its folder is missing or not writable.
    """
    import io

    from ._io import atomic_write_bytes, check_output_file

    path = check_output_file(path)
    buf = io.BytesIO()
    urdf.write_xml().write(buf, xml_declaration=True, pretty_print=True)
    return atomic_write_bytes(path, buf.getvalue())
