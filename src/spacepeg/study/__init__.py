"""The study: each of the paper's claims settled with paired, seeded confidence intervals.

Built on the campaign (`campaign.run_specs`): every arm runs over the same seeds, so each
seed's hole offset, model errors and critic weights are shared by all arms and every
comparison is paired. One module per step, in the order a study runs:

* `study.arms`: the arms (`ARMS`, `PLANT_ARMS`), the comparisons between them, the seeded
  stiffness designs of the flexibility hypothesis and `study_specs`, every run of the study;
* `study.statistics`: paired mean and median differences with percentile-bootstrap 95 %
  intervals (seeded), the share of seeds improved, the reduction of the mean against the
  reference, Spearman's rank correlation, and the verdict rule (`VERDICT_RULE`);
* `study.analysis`: the Parquet rows (pandas) to a `StudyReport` (`analyse`): the claims, the
  flexibility hypothesis under both readings of Eq. (19) (`stiffness.task_flexibility`), what
  predicts the transition peak, the plant arms and experiment 3's controller terms;
* `study.report`: the `StudyReport` and `Claim` values and their Markdown tables;
* `study.plots`: the figures; `study.pages`: claims.md and docs/results.md;
* `study.run`: `run_study` (the runs on dask, then every output) and `write_report`;
  `study.run_info`: what study-run.json records (the command, machine, versions and optima).

`analyse` needs only the Parquet rows, so `spacepeg study --report` rebuilds every table from
the committed data.
"""

from .analysis import analyse, analyse_readings, transition_columns, window_reading
from .arms import (
    ARMS,
    COMPARISONS,
    FLEXIBLE_SUFFIX,
    FORCE_DESIRED,
    IMPACT_INDEX,
    LOSSY_RESTITUTION,
    PLANT_ARMS,
    SENSITIVITY_ARMS,
    StudyArm,
    StudySize,
    flexibility_designs,
    study_designs,
    study_specs,
)
from .pages import claims_by_reading_markdown, results_markdown
from .plots import plot_comparisons, plot_flexibility, plot_predictors
from .report import PREDICTED, READING_LABEL, Claim, StudyReport
from .run import run_study, write_report
from .run_info import STUDY_PACKAGES, environment_versions, load_run_info, run_optima
from .statistics import VERDICT_RULE, PairedComparison, paired_comparison, rank_correlation, verdict

__all__ = [
    "ARMS",
    "COMPARISONS",
    "FLEXIBLE_SUFFIX",
    "FORCE_DESIRED",
    "IMPACT_INDEX",
    "LOSSY_RESTITUTION",
    "PLANT_ARMS",
    "PREDICTED",
    "READING_LABEL",
    "SENSITIVITY_ARMS",
    "STUDY_PACKAGES",
    "VERDICT_RULE",
    "Claim",
    "PairedComparison",
    "StudyArm",
    "StudyReport",
    "StudySize",
    "analyse",
    "analyse_readings",
    "claims_by_reading_markdown",
    "environment_versions",
    "flexibility_designs",
    "load_run_info",
    "paired_comparison",
    "plot_comparisons",
    "plot_flexibility",
    "plot_predictors",
    "rank_correlation",
    "results_markdown",
    "run_optima",
    "run_study",
    "study_designs",
    "study_specs",
    "transition_columns",
    "verdict",
    "window_reading",
    "write_report",
]
