"""The public surface: `__all__` is what the top level exports, and no module reaches into
another's private names."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
import types
from pathlib import Path

import pytest

import spacepeg
from spacepeg import errors

SRC = Path(spacepeg.__file__).resolve().parent

# crossings another branch removes; each entry must go once that branch is merged
_PENDING: set[tuple[str, str, str]] = set()


def test_all_is_every_exported_name_and_each_resolves():
    # what the top level offers: its lazy names and every public attribute but submodules
    helpers = {"annotations", "import_module"}
    offered = set(spacepeg._LAZY) | {
        n
        for n, v in vars(spacepeg).items()
        if not n.startswith("_") and n not in helpers and not isinstance(v, types.ModuleType)
    }
    assert set(spacepeg.__all__) == offered | {"paper", "__version__"}
    assert len(spacepeg.__all__) == len(set(spacepeg.__all__))
    for name in spacepeg.__all__:
        assert getattr(spacepeg, name) is not None, name


def test_star_import_brings_the_lazy_names():
    code = (
        "from spacepeg import *\n"
        "print(compliance.__module__, run_experiment.__module__, ViewerError.__module__, "
        "PSOSettings.__module__)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [
        "spacepeg.stiffness", "spacepeg.experiments", "spacepeg.errors", "spacepeg.optimize",
    ]  # fmt: skip


def test_viewer_error_is_a_spacepeg_error_in_errors():
    assert spacepeg.ViewerError is errors.ViewerError
    assert issubclass(errors.ViewerError, errors.SpacepegError)
    assert str(errors.ViewerError("no answer", url="tcp://127.0.0.1:1")).endswith(
        "(meshcat server tcp://127.0.0.1:1)"
    )


def _private_imports():
    """(module, imported module, name) of every ``from .x import _name`` with x not private."""
    found = set()
    for path in SRC.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 1 and node.module:
                if node.module.startswith("_"):
                    continue  # a private helper module (_io, _validate, ...) is shared by design
                for alias in node.names:
                    if alias.name.startswith("_"):
                        found.add((path.stem, node.module, alias.name))
    return found


def test_no_module_imports_another_modules_private_name():
    assert _private_imports() <= _PENDING, sorted(_private_imports() - _PENDING)


def test_the_private_import_scan_sees_a_crossing(tmp_path, monkeypatch):
    fake = tmp_path / "fake.py"
    fake.write_text("from .experiments import _paper_arm\n")
    monkeypatch.setattr(sys.modules[__name__], "SRC", tmp_path)
    assert _private_imports() == {("fake", "experiments", "_paper_arm")}


_Q = spacepeg.paper.Q_INI1
_BAD_NUMBERS = {
    "compliance kc": lambda arm: spacepeg.compliance(arm, _Q, "stiff"),
    "compliance q": lambda arm: spacepeg.compliance(arm, "up", 5000.0),
    "compliance torsional": lambda arm: spacepeg.compliance(arm, _Q, 5000.0, torsional="soft"),
    "compliance_batch kc": lambda arm: spacepeg.compliance_batch(arm, [_Q], "x"),
    "task_flexibility": lambda arm: spacepeg.task_flexibility("C"),
    "compliance_ellipsoid": lambda arm: spacepeg.compliance_ellipsoid("C"),
    "optimize kc0": lambda arm: spacepeg.optimize_stiffness(arm, _Q, kc0="x", progress=False),
    "null_space_projector": lambda arm: spacepeg.null_space_projector(arm, "q"),
    "gain_sensitivity": lambda arm: spacepeg.gain_sensitivity(arm, _Q, "k"),
    "Arm.jacobian": lambda arm: arm.jacobian("q"),
    "effective_mass direction": lambda arm: spacepeg.effective_mass(arm, _Q, "x"),
    "impact_peak speed": lambda arm: spacepeg.impact_peak(
        arm, _Q, [0, 0, -1], "a", spacepeg.Environment()
    ),
    "spiral_search": lambda arm: spacepeg.spiral_search("x"),
    "straight_line": lambda arm: spacepeg.straight_line("a", [0, 0, 1], 1.0),
    "draw_hole_offset": lambda arm: spacepeg.draw_hole_offset("a"),
    "run_experiment seed": lambda arm: spacepeg.run_experiment(2, seed="a"),
    "run_experiment offset": lambda arm: spacepeg.run_experiment(2, hole_offset=("a", 0)),
    "ExperimentMetrics.from_json": lambda arm: spacepeg.ExperimentMetrics.from_json("{'a'"),
}


@pytest.mark.parametrize("call", _BAD_NUMBERS.values(), ids=_BAD_NUMBERS.keys())
def test_a_string_for_a_number_is_a_spacepeg_error_naming_it(call, paper_arm):
    """Issue 26, 7: bad input to a public function is a SpacepegError, never numpy's bare
    ValueError or TypeError, and the message shows the value."""
    with pytest.raises(errors.SpacepegError) as info:
        call(paper_arm)
    assert any(v in str(info.value) for v in ("'stiff'", "'up'", "'soft'", "'x'", "'C'", "'q'",
                                              "'k'", "'a'", "{'a'")), info.value  # fmt: skip


_SKIPPING = """
import pytest

pytest.importorskip("nbclient_not_installed")  # a collection-time skip, as importorskip gives
"""
_SKIPPING_TEST = """
import pytest

