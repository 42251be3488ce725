"""Beyond the paper: the study's claims rerun on another arm, with paired seeds and CIs.

The paper's claims (docs/results.md) were measured on the paper's arm. This script runs the
same claims' arms on another arm (the Franka Panda by default, xarm7, or any URDF): experiments
1, 2 and 3 and experiment 3 without the zero-sum compensation, under both readings of the
transition ("hold" and "release"), over the same seeds, so every comparison is paired; and
experiments 1-3 on the free-floating bus (the plate on the bus, the paper's reading only).

Everything is the toolkit's own machinery: the set-ups are `ExperimentSetup(n, arm=arm,
posture=q0)` (the task placed from the arm, its gains by `arms.arm_gains`, the guards relative
to it), experiments 2 and 3 run at the paper's swarm's optimum from q0 (`arm_optimum`, pinned
into each set-up as the study pins its own), the runs go through `campaign.run_specs` (dask,
Parquet rows), and the statistics are the study's `paired_comparison` (percentile bootstrap,
seeded) and `verdict` (`study.VERDICT_RULE`). The paper's arm's figures are read from the
committed study (docs/study/study.json) and printed next to the arm's.

Writes OUT/rows.parquet (the runs), OUT/own-arm-study.json (every comparison) and
OUT/own-arm-study.md (the tables), and prints the Markdown and the wall time.

Usage::

    python benchmarks/own_arm_study.py --arm panda --seeds 300 --floating-seeds 100 \
        --workers 2 --out own-arm-panda
    python benchmarks/own_arm_study.py --urdf my_arm.urdf --tool tool0 --seeds 200
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from spacepeg._io import atomic_write_json, atomic_write_text, strict_json
from spacepeg.arms import arm_identity, design_posture, without_geometry
from spacepeg.campaign import RunSpec, compact, run_specs
from spacepeg.experiment_setup import ExperimentSetup, arm_optimum
from spacepeg.model import Arm, example_robot_package_dir, example_robot_urdf
from spacepeg.study import VERDICT_RULE, paired_comparison, transition_columns, verdict
from spacepeg.task import TRANSITIONS, TaskSettings

PANDA_TCP = pin.SE3(pin.utils.rotate("z", -np.pi / 4), np.array([0.0, 0.0, 0.1034]))
"""panda_link8 -> the Franka hand's tool centre point."""

PRESETS = {
    "panda": dict(urdf="panda_description/urdf/panda.urdf", tool="panda_link8",
                  offset=PANDA_TCP, lock=["panda_finger_joint1", "panda_finger_joint2"]),
    "xarm7": dict(urdf="xarm_description/urdf/xarm7.urdf", tool="link_eef", offset=None,
                  lock=[]),
}  # fmt: skip
"""The example-robot-data arms the script knows by name (the arms of tests/test_own_arm.py)."""

CLAIM_ARMS = ("1", "2", "3", "3-no-compensation")
FLOATING_ARMS = ("1-floating", "2-floating", "3-floating")

COMPARISONS = {
    "3 vs 1": ("3", "1"),
    "3 vs 2": ("3", "2"),
    "2 vs 1": ("2", "1"),
    "3 vs 3-no-compensation": ("3", "3-no-compensation"),
}
"""name -> (treated, reference), as the study's `COMPARISONS` of the same names."""

CLAIMS = [
    # (claim, comparison, role, the paper's figure p or None (direction only), its text)
    ("the sudden change is reduced by 90 % (3 vs 1)", "3 vs 1", "transition", 0.90, "90 %"),
    ("the sudden change falls from experiment 2 to 3 (3 vs 2)", "3 vs 2", "transition", None,
     "47 -> 8 N"),
    ("the sudden change is reduced by 47 % (2 vs 1)", "2 vs 1", "transition", 0.47, "47 %"),
    ("the base force is reduced by 54 % (3 vs 1)", "3 vs 1", "transition_base", 0.54, "54 %"),
    ("the base force falls from experiment 2 to 3 (3 vs 2)", "3 vs 2", "transition_base", None,
     "534 -> 500 N"),
    ("the base force is reduced by 51 % (2 vs 1)", "2 vs 1", "transition_base", 0.51, "51 %"),
    ("the zero-sum compensation lowers the sudden change (3 vs 3 without it)",
     "3 vs 3-no-compensation", "transition", None, "direction only"),
]  # fmt: skip
"""The claims checked, as the study's claims table states them (`study._claims`); the
paper's figures for 3 vs 2 are its Table 3's, which it quotes as no reduction."""

