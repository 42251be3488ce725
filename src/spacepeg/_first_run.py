"""The first simulation in a fresh environment compiles the kernels (about a minute): say so.

numba compiles the kernels (`_plant_kernels`, `_control_kernels`) on the first call and caches
the machine code on disk (``cache=True``); later processes load it in a second or two. Without
a word, a progress bar that sits at its first tenth of a second for a minute looks hung.
"""

from __future__ import annotations

import os
import sys

__all__ = ["COMPILING_NOTICE", "KERNELS", "announce_compilation", "kernels_compiled"]

COMPILING_NOTICE = (
    "spacepeg: compiling the simulator, first run only (about a minute; later runs load it "
    "from the cache)"
)
"""What `announce_compilation` prints, once per process, on stderr."""

KERNELS = (
    ("_plant_kernels", "frozen_period"),
    ("_control_kernels", "controller_terms"),
    ("_control_kernels", "reference_ik"),
    ("_control_kernels", "task_errors"),
    ("_control_kernels", "task_force"),
)
"""The compiled kernels a fixed-base experiment calls, as (module, name): the plant's control
period and the controllers' algebra (tests/test_first_run.py checks that a run calls each of
them, so that this list cannot name a kernel the run no longer calls)."""

_announced = False


def kernels_compiled() -> bool:
    """Whether every kernel of `KERNELS` is compiled in this process or in numba's disk cache.

    True too when numba's cache layout is not the one known here: better no notice than a
    wrong one.
    """
    import importlib

    for module, name in KERNELS:
        dispatcher = getattr(importlib.import_module(f"spacepeg.{module}"), name, None)
        if dispatcher is None or getattr(dispatcher, "signatures", None):
            continue
        try:
            index = dispatcher._cache._cache_file._index_path
        except AttributeError:
            continue
        if not os.path.exists(index):
            return False
    return True


def announce_compilation() -> bool:
    """Print `COMPILING_NOTICE` on stderr if the kernels still have to compile, once per
    process; returns whether it printed."""
    global _announced
    if _announced or kernels_compiled():
        return False
    _announced = True
    print(COMPILING_NOTICE, file=sys.stderr, flush=True)
    return True
