"""The notebooks run from top to bottom, leave no meshcat server behind and stay output-free.

Each notebook is read into memory and executed there with nbclient (kernel "python3", working
directory notebooks/, matplotlib's inline backend as in Jupyter); nothing is written back, so
the committed files never change. A cell error fails the test, and so does any output that holds
an error, a traceback or an exception: IPython reports a failure while rendering an inline figure
(after the cell itself succeeded) only as an error output, which nbclient does not raise on.
The notebooks start meshcat servers (`spacepeg.viz`) as children of the kernel; after the last
cell none may still run, and none of those seen during the run may outlive the kernel. How long
the notebooks take is a benchmark figure (benchmarks/bench_notebooks.py), not a test.
"""

from __future__ import annotations

import hashlib
import os
import re
import time
from pathlib import Path

# declared in [test]: a missing one is an installation fault, never a skip
import nbclient
import nbformat
import pytest

NB_DIR = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = [
    "01_model_and_stiffness.ipynb",
    "02_optimization.ipynb",
    "03_assembly_experiments.ipynb",
    "04_gymnasium.ipynb",
    "05_your_own_arm.ipynb",
]
CELL_TIMEOUT = 300  # [s] per cell
INLINE = "module://matplotlib_inline.backend_inline"
_FAULT = re.compile(r"Traceback|Error\b|Exception\b")


def output_faults(cell) -> list[str]:
    """What in a code cell's outputs shows a failure: error outputs, tracebacks or exceptions in
    a stream (stderr included), a figure that was displayed as its repr because it failed to
    render."""
    faults = []
    for out in cell.get("outputs", []):
        kind = out.get("output_type")
        if kind == "error":
            faults.append(f"error output {out.get('ename')}: {out.get('evalue')}")
        elif kind == "stream" and _FAULT.search(out.get("text", "")):
            faults.append(f"{out.get('name')}: {out.get('text', '')[:300]}")
        elif kind in ("display_data", "execute_result"):
            data = out.get("data", {})
            text = data.get("text/plain", "")
            if isinstance(text, list):
                text = "".join(text)
            if text.startswith("<Figure size") and "image/png" not in data:
                faults.append(f"a figure was not rendered: {text}")
            if _FAULT.search(text) and "Traceback" in text:
                faults.append(f"traceback in a display: {text[:300]}")
    return faults


def _processes() -> dict[int, tuple[int, str]]:
    """{pid: (parent pid, command line)} of every process we can read in /proc."""
    out = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        # the command name in stat is parenthesised and may hold spaces: split after it
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        out[int(entry.name)] = (ppid, cmdline)
    return out


def _is_meshcat_server(cmdline: str) -> bool:
    markers = ("ZMQWebSocketBridge", "meshcat.servers.zmqserver", "meshcat-server")
    return any(m in cmdline for m in markers)


def _meshcat_children(parent: int) -> set[int]:
    """Meshcat server processes whose parent is `parent`."""
    return {
        pid
        for pid, (ppid, cmd) in _processes().items()
        if ppid == parent and _is_meshcat_server(cmd)
    }


def _alive(pids: set[int]) -> set[int]:
    procs = _processes()
    return {pid for pid in pids if pid in procs and _is_meshcat_server(procs[pid][1])}


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _kernel_pid(client) -> int:
    provisioner = getattr(client.km, "provisioner", None)
    process = getattr(provisioner, "process", None) or getattr(client.km, "kernel", None)
    return int(process.pid)


# 02 runs the full swarm, 03 the closed-loop experiments and 04 a CMA-ES of 48 episodes:
# the slow tier
RUNS = [
    NOTEBOOKS[0],
    pytest.param(NOTEBOOKS[1], marks=pytest.mark.slow),
    pytest.param(NOTEBOOKS[2], marks=pytest.mark.slow),
    pytest.param(NOTEBOOKS[3], marks=pytest.mark.slow),
    pytest.param(NOTEBOOKS[4], marks=pytest.mark.slow),
]


