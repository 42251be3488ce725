"""The command line: bad input is one line and exit code 2; the main job writes its results."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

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
        (["simulate", "--experiment", "3", "--offset", "1", "1"], "off the plate"),
        (["simulate", "--experiment", "3", "--offset", "0.02", "0.02"], "<= 12.43 mm"),
        (["campaign", "--seeds", "0"], "count 0 must be >= 1"),
        (["campaign", "--workers", "two"], "not an integer"),
        (["study", "--designs", "1"], "designs 1 must be >= 2"),
    ],
)
def test_bad_arguments_are_one_line_and_exit_2(args, needle):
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
    code = main(["simulate", "--experiment", "1", "--offset", "nan", "0"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("spacepeg: error:") and "NaN" in err[0]


def test_model_prints_the_arm():
    out = _run("model")
    assert out.returncode == 0
    assert "7 joints" in out.stdout and "0.6197" in out.stdout


def test_urdf_writes_the_committed_file(tmp_path):
    target = tmp_path / "arm.urdf"
    assert main(["urdf", "--out", str(target)]) == 0
    from spacepeg.model import PAPER_URDF

    assert target.read_text() == PAPER_URDF.read_text()


@pytest.mark.slow
def test_reproduce_writes_results(tmp_path):
    out = _run("reproduce", "--out", str(tmp_path / "results"))
    assert out.returncode == 0, out.stderr[-2000:]
    folder = tmp_path / "results"
    doc = json.loads((folder / "results.json").read_text())
    assert set(doc) >= {"optimization", "experiments", "paper", "meta"}
    keys = {"q_deg", "kc", "flexibility", "flexibility_initial", "pose_error_mm"}
    assert set(doc["optimization"]) >= keys
    assert set(doc["experiments"]) == {"1", "2", "3"}
    for metrics in doc["experiments"].values():
        assert set(metrics) == {
            "peak_contact_force", "sudden_change", "peak_base_force",
            "force_rms_error_search", "hole_found_time", "inserted", "transition_peak",
            "transition_base_force", "contact_loss", "peak_after_found", "jammed", "jam_retries",
        }  # fmt: skip
    assert doc["meta"]["scenario"] == "paper"
    assert 3.8 <= doc["experiments"]["1"]["hole_found_time"] <= 4.2
    assert doc["paper"]["1"]["sudden_change"] == 114.0
    assert (folder / "table3.md").read_text().startswith("# Table 3")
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


def test_view_exports_a_static_html_page(tmp_path):
    page = tmp_path / "exp2.html"
    out = _run("view", "--experiment", "2", "--html", str(page))
    assert out.returncode == 0, out.stderr[-2000:]
    text = page.read_text()
    assert len(text) > 100_000 and "meshcat" in text.lower()
