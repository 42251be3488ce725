"""Wall time of each notebook run top to bottom (nbclient, inline matplotlib), as in the tests.

Run: PYTHONPATH=src python benchmarks/bench_notebooks.py
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import nbclient
import nbformat

NB_DIR = Path(__file__).resolve().parents[1] / "notebooks"
INLINE = "module://matplotlib_inline.backend_inline"


def main() -> None:
    env = dict(os.environ, MPLBACKEND=INLINE, PYTHONUNBUFFERED="1")
    total = 0.0
    for path in sorted(NB_DIR.glob("*.ipynb")):
        nb = nbformat.read(path, as_version=4)
        client = nbclient.NotebookClient(
            nb, timeout=600, kernel_name="python3",
            resources={"metadata": {"path": str(NB_DIR)}},
        )  # fmt: skip
        start = time.perf_counter()
        with client.setup_kernel(env=env):
            for index, cell in enumerate(nb.cells):
                client.execute_cell(cell, index)
        wall = time.perf_counter() - start
        total += wall
        print(f"{path.name:40s} {wall:6.1f} s")
    print(f"{'all notebooks':40s} {total:6.1f} s")


if __name__ == "__main__":
    main()
