"""numpy.linalg's own LAPACK kernels without their per-call Python checks, for the hot loop.

`solve`, `inv` and `eigh` call the same gufuncs with the same signature as `numpy.linalg`
does, so the results are the same bits; they skip the input checks, the dtype handling and
the `errstate` context (float64 inputs only). A result that is not finite (a singular matrix,
an eigen-solver that did not converge) is computed again by `numpy.linalg`, which raises its
`LinAlgError` as before. `tests/test_linalg.py` compares them with `numpy.linalg`.
"""

from __future__ import annotations

from typing import cast

import numpy as np

try:
    from numpy.linalg import _umath_linalg

    _SOLVE, _SOLVE1 = _umath_linalg.solve, _umath_linalg.solve1
    _INV, _EIGH = _umath_linalg.inv, _umath_linalg.eigh_lo
except (ImportError, AttributeError):  # pragma: no cover - other numpy layouts
    _umath_linalg = None  # type: ignore[assignment]  # the module or None: the fallback flag

__all__ = ["eigh", "inv", "solve"]


def _all_finite(x: np.ndarray) -> bool:
    return bool(np.isfinite(x).all())


def solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """`numpy.linalg.solve(a, b)` for float64 a (n, n) and b (n,) or (n, k)."""
    if _umath_linalg is None:  # pragma: no cover
        return np.linalg.solve(a, b)
    with np.errstate(invalid="ignore", over="ignore", divide="ignore", under="ignore"):
        x = (_SOLVE1 if b.ndim == 1 else _SOLVE)(a, b, signature="dd->d")
    return x if _all_finite(x) else np.linalg.solve(a, b)


def inv(a: np.ndarray) -> np.ndarray:
    """`numpy.linalg.inv(a)` for float64 a (n, n)."""
    if _umath_linalg is None:  # pragma: no cover
        return np.linalg.inv(a)
    with np.errstate(invalid="ignore", over="ignore", divide="ignore", under="ignore"):
        x = _INV(a, signature="d->d")
    return x if _all_finite(x) else np.linalg.inv(a)


def eigh(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`numpy.linalg.eigh(a)` (lower triangle) for float64 symmetric a (n, n): (w, V)."""
    if _umath_linalg is None:  # pragma: no cover
        return cast(tuple[np.ndarray, np.ndarray], tuple(np.linalg.eigh(a)))
    with np.errstate(invalid="ignore", over="ignore", divide="ignore", under="ignore"):
        w, V = _EIGH(a, signature="d->dd")
    if _all_finite(w):
        return w, V
    return cast(tuple[np.ndarray, np.ndarray], tuple(np.linalg.eigh(a)))
