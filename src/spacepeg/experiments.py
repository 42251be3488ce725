"""The paper's three experiments (Section 5.2), their metrics and Table 3.

* Experiment 1: the disturbance-observer impedance baseline at Q_INI1 with K_C = 5000 N m/rad.
* Experiment 2: impedance control (Eqs. 25-26) at the optimiser's posture and gains.
* Experiment 3: sliding-mode impedance control with zero-sum compensation (Eqs. 27-44) at the
  same optimum; ``compensation=False`` removes the zero-sum term (the ablation).

Every experiment uses the same plant, environment, plan, 5 %-off controller model and hole
offset for a given seed; the impedance stiffness is K_m = C_A^-1 of its own posture and gains
(Eq. 25). Nothing is tuned per experiment.
"""

from __future__ import annotations

import functools
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from . import paper
from ._validate import as_vector
from .contact import Environment
from .control import (
    DisturbanceObserverImpedance,
    ImpedanceController,
    SlidingModeImpedanceController,
    SlidingModeParams,
)
from .critic import ZeroSumCritic
from .errors import ConfigurationError
from .model import Arm
from .optimize import StiffnessOptimum, optimize_stiffness
from .simulate import Scenario, SimulationLog, perturbed_arm, simulate_assembly
from .stiffness import compliance

__all__ = [
    "EXPERIMENTS",
    "ExperimentMetrics",
    "ExperimentResult",
    "Table3",
    "draw_hole_offset",
    "experiment_metrics",
    "paper_optimum",
    "plot_experiment",
    "run_experiment",
    "table3",
]

EXPERIMENTS = {
    1: "disturbance-observer impedance at q_ini1, K_C = 5000 N m/rad (ref. [29])",
    2: "impedance control at the optimised posture and gains (Eqs. 25-26)",
    3: "sliding-mode impedance with zero-sum compensation at the optimum (Eqs. 27-44)",
}

FIGURES = {1: (6, 7), 2: (9, 10), 3: (11, 12)}
"""The paper's figure numbers (contact force, base disturbance) of each experiment."""


@dataclass(frozen=True)
class ExperimentMetrics:
    """What Table 3 and the text of Section 5.2 report, measured on one run.

    Attributes:
        peak_contact_force: largest |f| of the contact force over the run [N].
        sudden_change: largest |f| after the hole is found minus F_d = 30 N (the paper's
            definition, docs/paper-deviations.md) [N]; NaN if the hole was not found.
        peak_base_force: largest |f| of the force the arm exerts on its base [N].
        force_rms_error_search: RMS of the plate-normal contact force minus F_d during the
            search [N]; NaN without a search phase.
        hole_found_time: [s]; NaN if not found.
        inserted: the peg reached its insertion depth.
    """

    peak_contact_force: float
    sudden_change: float
    peak_base_force: float
    force_rms_error_search: float
    hole_found_time: float
    inserted: bool

    def as_json(self) -> dict:
        """A JSON-ready dict (NaN becomes None)."""
        out = asdict(self)
        return {
            k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in out.items()
        }


@dataclass(frozen=True)
class ExperimentResult:
    """One experiment's run.

    Attributes:
        n: the experiment (1, 2 or 3).
        t: time [s], (N,).
        contact_wrench: environment on peg, world axes, about the tool tip [N; N m], (N, 6).
        base_wrench: the arm's wrench on its base, base frame [N; N m], (N, 6).
        phase: phase names, (N,).
        metrics: the `ExperimentMetrics`.
        q0: initial posture [rad]; kc: joint gains [N m/rad]; hole_offset: true hole offset
            from x_dst [m], (2,); seed; compensation: the zero-sum term was on.
        log: the full `SimulationLog`.
        critic: experiment 3's trained `ZeroSumCritic` (None otherwise).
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


def draw_hole_offset(seed: int, radius: float = paper.X_DST_UNCERTAINTY) -> np.ndarray:
    """The true hole's offset from x_dst [m], uniform over the disc of `radius` (seeded)."""
    rng = np.random.default_rng([int(seed), 5])
    r = radius * np.sqrt(rng.uniform())
    phi = rng.uniform(0.0, 2.0 * np.pi)
    return np.array([r * np.cos(phi), r * np.sin(phi)])


@functools.cache
def _paper_arm() -> Arm:
    return Arm.paper()


@functools.cache
def paper_optimum(seed: int = 0) -> StiffnessOptimum:
    """The optimiser's result with the paper's settings (Section 5.2), computed once per seed."""
    pso = paper.PSO
    return optimize_stiffness(
        _paper_arm(),
        paper.Q_INI1,
        kc_bounds=paper.KC_BOUNDS,
        n_particles=pso["n_particles"],
        iterations=pso["iterations"],
        inertia=pso["inertia"],
        c1=pso["c1"],
        c2=pso["c2"],
        seed=seed,
        progress=False,
    )


