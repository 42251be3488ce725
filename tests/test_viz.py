"""spacepeg.viz on live meshcat servers: binding, scene contents, playback and HTML export.

The scene is read back from the server itself: `Viewer.static_html` embeds every meshcat
command as a base64 msgpack blob, which `scene` decodes.
"""

from __future__ import annotations

import base64
import os
import re
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from spacepeg import meshcat_server, paper
from spacepeg.contact import Environment
from spacepeg.errors import ConfigurationError
from spacepeg.model import PAPER_URDF, Arm
from spacepeg.viz import (
    FORCE_SCALE,
    MeshcatServer,
    Viewer,
    ViewerError,
    export_html,
    plate_mesh,
    show,
)

ENV = Environment.default(center=tuple(paper.X_DST_POSITION[:2]))
HEAD_LENGTH = 0.03  # viz's arrow head [m]


@dataclass
class Log:
    """The duck-typed log viz reads: t (N,) [s], q (N, n) [rad], contact_wrench (N, 6)."""

    t: np.ndarray
    q: np.ndarray
    contact_wrench: np.ndarray


def make_log(n: int = 5, duration: float = 0.04) -> Log:
    """Q_INI1 -> Q_INI2 while the contact force ramps from 0 to (10, 0, 100) N."""
    s = np.linspace(0.0, 1.0, n)
    wrench = np.zeros((n, 6))
    wrench[:, 0], wrench[:, 2] = 10.0 * s, 100.0 * s
    return Log(duration * s, paper.Q_INI1 + np.outer(s, paper.Q_INI2 - paper.Q_INI1), wrench)


def scene(html: str) -> list[dict]:
    """The meshcat commands embedded in a static page, in order."""
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def last(commands: list[dict], kind: str, path: str) -> dict:
    found = [c for c in commands if c["type"] == kind and c.get("path") == path]
    assert found, f"no {kind} at {path}"
    return found[-1]


def matrix(command: dict) -> np.ndarray:
    return np.array(command["matrix"], dtype=float).reshape(4, 4).T  # column-major


def placements(arm: Arm, q) -> dict[str, np.ndarray]:
    """World placement (4, 4) of every visual geometry at q, by its viewer node path."""
    data, gdata = arm.model.createData(), arm.visual_model.createData()
    pin.forwardKinematics(arm.model, data, np.asarray(q, dtype=float))
    pin.updateGeometryPlacements(arm.model, data, arm.visual_model, gdata)
    return {
        f"/meshcat/arm/visuals/{g.name}": gdata.oMg[i].homogeneous
        for i, g in enumerate(arm.visual_model.geometryObjects)
    }


def listeners(port: int) -> set[str]:
    """Local addresses with a TCP socket listening on `port`, from /proc/net/tcp{,6}."""
    found = set()
    for name, width in (("tcp", 8), ("tcp6", 32)):
        table = Path("/proc/net") / name
        if not table.exists():
            continue
        for line in table.read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, hex_port = local.split(":")
            if state != "0A" or int(hex_port, 16) != port:  # 0A: LISTEN
                continue
            raw = bytes.fromhex(address)
            if width == 8:
                found.add(socket.inet_ntop(socket.AF_INET, raw[::-1]))
            else:  # four little-endian 32-bit words
                words = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
                found.add(socket.inet_ntop(socket.AF_INET6, words))
    return found


def children() -> set[int]:
    """Process ids whose parent is this process."""
    me, out = os.getpid(), set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == me:
                out.add(int(entry.name))
    return out


def port_of(url: str) -> int:
    return int(urlsplit(url).port)


@pytest.fixture(scope="module")
def server():
    srv = MeshcatServer()
    yield srv
    srv.close()
    assert not srv.alive


@pytest.fixture
def viewer(paper_arm, server):
    v = Viewer(paper_arm, zmq_url=server.zmq_url)
    yield v
    v.vis.delete()  # the server's scene outlives a viewer: each test starts from nothing
    v.close()


needs_proc = pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc")


# ---------------------------------------------------------------------------- server
@needs_proc
def test_server_listens_on_loopback_only(server):
    assert urlsplit(server.zmq_url).hostname == "127.0.0.1"
    assert urlsplit(server.web_url).hostname == "127.0.0.1"
    assert listeners(port_of(server.zmq_url)) == {"127.0.0.1"}
    assert listeners(port_of(server.web_url)) == {"127.0.0.1"}


