"""The paper's three experiments (Section 5.2), their metrics and Table 3.

* Experiment 1: the disturbance-observer impedance baseline at Q_INI1 with K_C = 5000 N m/rad.
* Experiment 2: impedance control (Eqs. 25-26) at the optimiser's posture and gains.
* Experiment 3: sliding-mode impedance control with zero-sum compensation (Eqs. 27-44) at the
  same optimum; ``compensation=False`` removes the zero-sum term (the ablation).

Every experiment uses the same plant, environment, plan, 5 %-off controller model and hole
offset for a given seed; the impedance stiffness is K_m = C_A^-1 of its own posture and gains
(Eq. 25). Nothing is tuned per experiment. A run's whole set-up is an
`experiment_setup.ExperimentSetup`, wired by `experiment_setup.build_assembly`.
"""

from __future__ import annotations

import dataclasses
import io
import json
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, cast

import numpy as np

from . import paper
from .contact import Environment
from .critic import ZeroSumCritic
from .errors import ConfigurationError
from .impact import effective_mass
from .model import Arm
from .scenarios import (  # re-exported: the experiments' own names
    BASES,
    EXPERIMENTS,
    PAPER_SEARCH_TIME,
    SCENARIOS,
    draw_hole_offset,
    hole_offset_range,
    paper_arm,
    paper_hole_offset,
    paper_optimum,
    resolve_hole_offset,
)
from .simulate import SimulationLog, simulate_assembly

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from .experiment_setup import ExperimentSetup

__all__ = [
    "BASES",
    "EXPERIMENTS",
    "IMPACT_STEPS",
    "METRICS",
    "PAPER_SEARCH_TIME",
    "SCENARIOS",
    "SUMMARY_METRICS",
    "TRANSITION_WINDOW",
    "ExperimentMetrics",
    "ExperimentResult",
    "Table3",
    "draw_hole_offset",
    "experiment_metrics",
    "format_metric",
    "hole_offset_range",
    "load_experiment",
    "metric_header",
    "metrics_table",
    "paper_arm",
    "paper_hole_offset",
    "paper_optimum",
    "plot_experiment",
    "resolve_hole_offset",
    "run_experiment",
    "table3",
]

FIGURES = {1: (6, 7), 2: (9, 10), 3: (11, 12)}
"""The paper's figure numbers (contact force, base disturbance) of each experiment."""


TRANSITION_WINDOW = 0.5
"""Length of the transition window after the hole is found [s] (docs/results.md)."""

IMPACT_STEPS = 5
"""The most 1 ms steps a first impact spans (`ExperimentMetrics`): a Hertz impact of the
arm's 6-8 kg on one contact point lasts 1-3 ms."""


class Metric(NamedTuple):
    """How one `ExperimentMetrics` field is named for a reader.

    Attributes:
        label: the words used for it in the CLI, table3.md, results.json and the campaign table.
        unit: its unit ("" for a yes/no), shown in brackets in every header.
    """

    label: str
    unit: str


METRICS: dict[str, Metric] = {
    "peak_contact_force": Metric("contact peak, whole run", "N"),
    "sudden_change": Metric("sudden change (transition peak - F_d)", "N"),
    "peak_base_force": Metric("base force peak, whole run", "N"),
    "force_rms_error_search": Metric("contact force RMS error in search", "N"),
    "hole_found_time": Metric("hole found at", "s"),
    "inserted": Metric("inserted", ""),
    "transition_peak": Metric("transition contact peak (first impact)", "N"),
    "transition_base_force": Metric(
        f"transition base force peak (hole found to +{TRANSITION_WINDOW:g} s)", "N"
    ),
    "contact_loss": Metric(
        f"transition contact minimum (hole found to +{TRANSITION_WINDOW:g} s)", "N"
    ),
    "peak_after_found": Metric("contact peak after hole found", "N"),
    "jammed": Metric("jammed", ""),
    "jam_retries": Metric("jam retries", ""),
    "peak_base_attitude_error": Metric("base attitude error peak", "deg"),
    "peak_base_displacement": Metric("base displacement peak", "m"),
    "peak_base_rate": Metric("base angular rate peak", "deg/s"),
    "landing_peak": Metric("landing contact peak (first touch to search start)", "N"),
    "peak_contact_instant": Metric("contact peak, whole run, instant", "N"),
    "transition_peak_instant": Metric("transition contact peak (first impact), instant", "N"),
    "outcome": Metric("how the run ended", ""),
    "peak_wheel_torque": Metric("reaction wheel torque peak", "N m"),
    "peak_wheel_momentum": Metric("reaction wheel momentum peak", "N m s"),
    "wheel_saturated": Metric("a reaction wheel saturated", ""),
    "transition_window_peak": Metric(
        f"transition window contact peak (hole found to +{TRANSITION_WINDOW:g} s)", "N"
    ),
    "transition_window_peak_instant": Metric("transition window contact peak, instant", "N"),
    "transition_event": Metric("surfaces of the first impact", ""),
    "impact_normal_speed": Metric("first impact: normal speed before onset", "m/s"),
    "impact_normal_mass": Metric("first impact: effective mass along the normal", "kg"),
    "impact_normal_push": Metric("first impact: the loop's push along the normal", "N"),
    "insertion_peak": Metric("contact peak after the first impact", "N"),
}
"""The one vocabulary of the metrics: `ExperimentMetrics` field name -> label and unit.

Every place that shows a metric derives its words from here, so a new field of
`ExperimentMetrics` needs one entry and nothing else."""