def experiment_metrics(log: SimulationLog, force: float = 30.0) -> ExperimentMetrics:
    """Table 3's metrics of one `SimulationLog` (F_d = `force` [N])."""
    f = np.linalg.norm(log.contact_wrench[:, :3], axis=1)
    fb = np.linalg.norm(log.base_wrench[:, :3], axis=1)
    found = log.hole_found_time
    after = log.t >= found if found is not None else np.zeros(len(f), bool)
    search = log.phase == "search"
    rms = (
        float(np.sqrt(np.mean((log.contact_wrench[search, 2] - force) ** 2)))
        if search.any()
        else np.nan
    )
    return ExperimentMetrics(
        peak_contact_force=float(f.max()) if len(f) else np.nan,
        sudden_change=float(f[after].max() - force) if after.any() else np.nan,
        peak_base_force=float(fb.max()) if len(fb) else np.nan,
        force_rms_error_search=rms,
        hole_found_time=float(found) if found is not None else np.nan,
        inserted=bool(log.inserted),
    )


def run_experiment(
    n: int,
    *,
    seed: int = 0,
    hole_offset=None,
    optimum: StiffnessOptimum | None = None,
    compensation: bool = True,
    progress: bool = False,
    design=None,
    sliding_mode: SlidingModeParams | None = None,
) -> ExperimentResult:
    """Run experiment `n` (1, 2 or 3) of Section 5.2.

    Args:
        n: the experiment.
        seed: draws the hole offset (unless given), the controller model's 5 % errors and the
            critic's initial weights; the same seed gives the same draws in all experiments.
        hole_offset: the true hole's (x, y) offset from x_dst [m]; None draws it from `seed`.
        optimum: the posture and gains of experiments 2 and 3; None uses `paper_optimum()`.
        compensation: experiment 3 with (True) or without (False) the zero-sum term.
        progress: show a progress bar over simulated time.
        design: (q0 [rad] shape (7,), kc [N m/rad] shape (7,)) overriding the posture and
            gains of any experiment; None keeps the experiment's own (Q_INI1 with K_C = 5000
            for experiment 1, `optimum` for 2 and 3). Experiment 2 at (Q_INI1, K_C = 5000)
            isolates the stiffness optimisation from the controller.
        sliding_mode: experiment 3's `SlidingModeParams` (None: the paper's, `paper.SMC`).
    """
    if n not in EXPERIMENTS:
        raise ConfigurationError(f"experiment {n!r} is unknown; expected one of 1, 2, 3")
    if int(seed) != seed or seed < 0:
        raise ConfigurationError(f"seed {seed!r} must be a non-negative integer")
    offset = (
        draw_hole_offset(seed) if hole_offset is None else as_vector(hole_offset, "hole_offset", 2)
    )
    arm = _paper_arm()
    if design is not None:
        if len(design) != 2:
            raise ConfigurationError(f"design has {len(design)} parts; expected (q0, kc)")
        q0 = arm.check_q(design[0], "design q0", limits=True)
        kc = as_vector(design[1], "design kc", arm.n)
        if np.any(kc <= 0):
            raise ConfigurationError(f"design kc = {kc} N m/rad; expected gains > 0")
    elif n == 1:
        q0, kc = paper.Q_INI1.copy(), paper.KC_INITIAL.copy()
    else:
        opt = optimum if optimum is not None else paper_optimum()
        q0, kc = np.asarray(opt.q, float), np.asarray(opt.kc, float)
    stiffness = compliance(arm, q0, kc).stiffness
    model = perturbed_arm(arm, paper.MODEL_ERROR, seed=seed)
    critic = None
    if n == 1:
        controller = DisturbanceObserverImpedance(model, stiffness)
    elif n == 2:
        controller = ImpedanceController(model, stiffness)
    else:
        critic = ZeroSumCritic(seed=seed) if compensation else None
        controller = SlidingModeImpedanceController(
            model, stiffness, params=sliding_mode, critic=critic
        )
    env = Environment.default(center=paper.X_DST_POSITION[:2] + offset)
    log = simulate_assembly(arm, controller, Scenario(q0=q0, environment=env), progress=progress)
    return ExperimentResult(
        n=n,
        t=log.t,
        contact_wrench=log.contact_wrench,
        base_wrench=log.base_wrench,
        phase=log.phase,
        metrics=experiment_metrics(log),
        q0=q0,
        kc=kc,
        hole_offset=offset,
        seed=int(seed),
        compensation=bool(compensation) if n == 3 else False,
        log=log,
        critic=critic,
    )