ROLE_LABEL = {
    "transition": "sudden change",
    "transition_base": "base force at the transition",
    "peak_contact": "whole-run contact peak",
    "peak_base": "whole-run base peak",
}


def build_arm(args: argparse.Namespace) -> Arm:
    """The arm of --arm or --urdf/--tool/--lock."""
    if args.urdf is not None:
        if args.tool is None:
            sys.exit("--urdf needs --tool FRAME (the peg's tip)")
        return Arm.from_urdf(args.urdf, args.tool, locked_joints=args.lock or None)
    p = PRESETS[args.arm]
    return Arm.from_urdf(example_robot_urdf(p["urdf"]), p["tool"], tool_offset=p["offset"],
                         locked_joints=p["lock"] or None,
                         package_dirs=[example_robot_package_dir()])  # fmt: skip


def study_specs(
    arm: Arm, q0: np.ndarray, seeds: int, floating_seeds: int
) -> tuple[list[RunSpec], dict]:
    """The runs: `CLAIM_ARMS` under both readings over `seeds` seeds, `FLOATING_ARMS` under
    "hold" over `floating_seeds`; and the optimum they run at (as JSON)."""
    optimum = arm_optimum(arm, q0)
    base = {
        "1": ExperimentSetup(1, arm=arm, posture=q0),
        "2": ExperimentSetup(2, arm=arm, posture=q0, optimum=optimum),
        "3": ExperimentSetup(3, arm=arm, posture=q0, optimum=optimum),
        "3-no-compensation": ExperimentSetup(
            3, arm=arm, posture=q0, optimum=optimum, compensation=False
        ),
    }
    for n in (1, 2, 3):
        base[f"{n}-floating"] = replace(base[str(n)], base="floating")
    specs = []
    for reading in TRANSITIONS:
        task = TaskSettings(transition=reading)
        labels = CLAIM_ARMS + (FLOATING_ARMS if reading == "hold" else ())
        for label in labels:
            setup = base[label]
            count = floating_seeds if label in FLOATING_ARMS else seeds
            design = setup.pinned_design(optimum)  # the study pins its optimum so
            specs += [
                RunSpec(label, replace(setup, seed=s, task=task, design=design))
                for s in range(count)
            ]
    info = {
        "q": [float(x) for x in optimum.q],
        "kc": [float(x) for x in optimum.kc],
        "note": optimum.note,
        "posture_gain": float(optimum.posture_gain),
    }
    return specs, info


def comparisons(frame, resamples: int, seed: int = 0) -> dict:
    """reading -> comparison -> role -> `PairedComparison` (treated - reference, paired by
    seed), bootstrap seeded as the study's `analyse` seeds its own."""
    out: dict = {}
    for reading in TRANSITIONS:
        rows = frame[frame["transition"] == reading]
        roles = transition_columns(rows)
        out[reading] = {}
        for i, (name, (treated, reference)) in enumerate(COMPARISONS.items()):
            a = rows[rows["experiment"] == treated].set_index("seed")
            b = rows[rows["experiment"] == reference].set_index("seed")
            common = sorted(set(a.index) & set(b.index))
            out[reading][name] = {
                role: paired_comparison(
                    a.loc[common, column].to_numpy(float),
                    b.loc[common, column].to_numpy(float),
                    seed=int(np.random.SeedSequence([seed, i, j]).generate_state(1)[0]),
                    resamples=resamples,
                )
                for j, (role, column) in enumerate(roles.items())
            }
    return out


