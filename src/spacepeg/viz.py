"""Meshcat views of the arm: postures, the plate and its hole, compliance ellipsoids, replays.

`Viewer` draws an `Arm` with Pinocchio's `MeshcatVisualizer` on a meshcat server that listens
on 127.0.0.1 only, and adds what the paper's figures need: the plate with its chamfered hole,
the position compliance ellipsoid of Eq. (19) at the tool, a second posture as a ghost, and the
playback of a `SimulationLog` with the contact force as an arrow at the tool. `export_html`
writes a played-back experiment as one self-contained HTML page (no server needed to view it).

Binding: the servers come from `spacepeg.meshcat_server`, which binds both of meshcat's
sockets to 127.0.0.1 (meshcat 0.3.2's own web server listens on every interface).

Scene paths (under meshcat's root ``/meshcat``): ``arm`` (the arm), ``ghost`` (the second
posture of `Viewer.compare`), ``spacepeg/environment``, ``spacepeg/ellipsoid/<name>`` and
``spacepeg/force`` (the arrow: ``shaft`` and ``head``).

The logs `play`, `animation` and `export_html` take are duck-typed: any object with ``t``
(N,) [s], non-decreasing, and ``q`` (N, n) [rad]; optionally ``contact_wrench`` (N, 6) (the
environment's wrench on the peg, world axes [N; N m], of which the force is drawn) and
``environment`` (drawn by `export_html`). `spacepeg.simulate.SimulationLog` is one.
"""

from __future__ import annotations

import contextlib
import io
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from ._io import atomic_write_text
from ._validate import as_array, as_vector, nonnegative_scalar, positive_scalar
from .errors import ConfigurationError, ViewerError
from .meshcat_server import HOST, MeshcatServer, check_zmq_url, probe_server
from .model import Arm

if TYPE_CHECKING:
    from .contact import Environment, HoleGeometry
    from .stiffness import Compliance

__all__ = [
    "ELLIPSOID_SCALE",
    "FORCE_SCALE",
    "HOST",
    "MeshcatServer",
    "Viewer",
    "ViewerError",
    "export_html",
    "plate_mesh",
    "show",
]

FORCE_SCALE = 1.0e-3
"""Default arrow length per contact force [m/N]: 100 N is drawn 0.1 m long."""
ELLIPSOID_SCALE = 500.0
"""Default force [N] the compliance radii [m/N] are multiplied by: 2e-4 m/N is drawn 0.1 m."""

_CAMERA_FOV = 75.0  # meshcat's default vertical field of view [deg]
_VIEW_DIRECTION = np.array([1.0, 0.35, 0.55])  # from the target towards the camera, world axes
_ARM_ROOT, _GHOST_ROOT = "arm", "ghost"
_FORCE_NODE = "spacepeg/force"
_SHAFT_RADIUS, _HEAD_RADIUS, _HEAD_LENGTH = 0.006, 0.014, 0.03  # arrow [m]
_GHOST_COLOR = (0.2, 0.8, 0.4, 0.35)
_PLATE_RGB, _CHAMFER_RGB, _BORE_RGB = (0.55, 0.6, 0.66), (0.3, 0.3, 0.33), (0.1, 0.1, 0.12)


def _translation(p: ArrayLike) -> NDArray[np.float64]:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _rotation_y_to(d: np.ndarray) -> NDArray[np.float64]:
    """A rotation taking +y (three.js's cylinder axis) to the unit vector d."""
    y = np.array([0.0, 1.0, 0.0])
    c = float(y @ d)
    if c < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    v = np.cross(y, d)
    K = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + K + K @ K / (1.0 + c)


def _arrow(
    position: np.ndarray, force: np.ndarray, scale: float
) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Placements of the arrow's shaft and head: [(name, rigid (4, 4), scale (3,))]."""
    magnitude = float(np.linalg.norm(force))
    length = magnitude * scale
    if length < 1e-9:  # nothing to draw: shrink to a point
        tiny = np.full(3, 1e-9)
        return [("shaft", _translation(position), tiny), ("head", _translation(position), tiny)]
    d = force / magnitude
    R = _rotation_y_to(d)
    head = min(1.0, length / _HEAD_LENGTH)  # short arrows shrink the head, not the shaft
    shaft = max(length - _HEAD_LENGTH, 0.0)
    T_shaft, T_head = _translation(position + 0.5 * shaft * d), np.eye(4)
    T_shaft[:3, :3] = T_head[:3, :3] = R
    T_head[:3, 3] = position + (shaft + 0.5 * head * _HEAD_LENGTH) * d
    return [
        ("shaft", T_shaft, np.array([1.0, max(shaft, 1e-9), 1.0])),
        ("head", T_head, np.full(3, head)),
    ]


