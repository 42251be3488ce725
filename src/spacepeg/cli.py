"""The ``spacepeg`` command: reproduce the paper, optimise, simulate, view, write the URDF.

Every `SpacepegError` and every bad argument becomes one line on stderr and exit code 2;
result files are written atomically, so nothing a user saved is left half-written.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from dataclasses import asdict, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import numpy as np

from .errors import ConfigurationError, SpacepegError

if TYPE_CHECKING:
    from .experiments import ExperimentMetrics, ExperimentResult
    from .model import Arm
    from .optimize import StiffnessOptimum
    from .task import TaskSettings

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit code 2) instead of usage plus message."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def _integer(name: str, minimum: int) -> Callable[[str], int]:
    """An argparse type: an integer >= `minimum`, its error naming the value."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} {text!r} is not an integer") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{name} {value} must be >= {minimum}")
        return value

    return parse


_seed = _integer("seed", 0)
_positive_int = _integer("count", 1)

SCENARIOS = ("paper", "seed")
"""--scenario's words: `experiments.SCENARIOS` (kept here so that --help needs no import)."""

PAPER_SCENARIO_WORDS = "the hole found after 1 s of spiral search, about 7.4 s into the run"
"""How the paper's scenario is said everywhere (--help, README): `scenarios.PAPER_SEARCH_TIME`
of search after the landing; tests/test_cli.py holds both figures to a run."""

WORLD_TARGET_WARNING = (
    "spacepeg: warning: with the plate fixed in the world, the press is an external force on "
    "the free bus: it turns the bus by tens of degrees and the search does not find the hole "
    "(docs/floating.md); --target bus puts the plate on the bus"
)
"""What `simulate --base floating --target world` says before it runs."""

OFFSET_BOUND_WORDS = (
    "at most 12.43 mm from x_dst: the spiral's reach (8.32 mm) plus the contact's capture "
    "range (4.11 mm)"
)
"""--offset's bound (`scenarios.hole_offset_range`), in words --help can give without importing
the model; tests/test_cli.py holds the figures to the function."""


def _millimetres(text: str) -> float:
    """An argparse type: a finite number [mm], its error naming the value."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"offset {text!r} mm is not a number") from None
    if not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"offset {text} mm must be a finite number")
    return value


class _Replaced(argparse.Action):
    """A removed option: its use is one line naming the option that replaced it."""

    def __call__(self, parser: argparse.ArgumentParser, *_: object) -> None:
        parser.error("--paper was replaced by --scenario paper (the default)")


def _output_folder(path: str | Path) -> Path:
    """Prove `path` can be written as a folder before any long work starts; nothing is created
    (`_make_folder` does that when the results are written)."""
    from ._io import check_output_folder

    return check_output_folder(path)


def _make_folder(path: Path) -> Path:
    """Create the output folder checked by `_output_folder`, when there is something to write."""
    from ._io import make_output_folder

    return make_output_folder(path)


def _output_file(path: str | Path) -> Path:
    """Prove the file `path` can be written (not a folder, writable folder) before any work."""
    from ._io import check_output_file

    return check_output_file(path)


def _optimum_json(opt: StiffnessOptimum) -> dict:
    return {
        "q_deg": np.rad2deg(opt.q).round(6).tolist(),
        "kc": np.asarray(opt.kc).round(3).tolist(),
        "flexibility": float(opt.flexibility),
        "flexibility_initial": float(opt.flexibility_initial),
        "pose_error_mm": float(opt.pose_error[0] * 1e3),
        "pose_error_deg": float(np.rad2deg(opt.pose_error[1])),
    }


def _print_metrics(columns: dict[str, ExperimentMetrics]) -> None:
    """The short table of `experiments.metrics_table` (every metric is in the JSON files)."""
    from .experiments import metrics_table

    print(metrics_table(columns))


def _scenario(args: argparse.Namespace) -> str | tuple[float, float]:
    """`run_experiment`'s hole_offset from --scenario (default "paper") and --offset [mm]."""
    offset = getattr(args, "offset", None)
    if offset is not None:
        if args.scenario is not None:
            raise ConfigurationError(
                f"--scenario {args.scenario} and --offset exclude each other; give one"
            )
        return (offset[0] * 1e-3, offset[1] * 1e-3)
    return str(args.scenario or "paper")