def test_browser():
    pytest.skip("needs headless Chromium at /nowhere/chromium")

def test_other():
    pytest.skip("needs Linux /proc")
"""


@pytest.mark.parametrize("ci", ["true", ""])
def test_in_ci_a_skip_for_a_declared_dependency_fails(tmp_path, ci):
    """Issue 26, 11: with CI set, tests/ci_skips.py (a plugin of tests/conftest.py) turns a
    skip for a declared test dependency (at collection or in a test) into a failure; other
    skips, and every skip outside CI, stay skips."""
    assert "ci_skips" in Path(__file__).with_name("conftest.py").read_text()
    plugin = Path(__file__).with_name("ci_skips.py").read_text()
    (tmp_path / "ci_skips.py").write_text(plugin)
    (tmp_path / "conftest.py").write_text('pytest_plugins = ["ci_skips"]\n')
    (tmp_path / "test_collect.py").write_text(_SKIPPING)
    (tmp_path / "test_run.py").write_text(_SKIPPING_TEST)
    env = {k: v for k, v in os.environ.items() if k != "CI"} | {"CI": ci}

    def session(name: str) -> tuple[int, str]:
        out = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", name],
            capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300,
        )  # fmt: skip
        return out.returncode, out.stdout

    (collect_code, collect_out), (run_code, run_out) = (
        session("test_collect.py"),
        session("test_run.py"),
    )
    if ci:  # a collection error stops the session (exit 2); a failed test fails it (exit 1)
        assert collect_code == 2 and "a declared test dependency" in collect_out, collect_out
        assert run_code == 1, run_out
        assert "1 failed, 1 skipped" in run_out.strip().splitlines()[-1], run_out
        assert "for want of chromium, a declared test dependency" in run_out
    else:
        # a skipped module: no test collected (exit 5), not a failure
        assert collect_code == 5 and "1 skipped" in collect_out, collect_out
        assert run_code == 0 and "2 skipped" in run_out, run_out


def test_every_module_has_a_reference_page_and_every_page_is_in_the_nav():
    """Issue 26, 10: a reference page per public module (spacepeg.study included), and every
    page of docs/ (docs/study/claims.md included) reachable from mkdocs.yml's nav."""
    root = SRC.parents[1]
    nav = (root / "mkdocs.yml").read_text().split("\nnav:", 1)[1]
    modules = {p.stem for p in SRC.glob("*.py") if not p.stem.startswith("_")} - {"cli"}
    modules |= {p.parent.name for p in SRC.glob("*/__init__.py")}  # the sub-packages
    for module in sorted(modules):
        page = root / "docs" / "reference" / f"{module}.md"
        assert f"::: spacepeg.{module}" in page.read_text(), module
    docs = root / "docs"
    pages = {p.relative_to(docs).as_posix() for p in docs.rglob("*.md")}
    listed = set(re.findall(r":\s*([\w./-]+\.md)\s*$", nav, flags=re.M))
    assert pages == listed, (sorted(pages - listed), sorted(listed - pages))


def test_every_part_variant_is_exported_from_the_top_level():
    """Every variant of a plant part (base, joints, target, attitude, sub-step policy) that
    `spacepeg.plant` exports is also `spacepeg.<name>` (records, the NamedTuples, excepted)."""
    from spacepeg import plant

    parts = {f"spacepeg.plant.{m}" for m in ("bases", "joints", "targets", "attitude", "substeps")}
    variants = {
        name
        for name in plant.__all__
        if isinstance(v := getattr(plant, name), type)
        and v.__module__ in parts
        and not issubclass(v, tuple)
    }
    assert {"FlexibleJoints", "BusTarget", "FreeBodyTarget", "RigidJoints"} <= variants
    assert variants <= set(spacepeg.__all__), sorted(variants - set(spacepeg.__all__))
    for name in variants:
        assert getattr(spacepeg, name) is getattr(plant, name)


def test_the_study_modules_are_short():
    """The study is a package of modules a reader takes in one sitting: none over 600 lines."""
    long = {
        p.name: n
        for p in (SRC / "study").glob("*.py")
        if (n := len(p.read_text().splitlines())) > 600
    }
    assert not long, long


def _wide_functions(limit: int = 10) -> list[str]:
    """The "module:function (count)" of every function outside the compiled kernels with more than
    `limit` parameters (self and cls left out; *args and **kwargs count one each)."""
    wide = []
    for path in sorted(SRC.rglob("*.py")):
        module = path.relative_to(SRC).as_posix()
        if "kernel" in module:  # the numba kernels take flat arrays by design
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                a = node.args
                names = [x.arg for x in (*a.posonlyargs, *a.args, *a.kwonlyargs)]
                count = len(names) - (names[:1] in (["self"], ["cls"]))
                count += (a.vararg is not None) + (a.kwarg is not None)
                if count > limit:
                    wide.append(f"{module}:{node.name} ({count})")
    return wide


def test_no_function_outside_the_kernels_takes_more_than_ten_arguments():
    """Wide signatures are grouped into named frozen values (`ExperimentSetup`,
    `CampaignOptions`, `StudySize`, `StiffnessProblem`, `SubstepPolicy`) with keyword
    shorthands for the old call forms."""
    assert not _wide_functions(), _wide_functions()
    assert _wide_functions(limit=8)  # the scan sees signatures: some take 9 or 10