def _on_top(mg: Any, geometry: Any, material: Any) -> Any:
    """A meshcat mesh drawn after everything else, the ghost's transparent links included."""

    class OnTop(mg.Mesh):
        def lower(self) -> dict:
            data = super().lower()
            data["object"]["renderOrder"] = 10  # three.js sorts by it before depth
            return data

    return OnTop(geometry, material)


def plate_mesh(hole: HoleGeometry, segments: int = 96) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Triangle mesh of the plate with its chamfered through-hole, in world coordinates.

    The chamfer is drawn sharp, from radius ``hole.radius + hole.chamfer`` at the surface to
    ``hole.radius`` at depth ``hole.chamfer`` (the edge roundings are below a pixel).

    Args:
        hole: a `spacepeg.contact.HoleGeometry` (center, surface_z, radius, chamfer,
            thickness, plate_half_size [m]).
        segments: facets around the hole, a multiple of 8 (the square's corners lie on them).

    Returns:
        vertices [m] (k, 3), faces (m, 3) indices wound counter-clockwise seen from outside
        the plate, vertex colours in [0, 1] (k, 3).
    """
    if segments < 8 or segments % 8:
        raise ConfigurationError(f"segments = {segments}; expected a multiple of 8, >= 8")
    th = 2.0 * np.pi * np.arange(segments) / segments
    c = np.column_stack([np.cos(th), np.sin(th)])
    square = hole.plate_half_size * c / np.abs(c).max(axis=1, keepdims=True)
    top, bottom = hole.surface_z, hole.surface_z - hole.thickness
    a, chamfer = hole.radius, hole.chamfer

    def ring(xy: np.ndarray, z: float) -> NDArray[np.float64]:
        return np.column_stack([xy + np.asarray(hole.center), np.full(len(xy), z)])

    # (first ring, second ring, colour): the strip's outward normal is the ring tangent (with
    # the angle) times (second - first); each strip has its own vertices for sharp edges
    strips = [
        (ring(square, top), ring((a + chamfer) * c, top), _PLATE_RGB),
        (ring((a + chamfer) * c, top), ring(a * c, top - chamfer), _CHAMFER_RGB),
        (ring(a * c, top - chamfer), ring(a * c, bottom), _BORE_RGB),
        (ring(a * c, bottom), ring(square, bottom), _PLATE_RGB),
        (ring(square, bottom), ring(square, top), _PLATE_RGB),
    ]
    k = np.arange(segments)
    k1 = (k + 1) % segments
    vertices, faces, colours = [], [], []
    for j, (first, second, rgb) in enumerate(strips):
        vertices += [first, second]
        colours.append(np.tile(rgb, (2 * segments, 1)))
        f, f1 = 2 * j * segments + k, 2 * j * segments + k1
        s, s1 = f + segments, f1 + segments
        faces += [np.column_stack([f, f1, s1]), np.column_stack([f, s1, s])]
    return np.vstack(vertices), np.vstack(faces), np.vstack(colours)


def _check_log(log: object, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """t (N,), q (N, n) and the contact wrench (N, 6) or None of a duck-typed log."""
    for name in ("t", "q"):
        if not hasattr(log, name):
            raise ConfigurationError(
                f"log = {type(log).__name__} has no field {name!r}; expected a SimulationLog "
                "or an object with t (N,) and q (N, n)"
            )
    t = as_vector(getattr(log, "t"), "log.t")  # noqa: B009 - checked by hasattr above
    if t.size == 0:
        raise ConfigurationError("log.t has 0 samples; expected at least 1")
    if np.any(np.diff(t) < 0):
        raise ConfigurationError("log.t decreases; expected non-decreasing times [s]")
    q = as_array(getattr(log, "q"), "log.q", (t.size, n))  # noqa: B009
    wrench = getattr(log, "contact_wrench", None)
    if wrench is not None:
        wrench = as_array(wrench, "log.contact_wrench", (t.size, 6))
    return t, q, wrench


class Viewer:
    """A meshcat view of an `Arm` and its task, on a server that listens on 127.0.0.1 only.

    Use it as a context manager, or call `close`, to stop the server it started.

    Attributes:
        arm: the arm drawn.
        viz: the `pinocchio.visualize.MeshcatVisualizer` of the arm (``viz.viewer`` is the
            ``meshcat.Visualizer``).
        server: the `MeshcatServer` this viewer started, or None when it connected to one.
        q: the displayed joint angles [rad], shape (n,).
        camera: (target, position) of the camera, world [m], shape (3,) each; its vertical
            field of view is meshcat's 75 degrees.
    """

    def __init__(
        self,
        arm: Arm,
        *,
        environment: Environment | None = None,
        open: bool = False,
        zmq_url: str | None = None,
        timeout: float = 30.0,
    ) -> None:
        """Start a local meshcat server (or connect to one) and draw the arm at its neutral q.

        Args:
            arm: the arm; it needs a visual model.
            environment: a `spacepeg.contact.Environment` to draw (`show_environment`).
            open: open the viewer URL in a web browser.
            zmq_url: connect to a running local server instead of starting one, e.g.
                ``tcp://127.0.0.1:6000`` (``meshcat-server`` prints it).
            timeout: how long to wait for the server to start and to answer [s].

        Raises:
            ConfigurationError: no visual model, or zmq_url is not a local server's URL.
            ViewerError: the server does not start or does not answer.
        """
        import meshcat
        import zmq
        from pinocchio.visualize import MeshcatVisualizer

        if getattr(arm, "visual_model", None) is None:
            raise ConfigurationError(f"arm {arm.model.name!r} has no visual model to draw")
        self.arm = arm
        self.timeout = positive_scalar(timeout, "timeout")
        self.server: MeshcatServer | None = None
        self._ghost = None
        self._force_drawn = False
        self._extra_points: list[np.ndarray] = []  # the plate's corners, for `frame`
        if zmq_url is None:
            self.server = MeshcatServer(timeout=self.timeout)
            zmq_url = self.server.zmq_url
        else:
            zmq_url = check_zmq_url(zmq_url)
            probe_server(zmq_url, self.timeout)
        self.zmq_url = zmq_url
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL
                vis = meshcat.Visualizer(zmq_url=zmq_url)
            sock = vis.window.zmq_socket
            sock.setsockopt(zmq.RCVTIMEO, int(self.timeout * 1000))
            sock.setsockopt(zmq.LINGER, 0)
            self.viz = MeshcatVisualizer(arm.model, arm.collision_model, arm.visual_model)
            self.viz.initViewer(viewer=vis)
            self.viz.loadViewerModel(rootNodeName=_ARM_ROOT)
            self.q = pin.neutral(arm.model)
            self.viz.display(self.q)
            self.frame()
            if environment is not None:
                self.show_environment(environment)
        except zmq.ZMQError as exc:
            self.close()
            raise ViewerError(f"meshcat did not answer: {exc}", url=zmq_url) from exc
        except BaseException:
            self.close()
            raise
        if open:
            vis.open()

    # ------------------------------------------------------------------ server
    @property
    def vis(self) -> Any:
        """The ``meshcat.Visualizer`` at the scene root ``/meshcat``."""
        return self.viz.viewer

    def url(self) -> str:
        """The viewer's web URL, e.g. ``http://127.0.0.1:7000/static/``."""
        return self.vis.url()

    def jupyter_cell(self, height: int = 400) -> Any:
        """An IPython HTML iframe of the live viewer, for a notebook cell's last line."""
        return self.vis.jupyter_cell(height=height)

    def wait(self, timeout: float | None = None) -> None:
        """Keep this process, and so the viewer's server, alive until Ctrl-C or `timeout` [s].

        The server this viewer started is a child of this process and stops with it: a script
        that shows something ends with ``viewer.wait()`` (a notebook's kernel keeps it alive).

        Args:
            timeout: return after this many seconds [s], >= 0; None: only on Ctrl-C.
        """
        import time

        end = None if timeout is None else time.monotonic() + nonnegative_scalar(timeout, "timeout")
        try:
            while end is None or time.monotonic() < end:
                time.sleep(0.2 if end is None else max(0.0, min(0.2, end - time.monotonic())))
        except KeyboardInterrupt:
            pass

    def close(self) -> None:
        """Close the connection and stop the server this viewer started (idempotent)."""
        viz = getattr(self, "viz", None)
        if viz is not None:
            viz.viewer.window.zmq_socket.close(linger=0)
        if self.server is not None:
            self.server.close()

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _send(self, fn: Callable[..., Any], *args: Any) -> Any:
        """Call a meshcat method, turning a ZMQ timeout into ViewerError."""
        import zmq

        try:
            return fn(*args)
        except zmq.ZMQError as exc:
            raise ViewerError(f"meshcat did not answer: {exc}", url=self.zmq_url) from exc

    # ------------------------------------------------------------------ camera
    def look_at(self, target: ArrayLike, position: ArrayLike) -> None:
        """Point the camera from `position` at `target` (world [m], shape (3,) each).

        meshcat 0.3.2's orbit controls always aim at the scene origin, so the scene (the
        ``/meshcat`` root, grid and axes) is shifted by -target instead; dragging then orbits
        about the target.
        """
        target = as_vector(target, "target", 3)
        offset = as_vector(position, "position", 3) - target
        if np.linalg.norm(offset) < 1e-6:
            raise ConfigurationError(f"position = {position!r}; expected away from the target")
        self.camera = (target, target + offset)
        shift = _translation(-target)
        for node in ("/meshcat", "/Grid", "/Axes"):
            self._send(self.vis[node].set_transform, shift)
        # the camera sits in /Cameras/default/rotated, rotated by Rx(pi/2): (x, y, z) -> (x, z, -y)
        local = [float(offset[0]), float(offset[2]), float(-offset[1])]
        self._send(self.vis["/Cameras/default/rotated/<object>"].set_property, "position", local)

    def frame(
        self,
        q: ArrayLike | None = None,
        *,
        direction: ArrayLike | None = None,
        margin: float = 1.08,
        aspect: float = 4 / 3,
    ) -> None:
        """Aim the camera so that the arm at q (and the plate, if drawn) fills the view.

        Args:
            q: joint angles [rad], shape (n,); default the displayed posture `q`.
            direction: from the scene towards the camera, world axes, shape (3,); default
                obliquely from +x, above.
            margin: the tightest fit's field of view over the one used [-]: 1.08 leaves the
                scene 1 / 1.08 = 93 % of the view along its limiting axis.
            aspect: the viewer's width / height [-] the fit is made for.
        """
        q = self.q if q is None else self.arm.check_q(q)
        points = np.vstack([self._geometry_points(q), *self._extra_points])
        d = _VIEW_DIRECTION if direction is None else as_vector(direction, "direction", 3)
        if np.linalg.norm(d) < 1e-9:
            raise ConfigurationError(f"direction = {direction!r}; expected a non-zero vector")
        margin, aspect = positive_scalar(margin, "margin"), positive_scalar(aspect, "aspect")
        forward = -d / np.linalg.norm(d)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        if np.linalg.norm(right) < 1e-6:  # looking straight down or up
            right = np.array([1.0, 0.0, 0.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        tan_v = math.tan(math.radians(_CAMERA_FOV) / 2) / margin
        tan_h = aspect * tan_v
        # Each side plane of the view frustum must have every point on its inner side; the
        # camera sits where the tightest planes of each pair meet (exact for a perspective
        # camera): in the (side, forward) plane, P_s - t P_f = max(X_s - t X_f) and
        # -P_s - t P_f = max(-X_s - t X_f).
        fronts, P_side = [], []
        for axis, t in ((right, tan_h), (up, tan_v)):
            xs, xf = points @ axis, points @ forward
            A, B = np.max(xs - t * xf), np.max(-xs - t * xf)
            fronts.append(-(A + B) / (2 * t))
            P_side.append((A - B) / 2)
        tight = int(np.argmin(fronts))  # the limiting axis, the other one has room
        P_f = fronts[tight]
        loose = (up, right)[tight]
        xs, depth = points @ loose, points @ forward - P_f

        def lopsided(p: float) -> float:  # > 0 while the scene leans to the loose axis's +
            ndc = (xs - p) / depth
            return float(ndc.max() + ndc.min())

        lo, hi = float(xs.min()), float(xs.max())
        for _ in range(60):  # centre the loose axis by bisection (lopsided decreases in p)
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if lopsided(mid) > 0 else (lo, mid)
        P_side[1 - tight] = 0.5 * (lo + hi)
        position = P_side[0] * right + P_side[1] * up + P_f * forward
        center = 0.5 * (points.min(axis=0) + points.max(axis=0))
        distance = max(float((center - position) @ forward), 0.1)
        self.look_at(position + distance * forward, position)

    def _geometry_points(self, q: np.ndarray) -> NDArray[np.float64]:
        """Corners of the visual geometries' local bounding boxes at q, world [m], (k, 3)."""
        model, data = self.arm.model, self.viz.data
        geoms, gdata = self.viz.visual_model, self.viz.visual_data
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, geoms, gdata)
        signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        points = []
        for i, g in enumerate(geoms.geometryObjects):
            lo = hi = np.zeros(3)
            if hasattr(g.geometry, "computeLocalAABB"):  # every coal shape and mesh
                g.geometry.computeLocalAABB()
                box = g.geometry.aabb_local
                lo, hi = np.asarray(box.min_), np.asarray(box.max_)
            local = (0.5 * (lo + hi) + 0.5 * signs * (hi - lo)) * np.asarray(g.meshScale)
            M = gdata.oMg[i]
            points.append(local @ M.rotation.T + M.translation)
        return np.vstack(points)

    # ------------------------------------------------------------------ drawing
    def display(self, q: ArrayLike) -> None:
        """Draw the arm at joint angles q [rad], shape (n,).

        Raises:
            ConfigurationError: q has the wrong shape or a non-finite entry.
        """
        q = self.arm.check_q(q)
        self._send(self.viz.display, q)
        self.q = q

    def show_environment(self, environment: Environment) -> None:
        """Draw the plate with its chamfered hole (replacing any drawn before).

        Args:
            environment: a `spacepeg.contact.Environment` (its ``hole`` is drawn; the peg is
                part of the arm's visual model).
        """
        import meshcat.geometry as mg

        hole = getattr(environment, "hole", None)
        if hole is None or not hasattr(hole, "plate_half_size"):
            raise ConfigurationError(
                f"environment = {environment!r}; expected a spacepeg.contact.Environment"
            )
        vertices, faces, colours = plate_mesh(hole)
        self._extra_points = [vertices]
        material = mg.MeshPhongMaterial(color=0xFFFFFF, vertexColors=True, shininess=30)
        node = self.vis["spacepeg/environment/plate"]
        self._send(node.set_object, mg.TriangularMeshGeometry(vertices, faces, colours), material)

    def show_ellipsoid(
        self,
        q: ArrayLike,
        C: Compliance | ArrayLike,
        *,
        scale: float = ELLIPSOID_SCALE,
        name: str = "compliance",
        color: int = 0x2CA02C,
        opacity: float = 0.45,
    ) -> NDArray[np.float64]:
        """Draw the position compliance ellipsoid of Eq. (19) at the tool of the arm at q.

        Args:
            q: joint angles [rad], shape (n,); the arm is displayed there too.
            C: the compliance in the tool frame, (6, 6) [m/N, ...], or a
                `spacepeg.stiffness.Compliance` (its ``total``).
            scale: force [N] the radii [m/N] are multiplied by to give lengths [m].
            name: node name, so that several ellipsoids can be shown
                (``spacepeg/ellipsoid/<name>``).
            color: RGB as 0xRRGGBB. opacity: in (0, 1].

        Returns:
            The drawn semi-axes [m], shape (3,).

        Raises:
            ConfigurationError: bad q, C not (6, 6) or not finite, a bad scale or opacity.
        """
        import meshcat.geometry as mg

        from .stiffness import compliance_ellipsoid

        q = self.arm.check_q(q)
        C = as_array(getattr(C, "total", C), "C", (6, 6))
        scale = positive_scalar(scale, "scale")
        opacity = positive_scalar(opacity, "opacity")
        if opacity > 1.0:
            raise ConfigurationError(f"opacity = {opacity}; expected in (0, 1]")
        if not name or "/" in str(name):
            raise ConfigurationError(f"name = {name!r}; expected a non-empty name without '/'")
        ellipsoid = compliance_ellipsoid(C)
        radii = np.maximum(np.abs(ellipsoid.radii) * scale, 1e-6)
        tool = self.arm.tool_pose(q)
        T = _translation(tool.translation)
        T[:3, :3] = tool.rotation @ ellipsoid.axes  # axes are in the tool frame
        node = self.vis[f"spacepeg/ellipsoid/{name}"]
        material = mg.MeshPhongMaterial(color=int(color), opacity=opacity, transparent=True)
        self.display(q)
        self._send(node.set_object, mg.Ellipsoid(radii), material)
        self._send(node.set_transform, T)
        return radii

    def compare(
        self, q_a: ArrayLike, q_b: ArrayLike, *, ghost_color: ArrayLike = _GHOST_COLOR
    ) -> None:
        """Draw two postures together: q_a as the arm, q_b as a transparent ghost [rad].

        Args:
            q_a, q_b: joint angles [rad], shape (n,) each, e.g. paper.Q_INI1 and the optimum.
            ghost_color: the ghost's RGBA in [0, 1] (used when the ghost is first built).
        """
        from pinocchio.visualize import MeshcatVisualizer

        q_a, q_b = self.arm.check_q(q_a, "q_a"), self.arm.check_q(q_b, "q_b")
        if self._ghost is None:
            rgba = as_vector(ghost_color, "ghost_color", 4)
            if np.any(rgba < 0) or np.any(rgba > 1):
                raise ConfigurationError(f"ghost_color = {rgba}; expected RGBA in [0, 1]")
            ghost = MeshcatVisualizer(
                self.arm.model, self.arm.collision_model, self.arm.visual_model
            )
            ghost.initViewer(viewer=self.vis)
            self._send(ghost.loadViewerModel, _GHOST_ROOT, None, None, list(rgba))
            self._ghost = ghost
        self.display(q_a)
        self._send(ghost.display if self._ghost is None else self._ghost.display, q_b)
        self.show_ghost(True)

    def show_ghost(self, visible: bool) -> None:
        """Show or hide the ghost of `compare`."""
        if self._ghost is not None:
            self._send(self.vis[_GHOST_ROOT].set_property, "visible", bool(visible))

    def show_force(self, q: ArrayLike, force: ArrayLike, *, scale: float = FORCE_SCALE) -> None:
        """Draw a force [N], world axes, shape (3,) or a wrench (6,), as an arrow at the tool.

        The arrow starts at the tool origin, is `scale` [m/N] long per newton and is drawn
        over everything (no depth test) so that the peg does not hide it.
        """
        f = as_vector(force, "force")
        if f.size not in (3, 6):
            raise ConfigurationError(f"force has shape {f.shape}; expected (3,) or (6,)")
        scale = positive_scalar(scale, "scale")
        if not self._force_drawn:
            self._load_arrow()
        position = self.arm.tool_pose(q).translation
        for part, T, s in _arrow(position, f[:3], scale):
            self._send(self.vis[_FORCE_NODE][part].set_transform, T @ np.diag([*s, 1.0]))

    def _load_arrow(self) -> None:
        import meshcat.geometry as mg

        material = mg.MeshLambertMaterial(
            color=0xD62728, transparent=True, opacity=1.0, depthTest=False, depthWrite=False
        )
        cone = mg.Cylinder(_HEAD_LENGTH, radiusTop=0.0, radiusBottom=_HEAD_RADIUS)
        for part, geometry in (("shaft", mg.Cylinder(1.0, _SHAFT_RADIUS)), ("head", cone)):
            self._send(self.vis[_FORCE_NODE][part].set_object, _on_top(mg, geometry, material))
        self._force_drawn = True

    # ------------------------------------------------------------------ playback
    def play(self, log: object, *, speed: float = 1.0, stride: int | None = None,
             force_scale: float = FORCE_SCALE) -> None:  # fmt: skip
        """Play a log back in the live viewer, in real time divided by `speed`.

        Args:
            log: a `SimulationLog` or any object with t, q (and contact_wrench); module doc.
            speed: playback speed [-] (2.0: twice as fast as simulated).
            stride: samples skipped per drawn frame; default about 30 frames per second.
            force_scale: arrow length per contact force [m/N].

        Raises:
            ConfigurationError: an empty or malformed log, speed <= 0 or stride < 1.
        """
        t, q, wrench = _check_log(log, self.arm.n)
        speed = positive_scalar(speed, "speed")
        if stride is None:
            dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
            stride = max(1, round(speed / 30.0 / dt)) if dt > 0 else 1
        elif isinstance(stride, bool) or not isinstance(stride, int | np.integer) or stride < 1:
            raise ConfigurationError(f"stride = {stride!r}; expected an integer >= 1")
        samples = list(range(0, t.size, int(stride)))
        if samples[-1] != t.size - 1:
            samples.append(t.size - 1)
        start = time.perf_counter()
        for i in samples:
            self.display(q[i])
            if wrench is not None:
                self.show_force(q[i], wrench[i, :3], scale=force_scale)
            delay = (t[i] - t[0]) / speed - (time.perf_counter() - start)
            if delay > 0:
                time.sleep(delay)

    def animate(self, log: object, *, fps: float = 25.0, repetitions: int = 1,
                force_scale: float = FORCE_SCALE) -> None:  # fmt: skip
        """Start a playback of the log in the browser and return at once (unlike `play`).

        The viewer's own animation player runs it; `export_html` replaces it with the page's.
        """
        self.vis.set_animation(
            self.animation(log, fps=fps, force_scale=force_scale), play=True,
            repetitions=int(repetitions),
        )  # fmt: skip

    def animation(self, log: object, *, fps: float = 30.0, force_scale: float = FORCE_SCALE) -> Any:
        """A ``meshcat.animation.Animation`` of the log, sampled at `fps` frames per second.

        Each frame holds the arm's link placements and, with a contact wrench, the force arrow
        (its length as a ``scale`` track). Frame k shows the last sample at or after
        t[0] + k / fps.
        """
        import meshcat.animation

        t, q, wrench = _check_log(log, self.arm.n)
        fps = positive_scalar(fps, "fps")
        force_scale = positive_scalar(force_scale, "force_scale")
        times = t[0] + np.arange(math.floor((t[-1] - t[0]) * fps + 1e-9) + 1) / fps
        index = np.minimum(np.searchsorted(t, times - 1e-12), t.size - 1)
        anim = meshcat.animation.Animation(default_framerate=fps)
        model, data = self.arm.model, self.viz.data
        geoms, gdata = self.viz.visual_model, self.viz.visual_data
        names = [
            self.viz.getViewerNodeName(g, pin.GeometryType.VISUAL) for g in geoms.geometryObjects
        ]
        scales = [np.asarray(g.meshScale, float).tolist() for g in geoms.geometryObjects]
        for frame, i in enumerate(index.tolist()):
            with anim.at_frame(self.vis, frame) as f:
                pin.forwardKinematics(model, data, q[i])
                pin.updateGeometryPlacements(model, data, geoms, gdata)
                for k, name in enumerate(names):
                    f[name].set_transform(gdata.oMg[k].homogeneous)
                    f[name].set_property("scale", "vector3", scales[k])
                if wrench is not None:
                    position = self.arm.tool_pose(q[i]).translation
                    for part, T, s in _arrow(position, wrench[i, :3], force_scale):
                        f[f"{_FORCE_NODE}/{part}"].set_transform(T)
                        f[f"{_FORCE_NODE}/{part}"].set_property("scale", "vector3", s.tolist())
        return anim

    def static_html(self) -> str:
        """The current scene (with its animation, if set) as one self-contained HTML page."""
        return self._send(self.vis.static_html)

    def export_html(self, log: object, path: str | Path, *, fps: float = 30.0,
                    force_scale: float = FORCE_SCALE, repetitions: int = 1) -> Path:  # fmt: skip
        """Write a played-back log as a self-contained HTML page; returns the path.

        The page plays the animation `repetitions` times and stays on the last sample. It is
        written atomically (a temporary file in the same folder, then ``os.replace``). The live
        viewer is left showing the last sample, without the animation.
        """
        import meshcat.animation

        path = _check_path(path)
        _, q, wrench = _check_log(log, self.arm.n)
        if isinstance(repetitions, bool) or not isinstance(repetitions, int) or repetitions < 1:
            raise ConfigurationError(f"repetitions = {repetitions!r}; expected an integer >= 1")
        anim = self.animation(log, fps=fps, force_scale=force_scale)
        # meshcat's page replays the animation before the scene's static transforms, and
        # three.js writes a keyframe only when it differs from the value it wrote last: a late
        # static transform would stick. So the animated nodes are reloaded without one (and
        # the arm without its hidden collision geometry).
        self._send(self.vis[_ARM_ROOT].delete)
        for g in self.viz.visual_model.geometryObjects:
            self._send(self.viz.loadViewerGeometryObject, g, pin.GeometryType.VISUAL)
        self._send(self.vis[_FORCE_NODE].delete)
        self._force_drawn = False
        if wrench is not None:
            self._load_arrow()
        self._send(self.vis.set_animation, anim, True, repetitions)
        try:
            html = self.static_html()
        finally:
            self._send(self.vis.set_animation, meshcat.animation.Animation(), False)
            self._send(self.vis[_ARM_ROOT].delete)
            self._send(self.viz.loadViewerModel, _ARM_ROOT)
            self.display(q[-1])
            if wrench is not None:
                self.show_force(q[-1], wrench[-1, :3], scale=force_scale)
        return _write_atomic(path, html)


def _check_path(path: str | Path) -> Path:
    """An HTML file to write: not a folder, in a folder that exists."""
    path = Path(path)
    if path.is_dir():
        raise ConfigurationError(f"path = {str(path)!r} is a folder; expected a file name")
    if not path.parent.is_dir():
        raise ConfigurationError(f"path = {str(path)!r}: folder {str(path.parent)!r} is missing")
    return path


def _write_atomic(path: Path, text: str) -> Path:
    """Write UTF-8 text atomically with `_io` (fsync, the mode of an ordinary file)."""
    return atomic_write_text(path, text)


def export_html(
    arm: Arm,
    log: object,
    path: str | Path,
    *,
    environment: Environment | None = None,
    fps: float = 30.0,
) -> Path:
    """Write a played-back experiment as a self-contained HTML page, for ``spacepeg view``.

    Starts a local meshcat server for the duration of the call.

    Args:
        arm: the arm of the log.
        log: a `SimulationLog` (or an object with t, q and optionally contact_wrench).
        path: the HTML file to write (its folder must exist).
        environment: the plate to draw; default ``log.environment`` if the log has one.
        fps: animation frames per second.

    Returns:
        The path written.
    """
    path = _check_path(path)
    _, q, _ = _check_log(log, arm.n)
    environment = getattr(log, "environment", None) if environment is None else environment
    with Viewer(arm, environment=environment) as viewer:
        viewer.frame(q[0])
        return viewer.export_html(log, path, fps=fps)


def show(arm: Arm, q: ArrayLike | None = None, *, environment: Environment | None = None,
         compliance: Compliance | ArrayLike | None = None, open: bool = False,
         zmq_url: str | None = None, quiet: bool = False) -> Viewer:  # fmt: skip
    """A `Viewer` of the arm at q [rad] (default: paper.Q_INI1 for the paper's arm, else neutral).

    It prints the viewer's URL. For a notebook, end the cell with ``viewer.jupyter_cell()``; in
    a script, end with ``viewer.wait()``: the server stops when the script does. Close the
    viewer when done.

    Args:
        arm: the arm.
        q: joint angles [rad], shape (n,).
        environment: a plate to draw.
        compliance: a (6, 6) tool-frame compliance (or `Compliance`) whose ellipsoid is drawn.
        open: open the viewer in a web browser.
        zmq_url: connect to a running local server instead of starting one.
        quiet: do not print the URL.
    """
    from . import paper

    if q is None:
        q = paper.Q_INI1 if arm.n == paper.N_JOINTS else pin.neutral(arm.model)
    q = arm.check_q(q)
    viewer = Viewer(arm, environment=environment, open=open, zmq_url=zmq_url)
    try:
        viewer.display(q)
        viewer.frame(q)
        if compliance is not None:
            viewer.show_ellipsoid(q, compliance)
    except BaseException:
        viewer.close()
        raise
    if not quiet:
        print(f"meshcat viewer at {viewer.url()} (in a script, viewer.wait() keeps it open)")
    return viewer