# ------------------------------------------------------------------------------- commands
def _own_arm_options(p: argparse.ArgumentParser) -> None:
    """--urdf, --tool, --lock, --posture: an arm of one's own (docs/own-arm.md)."""
    p.add_argument("--urdf", default=None, metavar="FILE",
                   help="your own serial arm's URDF (default: the paper's arm)")  # fmt: skip
    p.add_argument("--tool", default=None, metavar="FRAME",
                   help="the URDF frame at the peg's tip (required with --urdf)")  # fmt: skip
    p.add_argument("--lock", nargs="+", default=None, metavar="JOINT",
                   help="URDF joints to freeze at zero and remove (gripper fingers)")  # fmt: skip
    p.add_argument("--posture", type=float, nargs="+", default=None, metavar="DEG",
                   help="the start posture in degrees, one angle per joint (default: q_ini1 for "
                   "the paper's arm, spacepeg.design_posture for your own)")  # fmt: skip


def _own_arm(args: argparse.Namespace) -> tuple[Any, tuple[float, ...] | None]:
    """(the `Arm` of --urdf/--tool/--lock or None, the --posture [rad] or None)."""
    from .model import Arm

    urdf, tool, lock = getattr(args, "urdf", None), getattr(args, "tool", None), args.lock
    if urdf is None and (tool is not None or lock):
        raise ConfigurationError(
            "--tool and --lock name a frame and joints of --urdf FILE; give it"
        )
    arm = None
    if urdf is not None:
        if tool is None:
            raise ConfigurationError(f"--urdf {urdf} needs --tool FRAME (the peg's tip)")
        arm = Arm.from_urdf(urdf, tool, locked_joints=lock)
    degrees = getattr(args, "posture", None)
    posture = None if degrees is None else tuple(np.deg2rad(degrees).tolist())
    return arm, posture


def _arm_fields(args: argparse.Namespace, *, shipped: bool = False) -> dict[str, Any]:
    """The set-up's arm and posture fields of --urdf/--posture (none given: none); `shipped`:
    the arm without its meshes (`arms.without_geometry`), for set-ups sent to workers."""
    from .arms import without_geometry

    arm, posture = _own_arm(args)
    if shipped and arm is not None:
        arm = without_geometry(arm)
    return {k: v for k, v in (("arm", arm), ("posture", posture)) if v is not None}


def _start_posture(arm: Any, posture: tuple[float, ...] | None) -> np.ndarray:
    """The posture [rad] an optimisation starts from: --posture, q_ini1, or the design's."""
    from . import paper
    from .arms import design_posture

    if posture is not None:
        from .experiments import paper_arm

        return (paper_arm() if arm is None else arm).check_q(posture, "--posture", limits=True)
    return paper.Q_INI1.copy() if arm is None else design_posture(arm)


def _cmd_model(args: argparse.Namespace) -> int:
    from .model import Arm

    print(Arm.paper().describe())
    return 0


def _cmd_urdf(args: argparse.Namespace) -> int:
    from .dh import build_urdf, paper_dh_table, write_urdf

    path = _output_file(args.out)
    print(f"wrote {write_urdf(build_urdf(paper_dh_table()), path)}")
    return 0


def _cmd_optimize(args: argparse.Namespace) -> int:
    from . import paper
    from .experiments import paper_arm
    from .optimize import PSOSettings, optimize_stiffness, plot_convergence, plot_posture

    folder = _output_folder(args.out) if args.out else None
    own, posture = _own_arm(args)
    arm = paper_arm() if own is None else own
    q0 = _start_posture(own, posture)
    opt = optimize_stiffness(
        arm, q0, kc_bounds=paper.KC_BOUNDS, pso=PSOSettings.paper(),
        seed=args.seed, progress=True,
    )  # fmt: skip
    if own is not None or posture is not None:
        print(opt.note)
    info = _optimum_json(opt)
    print(f"optimised posture q [deg]: {np.round(info['q_deg'], 2).tolist()}")
    print(f"optimised gains K_C [N m/rad]: {np.round(info['kc'], 0).tolist()}")
    print(
        f"task flexibility {opt.flexibility:.4e} m/N "
        f"({opt.flexibility / opt.flexibility_initial:.2f}"
        f" x the initial {opt.flexibility_initial:.4e}); pose error {info['pose_error_mm']:.2e} mm"
    )
    if folder is not None:
        _make_folder(folder)
        written = [
            opt.save(folder / "optimum.json"),
            plot_convergence(opt, folder / "fig8a_convergence.png"),
            plot_posture(arm, q0, opt.q, np.full(arm.n, paper.KC_INITIAL[0]), opt.kc,
                         folder / "fig8b_posture.png"),
        ]  # fmt: skip
        print("wrote " + ", ".join(str(p) for p in written))
    return 0


