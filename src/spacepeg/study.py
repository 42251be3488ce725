"""The study: each of the paper's claims settled with paired, seeded confidence intervals.

Built on the campaign (`campaign.run_specs`): every arm runs over the same seeds, so each
seed's hole offset, model errors and critic weights are shared by all arms and every
comparison is paired.

* Arms: experiments 1, 2 and 3; 3 without compensation; "2-at-q_ini1" (experiment 2's
  impedance controller at experiment 1's design (Q_INI1, K_C = 5000)): against experiment 2 it
  isolates the stiffness optimisation; experiment 3 against 2 isolates the controller (sliding
  mode + critic against impedance at the same optimum); "3-eps0.05" and "3-eps0.005" change
  only the boundary layer epsilon of tanh(s/epsilon) (the paper's 0.5 stays the default).
* The flexibility hypothesis: seeded stiffness designs (random gains within the bounds at
  Q_INI1 and at postures along its self-motion) with experiment 2's impedance controller over
  the same offsets; the rank correlation of the transition peak with the task-direction
  flexibility under both readings of Eq. (19) (`stiffness.task_flexibility`).
* Statistics: paired mean and median differences with percentile-bootstrap 95 % intervals
  (seeded), the share of seeds improved, and the reduction of the mean against the reference.

`analyse` needs only the Parquet rows, so `spacepeg study --report` rebuilds every table from
the committed data.
"""

from __future__ import annotations

import functools
import json
import os
import platform
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from . import paper
from ._io import strict_json
from .campaign import (
    CampaignResult,
    RunSpec,
    compact,
    load_campaign,
    restitution_environment,
    run_specs,
)
from .control import SlidingModeParams
from .errors import ConfigurationError
from .experiment_setup import ExperimentSetup
from .plant import AttitudeControl
from .task import TRANSITIONS, TaskSettings

if TYPE_CHECKING:
    import pandas as pd
    from distributed import Client

    from .model import Arm
    from .optimize import StiffnessOptimum

__all__ = [
    "ARMS",
    "COMPARISONS",
    "VERDICT_RULE",
    "Claim",
    "PairedComparison",
    "StudyArm",
    "StudyReport",
    "analyse",
    "analyse_readings",
    "claims_by_reading_markdown",
    "flexibility_designs",
    "paired_comparison",
    "plot_comparisons",
    "plot_flexibility",
    "rank_correlation",
    "results_markdown",
    "run_study",
    "study_specs",
    "verdict",
    "write_report",
]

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

VERDICT_RULE = (
    "Verdicts come from the 95 % bootstrap interval [lo, hi] of our figure. For a reduction "
    "the paper quotes as p: 'contradicted' if hi < 0 (an increase), 'not shown' if the interval "
    "contains 0, 'reproduces' if lo > 0 and hi >= p, 'same direction, smaller' if lo > 0 and "
    "hi < p; without a figure (direction only) 'reproduces' replaces the last two. For a fall "
    "from 1 to 2 to 3, the same rule on both mean differences (2 - 1 and 3 - 2; a fall is a "
    "difference below 0), the worse verdict counting. For a level (a peak above 100 N): "
    "'reproduces' if lo > 100 N, 'contradicted' if hi < 100 N, else 'not shown'."
)


# --------------------------------------------------------------------------- statistics
@dataclass(frozen=True)
class PairedComparison:
    """Treated minus reference over the seeds both have finite values for.

    Attributes:
        n: the seeds compared.
        mean, mean_ci: the mean difference and its 95 % interval [unit of the metric].
        median, median_ci: the median of the differences and its 95 % interval.
        share_improved: the share of seeds whose treated value is lower [-].
        reduction, reduction_ci: 1 - mean(treated) / mean(reference) and its interval [-]
            (the paper's arithmetic: on peak - F_d for the sudden change, raw peaks otherwise).
        treated_mean, reference_mean: the two means.
    """

    n: int
    mean: float
    mean_ci: tuple[float, float]
    median: float
    median_ci: tuple[float, float]
    share_improved: float
    reduction: float
    reduction_ci: tuple[float, float]
    treated_mean: float
    reference_mean: float

    def as_json(self) -> dict:
        """JSON-ready (NaN becomes None)."""
        return strict_json(self.__dict__)


def _interval(samples: np.ndarray) -> tuple[float, float]:
    ok = samples[np.isfinite(samples)]
    if ok.size == 0:
        return (float("nan"), float("nan"))
    lo, hi = np.percentile(ok, [2.5, 97.5])
    return (float(lo), float(hi))


def paired_comparison(
    treated: ArrayLike, reference: ArrayLike, *, seed: int = 0, resamples: int = 2000
) -> PairedComparison:
    """Paired statistics of treated - reference with percentile-bootstrap 95 % intervals.

    Args:
        treated, reference: one value per seed, same seed order, shape (n,); pairs with a
            NaN on either side are left out.
        seed: seeds the bootstrap's resampling of the seeds.
        resamples: bootstrap resamples (>= 100).
    """
    t, r = np.asarray(treated, float), np.asarray(reference, float)
    if t.shape != r.shape or t.ndim != 1:
        raise ConfigurationError(
            f"treated {t.shape} and reference {r.shape} must be vectors of the same length"
        )
    if int(resamples) < 100:
        raise ConfigurationError(f"resamples = {resamples} must be >= 100")
    ok = np.isfinite(t) & np.isfinite(r)
    t, r = t[ok], r[ok]
    n = int(t.size)
    if n == 0:
        nan, pair = float("nan"), (float("nan"), float("nan"))
        return PairedComparison(0, nan, pair, nan, pair, nan, nan, pair, nan, nan)
    d = t - r
    idx = np.random.default_rng(int(seed)).integers(0, n, (int(resamples), n))
    with np.errstate(divide="ignore", invalid="ignore"):
        red = 1.0 - t[idx].mean(axis=1) / r[idx].mean(axis=1)
        reduction = 1.0 - t.mean() / r.mean()
    return PairedComparison(
        n=n,
        mean=float(d.mean()),
        mean_ci=_interval(d[idx].mean(axis=1)),
        median=float(np.median(d)),
        median_ci=_interval(np.median(d[idx], axis=1)),
        share_improved=float(np.mean(d < 0)),
        reduction=float(reduction),
        reduction_ci=_interval(red),
        treated_mean=float(t.mean()),
        reference_mean=float(r.mean()),
    )


def _ranks(x: np.ndarray) -> np.ndarray:
    from scipy.stats import rankdata

    return rankdata(x, axis=-1)


