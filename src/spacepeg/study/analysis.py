"""The study's analysis: from its Parquet rows (pandas) to a `StudyReport`, under one reading
of the transition (`analyse`) or every reading the rows hold (`analyse_readings`).

`analyse` needs only the rows, so `spacepeg study --report` rebuilds every table from the
committed data.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .. import paper
from ..errors import ConfigurationError
from ..plant.registry import REGISTRY
from ..task import TRANSITIONS
from .arms import (
    ARMS,
    COMPARISONS,
    FLEXIBLE_SUFFIX,
    FORCE_DESIRED,
    PLANT_ARMS,
    SENSITIVITY_ARMS,
    _arm,
    _optimum,
)
from .report import PREDICTED, Claim, StudyReport, _ci, _pct
from .statistics import (
    _interval,
    _level_verdict,
    _worse,
    paired_comparison,
    rank_correlation,
    verdict,
)

if TYPE_CHECKING:
    import pandas as pd

    from ..campaign import CampaignResult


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


def _optimum_table(optima: Mapping[str, Any] | None = None) -> dict:
    """Every index (`predictors.INDICES`, rigid joints) of the fixed designs, the paper's
    optimum and the optimiser's under each index of `scenarios.OPTIMA` (the paper's PSO
    settings, seed 0; `optima` gives those the study ran): name -> indices and "kc"."""
    from ..predictors import design_indices
    from ..scenarios import OPTIMA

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


def _predictors(frame: pd.DataFrame, seed: int, resamples: int) -> dict:
    """What predicts the transition peak: per plant ("rigid", "flexible"), the Spearman rho
    [95 % CI] of each index of `predictors.INDICES` against each `PREDICTED` quantity over the
    designs (each design's index against its mean over the offsets), and the per-design
    table."""
    from ..predictors import INDICES

    out: dict = {}
    for p, joints in enumerate(REGISTRY["joints"].names):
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
    from ..critic_fits import TERM_COLUMNS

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