def _attitude(args: argparse.Namespace) -> Any:
    """The `--attitude-control` flag as an `AttitudeControl()`, or None."""
    if not args.attitude_control:
        return None
    from .plant import AttitudeControl

    return AttitudeControl()


def _cmd_simulate(args: argparse.Namespace) -> int:
    from ._io import atomic_write_json
    from .experiment_setup import ExperimentSetup
    from .experiments import plot_experiment, run_experiment
    from .optimize import StiffnessOptimum

    # every input is checked before anything is created or run
    if args.no_compensation and args.experiment != 3:
        raise ConfigurationError(
            f"--no-compensation removes experiment 3's zero-sum term; experiment "
            f"{args.experiment} has none (expected --experiment 3)"
        )
    if args.optimum and args.experiment == 1:
        raise ConfigurationError(
            "--optimum is used by experiments 2 and 3; experiment 1 runs at q_ini1"
        )
    arm, posture = _own_arm(args)
    setup = ExperimentSetup(
        args.experiment, seed=args.seed, hole_offset=_scenario(args),
        compensation=not args.no_compensation, base=args.base, joints=args.joints,
        target=args.target, attitude_control=_attitude(args), task=_task(args),
        arm=arm, posture=posture,
    )  # fmt: skip
    if args.optimum:
        setup = replace(setup, optimum=StiffnessOptimum.load(args.optimum))
    folder = _output_folder(args.out) if args.out else None
    if args.base == "floating" and setup.target_name == "world":
        print(WORLD_TARGET_WARNING, file=sys.stderr, flush=True)
    result = run_experiment(setup, progress=True)
    offset = np.round(result.hole_offset * 1e3, 2).tolist()
    print(f"hole offset from x_dst: {offset} mm (scenario {result.scenario})")
    n = args.experiment
    title = f"experiment {n}" + (", no compensation" if args.no_compensation else "")
    _print_metrics({title: result.metrics})
    if folder is not None:
        _make_folder(folder)
        written = plot_experiment(result, folder)
        written.append(atomic_write_json(folder / "metrics.json", result.metrics.as_json()))
        written.append(result.save(folder / f"experiment{n}.npz"))
        print("wrote " + ", ".join(str(p) for p in written) + " (metrics.json: every metric)")
    else:
        print("(--out DIR writes every metric to DIR/metrics.json, with the figures)")
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    from .experiment_setup import ExperimentSetup
    from .experiments import paper_arm, run_experiment

    setup = ExperimentSetup(args.experiment, seed=args.seed, hole_offset=_scenario(args))
    path = _output_file(args.html) if args.html else None
    result = run_experiment(setup, progress=True)
    arm = paper_arm()
    if path is not None:
        from .viz import export_html

        print(f"wrote {export_html(arm, result.log, path)}")
        return 0
    return _live_view(arm, result)


