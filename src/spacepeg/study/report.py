"""What the study concludes, as a value: the claims table (`Claim`) and the `StudyReport`,
with its tables in Markdown and the labels the pages and figures share."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._io import strict_json
from .arms import PLANT_ARMS
from .statistics import VERDICT_RULE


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
        from ..predictors import INDICES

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
        from ..predictors import INDICES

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


PREDICTED = {
    "transition_peak": "transition window peak [N]",
    "transition_peak_instant": "instant transition window peak [N]",
    "sudden_change": "sudden change (window) [N]",
    "transition_base_force": "transition base force [N]",
}
"""The measured quantities each index is ranked against (per design: the mean over its hole
offsets). The sudden change is the transition peak - F_d run by run, so its ranks, and its
rho, are the transition peak's: the column is kept as the paper's own figure."""


READING_LABEL = {
    "hold": 'the paper\'s reading, "hold": F_d kept through the transition, the insertion '
    "straight on from the measured tip",
    "release": 'the engineered reading, "release": F_d released over 0.2 s as the hole is '
    "found, the insertion from the plate surface",
}
"""How each reading of the transition is named on the pages."""


def _suffix(reading: str) -> str:
    """The figures' file-name suffix of a reading: none for the paper's."""
    return "" if reading == "hold" else f"-{reading}"


def _cell(value: object, digits: int = 1) -> str:
    """A figure of a table cell, or "n/a"."""
    return "n/a" if value is None else f"{float(value):.{digits}f}"  # type: ignore[arg-type]