def metric_header(name: str) -> str:
    """``"label [unit]"`` of the `ExperimentMetrics` field `name` (``"label"`` if unitless).

    Raises:
        ConfigurationError: `name` is not in `METRICS`.
    """
    try:
        label, unit = METRICS[name]
    except KeyError:
        raise ConfigurationError(
            f"metric {name!r} is unknown; expected one of {', '.join(METRICS)}"
        ) from None
    return f"{label} [{unit}]" if unit else label


SUMMARY_METRICS = (
    "hole_found_time",
    "inserted",
    "jammed",
    "transition_peak",
    "sudden_change",
    "transition_base_force",
    "peak_contact_force",
    "peak_base_force",
    "force_rms_error_search",
)
"""The metrics `metrics_table` shows by default (Table 3's and whether the task succeeded); a
floating base's motion joins them where defined. Every metric is in metrics.json and
results.json."""

_FLOATING_METRICS = ("peak_base_attitude_error", "peak_base_displacement", "peak_base_rate")


def format_metric(value: float | bool | str) -> str:
    """One metric's value as text, without its unit: "yes"/"no" for a yes/no, a count as an
    integer, a name as it is, "n/a" where undefined (NaN), else four significant digits
    (114.2, 0.01234, 1086)."""
    if isinstance(value, str):
        return value or "n/a"
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if not np.isfinite(value):
        return "n/a"
    return f"{value:.0f}" if abs(value) >= 1000 else f"{value:.4g}"


def metrics_table(
    columns: Mapping[str, ExperimentMetrics], names: Sequence[str] | None = None
) -> str:
    """A short plain-text table: one row per metric ("label [unit]"), one column per run.

    Args:
        columns: {column title: metrics}, e.g. {"experiment 1": result.metrics}.
        names: the `METRICS` fields to show, in order; None: `SUMMARY_METRICS`, plus a
            floating base's motion where any run defines it.

    Raises:
        ConfigurationError: a name is not in `METRICS`.
    """
    if names is None:
        floating = [
            n for n in _FLOATING_METRICS
            if any(np.isfinite(getattr(m, n)) for m in columns.values())
        ]  # fmt: skip
        names = [*SUMMARY_METRICS, *floating]
    heads = [metric_header(n) for n in names]
    width = max(len(h) for h in heads)
    titles = list(columns)
    cells = [[format_metric(getattr(m, n)) for m in columns.values()] for n in names]
    widths = [max(len(t), *(len(row[j]) for row in cells)) for j, t in enumerate(titles)]
    lines = ["  ".join([" " * width, *(t.rjust(w) for t, w in zip(titles, widths, strict=True))])]
    for head, row in zip(heads, cells, strict=True):
        values = (c.rjust(w) for c, w in zip(row, widths, strict=True))
        lines.append("  ".join([head.ljust(width), *values]))
    return "\n".join(lines)