def _live_view(arm: Arm, result: ExperimentResult) -> int:
    import time

    from . import paper
    from .stiffness import compliance
    from .viz import Viewer

    with Viewer(arm, environment=result.log.environment) as viewer:
        viewer.frame(result.q0)
        viewer.show_ellipsoid(result.q0, compliance(arm, result.q0, result.kc).total)
        if result.n != 1:  # the optimum as the arm, q_ini1 as a ghost beside it
            viewer.compare(result.q0, paper.Q_INI1)
        print(f"meshcat viewer at {viewer.url()} (Ctrl-C to quit)")
        try:
            while True:
                viewer.play(result.log)
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from . import __version__, paper
    from ._io import atomic_write_json, atomic_write_text, strict_json
    from .control import SlidingModeParams
    from .critic import CriticParams
    from .experiment_setup import ExperimentSetup
    from .experiments import (
        METRICS,
        TRANSITION_WINDOW,
        paper_optimum,
        plot_experiment,
        run_experiment,
        table3,
    )
    from .optimize import PSOSettings, plot_convergence, plot_posture

    folder = _output_folder(args.out)
    print("optimising posture and joint gains (Eqs. 20-24) ...")
    opt = paper_optimum(args.seed)
    info = _optimum_json(opt)
    print(
        f"  K_C = {np.round(info['kc'], 0).tolist()} N m/rad, flexibility "
        f"{opt.flexibility:.3e} m/N = {opt.flexibility / opt.flexibility_initial:.2f} x initial"
    )
    scenario = args.scenario or "paper"
    setups = {
        n: ExperimentSetup.paper(n, seed=args.seed, hole_offset=scenario, optimum=opt,
                                 task=_task(args))
        for n in (1, 2, 3)
    }  # fmt: skip
    results = {}
    for n, setup in setups.items():
        print(f"running experiment {n} ...")
        results[n] = run_experiment(setup, progress=True)
    print("running experiment 3 without the zero-sum compensation (ablation) ...")
    ablation = run_experiment(setups[3], compensation=False, progress=True)
    offset = np.round(results[1].hole_offset * 1e3, 2).tolist()
    print(f"\nhole offset from x_dst: {offset} mm (scenario {scenario}); every metric is in "
          f"{folder / 'results.json'}")  # fmt: skip
    columns = {f"experiment {n}": r.metrics for n, r in results.items()}
    _print_metrics({**columns, "3, no compensation": ablation.metrics})
    table = table3(results)
    print("\nTable 3, ours (the paper's in brackets):")
    print(table.markdown())
    _make_folder(folder)
    figures = [
        plot_convergence(opt, folder / "fig8a_convergence.png"),
        plot_posture(_arm(), paper.Q_INI1, opt.q, paper.KC_INITIAL, opt.kc,
                     folder / "fig8b_posture.png"),
    ]  # fmt: skip
    for r in results.values():
        figures += plot_experiment(r, folder)
    if results[3].critic is not None:
        figures.append(results[3].critic.plot(folder / "critic_training.png"))
    document = {
        "optimization": info,
        "metrics": {name: {"label": m.label, "unit": m.unit} for name, m in METRICS.items()},
        "experiments": {str(n): r.metrics.as_json() for n, r in results.items()},
        "ablation": {"3_without_compensation": ablation.metrics.as_json()},
        "table3": strict_json(table.rows),
        "paper": paper.TABLE3,
        "meta": {
            "version": __version__,
            "seed": args.seed,
            "scenario": scenario,
            "transition": args.transition,
            "hole_offset_mm": (results[1].hole_offset * 1e3).round(4).tolist(),
            "transition_window_s": TRANSITION_WINDOW,
            # the settings objects the runs used (their defaults come from `paper`)
            "parameters": {
                "pso": asdict(PSOSettings.paper()), "smc": asdict(SlidingModeParams()),
                "critic": asdict(CriticParams()),
                "kc_bounds": list(paper.KC_BOUNDS), "force_desired_N": 30.0,
                "control_rate_hz": paper.CONTROL_RATE,
                "measurement_rate_hz": paper.MEASUREMENT_RATE,
                "model_error": paper.MODEL_ERROR,
            },
        },
    }  # fmt: skip
    atomic_write_json(folder / "results.json", document)
    atomic_write_text(
        folder / "table3.md",
        "# Table 3: ours (the paper's in brackets)\n\n" + table.markdown() + "\n",
    )
    print(f"\nwrote {folder / 'results.json'}, {folder / 'table3.md'} and {len(figures)} figures")
    if args.view:
        return _live_view(_arm(), results[3])
    return 0


def _task(args: argparse.Namespace) -> TaskSettings:
    """The task of a command with a --transition option (the paper's reading by default)."""
    from .task import TaskSettings

    return TaskSettings(transition=args.transition)


_TRANSITIONS = ("hold", "release")  # task.TRANSITIONS, without importing the simulator


def _transition_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--transition", choices=_TRANSITIONS, default="hold",
                   help="hold: F_d kept through the transition and the insertion straight from "
                   "the measured tip (the paper's reading, default); release: F_d released as "
                   "the hole is found")  # fmt: skip


