"""What an experiment is set up from: the experiments and bases, the true hole's offset
(the seeded draw, the paper's scenario, the checks of reach), the paper's arm and its optimum.

Below `experiment_setup` (which checks a set-up with these) and `experiments` (which runs it
and re-exports them).
"""

from __future__ import annotations

import functools
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike

from . import paper
from ._validate import as_vector, check_seed
from .contact import Environment
from .errors import ConfigurationError
from .model import Arm
from .optimize import PSOSettings, StiffnessOptimum, optimize_stiffness
from .plant.registry import REGISTRY
from .predictors import IMPACT_OBJECTIVES
from .task import TaskSettings
from .trajectory import APPROACH_DURATION, spiral_search

__all__ = [
    "BASES",
    "EXPERIMENTS",
    "PAPER_SEARCH_TIME",
    "SCENARIOS",
    "draw_hole_offset",
    "hole_offset_range",
    "index_optimum",
    "paper_arm",
    "paper_hole_offset",
    "paper_optimum",
    "resolve_hole_offset",
]

EXPERIMENTS = {
    1: "disturbance-observer impedance at q_ini1, K_C = 5000 N m/rad (ref. [29])",
    2: "impedance control at the optimised posture and gains (Eqs. 25-26)",
    3: "sliding-mode impedance with zero-sum compensation at the optimum (Eqs. 27-44)",
}

BASES = REGISTRY["base"].names
"""The bases an experiment can run on: the paper's fixed one, or a free-floating bus
(`plant.REGISTRY`)."""


def draw_hole_offset(seed: int, half_side: float = paper.X_DST_UNCERTAINTY) -> np.ndarray:
    """The true hole's offset from x_dst [m], (3,): x, y uniform over the square |x|, |y| <=
    `half_side` and the plate's height z uniform in +-`half_side` (the paper's "error of
    +-5 mm in x_dst", per axis, x_dst as a whole), seeded. The x, y draw is the one of the
    plane-only draw before the height was added (its own stream)."""
    xy = np.random.default_rng([check_seed(seed), 5]).uniform(-half_side, half_side, 2)
    z = np.random.default_rng([int(seed), 6]).uniform(-half_side, half_side)
    return np.array([xy[0], xy[1], z])


def hole_offset_range(environment: Environment | None = None) -> tuple[float, float]:
    """(the spiral's reach, the largest findable offset) [m] of the default search.

    The spiral ends at its default radius (the corners of the +-5 mm square plus half a
    pitch); a hole up to the contact model's capture range beyond that can still be found.
    """
    env = _default_environment() if environment is None else environment
    reach = _spiral_reach()
    return reach, reach + env.capture_range


@functools.cache
def _spiral_reach() -> float:
    """The default spiral's end radius [m] (its plan takes 0.5 ms to make: a campaign checks
    thousands of offsets)."""
    return float(spiral_search(np.zeros(3)).max_radius)


@functools.cache
def _default_environment() -> Environment:
    """`Environment.default()`, made once for the offset checks, which only read it."""
    return Environment.default()


def _check_offset(offset: np.ndarray, env: Environment) -> None:
    """ConfigurationError for an offset off the plate, out of the search's reach, or a plate
    height beyond the task's uncertainty (offset (3,) [m])."""
    mm = np.round(offset * 1e3, 3).tolist()
    dz = float(offset[2])
    if abs(dz) > paper.X_DST_UNCERTAINTY + 1e-12:
        raise ConfigurationError(
            f"hole_offset {mm} mm moves the plate {dz * 1e3:.2f} mm; expected |z| <="
            f" {paper.X_DST_UNCERTAINTY * 1e3:.0f} mm (the plan's standoff is built for it)"
        )
    offset = offset[:2]
    half = env.hole.plate_half_size
    reach, limit = hole_offset_range(env)
    if np.any(np.abs(offset) > half):
        raise ConfigurationError(
            f"hole_offset {mm} mm puts x_dst off the plate (half-size {half * 1e3:.0f} mm about"
            f" the hole); expected |offset| <= {limit * 1e3:.2f} mm (search reach"
            f" {reach * 1e3:.2f} mm + capture range {env.capture_range * 1e3:.2f} mm)"
        )
    r = float(np.hypot(*offset))
    if r > limit:
        raise ConfigurationError(
            f"hole_offset {mm} mm lies {r * 1e3:.2f} mm from x_dst; expected |offset| <="
            f" {limit * 1e3:.2f} mm (search reach {reach * 1e3:.2f} mm + capture range"
            f" {env.capture_range * 1e3:.2f} mm)"
        )


PAPER_SEARCH_TIME = paper.SEARCH_END_TIME - (APPROACH_DURATION + 0.5)
"""How long the paper's scenario searches [s]: its "about the 4th second" less the approach
and the 0.5 s settle of the plan without a guarded landing (1.0 s)."""


SCENARIOS = ("paper", "seed")
"""The named hole-offset scenarios, the same words in the API (`run_experiment`'s
``hole_offset``) and on the command line (``--scenario``): "paper", the paper's scenario
(`paper_hole_offset`: the hole found after PAPER_SEARCH_TIME of search), and "seed", drawn
from the seed (`draw_hole_offset`). A run given an explicit offset has the scenario
"given"."""


