"""Robustness campaigns: the experiments over many seeded hole offsets and model errors.

Each run is fully determined by its (experiment, seed) pair — the hole offset, the controller
model's 5 % errors and the critic's weights are drawn from the seed alone — so a campaign gives
the same numbers on any number of worker processes.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from .errors import ConfigurationError
from .experiments import (
    EXPERIMENTS,
    ExperimentMetrics,
    metric_header,
    paper_optimum,
    run_experiment,
)
from .optimize import StiffnessOptimum

__all__ = ["CampaignResult", "CampaignRun", "plot_campaign", "run_campaign"]

METRICS = [f.name for f in fields(ExperimentMetrics) if f.name != "inserted"]


@dataclass(frozen=True)
class CampaignRun:
    """One run of a campaign.

    Attributes:
        experiment: 1, 2, 3, or "3-no-compensation" for the ablation.
        seed: the run's seed. hole_offset: the true hole offset [m], (2,).
        metrics: its `ExperimentMetrics`.
    """

    experiment: str
    seed: int
    hole_offset: tuple[float, float]
    metrics: ExperimentMetrics


@dataclass(frozen=True)
class CampaignResult:
    """All runs of a campaign and their statistics.

    Attributes:
        runs: every `CampaignRun`, ordered by experiment then seed.
        optimum: the posture and gains used by experiments 2 and 3.
    """

    runs: tuple[CampaignRun, ...]
    optimum: StiffnessOptimum

    def experiments(self) -> list[str]:
        """The experiment labels present, in order."""
        return list(dict.fromkeys(r.experiment for r in self.runs))

    def values(self, experiment: str, metric: str) -> np.ndarray:
        """One metric over the seeds of one experiment."""
        return np.array(
            [getattr(r.metrics, metric) for r in self.runs if r.experiment == experiment], float
        )

    def summary(self) -> dict:
        """Per experiment: each metric's mean, std, median, min, max over the runs where it is
        defined (NaN-aware; std needs two) and the inserted share."""
        out = {}
        for e in self.experiments():
            stats = {}
            for m in METRICS:
                v = self.values(e, m)
                ok = v[np.isfinite(v)]
                stats[m] = {
                    "mean": float(ok.mean()) if ok.size else None,
                    "std": float(ok.std(ddof=1)) if ok.size > 1 else None,
                    "median": float(np.median(ok)) if ok.size else None,
                    "min": float(ok.min()) if ok.size else None,
                    "max": float(ok.max()) if ok.size else None,
                    "n": int(ok.size),
                }
            stats["inserted"] = float(np.mean(self.values(e, "inserted")))
            out[e] = stats
        return out

    def as_json(self) -> dict:
        """The runs and the summary, JSON-ready."""
        return {
            "summary": self.summary(),
            "runs": [
                {"experiment": r.experiment, "seed": r.seed,
                 "hole_offset_mm": [1e3 * x for x in r.hole_offset], **r.metrics.as_json()}
                for r in self.runs
            ],
        }  # fmt: skip

    def markdown(self) -> str:
        """Mean ± standard deviation (median) of each metric per experiment, as Markdown.

        Headers carry the metric's label and unit (`experiments.METRICS`); a metric defined in
        one run only shows its value without a spread, one defined in none "n/a".
        """
        summary = self.summary()
        head = "| experiment | " + " | ".join(metric_header(m) for m in METRICS) + " | inserted |"
        lines = [head, "|" + "---|" * (len(METRICS) + 2)]
        for e, stats in summary.items():
            cells = []
            for m in METRICS:
                s = stats[m]
                if s["mean"] is None:
                    cells.append("n/a")
                elif s["std"] is None:
                    cells.append(f"{s['mean']:.2f} (n = 1)")
                else:
                    cells.append(f"{s['mean']:.2f} ± {s['std']:.2f} ({s['median']:.2f})")
            lines.append(f"| {e} | " + " | ".join(cells) + f" | {100 * stats['inserted']:.0f}% |")
        lines += ["", "Cells: mean ± standard deviation (median) over the seeds where defined."]
        return "\n".join(lines)


def _one(job) -> CampaignRun:
    experiment, seed, optimum = job
    n, compensation = (3, False) if experiment == "3-no-compensation" else (int(experiment), True)
    r = run_experiment(n, seed=seed, optimum=optimum, compensation=compensation)
    return CampaignRun(
        str(experiment), int(seed), tuple(float(x) for x in r.hole_offset), r.metrics
    )


def run_campaign(
    seeds=range(20),
    experiments=(1, 2, 3),
    *,
    ablation: bool = False,
    workers: int = 1,
    optimum: StiffnessOptimum | None = None,
    progress: bool = True,
) -> CampaignResult:
    """Run the experiments for every seed.

    Args:
        seeds: the seeds (each draws its hole offset and model errors), non-negative ints.
        experiments: any of 1, 2, 3.
        ablation: also run experiment 3 without compensation ("3-no-compensation").
        workers: processes to use (1: in this process). The results do not depend on it.
        optimum: posture and gains of experiments 2 and 3 (default: `paper_optimum()`).
        progress: a tqdm bar over the runs.
    """
    seeds = [int(s) for s in seeds]
    if not seeds or any(s < 0 for s in seeds):
        raise ConfigurationError(f"seeds {seeds} must be a non-empty list of integers >= 0")
    bad = [e for e in experiments if e not in EXPERIMENTS]
    if bad:
        raise ConfigurationError(f"experiments {bad} are unknown; expected 1, 2 or 3")
    if int(workers) < 1:
        raise ConfigurationError(f"workers = {workers} must be >= 1")
    optimum = optimum if optimum is not None else paper_optimum()
    labels = [str(e) for e in experiments] + (["3-no-compensation"] if ablation else [])
    jobs = [(e, s, optimum) for e in labels for s in seeds]
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(jobs), desc="campaign", unit="run")
    runs = []
    if workers == 1:
        for job in jobs:
            runs.append(_one(job))
            if bar is not None:
                bar.update(1)
    else:
        with ProcessPoolExecutor(max_workers=int(workers)) as pool:
            for run in pool.map(_one, jobs):
                runs.append(run)
                if bar is not None:
                    bar.update(1)
    if bar is not None:
        bar.close()
    return CampaignResult(tuple(runs), optimum)


def plot_campaign(result: CampaignResult, path: str | Path) -> Path:
    """Box plots of the sudden change and the base force peak per experiment (PNG, atomic)."""
    from ._io import atomic_savefig, new_figure

    labels = result.experiments()
    fig = new_figure((10, 3.4))
    axes = fig.subplots(1, 3)
    for ax, metric, unit in zip(
        axes,
        ("sudden_change", "peak_base_force", "force_rms_error_search"),
        ("N", "N", "N"),
        strict=True,
    ):
        data = [v[np.isfinite(v)] for v in (result.values(e, metric) for e in labels)]
        ax.boxplot(data, tick_labels=[e.replace("-no-compensation", "\nno comp.") for e in labels])
        ax.set(title=metric.replace("_", " "), ylabel=f"[{unit}]", xlabel="experiment")
    n = len({r.seed for r in result.runs})
    fig.suptitle(f"{n} seeded hole offsets and model errors")
    return atomic_savefig(fig, path)


def default_workers() -> int:
    """Worker processes to use by default: the CPUs this process may run on."""
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1)