CAMPAIGN_SUMMARY = (
    "inserted",
    "jammed",
    "hole_found_time",
    "sudden_change",
    "transition_base_force",
    "peak_base_force",
)
"""The metrics `spacepeg campaign` prints; campaign.md and campaign.json hold all of them."""


def _cmd_campaign(args: argparse.Namespace) -> int:
    from ._io import atomic_write_json, atomic_write_text, strict_json
    from .campaign import (
        campaign_specs,
        cluster_description,
        compact,
        connect,
        plot_campaign,
        run_specs,
    )

    folder = _output_folder(args.out)
    dataset = folder / "campaign.parquet"
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    where = cluster_description(args.workers, args.scheduler)
    print(f"{_plural(args.seeds, 'seed')} x experiments 1-3"
          f"{' + ablation' if args.ablation else ''} on {where} ...")  # fmt: skip
    try:
        # the scheduler is reached (or the clear error given) before anything is written
        with connect(args.workers, args.scheduler) as client:
            specs = campaign_specs(seeds, ablation=args.ablation,
                                   **_arm_fields(args, shipped=True))  # fmt: skip
            result = run_specs(specs, dataset, client=client, resume=args.resume,
                               batch=args.batch)  # fmt: skip
    except KeyboardInterrupt:
        if dataset.is_dir():
            print(f"spacepeg: interrupted; finished runs are kept in {dataset} (continue with "
                  "--resume)", file=sys.stderr)  # fmt: skip
        else:
            print("spacepeg: interrupted before any run finished; nothing was written",
                  file=sys.stderr)  # fmt: skip
        return 130
    compact(dataset)
    print(result.markdown(CAMPAIGN_SUMMARY))
    atomic_write_json(folder / "campaign.json", strict_json(result.as_json()))
    title = (f"# Campaign over seeds {seeds.start}-{seeds.stop - 1}: mean ± standard deviation "
             "(median), from campaign.parquet")  # fmt: skip
    atomic_write_text(folder / "campaign.md", f"{title}\n\n{result.markdown()}\n")
    plot_campaign(result, folder / "campaign.png")
    print(f"wrote {dataset}, campaign.json, campaign.md (every metric) and campaign.png in "
          f"{folder}")  # fmt: skip
    return 0


def _plural(n: int, word: str) -> str:
    """ "1 seed", "3 seeds"."""
    return f"{n} {word}{'' if n == 1 else 's'}"


def _cmd_study(args: argparse.Namespace) -> int:
    from .study import run_study, write_report

    if args.report:
        folder = Path(args.out)
        if not (folder / "study.parquet").is_dir():
            raise ConfigurationError(
                f"{folder / 'study.parquet'} does not exist; expected a study folder "
                "(spacepeg study --out DIR first)"
            )
        target = Path(args.results)
        _make_folder(target.parent if str(target.parent) else Path("."))
        write_report(folder, target)
        print(f"wrote {target}, and claims.md, study.json and the figures in {folder}, from "
              f"{folder / 'study.parquet'}")  # fmt: skip
        return 0
    from .campaign import cluster_description, connect

    folder = _output_folder(args.out)
    command = "spacepeg study " + " ".join(sys.argv[2:] if args.argv is None else args.argv)
    print(f"the study on {cluster_description(args.workers, args.scheduler)} ...")
    try:
        # the scheduler is reached (or the clear error given) before anything is written
        with connect(args.workers, args.scheduler) as client:
            report = run_study(
                folder, seeds=args.seeds, designs=args.designs, offsets=args.offsets,
                epsilon_seeds=args.epsilon_seeds, plant_seeds=args.plant_seeds, client=client,
                resume=args.resume,
                command=command.strip(),
            )  # fmt: skip
    except KeyboardInterrupt:
        if (folder / "study.parquet").is_dir():
            print(f"spacepeg: interrupted; finished runs are kept in {folder / 'study.parquet'} "
                  "(continue with --resume)", file=sys.stderr)  # fmt: skip
        else:
            print("spacepeg: interrupted before any run finished; nothing was written",
                  file=sys.stderr)  # fmt: skip
        return 130
    print(report.claims_markdown())
    print(f"wrote {folder}/study.parquet, claims.md, study.json, flexibility.png, comparisons.png")
    return 0


def _arm() -> Arm:
    from .experiments import paper_arm

    return paper_arm()


