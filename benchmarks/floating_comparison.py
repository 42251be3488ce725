"""The three experiments on the paper's fixed base and on a free-floating 500 kg bus.

Run: PYTHONPATH=src python benchmarks/floating_comparison.py [--out docs/figures]
Prints a Markdown table of seed 0 on both bases, writes floating_bus_attitude.png, then tries
the paper's scenario (a search of about 1.5 s) on the floating base and prints how each ends.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from spacepeg._io import atomic_savefig, new_figure
from spacepeg.errors import SimulationDiverged
from spacepeg.experiments import run_experiment


def _cell(x: float, fmt: str) -> str:
    return "/" if not np.isfinite(x) else format(x, fmt)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="docs/figures", help="folder of the figure")
    args = ap.parse_args()
    runs = {
        (n, base): run_experiment(n, seed=0, base=base)
        for n in (1, 2, 3)
        for base in ("fixed", "floating")
    }
    print(
        "| experiment | base | inserted | hole found [s] | transition contact peak [N] | "
        "transition base force peak [N] | contact peak, whole run [N] | bus attitude error [deg] "
        "| bus displacement [mm] | bus rate [deg/s] |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for (n, base), r in runs.items():
        m = r.metrics
        print(
            f"| {n} | {base} | {m.inserted} | {m.hole_found_time:.2f} | {m.transition_peak:.1f} | "
            f"{m.transition_base_force:.1f} | {m.peak_contact_force:.1f} | "
            f"{_cell(m.peak_base_attitude_error, '.3f')} | "
            f"{_cell(1e3 * m.peak_base_displacement, '.2f')} | {_cell(m.peak_base_rate, '.3f')} |"
        )
    fig = new_figure((7, 3.2))
    ax = fig.subplots()
    for n in (1, 2, 3):
        log = runs[n, "floating"].log
        R0 = log.base_rotation[0]
        cos = (np.einsum("ji,nji->n", R0, log.base_rotation) - 1.0) / 2.0
        ax.plot(log.t, np.rad2deg(np.arccos(np.clip(cos, -1.0, 1.0))), lw=0.9,
                label=f"experiment {n}")  # fmt: skip
    ax.set(xlabel="t [s]", ylabel="bus attitude error [deg]",
           title="Bus attitude on a free-floating 500 kg bus, seed 0")  # fmt: skip
    ax.legend(fontsize=7, loc="upper left")
    print(atomic_savefig(fig, Path(args.out) / "floating_bus_attitude.png"))
    for n in (1, 2, 3):
        try:
            r = run_experiment(n, hole_offset="paper", base="floating")
        except SimulationDiverged as exc:
            print(f"paper's scenario, experiment {n}, floating: {exc}")
            continue
        m = r.metrics
        print(
            f"paper's scenario, experiment {n}, floating: inserted {m.inserted}, hole found "
            f"{m.hole_found_time:.2f} s, search exhausted {r.log.search_exhausted}, run ends "
            f"at {r.t[-1]:.2f} s, bus attitude error {m.peak_base_attitude_error:.3f} deg"
        )


if __name__ == "__main__":
    main()
