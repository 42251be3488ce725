"""What a study records about its run (DIR/study-run.json): the command, the machine, the
versions its numbers depend on, and the optima it ran at."""

from __future__ import annotations

import json
import os
import platform
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np


def _cpus() -> int | None:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


STUDY_PACKAGES = ("numpy", "scipy", "numba", "llvmlite", "pin", "pandas", "pyarrow", "dask",
                  "distributed")  # fmt: skip
"""The packages whose versions decide a study's numbers (constraints/study.txt pins them)."""


def environment_versions() -> dict[str, str]:
    """What a study's numbers depend on beyond the code: Python's and spacepeg's versions, those
    of `STUDY_PACKAGES`, and the BLAS kernel OpenBLAS runs (``OPENBLAS_CORETYPE`` and, where
    threadpoolctl is installed, the kernel it reports)."""
    from importlib import metadata

    from .. import __version__

    out = {"python": platform.python_version(), "spacepeg": __version__}
    for name in STUDY_PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    out["OPENBLAS_CORETYPE"] = os.environ.get("OPENBLAS_CORETYPE", "(unset)")
    try:
        import threadpoolctl

        kernels = {i.get("architecture") or "?" for i in threadpoolctl.threadpool_info()
                   if i.get("internal_api") == "openblas"}  # fmt: skip
        out["blas_kernel"] = ",".join(sorted(kernels)) or "no OpenBLAS"
    except ImportError:
        out["blas_kernel"] = "unknown (threadpoolctl not installed)"
    return out


def load_run_info(folder: str | Path) -> dict | None:
    """DIR/study-run.json (the command, wall time and machine of the study), if present."""
    path = Path(folder) / "study-run.json"
    return json.loads(path.read_text()) if path.exists() else None


class _Design(NamedTuple):
    q: np.ndarray
    kc: np.ndarray


def run_optima(run: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """The optima a study ran (study-run.json's "optima": index -> (q [rad], kc [N m/rad])),
    or None if it recorded none."""
    if not run or "optima" not in run:
        return None
    return {
        index: _Design(np.asarray(v["q"], float), np.asarray(v["kc"], float))
        for index, v in run["optima"].items()
    }
