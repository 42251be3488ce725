"""What a plant is to the loop: the `Plant` protocol, its `PlantState` and the `StepRecord`.

The state and the record carry the arm's and the contact's quantities every plant has, plus
one section per part that has a state of its own (a floating base's pose and twist; the
flexible joints' motors): a part adds a section under its name, never a field that other
plants fill with None, and the record is written by name, so a new section cannot shift the
columns of another.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..contact import Environment
from ..errors import ConfigurationError
from ..sensor import ForceSensor
from ..servo import JointCommand

__all__ = [
    "NO_SECTIONS",
    "Plant",
    "PlantState",
    "StepRecord",
    "StepwisePlant",
    "record_steps",
]

NO_SECTIONS: Mapping[str, tuple] = {}
"""The sections of a plant whose parts keep no state of their own (shared: never modified)."""


class PlantState(NamedTuple):
    """The plant's output after one step (what the 1 kHz measurement sees).

    Attributes:
        q, v: joint angles [rad] and velocities [rad/s], (n,) (the link side).
        tool: tool placement in the world (a fixed-base plant's own object, current until its
            next step: copy it to keep it).
        contact_wrench: environment on peg, world axes, about the tool origin, the mean over
            the step's sub-steps [N; N m], (6,).
        base_wrench: the arm's wrench on its base (`Arm.base_wrench` convention: world axes,
            about the world origin) [N; N m], (6,).
        substeps: integration sub-steps taken in the step.
        in_contact: any sub-step of the step touched the plate.
        contact_impulse: the contact's impulse on the peg over the step, world axes, about
            the world origin [N s; N m s], (6,).
        contact_peak: the largest contact force |f| of any sub-step of the step [N]: the
            instant value that the step's mean `contact_wrench` (the sensor's 1 ms mean)
            hides.
        sections: the parts' own states by part name, e.g. ``"base"``: a floating base's
            `plant.bases.BaseSample`; empty for a plant whose parts keep none.
        contact_surfaces: the hole's surfaces in contact at the sub-step of `contact_peak`, a
            bit set of `contact.SURFACES` (`contact.surface_name` names it); 0 without contact.
    """

    q: np.ndarray
    v: np.ndarray
    tool: pin.SE3
    contact_wrench: np.ndarray
    base_wrench: np.ndarray
    substeps: int
    in_contact: bool
    contact_impulse: np.ndarray
    contact_peak: float = 0.0
    sections: Mapping[str, tuple] = NO_SECTIONS
    contact_surfaces: int = 0

    @property
    def base(self) -> pin.SE3:
        """The base (bus) placement in the world; the identity for a fixed base."""
        sample = self.sections.get("base")
        if sample is None:
            return pin.SE3.Identity()
        return pin.SE3(sample.rotation, sample.position)  # type: ignore[attr-defined]

    @property
    def base_twist(self) -> np.ndarray:
        """The base's twist in its own frame [m/s; rad/s], (6,); zeros for a fixed base."""
        sample = self.sections.get("base")
        return np.zeros(6) if sample is None else sample.twist  # type: ignore[attr-defined]


@runtime_checkable
class Plant(Protocol):
    """What the loop of `spacepeg.simulate` steps: the physics under the joint servo.

    Attributes:
        n: number of arm joints. environment: the simulated peg and plate (true hole).
        q0: the initial joint angles [rad], (n,), that ``reset()`` starts from.
        floating: the base moves (the loop then takes the plan into the base's frame).
    """

    n: int
    environment: Environment
    q0: np.ndarray
    floating: bool

    def reset(self, q0: ArrayLike | None = None, v0: ArrayLike | None = None) -> PlantState:
        """Start at joint angles q0 [rad] (default: `self.q0`) with joint rates v0 [rad/s]
        (default: at rest), (n,) each; the state there."""

    def step(self, command: JointCommand, t: float, dt: float) -> PlantState:
        """Advance from t to t + dt [s] under `command` (held: a new command object starts
        its zero-order hold at the t of the first step it is given)."""

    def advance(
        self,
        command: JointCommand,
        k0: int,
        dt: float,
        steps: int,
        record: StepRecord,
        sensor: ForceSensor,
    ) -> PlantState:
        """`steps` measurement steps k0, k0 + 1, ... (step k from k dt to (k + 1) dt [s])
        under `command`, each written to row k of `record` and sampled by `sensor` (what
        `record_steps` does with `step`); the state after the last."""

    def record(self, steps: int) -> StepRecord:
        """An empty `StepRecord` of `steps` rows with this plant's sections."""


