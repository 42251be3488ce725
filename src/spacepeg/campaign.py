"""Robustness campaigns on dask.distributed, their results streamed to a Parquet dataset.

Each run is fully determined by its `RunSpec` — the hole offset, the controller model's 5 %
errors and the critic's weights are drawn from the seed alone — so a campaign gives the same
numbers on any number of workers, local or remote.

One task per (experiment, seed) goes to a dask cluster: by default a local cluster of worker
processes bound to 127.0.0.1 (no dashboard), or an existing one given by its scheduler address
(``scheduler=`` or the ``SPACEPEG_SCHEDULER`` variable). Finished runs are written as they
arrive, a batch at a time, as Parquet part files of a dataset folder (``<out>.parquet/``). Each
part is written to a hidden temporary file and renamed into place, and readers skip hidden
files, so a campaign killed at any point leaves only whole rows behind, and ``resume=True``
runs only the (experiment, seed) pairs that are missing.

A row's controller terms and the critic's fits are computed by `critic_fits`; the campaign's
figure is drawn by `campaign_plots` (both re-exported here).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import logging
import os
import time
import uuid
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numpy.typing import ArrayLike

from ._validate import no_other_keywords, take_fields
from .campaign_plots import plot_campaign
from .critic_fits import TERM_COLUMNS, controller_terms
from .errors import ConfigurationError, SpacepegError
from .experiment_setup import ExperimentSetup
from .experiments import EVENT_FIELDS, EXPERIMENTS, ExperimentMetrics
from .experiments import METRICS as METRIC_VOCABULARY

if TYPE_CHECKING:
    import pandas as pd
    import pyarrow as pa
    from distributed import Client, LocalCluster

    from .contact import Environment
    from .model import Arm
    from .optimize import StiffnessOptimum

__all__ = [
    "CAMPAIGN_COLUMNS",
    "CONNECT_TIMEOUT",
    "METRIC_COLUMNS",
    "NAMED_METRICS",
    "PROBE_TIMEOUT",
    "RESTITUTION_SPEED",
    "CampaignOptions",
    "CampaignResult",
    "RunSpec",
    "campaign_specs",
    "cluster_description",
    "compact",
    "connect",
    "load_campaign",
    "local_cluster",
    "metric_unit",
    "plot_campaign",
    "probe_scheduler",
    "restitution_environment",
    "run_campaign",
    "run_specs",
    "scheduler_address",
]

CONNECT_TIMEOUT = "5s"
"""How long to wait for an existing scheduler before giving up (a scheduler on the network
answers in milliseconds; an address that does not answer fails in this time, before any
output folder or progress bar is made)."""

PROBE_TIMEOUT = 2.5
"""The bound on `probe_scheduler`'s whole exchange [s]: a command given a wrong address fails
within it (a scheduler on the network answers in milliseconds)."""

SCHEDULER_VARIABLE = "SPACEPEG_SCHEDULER"
"""The environment variable naming an existing dask scheduler (e.g. tcp://10.0.0.5:8786)."""

METRIC_COLUMNS = [f.name for f in fields(ExperimentMetrics)]
NAMED_METRICS = [
    f.name for f in fields(ExperimentMetrics) if str(f.type) in ("str", "<class 'str'>")
]
"""The metrics that are names, not numbers (`outcome`): summarised as counts per name."""
"""Every `ExperimentMetrics` field: one Parquet column each, whatever fields it grows."""


def metric_unit(name: str) -> str:
    """The unit of a metric column for table headers: its unit in `experiments.METRIC_COLUMNS`, or
    "share" for a yes/no (summarised as the share of runs) and "count" for an integer."""
    kinds = {f.name: str(f.type) for f in fields(ExperimentMetrics)}
    if kinds.get(name) == "bool":
        return "share"
    if kinds.get(name) == "int":
        return "count"
    return METRIC_VOCABULARY[name].unit


# --------------------------------------------------------------------------- one run
@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign: its label and its whole set-up.

    Attributes:
        label: the experiment label of the row ("1", "2", "3", "3-no-compensation", or a
            study arm such as "2-at-q_ini1").
        setup: the `ExperimentSetup` the run runs (its seed draws the hole offset unless
            given, the model errors and the critic's weights). A campaign's restitution is an
            environment of `restitution_environment`.
    """

    label: str
    setup: ExperimentSetup

    def __post_init__(self) -> None:
        if not isinstance(self.setup, ExperimentSetup):
            raise ConfigurationError(f"setup = {self.setup!r}; expected an ExperimentSetup")

    @property
    def seed(self) -> int:
        """The set-up's seed."""
        return self.setup.seed

    @property
    def experiment(self) -> int:
        """The set-up's controller: 1 (observer impedance), 2 (impedance), 3 (sliding mode)."""
        return self.setup.experiment

    @property
    def design(self) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
        """The set-up's design (q0 [rad], kc [N m/rad]) as tuples, or None."""
        return cast(tuple[tuple[float, ...], tuple[float, ...]] | None, self.setup.design)

    @property
    def transition(self) -> str:
        """The set-up's reading of the transition ("hold" or "release")."""
        return self.setup.transition

    def parameters(self) -> dict:
        """The run's parameters apart from its label and seed (what `params_hash` covers).

        Always the eight keys a run has had from the start, in their words: experiment,
        compensation, design, hole_offset and base (the set-up's fields); epsilon, the sliding
        mode's boundary layer [m/s] (None without a sliding mode); transition, the task's
        reading; restitution [-], that of an environment of `restitution_environment` (None
        without an environment). Anything else enters only where it differs from its default,
        under the set-up field's name, JSON-ready: another sliding mode than one of its
        epsilon alone ("sliding_mode"), another task than one of its reading alone ("task"),
        another environment ("environment", its restitution then None), and every other field
        of `ExperimentSetup.changes` (e.g. "spacecraft", "substep_factor"). So a run that
        could be written before has the same dict, and the same `params_hash`, as it had.
        """
        s = self.setup
        out: dict[str, Any] = {
            "experiment": s.experiment, "compensation": s.compensation, "design": s.design,
            "epsilon": None, "hole_offset": s.hole_offset, "base": s.base,
            "transition": s.transition, "restitution": None,
        }  # fmt: skip
        changed = s.changes()
        if s.sliding_mode is not None:
            out["epsilon"] = s.sliding_mode.epsilon
            if s.sliding_mode != _epsilon_only(s.sliding_mode.epsilon):
                out["sliding_mode"] = changed["sliding_mode"]
        if s.task is not None and not _same(s.task, _reading_only(s.task.transition)):
            out["task"] = changed["task"]
        if s.environment is not None:
            if s.environment == restitution_environment(s.environment.restitution):
                out["restitution"] = s.environment.restitution
            else:
                out["environment"] = changed["environment"]
        covered = {"seed", "hole_offset", "design", "compensation", "base", "sliding_mode",
                   "task", "environment"}  # fmt: skip
        out.update((k, v) for k, v in changed.items() if k not in covered | {"target"})
        # the target where it is not the world's, the only one runs had before it was a field
        # (a floating base's default is the bus: its runs hash anew)
        if s.target_name != "world":  # a free target body: its mass properties
            out["target"] = changed["target"] if s.target_name == "body" else s.target_name
        return out


RESTITUTION_SPEED = 0.01
"""The approach speed [m/s] at which a run's restitution (`restitution_environment`) is the
contact's: the assembly's own speeds (1-30 mm/s), not the 1 m/s of the default's reference."""


@functools.lru_cache(maxsize=64)
def restitution_environment(restitution: float) -> Environment:
    """The default environment with the coefficient of restitution `restitution` [-] at
    RESTITUTION_SPEED: a run's restitution, which `RunSpec.parameters` reads back as
    "restitution" (docs/environment.md)."""
    from .contact import Environment

    return Environment(restitution=restitution, restitution_speed=RESTITUTION_SPEED)


@functools.lru_cache(maxsize=64)
def _epsilon_only(epsilon: float) -> object:
    from .control import SlidingModeParams

    return SlidingModeParams(epsilon=epsilon)


@functools.lru_cache(maxsize=8)
def _reading_only(transition: str) -> object:
    from .task import TaskSettings

    return TaskSettings(transition=transition)


def _same(a: object, b: object) -> bool:
    """Two settings objects of one kind with the same field values (arrays by value)."""
    if type(a) is not type(b):
        return False
    for f in fields(a):  # type: ignore[arg-type]
        x, y = getattr(a, f.name), getattr(b, f.name)
        if not (np.array_equal(x, y) if isinstance(x, np.ndarray) else x == y):
            return False
    return True


def _paper_constants() -> dict:
    from . import paper

    return {
        "smc": paper.SMC, "critic": dict(paper.CRITIC), "pso": paper.PSO,
        "kc_bounds": list(paper.KC_BOUNDS), "model_error": paper.MODEL_ERROR,
        "x_dst_uncertainty": paper.X_DST_UNCERTAINTY, "sensor_range": paper.SENSOR_RANGE,
    }  # fmt: skip


def params_hash(spec: RunSpec) -> str:
    """16 hex digits of SHA-256 over the run's parameters (`RunSpec.parameters`), the paper's
    constants and the version."""
    return _hash_of(spec.parameters())


def _hash_of(parameters: dict) -> str:
    """`params_hash` of a run's `RunSpec.parameters`."""
    # the seed and label are not hashed: one computation per arm of a campaign
    return _arm_hash(json.dumps(parameters, sort_keys=True, default=float))


@functools.lru_cache(maxsize=1024)
def _arm_hash(run: str) -> str:
    """`params_hash` of the parameters given as JSON text."""
    from . import __version__

    text = json.dumps(
        {"run": json.loads(run), "paper": _paper_constants(), "version": __version__},
        sort_keys=True,
        default=float,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _schema() -> pa.Schema:
    import pyarrow as pa

    kinds = {"bool": pa.bool_(), "int": pa.int64(), "str": pa.string()}
    metric_fields = [
        pa.field(f.name, kinds.get(str(f.type), pa.float64())) for f in fields(ExperimentMetrics)
    ]
    return pa.schema(
        [
            pa.field("experiment", pa.string()),
            pa.field("seed", pa.int64()),
            pa.field("hole_offset_x", pa.float64()),
            pa.field("hole_offset_y", pa.float64()),
            pa.field("hole_offset_z", pa.float64()),
            *metric_fields,
            pa.field("base", pa.string()),
            pa.field("transition", pa.string()),
            pa.field("restitution", pa.float64()),
            pa.field("controller", pa.int64()),
            pa.field("compensation", pa.bool_()),
            pa.field("epsilon", pa.float64()),
            pa.field("flexibility_radius", pa.float64()),
            pa.field("flexibility_axial", pa.float64()),
            *[pa.field(name, pa.float64()) for name in INDEX_COLUMNS],
            *[pa.field(name, pa.string()) for name in PLANT_COLUMNS],
            *[pa.field(name, pa.float64()) for name in TERM_COLUMNS],
            pa.field("version", pa.string()),
            pa.field("params_hash", pa.string()),
            pa.field("wall_time", pa.float64()),
            pa.field("error", pa.string()),
        ]
    )


INDEX_COLUMNS = (
    "effective_mass",
    "apparent_stiffness",
    "apparent_damping",
    "approach_speed",
    "predicted_peak",
)
"""The design's impact indices beyond its flexibility (`predictors.design_indices` on the run's
plant): effective mass [kg], apparent stiffness [N/m] and damping [N s/m] along the tool axis,
the closed loop's approach speed [m/s] and the predicted Hertz first peak [N]."""

PLANT_COLUMNS = ("joints", "target", "attitude")
"""The plant a run ran on beside its base: joints ("rigid", "flexible"), target ("world",
"bus", "body") and attitude ("none", "wheels": an `AttitudeControl`)."""

_LATER_COLUMNS = {**dict.fromkeys(INDEX_COLUMNS, None), "joints": "rigid", "target": "world",
                  "attitude": "none"}  # fmt: skip
"""Columns added after data was first written, with the value an older row had (None: not
computed then, NaN): a part without them still reads, and a study resumes on it."""

CAMPAIGN_COLUMNS = tuple(_schema().names)
"""The Parquet columns, in order: experiment, seed, hole_offset_x/y/z [m], every
`ExperimentMetrics` field, base, transition, restitution [-] (NaN: the default), controller,
compensation, epsilon [m/s], the design's flexibility under both readings [m/N],
`INDEX_COLUMNS`, `PLANT_COLUMNS`, `TERM_COLUMNS`, version, params_hash, wall_time [s] and
error (empty unless the run raised)."""


@functools.cache
def _arm() -> Arm:
    from .model import Arm

    return Arm.paper()


def _indices(
    q0: ArrayLike, kc: ArrayLike, setup: ExperimentSetup, arm: Arm | None = None
) -> dict[str, float]:
    """The design's indices (`predictors.design_indices`: the flexibility under both readings
    [m/N] and `INDEX_COLUMNS`) on the set-up's joints (their K_T where a part gives one), of
    `arm` (None: the paper's) (cached per design: a campaign runs each design over many
    seeds)."""
    key = tuple(float(x) for x in np.ravel(q0)), tuple(float(x) for x in np.ravel(kc))
    joints = setup.joints_name
    given = {} if isinstance(setup.joints, str) else setup.joints.parameters()
    stiffness = given.get("stiffness")
    torsional = (
        None
        if stiffness is None
        else tuple(np.broadcast_to(np.asarray(stiffness, float), (len(key[0]),)).tolist())
    )
    if arm is None:
        return _design_indices(*key, joints, None, torsional)
    from .model import arm_identity

    name = json.dumps(arm_identity(arm), sort_keys=True)
    _ARMS.setdefault(name, arm)
    return _design_indices(*key, joints, name, torsional)


_ARMS: dict[str, Arm] = {}
"""The arms of a worker's runs by their identity's JSON (`_indices`)."""


@functools.lru_cache(maxsize=1024)
def _design_indices(
    q0: tuple[float, ...],
    kc: tuple[float, ...],
    joints: str,
    arm: str | None = None,
    torsional: tuple[float, ...] | None = None,
) -> dict[str, float]:
    from .predictors import design_indices
    from .stiffness import DEFAULT_TORSIONAL

    model = _arm() if arm is None else _ARMS[arm]
    return design_indices(
        model,
        np.asarray(q0, float),
        np.asarray(kc, float),
        joints=joints,
        torsional=DEFAULT_TORSIONAL if torsional is None else np.asarray(torsional, float),
    )


def _plant_columns(setup: ExperimentSetup) -> dict[str, str]:
    """`PLANT_COLUMNS` of a run's set-up."""
    return {
        "joints": setup.joints_name,
        "target": setup.target_name,
        "attitude": "none" if setup.attitude_control is None else "wheels",
    }


def _execute(spec: RunSpec) -> dict:
    """Run one spec (in a dask worker) and return its Parquet row."""
    from . import __version__
    from .experiments import run_experiment

    start = time.perf_counter()
    row: dict = {"experiment": spec.label, "seed": int(spec.seed)}
    p = spec.parameters()
    error = ""
    try:
        r = run_experiment(spec.setup)
        metrics = asdict(r.metrics)
        offset = [float(x) for x in r.hole_offset]
        terms = controller_terms(r, p["epsilon"])
        index = _indices(r.q0, r.kc, spec.setup, spec.setup.arm)
    except SpacepegError as exc:  # a diverged run is a result too: NaN metrics and the reason
        error = f"{type(exc).__name__}: {exc}"
        kinds = {f.name: str(f.type) for f in fields(ExperimentMetrics)}
        fill = {"bool": False, "int": -1, "str": "error"}
        metrics = {k: fill.get(t, float("nan")) for k, t in kinds.items()}
        hole = spec.setup.hole_offset
        given = hole is not None and not isinstance(hole, str)
        offset = list(cast(tuple[float, ...], hole)) if given else [np.nan] * 3
        offset += [0.0] * (3 - len(offset))
        terms = dict.fromkeys(TERM_COLUMNS, float("nan"))
        index = (
            _indices(*spec.design, spec.setup, spec.setup.arm)
            if spec.design is not None
            else dict.fromkeys(("flexibility_radius", "flexibility_axial", *INDEX_COLUMNS), np.nan)
        )
    row.update(hole_offset_x=offset[0], hole_offset_y=offset[1], hole_offset_z=offset[2],
               **metrics)  # fmt: skip
    row.update(
        base=p["base"], transition=p["transition"],
        restitution=float("nan") if p["restitution"] is None else float(p["restitution"]),
        controller=int(p["experiment"]),
        compensation=bool(p["compensation"]) and p["experiment"] == 3,
        epsilon=float("nan") if p["epsilon"] is None else float(p["epsilon"]),
        **{k: float(index[k]) for k in ("flexibility_radius", "flexibility_axial", *INDEX_COLUMNS)},
        **_plant_columns(spec.setup), **terms,
        version=__version__, params_hash=_hash_of(p),
        wall_time=time.perf_counter() - start, error=error,
    )  # fmt: skip
    return row


@dataclass(frozen=True)
class _Row:
    """A run's Parquet row on its way from a worker to the client. Dask serialises a dict value
    by value (one pickle and one message frame each, some 40 per row: 0.7 ms of the worker's
    event loop per run); wrapped, the row travels as one pickle (0.06 ms)."""

    values: dict


def _run_row(spec: RunSpec) -> _Row:
    """The dask task of one run: `_execute`, its row wrapped for the trip."""
    return _Row(_execute(spec))


# --------------------------------------------------------------------------- storage
def _dataset(path: str | Path) -> Path:
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ConfigurationError(f"campaign path {path} is a file; expected a dataset folder")
    return path


def _read_table(path: Path, *, strict: bool = True) -> pa.Table:
    """The dataset's rows. strict: every part has today's columns (needed to add rows to it);
    else a part written before some metric existed reads with that column null (NaN)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    parts = sorted(p for p in path.glob("*.parquet") if not p.name.startswith((".", "_")))
    schema = _schema()
    if not parts:
        return schema.empty_table()
    tables = []
    for part in parts:
        table = _older_meanings(pq.read_table(part))
        if not table.schema.equals(schema, check_metadata=False):
            extra = set(table.schema.names) - set(schema.names)
            missing = set(schema.names) - set(table.schema.names)
            if extra or (strict and not missing <= set(_LATER_COLUMNS)):
                raise ConfigurationError(
                    f"{part} has columns {table.schema.names}; expected {schema.names} (written "
                    "by another version of spacepeg: use a new output folder)"
                )
            columns = [
                table[f.name] if f.name in table.schema.names else _filled(f, len(table))
                for f in schema
            ]
            table = pa.Table.from_arrays(columns, schema=schema)
        tables.append(table)
    return pa.concat_tables(tables)


def _older_meanings(table: pa.Table) -> pa.Table:
    """A part written before the transition peak became the first impact, read today
    (`experiments.EVENT_FIELDS`): its transition_peak and transition_peak_instant, the
    window's maxima, become transition_window_peak and transition_window_peak_instant, and the
    event's columns (sudden_change too: it was the window's maximum - F_d) read null. A part
    written since passes unchanged."""
    import pyarrow as pa

    names = table.schema.names
    if "transition_window_peak" in names or "transition_peak" not in names:
        return table
    for old, new in (("transition_peak", "transition_window_peak"),
                     ("transition_peak_instant", "transition_window_peak_instant")):  # fmt: skip
        if old in names:
            table = table.append_column(new, table[old])
    for name in EVENT_FIELDS:
        if name in names:
            i = table.schema.get_field_index(name)
            table = table.set_column(i, name, pa.nulls(len(table), pa.float64()))
    return table


def _filled(field: pa.Field, rows: int) -> pa.Array:
    """A column `field` a part lacks: its older rows' value (`_LATER_COLUMNS`), else null."""
    import pyarrow as pa

    value = _LATER_COLUMNS.get(field.name)
    if value is None:
        return pa.nulls(rows, field.type)
    return pa.array([value] * rows, field.type)


def _write_part(path: Path, rows: list[dict]) -> Path:
    """Write `rows` as one Parquet part of the dataset, atomically (hidden temp, rename)."""
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq

    from ._io import atomic_write_bytes

    buf = io.BytesIO()
    pq.write_table(pa.Table.from_pylist(rows, schema=_schema()), buf)
    name = f"part-{time.time_ns():020d}-{uuid.uuid4().hex[:8]}.parquet"
    return atomic_write_bytes(path / name, buf.getvalue())


def compact(path: str | Path) -> Path:
    """Rewrite a dataset folder as one part file (sorted rows), then remove the old parts.

    The new part is written atomically before any old one is removed: a kill in between leaves
    every row twice, and `load_campaign` keeps one of each (the rows are identical).
    """
    path = _dataset(path)
    old = sorted(p for p in path.glob("*.parquet") if not p.name.startswith((".", "_")))
    if len(old) <= 1:
        return path
    rows = _frame(_read_table(path)).to_dict("records")
    new = _write_part(path, rows)
    for part in old:
        if part != new:
            part.unlink()
    return path


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class CampaignResult:
    """The rows of a campaign's Parquet dataset, one per run.

    Attributes:
        frame: a pandas DataFrame, one row per (experiment, seed, transition), sorted by them;
            columns `CAMPAIGN_COLUMNS` (hole offsets [m], metrics [N] / [s], wall time [s]).
        path: the dataset folder it was read from (None if built in memory).
    """

    frame: pd.DataFrame
    path: Path | None = None

    def to_frame(self) -> pd.DataFrame:
        """A copy of the rows as a pandas DataFrame."""
        return self.frame.copy()

    def experiments(self) -> list[str]:
        """The experiment labels present, in order."""
        return list(dict.fromkeys(self.frame["experiment"]))

    def values(self, experiment: str, metric: str) -> np.ndarray:
        """One column over the seeds of one experiment, in seed order."""
        rows = self.frame[self.frame["experiment"] == experiment]
        if metric not in rows.columns:
            raise ConfigurationError(
                f"metric {metric!r} is unknown; expected one of {list(self.frame.columns)}"
            )
        return rows[metric].to_numpy(dtype=float)

    def summary(self) -> dict:
        """Per experiment: each metric's mean, std, median, min, max, n (finite values only)."""
        out = {}
        for e in self.experiments():
            stats: dict = {"runs": int((self.frame["experiment"] == e).sum())}
            for m in METRIC_COLUMNS:
                if m in NAMED_METRICS:  # counts per name, runs of older data left out
                    names = self.frame.loc[self.frame["experiment"] == e, m].dropna()
                    stats[m] = {str(k): int(c) for k, c in names.value_counts().items()}
                    continue
                v = self.values(e, m)
                ok = v[np.isfinite(v)]
                stats[m] = {
                    "unit": metric_unit(m),
                    "mean": float(ok.mean()) if ok.size else None,
                    "std": float(ok.std(ddof=1)) if ok.size > 1 else None,
                    "median": float(np.median(ok)) if ok.size else None,
                    "min": float(ok.min()) if ok.size else None,
                    "max": float(ok.max()) if ok.size else None,
                    "n": int(ok.size),
                }
            stats["failed"] = int((self.frame[self.frame["experiment"] == e]["error"] != "").sum())
            out[e] = stats
        return out

    def as_json(self) -> dict:
        """The summary, JSON-ready (derived from the rows)."""
        return {"runs": len(self.frame), "summary": self.summary()}

    def markdown(self, metrics: Sequence[str] | None = None) -> str:
        """Mean ± standard deviation (median) of each metric per experiment, units in headers.

        Args:
            metrics: the `METRIC_COLUMNS` to show, in order (None: all of them).

        Raises:
            ConfigurationError: a metric is not in `METRIC_COLUMNS`.
        """
        numbers = [m for m in METRIC_COLUMNS if m not in NAMED_METRICS]
        shown = list(numbers if metrics is None else metrics)
        unknown = [m for m in shown if m not in METRIC_COLUMNS]
        if unknown:
            raise ConfigurationError(
                f"metrics {unknown} are unknown; expected some of {', '.join(METRIC_COLUMNS)}"
            )
        summary = self.summary()
        head = " | ".join(f"{METRIC_VOCABULARY[m].label} [{metric_unit(m)}]" for m in shown)
        lines = [f"| experiment | runs | {head} |", "|" + "---|" * (len(shown) + 2)]
        for e, stats in summary.items():
            cells = []
            for m in shown:
                s = stats[m]
                if m in NAMED_METRICS:
                    cells.append(", ".join(f"{k} {c}" for k, c in s.items()) or "n/a")
                elif s["mean"] is None:
                    cells.append("n/a")
                elif metric_unit(m) == "share":
                    cells.append(f"{100 * s['mean']:.0f}%")
                elif s["std"] is None:  # one defined value: no spread to show
                    cells.append(f"{s['mean']:.2f} (n = 1)")
                else:
                    cells.append(f"{s['mean']:.2f} ± {s['std']:.2f} ({s['median']:.2f})")
            lines.append(f"| {e} | {stats['runs']} | " + " | ".join(cells) + " |")
        lines += [
            "",
            "Cells: mean ± standard deviation (median) over the runs where defined; "
            "a yes/no as the share of runs.",
        ]
        return "\n".join(lines)


def _key(spec: RunSpec) -> tuple[str, int, str]:
    """A run's identity in a dataset: (label, seed, reading of the transition)."""
    return (spec.label, int(spec.seed), spec.transition)


def _frame(table: pa.Table) -> pd.DataFrame:
    frame = table.to_pandas()
    if "transition" not in frame.columns:  # written before the reading was a column
        frame["transition"] = "release"
    keys = ["experiment", "seed", "transition"]
    frame = frame.drop_duplicates(keys, keep="first")
    return frame.sort_values(keys, kind="stable").reset_index(drop=True)


def load_campaign(path: str | Path) -> CampaignResult:
    """Read a campaign's Parquet dataset folder (whole rows only) as a `CampaignResult`.

    Rows written before a metric existed read with NaN in its column (adding rows to such a
    dataset with ``resume`` is refused).
    """
    path = _dataset(path)
    if not path.is_dir():
        raise ConfigurationError(f"campaign {path} does not exist; expected a dataset folder")
    return CampaignResult(_frame(_read_table(path, strict=False)), path)


# --------------------------------------------------------------------------- dask
@dataclass(frozen=True)
class CampaignOptions:
    """How a campaign's runs are executed: on which dask cluster, resuming or not, with what
    feedback. `run_specs`, `run_campaign` and `study.run_study` take it as ``options=`` and
    each field as a keyword shorthand (``workers=2`` is ``options=CampaignOptions(workers=2)``).

    Attributes:
        client: a `dask.distributed.Client` to use; None starts (and stops) a cluster.
        workers: processes of the local cluster (None: one per CPU); the results do not
            depend on it.
        scheduler: the address of an existing scheduler instead, e.g. "tcp://10.0.0.5:8786"
            (None: $SPACEPEG_SCHEDULER), reached within `CONNECT_TIMEOUT`.
        resume: skip the (label, seed, transition) runs already in the dataset; their
            parameter hashes must match the specs'.
        progress: a tqdm bar counting finished runs.
        on_run: called with each finished row (in this process), e.g. to stop early.
    """

    client: Client | None = None
    workers: int | None = None
    scheduler: str | None = None
    resume: bool = False
    progress: bool = True
    on_run: Callable[[dict], None] | None = None

    @classmethod
    def of(cls, options: CampaignOptions | None, shorthands: dict[str, Any]) -> CampaignOptions:
        """`options` (None: the defaults) with the `shorthands` that name its fields replaced
        (removed from `shorthands`)."""
        if options is not None and not isinstance(options, CampaignOptions):
            raise ConfigurationError(f"options = {options!r}; expected a CampaignOptions or None")
        return take_fields(cls() if options is None else options, shorthands)


_QUIET_CHORES = {
    # the loop's health check (default every 20 ms): it only warns of a blocked loop
    "distributed.admin.tick.interval": "1s",
    # CPU, memory and network figures for the dashboard and heartbeats (default 500 ms)
    "distributed.admin.system-monitor.interval": "5s",
    # the nanny's and worker's memory limits (pause, spill, restart; default 100 ms): a run
    # holds some 200 MB, and a second is soon enough to act on a limit
    "distributed.worker.memory.monitor-interval": "1s",
}
"""Periods of dask's periodic chores in `local_cluster`. With dask's defaults, the worker's event
loop took 9 ms of CPU per 0.2 s run, and the compute thread spent 2.9 % of each run waiting
for the GIL; with these and the compiled kernels releasing the GIL, 5 ms and 1.0 %
(docs/performance.md, Campaigns)."""


def scheduler_address(scheduler: str | None = None) -> str | None:
    """The scheduler a campaign connects to: `scheduler`, else $SPACEPEG_SCHEDULER, else None
    (a local cluster)."""
    return scheduler or os.environ.get(SCHEDULER_VARIABLE) or None


def cluster_description(workers: int | None = None, scheduler: str | None = None) -> str:
    """Where a campaign's runs go, for a reader: "the dask scheduler at ADDRESS" (from
    `scheduler` or $SPACEPEG_SCHEDULER) or "a local cluster of W workers"."""
    address = scheduler_address(scheduler)
    if address:
        return f"the dask scheduler at {address}"
    n = default_workers() if workers is None else int(workers)
    return f"a local cluster of {n} worker{'s' if n != 1 else ''}"


def probe_scheduler(address: str, timeout: float = PROBE_TIMEOUT) -> None:
    """Check that a dask scheduler answers at `address` before a client is made for it.

    One connection, one ``identity`` call, the whole exchange bounded by `timeout` seconds:
    a port where nothing listens, a peer that accepts and says nothing (an HTTP server waits
    for a request), one that answers with bytes that are not dask's framing, or a dask worker
    in place of a scheduler all fail here in at most `timeout`, where ``Client`` could wait
    without end or try to allocate whatever length the stray bytes spell.

    Raises:
        ConfigurationError: naming the address and what answered there.
    """
    import asyncio
    import warnings

    from distributed.comm import connect as comm_connect

    async def identity() -> Any:
        comm = await comm_connect(address, timeout=timeout)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    failed = f"cannot reach the dask scheduler at {address!r}:"
    expected = "expected a running `dask scheduler` (tcp://HOST:8786)"
    _refused(address, timeout, f"{failed} {{}}; {expected}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            reply = asyncio.run(asyncio.wait_for(identity(), timeout))
        except TimeoutError:
            raise ConfigurationError(
                f"{failed} nothing answered as dask does within {timeout:g} s; {expected}"
            ) from None
        except KeyboardInterrupt:
            raise
        except Exception as exc:  # stray bytes: any decoding error, a huge length included
            raise ConfigurationError(
                f"{failed} what answers there does not speak dask's protocol "
                f"({type(exc).__name__}: {str(exc)[:120]}); {expected}"
            ) from None
    kind = reply.get("type") if isinstance(reply, dict) else None
    if kind != "Scheduler":
        raise ConfigurationError(
            f"{failed} what answers there is not a scheduler (its identity: "
            f"{kind or type(reply).__name__!r}); {expected}"
        )


def _refused(address: str, timeout: float, message: str) -> None:
    """A plain TCP connection first, so that a closed port fails at once (dask's own connect
    retries a refusal until its timeout). Addresses other than tcp://HOST:PORT are left to
    dask."""
    import socket
    from urllib.parse import urlsplit

    try:
        parts = urlsplit(address if "://" in address else f"tcp://{address}")
        host, port = parts.hostname, parts.port
    except ValueError:
        return
    if parts.scheme != "tcp" or host is None or port is None:
        return
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as exc:
        raise ConfigurationError(message.format(exc.strerror or exc)) from None


@contextlib.contextmanager
def connect(workers: int | None = None, scheduler: str | None = None) -> Iterator[Client]:
    """A dask client for campaigns: connected to `scheduler` (or $SPACEPEG_SCHEDULER) within
    `CONNECT_TIMEOUT`, else on a `local_cluster` of `workers` processes, closed on exit.

    Raises:
        ConfigurationError: the scheduler does not answer within `CONNECT_TIMEOUT`, or its
            address is malformed.
    """
    with _dask_client(None, workers, scheduler) as c:
        yield c


@contextlib.contextmanager
def _dask_client(
    client: Client | None, workers: int | None, scheduler: str | None
) -> Iterator[Client]:
    """The given client, one connected to `scheduler`, or a local cluster of processes."""
    if client is not None:
        yield client
        return
    from dask.distributed import Client

    address = scheduler_address(scheduler)
    if address:
        probe_scheduler(address)
        try:
            c = Client(address, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigurationError(
                f"cannot reach the dask scheduler at {address!r} within {CONNECT_TIMEOUT}: "
                f"{exc}; expected a running `dask scheduler` (tcp://HOST:8786)"
            ) from None
        with c:
            yield c
        return
    with local_cluster(workers) as cluster, Client(cluster) as c:
        yield c


def local_cluster(workers: int | None = None, *, profile: bool = False) -> LocalCluster:
    """A dask LocalCluster as campaigns use it: `workers` processes of one thread each.

    Every server binds to 127.0.0.1; the dashboard is off and the scheduler's HTTP endpoints
    take a free port; the workers ignore Ctrl-C (the client handles it).

    The workers' statistical profiler is off unless `profile`: by default dask samples every
    thread's stack every 10 ms on the worker's event loop, holding the GIL, which made each
    run 0.4-3.6 % slower in a worker (docs/campaigns.md, Speed). Without a dashboard nobody
    reads those profiles; ``client.profile()`` needs ``profile=True``. The event loops' other
    chores run less often (`_QUIET_CHORES`): a run's compute thread waits for the GIL while the
    worker's event loop holds it, and the client's loop shares the machine with the workers.

    Args:
        workers: worker processes (default: one per CPU), >= 1.
        profile: keep dask's worker profiler (``distributed.worker.profile.enabled``).
    """
    import dask
    from dask.distributed import LocalCluster

    n = default_workers() if workers is None else int(workers)
    if n < 1:
        raise ConfigurationError(f"workers = {workers} must be >= 1")
    # the nannies copy the configuration when they are made, and pass it to their workers;
    # dask's own logs are silenced below CRITICAL: a worker whose heartbeat outlives the
    # scheduler at shutdown logs a traceback at ERROR, and a failed run reaches the client
    # as its exception anyway
    with (
        _workers_ignore_ctrl_c(),
        dask.config.set({**_QUIET_CHORES, "distributed.worker.profile.enabled": bool(profile)}),
    ):
        return LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address=None, silence_logs=logging.CRITICAL,
            scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
        )  # fmt: skip


@contextlib.contextmanager
def _workers_ignore_ctrl_c() -> Iterator[None]:
    """Start processes with SIGINT ignored (inherited through exec), then restore it here.

    A terminal's Ctrl-C goes to the whole process group. The local workers ignore it, so only
    this process sees it: it writes the finished runs and stops the cluster in order.
    """
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def run_specs(
    specs: Sequence[RunSpec],
    path: str | Path,
    *,
    options: CampaignOptions | None = None,
    batch: int = 8,
    flush_seconds: float = 10.0,
    **shorthands: Any,
) -> CampaignResult:
    """Run `specs` on dask, streaming their rows into the Parquet dataset folder `path`.

    Args:
        specs: the runs; (label, seed) pairs must be unique.
        path: the dataset folder, created once the cluster is reached (a scheduler that does
            not answer leaves nothing behind). Without `resume` it must hold no runs yet.
        options: the cluster, `resume`, `progress` and `on_run` (`CampaignOptions`; None:
            its defaults, a local cluster of one process per CPU).
        batch: rows per Parquet part (a part is also written every `flush_seconds` [s]).
        **shorthands: fields of `CampaignOptions` (client, workers, scheduler, resume,
            progress, on_run), replacing those of `options`.

    Returns:
        The whole dataset, read back from `path`.

    Raises:
        ConfigurationError: bad input, or a `resume` against other parameters.
        KeyboardInterrupt: after writing every finished run (the rest are cancelled); a
            folder this call made is removed again if no run had finished.
    """
    opts = CampaignOptions.of(options, shorthands)
    no_other_keywords("run_specs", shorthands, CampaignOptions)
    client, workers, scheduler = opts.client, opts.workers, opts.scheduler
    resume, progress, on_run = opts.resume, opts.progress, opts.on_run
    if workers is not None and int(workers) < 1:
        raise ConfigurationError(f"workers = {workers} must be >= 1")
    if int(batch) < 1:
        raise ConfigurationError(f"batch = {batch} must be >= 1")
    keys = [_key(s) for s in specs]
    if len(set(keys)) != len(keys):
        raise ConfigurationError(
            "specs repeat an (experiment, seed, transition) run; expected unique runs"
        )
    path = _dataset(path)
    existing = _read_table(path) if path.is_dir() else _schema().empty_table()
    done: dict[tuple[str, int, str], str] = {}
    if existing.num_rows:
        if not resume:
            raise ConfigurationError(
                f"{path} already holds {existing.num_rows} runs; expected an empty folder "
                "(or resume=True / --resume to continue it)"
            )
        names = ["experiment", "seed", "params_hash"]
        has_reading = "transition" in existing.column_names
        cols = existing.select(names + (["transition"] if has_reading else [])).to_pydict()
        readings = cols["transition"] if has_reading else ["release"] * existing.num_rows
        done = dict(zip(zip(cols["experiment"], cols["seed"], readings, strict=True),
                        cols["params_hash"], strict=True))  # fmt: skip
    todo = []
    for spec in specs:
        key = _key(spec)
        if key in done:
            if done[key] != params_hash(spec):
                raise ConfigurationError(
                    f"run {key} in {path} has parameter hash {done[key]}; expected "
                    f"{params_hash(spec)} (other parameters or version: use a new folder)"
                )
        else:
            todo.append(spec)
    if not todo:
        return load_campaign(path) if path.is_dir() else CampaignResult(_frame(existing), path)
    # connected (or the clear error) before any folder or progress bar is made
    with _dask_client(client, workers, scheduler) as c:
        created = not path.exists()
        path.mkdir(parents=True, exist_ok=True)
        try:
            _run_todo(c, todo, path, len(specs), progress, batch, flush_seconds, on_run)
        except BaseException:
            if created and not _parts(path):  # stopped before any run finished: leave nothing
                import shutil

                shutil.rmtree(path, ignore_errors=True)
            raise
    return load_campaign(path)


def _parts(path: Path) -> list[Path]:
    """The dataset's finished part files (hidden temporaries excluded)."""
    return [p for p in path.glob("*.parquet") if not p.name.startswith((".", "_"))]


def _run_todo(
    c: Client,
    todo: list[RunSpec],
    path: Path,
    total: int,
    progress: bool,
    batch: int,
    flush_seconds: float,
    on_run: Callable[[dict], None] | None,
) -> None:
    """`run_specs`'s loop: the runs of `todo` on `c`, their rows written as they arrive."""
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=total, initial=total - len(todo), desc="campaign", unit="run")
    buffer: list[dict] = []
    last = time.monotonic()

    def flush() -> None:
        nonlocal last
        if buffer:
            _write_part(path, buffer)
            buffer.clear()
        last = time.monotonic()

    try:
        from dask.distributed import as_completed

        # one call for all the tasks: 40 submits took 12-27 ms of this process's
        # CPU, one map 1 ms
        names = [f"spacepeg-{params_hash(s)}-{s.label}-{s.seed}" for s in todo]
        futures = c.map(_run_row, todo, key=names, pure=False)
        try:
            for future in as_completed(futures):
                row = future.result().values
                buffer.append(row)
                if bar is not None:
                    bar.update(1)
                if len(buffer) >= batch or time.monotonic() - last > flush_seconds:
                    flush()
                if on_run is not None:
                    on_run(row)
        finally:  # the unfinished ones (Ctrl-C, a failed write); the rest are
            # released with their futures
            pending = [f for f in futures if not f.done()]
            if pending:
                c.cancel(pending)
    finally:
        flush()
        if bar is not None:
            bar.close()


def campaign_specs(
    seeds: Iterable[int] = range(20),
    experiments: Iterable[int] = (1, 2, 3),
    *,
    ablation: bool = False,
    optimum: StiffnessOptimum | None = None,
    base: str = "fixed",
    arm: Arm | None = None,
    posture: ArrayLike | None = None,
) -> list[RunSpec]:
    """The runs of a campaign: every experiment (and the ablation) for every seed.

    The experiments that run at the optimum get its posture and gains as their design
    (`ExperimentSetup.pinned_design`), so that the rows' `params_hash` covers the optimum.
    `arm` and `posture` are the set-ups' (`ExperimentSetup`: another arm, its start posture
    [rad]); their optimum is then the paper's swarm from that posture unless given.
    """
    from .experiments import paper_optimum

    seeds = [int(s) for s in seeds]
    if not seeds or any(s < 0 for s in seeds):
        raise ConfigurationError(f"seeds {seeds} must be a non-empty list of integers >= 0")
    experiments = list(experiments)
    bad = [e for e in experiments if e not in EXPERIMENTS]
    if bad:
        raise ConfigurationError(f"experiments {bad} are unknown; expected 1, 2 or 3")
    # checked (the base among them) before the optimiser runs
    own: dict[str, Any] = {k: v for k, v in (("arm", arm), ("posture", posture)) if v is not None}
    arms = [(str(e), ExperimentSetup(e, base=base, **own)) for e in experiments]
    if ablation:
        arms.append(("3-no-compensation",
                     ExperimentSetup(3, compensation=False, base=base, **own)))  # fmt: skip
    if optimum is not None:
        opt = optimum
    elif arms[0][1].own_task:
        from .experiment_setup import arm_optimum

        opt = arm_optimum(arms[0][1].model_arm, arms[0][1].start_posture)
    else:
        opt = paper_optimum()
    return [
        RunSpec(label, replace(setup, seed=s, design=setup.pinned_design(opt)))
        for label, setup in arms
        for s in seeds
    ]


def run_campaign(
    seeds: Iterable[int] = range(20),
    experiments: Iterable[int] = (1, 2, 3),
    *,
    path: str | Path = "campaign/campaign.parquet",
    ablation: bool = False,
    optimum: StiffnessOptimum | None = None,
    base: str = "fixed",
    options: CampaignOptions | None = None,
    **shorthands: Any,
) -> CampaignResult:
    """Run the experiments for every seed on dask, streaming rows to a Parquet dataset.

    Args:
        seeds: the seeds (each draws its hole offset and model errors), non-negative ints.
        experiments: any of 1, 2, 3.
        path: the Parquet dataset folder the rows stream into.
        ablation: also run experiment 3 without compensation ("3-no-compensation").
        optimum: posture and gains of experiments 2 and 3 (default: `paper_optimum()`).
        base: the base kind ("fixed").
        options: the cluster, `resume`, `progress` and `on_run` (`CampaignOptions`; None:
            a local cluster of one process per CPU, $SPACEPEG_SCHEDULER if set).
        **shorthands: fields of `CampaignOptions` (client, workers, scheduler, resume,
            progress, on_run), replacing those of `options`.

    Returns:
        The `CampaignResult` read back from `path`.
    """
    opts = CampaignOptions.of(options, shorthands)
    no_other_keywords("run_campaign", shorthands, CampaignOptions)
    specs = campaign_specs(seeds, experiments, ablation=ablation, optimum=optimum, base=base)
    return run_specs(specs, path, options=opts)


def default_workers() -> int:
    """Worker processes to use by default: the CPUs this process may run on."""
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1)