@pytest.mark.parametrize("name", RUNS)
def test_notebook_runs(name):
    path = NB_DIR / name
    before_digest = _digest(path)
    before_files = sorted(p.name for p in NB_DIR.iterdir())
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        nb,
        timeout=CELL_TIMEOUT,
        kernel_name="python3",
        allow_errors=False,
        resources={"metadata": {"path": str(NB_DIR)}},
    )
    env = dict(os.environ, MPLBACKEND=INLINE, PYTHONUNBUFFERED="1")
    seen: set[int] = set()
    with client.setup_kernel(env=env):
        kernel = _kernel_pid(client)
        for index, cell in enumerate(nb.cells):
            client.execute_cell(cell, index)  # raises CellExecutionError on a cell error
            seen |= _meshcat_children(kernel)
            faults = output_faults(cell) if cell.cell_type == "code" else []
            assert not faults, f"{name}, cell {index}: " + "; ".join(faults)
        left = _meshcat_children(kernel)

    print(f"{name}: meshcat servers seen {sorted(seen)}")
    # every notebook shows a meshcat view: seeing none would mean this check is blind
    assert seen, f"no meshcat server seen under the kernel of {name}"
    assert not left, f"{name} left meshcat servers {sorted(left)} running after its last cell"
    # servers seen during the run stop with the viewer or, at the latest, with the kernel
    deadline = time.monotonic() + 10.0
    while _alive(seen) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not _alive(seen), f"meshcat servers {sorted(_alive(seen))} outlived the kernel"
    assert _digest(path) == before_digest, f"executing {name} modified the committed file"
    assert sorted(p.name for p in NB_DIR.iterdir()) == before_files, "files appeared in notebooks/"


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_committed_without_outputs(name):
    nb = nbformat.read(NB_DIR / name, as_version=4)
    nbformat.validate(nb)
    assert nb.metadata.get("kernelspec", {}).get("name") == "python3"
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [], f"{name}: a code cell has outputs"
            assert cell.execution_count is None, f"{name}: a code cell has an execution count"


FIGURE = "<Figure size 640x480 with 1 Axes>"


@pytest.mark.parametrize(
    ("output", "caught"),
    [
        ({"output_type": "error", "ename": "ValueError", "evalue": "Unknown symbol: \\tfrac",
          "traceback": []}, True),
        ({"output_type": "stream", "name": "stderr", "text": "Traceback (most recent call"}, True),
        ({"output_type": "stream", "name": "stdout", "text": "ParseFatalException: x"}, True),
        ({"output_type": "display_data", "data": {"text/plain": FIGURE}, "metadata": {}}, True),
        ({"output_type": "display_data", "metadata": {},
          "data": {"text/plain": FIGURE, "image/png": "iVBOR"}}, False),
        ({"output_type": "stream", "name": "stdout", "text": "error 1.2e-3 mm"}, False),
    ],
)  # fmt: skip
def test_output_faults_sees_what_nbclient_does_not_raise(output, caught):
    cell = nbformat.v4.new_code_cell("pass")
    cell.outputs = [nbformat.from_dict(output)]
    assert bool(output_faults(cell)) is caught


@pytest.mark.slow  # executes notebook 01 through nbconvert in a fresh kernel
def test_the_readme_notebook_command_writes_elsewhere(tmp_path):
    """Issue 32, 4: the README's nbconvert command executes a notebook into another folder and
    leaves the committed file as it was (it once said --inplace)."""
    import re
    import shlex
    import subprocess
    import sys

    root = NB_DIR.parent
    readme = (root / "README.md").read_text()
    (command,) = re.findall(r"`(jupyter nbconvert [^`]+)`", readme.replace("\n", " "))
    argv = shlex.split(command)
    assert "--inplace" not in argv and argv[argv.index("--output-dir") + 1] == "executed"
    argv[argv.index("--output-dir") + 1] = str(tmp_path / "executed")
    argv[-1] = "notebooks/01_model_and_stiffness.ipynb"  # the fast one, same command
    source = root / argv[-1]
    before = _digest(source)
    jupyter = [sys.executable, "-m", "jupyter", *argv[1:]]
    env = dict(os.environ, MPLBACKEND=INLINE)
    subprocess.run(jupyter, cwd=root, env=env, check=True, capture_output=True, timeout=600)
    assert _digest(source) == before
    out = nbformat.read(tmp_path / "executed" / source.name, as_version=4)
    assert any(cell.get("outputs") for cell in out.cells if cell.cell_type == "code")