@dataclass(frozen=True)
class ExperimentMetrics:
    """What Table 3 and the text of Section 5.2 report, measured on one run (flat fields).

    The transition is the paper's event: at the end of the search the peg leaves the plate top
    for the hole, loses contact and collides. Its window starts at the change of contact state,
    the last sample before the hole is found at which the tip was still on the plate (at most
    `found_depth` / 10 = 0.1 mm below the surface), and lasts TRANSITION_WINDOW.

    The paper's event is the window's first impact: "the contact force becomes 0 N and then
    abruptly reaches" its peak. Its onset is the first step in contact after a step without
    (from the window's start to its end); the impact is that step and the next ones while the
    1 ms mean still rises, at most `IMPACT_STEPS` steps. A window without an onset (no
    contact, or the contact never lost) has no impact: its transition peak is 0 N, its event
    "none".

    Attributes:
        peak_contact_force: largest |f| of the contact force over the run [N].
        transition_peak: largest |f| of the window's first impact [N]; 0 without an impact;
            NaN if not found.
        transition_base_force: largest |F| of the base force in the transition window [N].
        contact_loss: smallest |f| in the transition window [N].
        sudden_change: transition_peak - F_d (F_d = 30 N), the paper's arithmetic on its
            event (114 - 30 = 84 N against 38 - 30 = 8 N is its 90 %) [N]; NaN if not found.
        peak_after_found: largest |f| at any time after the hole is found [N] (what
            `sudden_change` + F_d measured before the transition window); NaN if not found.
        peak_base_force: largest |F| of the force the arm exerts on its base [N].
        force_rms_error_search: RMS of the plate-normal contact force minus F_d during the
            search [N]; NaN without a search phase.
        hole_found_time: [s]; NaN if not found.
        inserted: the peg reached its insertion depth.
        jammed: the run ended on a jam after the last retry.
        jam_retries: insertions restarted after a jam.
        peak_base_attitude_error: largest rotation angle of a floating base from its start
            attitude [deg]; NaN on a fixed base.
        peak_base_displacement: largest distance of a floating base's origin from its start
            [m]; NaN on a fixed base.
        peak_base_rate: largest angular speed of a floating base [deg/s]; NaN on a fixed base.
        landing_peak: largest |f| from the first touch of the plate until the search starts
            (until the hole is found, without a search) [N]; NaN without contact.
        peak_contact_instant: largest |f| of any integration sub-step over the run [N]: the
            instant value beside `peak_contact_force`, the largest 1 ms mean (what the
            sensor averages).
        transition_peak_instant: largest instant |f| (of any sub-step) of the first impact
            [N]; 0 without an impact; NaN if the hole is not found.
        outcome: how the run ended (`simulate.OUTCOMES`): "inserted", "jammed", "search
            exhausted", "unreachable", "singular" (`simulate.ReachGuard`) or "time limit".
        peak_wheel_torque, peak_wheel_momentum: the bus's reaction wheels' largest torque
            [N m] and stored momentum [N m s] (any wheel); NaN without attitude control.
        wheel_saturated: a wheel's momentum capacity limited its torque at some step.
        transition_window_peak, transition_window_peak_instant: the largest 1 ms mean and
            instant |f| anywhere in the transition window [N] (what transition_peak and
            transition_peak_instant measured before they became the first impact); NaN if
            not found.
        transition_event: the hole's surfaces in contact at the first impact's instant peak
            (`contact.surface_name`: "face", "corner", "chamfer", "entry edge", "bore", or
            two joined by " + ", a two-point wedge); "none" without an impact; "" if not found.
        impact_normal_speed: the first impact's contact point's speed along the contact
            normal into the plate, at the sample before onset [m/s]. The point and normal
            are those of the largest normal force at the instant peak's sample
            (`contact.contact` at the logged pose); NaN without an impact, or where the run's
            arm is not known (`experiment_metrics` without `arm`) or the base floats.
        impact_normal_mass: the effective mass along that normal at that point
            (`impact.effective_mass`, the tool's rotation free) at the sample before onset
            [kg]; NaN as impact_normal_speed.
        impact_normal_push: the closed loop's mean push along the normal into the contact
            over the impact's steps (servo and controller; `impact.event_peak`'s push), from
            the log's momentum balance: (the contact's impulse along the normal -
            impact_normal_mass x the point's change of normal velocity) / the impact's
            duration [N]; NaN as impact_normal_speed.
        insertion_peak: largest |f| after the first impact (from the step after it; without
            an impact, from the window's start) to the run's end [N]; NaN if not found.

    Every other force metric is of the 1 ms means (the sensor's sample).
    """

    peak_contact_force: float
    sudden_change: float
    peak_base_force: float
    force_rms_error_search: float
    hole_found_time: float
    inserted: bool
    transition_peak: float = float("nan")
    transition_base_force: float = float("nan")
    contact_loss: float = float("nan")
    peak_after_found: float = float("nan")
    jammed: bool = False
    jam_retries: int = 0
    peak_base_attitude_error: float = np.nan
    peak_base_displacement: float = np.nan
    peak_base_rate: float = np.nan
    landing_peak: float = np.nan
    peak_contact_instant: float = np.nan
    transition_peak_instant: float = np.nan
    outcome: str = ""
    peak_wheel_torque: float = np.nan
    peak_wheel_momentum: float = np.nan
    wheel_saturated: bool = False
    transition_window_peak: float = np.nan
    transition_window_peak_instant: float = np.nan
    transition_event: str = ""
    impact_normal_speed: float = np.nan
    impact_normal_mass: float = np.nan
    impact_normal_push: float = np.nan
    insertion_peak: float = np.nan

    def as_json(self) -> dict:
        """A JSON-ready dict (NaN becomes None)."""
        out = asdict(self)
        return {
            k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in out.items()
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any] | str | Path) -> ExperimentMetrics:
        """The inverse of `as_json` (None becomes NaN), field by field.

        Args:
            data: the dict `as_json` returns; or its JSON text (a str starting with "{");
                or the path (str or Path) of a file holding it, such as the ``metrics.json``
                of ``spacepeg simulate --out``.

        Raises:
            ConfigurationError: the file cannot be read, the text is not JSON, or a field is
                missing or not a number.
        """
        source = "the metrics"
        try:
            if isinstance(data, Path) or (
                isinstance(data, str) and not data.lstrip().startswith("{")
            ):
                source = str(data)
                data = Path(data).read_text(encoding="utf-8")
            if isinstance(data, str):
                if source == "the metrics":  # text given, not read from a file
                    source = f"the JSON text {data[:40]!r}" + ("..." if len(data) > 40 else "")
                data = json.loads(data)
            if not isinstance(data, Mapping):
                raise TypeError(f"got {type(data).__name__}")
            data = _older_meaning(data)
            values: dict[str, Any] = {}
            for f in dataclasses.fields(cls):
                if f.name in _LATER_FIELDS and f.name not in data:  # written before it existed
                    continue
                v = data[f.name]
                if f.type in ("bool", bool):
                    values[f.name] = bool(v)
                elif f.type in ("int", int):
                    values[f.name] = int(v)
                elif f.type in ("str", str):
                    values[f.name] = "" if v is None else str(v)
                else:
                    values[f.name] = np.nan if v is None else float(v)
        except KeyError as exc:
            raise ConfigurationError(
                f"cannot read experiment metrics from {source}: no field {exc}; expected every "
                "field of ExperimentMetrics.as_json"
            ) from None
        except (OSError, ValueError, TypeError) as exc:
            raise ConfigurationError(
                f"cannot read experiment metrics from {source}: {exc}; expected a dict, JSON "
                "text or the path of a metrics.json written by ExperimentMetrics.as_json"
            ) from None
        return cls(**values)

    def line(self) -> str:
        """One line of every metric with its label and unit, for the command line."""
        parts = []
        for f in dataclasses.fields(self):
            label, unit = METRICS[f.name]
            v = getattr(self, f.name)
            text = format_metric(v)
            if isinstance(v, bool | int) or text == "n/a":  # a yes/no, a count, undefined
                parts.append(f"{label} {text}")
            else:  # four significant digits: a base displacement of 0.01234 m keeps them
                parts.append(f"{label} {text}{' ' + unit if unit else ''}")
        return ", ".join(parts)


_LATER_FIELDS = (
    "transition_window_peak",
    "transition_window_peak_instant",
    "transition_event",
    "impact_normal_speed",
    "impact_normal_mass",
    "impact_normal_push",
    "insertion_peak",
)
"""`ExperimentMetrics` fields added after metrics were first written (issue 35): metrics
without them read them as NaN ("" for the event)."""

EVENT_FIELDS = ("transition_peak", "transition_peak_instant", "sudden_change")
"""The fields whose meaning became the first impact's: metrics written before
`transition_window_peak` existed hold the window's maxima in them (`_older_meaning`)."""


