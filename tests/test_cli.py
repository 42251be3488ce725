"""The command line: bad input is one line and exit code 2; the main job writes its results."""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import spacepeg
from spacepeg.cli import main


def _run(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "spacepeg", *args], capture_output=True, text=True, cwd=cwd,
        timeout=600,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["simulate", "--experiment", "4"], "invalid choice"),
        (["reproduce", "--seed", "-3"], "seed -3 must be >= 0"),
        (["simulate", "--experiment", "1", "--seed", "x"], "not an integer"),
        (["frobnicate"], "invalid choice"),
        # x_dst off the plate, and a hole beyond the search's reach plus the capture range
        (["simulate", "--experiment", "3", "--offset", "1000", "1000"], "off the plate"),
        (["simulate", "--experiment", "3", "--offset", "20", "20"], "<= 12.43 mm"),
        (["simulate", "--experiment", "1", "--base", "moving"], "invalid choice"),
        (["campaign", "--seeds", "0"], "count 0 must be >= 1"),
        (["campaign", "--workers", "two"], "not an integer"),
        (["study", "--designs", "1"], "designs 1 must be >= 2"),
    ],
)
def test_bad_arguments_are_one_line_and_exit_2(args, needle, capsys):
    """In this process (argparse's errors exit through SystemExit(2)); the real process is
    `test_a_bad_argument_in_a_process_is_one_line_and_exit_2`."""
    try:
        code = main(args)
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert needle in lines[0]
    assert "Traceback" not in err


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["simulate", "--experiment", "4"], "invalid choice"),
        (["simulate", "--experiment", "3", "--offset", "20", "20"], "<= 12.43 mm"),
    ],
)
def test_a_bad_argument_in_a_process_is_one_line_and_exit_2(args, needle):
    out = _run(*args)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert needle in lines[0]
    assert "Traceback" not in out.stderr


