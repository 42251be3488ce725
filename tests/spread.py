"""Comparisons between two numerical paths whose tolerance is set from the measured spread.

Two paths that compute the same physics in a different order (the compiled period and
Pinocchio's step, say) agree only to rounding, and rounding depends on the BLAS kernel that
OpenBLAS picks for the machine (``OPENBLAS_CORETYPE``). Each comparison here records, under a
name, the largest deviation it saw relative to its scale, so that
``benchmarks/kernel_spread.py`` can run the comparison tests under every kernel and print the
spread that each tolerance must cover. The tolerances in the tests are that spread times a
margin, as each test's docstring states.

With ``SPACEPEG_SPREAD_FILE`` set, the deviations seen are written there as JSON at the end
of the session; with ``SPACEPEG_SPREAD_MEASURE=1`` too, nothing is asserted (every
comparison is measured, also past the first that would fail).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

SEEN: dict[str, list[float]] = {}
"""Per comparison name: [the largest deviation seen relative to its scale, the tolerance]."""


def measuring() -> bool:
    """True when the comparisons only record (``SPACEPEG_SPREAD_MEASURE=1``)."""
    return os.environ.get("SPACEPEG_SPREAD_MEASURE", "") == "1"


def _key(name: str) -> str:
    test = os.environ.get("PYTEST_CURRENT_TEST", "").split(" (")[0]
    return f"{test}::{name}"


def _record(name: str, deviation: float, tol: float) -> None:
    key = _key(name)
    seen = SEEN.get(key, [0.0, tol])
    SEEN[key] = [max(seen[0], float(deviation)), float(tol)]


def assert_close(name: str, got, want, tol: float, scale: float | None = None) -> None:
    """``|got - want| <= tol * scale`` elementwise; `scale` defaults to max(1, max|want|).
    Records max|got - want| / scale under `name`."""
    got, want = np.asarray(got, float), np.asarray(want, float)
    if scale is None:
        scale = max(1.0, float(np.abs(want).max())) if want.size else 1.0
    deviation = float(np.abs(got - want).max()) / scale if want.size else 0.0
    _record(name, deviation, tol)
    if not measuring():
        np.testing.assert_allclose(got, want, rtol=0, atol=tol * scale, err_msg=name)


def assert_rel(name: str, got: float, want: float, rel: float, abs_: float = 0.0) -> None:
    """``|got - want| <= max(rel * |want|, abs_)`` for two scalars; records the relative
    deviation |got - want| / max(|want|, abs_ / rel) under `name`."""
    got, want = float(got), float(want)
    floor = abs_ / rel if rel > 0 else 0.0
    denominator = max(abs(want), floor) or 1.0
    _record(name, abs(got - want) / denominator, rel)
    if not measuring():
        assert abs(got - want) <= max(rel * abs(want), abs_), (name, got, want, rel)


def write(path: str | Path) -> None:
    """The deviations seen, as JSON (name -> [deviation, tolerance])."""
    Path(path).write_text(json.dumps(SEEN, indent=1, sort_keys=True))