def _older_meaning(data: Mapping[str, Any]) -> Mapping[str, Any]:
    """Metrics written before the transition peak became the first impact, read today: their
    transition_peak and transition_peak_instant were the window's maxima (now
    transition_window_peak, transition_window_peak_instant) and their sudden_change that
    maximum - F_d, so the event's fields read NaN. Newer metrics pass unchanged."""
    if "transition_window_peak" in data or "transition_peak" not in data:
        return data
    out = dict(data)
    out["transition_window_peak"] = data["transition_peak"]
    out["transition_window_peak_instant"] = data.get("transition_peak_instant")
    out.update(dict.fromkeys(EVENT_FIELDS))
    return out


@dataclass(frozen=True)
class ExperimentResult:
    """One experiment's run.

    Attributes:
        n: the experiment (1, 2 or 3).
        t: time [s], (N,).
        contact_wrench: environment on peg, world axes, about the tool tip [N; N m], (N, 6).
        base_wrench: the arm's wrench on its base (the bus, when floating), world axes,
            about the world origin [N; N m], (N, 6).
        phase: phase names, (N,).
        metrics: the `ExperimentMetrics`.
        q0: initial posture [rad]; kc: joint gains [N m/rad]; hole_offset: true hole offset
            from x_dst [m], (3,) (z: the plate's height offset); seed; compensation: the
            zero-sum term was on.
        log: the full `SimulationLog`.
        critic: experiment 3's trained `ZeroSumCritic` (None otherwise).
        scenario: where the hole offset came from: "paper" (`paper_hole_offset`), "seed"
            (`draw_hole_offset`) or "given".
        base: "fixed" or "floating".
        transition: the reading of the transition the run used ("hold" or "release").
    """

    n: int
    t: np.ndarray
    contact_wrench: np.ndarray
    base_wrench: np.ndarray
    phase: np.ndarray
    metrics: ExperimentMetrics
    q0: np.ndarray
    kc: np.ndarray
    hole_offset: np.ndarray
    seed: int
    compensation: bool
    log: SimulationLog
    critic: ZeroSumCritic | None = None
    scenario: str = "seed"
    base: str = "fixed"
    transition: str = "hold"

    def save(self, path: str | Path) -> Path:
        """Write the run to `path` as a NumPy ``.npz`` archive, atomically.

        ``numpy.load(path)`` opens it directly (no pickle). Its arrays:

        * ``metrics``, ``parameters``: JSON text (0-d str arrays) of `ExperimentMetrics`
          (`ExperimentMetrics.as_json`, NaN as null) and of n, seed, compensation,
          q0 [rad], kc [N m/rad], hole_offset [m], scenario, base, transition and
          environment (the log's `contact.Environment`, the plate where the run placed it:
          every field, lengths [m], materials' E [Pa], as `_environment_json`);
        * ``log.<field>``: every array field of the `SimulationLog` (t [s], q [rad],
          v [rad/s], tool_position [m], tool_rotation, plan_position [m], contact_wrench and
          base_wrench [N; N m], phase, substeps), sampled at the measurement rate, (N, ...);
        * ``log.internals.<name>``: the controller's numeric internals, (N, ...);
        * ``log.<section>_<field>``: the plant's part sections (a floating base's
          base_position [m], base_rotation, base_twist [m/s; rad/s]), (N, ...);
        * ``log.scalars``: JSON text of hole_found_time [s] (null if not found), inserted,
          search_exhausted.

        The trained critic is not stored. Returns the path written.
        """
        from ._io import atomic_write_bytes, check_output_file

        path = check_output_file(path)
        parameters = {
            "n": int(self.n),
            "seed": int(self.seed),
            "compensation": bool(self.compensation),
            "q0": np.asarray(self.q0, float).tolist(),
            "kc": np.asarray(self.kc, float).tolist(),
            "hole_offset": np.asarray(self.hole_offset, float).tolist(),
            "scenario": self.scenario,
            "base": self.base,
            "transition": self.transition,
            "environment": None
            if self.log.environment is None
            else _environment_json(self.log.environment),
        }
        arrays: dict[str, np.ndarray] = {
            "metrics": np.array(json.dumps(self.metrics.as_json())),
            "parameters": np.array(json.dumps(parameters)),
        }
        scalars = {}
        for f in dataclasses.fields(self.log):
            value = getattr(self.log, f.name)
            if isinstance(value, np.ndarray):
                arrays[f"log.{f.name}"] = value
            elif f.name == "internals":
                for key, column in value.items():
                    column = np.asarray(column)
                    if column.dtype.kind in "biuf":
                        arrays[f"log.internals.{key}"] = column
            elif value is None or isinstance(value, (bool, int, float, str, np.generic)):
                # the environment is in the parameters
                scalars[f.name] = value.item() if isinstance(value, np.generic) else value
        for key, column in self.log.section_arrays().items():  # e.g. log.base_twist
            arrays[f"log.{key}"] = column
        arrays["log.scalars"] = np.array(json.dumps(scalars))
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]
        return atomic_write_bytes(path, buf.getvalue())


def _environment_json(environment: Environment) -> dict[str, Any]:
    """`environment`'s init fields as JSON-ready data (nested: peg, hole and their materials;
    lengths [m], Young's moduli [Pa], speeds [m/s]); `_environment_from_json` reads it back
    to an equal `Environment` (floats are written exactly)."""

    def plain(value: object) -> Any:
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            return {
                f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value) if f.init
            }
        if isinstance(value, tuple | list):
            return [plain(v) for v in value]
        return value.item() if isinstance(value, np.generic) else value

    return cast(dict[str, Any], plain(environment))