# ------------------------------------------------------------------------------- parser
def _cluster_options(p: argparse.ArgumentParser) -> None:
    """--workers and --scheduler: where a campaign's runs go (`campaign.run_specs`)."""
    p.add_argument("--workers", type=_positive_int, default=None, metavar="W",
                   help="local worker processes (default: one per CPU)")  # fmt: skip
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="use this dask scheduler, e.g. tcp://10.0.0.5:8786 (default: "
                   "$SPACEPEG_SCHEDULER, else a local cluster)")  # fmt: skip


def _parser() -> argparse.ArgumentParser:
    from . import __version__
    from .plant.registry import REGISTRY

    parser = _Parser(
        prog="spacepeg",
        description="Peg-in-hole assembly with a space manipulator: equivalent stiffness "
        "optimisation and sliding-mode impedance control. x_dst is the paper's destination "
        "of the tool above the hole (Section 5.1), known to +-5 mm.",
    )
    parser.add_argument("--version", action="version", version=f"spacepeg {__version__}",
                        help="print the version and exit")  # fmt: skip
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    seed_help = (
        "seed of every random draw: the model errors, the critic's weights and, with "
        "--scenario seed, the hole offset (default 0)"
    )
    scenario_help = (
        f"where the true hole is: 'paper', the paper's scenario ({PAPER_SCENARIO_WORDS}; the "
        "default) or 'seed', drawn from the seed in the +-5 mm square about x_dst"
    )

    p = sub.add_parser("reproduce", help="the optimisation, the three experiments and Table 3")
    p.add_argument(
        "--out", default="results", metavar="DIR", help="output folder (default: results/)"
    )
    p.add_argument("--seed", type=_seed, default=0, metavar="N", help=seed_help)
    p.add_argument("--scenario", choices=SCENARIOS, default=None, help=scenario_help)
    _transition_option(p)
    p.add_argument("--view", action="store_true", help="then show experiment 3 in meshcat")
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("optimize", help="the particle-swarm optimisation of Eqs. 20-24")
    p.add_argument("--seed", type=_seed, default=0, metavar="N",
                   help="seed of the swarm's random draws (default 0)")  # fmt: skip
    p.add_argument("--out", default=None, metavar="DIR",
                   help="write optimum.json and Fig. 8(a), 8(b) into this folder")  # fmt: skip
    _own_arm_options(p)
    p.set_defaults(func=_cmd_optimize)

    p = sub.add_parser("simulate", help="one experiment of Section 5.2")
    p.add_argument("--experiment", type=int, choices=(1, 2, 3), required=True, metavar="N",
                   help="1: baseline at q_ini1, 2: impedance at the optimum, "
                   "3: sliding-mode impedance with zero-sum compensation")  # fmt: skip
    p.add_argument("--seed", type=_seed, default=0, metavar="N", help=seed_help)
    p.add_argument("--scenario", choices=SCENARIOS, default=None, help=scenario_help)
    p.add_argument("--offset", type=_millimetres, nargs=2, metavar=("X", "Y"), default=None,
                   help="the true hole's offset from x_dst instead of a scenario, in mm like "
                   f"every output (e.g. 3 -2); {OFFSET_BOUND_WORDS}")  # fmt: skip
    p.add_argument("--paper", nargs=0, action=_Replaced, help=argparse.SUPPRESS)
    p.add_argument("--no-compensation", action="store_true",
                   help="experiment 3 without the zero-sum term")  # fmt: skip
    _transition_option(p)
    p.add_argument("--optimum", default=None, metavar="FILE",
                   help="posture and gains of experiments 2, 3 from an optimum.json written "
                   "by 'spacepeg optimize --out' (default: optimise with the seed 0)")  # fmt: skip
    p.add_argument("--base", choices=REGISTRY["base"].names, default="fixed",
                   help="fixed (the paper's, default) or floating (a free 500 kg bus)")  # fmt: skip
    p.add_argument("--target", choices=REGISTRY["target"].names, default=None,
                   help="what carries the plate on a floating base: bus (the default there) or "
                   "world")  # fmt: skip
    p.add_argument("--attitude-control", action="store_true",
                   help="reaction-wheel attitude control of the floating bus "
                   "(default: a free bus)")  # fmt: skip
    p.add_argument("--joints", choices=REGISTRY["joints"].names, default="rigid",
                   help="rigid (the paper's, default) or flexible (elastic joints: the "
                   "stiffness model's K_T, the servo on the motors)")  # fmt: skip
    p.add_argument("--out", default=None, metavar="DIR",
                   help="write the figures, metrics.json and experimentN.npz (time series) "
                   "into this folder")  # fmt: skip
    _own_arm_options(p)
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("campaign", help="the experiments over many seeded hole offsets (dask)")
    p.add_argument("--seeds", type=_positive_int, default=20, metavar="N",
                   help="number of seeds (default 20)")  # fmt: skip
    p.add_argument("--first-seed", type=_seed, default=0, metavar="N",
                   help="the first seed; seeds run from it upwards (default 0)")  # fmt: skip
    _cluster_options(p)
    p.add_argument("--ablation", action="store_true",
                   help="also run experiment 3 without the zero-sum compensation")  # fmt: skip
    p.add_argument("--resume", action="store_true",
                   help="skip the runs already in DIR/campaign.parquet")  # fmt: skip
    p.add_argument("--batch", type=_positive_int, default=8, metavar="N",
                   help="runs per Parquet part file (default 8)")  # fmt: skip
    p.add_argument("--out", default="campaign", metavar="DIR",
                   help="output folder (default: campaign/)")  # fmt: skip
    _own_arm_options(p)
    p.set_defaults(func=_cmd_campaign)

    p = sub.add_parser("study", help="the paper's claims over many paired seeds, with CIs")
    p.add_argument("--seeds", type=_positive_int, default=200, metavar="N",
                   help="seeds per study arm (default 200)")  # fmt: skip
    p.add_argument("--designs", type=_integer("designs", 2), default=30, metavar="N",
                   help="stiffness designs of the flexibility hypothesis (default 30)")  # fmt: skip
    p.add_argument("--offsets", type=_positive_int, default=20, metavar="N",
                   help="hole offsets per design (default 20)")  # fmt: skip
    p.add_argument("--epsilon-seeds", type=_positive_int, default=50, metavar="N",
                   help="seeds of the sensitivity study arms (default 50)")  # fmt: skip
    p.add_argument("--plant-seeds", type=_integer("plant-seeds", 0), default=500, metavar="N",
                   help="seeds of the flexible-joint and floating study arms; 0: none "
                   "(default 500)")  # fmt: skip
    _cluster_options(p)
    p.add_argument("--resume", action="store_true", help="skip the runs already in DIR")
    p.add_argument("--out", default="study", metavar="DIR",
                   help="output folder (default: study/)")  # fmt: skip
    p.add_argument("--report", action="store_true",
                   help="only regenerate the results page, claims.md and the figures from "
                   "DIR/study.parquet")  # fmt: skip
    p.add_argument("--results", default="docs/results.md", metavar="FILE",
                   help="the page --report writes (default: docs/results.md)")  # fmt: skip
    p.set_defaults(func=_cmd_study)

    p = sub.add_parser("view", help="play an experiment back in meshcat (127.0.0.1)")
    p.add_argument("--experiment", type=int, choices=(1, 2, 3), default=3, metavar="N",
                   help="the experiment to play (default 3)")  # fmt: skip
    p.add_argument("--seed", type=_seed, default=0, metavar="N", help=seed_help)
    p.add_argument("--scenario", choices=SCENARIOS, default=None, help=scenario_help)
    p.add_argument("--html", default=None, metavar="FILE",
                   help="write a self-contained HTML file, not a live view")  # fmt: skip
    p.set_defaults(func=_cmd_view)

    p = sub.add_parser("model", help="print the paper's arm: joints, masses, tool pose at q_ini1")
    p.set_defaults(func=_cmd_model)

    p = sub.add_parser("urdf", help="write the URDF generated from the paper's DH table")
    p.add_argument("--out", default="space_manipulator.urdf", metavar="FILE",
                   help="output file (default: space_manipulator.urdf)")  # fmt: skip
    p.set_defaults(func=_cmd_urdf)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit code."""
    args = _parser().parse_args(argv)
    args.argv = argv
    try:
        return int(args.func(args) or 0)
    except SpacepegError as exc:
        print(f"spacepeg: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("spacepeg: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
