"""The study's arms and its runs: what each arm runs, the comparisons between them, the seeded
stiffness designs of the flexibility hypothesis and `study_specs`, every run of the study.

* Arms: experiments 1, 2 and 3; 3 without compensation; "2-at-q_ini1" (experiment 2's
  impedance controller at experiment 1's design (Q_INI1, K_C = 5000)): against experiment 2 it
  isolates the stiffness optimisation; experiment 3 against 2 isolates the controller (sliding
  mode + critic against impedance at the same optimum); "3-eps0.05" and "3-eps0.005" change
  only the boundary layer epsilon of tanh(s/epsilon) (the paper's 0.5 stays the default).
* The flexibility hypothesis: seeded stiffness designs (random gains within the bounds at
  Q_INI1 and at postures along its self-motion) with experiment 2's impedance controller over
  the same offsets.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from .. import paper
from ..campaign import RunSpec, restitution_environment
from ..control import SlidingModeParams
from ..errors import ConfigurationError
from ..experiment_setup import ExperimentSetup
from ..plant import AttitudeControl
from ..task import TRANSITIONS, TaskSettings

if TYPE_CHECKING:
    from ..model import Arm
    from ..optimize import StiffnessOptimum


FORCE_DESIRED = 30.0
"""F_d [N], the offset of the paper's "sudden change" (peak - F_d)."""

LOSSY_RESTITUTION = 0.5
"""The restitution-sensitivity arms' coefficient of restitution at 10 mm/s [-]
(`campaign.RESTITUTION_SPEED`): a contact that loses three quarters of its impact energy,
against the default's e = 0.998 there (docs/environment.md)."""


class StudyArm(NamedTuple):
    """One arm of the study.

    Attributes:
        description: what runs, for a reader (the arms' table of results.md).
        setup: its `ExperimentSetup` but for the seed and the task (`study_specs` sets the
            reading of the transition); an experiment that runs at the optimum runs at the
            study's (`ExperimentSetup.pinned_design`).
    """

    description: str
    setup: ExperimentSetup
    optimum: str = "radius"
    readings: tuple[str, ...] | None = None


ARMS = {
    "1": StudyArm("experiment 1: observer impedance at q_ini1, K_C = 5000", ExperimentSetup(1)),
    "2": StudyArm("experiment 2: impedance at the optimum", ExperimentSetup(2)),
    "3": StudyArm("experiment 3: sliding mode + critic at the optimum", ExperimentSetup(3)),
    "3-no-compensation": StudyArm(
        "experiment 3 without the zero-sum compensation", ExperimentSetup(3, compensation=False)
    ),
    "2-at-q_ini1": StudyArm(
        "experiment 2's impedance at q_ini1, K_C = 5000 (stiffness not optimised)",
        ExperimentSetup(2, design=(paper.Q_INI1, paper.KC_INITIAL)),
    ),
    "3-eps0.05": StudyArm(
        "experiment 3 with epsilon = 0.05 m/s",
        ExperimentSetup(3, sliding_mode=SlidingModeParams(epsilon=0.05)),
    ),
    "3-eps0.005": StudyArm(
        "experiment 3 with epsilon = 0.005 m/s",
        ExperimentSetup(3, sliding_mode=SlidingModeParams(epsilon=0.005)),
    ),
    "1-lossy": StudyArm(
        f"experiment 1 with a lossy contact (e = {LOSSY_RESTITUTION} at 10 mm/s)",
        ExperimentSetup(1, environment=restitution_environment(LOSSY_RESTITUTION)),
    ),
    "3-lossy": StudyArm(
        f"experiment 3 with a lossy contact (e = {LOSSY_RESTITUTION} at 10 mm/s)",
        ExperimentSetup(3, environment=restitution_environment(LOSSY_RESTITUTION)),
    ),
    "2-impact": StudyArm(
        "experiment 2's impedance at the impact-aware optimum (the same PSO, minimising the "
        "predicted first peak)",
        ExperimentSetup(2),
        optimum="predicted_peak",
    ),
}
"""The study's arms: label -> `StudyArm` (what runs, its set-up and, where the set-up runs at
an optimum, of which index: `scenarios.index_optimum`)."""

IMPACT_INDEX = "predicted_peak"
"""The impact-aware design's objective (`predictors.IMPACT_OBJECTIVES`): the predicted first
peak, the one impact measure that moves with both of the design's variables (the effective
mass barely moves over the self-motion, 8.09-9.9 kg, and not at all with the gains; the
approach speed of the closed loop does), minimised by the paper's own null-space PSO."""