def _environment_from_json(data: Mapping[str, Any]) -> Environment:
    """The `Environment` of `_environment_json`'s data.

    Raises:
        ConfigurationError: `data` lacks a field or has one the environment does not know,
            or a value the environment refuses.
    """
    from .contact import HoleGeometry, Material, PegGeometry

    try:
        fields = dict(data)
        peg = dict(fields.pop("peg"))
        hole = dict(fields.pop("hole"))
        peg["material"] = Material(**peg["material"])
        hole["material"] = Material(**hole["material"])
        hole["center"] = tuple(float(x) for x in hole["center"])
        return Environment(peg=PegGeometry(**peg), hole=HoleGeometry(**hole), **fields)
    except (KeyError, TypeError) as exc:
        raise ConfigurationError(
            f"environment data {dict(data)!r}: {exc!r}; expected the fields of an Environment"
            " as ExperimentResult.save writes them"
        ) from None


def load_experiment(path: str | Path) -> ExperimentResult:
    """Read an `ExperimentResult` written by `ExperimentResult.save`.

    The log's environment is the one the run had (the plate where it was placed: another
    arm's, a set-up's own environment); a file written before runs stored it rebuilds it from
    the hole offset on the paper's placement (`Environment.default` at x_dst, as the paper's
    set-ups place it). ``critic`` is None.

    Raises:
        ConfigurationError: `path` is missing or not an experiment archive.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        metrics = ExperimentMetrics.from_json(json.loads(str(data.pop("metrics"))))
        parameters = json.loads(str(data.pop("parameters")))
        scalars = json.loads(str(data.pop("log.scalars")))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ConfigurationError(
            f"cannot load experiment from {path}: {exc}; expected a file written by "
            "ExperimentResult.save"
        ) from None
    from .experiment_setup import placed_environment

    offset = np.asarray(parameters["hole_offset"], float)
    if offset.shape == (2,):  # written before the plate height was part of the offset
        offset = np.array([offset[0], offset[1], 0.0])
    internals = {
        k.removeprefix("log.internals."): v
        for k, v in data.items()
        if k.startswith("log.internals.")
    }
    log_fields: dict[str, Any] = {}
    for f in dataclasses.fields(SimulationLog):
        if f.name == "internals":
            log_fields[f.name] = internals
        elif f.name == "sections":
            flat = {k.removeprefix("log."): v for k, v in data.items() if k.startswith("log.")}
            log_fields[f.name] = SimulationLog.sections_from(flat)
        elif f.name == "environment":
            if "environment" in parameters:
                stored = parameters["environment"]
                log_fields[f.name] = None if stored is None else _environment_from_json(stored)
            else:  # written before runs stored their environment: the paper's placement
                log_fields[f.name] = placed_environment(Environment.default(), offset)
        elif f.name in scalars:
            log_fields[f.name] = scalars[f.name]
        elif f"log.{f.name}" in data:
            log_fields[f.name] = data[f"log.{f.name}"]
    log = SimulationLog(**log_fields)
    return ExperimentResult(
        n=int(parameters["n"]),
        t=log.t,
        contact_wrench=log.contact_wrench,
        base_wrench=log.base_wrench,
        phase=log.phase,
        metrics=metrics,
        q0=np.asarray(parameters["q0"], float),
        kc=np.asarray(parameters["kc"], float),
        hole_offset=offset,
        seed=int(parameters["seed"]),
        compensation=bool(parameters["compensation"]),
        log=log,
        scenario=str(parameters.get("scenario", "seed")),
        base=str(parameters.get("base", "fixed")),
        transition=str(parameters.get("transition", "release")),
    )


def experiment_metrics(
    log: SimulationLog,
    force: float = 30.0,
    window: float = TRANSITION_WINDOW,
    *,
    arm: Arm | None = None,
) -> ExperimentMetrics:
    """Table 3's metrics of one `SimulationLog` (F_d = `force` [N], transition `window` [s]).

    Args:
        arm: the run's true arm on a fixed base (`run_experiment` passes the plant's): the
            first impact's effective mass, normal speed and push need its dynamics; None
            (or a floating base): those three are NaN.
    """
    f = np.linalg.norm(log.contact_wrench[:, :3], axis=1)
    fb = np.linalg.norm(log.base_wrench[:, :3], axis=1)
    instant = np.asarray(log.contact_peak, float) if log.contact_peak is not None else f
    found = log.hole_found_time
    nan = float("nan")
    trans_peak = trans_base = loss = after_peak = trans_instant = nan
    event: dict[str, Any] = {}
    if found is not None and len(f):
        after = log.t >= found
        after_peak = float(f[after].max()) if after.any() else nan
        start = _transition_start(log, found)
        win = (log.t >= start) & (log.t <= start + window)
        if win.any():
            trans_peak, trans_base = float(f[win].max()), float(fb[win].max())
            loss = float(f[win].min())
            trans_instant = float(instant[win].max())
            event = _first_impact(log, f, instant, win, arm)
    search = log.phase == "search"
    rms = (
        float(np.sqrt(np.mean((log.contact_wrench[search, 2] - force) ** 2)))
        if search.any()
        else np.nan
    )
    impact = event.get("transition_peak", nan)
    return ExperimentMetrics(
        peak_contact_force=float(f.max()) if len(f) else np.nan,
        sudden_change=impact - force,
        peak_base_force=float(fb.max()) if len(fb) else np.nan,
        force_rms_error_search=rms,
        hole_found_time=float(found) if found is not None else np.nan,
        inserted=bool(log.inserted),
        transition_peak=impact,
        transition_base_force=trans_base,
        contact_loss=loss,
        peak_after_found=after_peak,
        jammed=bool(log.jammed),
        jam_retries=int(log.jam_retries),
        **_base_motion(log),
        landing_peak=_landing_peak(log, f),
        peak_contact_instant=float(instant.max()) if len(instant) else np.nan,
        transition_peak_instant=event.get("transition_peak_instant", nan),
        outcome=log.outcome,
        **_wheels(log),
        transition_window_peak=trans_peak,
        transition_window_peak_instant=trans_instant,
        transition_event=event.get("transition_event", ""),
        impact_normal_speed=event.get("impact_normal_speed", nan),
        impact_normal_mass=event.get("impact_normal_mass", nan),
        impact_normal_push=event.get("impact_normal_push", nan),
        insertion_peak=event.get("insertion_peak", nan),
    )


def _first_impact(
    log: SimulationLog, f: np.ndarray, instant: np.ndarray, win: np.ndarray, arm: Arm | None
) -> dict[str, Any]:
    """The window's first impact (`ExperimentMetrics`): its peaks [N], surfaces, the contact
    point's normal speed [m/s], effective mass [kg] and push [N] before onset, and the peak
    after it [N]. f, instant: the 1 ms means' and the sub-steps' largest |f|, (N,); win: the
    window's samples, (N,) bool."""
    from .contact import contact, surface_name

    nan = float("nan")
    touched = instant > 0.0
    rows = np.flatnonzero(win)
    first, last = int(rows[0]), int(rows[-1])
    onsets = [k for k in range(max(first, 1), last + 1) if touched[k] and not touched[k - 1]]
    if not onsets:  # no impact: the transition's contact (if any) is the insertion's
        return {"transition_peak": 0.0, "transition_peak_instant": 0.0,
                "transition_event": "none", "insertion_peak": float(f[first:].max())}  # fmt: skip
    k0 = k1 = onsets[0]
    while k1 + 1 < len(f) and k1 - k0 < IMPACT_STEPS - 1 and touched[k1 + 1] and f[k1 + 1] >= f[k1]:
        k1 += 1
    kp = k0 + int(np.argmax(instant[k0 : k1 + 1]))  # the instant peak's step
    surfaces = log.contact_surfaces
    out: dict[str, Any] = {
        "transition_peak": float(f[k0 : k1 + 1].max()),
        "transition_peak_instant": float(instant[kp]),
        "transition_event": surface_name(int(surfaces[kp])) if surfaces is not None else "",
        "insertion_peak": float(f[k1 + 1 :].max()) if k1 + 1 < len(f) else nan,
    }
    if arm is None or log.floating or log.environment is None or k0 < 2:
        return out
    q, v = log.q, log.v
    joints = log.sections.get("joints")
    if joints is not None:  # elastic joints: the links' angles and rates, not the motors'
        q, v = joints.link_angle, joints.link_rate  # type: ignore[attr-defined]
    # the point and normal of the largest normal force at the instant peak's sample
    R, p = log.tool_rotation[kp], log.tool_position[kp]
    state = contact(log.environment, R, p, np.zeros(3), np.zeros(3))
    if not state.in_contact:
        return out
    j = int(np.argmax(state.normal_forces))
    normal, local = state.normals[j], R.T @ (state.points[j] - p)  # world; tool frame [m]
    dt = float(log.t[1] - log.t[0])

    def point_velocity(k: int) -> np.ndarray:
        twist = arm.jacobian(q[k], "local_world_aligned") @ v[k]
        return twist[:3] + np.cross(twist[3:], log.tool_rotation[k] @ local)

    before = k0 - 1  # the state at the onset step's start
    mass = effective_mass(arm, q[before], normal, local)
    u0 = float(point_velocity(before) @ normal)  # < 0: into the plate
    out.update(impact_normal_speed=-u0, impact_normal_mass=mass)
    if log.contact_impulse is not None:
        # m du/dt = F_contact + F_loop along n: the loop's mean push into the plate over the
        # impact's steps from the contact's impulse and the point's change of velocity
        impulse = float(log.contact_impulse[k0 : k1 + 1, :3].sum(axis=0) @ normal)
        du = float(point_velocity(k1) @ normal) - u0
        out["impact_normal_push"] = (impulse - mass * du) / ((k1 - k0 + 1) * dt)
    return out


