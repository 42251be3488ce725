"""Shared fixtures: the paper's arm, a Franka Panda from example-robot-data, a seeded RNG."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from spacepeg.model import Arm, example_robot_package_dir, example_robot_urdf

# in CI, a skip for a missing declared test dependency is a failure (tests/ci_skips.py)
pytest_plugins = ["ci_skips"]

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


def pytest_sessionfinish(session, exitstatus):
    """With SPACEPEG_SPREAD_FILE set, write the deviations that tests/spread.py's comparisons
    saw (benchmarks/kernel_spread.py reads them)."""
    import os

    path = os.environ.get("SPACEPEG_SPREAD_FILE")
    if path:
        import spread

        spread.write(path)