PLANT_ARMS = {
    **{
        f"{n}-flexible": StudyArm(
            f"experiment {n} on flexible joints (the stiffness model's K_T in the plant)",
            ExperimentSetup(n, joints="flexible"),
        )
        for n in (1, 2, 3)
    },
    **{
        f"{n}-floating": StudyArm(
            f"experiment {n} on a free-floating bus, the plate on the bus, no attitude control",
            ExperimentSetup(n, base="floating"),
            readings=("hold",),
        )
        for n in (1, 2, 3)
    },
    **{
        f"{n}-floating-wheels": StudyArm(
            f"experiment {n} on a floating bus, the plate on the bus, reaction-wheel attitude "
            "control",
            ExperimentSetup(n, base="floating", attitude_control=AttitudeControl()),
            readings=("hold",),
        )
        for n in (1, 2, 3)
    },
}
"""The study's arms on other plants: label -> `StudyArm`, run over `plant_seeds` seeds (the
floating ones under the paper's reading only); each is compared with its experiment on the
rigid fixed base over the seeds they share."""

SENSITIVITY_ARMS = ("3-eps0.05", "3-eps0.005", "1-lossy", "3-lossy")
"""Arms that check a sensitivity, not a claim of the paper: they run over the first
`epsilon_seeds` seeds only."""

COMPARISONS = {
    "2 vs 1": ("2", "1", "optimum + impedance against the baseline (the paper's exp. 2 vs 1)"),
    "3 vs 1": ("3", "1", "the paper's method against the baseline"),
    "3 vs 2": ("3", "2", "controller only: sliding mode + critic against impedance"),
    "2 vs 2-at-q_ini1": ("2", "2-at-q_ini1", "stiffness only: optimum against (q_ini1, 5000)"),
    "3 vs 3-no-compensation": ("3", "3-no-compensation", "the zero-sum compensation"),
    "3-eps0.05 vs 3": ("3-eps0.05", "3", "boundary layer 0.05 against 0.5 m/s"),
    "3-eps0.005 vs 3": ("3-eps0.005", "3", "boundary layer 0.005 against 0.5 m/s"),
    "1-lossy vs 1": ("1-lossy", "1", "a lossy contact (restitution sensitivity), experiment 1"),
    "3-lossy vs 3": ("3-lossy", "3", "a lossy contact (restitution sensitivity), experiment 3"),
    "2-impact vs 2": ("2-impact", "2", "the impact-aware optimum against the paper's"),
}
"""name -> (treated arm, reference arm, what it isolates); differences are treated - reference."""