def arm_summaries(frame) -> dict:
    """(label, reading) -> runs, outcomes, errors and the medians/means of the metrics."""
    out = {}
    for (label, reading), rows in frame.groupby(["experiment", "transition"], sort=False):
        ok = rows[rows["error"] == ""]

        def stat(column: str, how: str = "mean", rows=ok) -> float:
            v = rows[column].to_numpy(float)
            v = v[np.isfinite(v)]
            if not v.size:
                return float("nan")
            return float({"mean": np.mean, "median": np.median, "max": np.max}[how](v))

        out[f"{label}/{reading}"] = {
            "runs": len(rows),
            "raised": int((rows["error"] != "").sum()),
            "outcomes": {str(k): int(v) for k, v in ok["outcome"].value_counts().items()},
            "sudden_change_mean": stat("sudden_change"),
            "sudden_change_median": stat("sudden_change", "median"),
            "transition_peak_mean": stat("transition_peak"),
            "transition_peak_max": stat("transition_peak", "max"),
            "transition_base_mean": stat("transition_base_force"),
            "peak_contact_mean": stat("peak_contact_force"),
            "landing_median": stat("landing_peak", "median"),
            "landing_max": stat("landing_peak", "max"),
            "above_100N_landing": float(np.mean(ok["landing_peak"].to_numpy(float) > 100.0))
            if len(ok)
            else float("nan"),
            "bus_attitude_median": stat("peak_base_attitude_error", "median"),
            "bus_attitude_max": stat("peak_base_attitude_error", "max"),
            "run_seconds_median": stat("wall_time", "median", rows),
        }
    return out


def _ci(c: dict | None, key: str = "reduction", pct: bool = True) -> str:
    if c is None:
        return "n/a"
    x, (lo, hi) = c[key], c[f"{key}_ci"]
    if x is None or not np.isfinite(x):
        return "n/a"
    if pct:
        return f"{100 * x:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"
    return f"{x:+.1f} [{lo:+.1f}, {hi:+.1f}]"


def _verdict(c: dict | None, p: float | None) -> str:
    if c is None:
        return "n/a"
    return verdict(tuple(c["reduction_ci"]), p)


def _g(x: float) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.3g}"