def resolve_hole_offset(
    hole_offset: ArrayLike | str | None, seed: int = 0, environment: Environment | None = None
) -> tuple[np.ndarray, str]:
    """The true hole offset [m], (3,), and its scenario name, checked, without running anything.

    Args:
        hole_offset: a scenario of `SCENARIOS` ("paper" or "seed"), None (the same as
            "seed"), or the offset from x_dst [m], (x, y) or (x, y, z): z raises the plate
            above its nominal height (at most +-5 mm).
        seed: draws the offset of the "seed" scenario.
        environment: the plate the offset is checked against (None: `Environment.default`).

    Returns:
        (offset [m], scenario): scenario is "paper", "seed" or "given".

    Raises:
        ConfigurationError: an unknown scenario, an offset that is not two or three finite
            numbers, one that puts x_dst off the plate or out of the search's reach
            (`hole_offset_range`), or a plate height beyond +-5 mm.
    """
    if isinstance(hole_offset, str):
        if hole_offset not in SCENARIOS:
            raise ConfigurationError(
                f"hole_offset {hole_offset!r} is unknown; expected one of "
                f"{', '.join(map(repr, SCENARIOS))}, None, (x, y) or (x, y, z) [m]"
            )
        scenario = hole_offset
    else:
        scenario = "seed" if hole_offset is None else "given"
    if scenario == "paper":
        offset = paper_hole_offset()
    elif scenario == "seed":
        offset = draw_hole_offset(seed)
    else:
        given = cast(ArrayLike, hole_offset)
        size = 3 if np.shape(given) == (3,) else 2
        offset = as_vector(given, "hole_offset", size)
        if size == 2:
            offset = np.array([offset[0], offset[1], 0.0])
    _check_offset(offset, _default_environment() if environment is None else environment)
    return offset, scenario


def paper_hole_offset(settings: TaskSettings | None = None) -> np.ndarray:
    """The paper's scenario: a hole offset [m], (3,) (the plate at its nominal height), on the
    search path, inside the +-5 mm square, found after PAPER_SEARCH_TIME of search.

    Derived from the spiral's geometry alone, without running an experiment: a peg whose axis
    comes within the contact model's capture range of the hole's slides into the chamfer. The
    hole is the first point of the spiral inside the square and outside the capture range of
    x_dst (so that the peg lands on the plate and a real search runs) that the path first
    brings within the capture range after PAPER_SEARCH_TIME of search. The guarded landing
    (`TaskSettings.standoff` at `guard_speed`, then `touch_persist` and `settle_time`) starts
    the search later than the paper's timeline: the hole is found at about 6 s, not 4 s
    (docs/paper-deviations.md).
    """
    del settings  # the offset depends on the search time alone
    return _paper_hole_offset(PAPER_SEARCH_TIME).copy()


@functools.cache
def _paper_hole_offset(search_time: float) -> np.ndarray:
    """`paper_hole_offset`'s search, once (it scans the spiral: ~0.8 s)."""
    capture = Environment.default().capture_range
    plan = spiral_search(np.zeros(3))
    xy = plan.position[:, :2]
    # the path resampled finely in time (straight between 10 ms samples: 0.12 mm apart)
    t = np.linspace(0.0, plan.t[-1], 20 * len(plan.t))
    path = np.column_stack([np.interp(t, plan.t, xy[:, 0]), np.interp(t, plan.t, xy[:, 1])])
    inside = np.all(np.abs(path) <= paper.X_DST_UNCERTAINTY, axis=1)
    for k in np.flatnonzero((np.hypot(path[:, 0], path[:, 1]) > capture) & inside):
        first = np.argmax(np.hypot(*(path - path[k]).T) < capture)
        if t[first] >= search_time:
            return np.array([path[k, 0], path[k, 1], 0.0])
    raise ConfigurationError("the spiral never reaches the paper's search time inside the square")


@functools.cache
def paper_arm() -> Arm:
    """The paper's arm (`Arm.paper`), built once and shared: do not modify it."""
    return Arm.paper()


@functools.cache
def paper_optimum(seed: int = 0) -> StiffnessOptimum:
    """The optimiser's result with the paper's settings (Section 5.2), computed once per seed."""
    return _paper_swarm(seed)


def _paper_swarm(seed: int, **options: Any) -> StiffnessOptimum:
    """`optimize_stiffness` from q_ini1 with the paper's bounds and swarm (Section 5.2), and
    `options` (its reading, objective)."""
    return optimize_stiffness(
        paper_arm(),
        paper.Q_INI1,
        kc_bounds=paper.KC_BOUNDS,
        pso=PSOSettings.paper(),
        seed=seed,
        progress=False,
        **options,
    )


OPTIMA = ("radius", "axial", *IMPACT_OBJECTIVES)
"""The indices `index_optimum` optimises: the flexibility under both readings of Eq. (19)
(maximised) and the impact measures of `predictors.IMPACT_OBJECTIVES` (minimised)."""


@functools.cache
def index_optimum(index: str, seed: int = 0) -> StiffnessOptimum:
    """The optimiser's result with the paper's settings (Section 5.2: the same variables,
    bounds, swarm and null-space projection) for another index, once per (index, seed).

    Args:
        index: "radius" (`paper_optimum`), "axial" (Eq. 19's axial reading, maximised),
            "effective_mass" or "predicted_peak" (`predictors.IMPACT_OBJECTIVES`, minimised).
        seed: the swarm's seed.
    """
    if index not in OPTIMA:
        raise ConfigurationError(f"index = {index!r}; expected one of {OPTIMA}")
    if index == "radius":
        return paper_optimum(seed)
    reading = "axial" if index == "axial" else "radius"
    return _paper_swarm(seed, reading=reading, objective=IMPACT_OBJECTIVES.get(index))