def test_unwritable_output_folder_is_one_line_and_exit_2(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    out = _run("reproduce", "--out", str(blocker / "results"))
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "not writable" in lines[0], out.stderr


def test_spacepeg_errors_become_one_line(capsys):
    code = main(["simulate", "--experiment", "1", "--offset", "30", "0"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert (
        len(err) == 1 and err[0].startswith("spacepeg: error:") and "[30.0, 0.0, 0.0] mm" in err[0]
    )


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["simulate", "--experiment", "3", "--offset", "1000", "1000"], "off the plate"),
        (["simulate", "--experiment", "3", "--offset", "nan", "0"], "offset nan mm"),
        (["simulate", "--experiment", "3", "--offset", "20", "0"], "[20.0, 0.0, 0.0] mm lies"),
        (["simulate", "--experiment", "3", "--scenario", "paper", "--offset", "1", "1"],
         "exclude each other"),
        (["simulate", "--experiment", "3", "--paper", "--offset", "1", "1"], "--scenario paper"),
        (["simulate", "--experiment", "2", "--no-compensation"], "expected --experiment 3"),
        (["simulate", "--experiment", "3", "--paper"], "replaced by --scenario paper"),
        (["view", "--scenario", "given"], "invalid choice"),
        (["simulate", "--experiment", "1", "--optimum", "optimum.json"], "experiments 2 and 3"),
        (["simulate", "--experiment", "2", "--optimum", "missing.json"], "cannot load"),
        (["optimize", "--out", "file/o1"], "file is a file"),
    ],
)  # fmt: skip
def test_a_rejected_input_leaves_no_output_folder(args, needle, tmp_path, monkeypatch, capsys):
    """Issue 26, 1: every input is checked before the output folder is made."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "file").write_text("not a folder")
    (tmp_path / "optimum.json").write_text("{}")
    out_args = [] if "--out" in args else ["--out", "o1/deeper"]
    if args[0] == "view":
        out_args = ["--html", "o1/view.html"]
    parse_error = "nan" in args or "--paper" in args or "given" in args  # argparse's exit 2
    with pytest.raises(SystemExit) if parse_error else _no_raise() as exited:
        assert main([*args, *out_args]) == 2
    assert exited is None or exited.value.code == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "error:" in lines[0] and needle in lines[0], err
    assert "Traceback" not in err
    assert out == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "optimum.json"]


def _no_raise():
    import contextlib

    return contextlib.nullcontext()


def test_an_unreachable_scheduler_is_one_line_before_any_output(tmp_path, monkeypatch, capsys):
    """Issue 26, 2: connected (here: refused) before a folder or a progress bar is made, within
    the documented timeout."""
    import time

    from spacepeg import campaign

    assert campaign.CONNECT_TIMEOUT == "5s"
    monkeypatch.setattr(campaign, "CONNECT_TIMEOUT", "1s")
    monkeypatch.delenv("SPACEPEG_SCHEDULER", raising=False)
    start = time.monotonic()
    code = main(["campaign", "--scheduler", "tcp://127.0.0.1:1", "--seeds", "3",
                 "--out", str(tmp_path / "c3")])  # fmt: skip
    assert time.monotonic() - start < 15
    out, err = capsys.readouterr()
    assert code == 2
    assert out.strip() == "3 seeds x experiments 1-3 on the dask scheduler at tcp://127.0.0.1:1 ..."
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "cannot reach the dask scheduler" in lines[0], err
    assert not (tmp_path / "c3").exists()


def test_the_campaign_names_the_scheduler_of_the_variable(tmp_path, monkeypatch, capsys):
    from spacepeg import campaign

    monkeypatch.setattr(campaign, "CONNECT_TIMEOUT", "1s")
    monkeypatch.setenv("SPACEPEG_SCHEDULER", "tcp://127.0.0.1:1")
    code = main(["campaign", "--seeds", "1", "--out", str(tmp_path / "c1")])
    out, err = capsys.readouterr()
    assert code == 2 and "tcp://127.0.0.1:1" in err
    assert out.strip() == "1 seed x experiments 1-3 on the dask scheduler at tcp://127.0.0.1:1 ..."
    assert not (tmp_path / "c1").exists()


def test_every_command_with_a_scenario_spells_it_the_same():
    """Issue 26, 3: one option, one word: --scenario paper|seed, the API's words."""
    from spacepeg.cli import SCENARIOS, _parser

    assert SCENARIOS == spacepeg.SCENARIOS
    sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
    for name in ("reproduce", "simulate", "view"):
        action = next(a for a in sub.choices[name]._actions if "--scenario" in a.option_strings)
        assert tuple(action.choices) == SCENARIOS, name
        args = sub.choices[name].parse_args(["--experiment", "2"] if name == "simulate" else [])
        from spacepeg.cli import _scenario

        assert _scenario(args) == "paper", name  # the same default everywhere
    args = sub.choices["simulate"].parse_args(["--experiment", "2", "--offset", "3", "-2"])
    assert _scenario(args) == pytest.approx((0.003, -0.002))  # mm on the command line


def test_model_prints_the_arm():
    out = _run("model")
    assert out.returncode == 0
    assert "7 joints" in out.stdout and "0.6197" in out.stdout


def test_urdf_writes_the_committed_file(tmp_path):
    target = tmp_path / "arm.urdf"
    assert main(["urdf", "--out", str(target)]) == 0
    from spacepeg.model import PAPER_URDF

    assert target.read_text() == PAPER_URDF.read_text()


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    """`spacepeg reproduce` once for the module: (its output folder, the process's result)."""
    folder = tmp_path_factory.mktemp("reproduce") / "results"
    return folder, _run("reproduce", "--out", str(folder))