def markdown(name: str, doc: dict, reference: dict | None) -> str:
    """The tables: the claims on this arm next to the paper's arm's, the arms, every
    comparison and the floating arms."""
    comps, arms = doc["comparisons"], doc["arms"]
    seeds = doc["seeds"]
    lines = [f"# The paper's claims on {name}, {seeds} paired seeds\n"]
    for reading in TRANSITIONS:
        lines += [
            f"\n## Reading {reading!r}\n",
            f"| claim | paper | {name}: reduction of the mean (95 % CI) | verdict | paper's "
            "arm: reduction (95 % CI) | verdict |",
            "|---|---|---|---|---|---|",
        ]
        for claim, comp, role, p, text in CLAIMS:
            ours = comps[reading][comp][role]
            ref = None
            if reference is not None:
                ref = reference.get(reading, {}).get("comparisons", {}).get(comp, {}).get(role)
            lines.append(
                f"| {claim} | {text} | {_ci(ours)} | **{_verdict(ours, p)}** | {_ci(ref)} | "
                f"{_verdict(ref, p)} |"
            )
        lines += [
            "",
            f"| comparison | metric | n | {name}: mean difference [N] (95 % CI) | share "
            f"improved | {name}: reduction (95 % CI) | paper's arm: mean difference [N] | "
            "paper's arm: reduction |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for comp in COMPARISONS:
            for role, c in comps[reading][comp].items():
                ref = None
                if reference is not None:
                    ref = reference.get(reading, {}).get("comparisons", {}).get(comp, {})
                    ref = ref.get(role)
                lines.append(
                    f"| {comp} | {ROLE_LABEL[role]} | {c['n']} | {_ci(c, 'mean', False)} | "
                    f"{100 * c['share_improved']:.0f} % | {_ci(c)} | "
                    f"{_ci(ref, 'mean', False)} | {_ci(ref)} |"
                )
    lines += [
        "\n## The arms\n",
        "| arm | reading | runs | outcomes | sudden change [N] mean (median) | transition peak "
        "[N] mean, largest | transition base force [N] mean | whole-run contact peak [N] mean "
        "| landing peak [N] median, largest | bus attitude error [deg] median, largest |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key, a in arms.items():
        label, reading = key.split("/")
        outcomes = ", ".join(f"{k} {n}" for k, n in a["outcomes"].items())
        if a["raised"]:
            outcomes += f", raised {a['raised']}"
        lines.append(
            f"| {label} | {reading} | {a['runs']} | {outcomes} | "
            f"{_g(a['sudden_change_mean'])} ({_g(a['sudden_change_median'])}) | "
            f"{_g(a['transition_peak_mean'])}, {_g(a['transition_peak_max'])} | "
            f"{_g(a['transition_base_mean'])} | {_g(a['peak_contact_mean'])} | "
            f"{_g(a['landing_median'])}, {_g(a['landing_max'])} | "
            f"{_g(a['bus_attitude_median'])}, {_g(a['bus_attitude_max'])} |"
        )
    run = doc["run"]
    lines += [
        "",
        f"Rule: {VERDICT_RULE}",
        "",
        f"{run['runs']} runs; `{run['command']}`; wall time {run['wall_time_s']:.0f} s "
        f"({run['workers']} workers) on {run['machine']}, load average at the end "
        f"{run['load_average_end']}. The optimum: K_C = diag("
        + ", ".join(f"{k:.0f}" for k in doc["optimum"]["kc"])
        + f") N m/rad; {doc['optimum']['note']}.",
    ]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--arm", choices=sorted(PRESETS), default="panda",
                    help="an example-robot-data arm (default: panda)")  # fmt: skip
    ap.add_argument("--urdf", default=None, metavar="FILE", help="another arm's URDF instead")
    ap.add_argument("--tool", default=None, metavar="FRAME", help="its tool frame (--urdf)")
    ap.add_argument("--lock", nargs="+", default=None, metavar="JOINT",
                    help="its joints to lock (--urdf)")  # fmt: skip
    ap.add_argument("--seeds", type=int, default=200, help="paired seeds per arm and reading")
    ap.add_argument("--floating-seeds", type=int, default=100,
                    help="seeds of experiments 1-3 on the bus (hold; 0: none)")  # fmt: skip
    ap.add_argument("--workers", type=int, default=2, help="dask worker processes")
    ap.add_argument("--out", default="own-arm-study", help="output folder")
    ap.add_argument("--resamples", type=int, default=2000, help="bootstrap resamples")
    ap.add_argument("--reference", default="docs/study/study.json",
                    help="the paper's arm's study.json to compare with ('' for none)")  # fmt: skip
    ap.add_argument("--resume", action="store_true", help="continue OUT/rows.parquet")
    args = ap.parse_args()
    if args.seeds < 2 or args.floating_seeds < 0:
        sys.exit(f"--seeds {args.seeds} (>= 2), --floating-seeds {args.floating_seeds} (>= 0)")

    start = time.perf_counter()
    arm = without_geometry(build_arm(args))  # every run's set-up ships the arm to a worker
    q0 = design_posture(arm)
    specs, optimum = study_specs(arm, q0, args.seeds, args.floating_seeds)
    setup_s = time.perf_counter() - start
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    result = run_specs(specs, out / "rows.parquet", workers=args.workers, resume=args.resume)
    compact(out / "rows.parquet")
    wall = time.perf_counter() - start
    frame = result.to_frame()

    reference = None
    if args.reference and Path(args.reference).is_file():
        reference = json.loads(Path(args.reference).read_text())
    name = args.arm if args.urdf is None else Path(args.urdf).stem
    doc = {
        "arm": name,
        "arm_identity": arm_identity(arm),
        "posture": [float(x) for x in q0],
        "optimum": optimum,
        "seeds": args.seeds,
        "floating_seeds": args.floating_seeds,
        "comparisons": {
            r: {k: {role: c.as_json() for role, c in v.items()} for k, v in comps.items()}
            for r, comps in comparisons(frame, args.resamples).items()
        },
        "arms": arm_summaries(frame),
        "run": {
            "command": "python benchmarks/own_arm_study.py " + " ".join(sys.argv[1:]),
            "runs": len(frame),
            "workers": args.workers,
            "wall_time_s": wall,
            "setup_s": setup_s,
            "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, "
            f"Python {platform.python_version()}",
            "load_average_end": [round(x, 2) for x in os.getloadavg()],
        },
    }
    doc = strict_json(doc)
    atomic_write_json(out / "own-arm-study.json", doc)
    text = markdown(name, doc, reference)
    atomic_write_text(out / "own-arm-study.md", text)
    print(text)
    print(f"wall time {wall:.0f} s ({setup_s:.0f} s of it the posture and optimum), "
          f"{len(frame)} runs, {args.workers} workers")  # fmt: skip


if __name__ == "__main__":
    main()