def rank_correlation(
    x: ArrayLike, y: ArrayLike, *, seed: int = 0, resamples: int = 2000
) -> tuple[float, tuple[float, float], int]:
    """Spearman's rank correlation of x and y and its bootstrap 95 % interval (pairs resampled).

    Returns:
        (rho, (lo, hi), n): NaN pairs are left out.
    """
    xs, ys = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(xs) & np.isfinite(ys)
    xs, ys = xs[ok], ys[ok]
    n = int(xs.size)
    if n < 3:
        return float("nan"), (float("nan"), float("nan")), n

    def rho(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        ra, rb = _ranks(a), _ranks(b)
        ra = ra - ra.mean(axis=-1, keepdims=True)
        rb = rb - rb.mean(axis=-1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.sum(ra * rb, axis=-1) / np.sqrt(np.sum(ra**2, -1) * np.sum(rb**2, -1))

    idx = np.random.default_rng(int(seed)).integers(0, n, (int(resamples), n))
    return float(rho(xs, ys)), _interval(rho(xs[idx], ys[idx])), n


def verdict(ci: tuple[float, float], paper_figure: float | None = None) -> str:
    """`VERDICT_RULE` for a reduction (or, with ``paper_figure=None``, a direction).

    Args:
        ci: the 95 % interval (lo, hi) of our reduction [-] (positive: lower than the reference).
        paper_figure: the paper's reduction p [-], or None for a claim of direction only.
    """
    lo, hi = ci
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "not shown"
    if hi < 0:
        return "contradicted"
    if lo <= 0:
        return "not shown"
    if paper_figure is None or hi >= paper_figure:
        return "reproduces"
    return "same direction, smaller"


def _level_verdict(ci: tuple[float, float], level: float) -> str:
    lo, hi = ci
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "not shown"
    if lo > level:
        return "reproduces"
    if hi < level:
        return "contradicted"
    return "not shown"


_ORDER = ["reproduces", "same direction, smaller", "not shown", "contradicted"]


def _worse(*verdicts: str) -> str:
    return max(verdicts, key=_ORDER.index)


# --------------------------------------------------------------------------- metrics
def transition_columns(frame: pd.DataFrame) -> dict[str, str]:
    """The study's metrics present in `frame`: role -> column.

    "transition" is the paper's sudden change, the contact peak at the change of contact state
    minus F_d (``sudden_change``; ``transition_peak - F_d`` where the metrics have it),
    "transition_base" the base force at that event (``transition_base_force`` where the
    metrics have it, else the whole-run base peak), and the whole-run peaks of contact and base.
    """
    cols = set(frame.columns)
    return {
        "transition": "sudden_change",
        "transition_base": "transition_base_force"
        if "transition_base_force" in cols
        else "peak_base_force",
        "peak_contact": "peak_contact_force",
        "peak_base": "peak_base_force",
    }


def window_reading(frame: pd.DataFrame) -> pd.DataFrame:
    """The study's rows as its analysis reads them for now: the transition peak, its instant
    value and the sudden change of the transition window's maxima (transition_window_peak,
    transition_window_peak_instant, transition_window_peak - F_d), not of the first impact
    (`experiments.ExperimentMetrics`). The committed rows were computed before the first
    impact was measured (their event columns read NaN, `campaign.load_campaign`); the
    paper's event awaits the study's rerun. A copy; rows without a window peak (no such
    column, or none defined) pass as they are."""
    window = frame.get("transition_window_peak")
    if window is None or not np.isfinite(window.to_numpy(float)).any():
        return frame
    frame = frame.copy()
    frame["transition_peak"] = frame["transition_window_peak"]
    frame["transition_peak_instant"] = frame["transition_window_peak_instant"]
    frame["sudden_change"] = frame["transition_window_peak"] - FORCE_DESIRED
    return frame


def _transition_peak(frame: pd.DataFrame, label: str) -> np.ndarray:
    rows = frame[frame["experiment"] == label].sort_values("seed")
    if "transition_peak" in rows.columns:
        return rows["transition_peak"].to_numpy(float)
    return rows["sudden_change"].to_numpy(float) + FORCE_DESIRED


def _paired(
    frame: pd.DataFrame, treated: str, reference: str, column: str
) -> tuple[np.ndarray, np.ndarray]:
    a = frame[frame["experiment"] == treated].set_index("seed")[column]
    b = frame[frame["experiment"] == reference].set_index("seed")[column]
    seeds = sorted(set(a.index) & set(b.index))
    return a.loc[seeds].to_numpy(float), b.loc[seeds].to_numpy(float)


def _landing(rows: pd.DataFrame) -> dict:
    """The landing's peak over an arm's rows: median, 99.9th percentile, largest [N] and the
    share of seeds above the sensor range [-] (NaN-free rows only)."""
    if "landing_peak" not in rows.columns:
        return {}
    v = rows["landing_peak"].to_numpy(float)
    v = v[np.isfinite(v)]
    if not v.size:
        return {"n": 0}
    return {
        "n": int(v.size),
        "median": float(np.median(v)),
        "p999": float(np.quantile(v, 0.999)),
        "max": float(v.max()),
        "above_range": float(np.mean(v > paper.SENSOR_RANGE)),
    }


# --------------------------------------------------------------------------- designs
def flexibility_designs(
    count: int = 30, *, seed: int = 0
) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Seeded stiffness designs spanning the index: (label, q0 [rad] (7,), kc [N m/rad] (7,)).

    Half keep Q_INI1, half lie along its self-motion (the tool pose kept, arcs up to 0.5 rad in
    joint space, as the optimiser's initial swarm); every gain is uniform within
    `paper.KC_BOUNDS`.
    """
    from .optimize import self_motion_postures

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
    from .model import Arm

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
    from .scenarios import OPTIMA

    out = flexibility_designs(count, seed=seed)
    for index in OPTIMA:
        opt = _optimum(index, optima)
        out.append((f"flex-opt-{index}", np.array(opt.q, float), np.array(opt.kc, float)))
    return out


def _optimum(index: str, optima: Mapping[str, Any] | None) -> Any:
    """optima[index] if given, else `scenarios.index_optimum(index)` (seed 0, cached)."""
    from .scenarios import index_optimum

    if optima is not None and index in optima:
        return optima[index]
    return index_optimum(index)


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


# --------------------------------------------------------------------------- analysis
@dataclass(frozen=True)
class Claim:
    """One row of the claims table.

    Attributes:
        claim: the paper's claim. paper: its figure, as text.
        ours: our figure with its 95 % interval, on the transition metrics, as text.
        verdict: `VERDICT_RULE` on the transition metrics.
        ours_peaks, verdict_peaks: the same on the whole-run peaks.
    """

    claim: str
    paper: str
    ours: str
    verdict: str
    ours_peaks: str
    verdict_peaks: str


@dataclass(frozen=True)
class StudyReport:
    """Everything the study concludes, computed from its Parquet rows.

    Attributes:
        seeds: seeds per arm (the fewest any arm has).
        comparisons: name -> role -> `PairedComparison` (roles of `transition_columns`).
        claims: the claims table, one `Claim` per claim of the paper.
        flexibility: reading -> {"rho", "ci", "n", "designs"} of the rank correlation between
            each design's flexibility and its mean transition peak over the offsets.
        terms: experiment 3's controller terms: column -> {"median", "q25", "q75", "n"}.
        optimum: design name -> its indices (`predictors.INDICES`) and gains: the fixed
            designs, the paper's optimum and the optimiser's under each index of
            `scenarios.OPTIMA`.
        arms: label -> per-role summary {"mean", "median", "n"} and more (`_arm_summary`).
        predictors: plant ("rigid", "flexible") -> {"rho": index -> measured -> {"rho",
            "ci", "n"}, "designs": name -> its indices and means} (`_predictors`).
        plant_arms: `PLANT_ARMS` label -> summary, as `arms`.
        plant_comparisons: "label vs n" -> role -> `PairedComparison` (the plant arm against
            experiment n on the rigid fixed base).
    """

    seeds: int
    comparisons: dict
    claims: list[Claim]
    flexibility: dict
    terms: dict
    optimum: dict
    arms: dict = field(default_factory=dict)
    predictors: dict = field(default_factory=dict)
    plant_arms: dict = field(default_factory=dict)
    plant_comparisons: dict = field(default_factory=dict)

    def claims_markdown(self) -> str:
        """The claims table with its verdict rule, as Markdown."""
        head = (
            "| claim of the paper | paper | ours, transition (95 % CI) | verdict | ours, "
            "whole-run peaks (95 % CI) | verdict |\n|---|---|---|---|---|---|"
        )
        rows = [
            f"| {c.claim} | {c.paper} | {c.ours} | **{c.verdict}** | {c.ours_peaks} | "
            f"{c.verdict_peaks} |"
            for c in self.claims
        ]
        return "\n".join([head, *rows, "", f"Rule: {VERDICT_RULE}"])

    def comparisons_markdown(self, comparisons: dict | None = None) -> str:
        """Every paired comparison on every metric (default: `comparisons`), as Markdown."""
        head = (
            "| comparison | metric | n | mean difference [N] (95 % CI) | median difference [N] "
            "(95 % CI) | share improved | reduction of the mean (95 % CI) |\n"
            "|---|---|---|---|---|---|---|"
        )
        lines = [head]
        for name, roles in (self.comparisons if comparisons is None else comparisons).items():
            for role, c in roles.items():
                lines.append(
                    f"| {name} | {_ROLE_LABEL[role]} | {c.n} | {_ci(c.mean, c.mean_ci)} | "
                    f"{_ci(c.median, c.median_ci)} | {_pct(c.share_improved)} | "
                    f"{_ci(c.reduction, c.reduction_ci, pct=True)} |"
                )
        return "\n".join(lines)

    def flexibility_markdown(self) -> str:
        """The flexibility hypothesis' rank correlations and the optima under both readings."""
        lines = [
            "| reading of Eq. (19) | designs | Spearman rho: flexibility vs mean transition "
            "peak (95 % CI) | rho vs mean whole-run contact peak (95 % CI) |",
            "|---|---|---|---|",
        ]
        for reading in ("radius", "axial"):
            f = self.flexibility.get(reading)
            if f is None:
                continue
            lines.append(
                f"| {_READING_LABEL[reading]} | {f['n']} | {_ci(f['rho'], f['ci'], digits=2)} | "
                f"{_ci(f['rho_peak'], f['ci_peak'], digits=2)} |"
            )
        lines += ["", "| design | index, radius [m/N] | index, axial [m/N] |", "|---|---|---|"]
        for name, v in self.optimum.items():
            lines.append(
                f"| {name} | {v['flexibility_radius']:.3e} | {v['flexibility_axial']:.3e} |"
            )
        return "\n".join(lines)

    def predictors_markdown(self) -> str:
        """Each index's Spearman rho [95 % CI] against each measured quantity, per plant."""
        from .predictors import INDICES

        measured = list(PREDICTED)
        lines = [
            "| plant | index | designs | "
            + " | ".join(f"rho vs {PREDICTED[m]}" for m in measured)
            + " |",
            "|---|---|---|" + "---|" * len(measured),
        ]
        for joints, block in self.predictors.items():
            for index in INDICES:
                cells = block["rho"].get(index)
                if cells is None:
                    continue
                n = next(iter(cells.values()))["n"] if cells else 0
                row = [_ci(cells[m]["rho"], cells[m]["ci"], digits=2) if m in cells else "n/a"
                       for m in measured]  # fmt: skip
                head = f"| {joints} | {_INDEX_LABEL[index]} | {n} | "
                lines.append(head + " | ".join(row) + " |")
        lines.append("")
        for joints, block in self.predictors.items():
            clear = [
                f"{_INDEX_LABEL[index]} (rho {cells['transition_peak']['rho']:+.2f})"
                for index, cells in block["rho"].items()
                if "transition_peak" in cells
                and (cells["transition_peak"]["ci"][0] > 0 or cells["transition_peak"]["ci"][1] < 0)
            ]  # fmt: skip
            lines.append(
                f"On the {joints} plant, the indices whose 95 % interval against the transition "
                "peak excludes 0: " + ("; ".join(clear) if clear else "none") + "."
            )
        return "\n".join(lines)

    def optima_markdown(self) -> str:
        """The designs' indices: the fixed designs and every index's optimum."""
        from .predictors import INDICES

        lines = [
            "| design | " + " | ".join(_INDEX_LABEL[i] for i in INDICES) + " |",
            "|---|" + "---|" * len(INDICES),
        ]
        for name, v in self.optimum.items():
            lines.append(f"| {name} | " + " | ".join(_g(v.get(i)) for i in INDICES) + " |")
        return "\n".join(lines)

    def plant_arms_markdown(self) -> str:
        """The plant arms: the transition metrics, outcomes and the spacecraft's figures."""
        lines = [
            "| study arm | what runs | runs | sudden change [N] mean (median) | transition base"
            " force [N] mean (median) | inserted | outcomes | bus attitude error [deg] median | "
            "wheel torque [N m] median | wheel momentum [N m s] median | wheels saturated |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for a, v in self.plant_arms.items():
            outcomes = ", ".join(f"{k} {n}" for k, n in v.get("outcomes", {}).items())
            if v.get("failed"):
                outcomes += f", raised {v['failed']}"
            lines.append(
                f"| {a} | {PLANT_ARMS[a].description} | {v['runs']} | "
                f"{_g(v['transition']['mean'])} ({_g(v['transition']['median'])}) | "
                f"{_g(v['transition_base']['mean'])} ({_g(v['transition_base']['median'])}) | "
                f"{_pct(v['inserted'])} | {outcomes or 'n/a'} | "
                f"{_g(v.get('peak_base_attitude_error'))} | {_g(v.get('peak_wheel_torque'))} | "
                f"{_g(v.get('peak_wheel_momentum'))} | {_pct(v.get('wheel_saturated'))} |"
            )
        return "\n".join(lines)

    def terms_markdown(self) -> str:
        """Experiment 3's controller terms: median [interquartile range] over the seeds."""
        lines = ["| quantity | median [IQR] over the seeds |", "|---|---|"]
        for name, t in self.terms.items():
            lines.append(
                f"| {_TERM_LABEL.get(name, name)} | {_g(t['median'])} "
                f"[{_g(t['q25'])}, {_g(t['q75'])}] |"
            )
        return "\n".join(lines)

    def as_json(self) -> dict:
        """JSON-ready."""
        return strict_json(
            {
                "seeds": self.seeds,
                "comparisons": {
                    k: {r: c.__dict__ for r, c in v.items()} for k, v in self.comparisons.items()
                },
                "claims": [c.__dict__ for c in self.claims],
                "flexibility": self.flexibility,
                "terms": self.terms,
                "optimum": self.optimum,
                "arms": self.arms,
                "predictors": self.predictors,
                "plant_arms": self.plant_arms,
                "plant_comparisons": {
                    k: {r: c.__dict__ for r, c in v.items()}
                    for k, v in self.plant_comparisons.items()
                },
                "rule": VERDICT_RULE,
            }
        )


_ROLE_LABEL = {
    "transition": "sudden change (transition peak - F_d)",
    "transition_base": "base force at the transition",
    "peak_contact": "whole-run contact peak",
    "peak_base": "whole-run base peak",
}
_READING_LABEL = {
    "radius": "radius of the ellipsoid along z (Eq. 19 literally)",
    "axial": "e_z^T C_ff e_z (the paper's gloss)",
}
_INDEX_LABEL = {
    "flexibility_radius": "flexibility, radius [m/N]",
    "flexibility_axial": "flexibility, axial [m/N]",
    "effective_mass": "effective mass [kg]",
    "apparent_stiffness": "apparent stiffness [N/m]",
    "apparent_damping": "apparent damping [N s/m]",
    "approach_speed": "approach speed [m/s]",
    "predicted_peak": "predicted first peak [N]",
}
_TERM_LABEL = {
    "term_ks_rms": "RMS of K s_z [N]",
    "term_switch_rms": "RMS of eta tanh(s_z/eps), eps = 0.5 m/s [N]",
    "term_switch_rms_eps0.05": "same trajectory, eps = 0.05 m/s [N]",
    "term_switch_rms_eps0.005": "same trajectory, eps = 0.005 m/s [N]",
    "term_compensation_rms": "RMS of the critic's F_u = -u* [N]",
    "critic_u_gain_s": "fit u* = a + g_s s_z + g_d d_e: g_s [N s/m] (F_u adds -g_s to K = 2 N s/m)",
    "critic_u_gain_d": "g_d [-] (F_u's part -g_d d_e, beside the loop's -k_pf d_e, k_pf = 0.35)",
    "critic_u_r2": "R^2 of that fit [-]",
    "critic_drift_gain_d": "slope on d_n of the critic's identified drift f [-]",
}


_ARMS_HEAD = (
    "| study arm | what runs | runs | sudden change [N] mean (median) | transition base force [N]"
    " mean (median) | whole-run contact peak [N] mean | inserted | ended as a detected jam |\n"
    "|---|---|---|---|---|---|---|---|"
)


def _g(x: float | None) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.3g}"


def _pct(x: float | None) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{100 * x:.0f}%"


def _ci(x: float | None, ci: tuple[float, float], *, pct: bool = False, digits: int = 1) -> str:
    if x is None or not np.isfinite(x):
        return "n/a"
    if pct:
        return f"{100 * x:.0f}% [{100 * ci[0]:.0f}, {100 * ci[1]:.0f}]"
    return f"{x:+.{digits}f} [{ci[0]:+.{digits}f}, {ci[1]:+.{digits}f}]"


def _optimum_table(optima: Mapping[str, Any] | None = None) -> dict:
    """Every index (`predictors.INDICES`, rigid joints) of the fixed designs, the paper's
    optimum and the optimiser's under each index of `scenarios.OPTIMA` (the paper's PSO
    settings, seed 0; `optima` gives those the study ran): name -> indices and "kc"."""
    from .predictors import design_indices
    from .scenarios import OPTIMA

    arm = _arm()

    def row(q: ArrayLike, kc: ArrayLike) -> dict:
        return {**design_indices(arm, q, kc), "kc": [float(x) for x in np.ravel(kc)]}

    kc = lambda o: "diag(" + ", ".join(f"{x:.0f}" for x in np.ravel(o.kc)) + ")"  # noqa: E731
    table = {
        "q_ini1, K_C = 5000 (experiment 1)": row(paper.Q_INI1, paper.KC_INITIAL),
        "the paper's optimum (q_ini2, its K_C)": row(paper.Q_INI2, paper.KC_PAPER_OPTIMUM),
    }
    for index in OPTIMA:
        opt = _optimum(index, optima)
        table[f"our optimum of {_OPTIMUM_LABEL[index]}, K_C = {kc(opt)}"] = row(opt.q, opt.kc)
    return table


_OPTIMUM_LABEL = {
    "radius": "the flexibility, radius reading (the paper's objective)",
    "axial": "the flexibility, axial reading",
    "effective_mass": "the effective mass (minimised)",
    "predicted_peak": "the predicted first peak (minimised; the impact-aware design)",
}


def analyse(
    result: CampaignResult,
    *,
    transition: str = "hold",
    seed: int = 0,
    resamples: int = 2000,
    optima: Mapping[str, Any] | None = None,
) -> StudyReport:
    """The study's statistics, claims table, flexibility correlations, what predicts the
    transition peak, the plant arms and controller terms, under one reading of the transition.

    Args:
        result: the study's rows (`load_campaign` of DIR/study.parquet).
        transition: the reading whose rows are analysed ("hold", the paper's, or "release").
        seed: seeds every bootstrap (comparison i uses the seed sequence [seed, i]).
        resamples: bootstrap resamples.
        optima: index -> the optimum the study ran (``q`` [rad], ``kc`` [N m/rad]; study-run.json
            records them); what is absent is computed (`scenarios.index_optimum`).
    """
    if transition not in TRANSITIONS:
        raise ConfigurationError(f"transition = {transition!r}; expected one of {TRANSITIONS}")
    frame = window_reading(result.to_frame())
    if "transition" in frame.columns:
        frame = frame[frame["transition"] == transition]
    labels = set(frame["experiment"])
    missing = [a for a in ARMS if a not in labels]
    if missing:
        raise ConfigurationError(
            f"the study's rows lack the study arms {missing}; expected {list(ARMS)}"
        )
    roles = transition_columns(frame)
    comparisons: dict = {}
    for i, (name, (treated, reference, _)) in enumerate(COMPARISONS.items()):
        comparisons[name] = {
            role: paired_comparison(
                *_paired(frame, treated, reference, column),
                seed=int(np.random.SeedSequence([seed, i, j]).generate_state(1)[0]),
                resamples=resamples,
            )
            for j, (role, column) in enumerate(roles.items())
        }
    # the claims' arms run over every seed; the epsilon sensitivity arms may run over fewer
    seeds = int(min((frame["experiment"] == a).sum() for a in ARMS if a not in SENSITIVITY_ARMS))
    arms = {a: _arm_summary(frame[frame["experiment"] == a], roles) for a in ARMS}
    claims = _claims(frame, comparisons, seed, resamples)
    plant_arms, plant_comparisons = _plant_arms(frame, seed, resamples)
    return StudyReport(
        seeds=seeds,
        comparisons=comparisons,
        claims=claims,
        flexibility=_flexibility(frame, seed, resamples),
        terms=_terms(frame),
        optimum=_optimum_table(optima),
        arms=arms,
        predictors=_predictors(frame, seed, resamples),
        plant_arms=plant_arms,
        plant_comparisons=plant_comparisons,
    )


def _claims(frame: pd.DataFrame, comparisons: dict, seed: int, resamples: int) -> list[Claim]:
    t1 = _transition_peak(frame, "1")
    ok = t1[np.isfinite(t1)]
    rng = np.random.default_rng([seed, 99])
    if ok.size:
        boot = ok[rng.integers(0, ok.size, (resamples, ok.size))].mean(axis=1)
        ci = _interval(boot)
        level = _level_verdict(ci, paper.SENSOR_RANGE)
        share = f"; above 100 N in {_pct(np.mean(ok > paper.SENSOR_RANGE))} of seeds"
        ours = f"mean {ok.mean():.1f} N [{ci[0]:.1f}, {ci[1]:.1f}]{share}"
    else:
        level, ours = "not shown", "n/a"
    pk = frame[frame["experiment"] == "1"]["peak_contact_force"].to_numpy(float)
    pk = pk[np.isfinite(pk)]
    if pk.size:
        ci_p = _interval(pk[rng.integers(0, pk.size, (resamples, pk.size))].mean(axis=1))
        ours_p = f"mean {pk.mean():.1f} N [{ci_p[0]:.1f}, {ci_p[1]:.1f}]"
        level_p = _level_verdict(ci_p, paper.SENSOR_RANGE)
    else:
        ours_p, level_p = "n/a", "not shown"
    rows = [
        Claim("experiment 1's contact peak is above the 100 N sensor range", "114 N",
              ours, level, ours_p, level_p),
    ]  # fmt: skip

    def fall(role: str) -> tuple[str, str]:
        a, b = comparisons["2 vs 1"][role], comparisons["3 vs 2"][role]
        # a fall is a negative difference: the direction rule on -difference
        v = _worse(verdict((-a.mean_ci[1], -a.mean_ci[0])), verdict((-b.mean_ci[1], -b.mean_ci[0])))
        text = f"2 - 1: {_ci(a.mean, a.mean_ci)} N; 3 - 2: {_ci(b.mean, b.mean_ci)} N"
        return text, v

    def reduction(name: str, role: str, p: float | None) -> tuple[str, str]:
        c = comparisons[name][role]
        return _ci(c.reduction, c.reduction_ci, pct=True), verdict(c.reduction_ci, p)

    spec = [
        ("the sudden change falls from experiment 1 to 2 to 3", "84, 47, 8 N",
         lambda r: fall(r), "transition", "peak_contact"),
        ("the base force falls from experiment 1 to 2 to 3", "1086, 534, 500 N",
         lambda r: fall(r), "transition_base", "peak_base"),
        ("the sudden change is reduced by 90 % (3 vs 1)", "90 %",
         lambda r: reduction("3 vs 1", r, 0.90), "transition", "peak_contact"),
        ("the sudden change is reduced by 47 % (2 vs 1)", "47 %",
         lambda r: reduction("2 vs 1", r, 0.47), "transition", "peak_contact"),
        ("the base force is reduced by 54 % (3 vs 1)", "54 %",
         lambda r: reduction("3 vs 1", r, 0.54), "transition_base", "peak_base"),
        ("the base force is reduced by 51 % (2 vs 1)", "51 %",
         lambda r: reduction("2 vs 1", r, 0.51), "transition_base", "peak_base"),
        ("optimising the stiffness lowers the sudden change (2 vs 2 at q_ini1, K_C = 5000)",
         "47 % (exp. 2 vs 1, credited to it)",
         lambda r: reduction("2 vs 2-at-q_ini1", r, 0.47), "transition", "peak_contact"),
        ("the zero-sum compensation lowers the sudden change (3 vs 3 without it)",
         "direction only (no ablation in the paper)",
         lambda r: reduction("3 vs 3-no-compensation", r, None), "transition", "peak_contact"),
    ]  # fmt: skip
    for claim, figure, fn, role, peak_role in spec:
        ours, v = fn(role)
        ours_p, v_p = fn(peak_role)
        rows.append(Claim(claim, figure, ours, v, ours_p, v_p))
    return rows


def _design_rows(frame: pd.DataFrame, joints: str = "rigid") -> pd.DataFrame:
    """The design study's rows on one plant's joints ("rigid": labels "flex-...", "flexible":
    the same labels + `FLEXIBLE_SUFFIX`)."""
    labels = frame["experiment"].astype(str)
    flexible = labels.str.endswith(FLEXIBLE_SUFFIX)
    return frame[labels.str.startswith("flex-") & (flexible if joints == "flexible" else ~flexible)]


def _flexibility(frame: pd.DataFrame, seed: int, resamples: int) -> dict:
    flex = _design_rows(frame)
    if flex.empty:
        return {}
    grouped = flex.groupby("experiment")
    per_design = grouped.agg(
        radius=("flexibility_radius", "first"),
        axial=("flexibility_axial", "first"),
        transition=("sudden_change", "mean"),
        peak=("peak_contact_force", "mean"),
        offsets=("seed", "count"),
    )
    out = {}
    for i, reading in enumerate(("radius", "axial")):
        rho, ci, n = rank_correlation(
            per_design[reading], per_design["transition"], seed=seed * 1000 + i,
            resamples=resamples,
        )  # fmt: skip
        rho_p, ci_p, _ = rank_correlation(
            per_design[reading], per_design["peak"], seed=seed * 1000 + 10 + i,
            resamples=resamples,
        )  # fmt: skip
        out[reading] = {"rho": rho, "ci": ci, "n": n, "rho_peak": rho_p, "ci_peak": ci_p}
    out["designs"] = {
        name: {k: float(v) for k, v in row.items()} for name, row in per_design.iterrows()
    }
    return out


PREDICTED = {
    "transition_peak": "transition window peak [N]",
    "transition_peak_instant": "instant transition window peak [N]",
    "sudden_change": "sudden change (window) [N]",
    "transition_base_force": "transition base force [N]",
}
"""The measured quantities each index is ranked against (per design: the mean over its hole
offsets). The sudden change is the transition peak - F_d run by run, so its ranks, and its
rho, are the transition peak's: the column is kept as the paper's own figure."""


def _predictors(frame: pd.DataFrame, seed: int, resamples: int) -> dict:
    """What predicts the transition peak: per plant ("rigid", "flexible"), the Spearman rho
    [95 % CI] of each index of `predictors.INDICES` against each `PREDICTED` quantity over the
    designs (each design's index against its mean over the offsets), and the per-design
    table."""
    from .predictors import INDICES

    out: dict = {}
    for p, joints in enumerate(("rigid", "flexible")):
        rows = _design_rows(frame, joints)
        present = [c for c in INDICES if c in rows.columns and rows[c].notna().any()]
        if rows.empty or not present:
            continue
        measured = [c for c in PREDICTED if c in rows.columns]
        per_design = rows.groupby("experiment").agg(
            **{c: (c, "first") for c in present},
            **{c: (c, "mean") for c in measured},
            offsets=("seed", "count"),
            inserted=("inserted", "mean"),
        )
        rho: dict = {}
        for i, index in enumerate(present):
            rho[index] = {}
            for j, target in enumerate(measured):
                r, ci, n = rank_correlation(
                    per_design[index], per_design[target],
                    seed=int(np.random.SeedSequence([seed, 77, p, i, j]).generate_state(1)[0]),
                    resamples=resamples,
                )  # fmt: skip
                rho[index][target] = {"rho": r, "ci": ci, "n": n}
        out[joints] = {
            "rho": rho,
            "designs": {
                str(name).removesuffix(FLEXIBLE_SUFFIX): {k: float(v) for k, v in row.items()}
                for name, row in per_design.iterrows()
            },
        }
    return out


def _plant_arms(frame: pd.DataFrame, seed: int, resamples: int) -> tuple[dict, dict]:
    """The `PLANT_ARMS` present in `frame`: (label -> summary, "label vs reference" -> role ->
    `PairedComparison`), each against its experiment on the rigid fixed base over the seeds
    both ran."""
    roles = transition_columns(frame)
    summary: dict = {}
    comparisons: dict = {}
    for k, (label, arm) in enumerate(PLANT_ARMS.items()):
        rows = frame[frame["experiment"] == label]
        if rows.empty:
            continue
        summary[label] = _arm_summary(rows, roles)
        reference = str(arm.setup.experiment)
        comparisons[f"{label} vs {reference}"] = {
            role: paired_comparison(
                *_paired(frame, label, reference, column),
                seed=int(np.random.SeedSequence([seed, 55, k, j]).generate_state(1)[0]),
                resamples=resamples,
            )
            for j, (role, column) in enumerate(roles.items())
        }
    return summary, comparisons


_SPACECRAFT = {
    "peak_base_attitude_error": "bus attitude error [deg]",
    "peak_base_rate": "bus rate [deg/s]",
    "peak_base_displacement": "bus displacement [m]",
    "peak_wheel_torque": "wheel torque [N m]",
    "peak_wheel_momentum": "wheel momentum [N m s]",
}


def _arm_summary(rows: pd.DataFrame, roles: dict[str, str]) -> dict:
    """One arm's rows: per role {"mean", "median", "n"}, the landing, inserted and jammed
    shares, runs; and where the rows have them the outcomes' counts and the spacecraft's
    medians (`_SPACECRAFT`), the wheels' saturated share."""
    out: dict = {}
    for role, column in roles.items():
        v = rows[column].to_numpy(float)
        v = v[np.isfinite(v)]
        out[role] = {
            "mean": float(v.mean()) if v.size else None,
            "median": float(np.median(v)) if v.size else None,
            "n": int(v.size),
        }
    out["landing"] = _landing(rows)
    out["inserted"] = float(rows["inserted"].mean())
    out["jammed"] = float(rows["jammed"].mean())
    out["runs"] = len(rows)
    if "outcome" in rows.columns:
        named = rows["outcome"].dropna().astype(str)
        out["outcomes"] = {k: int(v) for k, v in named.value_counts().sort_index().items()}
    out["failed"] = int((rows["error"].astype(str) != "").sum()) if "error" in rows else 0
    for column in _SPACECRAFT:
        if column in rows.columns:
            v = rows[column].to_numpy(float)
            v = v[np.isfinite(v)]
            out[column] = float(np.median(v)) if v.size else None
    wheels = "attitude" in rows.columns and bool((rows["attitude"] == "wheels").any())
    if wheels and "wheel_saturated" in rows.columns:  # only a bus with wheels has them
        w = rows["wheel_saturated"].dropna()
        out["wheel_saturated"] = float(w.astype(bool).mean()) if len(w) else None
    return out


def _terms(frame: pd.DataFrame) -> dict:
    from .campaign import TERM_COLUMNS

    rows = frame[frame["experiment"] == "3"]
    out = {}
    for name in TERM_COLUMNS:
        v = rows[name].to_numpy(float)
        v = v[np.isfinite(v)]
        out[name] = {
            "median": float(np.median(v)) if v.size else None,
            "q25": float(np.percentile(v, 25)) if v.size else None,
            "q75": float(np.percentile(v, 75)) if v.size else None,
            "n": int(v.size),
        }
    return out


# --------------------------------------------------------------------------- figures
def plot_flexibility(report: StudyReport, path: str | Path, reading: str | None = None) -> Path:
    """The transition peak against the task flexibility under both readings of Eq. (19) (PNG,
    atomic); `reading`, the transition's reading the report is of, goes in the title."""
    from ._io import atomic_savefig, new_figure

    designs = report.flexibility.get("designs", {})
    fig = new_figure((10, 3.8))
    axes = fig.subplots(1, 2, sharey=True)
    for ax, reading in zip(axes, ("radius", "axial"), strict=True):
        for kind, marker in (("flex-ini", "o"), ("flex-self", "s")):
            pts = [(d[reading], d["transition"] + FORCE_DESIRED)
                   for name, d in designs.items() if name.startswith(kind)]  # fmt: skip
            if pts:
                x, y = np.array(pts).T
                where = "at q_ini1" if kind == "flex-ini" else "along the self-motion"
                ax.scatter(x * 1e3, y, marker=marker, s=18, label=where)
        f = report.flexibility.get(reading, {})
        rho, ci = f.get("rho", np.nan), f.get("ci", (np.nan, np.nan))
        ax.set(xlabel=f"task flexibility, {reading} reading [mm/N]",
               title=f"Spearman rho = {rho:.2f} [{ci[0]:.2f}, {ci[1]:.2f}]")  # fmt: skip
    axes[0].set_ylabel("mean transition peak of the contact force [N]")
    axes[0].legend(fontsize=7)
    fig.suptitle(
        "Does a larger task flexibility lower the contact force at the transition?"
        + ("" if reading is None else f" (the {reading!r} reading)")
    )
    return atomic_savefig(fig, path)


def plot_predictors(report: StudyReport, path: str | Path, reading: str | None = None) -> Path:
    """Each index of `predictors.INDICES` against the designs' mean transition peak, on the
    rigid and the flexible-joint plant, each panel titled with rho [95 % CI] (PNG, atomic)."""
    from ._io import atomic_savefig, new_figure
    from .predictors import INDICES

    fig = new_figure((14, 6.4))
    axes = fig.subplots(2, 4, sharey=True).ravel()
    styles = {"rigid": ("o", "C0"), "flexible": ("^", "C3")}
    for ax, index in zip(axes, INDICES, strict=False):
        title = []
        for joints, block in report.predictors.items():
            marker, color = styles[joints]
            pts = [(d[index], d["transition_peak"]) for d in block["designs"].values()
                   if index in d and "transition_peak" in d]  # fmt: skip
            if pts:
                x, y = np.array(pts).T
                ax.scatter(x, y, marker=marker, s=16, color=color, alpha=0.8, label=joints)
            cell = block["rho"].get(index, {}).get("transition_peak")
            if cell is not None:
                lo, hi = cell["ci"]
                title.append(f"{joints}: {cell['rho']:+.2f} [{lo:+.2f}, {hi:+.2f}]")
        ax.set_xlabel(_INDEX_LABEL[index], fontsize=8)
        ax.set_title("rho " + "; ".join(title), fontsize=7)
        if index.startswith("flexibility"):
            ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 0))
    axes[0].set_ylabel("mean transition peak [N]")
    axes[4].set_ylabel("mean transition peak [N]")
    axes[0].legend(fontsize=7)
    for ax in axes[len(INDICES) :]:
        ax.set_visible(False)
    fig.suptitle(
        "What predicts the transition peak? Each design's index against its mean over the "
        "offsets" + ("" if reading is None else f" (the {reading!r} reading)")
    )
    return atomic_savefig(fig, path)


def plot_comparisons(report: StudyReport, path: str | Path, reading: str | None = None) -> Path:
    """Paired mean differences with their 95 % intervals, one panel per metric (PNG, atomic);
    `reading`, the transition's reading the report is of, goes in the title."""
    from ._io import atomic_savefig, new_figure

    roles = list(_ROLE_LABEL)
    names = list(report.comparisons)
    fig = new_figure((11, 3.6))
    axes = fig.subplots(1, len(roles), sharey=True)
    for ax, role in zip(axes, roles, strict=True):
        for k, name in enumerate(names):
            c = report.comparisons[name][role]
            if np.isfinite(c.mean):
                ax.errorbar(c.mean, k, xerr=[[c.mean - c.mean_ci[0]], [c.mean_ci[1] - c.mean]],
                            fmt="o", ms=4, capsize=3)  # fmt: skip
        ax.axvline(0.0, color="k", lw=0.7)
        ax.set(title=_ROLE_LABEL[role], xlabel="treated - reference [N]")
        ax.title.set_fontsize(8)
    axes[0].set_yticks(range(len(names)), names, fontsize=7)
    axes[0].invert_yaxis()
    fig.suptitle(
        f"Paired differences over {report.seeds} seeds (95 % bootstrap intervals)"
        + ("" if reading is None else f", the {reading!r} reading of the transition")
    )
    return atomic_savefig(fig, path)


# --------------------------------------------------------------------------- the study
def run_study(
    out: str | Path = "study",
    *,
    seeds: int = 200,
    designs: int = 30,
    offsets: int = 20,
    epsilon_seeds: int | None = 50,
    plant_seeds: int | None = 500,
    client: Client | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    progress: bool = True,
    resamples: int = 2000,
    command: str | None = None,
    optima: Mapping[str, Any] | None = None,
) -> StudyReport:
    """Run the study and write DIR/study.parquet, claims.md, study.json and the figures.

    Args:
        out: the output folder DIR.
        seeds: seeds per arm (the issue asks >= 200). designs: stiffness designs of the
            flexibility hypothesis (>= 30); offsets: seeds (hole offsets) per design (>= 20).
        epsilon_seeds: seeds of the sensitivity arms (None: `seeds`).
        plant_seeds: seeds of the `PLANT_ARMS` (flexible joints, floating bus; None:
            `seeds`, 0: none, and no flexible-joint designs).
        client, workers, scheduler, resume, progress: as `campaign.run_specs`. A resumed
            study adds its wall time to the one study-run.json recorded before.
        resamples: bootstrap resamples.
        command: the command line to record in study-run.json.
        optima: index -> the optimum to run at (``q`` [rad], ``kc`` [N m/rad]) instead of
            `scenarios.index_optimum`'s (seed 0), for each index of `scenarios.OPTIMA` given.
    """
    from ._io import atomic_write_json
    from .scenarios import OPTIMA, index_optimum

    folder = Path(out)
    created = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    earlier = load_run_info(folder) if resume else None
    start = time.perf_counter()
    given = dict(optima or {})
    try:
        optima = {i: given[i] if i in given else index_optimum(i) for i in OPTIMA}
        specs = study_specs(seeds, designs=designs, offsets=offsets, epsilon_seeds=epsilon_seeds,
                            plant_seeds=plant_seeds, optima=optima)  # fmt: skip
        result = run_specs(specs, folder / "study.parquet", client=client, workers=workers,
                           scheduler=scheduler, resume=resume, progress=progress)  # fmt: skip
    except BaseException:
        if created and not any(folder.iterdir()):  # stopped before anything was written
            folder.rmdir()
        raise
    compact(folder / "study.parquet")
    wall = time.perf_counter() - start
    frame = result.frame
    labels = [*ARMS, *PLANT_ARMS]
    run = {
        "command": command,
        "wall_time_s": wall + (float(earlier["wall_time_s"]) if earlier else 0.0),
        "runs": len(frame),
        "seeds": int(seeds),
        "epsilon_seeds": None if epsilon_seeds is None else int(epsilon_seeds),
        "plant_seeds": None if plant_seeds is None else int(plant_seeds),
        "designs": int(designs),
        "offsets": int(offsets),
        "run_seconds_median": float(frame["wall_time"].median()),
        "run_seconds_by_arm": {
            a: float(frame.loc[frame["experiment"] == a, "wall_time"].median())
            for a in labels
            if (frame["experiment"] == a).any()
        },
        "optima": {
            index: {"q": [float(x) for x in o.q], "kc": [float(x) for x in o.kc]}
            for index, o in optima.items()
        },
        "resumed": bool(resume),
        "sessions": (int(earlier.get("sessions", 1)) if earlier else 0) + 1,
        "machine": f"{platform.machine()}, {_cpus()} CPUs, Python {platform.python_version()}",
        "load_average_end": [round(x, 2) for x in os.getloadavg()],
        "versions": environment_versions(),
    }
    atomic_write_json(folder / "study-run.json", strict_json(run))
    reports = analyse_readings(result, resamples=resamples, optima=optima)
    _write_outputs(folder, reports, run)
    return reports["hold"] if "hold" in reports else next(iter(reports.values()))


READING_LABEL = {
    "hold": 'the paper\'s reading, "hold": F_d kept through the transition, the insertion '
    "straight on from the measured tip",
    "release": 'the engineered reading, "release": F_d released over 0.2 s as the hole is '
    "found, the insertion from the plate surface",
}
"""How each reading of the transition is named on the pages."""


def analyse_readings(
    result: CampaignResult,
    *,
    seed: int = 0,
    resamples: int = 2000,
    optima: Mapping[str, Any] | None = None,
) -> dict[str, StudyReport]:
    """`analyse` under every reading of the transition the rows hold: reading -> report."""
    frame = result.to_frame()
    present = set(frame["transition"]) if "transition" in frame.columns else {"hold"}
    return {
        r: analyse(result, transition=r, seed=seed, resamples=resamples, optima=optima)
        for r in TRANSITIONS
        if r in present
    }


def _suffix(reading: str) -> str:
    """The figures' file-name suffix of a reading: none for the paper's."""
    return "" if reading == "hold" else f"-{reading}"


def _write_outputs(folder: Path, reports: dict[str, StudyReport], run: dict | None) -> None:
    from ._io import atomic_write_json, atomic_write_text

    atomic_write_text(folder / "claims.md", _claims_document(reports, run))
    atomic_write_json(folder / "study.json", {r: rep.as_json() for r, rep in reports.items()})
    for reading, report in reports.items():
        plot_flexibility(report, folder / f"flexibility{_suffix(reading)}.png", reading)
        plot_comparisons(report, folder / f"comparisons{_suffix(reading)}.png", reading)
        if report.predictors:
            plot_predictors(report, folder / f"predictors{_suffix(reading)}.png", reading)


def _cpus() -> int | None:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


def claims_by_reading_markdown(reports: dict[str, StudyReport]) -> str:
    """Each claim's verdict under each reading of the transition, side by side (Markdown)."""
    readings = list(reports)
    head = "| claim of the paper | paper | " + " | ".join(
        f"{r}: ours, transition (95 % CI) | {r}: verdict" for r in readings
    )
    lines = [head + " |", "|---|---|" + "---|---|" * len(readings)]
    first = reports[readings[0]]
    for i, c in enumerate(first.claims):
        cells = [
            f"{reports[r].claims[i].ours} | **{reports[r].claims[i].verdict}**" for r in readings
        ]
        lines.append(f"| {c.claim} | {c.paper} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _claims_document(reports: dict[str, StudyReport], run: dict | None) -> str:
    seeds = min(r.seeds for r in reports.values())
    note = ""
    if run:
        note = (
            f"\n\nFrom {run['runs']} runs ({seeds} seeds per study arm and reading, "
            f"{run.get('designs')} drawn designs"
            + (f" and {len(run['optima'])} optima" if run.get("optima") else "")
            + f" x {run.get('offsets')} offsets"
            + (
                f", on rigid and flexible joints; the plant study arms over {run['plant_seeds']}"
                " seeds"
                if run.get("plant_seeds")
                else ""
            )
            + "); "
            f"`{run.get('command') or 'run_study'}`, wall time {run['wall_time_s']:.0f} s on "
            f"{run['machine']}."
        )
    parts = [
        f"# The paper's claims, settled over {seeds} paired seeds\n",
        "Each claim under each reading of the transition (the verdict rule below is the same "
        "for both):\n",
        claims_by_reading_markdown(reports),
    ]
    for reading, report in reports.items():
        parts += [f"\n## Under {READING_LABEL[reading]}\n", report.claims_markdown()]
    return "\n".join(parts) + note + "\n"


def write_report(folder: str | Path, results_path: str | Path = "docs/results.md") -> Path:
    """Regenerate DIR/claims.md, DIR/study.json, the figures and `results_path` from the rows."""
    from ._io import atomic_write_text

    folder = Path(folder)
    run = load_run_info(folder)
    reports = analyse_readings(load_campaign(folder / "study.parquet"), optima=run_optima(run))
    _write_outputs(folder, reports, run)
    return atomic_write_text(results_path, results_markdown(folder, results_path, reports=reports))


STUDY_PACKAGES = ("numpy", "scipy", "numba", "llvmlite", "pin", "pandas", "pyarrow", "dask",
                  "distributed")  # fmt: skip
"""The packages whose versions decide a study's numbers (constraints/study.txt pins them)."""


def environment_versions() -> dict[str, str]:
    """What a study's numbers depend on beyond the code: Python's and spacepeg's versions, those
    of `STUDY_PACKAGES`, and the BLAS kernel OpenBLAS runs (``OPENBLAS_CORETYPE`` and, where
    threadpoolctl is installed, the kernel it reports)."""
    from importlib import metadata

    from . import __version__

    out = {"python": platform.python_version(), "spacepeg": __version__}
    for name in STUDY_PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    out["OPENBLAS_CORETYPE"] = os.environ.get("OPENBLAS_CORETYPE", "(unset)")
    try:
        import threadpoolctl

        kernels = {i.get("architecture") or "?" for i in threadpoolctl.threadpool_info()
                   if i.get("internal_api") == "openblas"}  # fmt: skip
        out["blas_kernel"] = ",".join(sorted(kernels)) or "no OpenBLAS"
    except ImportError:
        out["blas_kernel"] = "unknown (threadpoolctl not installed)"
    return out


def load_run_info(folder: str | Path) -> dict | None:
    """DIR/study-run.json (the command, wall time and machine of the study), if present."""
    path = Path(folder) / "study-run.json"
    return json.loads(path.read_text()) if path.exists() else None


class _Design(NamedTuple):
    q: np.ndarray
    kc: np.ndarray


def run_optima(run: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """The optima a study ran (study-run.json's "optima": index -> (q [rad], kc [N m/rad])),
    or None if it recorded none."""
    if not run or "optima" not in run:
        return None
    return {
        index: _Design(np.asarray(v["q"], float), np.asarray(v["kc"], float))
        for index, v in run["optima"].items()
    }


def results_markdown(
    folder: str | Path,
    results_path: str | Path = "docs/results.md",
    *,
    resamples: int = 2000,
    reports: dict[str, StudyReport] | None = None,
) -> str:
    """docs/results.md, written entirely from DIR/study.parquet (and DIR/study-run.json).

    Args:
        folder: the study's output folder DIR.
        results_path: where the page will be written (its links to DIR are relative to it).
        resamples: bootstrap resamples.
        reports: the `analyse_readings` of the folder's rows, if already computed.
    """
    folder = Path(folder)
    link = Path(os.path.relpath(folder.resolve(), Path(results_path).resolve().parent)).as_posix()
    run = load_run_info(folder)
    if reports is None:
        reports = analyse_readings(
            load_campaign(folder / "study.parquet"), resamples=resamples, optima=run_optima(run)
        )
    main = reports["hold"] if "hold" in reports else next(iter(reports.values()))
    sens_runs = min(
        (v.get("runs", 0) for a, v in main.arms.items() if a in SENSITIVITY_ARMS), default=0
    )
    closing = "The study's command and wall time were not recorded."
    if run:
        closing = (
            f"Generated by `spacepeg study --report` from `{run.get('command') or 'run_study'}`"
            f" ({run['runs']} runs, wall time {run['wall_time_s']:.0f} s on {run['machine']}; "
            f"median {run['run_seconds_median']:.2f} s per run"
            + (
                f"; load average {run['load_average_end'][0]:.1f} at the end, the machine shared"
                if run.get("load_average_end")
                else ""
            )
            + ")."
        )
    sections = "".join(
        _reading_section(reading, report, link) for reading, report in reports.items()
    )
    return f"""# Results: the paper's claims, measured

Every number on this page is computed by `spacepeg study --report` from the study's Parquet
rows (`{link}/study.parquet`, a Parquet dataset folder that `spacepeg.load_campaign` and
pandas read): {main.seeds} seeds per study arm of the claims
({sens_runs} for each sensitivity study arm), each seed's
hole offset (plate height included), model errors and critic weights shared by every arm, so
every comparison is paired; every study arm runs under both readings of the transition. How
the paper's gaps were filled is in [paper-deviations.md](paper-deviations.md). A "study arm"
is one treatment of the study (an experiment, a design or a plant), not a manipulator.

## In short

{summary_markdown(reports, folder)}

## Definitions

- **Transition window**: from the change of contact state (the last sample before the hole is
  found with the tip on the plate, at most 0.1 mm below its measured surface) for 0.5 s.
- **transition peak** (`transition_peak`): the paper's event, the window's first impact
  after the hole is found ("the contact force becomes 0 N and then abruptly reaches" its
  peak): the largest 1 ms mean |f| from the first step in contact after a step without (the
  onset) over the next steps while the mean still rises, at most 5 ms; 0 N without an
  impact. **sudden change** = transition peak - F_d (F_d = 30 N), the paper's arithmetic;
  **transition_peak_instant**: the impact's largest |f| of any integration sub-step (what
  the 1 ms mean hides).
- **transition_window_peak** / **transition_window_peak_instant**: the largest 1 ms mean /
  instant |f| anywhere in the window: what "transition peak" measured before it became the
  first impact.
- **transition_event**: the hole's surfaces in contact at the impact's instant peak, from the
  plant's log (each 1 ms step carries the surfaces of its largest sub-step force): face,
  corner (the rounded top corner), chamfer, entry edge, bore, or two of them joined by "+"
  (a two-point wedge); "none" without an impact.
- **impact_normal_speed**, **impact_normal_mass**, **impact_normal_push**: the impact's
  contact point's speed along the contact normal before onset, the arm's effective mass
  along that normal at that point, and the loop's mean push along it over the impact (from
  the log's momentum balance): the inputs of the per-run model `spacepeg.impact.event_peak`.
- **insertion_peak**: the largest 1 ms mean |f| after the first impact, to the run's end.
- **This page's study figures are of the window**: the committed rows were computed before
  the first impact was measured, so their event columns are empty, and every claim,
  comparison and predictor below ranks the window's peak (their "transition peak" and
  "sudden change" are transition_window_peak and transition_window_peak - F_d). The paper's
  event metric awaits the study's rerun; Table 3 in the paper's scenario (below) is of the
  first impact.
- **peak_contact_force** / **peak_contact_instant**: the same over the whole run.
- **landing_peak**: the largest 1 ms mean |f| from the first touch of the plate until the
  search starts: the guarded landing and the ramp of F_d.
- **transition base force**: the largest |F| of the arm's force on its base in the window.
- **Readings of the transition**: {READING_LABEL["hold"]} (Section 5.2); and
  {READING_LABEL["release"]}.

## The claims under both readings

{claims_by_reading_markdown(reports)}

Rule: {VERDICT_RULE}

## The landing

The first contact is a guarded move at 2 mm/s from a 6 mm standoff; the goal is a landing
peak of at most 100 N (the sensor's range) in at least 99.9 % of the seeds and a median of at
most 50 N, for every experiment.

{_landing_markdown(main)}
{sections}
## What experiment 3's controller terms do

Along the tool z-axis, over the contact phases of experiment 3's runs under the paper's
reading (the sensitivity runs at other epsilon are in the comparisons above). The critic's
drift identification f = ds_n/dt_n - u_n - d_n gives d_e the gain 1, while the closed loop
gives it (1 + k_pf) (`control.SlidingModeImpedanceController`: the force feedback
k_pf (F_d - F_e) adds to the contact force), so the identified drift carries k_pf d_n. The
critic keeps the gain 1 because Eq. (35) presumes u and d_e enter s_dot with one gain, and its
saddle policies and their scales (`critic.CriticParams`) are built on that form. The last row
fits the identified drift on (1, s_n, d_n): it would be k_pf = 0.35 if the rest of the drift
did not move with d_e; through the contact it does, so the slope measures the confounded sum,
not the gain alone.

{main.terms_markdown()}
{_scenario_section(folder, link)}{_window_section(folder, link)}
{reproducibility_markdown(run)}
---

{closing}
"""


def _landing_markdown(report: StudyReport) -> str:
    lines = [
        "| study arm | seeds | landing peak median [N] | 99.9th percentile [N] | largest [N] | "
        "seeds above 100 N |",
        "|---|---|---|---|---|---|",
    ]
    for a, v in report.arms.items():
        land = v.get("landing") or {}
        if not land.get("n"):
            continue
        lines.append(
            f"| {a} | {land['n']} | {_g(land['median'])} | {_g(land['p999'])} | "
            f"{_g(land['max'])} | {round(land['above_range'] * land['n'])} |"
        )
    return "\n".join(lines)


def _reading_section(reading: str, report: StudyReport, link: str) -> str:
    """The arms, the paired comparisons and the flexibility hypothesis under one reading."""
    arms = "\n".join(
        f"| {a} | {ARMS[a].description} | {v.get('runs', 'n/a')} | "
        f"{_g(v['transition']['mean'])} ({_g(v['transition']['median'])}) | "
        f"{_g(v['transition_base']['mean'])} ({_g(v['transition_base']['median'])}) | "
        f"{_g(v['peak_contact']['mean'])} | {_pct(v['inserted'])} | "
        f"{_pct(v.get('jammed', float('nan')))} |"
        for a, v in report.arms.items()
    )
    suffix = _suffix(reading)
    return f"""
## Under {READING_LABEL[reading]}

### The claims

{report.claims_markdown()}

### The study arms

{_ARMS_HEAD}
{arms}

### Every paired comparison

Treated minus reference; negative differences and positive reductions favour the treated arm.

{report.comparisons_markdown()}

![paired comparisons, {reading}]({link}/comparisons{suffix}.png)

### The flexibility hypothesis

Does a larger task-direction flexibility lower the contact force when the contact state
changes? Each stiffness design (random gains within the bounds, at q_ini1 and along its
self-motion) runs experiment 2's impedance controller over the same hole offsets; the table
gives the rank correlation of each design's flexibility with its mean transition peak (a
negative rho supports the paper), and the index of the optima under both readings of Eq. (19).

{report.flexibility_markdown()}

![flexibility, {reading}]({link}/flexibility{suffix}.png)
{_predictors_section(report, reading, link)}{_plant_section(report)}"""


def _predictors_section(report: StudyReport, reading: str, link: str) -> str:
    """The section "What predicts the transition peak": the rho table, the indices, the figure."""
    if not report.predictors:
        return ""
    impact = report.comparisons.get("2-impact vs 2", {}).get("transition")
    arm = report.arms.get("2-impact", {})
    ref = report.arms.get("2", {})
    versus = ""
    if impact is not None and arm:
        versus = (
            f"\nThe impact-aware study arm (experiment 2 at that optimum, {arm.get('runs')} runs): "
            f"mean sudden change {_g(arm['transition']['mean'])} N against "
            f"{_g(ref['transition']['mean'])} N at the paper's optimum; paired difference "
            f"{_ci(impact.mean, impact.mean_ci)} N over {impact.n} seeds, reduction of the "
            f"mean {_ci(impact.reduction, impact.reduction_ci, pct=True)}; inserted "
            f"{_pct(arm.get('inserted'))} against {_pct(ref.get('inserted'))}.\n"
        )
    return f"""
### What predicts the transition peak

Each design of the flexibility study (and each index's optimum: "flex-opt-...") runs experiment
2's impedance controller over the same hole offsets, on the rigid and on the flexible-joint
plant. Per design, each index (`predictors.design_indices`: the flexibility under both
readings, the effective mass along the tool axis, the closed loop's apparent stiffness and
damping along it, the approach speed its step response reaches and the Hertz first peak that
mass and speed predict) is ranked against the design's mean over the offsets of the
transition peak, its instant value, the sudden change (the peak - F_d: its ranks are the
peak's) and the transition base force. Spearman rho with its 95 % bootstrap interval over the
designs; a positive rho: a larger index goes with a larger force.

{report.predictors_markdown()}

The designs' indices (rigid joints; the impact-aware design minimises the predicted first
peak with the paper's own PSO, `scenarios.index_optimum`):

{report.optima_markdown()}
{versus}
![what predicts the transition peak, {reading}]({link}/predictors{_suffix(reading)}.png)
"""


def _plant_section(report: StudyReport) -> str:
    """The flexible-joint and floating arms and their paired comparisons with the rigid
    fixed base."""
    if not report.plant_arms:
        return ""
    return f"""
### The flexible-joint and floating study arms

The same experiments on elastic joints (the stiffness model's K_T in the plant) and on a
free-floating bus with the plate on it, free and with reaction-wheel attitude control (the
floating study arms under the paper's reading only). Each is paired with its experiment on the rigid
fixed base over the seeds both ran; treated minus reference.

{report.plant_arms_markdown()}

{report.comparisons_markdown(report.plant_comparisons)}
"""


def _cell(value: object, digits: int = 1) -> str:
    return "n/a" if value is None else f"{float(value):.{digits}f}"  # type: ignore[arg-type]


def _share(value: object) -> str:
    return "/" if value is None else f"{100 * float(value):.0f}%"  # type: ignore[arg-type]


_TABLE3_HEAD = (
    "| experiment | hole found at [s] | transition contact minimum [N] | transition contact peak"
    " [N] (paper) | sudden change [N] | reduction (paper) | transition base force peak [N]"
    " (paper) | reduction (paper) | contact peak, whole run [N] | inserted |\n"
    "|---|---|---|---|---|---|---|---|---|---|"
)


def _scenario_section(folder: Path, link: str) -> str:
    """Table 3 in the paper's scenario, from DIR/reproduce.json (a copy of the results.json of
    `spacepeg reproduce`); empty if the file is absent."""
    path = folder / "reproduce.json"
    if not path.is_file():
        return ""
    doc = json.loads(path.read_text())
    meta = doc["meta"]
    rows = []
    for key, m in doc["experiments"].items():
        t = doc["table3"][key]
        rows.append(
            f"| {key} | {_cell(m['hole_found_time'], 2)} | {_cell(m['contact_loss'])} | "
            f"{_cell(t['transition_peak'])} ({t['paper_transition_peak']:.0f}) | "
            f"{_cell(t['sudden_change'])} | {_share(t['reduction_sudden'])} "
            f"({_share(t['paper_reduction_sudden'])}) | {_cell(t['transition_base_force'])} "
            f"({t['paper_transition_base_force']:.0f}) | {_share(t['reduction_base'])} "
            f"({_share(t['paper_reduction_base'])}) | {_cell(m['peak_contact_force'])} | "
            f"{m['inserted']} |"
        )
    ablation = doc["ablation"]["3_without_compensation"]
    opt = doc["optimization"]
    q = ", ".join(f"{x:.2f}" for x in opt["q_deg"])
    kc = ", ".join(f"{x:.0f}" for x in opt["kc"])
    gain = opt["flexibility"] / opt["flexibility_initial"]
    flex = f"{opt['flexibility']:.3e} ({gain:.2f}x the initial {opt['flexibility_initial']:.3e})"
    pose = f"{opt['pose_error_mm']:.1e} mm, {opt['pose_error_deg']:.1e} deg"
    return f"""
## The optimum (Section 3.2; seed {meta["seed"]}, the paper's PSO settings)

| | ours | paper |
|---|---|---|
| posture q [deg] | [{q}] | [-4.5, -96.8, 0.4, 90.3, -90.7, -96.8, 4.5] |
| gains K_C [N m/rad] | diag({kc}) | diag(3080, 4253, 1000, 1000, 1000, 1000, 4696) |
| task flexibility ‖R‖ [m/N] | {flex} | — |
| tool pose error against x_ini | {pose} | 4.4 mm (its q_ini2 drifts) |

Why the gains differ from the paper's: [optimization.md](optimization.md).

## Table 3 in the paper's scenario

From `spacepeg {meta.get("command", "reproduce")}` (seed {meta["seed"]}, scenario
"{meta["scenario"]}": the hole at {meta["hole_offset_mm"]} mm from x_dst, on the spiral and
outside the chamfer's capture range, so that the peg lands on the plate and searches as in the
paper; {READING_LABEL.get(meta.get("transition", "release"), "")}), copied to
[reproduce.json]({link}/reproduce.json). The transition window runs from the
change of contact state at the end of the search to {meta["transition_window_s"]:g} s after it.
"/" is a reduction that is undefined (experiment 1 is the reference, or its sudden change is
not positive).

{_TABLE3_HEAD}
{chr(10).join(rows)}

Experiment 3 without the zero-sum compensation: transition contact peak
{_cell(ablation["transition_peak"])} N, transition base force peak
{_cell(ablation["transition_base_force"])} N.
{_events_paragraph(doc)}

{base_force_paragraph(doc)}
"""


def _events_paragraph(doc: dict) -> str:
    """Which event each experiment's transition peak is in the paper's scenario: the first
    impact's surfaces and peaks beside the window's maximum (reproduce.json's metrics)."""
    ablation = doc["ablation"]["3_without_compensation"]
    runs = {**doc["experiments"], "3 without compensation": ablation}
    if not all("transition_window_peak" in m for m in runs.values()):
        return ""
    parts = []
    for key, m in runs.items():
        event = m["transition_event"]
        impact = (
            "no impact (the contact is never lost in the window, or never made)"
            if event == "none"
            else f"first impact on the {event}, {_cell(m['transition_peak'])} N "
            f"({_cell(m['transition_peak_instant'])} N instant)"
        )
        parts.append(
            f"{key}: {impact}; the window's largest {_cell(m['transition_window_peak'])} N"
            f" ({_cell(m['transition_window_peak_instant'])} N instant)"
        )
    return (
        "\n**The events** (the transition peak is the window's first impact, the peak after a"
        " step without contact; docs/paper-deviations.md compares them with the paper's"
        " account): " + "; ".join(parts) + ".\n"
    )


def _window_section(folder: Path, link: str) -> str:
    """The transition window's length against the ordering of the experiments, from
    DIR/window.json (`benchmarks/transition_window.py --json`); empty if absent."""
    path = folder / "window.json"
    if not path.is_file():
        return ""
    every = json.loads(path.read_text())
    rows = [r for r in every if r["scenario"] == "seed"]
    edges = [r for r in every if r["scenario"] == "given"]
    keys = sorted(
        (k.split("_", 1)[1] for k in rows[0] if k.startswith("peak_") and k[5].isdigit()),
        key=float,
    )
    lines, orders = [], []
    for w in keys:
        means = []
        for n in (1, 2, 3):
            v = [r[f"peak_{w}"] for r in rows if r["n"] == n and r[f"peak_{w}"] is not None]
            means.append(float(np.mean(v)) if v else float("nan"))
        order = " > ".join(str(n) for n in np.argsort(means)[::-1] + 1)
        orders.append(order)
        lines.append(f"| {float(w):g} | " + " | ".join(f"{m:.1f}" for m in means) + f" | {order} |")
    seeds = sorted({r["seed"] for r in rows})
    same = len(set(orders)) == 1
    verdict = (
        "All windows give the same ordering."
        if same
        else "The windows do not all give the same ordering: see the table."
    )
    square = ""
    if edges:
        found = [r["hole_found_time"] for r in edges if r["hole_found_time"] is not None]
        inserted = sum(bool(r["inserted"]) for r in edges)
        jammed = sum(bool(r["jammed"]) for r in edges)
        square = f"""
## The ±5 mm square's corners and edge midpoints

The seeded offsets are uniform in the square |x|, |y| <= 5 mm, and the spiral reaches its
corners with half a pitch to spare. At the four corners and at (±5, 0), (0, ±5) mm, experiments
1, 2 and 3 insert in {inserted} of {len(edges)} runs ({jammed} end as a detected jam), the hole
found between {min(found):.2f} and {max(found):.2f} s ([window.json]({link}/window.json); the
slow `tests/test_experiments.py::test_all_experiments_insert_over_the_whole_square`).
"""
    return (
        square
        + f"""
## The transition window

The window starts where the peg leaves the plate's top (the last sample before the hole is
found with the tip at most 0.1 mm below the top) and lasts 0.5 s: long enough to hold the loss
of contact and the fall through the 3 mm chamfer with the impacts the paper describes, short
against the 2 s insertion, whose later contacts in the bore are no longer the search's end.
Recomputed with other lengths on the same runs (seeds {seeds[0]}-{seeds[-1]},
[window.json]({link}/window.json), `benchmarks/transition_window.py`): mean transition
contact peak [N] per experiment.

| window [s] | experiment 1 | experiment 2 | experiment 3 | ordering (largest first) |
|---|---|---|---|---|
{chr(10).join(lines)}

{verdict}
"""
    )


# ------------------------------------------------------------------ the page's words
_VERDICT_WORDS = (
    ("reproduces", "reproduce{s}"),
    ("same direction, smaller", "hold{s} in direction but smaller than the paper's figure"),
    ("not shown", "{is} not shown (the interval holds 0)"),
    ("contradicted", "{is} contradicted"),
)


def summary_markdown(reports: dict[str, StudyReport], folder: Path) -> str:
    """The page's opening summary in words, from the claims' verdicts under each reading and
    Table 3 of DIR/reproduce.json (when present): which claims reproduce, under which
    reading, with the main numbers."""
    lines = []
    for reading, report in reports.items():
        claims = report.claims
        parts = []
        for verdict, words in _VERDICT_WORDS:
            these = [c for c in claims if c.verdict == verdict]
            if not these:
                continue
            one = len(these) == 1
            said = words.format(s="s" if one else "", **{"is": "is" if one else "are"})
            named = "".join(f"\n    - {c.claim}: {c.ours}" for c in these)
            parts.append(f"\n  - {len(these)} {said}:{named}")
        lines.append(
            f"- **Under {READING_LABEL[reading]}**, of the {len(claims)} claims" + "".join(parts)
        )
    path = folder / "reproduce.json"
    if path.is_file():
        doc = json.loads(path.read_text())
        t = doc["table3"]
        ours = ", ".join(_cell(t[k]["transition_base_force"]) for k in ("1", "2", "3"))
        theirs = ", ".join(f"{t[k]['paper_transition_base_force']:.0f}" for k in ("1", "2", "3"))
        # the seeds' figures are of the window (`window_reading`): the scenario's too
        one = doc["experiments"]["1"]
        peak1 = one.get("transition_window_peak", t["1"]["transition_peak"])
        impact = ""
        if "transition_window_peak" in one:
            impact = (
                f"; its first impact, the paper's event, {_cell(one['transition_peak'])} N"
                f" on the {one['transition_event']}"
            )
        side = (
            "above the 100 N range as the paper says"
            if peak1 > paper.SENSOR_RANGE
            else ("below the 100 N range")
        )
        seeded = "; ".join(
            f"{r}: {reports[r].claims[0].ours}" for r in reports if reports[r].claims
        )
        lines.append(
            f"- **Experiment 1's contact peak** in the transition window is {_cell(peak1)} N in"
            f" the paper's scenario (the paper: {t['1']['paper_transition_peak']:.0f} N{impact}),"
            f" {side}, but over the seeded hole offsets its mean is below the range"
            f" ({seeded}). Both are measured: the scenario is one hole offset, the seeds are"
            " the whole ±5 mm square, and how hard the peg meets the hole's edge depends on"
            " where the hole is. The claim holds for that offset, not as a rule."
        )
        lines.append(
            f"- **The base force** in orbit is {ours} N in the paper's scenario against the"
            f" paper's {theirs} N: the paper's figures fit the weight of arm, peg and base plus"
            " the contact force (next to Table 3 below), which an arm in orbit does not carry."
        )
    lines.append(
        "- **Reproducibility**: these numbers are bit-exact on one machine for any number of"
        " workers, and agree to about 1e-8 relative across machines (the last section)."
    )
    return "\n".join(lines)


def reproducibility_markdown(run: dict | None) -> str:
    """What is bit-exact and what holds across machines, with the versions the rows came
    from (study-run.json's "versions")."""
    versions = (run or {}).get("versions") or {}
    pinned = ", ".join(f"{k} {v}" for k, v in versions.items() if k in STUDY_PACKAGES)
    env = (
        f" They were computed with Python {versions.get('python')}, {pinned}, BLAS kernel "
        f"{versions.get('blas_kernel')} ({versions.get('versions_note', 'study-run.json')})."
        if versions
        else ""
    )
    return f"""## Reproducibility

- **Bit-exact**: on one machine (the same packages and the same BLAS kernel), a seed gives the
  same numbers in one process, on any number of dask workers, local or remote, and after a
  resumed run (`tests/test_campaign.py`); a Gymnasium episode is the same for the same seed
  and actions.
- **Across machines**: OpenBLAS picks a kernel for the CPU (`OPENBLAS_CORETYPE` names it), and
  each kernel rounds differently. Rerun under seven kernels, the committed rows' metrics drift
  by 7.4e-9 relative at most, and the compiled and reference paths by up to 2e-6 of the base
  wrench's scale at contact onsets (`benchmarks/kernel_spread.py`); the tests hold each
  comparison to about ten times its measured drift, under the machine's kernel and under
  Prescott (`.ci/run`). Long contact-rich runs with the plate fixed in the world and a free bus
  are chaotic (a 1e-15 rad change in q0 parts two runs after 0.3 s of search): there only the
  window before that is compared.
- **The same versions**: `pip install -e . -c constraints/study.txt` installs the versions
  these rows were verified under.{env}
"""


def base_force_paragraph(doc: dict) -> str:
    """Why the paper's base forces are hundreds of newtons and ours tens, next to Table 3 (the
    measurement is in paper-deviations.md, "The paper's base force and gravity")."""
    t = doc["table3"]
    from .model import STANDARD_GRAVITY, Arm

    # arm + peg + base link under the toolbox's 1 g [N]
    weight = (Arm.paper().total_mass + paper.BASE_MASS) * abs(STANDARD_GRAVITY[2])
    gaps = ", ".join(
        f"{t[k]['paper_transition_base_force'] - t[k]['paper_transition_peak']:.0f}"
        for k in ("1", "2", "3")
    )
    return (
        "**The base force.** Ours is the arm's force on its base in orbit: the contact force"
        " passed on through the arm's inertia, tens of newtons. The paper's base forces exceed"
        f" its contact peaks by {gaps} N (experiments 1, 2, 3); for experiments 2 and 3 that is"
        f" within 1.5 % of the weight of arm, peg and base link under 1 g, {weight:.1f} N: what"
        " a Robotics-Toolbox `rne` with its default gravity returns when it is handed the"
        " sensed contact wrench as `fext` (read as the load on the environment, so the two add"
        "). Experiment 1's 1086 N is not explained by it. Run under 1 g"
        " (`run_experiment(n, gravity=True)`), our base force sits at the weight (453-465 N),"
        " but the press unloads the base instead of adding to it: [paper-deviations.md]"
        "(paper-deviations.md#the-papers-base-force-and-gravity)."
    )
