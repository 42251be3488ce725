"""The set-up's vocabularies: the names a set-up, the command line, the campaign and the study
give a plant's parts by, each with the part it stands for.

One registry (`REGISTRY`: "base", "joints", "target"): `ExperimentSetup` checks its strings
against it and builds its parts from it, the command line offers its names as choices, the
campaign writes them into its Parquet columns and the study's analysis goes over them. A
name is the part class's own `name` (`FixedBase.name == "fixed"`), spelled once.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigurationError
from .bases import FixedBase, FloatingBase
from .joints import FlexibleJoints, RigidJoints
from .targets import BusTarget, WorldTarget

__all__ = ["REGISTRY", "Vocabulary"]


@dataclass(frozen=True)
class Vocabulary:
    """The names of one kind of part and the part each stands for.

    Attributes:
        kind: the set-up's field: "base", "joints" or "target".
        parts: name -> the part's class (whose `name` the name is), the default first.
        help: name -> what the part is, one line (the command line's help).
    """

    kind: str
    parts: Mapping[str, type]
    help: Mapping[str, str]

    @property
    def names(self) -> tuple[str, ...]:
        """The names, the default first."""
        return tuple(self.parts)

    @property
    def default(self) -> str:
        """The default part's name (the paper's)."""
        return self.names[0]

    def check(self, name: object, field: str | None = None) -> str:
        """`name` if it is one of `names`, else ConfigurationError naming it and the names."""
        if not isinstance(name, str) or name not in self.parts:
            raise ConfigurationError(
                f"{field or self.kind} = {name!r}; expected one of {self.names}"
            )
        return name

    def name_of(self, part: object) -> str | None:
        """The name of a part of one of the registered classes (exactly: a subclass of one
        is another part), None for anything else."""
        for name, cls in self.parts.items():
            if type(part) is cls:
                return name
        return None

    def parameters(self, part: object) -> dict[str, Any]:
        """A registered part's parameters (`parameters()`), JSON-ready: the values it was
        made with, None for a default (arrays as lists)."""
        return {k: _plain(v) for k, v in part.parameters().items()}  # type: ignore[attr-defined]


def _plain(value: object) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def _vocabulary(kind: str, *entries: tuple[type, str]) -> Vocabulary:
    return Vocabulary(kind, {c.name: c for c, _ in entries}, {c.name: h for c, h in entries})  # type: ignore[attr-defined]


REGISTRY: dict[str, Vocabulary] = {
    v.kind: v
    for v in (
        _vocabulary(
            "base",
            (FixedBase, "the arm bolted to a fixed base (the paper's)"),
            (FloatingBase, "the arm on a free-floating spacecraft bus"),
        ),
        _vocabulary(
            "joints",
            (RigidJoints, "rigid joints, the servo torque on the links (the paper's)"),
            (FlexibleJoints, "elastic joints: K_T between motor and link, the servo on the motors"),
        ),
        _vocabulary(
            "target",
            (WorldTarget, "the plate fixed in the world"),
            (BusTarget, "the plate on the arm's own bus (a floating base only)"),
        ),
    )
}
"""kind -> its `Vocabulary`. A target on a free body is given as a `TargetBody` value (its
name, "body", is `FreeBodyTarget`'s), not by name."""
