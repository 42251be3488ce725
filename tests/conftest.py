"""Shared fixtures: the paper's arm, a Franka Panda from example-robot-data, a seeded RNG."""

from __future__ import annotations

import os

import numpy as np
import pinocchio as pin
import pytest

from spacepeg.model import Arm, example_robot_package_dir, example_robot_urdf

PANDA_URDF = "panda_description/urdf/panda.urdf"
PANDA_TCP = pin.SE3(pin.utils.rotate("z", -np.pi / 4), np.array([0.0, 0.0, 0.1034]))
"""panda_link8 -> panda_hand_tcp, the Franka hand's tool centre point."""


@pytest.fixture(scope="session")
def paper_arm() -> Arm:
    """The paper's 7-DOF arm with its peg, gravity off. Tests must not modify it."""
    return Arm.paper()


@pytest.fixture(scope="session")
def panda_arm() -> Arm:
    """Franka Panda with a ``tool`` frame at the hand's TCP. Tests must not modify it."""
    return Arm.from_urdf(
        example_robot_urdf(PANDA_URDF),
        "panda_link8",
        tool_offset=PANDA_TCP,
        package_dirs=[example_robot_package_dir()],
    )


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)


DECLARED_DEPENDENCIES = ("chromium", "nbformat", "nbclient", "ipykernel", "roboticstoolbox")
"""What the tests need beyond the package: [test]'s extras and the browser test's Chromium
(.ci/run installs it). A skip whose reason names one of them is a failure in CI."""


def in_ci() -> bool:
    """True where the CI variable is set (CI=true, as .ci/run and hosted runners set it)."""
    return os.environ.get("CI", "").lower() not in ("", "0", "false", "no")


def _skip_reason(report: pytest.TestReport | pytest.CollectReport) -> str:
    longrepr = report.longrepr
    return str(longrepr[2]) if isinstance(longrepr, tuple) else str(longrepr)


def _fail_declared_skip(report: pytest.TestReport | pytest.CollectReport) -> None:
    """In CI, turn a skip for a missing declared dependency into a failure, in place."""
    if not (report.skipped and in_ci()) or hasattr(report, "wasxfail"):
        return
    reason = _skip_reason(report)
    missing = [d for d in DECLARED_DEPENDENCIES if d in reason.lower()]
    if missing:
        report.outcome = "failed"
        report.longrepr = (
            f"skipped in CI for want of {', '.join(missing)}, a declared test dependency "
            f"(CI must install it): {reason}"
        )


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo) -> object:
    outcome = yield
    _fail_declared_skip(outcome.get_result())


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector: pytest.Collector) -> object:
    outcome = yield
    _fail_declared_skip(outcome.get_result())
