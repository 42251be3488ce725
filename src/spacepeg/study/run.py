"""Running the study: every run on dask (`run_study`), then its outputs: DIR/study.parquet,
study-run.json, claims.md, study.json and the figures; `write_report` regenerates them, and
docs/results.md, from the rows."""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._io import strict_json
from ..campaign import compact, load_campaign, run_specs
from .analysis import analyse_readings
from .arms import ARMS, PLANT_ARMS, study_specs
from .pages import _claims_document, results_markdown
from .plots import plot_comparisons, plot_flexibility, plot_predictors
from .report import StudyReport, _suffix
from .run_info import _cpus, environment_versions, load_run_info, run_optima

if TYPE_CHECKING:
    from distributed import Client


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
    from .._io import atomic_write_json
    from ..scenarios import OPTIMA, index_optimum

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


def _write_outputs(folder: Path, reports: dict[str, StudyReport], run: dict | None) -> None:
    from .._io import atomic_write_json, atomic_write_text

    atomic_write_text(folder / "claims.md", _claims_document(reports, run))
    atomic_write_json(folder / "study.json", {r: rep.as_json() for r, rep in reports.items()})
    for reading, report in reports.items():
        plot_flexibility(report, folder / f"flexibility{_suffix(reading)}.png", reading)
        plot_comparisons(report, folder / f"comparisons{_suffix(reading)}.png", reading)
        if report.predictors:
            plot_predictors(report, folder / f"predictors{_suffix(reading)}.png", reading)


def write_report(folder: str | Path, results_path: str | Path = "docs/results.md") -> Path:
    """Regenerate DIR/claims.md, DIR/study.json, the figures and `results_path` from the rows."""
    from .._io import atomic_write_text

    folder = Path(folder)
    run = load_run_info(folder)
    reports = analyse_readings(load_campaign(folder / "study.parquet"), optima=run_optima(run))
    _write_outputs(folder, reports, run)
    return atomic_write_text(results_path, results_markdown(folder, results_path, reports=reports))