@dataclass(frozen=True)
class Table3:
    """Table 3 of the paper beside ours.

    Attributes:
        rows: per experiment {"sudden_change", "peak_base_force", "reduction_sudden",
            "reduction_base", "paper_sudden_change", "paper_peak_base_force", ...}.
    """

    rows: dict

    def markdown(self) -> str:
        """The table as Markdown."""
        head = (
            "| experiment | contact peak after hole found [N] (paper) | sudden change "
            "peak - F_d [N] | reduction vs 1 (paper) | base force peak [N] (paper) | "
            "reduction vs 1 (paper) |\n|---|---|---|---|---|---|"
        )
        lines = [head]
        for key, r in self.rows.items():

            def pct(x):
                return "/" if x is None or not np.isfinite(x) else f"{100 * x:.0f}%"

            lines.append(
                f"| {key} | {r['contact_after_found']:.1f} ({r['paper_sudden_change']:.0f}) | "
                f"{r['sudden_change']:.1f} | {pct(r['reduction_sudden'])} "
                f"({pct(r['paper_reduction_sudden'])}) | {r['peak_base_force']:.1f} "
                f"({r['paper_peak_base_force']:.0f}) | {pct(r['reduction_base'])} "
                f"({pct(r['paper_reduction_base'])}) |"
            )
        return "\n".join(lines)


def table3(results, force: float = 30.0) -> Table3:
    """Table 3 from experiments 1-3: peaks and reductions against experiment 1.

    The reductions follow the paper's own arithmetic (docs/paper-deviations.md): the sudden
    change as 1 - (peak_n - F_d) / (peak_1 - F_d), the base force as 1 - peak_n / peak_1. The
    first is undefined (None) when experiment 1's peak after the hole is found stays below F_d.

    Args:
        results: a mapping {1: ExperimentResult, 2: ..., 3: ...} or a sequence of them.
    """
    by_n = results if isinstance(results, dict) else {r.n: r for r in results}
    if 1 not in by_n:
        raise ConfigurationError("table3 needs experiment 1 as the reference")
    ref = by_n[1].metrics
    rows = {}
    for key in sorted(by_n):
        m = by_n[key].metrics
        p = paper.TABLE3[str(key)]
        rows[str(key)] = {
            "contact_after_found": m.sudden_change + force,
            "sudden_change": m.sudden_change,
            "peak_base_force": m.peak_base_force,
            # undefined when experiment 1 never overshot F_d after the hole was found
            "reduction_sudden": None
            if key == 1 or not ref.sudden_change > 0
            else 1.0 - m.sudden_change / ref.sudden_change,
            "reduction_base": None if key == 1 else 1.0 - m.peak_base_force / ref.peak_base_force,
            "paper_sudden_change": p["sudden_change"],
            "paper_peak_base_force": p["peak_base_force"],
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
    contact = [("|f| contact", f, None), ("f_z (plate normal)", w[:, 2], None)]
    lines = [(30.0, "k", "--", "F_d = 30 N"), (paper.SENSOR_RANGE, "r", ":", "sensor range 100 N")]
    paths.append(
        _timeline(t, result.phase, contact, lines, "contact force [N]",
                  f"Fig. {a}: contact force, experiment {result.n}",
                  folder / f"fig{a}_contact_exp{result.n}.png")
    )  # fmt: skip
    base = [(f"F_{lab}", fb[:, i], None) for i, lab in enumerate("xyz")]
    base.append(("|F|", np.linalg.norm(fb[:, :3], axis=1), "k"))
    paths.append(
        _timeline(t, result.phase, base, [], "base force [N]",
                  f"Fig. {b}: disturbance of the base, experiment {result.n}",
                  folder / f"fig{b}_base_exp{result.n}.png")
    )  # fmt: skip
    return paths


def _timeline(t, phase, curves, lines, ylabel, title, path) -> Path:
    """One force-against-time figure with the phases shaded, written atomically."""
    from ._io import atomic_savefig, new_figure

    fig = new_figure((7, 3.2))
    ax = fig.subplots()
    for label, values, colour in curves:
        ax.plot(t, values, lw=0.8, label=label, **({"color": colour} if colour else {}))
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
    "done": "#eeeeee",
}


def _shade_phases(ax, t, phase) -> None:
    for name, colour in _PHASE_COLOURS.items():
        mask = phase == name
        if mask.any():
            ax.axvspan(t[mask][0], t[mask][-1], color=colour, alpha=0.6, lw=0, label=name)
