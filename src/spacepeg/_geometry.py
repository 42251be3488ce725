"""Frame helpers shared by `model` and `stiffness`: a revolute joint's axis, a frame along it."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .errors import ModelError


def joint_axis(joint: object) -> NDArray[np.float64]:
    """The unit rotation axis of a Pinocchio revolute joint model, in its own frame, (3,).

    Raises:
        ModelError: the joint is not revolute.
    """
    name = joint.shortname()  # type: ignore[attr-defined]
    for key, axis in (("RX", (1, 0, 0)), ("RY", (0, 1, 0)), ("RZ", (0, 0, 1))):
        if name.endswith(key):
            return np.array(axis, float)
    if "Unaligned" in name:
        return np.asarray(joint.extract().axis, dtype=np.float64)  # type: ignore[attr-defined]
    raise ModelError(f"joint type {name} is not revolute; spacepeg handles revolute arms")


def rotation_z_to(axis: NDArray[np.float64]) -> NDArray[np.float64]:
    """A rotation (3, 3) whose z column is `axis` (normalised here)."""
    z = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])
