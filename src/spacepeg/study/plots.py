"""The study's figures: the flexibility hypothesis, what predicts the transition peak, and the
paired comparisons (PNG, written atomically)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .arms import FORCE_DESIRED
from .report import _INDEX_LABEL, _ROLE_LABEL, StudyReport


# --------------------------------------------------------------------------- figures
def plot_flexibility(report: StudyReport, path: str | Path, reading: str | None = None) -> Path:
    """The transition peak against the task flexibility under both readings of Eq. (19) (PNG,
    atomic); `reading`, the transition's reading the report is of, goes in the title."""
    from .._io import atomic_savefig, new_figure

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
    from .._io import atomic_savefig, new_figure
    from ..predictors import INDICES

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
    from .._io import atomic_savefig, new_figure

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
