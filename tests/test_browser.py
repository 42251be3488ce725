"""An exported page in a real browser: headless Chromium must draw the arm and its force arrow.

The pixel criterion is checked on two pages from the same viewer and camera: the played-back
experiment, which must pass it, and the same scene with the arm and the task objects deleted,
which must not. Background pixels are meshcat's vertical gradient from lightskyblue (top) to
midnightblue (bottom); a pixel is foreground when it is more than 40 levels off that gradient.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from spacepeg import paper
from spacepeg.contact import Environment
from spacepeg.viz import FORCE_SCALE, Viewer

CHROMIUM = Path(
    os.environ.get("SPACEPEG_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
)
"""The headless browser: $SPACEPEG_CHROMIUM, else `chromium` on the PATH (.ci/run checks it)."""
pytestmark = [
    pytest.mark.skipif(
        not CHROMIUM.exists(),
        reason=f"needs headless Chromium at {CHROMIUM} (Debian package 'chromium'; .ci/run "
        "installs it, and in CI this skip is a failure: tests/conftest.py)",
    ),
    # end to end through a real browser: the full tier
    pytest.mark.slow,
]

WIDTH, HEIGHT = 800, 600
TOP, BOTTOM = np.array([135.0, 206.0, 250.0]), np.array([25.0, 25.0, 112.0])
CONTROLS = 24  # meshcat's "Open Controls" bar, black, along the top [px]


@dataclass
class Log:
    """The duck-typed log viz reads: t (N,) [s], q (N, n) [rad], contact_wrench (N, 6)."""

    t: np.ndarray
    q: np.ndarray
    contact_wrench: np.ndarray


def screenshot(page: Path, folder: Path) -> np.ndarray:
    """Render page in headless Chromium; the screenshot as an (H, W, 3) array."""
    from PIL import Image

    out = folder / f"{page.stem}.png"
    # a headless Chromium that hangs (seen once on a loaded CI machine: no output for 120 s,
    # four times in a row, then fine) says nothing about the page: one more try with a fresh
    # profile before the test fails
    for attempt in (1, 2):
        command = [
            str(CHROMIUM),
            "--headless=new",
            "--no-sandbox",
            "--enable-unsafe-swiftshader",
            "--use-angle=swiftshader",
            f"--window-size={WIDTH},{HEIGHT}",
            "--virtual-time-budget=8000",
            "--disable-gpu",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={folder / f'{page.stem}-profile-{attempt}'}",
            f"--screenshot={out}",
            page.as_uri(),
        ]
        # its own session, so that a hung browser and its helper processes can all be ended
        proc = subprocess.Popen(
            command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
        )
        try:
            _, err = proc.communicate(timeout=120)
            break
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    else:
        pytest.fail(f"chromium did not finish rendering {page.name} within 120 s, twice")
    assert out.exists(), f"chromium (exit {proc.returncode}) wrote no screenshot: {err[-2000:]}"
    return np.asarray(Image.open(out).convert("RGB")).astype(float)


def project(points, target, position, fov=75.0):
    """Pixel coordinates of world points seen by meshcat's camera (z up, vertical fov [deg])."""
    f = (target - position) / np.linalg.norm(target - position)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    d = np.atleast_2d(points) - position
    tan_v = np.tan(np.radians(fov) / 2)
    x = (d @ r) / ((d @ f) * tan_v * WIDTH / HEIGHT)
    y = (d @ u) / ((d @ f) * tan_v)
    return (x + 1) / 2 * WIDTH, (1 - y) / 2 * HEIGHT


def counts(image: np.ndarray, box: tuple[int, int, int, int], tip: tuple[float, float]) -> dict:
    """Foreground, blue-link and red-arrow pixel counts in the arm's box / near the arrow."""
    s = (np.arange(HEIGHT) + 0.5) / HEIGHT
    background = TOP + s[:, None] * (BOTTOM - TOP)
    foreground = np.abs(image - background[:, None, :]).max(axis=2) > 40
    x0, y0, x1, y1 = box
    fg, sub = foreground[y0:y1, x0:x1], image[y0:y1, x0:x1]
    # the links' blue (0.2, 0.4, 0.8) lit: much bluer than red, and off the blue gradient
    blue = fg & (sub[..., 2] - sub[..., 0] > 90) & (sub[..., 2] > 120)
    red = (image[..., 0] > 150) & (image[..., 1] < 70) & (image[..., 2] < 70)
    yy, xx = np.mgrid[:HEIGHT, :WIDTH]
    near_tip = (xx - tip[0]) ** 2 + (yy - tip[1]) ** 2 < 80**2
    return {
        "foreground": float(fg.mean()),
        "blue": float(blue.mean()),
        "arrow": int((red & near_tip).sum()),
    }


def shows_arm(c: dict) -> bool:
    """The criterion: over 15 % of the arm's box is drawn, over 5 % in the links' blue."""
    return c["foreground"] > 0.15 and c["blue"] > 0.05


@pytest.fixture(scope="module")
def rendered(paper_arm, tmp_path_factory):
    """Screenshots of the played-back run and of the same scene emptied, and where to look."""
    folder = tmp_path_factory.mktemp("browser")
    n = 31
    s = np.linspace(0.0, 1.0, n)
    wrench = np.zeros((n, 6))
    wrench[:, 2] = 100.0 * s  # 0 N at the start: the arrow exists only if the page played
    log = Log(s, paper.Q_INI1 + np.outer(s, paper.Q_INI2 - paper.Q_INI1), wrench)
    env = Environment.default(center=tuple(paper.X_DST_POSITION[:2]))
    with Viewer(paper_arm, environment=env) as viewer:
        viewer.display(log.q[0])
        viewer.frame(aspect=WIDTH / HEIGHT)
        arm_page = viewer.export_html(log, folder / "arm.html")
        for node in ("arm", "spacepeg"):
            viewer.vis[node].delete()
        empty_page = folder / "empty.html"
        empty_page.write_text(viewer.static_html(), encoding="utf-8")
        target, position = viewer.camera
        px, py = project(viewer._geometry_points(log.q[-1]), target, position)
    tool = paper_arm.tool_pose(log.q[-1]).translation
    mid = tool + 0.5 * FORCE_SCALE * wrench[-1, :3]
    tip = tuple(float(v[0]) for v in project(mid, target, position))
    box = (
        max(int(px.min()), 0),
        max(int(py.min()), CONTROLS),
        min(int(px.max()) + 1, WIDTH),
        min(int(py.max()) + 1, HEIGHT),
    )
    return {
        "box": box,
        "tip": tip,
        "arm": screenshot(arm_page, folder),
        "empty": screenshot(empty_page, folder),
    }


def test_the_camera_frames_the_arm(rendered):
    x0, y0, x1, y1 = rendered["box"]
    assert (x1 - x0) / WIDTH > 0.8 or (y1 - y0) / HEIGHT > 0.8


def test_the_exported_page_shows_the_arm(rendered):
    c = counts(rendered["arm"], rendered["box"], rendered["tip"])
    assert shows_arm(c), c


def test_an_empty_scene_fails_the_same_criterion(rendered):
    c = counts(rendered["empty"], rendered["box"], rendered["tip"])
    assert not shows_arm(c), c


def test_the_page_plays_back_to_the_last_contact_force(rendered):
    played = counts(rendered["arm"], rendered["box"], rendered["tip"])["arrow"]
    empty = counts(rendered["empty"], rendered["box"], rendered["tip"])["arrow"]
    assert played > 300 and empty < 50, (played, empty)