@pytest.mark.slow
def test_reproduce_writes_results(reproduced):
    folder, out = reproduced
    assert out.returncode == 0, out.stderr[-2000:]
    doc = json.loads((folder / "results.json").read_text())
    assert set(doc) >= {"optimization", "experiments", "paper", "meta"}
    keys = {"q_deg", "kc", "flexibility", "flexibility_initial", "pose_error_mm"}
    assert set(doc["optimization"]) >= keys
    assert set(doc["experiments"]) == {"1", "2", "3"}
    from dataclasses import asdict, fields

    from spacepeg.control import SlidingModeParams
    from spacepeg.critic import CriticParams
    from spacepeg.experiments import METRICS, ExperimentMetrics
    from spacepeg.optimize import PSOSettings

    names = {f.name for f in fields(ExperimentMetrics)}
    for metrics in doc["experiments"].values():
        assert set(metrics) == names
        # the paper's base is fixed: the bus motion is undefined there
        assert metrics["peak_base_attitude_error"] is None
    assert doc["metrics"] == {k: {"label": m.label, "unit": m.unit} for k, m in METRICS.items()}
    assert doc["meta"]["scenario"] == "paper" and doc["meta"]["transition"] == "hold"
    # the paper's search time after the guarded landing (docs/paper-deviations.md)
    assert 6.5 <= doc["experiments"]["1"]["hole_found_time"] <= 8.0
    for metrics in doc["experiments"].values():
        assert metrics["contact_loss"] < 2.0  # the peg leaves the plate: the paper's event
    # each key names what it holds (issue 26, 5): the paper's peaks and its sudden changes
    assert doc["paper"]["1"]["transition_peak"] == 114.0
    assert doc["paper"]["1"]["sudden_change"] == 84.0
    assert [doc["table3"][k]["paper_sudden_change"] for k in "123"] == [84.0, 47.0, 8.0]
    assert [doc["table3"][k]["paper_transition_peak"] for k in "123"] == [114.0, 77.0, 38.0]
    assert doc["table3"]["1"]["paper_transition_base_force"] == 1086.0
    assert "paper_peak_base_force" not in doc["table3"]["1"]
    # the metadata is the settings objects the runs used, whose defaults are the paper's
    parameters = doc["meta"]["parameters"]
    assert parameters["pso"] == asdict(PSOSettings.paper())
    assert parameters["smc"]["k_pf"] == SlidingModeParams().k_pf == 0.35
    assert parameters["critic"]["learning_rate"] == CriticParams().learning_rate == 0.3
    table = (folder / "table3.md").read_text()
    assert table.startswith("# Table 3")
    assert "| 1 |" in table and "/ᵃ: no reduction: experiment 1 is the reference" in table
    for fig in (
        "fig6_contact_exp1",
        "fig7_base_exp1",
        "fig9_contact_exp2",
        "fig10_base_exp2",
        "fig11_contact_exp3",
        "fig12_base_exp3",
        "fig8a_convergence",
        "fig8b_posture",
    ):
        assert (folder / f"{fig}.png").stat().st_size > 5000, fig  # fmt: skip
    assert not list(folder.glob(".*.tmp")), "temporary files left behind"


def _readme_python() -> str:
    """The README's "In Python" snippet up to Table 3 (the viewer and the files after it)."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = readme.split("## In Python", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    head, sep, _ = block.partition("print(sp.table3(results).markdown())")
    assert sep, "the README's snippet no longer prints Table 3"
    return head + sep + "\n"


@pytest.mark.slow
def test_readme_python_snippet_prints_reproduces_table3(reproduced, capsys):
    """Issue 26, 3: the README's snippet and `spacepeg reproduce` print the same Table 3, both
    computed in this run (the physics may change the numbers, never their agreement)."""
    folder, out = reproduced
    assert out.returncode == 0, out.stderr[-2000:]
    exec(compile(_readme_python(), "README.md", "exec"), {})
    printed = capsys.readouterr().out
    table = (folder / "table3.md").read_text().split("\n\n", 1)[1].strip()
    assert table.startswith("| experiment |")
    assert printed.rstrip().endswith(table), (printed[-1500:], table)
    assert table in out.stdout


@pytest.mark.slow
def test_view_exports_a_static_html_page(tmp_path):
    page = tmp_path / "exp2.html"
    out = _run("view", "--experiment", "2", "--html", str(page))
    assert out.returncode == 0, out.stderr[-2000:]
    text = page.read_text()
    assert len(text) > 100_000 and "meshcat" in text.lower()


def _one_line_exit_2(out, needle):
    assert out.returncode == 2, (out.stdout[-500:], out.stderr[-2000:])
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert "Traceback" not in out.stderr and needle in lines[0], out.stderr


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["urdf", "--out", "/proc/forbidden"], "cannot write"),
        (["urdf", "--out", "{tmp}"], "is a folder"),
        (["urdf", "--out", "{tmp}/missing/arm.urdf"], "does not exist"),
        (["view", "--html", "/proc/forbidden/v.html"], "does not exist"),
        (["view", "--html", "{tmp}"], "is a folder"),
        (["optimize", "--out", "{tmp}/file"], "not writable"),
        (["simulate", "--experiment", "2", "--out", "{tmp}/file"], "not writable"),
        (["simulate", "--experiment", "2", "--optimum", "{tmp}/none.json"], "cannot load"),
        (["simulate", "--experiment", "2", "--optimum", "{tmp}/file"], "cannot load"),
        (["campaign", "--out", "{tmp}/file"], "not writable"),
    ],
)
def test_output_faults_are_one_line_exit_2_and_leave_no_file(tmp_path, args, needle, capsys):
    (tmp_path / "file").write_text("not a folder")
    before = sorted(p.name for p in tmp_path.iterdir())
    code = main([a.replace("{tmp}", str(tmp_path)) for a in args])  # any exception fails here
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("spacepeg: error:") and needle in lines[0], err
    # refused before any simulation or optimisation: nothing printed on stdout
    assert out == "", out
    assert sorted(p.name for p in tmp_path.iterdir()) == before, "a partial file was left"


def test_urdf_into_a_forbidden_place_exits_2_as_a_process():
    """The fault as a user meets it: the installed command's exit code and stderr."""
    _one_line_exit_2(_run("urdf", "--out", "/proc/forbidden"), "cannot write /proc/forbidden")