def _true_arm(plant: Any) -> Arm | None:
    """The plant's true arm on a fixed base (its dynamics, gravity included), else None."""
    base = getattr(plant, "base", None)
    arm = getattr(base, "arm", None)
    return arm if isinstance(arm, Arm) and not getattr(plant, "floating", True) else None


def _wheels(log: SimulationLog) -> dict[str, Any]:
    """The reaction wheels' peak torque [N m], peak stored momentum [N m s] (the largest of
    any wheel) and whether a wheel's capacity ever limited it; nothing without wheels."""
    wheels = log.sections.get("wheels")
    if wheels is None or not len(log.t):
        return {}
    return {
        "peak_wheel_torque": float(np.abs(wheels.torque).max()),  # type: ignore[attr-defined]
        "peak_wheel_momentum": float(np.abs(wheels.momentum).max()),  # type: ignore[attr-defined]
        "wheel_saturated": bool(np.any(wheels.saturated > 0)),  # type: ignore[attr-defined]
    }


def _landing_peak(log: SimulationLog, f: np.ndarray) -> float:
    """Largest |f| [N] (f: the 1 ms means' norms, (N,)) from the first step in contact until
    the search starts (until the hole is found, or the run's end, without a search); NaN
    without contact."""
    touched = np.flatnonzero(f > 0.0)
    if not touched.size:
        return float("nan")
    first = touched[0]
    ends = np.flatnonzero(np.isin(log.phase, ("search", "insertion", "backoff", "done")))
    ends = ends[ends > first]
    last = ends[0] if ends.size else len(f)
    return float(f[first : max(last, first + 1)].max())