class StepRecord(NamedTuple):
    """The loop's log of the plant, one row per measurement step (`Plant.advance` writes it).

    Attributes:
        q, v: joint angles [rad] and velocities [rad/s], (N, n).
        tool_position: tool origin in the world [m], (N, 3); tool_rotation: (N, 3, 3).
        contact_wrench: environment on peg, world axes, about the tool origin [N; N m], (N, 6).
        base_wrench: the arm's wrench on its base [N; N m], (N, 6).
        substeps: integration sub-steps, (N,) int; in_contact: (N,) bool.
        contact_impulse: world axes, about the world origin [N s; N m s], (N, 6).
        contact_peak: the largest contact force |f| of any sub-step of each step [N], (N,).
        contact_surfaces: the surfaces in contact at that sub-step, bit sets of
            `contact.SURFACES`, (N,) int (0: no contact).
        sections: per part name, that part's columns (a NamedTuple of (N, ...) arrays whose
            fields are named as the fields of its state section), e.g. ``"base"``:
            `plant.bases.BaseColumns`.
    """

    q: np.ndarray
    v: np.ndarray
    tool_position: np.ndarray
    tool_rotation: np.ndarray
    contact_wrench: np.ndarray
    base_wrench: np.ndarray
    substeps: np.ndarray
    in_contact: np.ndarray
    contact_impulse: np.ndarray
    contact_peak: np.ndarray
    contact_surfaces: np.ndarray
    sections: Mapping[str, tuple] = NO_SECTIONS

    @classmethod
    def zeros(cls, steps: int, n: int, sections: Mapping[str, tuple] | None = None) -> StepRecord:
        """A record of `steps` rows for an arm of n joints, with the parts' `sections`
        (each an empty columns value of `steps` rows; `Plant.record` builds them)."""
        z = np.zeros
        return cls(z((steps, n)), z((steps, n)), z((steps, 3)), z((steps, 3, 3)), z((steps, 6)),
                   z((steps, 6)), z(steps, dtype=int), z(steps, dtype=bool), z((steps, 6)),
                   z(steps), z(steps, dtype=int), dict(sections or {}))  # fmt: skip

    def compiled(self) -> tuple:
        """The arm's columns in the order `_plant_kernels.frozen_period` writes them, taken by
        name (a new field or section cannot shift them)."""
        return (self.q, self.v, self.tool_position, self.tool_rotation, self.contact_wrench,
                self.base_wrench, self.substeps, self.in_contact, self.contact_impulse,
                self.contact_peak, self.contact_surfaces)  # fmt: skip

    def rows(self, stop: int, start: int = 0) -> StepRecord:
        """Rows `start` ... `stop` - 1 (default: the first `stop`), sections included (views)."""
        sections = {
            name: type(columns)(*(column[start:stop] for column in columns))
            for name, columns in self.sections.items()
        }
        arm = (column[start:stop] for column in self.compiled())
        return StepRecord(*arm, sections)  # type: ignore[call-arg]

    def write(self, k: int, state: PlantState) -> None:
        """Row k from `state`: the arm's columns, then each section's by field name."""
        tool = state.tool
        self.q[k], self.v[k] = state.q, state.v
        self.tool_position[k], self.tool_rotation[k] = tool.translation, tool.rotation
        self.contact_wrench[k], self.base_wrench[k] = state.contact_wrench, state.base_wrench
        self.substeps[k], self.in_contact[k] = state.substeps, state.in_contact
        self.contact_impulse[k] = state.contact_impulse
        self.contact_peak[k] = state.contact_peak
        self.contact_surfaces[k] = state.contact_surfaces
        for name, columns in self.sections.items():
            sample = state.sections[name]
            for field in columns._fields:  # type: ignore[attr-defined]
                getattr(columns, field)[k] = getattr(sample, field)


def record_steps(
    plant: Plant,
    command: JointCommand,
    k0: int,
    dt: float,
    steps: int,
    record: StepRecord,
    sensor: ForceSensor,
) -> PlantState:
    """`Plant.advance` by `plant.step`: one Python call per measurement step (the reference
    path, and the one of plants without a compiled period)."""
    state = None
    for k in range(k0, k0 + steps):
        state = plant.step(command, k * dt, dt)
        record.write(k, state)
        sensor.sample(state.tool.rotation, state.contact_wrench if state.in_contact else None)
    if state is None:
        raise ConfigurationError(f"steps = {steps}; expected at least 1")
    return state


class StepwisePlant:
    """A base class for a plant that only knows `step`: `advance` by `record_steps` (one
    `step` call per measurement step) and a `record` without sections. A plant of one's own
    subclasses it, sets `n`, `environment`, `q0`, `floating` and writes `reset` and `step`."""

    n: int

    def advance(
        self,
        command: JointCommand,
        k0: int,
        dt: float,
        steps: int,
        record: StepRecord,
        sensor: ForceSensor,
    ) -> PlantState:
        """`Plant.advance` by `step` (`record_steps`)."""
        return record_steps(self, command, k0, dt, steps, record, sensor)  # type: ignore[arg-type]

    def record(self, steps: int) -> StepRecord:
        """An empty `StepRecord` of `steps` rows, no sections."""
        return StepRecord.zeros(steps, self.n)
