"""Running the study: every run on dask (`run_study`), then its outputs: DIR/study.parquet,
study-run.json, claims.md, study.json and the figures; `write_report` regenerates them, and
docs/results.md, from the rows."""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .._io import strict_json
from .._validate import no_other_keywords, take_fields
from ..campaign import CampaignOptions, compact, load_campaign, run_specs
from ..errors import ConfigurationError
from .analysis import analyse_readings
from .arms import ARMS, PLANT_ARMS, StudySize, study_specs
from .pages import _claims_document, results_markdown
from .plots import plot_comparisons, plot_flexibility, plot_predictors
from .report import StudyReport, _suffix
from .run_info import _cpus, environment_versions, load_run_info, run_optima


# --------------------------------------------------------------------------- the study
def run_study(
    out: str | Path = "study",
    size: StudySize | None = None,
    *,
    options: CampaignOptions | None = None,
    resamples: int = 2000,
    command: str | None = None,
    optima: Mapping[str, Any] | None = None,
    **shorthands: Any,
) -> StudyReport:
    """Run the study and write DIR/study.parquet, claims.md, study.json and the figures.

    Args:
        out: the output folder DIR.
        size: the seeds per arm, designs, offsets and the sensitivity and plant arms' seeds
            (`StudySize`; None: its defaults, the study's).
        options: the cluster, `resume` and `progress`, as `campaign.run_specs`'s
            (`campaign.CampaignOptions`). A resumed study adds its wall time to the one
            study-run.json recorded before.
        resamples: bootstrap resamples.
        command: the command line to record in study-run.json.
        optima: index -> the optimum to run at (``q`` [rad], ``kc`` [N m/rad]) instead of
            `scenarios.index_optimum`'s (seed 0), for each index of `scenarios.OPTIMA` given.
        **shorthands: fields of `StudySize` (seeds, designs, offsets, epsilon_seeds,
            plant_seeds) and of `campaign.CampaignOptions` (client, workers, scheduler,
            resume, progress, on_run), replacing those of `size` and `options`:
            ``run_study(seeds=4, workers=2)``.
    """
    from .._io import atomic_write_json
    from ..scenarios import OPTIMA, index_optimum

    if size is not None and not isinstance(size, StudySize):
        raise ConfigurationError(f"size = {size!r}; expected a StudySize or None")
    size = take_fields(StudySize() if size is None else size, shorthands)
    opts = CampaignOptions.of(options, shorthands)
    no_other_keywords("run_study", shorthands, StudySize, CampaignOptions)
    seeds, designs, offsets = size.seeds, size.designs, size.offsets
    epsilon_seeds, plant_seeds, resume = size.epsilon_seeds, size.plant_seeds, opts.resume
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
        result = run_specs(specs, folder / "study.parquet", options=opts)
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