def _transition_start(log: SimulationLog, found: float) -> float:
    """The change of contact state before the hole is found: the last sample before `found`
    with the tip at most 0.1 mm below the plate top (ExperimentMetrics) [s]."""
    env = log.environment
    surface = env.hole.surface_z if env is not None else np.inf
    on_plate = (log.t < found) & (log.tool_position[:, 2] >= surface - 1e-4)
    return float(log.t[np.flatnonzero(on_plate)[-1]]) if on_plate.any() else float(found)


def _base_motion(log: SimulationLog) -> dict[str, Any]:
    """A floating base's peak attitude error [deg], displacement [m] and rate [deg/s]."""
    if not log.floating or not len(log.t):
        return {}
    # a floating log has all three base series (`simulate_assembly` sets them together)
    rotation = cast(np.ndarray, log.base_rotation)
    position = cast(np.ndarray, log.base_position)
    twist = cast(np.ndarray, log.base_twist)
    R0 = rotation[0]
    # the angle of R0^T R from its trace, clipped against rounding
    cos = (np.einsum("ji,nji->n", R0, rotation) - 1.0) / 2.0
    angle = np.arccos(np.clip(cos, -1.0, 1.0))
    return {
        "peak_base_attitude_error": float(np.rad2deg(angle.max())),
        "peak_base_displacement": float(np.linalg.norm(position - position[0], axis=1).max()),
        "peak_base_rate": float(np.rad2deg(np.linalg.norm(twist[:, 3:], axis=1).max())),
    }


def run_experiment(
    n: int | ExperimentSetup, *, progress: bool = False, **setup: Any
) -> ExperimentResult:
    """Run experiment `n` (1, 2 or 3) of Section 5.2, or the whole set-up `n`.

    ``run_experiment(2, seed=1, base="floating")`` runs
    ``run_experiment(ExperimentSetup(2, seed=1, base="floating"))``: the same numbers.

    Args:
        n: the experiment, or its `ExperimentSetup`.
        progress: show a progress bar over simulated time (an option of the run, not of its
            set-up).
        **setup: fields of the `ExperimentSetup` (their meaning and units there): seed,
            hole_offset, optimum, compensation, base, spacecraft, design, sliding_mode,
            substep_factor, task, environment, min_substeps, joints, target,
            attitude_control, gravity. With an `ExperimentSetup` for `n`, they replace its
            fields.

    Raises:
        ConfigurationError: a field `ExperimentSetup` refuses (an unknown experiment, a bad
            seed, a hole offset that puts x_dst off the plate or out of the search's reach
            (`hole_offset_range`), ...), or a plant setting the plant refuses.
    """
    from .experiment_setup import ExperimentSetup, build_assembly

    if isinstance(n, ExperimentSetup):
        run = dataclasses.replace(n, **setup) if setup else n
    else:
        run = ExperimentSetup(n, **setup)
    a = build_assembly(run)
    log = simulate_assembly(
        a.plant, a.controller, a.task, a.sensor, a.task.time_limit, progress=progress
    )
    return ExperimentResult(
        n=run.experiment,
        t=log.t,
        contact_wrench=log.contact_wrench,
        base_wrench=log.base_wrench,
        phase=log.phase,
        metrics=experiment_metrics(log, arm=_true_arm(a.plant)),
        q0=a.q0,
        kc=a.kc,
        hole_offset=a.offset,
        seed=run.seed,
        compensation=a.critic is not None,
        log=log,
        critic=a.critic,
        scenario=a.scenario,
        base=run.base,
        transition=a.task.transition,
    )


@dataclass(frozen=True)
class Table3:
    """Table 3 of the paper beside ours.

    Attributes:
        rows: per experiment (the keys "1", "2", "3"), ours and the paper's side by side:
            "transition_peak", "sudden_change" (transition peak - F_d),
            "transition_base_force", "peak_base_force" (whole run) [N]; "reduction_sudden",
            "reduction_base" [-] (None where undefined); and the paper's
            "paper_transition_peak" (114, 77, 38 N), "paper_sudden_change" (84, 47, 8 N),
            "paper_transition_base_force" (1086, 534, 500 N), "paper_reduction_sudden",
            "paper_reduction_base" [-] (`paper.TABLE3`).
    """

    rows: dict

    def markdown(self) -> str:
        """The table as Markdown, its headers from `METRICS`, with a footnote for every "/"."""
        sudden, base = metric_header("sudden_change"), metric_header("transition_base_force")
        contact = metric_header("transition_peak")
        head = (
            f"| experiment | {contact} (paper) | {sudden} | reduction of the sudden change "
            f"vs 1 (paper) | {base} (paper) | reduction of the base force vs 1 (paper) |"
            "\n|---|---|---|---|---|---|"
        )
        lines = [head]
        notes: dict[str, str] = {}

        def pct(x: float | None, why: str) -> str:
            if x is None or not np.isfinite(x):
                mark = "/" + "ᵃᵇ"[list(_FOOTNOTES).index(why)]
                notes[mark] = _FOOTNOTES[why]
                return mark
            return f"{100 * x:.0f}%"

        for key, r in self.rows.items():
            ours = "reference" if key == "1" else "undefined"
            lines.append(
                f"| {key} | {r['transition_peak']:.1f} ({r['paper_transition_peak']:.0f}) | "
                f"{r['sudden_change']:.1f} | {pct(r['reduction_sudden'], ours)} "
                f"({pct(r['paper_reduction_sudden'], 'reference')}) | "
                f"{r['transition_base_force']:.1f} ({r['paper_transition_base_force']:.0f}) | "
                f"{pct(r['reduction_base'], 'reference')} "
                f"({pct(r['paper_reduction_base'], 'reference')}) |"
            )
        if notes:
            lines.append("")
            lines += [f"{mark}: {notes[mark]}  " for mark in sorted(notes)]
        return "\n".join(lines)