# --------------------------------------------------------------------------- designs
def flexibility_designs(
    count: int = 30, *, seed: int = 0
) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Seeded stiffness designs spanning the index: (label, q0 [rad] (7,), kc [N m/rad] (7,)).

    Half keep Q_INI1, half lie along its self-motion (the tool pose kept, arcs up to 0.5 rad in
    joint space, as the optimiser's initial swarm); every gain is uniform within
    `paper.KC_BOUNDS`.
    """
    from ..optimize import self_motion_postures

    count = int(count)
    if count < 2:
        raise ConfigurationError(f"designs = {count} must be >= 2")
    arm = _arm()
    rng = np.random.default_rng([int(seed), 13])
    lo, hi = paper.KC_BOUNDS
    n_ini = count // 2
    Q_self = self_motion_postures(arm, paper.Q_INI1, count - n_ini, spread=0.5, seed=seed)
    K = rng.uniform(lo, hi, (count, arm.n))
    out = [(f"flex-ini-{i:02d}", paper.Q_INI1.copy(), K[i]) for i in range(n_ini)]
    out += [(f"flex-self-{i:02d}", Q_self[i - n_ini], K[i]) for i in range(n_ini, count)]
    return out


@functools.cache
def _arm() -> Arm:
    from ..model import Arm

    return Arm.paper()


def study_designs(
    count: int = 30, *, seed: int = 0, optima: Mapping[str, Any] | None = None
) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The design study's designs: `flexibility_designs` and each index's optimum
    (`scenarios.index_optimum` of "radius", "axial", "effective_mass" and "predicted_peak",
    labelled "flex-opt-<index>"): (label, q0 [rad] (7,), kc [N m/rad] (7,)).

    Args:
        count, seed: `flexibility_designs`'s.
        optima: index -> an optimum (anything with ``q`` and ``kc``) to use instead of
            computing it (`_optimum`).
    """
    from ..scenarios import OPTIMA

    out = flexibility_designs(count, seed=seed)
    for index in OPTIMA:
        opt = _optimum(index, optima)
        out.append((f"flex-opt-{index}", np.array(opt.q, float), np.array(opt.kc, float)))
    return out


def _optimum(index: str, optima: Mapping[str, Any] | None) -> Any:
    """optima[index] if given, else `scenarios.index_optimum(index)` (seed 0, cached)."""
    from ..scenarios import index_optimum

    if optima is not None and index in optima:
        return optima[index]
    return index_optimum(index)


@dataclass(frozen=True)
class StudySize:
    """How many runs the study makes (`study.run_study`'s ``size=``; each field is also a
    keyword shorthand there).

    Attributes:
        seeds: seeds per arm of `ARMS` (the claims ask >= 200).
        designs: stiffness designs of the flexibility hypothesis (>= 30).
        offsets: seeds (hole offsets) per design (>= 20).
        epsilon_seeds: seeds of the `SENSITIVITY_ARMS` (None: `seeds`).
        plant_seeds: seeds of the `PLANT_ARMS` (flexible joints, floating bus; None: `seeds`,
            0: none, and no flexible-joint designs).
    """

    seeds: int = 200
    designs: int = 30
    offsets: int = 20
    epsilon_seeds: int | None = 50
    plant_seeds: int | None = 500


FLEXIBLE_SUFFIX = "/flexible"
"""A design's label on the flexible-joint plant: its rigid label + this suffix."""


def study_specs(
    seeds: int = 200,
    *,
    designs: int = 30,
    offsets: int = 20,
    epsilon_seeds: int | None = 50,
    plant_seeds: int | None = 500,
    first_seed: int = 0,
    optimum: StiffnessOptimum | None = None,
    optima: Mapping[str, Any] | None = None,
    transitions: Iterable[str] = TRANSITIONS,
) -> list[RunSpec]:
    """Every run of the study, under each reading of the transition in `transitions`: `ARMS`
    over `seeds` seeds, the `PLANT_ARMS` over `plant_seeds`, then the designs
    (`study_designs`) over `offsets` seeds, on the rigid and on the flexible-joint plant.

    The `SENSITIVITY_ARMS` (boundary layer "3-eps...", restitution "...-lossy") check a
    sensitivity, not a claim of the paper: they run over the first `epsilon_seeds` seeds only
    (None: all `seeds`), and their comparison with their reference pairs those seeds.
    `plant_seeds` = 0 leaves the plant arms and the flexible designs out (None: all `seeds`;
    never more than `seeds`). `optimum` stands for the paper's ("radius") optimum, `optima`
    for any index's (`study_designs`); what is not given is computed.
    """

    if int(seeds) < 1 or int(offsets) < 1:
        raise ConfigurationError(f"seeds = {seeds}, offsets = {offsets}; expected both >= 1")
    if plant_seeds is not None and int(plant_seeds) < 0:
        raise ConfigurationError(f"plant_seeds = {plant_seeds}; expected >= 0 or None")
    optima = {**(optima or {}), **({"radius": optimum} if optimum is not None else {})}
    opt = _optimum("radius", optima)
    readings = list(transitions)
    for reading in readings:
        if reading not in TRANSITIONS:
            raise ConfigurationError(f"transition {reading!r}; expected one of {TRANSITIONS}")

    def first(k: int) -> range:
        return range(int(first_seed), int(first_seed) + k)

    run_seeds = first(int(seeds))
    eps_count = int(seeds) if epsilon_seeds is None else min(int(epsilon_seeds), int(seeds))
    eps_seeds = first(eps_count)
    plant_count = int(seeds) if plant_seeds is None else min(int(plant_seeds), int(seeds))
    design_list = study_designs(designs, seed=0, optima=optima)
    specs = []
    for reading in readings:
        task = TaskSettings(transition=reading)
        for label, arm in ARMS.items():
            # an arm at another index's optimum runs at that one
            source = _optimum(arm.optimum, optima)
            design = arm.setup.pinned_design(source)
            specs += [
                RunSpec(label, replace(arm.setup, seed=s, task=task, design=design))
                for s in (eps_seeds if label in SENSITIVITY_ARMS else run_seeds)
            ]
        if plant_count:
            for label, arm in PLANT_ARMS.items():
                if arm.readings is not None and reading not in arm.readings:
                    continue
                design = arm.setup.pinned_design(opt)
                specs += [
                    RunSpec(label, replace(arm.setup, seed=s, task=task, design=design))
                    for s in first(plant_count)
                ]
        plants = [("", "rigid")] + ([(FLEXIBLE_SUFFIX, "flexible")] if plant_count else [])
        for suffix, joints in plants:
            for label, q, kc in design_list:
                setup = ExperimentSetup(2, design=(q, kc), task=task, joints=joints)
                specs += [
                    RunSpec(label + suffix, replace(setup, seed=s)) for s in first(int(offsets))
                ]
    return specs
