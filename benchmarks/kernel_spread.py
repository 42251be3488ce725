"""How far the two numerical paths drift apart under each BLAS kernel.

The path-comparison tests (the compiled period against Pinocchio's step, fixed, elastic and
floating; the committed study rows against the code) compare two computations that agree only
to rounding, and rounding depends on the kernel OpenBLAS picks for the machine. This runs those
tests under each kernel named by ``OPENBLAS_CORETYPE`` with nothing asserted
(``SPACEPEG_SPREAD_MEASURE=1``, tests/spread.py), collects the largest deviation each
comparison saw (relative to its scale), and prints a table: one row per comparison, one
column per kernel, and the tolerance the test sets. A tolerance is right when it covers the
row's largest value with a margin and stays inside what the physics allows.

Usage: ``python benchmarks/kernel_spread.py [--kernels default Prescott ...] [--tests ...]``
(``default``: the variable unset, OpenBLAS's own choice for this CPU). Each kernel takes a few
minutes (the comparisons run whole experiments on both paths).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

KERNELS = ("default", "Prescott", "Nehalem", "Sandybridge", "Haswell", "Zen", "SkylakeX")
"""`OPENBLAS_CORETYPE` values; Prescott and Nehalem run on any x86-64 CPU, SkylakeX needs
AVX-512 (OpenBLAS falls back to another kernel where the CPU lacks it)."""

TESTS = ("-m", "paths")
"""The tests whose comparisons go through tests/spread.py: those marked ``paths``."""


def blas_kernel(env: dict[str, str]) -> str:
    """The kernel numpy's OpenBLAS runs under `env` (`study.environment_versions`)."""
    code = (
        "from spacepeg.study import environment_versions; "
        "print(environment_versions()['blas_kernel'])"
    )
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    return out.stdout.strip() or "unknown"


def measure(kernel: str, tests: list[str]) -> dict[str, float]:
    """Run `tests` under `kernel` in measuring mode; the deviations they saw."""
    env = {**os.environ, "SPACEPEG_SPREAD_MEASURE": "1", "PYTHONPATH": str(ROOT / "src")}
    env.pop("OPENBLAS_CORETYPE", None)
    env.pop("OPENBLAS_L2_SIZE", None)
    if kernel != "default":
        env["OPENBLAS_CORETYPE"] = kernel
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "spread.json"
        env["SPACEPEG_SPREAD_FILE"] = str(out)
        print(f"{kernel}: {blas_kernel(env)} ...", file=sys.stderr, flush=True)
        argv = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *tests]
        run = subprocess.run(argv, cwd=ROOT, env=env, capture_output=True, text=True)
        if not out.exists():
            sys.exit(f"{kernel}: no spread written ({run.returncode}):\n{run.stdout[-2000:]}")
        return json.loads(out.read_text())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kernels", nargs="+", default=list(KERNELS))
    parser.add_argument("--tests", nargs="+", default=list(TESTS))
    parser.add_argument("--json", default=None, help="also write the table as JSON here")
    args = parser.parse_args(argv)
    table = {kernel: measure(kernel, args.tests) for kernel in args.kernels}
    names = sorted(set().union(*table.values()))
    print("| comparison | " + " | ".join(args.kernels) + " | largest | tolerance | margin |")
    print("|---|" + "---|" * (len(args.kernels) + 3))
    for name in names:
        seen = [table[k][name][0] for k in args.kernels if name in table[k]]
        tol = max(table[k][name][1] for k in args.kernels if name in table[k])
        cells = [f"{table[k][name][0]:.1e}" if name in table[k] else "-" for k in args.kernels]
        worst = max(seen)
        margin = f"{tol / worst:.0f}x" if worst > 0 else "exact"
        print(f"| {name.replace('tests/', '')} | " + " | ".join(cells)
              + f" | {worst:.1e} | {tol:.0e} | {margin} |")  # fmt: skip

    def margin_of(name: str) -> float:
        rows = [t[name] for t in table.values() if name in t]
        return max(r[1] for r in rows) / max(max(r[0] for r in rows), 1e-300)

    margins = {name: margin_of(name) for name in names}
    tightest = min(margins, key=margins.__getitem__)
    print(f"\nsmallest margin: {margins[tightest]:.1f}x, {tightest.replace('tests/', '')}")
    if args.json:
        Path(args.json).write_text(json.dumps(table, indent=1, sort_keys=True))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
