"""Input checks shared by all modules: shapes, finiteness, positivity."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from .errors import ConfigurationError

_D = TypeVar("_D")


def as_float_array(value: object, name: str) -> NDArray[np.float64]:
    """`value` as a float array; anything that is not numbers (strings, ragged lists, None)
    raises `ConfigurationError` naming `name`, not numpy's bare ValueError or TypeError."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        shown = repr(value)
        shown = shown if len(shown) <= 80 else shown[:77] + "..."
        raise ConfigurationError(f"{name} = {shown} is not an array of numbers ({exc})") from None


def as_vector(value: object, name: str, size: int | None = None) -> NDArray[np.float64]:
    """Return `value` as a finite float vector, optionally of length `size`."""
    arr = as_float_array(value, name)
    if arr.ndim != 1 or (size is not None and arr.shape[0] != size):
        want = f"shape ({size},)" if size is not None else "a 1-D vector"
        raise ConfigurationError(f"{name} has shape {arr.shape}; expected {want}")
    # one dot product is finite iff every entry is, unless squares overflow: then look closer
    if not math.isfinite(arr @ arr) and not np.all(np.isfinite(arr)):
        raise ConfigurationError(f"{name} = {arr} contains NaN or inf; expected finite values")
    return arr


def as_array(value: object, name: str, shape: tuple[int | None, ...]) -> NDArray[np.float64]:
    """Return `value` as a finite float array whose shape matches `shape` (None: any)."""
    arr = as_float_array(value, name)
    ok = arr.ndim == len(shape) and all(
        s is None or s == a for s, a in zip(shape, arr.shape, strict=False)
    )
    if not ok:
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ConfigurationError(f"{name} has shape {arr.shape}; expected {want}")
    if not np.all(np.isfinite(arr)):
        raise ConfigurationError(f"{name} contains NaN or inf; expected finite values")
    return arr


def positive(value: object, name: str, size: int | None = None) -> NDArray[np.float64]:
    """Broadcast a scalar or vector to shape (size,) and require every entry > 0 and finite."""
    arr = as_float_array(value, name)
    if arr.ndim == 0 and size is not None:
        arr = np.full(size, float(arr))
    arr = as_vector(arr, name, size) if arr.ndim else arr
    if np.any(arr <= 0):
        raise ConfigurationError(f"{name} = {arr} must be strictly positive")
    return arr


def finite_scalar(value: object, name: str, *, minimum: float | None = None) -> float:
    """A finite scalar, >= `minimum` if given."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"{name} = {value!r} is not a number") from exc
    if not math.isfinite(x) or (minimum is not None and x < minimum):
        want = "a finite number" + (f" >= {minimum}" if minimum is not None else "")
        raise ConfigurationError(f"{name} = {x} must be {want}")
    return x


def positive_scalar(value: object, name: str) -> float:
    """A finite scalar > 0."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"{name} = {value!r} is not a number") from exc
    if not np.isfinite(x) or x <= 0:
        raise ConfigurationError(f"{name} = {x} must be a finite number > 0")
    return x


def count(value: object, name: str, minimum: int) -> int:
    """An integer (not a bool) >= `minimum`."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ConfigurationError(f"{name} = {value!r}; expected an integer >= {minimum}")
    return int(value)


def nonnegative_scalar(value: object, name: str, *, strict: bool = False) -> float:
    """A finite scalar >= 0 (> 0 if `strict`)."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ConfigurationError(f"{name} = {value!r} is not a number") from None
    if not math.isfinite(x) or x < 0 or (strict and x == 0):
        raise ConfigurationError(
            f"{name} = {x}; expected a finite number {'>' if strict else '>='} 0"
        )
    return x


def check_seed(seed: object) -> int:
    """`seed` as an int, or a ConfigurationError unless it is a non-negative integer."""
    try:
        ok = int(seed) == seed and int(seed) >= 0  # type: ignore[call-overload]
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ConfigurationError(f"seed {seed!r} must be a non-negative integer")
    return int(seed)  # type: ignore[call-overload]


def take_fields(value: _D, fields: dict[str, Any]) -> _D:
    """`value` (a frozen dataclass) with those of the keyword shorthands `fields` that name one
    of its fields replaced (`dataclasses.replace`, which checks them again); the names used
    are removed from `fields`. The grouped value and its shorthands: ``f(options=o,
    workers=2)`` is ``f(options=replace(o, workers=2))``."""
    names = {f.name for f in dataclasses.fields(value)}  # type: ignore[arg-type]
    mine = {k: fields.pop(k) for k in list(fields) if k in names}
    return dataclasses.replace(value, **mine) if mine else value  # type: ignore[type-var]


def no_other_keywords(
    where: str, fields: dict[str, Any], *groups: type, extra: tuple[str, ...] = ()
) -> None:
    """ConfigurationError naming the keyword arguments of `where` left in `fields`: none of
    them names a field of the `groups` (dataclasses) its shorthands stand for, or one of its
    `extra` shorthands."""
    if fields:
        known = sorted([*(f.name for g in groups for f in dataclasses.fields(g)), *extra])
        raise ConfigurationError(
            f"{where}() got unknown keyword arguments {sorted(fields)}; expected those of its "
            f"signature or the shorthands {', '.join(known)}"
        )