def test_version_and_help_of_every_option():
    out = _run("--version")
    assert out.returncode == 0 and out.stdout.strip() == f"spacepeg {spacepeg.__version__}"
    from spacepeg.cli import _parser

    parser = _parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    helps = {a.dest: a.help for a in sub._choices_actions}
    for name, p in sub.choices.items():
        assert helps.get(name), f"subcommand {name} has no help"
        for action in p._actions:
            assert action.help, f"spacepeg {name} {action.option_strings} has no help"


def test_readme_command_table_matches_the_cli():
    """Every option of every subcommand is in the README's command table, and no other."""
    from spacepeg.cli import _parser

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    rows = [line for line in readme.splitlines() if line.startswith("| `spacepeg ")]
    parser = _parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, p in sub.choices.items():
        row = next((r for r in rows if f"`spacepeg {name}" in r), None)
        assert row is not None, f"spacepeg {name} is missing from the README"
        cell = row.split("|")[1]
        shown = set(re.findall(r"--[a-z-]+", cell.split(f"spacepeg {name}", 1)[1].split("`")[0]))
        options = {
            o for a in p._actions for o in a.option_strings
            if o.startswith("--") and a.help != argparse.SUPPRESS  # a removed option's error
        }  # fmt: skip
        options.discard("--help")
        assert shown == options, f"spacepeg {name}: README {sorted(shown)}, CLI {sorted(options)}"
        for a in p._actions:
            if a.option_strings and not a.required and a.option_strings[-1] in shown:
                assert f"[{a.option_strings[-1]}" in cell, f"{name} {a.option_strings} is optional"


@pytest.mark.slow
def test_optimize_out_and_simulate_optimum_round_trip(tmp_path):
    from spacepeg import paper
    from spacepeg.experiments import load_experiment, paper_arm
    from spacepeg.optimize import PSOSettings, StiffnessOptimum, optimize_stiffness

    opt = optimize_stiffness(
        paper_arm(), paper.Q_INI1, kc_bounds=paper.KC_BOUNDS,
        pso=PSOSettings(n_particles=6, iterations=3), seed=1, progress=False,
    )  # fmt: skip
    path = opt.save(tmp_path / "optimum.json")
    folder = tmp_path / "exp2"
    code = main(["simulate", "--experiment", "2", "--optimum", str(path), "--out", str(folder)])
    assert code == 0
    result = load_experiment(folder / "experiment2.npz")
    np.testing.assert_array_equal(result.q0, StiffnessOptimum.load(path).q)
    np.testing.assert_array_equal(result.kc, opt.kc)
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics == result.metrics.as_json()
    assert {p.name for p in folder.iterdir()} == {
        "fig9_contact_exp2.png", "fig10_base_exp2.png", "metrics.json", "experiment2.npz",
    }  # fmt: skip


def test_the_committed_critic_figure_is_what_the_code_draws_now():
    """Issue 26, 10: docs/figures/critic_training.png's caption (its "Title" metadata) is the one
    `spacepeg reproduce` draws today, from experiment 3 in the paper's scenario. After a change
    of the physics or the critic, regenerate it: ``spacepeg reproduce --out results`` and copy
    results/critic_training.png into docs/figures/."""
    from PIL import Image

    from spacepeg.experiments import run_experiment

    figure = Path(__file__).resolve().parents[1] / "docs" / "figures" / "critic_training.png"
    committed = Image.open(figure).text.get("Title")
    critic = run_experiment(3, hole_offset="paper").critic
    assert critic is not None
    assert committed == critic.training_caption()
    assert re.fullmatch(r"Zero-sum critic: .* falls -?\d+\.\d %", committed)