_FOOTNOTES = {
    "reference": "no reduction: experiment 1 is the reference the reductions are taken against.",
    "undefined": "undefined: experiment 1's transition contact peak stays below F_d = 30 N "
    "(its sudden change is not positive), so the ratio has no meaning.",
}


def table3(
    results: Mapping[int, ExperimentResult] | Sequence[ExperimentResult], force: float = 30.0
) -> Table3:
    """Table 3 from experiments 1-3: transition peaks and reductions against experiment 1.

    The paper's event is the transition at the end of the search (`ExperimentMetrics`): its
    contact peak (the paper's "sudden change" column prints it: 114, 77, 38 N; its sudden
    changes, peak - F_d, are 84, 47, 8 N) and the base
    force "at the moment of collision". The reductions follow the paper's own arithmetic
    (docs/paper-deviations.md): the sudden change as 1 - (peak_n - F_d) / (peak_1 - F_d), the
    base force as 1 - peak_n / peak_1. The first is undefined (None) when experiment 1's
    transition peak stays below F_d.

    Args:
        results: a mapping {1: ExperimentResult, 2: ..., 3: ...} or a sequence of them.
    """
    by_n: Mapping[int, ExperimentResult] = (
        results if isinstance(results, Mapping) else {r.n: r for r in results}
    )
    if 1 not in by_n:
        raise ConfigurationError("table3 needs experiment 1 as the reference")
    ref = by_n[1].metrics
    rows = {}
    for key in sorted(by_n):
        m = by_n[key].metrics
        p = paper.TABLE3[str(key)]
        rows[str(key)] = {
            "transition_peak": m.transition_peak,
            "sudden_change": m.sudden_change,
            "transition_base_force": m.transition_base_force,
            "peak_base_force": m.peak_base_force,
            # undefined when experiment 1 never overshot F_d in its transition
            "reduction_sudden": None
            if key == 1 or not ref.sudden_change > 0
            else 1.0 - m.sudden_change / ref.sudden_change,
            "reduction_base": None
            if key == 1 or not ref.transition_base_force > 0
            else 1.0 - m.transition_base_force / ref.transition_base_force,
            "paper_transition_peak": p["transition_peak"],
            "paper_sudden_change": p["sudden_change"],
            "paper_transition_base_force": p["transition_base_force"],
            "paper_reduction_sudden": p.get("reduction_sudden"),
            "paper_reduction_base": p.get("reduction_base"),
        }
    return Table3(rows)


def plot_experiment(result: ExperimentResult, folder: str | Path) -> list[Path]:
    """The paper's figures of one experiment: contact force and base disturbance against time.

    Writes ``fig{a}_contact_exp{n}.png`` and ``fig{b}_base_exp{n}.png`` (a, b = 6, 7 / 9, 10 /
    11, 12) into `folder` atomically; returns their paths.
    """
    folder = Path(folder)
    a, b = FIGURES[result.n]
    t, w, fb = result.t, result.contact_wrench, result.base_wrench
    paths = []
    f = np.linalg.norm(w[:, :3], axis=1)
    contact: list[_Curve] = [("|f| contact", f, None), ("f_z (plate normal)", w[:, 2], None)]
    lines = [(30.0, "k", "--", "F_d = 30 N"), (paper.SENSOR_RANGE, "r", ":", "sensor range 100 N")]
    paths.append(
        _timeline(t, result.phase, contact, lines, "contact force [N]",
                  f"Fig. {a}: contact force, experiment {result.n}",
                  folder / f"fig{a}_contact_exp{result.n}.png")
    )  # fmt: skip
    base: list[_Curve] = [(f"F_{lab}", fb[:, i], None) for i, lab in enumerate("xyz")]
    base.append(("|F|", np.linalg.norm(fb[:, :3], axis=1), "k"))
    paths.append(
        _timeline(t, result.phase, base, [], "base force [N]",
                  f"Fig. {b}: disturbance of the base, experiment {result.n}",
                  folder / f"fig{b}_base_exp{result.n}.png")
    )  # fmt: skip
    return paths


_Curve = tuple[str, np.ndarray, "str | None"]
"""(label, values (N,), colour or None) of one line of a figure."""


def _timeline(
    t: np.ndarray,
    phase: np.ndarray,
    curves: list[_Curve],
    lines: list[tuple[float, str, str, str]],
    ylabel: str,
    title: str,
    path: Path,
) -> Path:
    """One force-against-time figure with the phases shaded, written atomically."""
    from ._io import atomic_savefig, new_figure

    fig = new_figure((7, 3.2))
    ax = fig.subplots()
    for label, values, colour in curves:
        colour_kw: dict[str, Any] = {"color": colour} if colour else {}
        ax.plot(t, values, lw=0.8, label=label, **colour_kw)
    for level, colour, style, label in lines:
        ax.axhline(level, color=colour, ls=style, lw=0.7, label=label)
    _shade_phases(ax, t, phase)
    ax.set(xlabel="t [s]", ylabel=ylabel, title=title)
    ax.legend(fontsize=7, loc="upper left")
    return atomic_savefig(fig, path)


_PHASE_COLOURS = {
    "settle": "#f4e3c1",
    "search": "#dbe8f6",
    "insertion": "#dcefd9",
    "backoff": "#f6d5d5",
    "done": "#eeeeee",
}


def _shade_phases(ax: Axes, t: np.ndarray, phase: np.ndarray) -> None:
    for name, colour in _PHASE_COLOURS.items():
        mask = phase == name
        if mask.any():
            ax.axvspan(t[mask][0], t[mask][-1], color=colour, alpha=0.6, lw=0, label=name)