@needs_proc
def test_upstream_meshcat_server_listens_on_all_interfaces():
    """The reason for MeshcatServer: meshcat 0.3.2's web server binds 0.0.0.0 and [::]."""
    proc = subprocess.Popen(
        [sys.executable, "-u", "-m", "meshcat.servers.zmqserver"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        lines = [proc.stdout.readline().strip() for _ in range(2)]
        web_url = next(line.split("=", 1)[1] for line in lines if line.startswith("web_url="))
        assert urlsplit(web_url).hostname == "127.0.0.1"  # what it says...
        assert listeners(port_of(web_url)) & {"0.0.0.0", "::"}  # ...and what it does
    finally:
        proc.kill()
        proc.wait()
        proc.stdout.close()


def test_a_server_that_fails_to_start_raises_viewer_error(monkeypatch):
    failing = "import sys; sys.stderr.write('boom'); sys.exit(3)"
    monkeypatch.setattr(meshcat_server, "_SERVER_CODE", failing)
    with pytest.raises(ViewerError, match="exited with code 3: boom"):
        MeshcatServer()


def test_a_silent_server_times_out_and_is_stopped(monkeypatch):
    before = children()
    monkeypatch.setattr(meshcat_server, "_SERVER_CODE", "import time; time.sleep(60)")
    with pytest.raises(ViewerError, match=r"no URLs within 0\.5 s"):
        MeshcatServer(timeout=0.5)
    assert children() <= before


def test_viewer_starts_and_stops_its_own_server(paper_arm):
    before = children()
    with Viewer(paper_arm, environment=ENV) as v:
        assert v.server is not None and v.server.alive
        assert v.url() == v.server.web_url
        assert urlsplit(v.url()).hostname == "127.0.0.1"
        assert v.server.process.pid in children() - before
    assert not v.server.alive
    assert children() <= before


def test_viewer_connects_to_a_running_server(paper_arm, server):
    with Viewer(paper_arm, zmq_url=server.zmq_url) as v:
        assert v.server is None
        assert v.url() == server.web_url
    assert server.alive  # closing a connected viewer leaves the server running


def test_no_server_at_the_url_raises_viewer_error(paper_arm):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(ViewerError, match=f"127.0.0.1:{port}"):
        Viewer(paper_arm, zmq_url=f"tcp://127.0.0.1:{port}", timeout=0.3)


def test_a_dead_server_raises_viewer_error(paper_arm):
    import zmq

    # the default start-up timeout (a loaded machine may need seconds to start the server);
    # only the wait for an answer is shortened, on the viewer's own socket
    with Viewer(paper_arm) as v:
        v.vis.window.zmq_socket.setsockopt(zmq.RCVTIMEO, 1000)
        v.server.process.kill()
        v.server.process.wait()
        with pytest.raises(ViewerError, match="did not answer"):
            v.display(paper.Q_INI1)


@pytest.mark.parametrize(
    "url",
    ["tcp://0.0.0.0:6000", "tcp://192.168.1.5:6000", "http://127.0.0.1:7000", "tcp://127.0.0.1"],
)
def test_non_local_zmq_urls_are_refused(paper_arm, url):
    with pytest.raises(ConfigurationError, match=re.escape(repr(url))):
        Viewer(paper_arm, zmq_url=url)


def test_an_arm_without_visuals_is_refused():
    bare = Arm(pin.buildModelFromUrdf(str(PAPER_URDF)), "tool")
    with pytest.raises(ConfigurationError, match="no visual model"):
        Viewer(bare)


# ---------------------------------------------------------------------------- drawing
def test_display_places_every_link(viewer, paper_arm):
    viewer.display(paper.Q_INI1)
    commands = scene(viewer.static_html())
    expected = placements(paper_arm, paper.Q_INI1)
    assert len(expected) == paper_arm.visual_model.ngeoms
    for path, T in expected.items():
        assert last(commands, "set_object", path)
        np.testing.assert_allclose(matrix(last(commands, "set_transform", path)), T, atol=1e-12)
    np.testing.assert_array_equal(viewer.q, paper.Q_INI1)


def test_frame_centres_the_arm_and_fills_the_view(viewer):
    viewer.display(paper.Q_INI1)
    viewer.frame(aspect=4 / 3)
    target, position = viewer.camera
    px, py = project(viewer._geometry_points(paper.Q_INI1), target, position, 800, 600)
    assert px.min() >= 0 and px.max() <= 800 and py.min() >= 0 and py.max() <= 600
    fill = max((px.max() - px.min()) / 800, (py.max() - py.min()) / 600)
    assert fill == pytest.approx(1 / 1.08)  # the limiting axis, at the default margin
    assert 0.5 * (px.min() + px.max()) == pytest.approx(400)
    assert 0.5 * (py.min() + py.max()) == pytest.approx(300)


def project(points, target, position, width, height, fov=75.0):
    """Pixel coordinates of world points seen by meshcat's camera (z up, vertical fov)."""
    f = (target - position) / np.linalg.norm(target - position)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    d = points - position
    tv = np.tan(np.radians(fov) / 2)
    x = (d @ r) / ((d @ f) * tv * width / height)
    y = (d @ u) / ((d @ f) * tv)
    return (x + 1) / 2 * width, (1 - y) / 2 * height


def test_look_at_shifts_the_scene_to_the_target(viewer):
    target, position = np.array([0.1, 0.5, 0.4]), np.array([2.0, 1.0, 1.5])
    viewer.look_at(target, position)
    commands = scene(viewer.static_html())
    for node in ("/meshcat", "/Grid", "/Axes"):
        np.testing.assert_allclose(matrix(last(commands, "set_transform", node))[:3, 3], -target)
    cam = last(commands, "set_property", "/Cameras/default/rotated/<object>")
    offset = position - target
    np.testing.assert_allclose(cam["value"], [offset[0], offset[2], -offset[1]])
    with pytest.raises(ConfigurationError, match="away from the target"):
        viewer.look_at(target, target)


def test_plate_mesh_is_the_closed_plate_minus_the_chamfered_hole():
    hole, n = ENV.hole, 96
    vertices, faces, colours = plate_mesh(hole, segments=n)
    assert colours.shape == vertices.shape and faces.max() < len(vertices)
    v0, v1, v2 = (vertices[faces[:, i]] for i in range(3))
    volume = np.einsum("ij,ij->i", v0, np.cross(v1, v2)).sum() / 6  # > 0: normals outward
    area = lambda r: n / 2 * r**2 * np.sin(2 * np.pi / n)  # noqa: E731 (regular n-gon)
    a, c, thickness, half = hole.radius, hole.chamfer, hole.thickness, hole.plate_half_size
    cone = c / 3 * (area(a) + area(a + c) + np.sqrt(area(a) * area(a + c)))
    assert volume == pytest.approx((2 * half) ** 2 * thickness - area(a) * (thickness - c) - cone)
    # closed: with coincident vertices merged, every edge borders exactly two faces
    _, ids = np.unique(np.round(vertices, 9), axis=0, return_inverse=True)
    tri = ids.ravel()[faces]
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    assert set(np.unique(edges, axis=0, return_counts=True)[1]) == {2}
    rel = vertices[:, :2] - hole.center
    assert np.min(np.hypot(*rel.T)) == pytest.approx(a)  # the bore
    assert vertices[:, 2].max() == hole.surface_z
    assert vertices[:, 2].min() == pytest.approx(hole.surface_z - thickness)
    assert np.abs(rel).max() == pytest.approx(half)


@pytest.mark.parametrize("segments", [0, 12, 100])
def test_plate_mesh_needs_a_multiple_of_eight_segments(segments):
    with pytest.raises(ConfigurationError, match=f"segments = {segments}"):
        plate_mesh(ENV.hole, segments=segments)


def test_show_environment_draws_the_plate(viewer):
    viewer.show_environment(ENV)
    command = last(scene(viewer.static_html()), "set_object", "/meshcat/spacepeg/environment/plate")
    geometry = command["object"]["geometries"][0]
    assert geometry["type"] == "BufferGeometry"
    assert command["object"]["materials"][0]["vertexColors"] == 2


def test_ellipsoid_has_the_compliance_axes_at_the_tool(viewer, paper_arm, rng):
    Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    C_ff = Q @ np.diag([3e-4, 2e-4, 1e-4]) @ Q.T  # SPD, radii 3e-4, 2e-4, 1e-4 m/N
    C = np.zeros((6, 6))
    C[:3, :3], C[3:, 3:] = C_ff, 1e-5 * np.eye(3)
    radii = viewer.show_ellipsoid(paper.Q_INI1, C, scale=500.0)
    np.testing.assert_allclose(radii, [0.15, 0.1, 0.05])
    commands = scene(viewer.static_html())
    path = "/meshcat/spacepeg/ellipsoid/compliance"
    intrinsic = np.array(last(commands, "set_object", path)["object"]["object"]["matrix"])
    np.testing.assert_allclose(intrinsic.reshape(4, 4), np.diag([*radii, 1.0]))
    T = matrix(last(commands, "set_transform", path))
    tool = paper_arm.tool_pose(paper.Q_INI1)
    np.testing.assert_allclose(T[:3, 3], tool.translation, atol=1e-12)
    # the drawn ellipsoid's shape matrix is scale^2 R C_ff^2 R^T (R the tool rotation)
    shape = T[:3, :3] @ np.diag(radii**2) @ T[:3, :3].T
    want = 500.0**2 * tool.rotation @ C_ff @ C_ff @ tool.rotation.T
    np.testing.assert_allclose(shape, want, atol=1e-12)


def test_ellipsoid_of_the_paper_arm(viewer, paper_arm):
    from spacepeg.stiffness import compliance

    radii = viewer.show_ellipsoid(
        paper.Q_INI1, compliance(paper_arm, paper.Q_INI1, paper.KC_INITIAL), name="ini1"
    )
    assert np.all(radii > 0) and 0.01 < radii.max() < 1.0  # visible at the arm's scale
    assert last(scene(viewer.static_html()), "set_object", "/meshcat/spacepeg/ellipsoid/ini1")


def test_compare_draws_the_second_posture_as_a_ghost(viewer, paper_arm):
    viewer.compare(paper.Q_INI1, paper.Q_INI2)
    commands = scene(viewer.static_html())
    for path, T in placements(paper_arm, paper.Q_INI2).items():
        ghost = path.replace("/arm/", "/ghost/")
        np.testing.assert_allclose(matrix(last(commands, "set_transform", ghost)), T, atol=1e-12)
        material = last(commands, "set_object", ghost)["object"]["materials"][0]
        assert material["transparent"] and material["opacity"] == pytest.approx(0.35)
    for path, T in placements(paper_arm, paper.Q_INI1).items():
        np.testing.assert_allclose(matrix(last(commands, "set_transform", path)), T, atol=1e-12)
    assert last(commands, "set_property", "/meshcat/ghost")["value"] is True
    viewer.show_ghost(False)
    assert last(scene(viewer.static_html()), "set_property", "/meshcat/ghost")["value"] is False


# ---------------------------------------------------------------------------- playback
def arrow_tip(commands) -> np.ndarray:
    """The arrow's tip from the head's transform: its centre plus half its scaled length."""
    T = matrix(last(commands, "set_transform", "/meshcat/spacepeg/force/head"))
    return T[:3, 3] + T[:3, :3] @ np.array([0.0, 0.5 * HEAD_LENGTH, 0.0])


def test_play_ends_on_the_last_sample_with_the_force_arrow(viewer, paper_arm):
    log = make_log()
    viewer.play(log, speed=1.0)
    commands = scene(viewer.static_html())
    for path, T in placements(paper_arm, log.q[-1]).items():
        np.testing.assert_allclose(matrix(last(commands, "set_transform", path)), T, atol=1e-12)
    tool = paper_arm.tool_pose(log.q[-1]).translation
    force = log.contact_wrench[-1, :3]
    np.testing.assert_allclose(arrow_tip(commands), tool + FORCE_SCALE * force, atol=1e-12)
    shaft = matrix(last(commands, "set_transform", "/meshcat/spacepeg/force/shaft"))
    # the unit-height shaft is stretched to |f| * scale minus the head
    length = np.linalg.norm(force) * FORCE_SCALE - HEAD_LENGTH
    assert np.linalg.norm(shaft[:3, 1]) == pytest.approx(length)


class _FakeClock:
    """A clock that advances only when slept on: the pacing of `play`, free of machine load."""

    def __init__(self) -> None:
        self.now = 0.0
        self.slept: list[float] = []

    def perf_counter(self) -> float:
        return self.now

    monotonic = perf_counter

    def sleep(self, seconds: float) -> None:
        self.slept.append(seconds)
        self.now += seconds


def test_play_runs_in_log_time_over_speed(viewer, monkeypatch):
    import spacepeg.viz

    log = make_log(n=31, duration=0.3)
    clock = _FakeClock()
    monkeypatch.setattr(spacepeg.viz, "time", clock)
    viewer.play(log, speed=2.0, stride=3)
    # samples 0, 3, ..., 30 each shown at t / speed: 10 sleeps of 0.015 s, ending at 0.15 s
    assert clock.now == pytest.approx(0.3 / 2.0, abs=1e-12)
    np.testing.assert_allclose(clock.slept, np.full(10, 0.015), atol=1e-12)


def test_animation_holds_every_link_and_the_arrow(viewer, paper_arm):
    log = make_log(n=101, duration=1.0)
    anim = viewer.animation(log, fps=30)
    clips = {path.lower(): clip.lower() for path, clip in anim.clips.items()}
    arm_paths = placements(paper_arm, log.q[-1])
    force_paths = {f"/meshcat/spacepeg/force/{p}" for p in ("shaft", "head")}
    assert set(clips) == set(arm_paths) | force_paths
    for clip in clips.values():
        assert clip["fps"] == 30
        assert [t["name"] for t in clip["tracks"]] == [".position", ".quaternion", ".scale"]
        assert [k["time"] for k in clip["tracks"][0]["keys"]] == list(range(31))
    for path, T in arm_paths.items():
        end = clips[path]["tracks"][0]["keys"][-1]["value"]
        np.testing.assert_allclose(end, T[:3, 3], atol=1e-12)
    head = clips["/meshcat/spacepeg/force/head"]["tracks"]
    assert head[2]["keys"][0]["value"][0] < 1e-6  # no force at t = 0: the arrow is a point
    assert head[2]["keys"][-1]["value"] == [1.0, 1.0, 1.0]


def test_export_html_writes_the_played_back_scene(viewer, paper_arm, tmp_path):
    viewer.show_environment(ENV)
    log = make_log(n=31, duration=1.0)
    path = viewer.export_html(log, tmp_path / "run.html")
    assert path == tmp_path / "run.html" and os.listdir(tmp_path) == ["run.html"]
    text = path.read_text(encoding="utf-8")
    assert path.stat().st_size > 500_000  # meshcat's viewer script is inlined
    assert "new MeshCat.Viewer" in text
    commands = scene(text)
    animation = last(commands, "set_animation", "")
    animated = {a["path"] for a in animation["animations"]}
    assert "/meshcat/arm/visuals/peg_0" in animated
    assert "/meshcat/spacepeg/force/head" in animated
    assert last(commands, "set_object", "/meshcat/spacepeg/environment/plate")
    # the animated nodes carry no static transform that the page could apply late
    assert not [c for c in commands if c["type"] == "set_transform" and c["path"] in animated]
    # the live viewer keeps the last sample, without the animation
    live = scene(viewer.static_html())
    assert last(live, "set_animation", "")["animations"] == []
    peg = placements(paper_arm, log.q[-1])["/meshcat/arm/visuals/peg_0"]
    np.testing.assert_allclose(
        matrix(last(live, "set_transform", "/meshcat/arm/visuals/peg_0")), peg
    )


def test_export_html_replaces_the_file_atomically(viewer, tmp_path):
    path = tmp_path / "run.html"
    path.write_text("old")
    viewer.export_html(make_log(), path)
    assert "new MeshCat.Viewer" in path.read_text(encoding="utf-8")
    assert os.listdir(tmp_path) == ["run.html"]  # no temporary file left


def test_module_export_html_of_a_simulation_log(paper_arm, tmp_path):
    from spacepeg.simulate import SimulationLog

    duck = make_log(n=11, duration=0.2)
    n = len(duck.t)
    log = SimulationLog(
        t=duck.t,
        q=duck.q,
        v=np.zeros_like(duck.q),
        tool_position=np.zeros((n, 3)),
        tool_rotation=np.tile(np.eye(3), (n, 1, 1)),
        plan_position=np.zeros((n, 3)),
        contact_wrench=duck.contact_wrench,
        base_wrench=np.zeros((n, 6)),
        phase=np.array(["approach"] * n),
        substeps=np.ones(n, dtype=int),
        internals={},
        hole_found_time=None,
        inserted=False,
        search_exhausted=False,
        environment=ENV,
    )
    before = children()
    path = export_html(paper_arm, log, tmp_path / "sim.html")
    assert children() <= before  # its server is gone
    # written through _io: the mode of an ordinary file (mkstemp's own is 0600), no temp left
    assert oct(path.stat().st_mode & 0o777) == "0o644"
    assert [p.name for p in tmp_path.iterdir()] == ["sim.html"]
    commands = scene(path.read_text(encoding="utf-8"))
    assert last(commands, "set_object", "/meshcat/spacepeg/environment/plate")  # log.environment
    assert last(commands, "set_animation", "")["animations"]


def test_show_draws_q_ini1_and_the_ellipsoid(paper_arm, capsys):
    C = np.diag([2e-4, 2e-4, 1e-4, 1e-5, 1e-5, 1e-5])
    viewer = show(paper_arm, environment=ENV, compliance=C)
    try:
        # issue 26, 10: the URL is printed, and a script can wait on the viewer
        assert capsys.readouterr().out.startswith(f"meshcat viewer at {viewer.url()} ")
        start = time.monotonic()
        viewer.wait(timeout=0.3)
        assert 0.3 <= time.monotonic() - start < 2.0 and viewer.server.alive
        np.testing.assert_array_equal(viewer.q, paper.Q_INI1)
        commands = scene(viewer.static_html())
        assert last(commands, "set_object", "/meshcat/spacepeg/ellipsoid/compliance")
        assert "iframe" in viewer.jupyter_cell().data
    finally:
        viewer.close()
    assert not viewer.server.alive


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("q", "match"),
    [
        (np.zeros(6), r"shape \(6,\)"),
        (np.zeros((7, 2)), r"shape \(7, 2\)"),
        (np.r_[np.nan, np.zeros(6)], "NaN"),
        (np.r_[np.inf, np.zeros(6)], "NaN or inf"),
    ],
)
def test_bad_postures_raise(viewer, q, match):
    with pytest.raises(ConfigurationError, match=match):
        viewer.display(q)
    with pytest.raises(ConfigurationError, match=match):
        viewer.compare(paper.Q_INI1, q)
    with pytest.raises(ConfigurationError, match=match):
        viewer.show_ellipsoid(q, np.eye(6) * 1e-4)


def bad_logs():
    good = make_log()
    nan_q = good.q.copy()
    nan_q[2, 3] = np.nan
    return [
        (Log(np.zeros(0), np.zeros((0, 7)), np.zeros((0, 6))), "0 samples"),
        (Log(good.t, good.q[:, :6], good.contact_wrench), r"log.q has shape \(5, 6\)"),
        (Log(good.t, nan_q, good.contact_wrench), "log.q contains NaN"),
        (Log(good.t[::-1], good.q, good.contact_wrench), "log.t decreases"),
        (Log(good.t, good.q, good.contact_wrench[:, :3]), "log.contact_wrench has shape"),
        (object(), "has no field 't'"),
    ]


@pytest.mark.parametrize(("log", "match"), bad_logs())
def test_bad_logs_raise(viewer, tmp_path, log, match):
    with pytest.raises(ConfigurationError, match=match):
        viewer.play(log)
    with pytest.raises(ConfigurationError, match=match):
        viewer.animation(log)
    with pytest.raises(ConfigurationError, match=match):
        viewer.export_html(log, tmp_path / "x.html")
    assert not (tmp_path / "x.html").exists()


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda v: v.play(make_log(), speed=0.0), "speed = 0.0"),
        (lambda v: v.play(make_log(), stride=0), "stride = 0"),
        (lambda v: v.play(make_log(), stride=1.5), "stride = 1.5"),
        (lambda v: v.animation(make_log(), fps=-1), "fps = -1"),
        (lambda v: v.show_ellipsoid(paper.Q_INI1, np.eye(3)), r"C has shape \(3, 3\)"),
        (lambda v: v.show_ellipsoid(paper.Q_INI1, np.full((6, 6), np.nan)), "C contains NaN"),
        (lambda v: v.show_ellipsoid(paper.Q_INI1, np.eye(6), scale=-1), "scale = -1"),
        (lambda v: v.show_ellipsoid(paper.Q_INI1, np.eye(6), opacity=2), "opacity = 2"),
        (lambda v: v.show_ellipsoid(paper.Q_INI1, np.eye(6), name="a/b"), "name = 'a/b'"),
        (lambda v: v.show_environment(object()), "expected a spacepeg.contact.Environment"),
        (lambda v: v.show_force(paper.Q_INI1, np.ones(4)), r"force has shape \(4,\)"),
        (lambda v: v.compare(paper.Q_INI1, paper.Q_INI2, ghost_color=(1, 0, 0, 2)), "ghost_c"),
        (lambda v: v.frame(direction=np.zeros(3)), "direction"),
        (lambda v: v.export_html(make_log(), "/no/such/folder/x.html"), "is missing"),
        (lambda v: v.export_html(make_log(), "out.html", repetitions=0), "repetitions = 0"),
    ],
)
def test_bad_arguments_raise(viewer, call, match):
    with pytest.raises(ConfigurationError, match=match):
        call(viewer)