def test_simulate_prints_a_short_table_with_units(capsys):
    """Issue 26, 9: one experiment's output is a few short lines, each metric with its unit,
    offsets in mm, the paper's scenario by default."""
    assert main(["simulate", "--experiment", "1"]) == 0
    out = capsys.readouterr().out.splitlines()
    from spacepeg.experiments import paper_hole_offset

    mm = np.round(paper_hole_offset() * 1e3, 2).tolist()
    assert out[0] == f"hole offset from x_dst: {mm} mm (scenario paper)"
    assert out[1].split() == ["experiment", "1"]
    rows = {line.rsplit(None, 1)[0].strip(): line.rsplit(None, 1)[1] for line in out[2:-1]}
    assert rows["inserted"] == "yes" and float(rows["hole found at [s]"]) > 3.0
    assert "sudden change (transition peak - F_d) [N]" in rows
    assert len(out) <= 14 and max(map(len, out)) <= 100, out
    assert "metrics.json" in out[-1]


def test_the_study_also_connects_before_writing(tmp_path, monkeypatch, capsys):
    from spacepeg import campaign

    monkeypatch.setattr(campaign, "CONNECT_TIMEOUT", "1s")
    code = main(["study", "--scheduler", "tcp://127.0.0.1:1", "--out", str(tmp_path / "s")])
    out, err = capsys.readouterr()
    assert code == 2 and len(err.strip().splitlines()) == 1 and "tcp://127.0.0.1:1" in err
    assert out.strip() == "the study on the dask scheduler at tcp://127.0.0.1:1 ..."
    assert not (tmp_path / "s").exists()


def test_the_help_and_the_readme_give_the_offset_bound_and_the_scenario_as_the_code_has_them():
    """Issue 32, 4: --offset's bound and the paper scenario's timing are said in --help and in
    the README in one wording, with the figures the code computes (a change to the search or
    the contact moves them, and this test then fails)."""
    from pathlib import Path

    from spacepeg import cli
    from spacepeg.contact import Environment
    from spacepeg.experiments import run_experiment
    from spacepeg.scenarios import PAPER_SEARCH_TIME, hole_offset_range

    reach, limit = hole_offset_range()
    capture = Environment.default().capture_range
    words = cli.OFFSET_BOUND_WORDS
    assert f"at most {limit * 1e3:.2f} mm" in words
    assert f"({reach * 1e3:.2f} mm)" in words and f"({capture * 1e3:.2f} mm)" in words
    assert f"after {PAPER_SEARCH_TIME:g} s of spiral search" in cli.PAPER_SCENARIO_WORDS
    found = run_experiment(2, seed=0, hole_offset="paper").metrics.hole_found_time
    assert f"about {found:.1f} s into the run" in cli.PAPER_SCENARIO_WORDS
    commands = cli._parser()._subparsers._group_actions[0].choices
    helps = {name: sub.format_help() for name, sub in commands.items()}
    squeeze = " ".join
    assert squeeze(words.split()) in squeeze(helps["simulate"].split())
    for name in ("reproduce", "simulate", "view"):
        assert squeeze(cli.PAPER_SCENARIO_WORDS.split()) in squeeze(helps[name].split()), name
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert readme.count(cli.PAPER_SCENARIO_WORDS) >= 2 and words in readme
    assert "~4 s" not in readme and "after 1 s of search" not in readme


@pytest.mark.parametrize("target, warned", [("world", True), ("bus", False)])
def test_a_floating_base_with_the_plate_in_the_world_says_why_it_will_not_insert(
    target, warned, monkeypatch, capsys
):
    """Issue 32, 4: `simulate --base floating --target world` warns, in one line before the run,
    that this target does not insert; the plate on the bus runs without a word."""
    from spacepeg import cli, experiments
    from spacepeg.errors import ConfigurationError

    seen = []

    def stop(setup, **_):
        seen.append(setup.target_name)
        raise ConfigurationError("stopped before the run (test)")

    monkeypatch.setattr(experiments, "run_experiment", stop)
    code = main(["simulate", "--experiment", "2", "--base", "floating", "--target", target])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and seen == [target]
    assert (cli.WORLD_TARGET_WARNING in err) == warned
    assert len(err) == 1 + warned and "stopped before the run" in err[-1]
