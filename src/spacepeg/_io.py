"""Atomic file writes: a temporary file in the target folder, renamed into place.

A crash or a full disk leaves either the old file or the new one, never half of one.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

from .errors import ConfigurationError


def _target(path: str | Path) -> Path:
    path = Path(path)
    if path.is_dir():
        raise ConfigurationError(f"cannot write {path}: it is a folder; expected a file name")
    if not path.parent.is_dir():
        raise ConfigurationError(f"cannot write {path}: folder {path.parent} does not exist")
    if not os.access(path.parent, os.W_OK):
        raise ConfigurationError(f"cannot write {path}: folder {path.parent} is not writable")
    return path


def _probe(folder: Path, what: str = "output folder") -> None:
    """Create and remove a temporary file in `folder`: the one proof that it is writable."""
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".probe-"):
            pass
    except OSError as exc:
        raise ConfigurationError(
            f"{what} {folder} is not writable: {exc.strerror or exc}"
        ) from None


def check_output_folder(path: str | Path) -> Path:
    """Prove that `path` is, or can be made, a writable folder, creating nothing.

    A command calls this before any long work and `make_output_folder` only when it writes,
    so an input rejected later, or an interrupted run, leaves no empty folder behind.

    Raises:
        ConfigurationError: `path` or an existing parent is a file, or the nearest existing
            folder is not writable.
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise ConfigurationError(f"output folder {folder} is not writable: it is a file")
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise ConfigurationError(
            f"output folder {folder} is not writable: {existing} is a file; expected a folder"
        )
    if existing == folder:
        _probe(folder)
    else:
        _probe(existing, f"output folder {folder} cannot be created: folder")
    return folder


def make_output_folder(path: str | Path) -> Path:
    """Create the folder `path` (and its parents) if needed and prove it is writable.

    Raises:
        ConfigurationError: `path` is a file, or cannot be created or written.
    """
    folder = check_output_folder(path)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigurationError(
            f"output folder {folder} is not writable: {exc.strerror or exc}"
        ) from None
    _probe(folder)
    return folder


def check_output_file(path: str | Path) -> Path:
    """Check that the file `path` can be written (not a folder, in a writable folder).

    Nothing is created but a probe file that is removed at once.

    Raises:
        ConfigurationError: `path` is a folder, or its folder is missing or not writable.
    """
    path = _target(path)
    _probe(path.parent, f"cannot write {path}: folder")
    return path


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write `data` to `path` atomically."""
    path = _target(path)
    # mkstemp creates the file 0600: give it the mode of the file it replaces, else 0644
    mode = path.stat().st_mode & 0o777 if path.exists() else 0o644
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise ConfigurationError(f"cannot write {path}: {exc.strerror or exc}") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write UTF-8 `text` to `path` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def strict_json(obj: Any) -> Any:
    """`obj` with every NaN or inf float replaced by None and numpy scalars made Python ones,
    recursively (for strict JSON)."""
    if isinstance(obj, dict):
        return {k: strict_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [strict_json(v) for v in obj]
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def atomic_write_json(path: str | Path, obj: object) -> Path:
    """Write `obj` as indented JSON (no NaN: strict JSON) to `path` atomically."""
    return atomic_write_text(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


def new_figure(size: tuple[float, float], **kwargs: Any) -> Figure:
    """A matplotlib Figure on the Agg canvas, outside pyplot.

    It leaves pyplot's backend and figure registry alone, so inline plots in a notebook keep
    working after spacepeg writes a figure file.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout=kwargs.pop("layout", "constrained"), **kwargs)
    FigureCanvasAgg(fig)
    return fig


def atomic_savefig(
    fig: Figure, path: str | Path, *, dpi: int = 130, metadata: dict[str, str] | None = None
) -> Path:
    """Save a matplotlib figure to `path` atomically; the suffix sets the format.

    Args:
        metadata: text entries stored in the file (PNG: tEXt chunks such as "Title"), e.g. the
            caption a test compares with what the code draws now.
    """
    import io

    path = _target(path)
    fmt = path.suffix.lstrip(".").lower()
    supported = fig.canvas.get_supported_filetypes()
    if fmt not in supported:
        raise ConfigurationError(
            f"figure path {path} has format {fmt!r}; expected one of {sorted(supported)}"
        )
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=dpi, metadata=metadata)
    return atomic_write_bytes(path, buf.getvalue())
