"""Scale of the dask campaign: parallel efficiency, per-run overhead, a 1000-run campaign.

Prints, for 40 runs (experiments 2 and 3 over seeds 0-19):

* the wall time of a plain `run_experiment` loop in this process (the reference);
* the wall time of the same runs through `campaign.run_specs` (dask, Parquet rows, controller
  terms) on a local cluster of 1 and of 2 worker processes, each warmed up first (its
  start-up is printed apart);
* the per-run overhead of the dask path on 1 worker against the loop (goal <= 5 %), and the
  parallel efficiency T_1 / (2 T_2) (goal >= 80 %);
* the wall time of a 1000-run campaign on 2 workers: measured with ``--measure-1000``
  (experiments 1, 2, 3 and the ablation over 250 seeds), else extrapolated from the 40 runs.

The machine, its CPU count and its load averages before and after are printed: on a shared,
loaded machine the figures are what they are, and a rerun on an idle one may differ.

Usage: ``python benchmarks/bench_campaign.py [--measure-1000]``.
"""

from __future__ import annotations

import os
import platform
import sys
import tempfile
import time
from pathlib import Path

from spacepeg.campaign import campaign_specs, local_cluster, run_specs
from spacepeg.experiments import run_experiment


def _machine() -> str:
    model = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return f"{platform.node()}: {model}, {cpus} CPUs, Python {platform.python_version()}"


def _load() -> str:
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def _warm_up() -> None:
    """One short run in a worker: numba's cached kernels loaded, the arm built."""
    run_experiment(2, seed=0)


def _cluster(workers: int):
    from dask.distributed import Client

    start = time.perf_counter()
    cluster = local_cluster(workers)
    client = Client(cluster)
    client.run(_warm_up)
    return cluster, client, time.perf_counter() - start


def _dask(specs, workers: int) -> tuple[float, float, float]:
    """(wall time [s], start-up [s], sum of the runs' own wall times in the workers [s])."""
    cluster, client, startup = _cluster(workers)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            result = run_specs(specs, Path(tmp) / "c.parquet", client=client, progress=False)
            wall = time.perf_counter() - start
            return wall, startup, float(result.frame["wall_time"].sum())
    finally:
        client.close()
        cluster.close()


def main() -> int:
    measure_1000 = "--measure-1000" in sys.argv[1:]
    print(_machine())
    print(f"before: {_load()}")
    specs = campaign_specs(range(20), (2, 3))
    n = len(specs)

    def loop() -> float:
        start = time.perf_counter()
        for s in specs:
            run_experiment(s.experiment, seed=s.seed, design=s.design)
        return time.perf_counter() - start

    _warm_up()
    before = loop()
    print(f"run_experiment loop, {n} runs, this process: {before:.1f} s ({before / n:.3f} s/run)")
    t1, up1, busy1 = _dask(specs, 1)
    print(f"dask, 1 worker:  {t1:.1f} s ({t1 / n:.3f} s/run; cluster start-up and warm-up "
          f"{up1:.1f} s, not counted)")  # fmt: skip
    after = loop()
    print(f"run_experiment loop again: {after:.1f} s (the load changes between the two)")
    t2, up2, _ = _dask(specs, 2)
    print(f"dask, 2 workers: {t2:.1f} s ({t2 / n:.3f} s/run; start-up and warm-up {up2:.1f} s)")
    reference = 0.5 * (before + after)
    print(f"per-run overhead of the dask path on 1 worker against the mean loop: "
          f"{100 * (t1 - reference) / reference:+.1f} % (goal <= 5 %)")  # fmt: skip
    print(f"  of which scheduling, transfer and Parquet writes (wall time against the runs' own "
          f"time in the worker): {100 * (t1 - busy1) / busy1:+.1f} %")  # fmt: skip
    print(f"parallel efficiency, 2 workers against 1: {100 * t1 / (2 * t2):.0f} % (goal >= 80 %)")

    if measure_1000:
        big = campaign_specs(range(250), (1, 2, 3), ablation=True)
        t, up, _ = _dask(big, 2)
        print(f"1000-run campaign (experiments 1-3 + ablation, 250 seeds), 2 workers: "
              f"{t:.0f} s measured ({t / 60:.1f} min; + {up:.0f} s start-up)")  # fmt: skip
    else:
        print(f"1000-run campaign, 2 workers: about {1000 * t2 / n:.0f} s "
              f"({1000 * t2 / n / 60:.1f} min) extrapolated from the 40 runs of experiments 2 "
              "and 3 (experiment 1 differs; --measure-1000 measures it)")  # fmt: skip
    print(f"after: {_load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
