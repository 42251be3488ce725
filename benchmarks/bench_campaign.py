"""Scale of the dask campaign: parallel efficiency, per-run overhead, a 1000-run campaign.

Prints, for 40 runs (experiments 2 and 3 over seeds 0-19; ``--seeds N`` for others):

* the wall time of a plain `run_experiment` loop in a separate, plain Python process (the
  reference: started before any cluster, so with this shell's environment, not the one dask's
  nannies put into this process);
* the wall time of the same runs through `campaign.run_specs` (dask, Parquet rows, controller
  terms) on a `local_cluster` of 1 and of 2 worker processes;
* the per-run overhead of the dask path on 1 worker against the loop (goal <= 5 %), split into
  dask's own share (scheduling, transfer, Parquet writes: the wall time against the runs' own
  time in the worker) and the runs' own time in the worker against the loop; and the parallel
  efficiency T_1 / (2 T_2) (goal >= 80 %);
* the wall time of a 1000-run campaign on 2 workers: measured with ``--measure-1000``
  (experiments 1, 2, 3 and the ablation over 250 seeds), else extrapolated from the 40 runs.

Every set-up is started and warmed up first (both controllers run once in each process, and
one run goes through each cluster's campaign path; the start-up is printed apart) and stays
alive, and the passes run in a palindromic order (loop, 1 worker, 2 workers, 2 workers,
1 worker, loop, per round), so a load that drifts through the session weighs on every set-up
alike; each figure is the median over its passes. The machine is shared: its load averages
are printed before and after, and after each pass.

``--paired`` then times each run in the reference process and in the 1-worker cluster in turn
(no Parquet, no scheduling between them) and prints the median ratio: the in-worker slowdown
alone, less sensitive to a drifting load than whole passes. ``--profile`` adds a 1-worker
cluster with dask's statistical worker profiler on (dask's default, which `local_cluster`
turns off) to the same rounds and pairs, to show what that costs. ``--processes K`` repeats
the overhead comparison K times, each on a fresh reference process and a fresh 1-worker
cluster: one process's own speed differs from the next one's by a few per cent, so a single
pair of processes is a single sample of that spread. Each sample also times the same loop as
one task inside the worker, so that the dask path's own cost is measured in the very process
it runs in; the figures over the samples come with seeded bootstrap 95 % intervals, and the
goal's verdict is read from the interval. ``--neighbour`` times the plain loop
while another process keeps the other core idle, busy 10 % of the time (5 ms in every 50 ms,
about what the client and scheduler take during a 1-worker campaign) or busy all the time: on
a small virtual machine, work on one core slows the other.

Usage: ``python benchmarks/bench_campaign.py [--rounds N] [--seeds N] [--paired] [--profile]
[--processes K] [--neighbour] [--measure-1000]``.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import cast

import numpy as np
from _crba import crba_time

from spacepeg.campaign import RunSpec, campaign_specs, local_cluster, run_specs
from spacepeg.experiments import run_experiment
from spacepeg.study import paired_comparison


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


def _warm_up(design: tuple | None = None) -> None:
    """One run of each controller in this process: numba's cached kernels loaded, the arm built."""
    run_experiment(2, seed=0, design=design)
    run_experiment(3, seed=0, design=design)


def _one(spec: RunSpec) -> float:
    """Wall time [s] of one `run_experiment` call, timed where it runs."""
    start = time.perf_counter()
    run_experiment(spec.experiment, seed=spec.seed, design=spec.design)
    return time.perf_counter() - start


def _loop(specs: list[RunSpec]) -> float:
    """Wall time [s] of a plain `run_experiment` loop over `specs` (in the reference process)."""
    start = time.perf_counter()
    for s in specs:
        run_experiment(s.experiment, seed=s.seed, design=s.design)
    return time.perf_counter() - start


class _Cluster:
    """A warmed-up `local_cluster` and its client, kept for several passes."""

    def __init__(self, workers: int, design: tuple | None, profile: bool = False) -> None:
        from dask.distributed import Client

        start = time.perf_counter()
        # per pass: (runs' own wall time, their threads' CPU, the workers' event loops' CPU,
        # this process's CPU [s], runs)
        self.cpu: list[tuple[float, float, float, float, int]] = []
        self.cluster = local_cluster(workers, profile=profile)
        self.client = Client(self.cluster)
        self.client.run(_warm_up, design)
        # and one run through the campaign path: the first call's imports and the workers'
        # first task (unpickling `_execute`, its arm) are a campaign's start-up, not per run
        self.run(campaign_specs([0], (2,)))
        self.startup = time.perf_counter() - start

    def run(self, specs: list[RunSpec]) -> tuple[float, float]:
        """(wall time [s], sum of the runs' own wall times in the workers [s]) of one pass."""
        before, client_before = self.client.run(_thread_times), _process_cpu()
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            result = run_specs(specs, Path(tmp) / "c.parquet", client=self.client, progress=False)
            wall = time.perf_counter() - start
        own = float(result.frame["wall_time"].sum())
        after = self.client.run(_thread_times)
        compute = loop = 0.0
        for address, threads in after.items():
            for name, cpu in threads.items():
                spent = cpu - before[address].get(name, 0.0)
                if "Dask-Default-Threads" in name:
                    compute += spent
                elif name == "MainThread":
                    loop += spent
        self.cpu.append((own, compute, loop, _process_cpu() - client_before, len(specs)))
        return wall, own

    def close(self) -> None:
        self.client.close()
        self.cluster.close()


def _thread_times() -> dict[str, float]:
    """CPU time [s] of each thread of this process (user + system), by thread name."""
    import threading

    import psutil

    names = {t.native_id: t.name for t in threading.enumerate()}
    return {names.get(t.id, str(t.id)): t.user_time + t.system_time
            for t in psutil.Process().threads()}  # fmt: skip


def _process_cpu() -> float:
    """CPU time [s] of this process, all threads (the client, the scheduler, the nannies)."""
    import psutil

    times = psutil.Process().cpu_times()
    return times.user + times.system


def _neighbour(duty: float) -> None:
    """Keep a core busy `duty` of the time (5 ms of every 50 ms at 0.1) until killed."""
    period = 0.05
    while True:
        start = time.perf_counter()
        while time.perf_counter() - start < duty * period:
            pass
        if duty < 1.0:
            time.sleep((1.0 - duty) * period)


def _with_neighbour(reference, specs: list[RunSpec], duty: float) -> float:
    """Wall time [s] of the plain loop in `reference` with a neighbour process at `duty`."""
    if duty <= 0.0:
        return reference.apply(_loop, (specs,))
    other = multiprocessing.get_context("spawn").Process(target=_neighbour, args=(duty,))
    other.start()
    try:
        time.sleep(0.5)  # the neighbour's interpreter up and spinning
        return reference.apply(_loop, (specs,))
    finally:
        other.kill()
        other.join()


def _fresh_sample(
    specs: list[RunSpec], design: tuple | None
) -> tuple[float, float, float, float, float]:
    """One overhead sample on fresh processes: a new reference process and a new 1-worker
    cluster, both warm, passes loop, loop in the worker, dask, dask, loop in the worker, loop;
    (loop, dask wall, dask runs' own, loop in the worker) [s], the means of the two passes
    each, and one crba call [us] in the reference process before the passes. A process's own
    speed varies by a few per cent from one process to the next (memory layout), so one pair
    of processes is one sample of it. The loop in the worker (the same `run_experiment` loop
    as one task on the worker's compute thread) is timed in the very process the dask path
    runs in: against it, the dask path's own cost per run, free of that spread."""
    reference = multiprocessing.get_context("spawn").Pool(1)
    cluster = None
    try:
        reference.apply(_warm_up, (design,))
        speed = 1e6 * reference.apply(crba_time, (), {"repeat": 5, "number": 2000})
        cluster = _Cluster(1, design)
        loop, wall, own, inside = [], [], [], []
        for name in ("loop", "inside", "dask", "dask", "inside", "loop"):
            if name == "loop":
                loop.append(reference.apply(_loop, (specs,)))
            elif name == "inside":
                inside.append(cluster.client.submit(_loop, specs, pure=False).result())
            else:
                w, o = cluster.run(specs)
                wall.append(w)
                own.append(o)
        means = (statistics.mean(x) for x in (loop, wall, own, inside))
        return cast(tuple[float, float, float, float, float], (*means, speed))
    finally:
        if cluster is not None:
            cluster.close()
        reference.terminate()
        reference.join()


def _overhead(what: str, treated: np.ndarray, reference: np.ndarray, goal: bool = True) -> None:
    """Print treated against reference [%] over the samples: the median of the per-sample
    figures and the ratio of the mean times, each with a seeded bootstrap 95 % interval; with
    `goal`, whether each interval shows the <= 5 % goal met. The median is the robust one: the
    host slows this machine for minutes at a time, which hits single passes."""
    per = 100 * (treated / reference - 1)
    c = paired_comparison(treated, reference, seed=0, resamples=10_000)
    ratio, lo, hi = (-100 * x for x in (c.reduction, c.reduction_ci[1], c.reduction_ci[0]))
    mlo, mhi = paired_comparison(per, np.zeros_like(per), seed=0, resamples=10_000).median_ci
    line = (f"{what}: median {np.median(per):+.1f} % [{mlo:+.1f}, {mhi:+.1f}] (range "
            f"{per.min():+.1f} to {per.max():+.1f} %), means {ratio:+.1f} % [{lo:+.1f}, "
            f"{hi:+.1f}]")  # fmt: skip
    if goal and len(per) < 10:
        line += "; goal <= 5 %: too few samples for a verdict (--processes 10 or more)"
    elif goal:

        def verdict(lo: float, hi: float) -> str:
            return "met" if hi <= 5 else "not met" if lo > 5 else "not shown either way"

        line += (f"; goal <= 5 %: {verdict(mlo, mhi)} by the median's interval, "
                 f"{verdict(lo, hi)} by the means'")  # fmt: skip
    print(line)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=1, help="palindromic rounds (default 1)")
    parser.add_argument("--seeds", type=int, default=20, help="seeds per pass (default 20)")
    parser.add_argument("--profile", action="store_true", help="also 1 worker, profiler on")
    parser.add_argument("--paired", action="store_true", help="also run by run, alternated")
    parser.add_argument("--measure-1000", action="store_true", help="measure 1000 runs")
    parser.add_argument("--neighbour", action="store_true",
                        help="also the loop beside a process busy 0, 10 or 100 %% of the "
                        "time")  # fmt: skip
    parser.add_argument("--processes", type=int, default=0, metavar="K",
                        help="also K overhead samples, each on a fresh reference process and a "
                        "fresh 1-worker cluster (default 0)")  # fmt: skip
    args = parser.parse_args()
    if args.rounds < 1 or args.seeds < 1:
        print(f"bench_campaign: --rounds {args.rounds} and --seeds {args.seeds} must be >= 1",
              file=sys.stderr)  # fmt: skip
        return 2
    print(_machine())
    print(f"before: {_load()}")
    specs = campaign_specs(range(args.seeds), (2, 3))
    n = len(specs)
    design = specs[-1].design

    # the reference process first: dask's nannies put MALLOC_TRIM_THRESHOLD_ and the BLAS
    # thread counts into this process's environment when they start their workers
    reference = multiprocessing.get_context("spawn").Pool(1)
    clusters: dict[str, _Cluster] = {}
    try:
        start = time.perf_counter()
        reference.apply(_warm_up, (design,))
        print(f"reference process start-up and warm-up {time.perf_counter() - start:.1f} s")
        clusters["1 worker"] = _Cluster(1, design)
        clusters["2 workers"] = _Cluster(2, design)
        if args.profile:
            clusters["1 worker, profiler on"] = _Cluster(1, design, profile=True)
        for name, c in clusters.items():
            print(f"dask, {name}: start-up and warm-up {c.startup:.1f} s (not counted)")

        order = ["loop", *clusters]
        walls: dict[str, list[float]] = {name: [] for name in order}
        busy: dict[str, list[float]] = {name: [] for name in clusters}
        for _ in range(args.rounds):
            for name in order + order[::-1]:
                if name == "loop":
                    wall = reference.apply(_loop, (specs,))
                else:
                    wall, own = clusters[name].run(specs)
                    busy[name].append(own)
                walls[name].append(wall)
                print(f"  {name:24s} {wall:6.1f} s ({wall / n:.3f} s/run)  {_load()}", flush=True)

        t = {name: statistics.median(w) for name, w in walls.items()}
        b = {name: statistics.median(w) for name, w in busy.items()}
        passes = 2 * args.rounds
        print(f"medians over {passes} passes of {n} runs each:")
        print(f"run_experiment loop, plain process: {t['loop']:.1f} s ({t['loop'] / n:.3f} s/run)")
        for name in clusters:
            print(f"dask, {name}: {t[name]:.1f} s ({t[name] / n:.3f} s/run; the runs' own time in "
                  f"the workers {b[name]:.1f} s)")  # fmt: skip
        for name in [k for k in clusters if k.startswith("1 worker")]:
            print(f"per-run overhead of the dask path ({name}) against the loop: "
                  f"{100 * (t[name] - t['loop']) / t['loop']:+.1f} % (goal <= 5 %)")  # fmt: skip
            print(f"  dask's own (scheduling, transfer, Parquet writes: wall time against the "
                  f"runs' own time): {100 * (t[name] - b[name]) / b[name]:+.1f} %")  # fmt: skip
            print(f"  the runs' own time in the worker against the loop: "
                  f"{100 * (b[name] - t['loop']) / t['loop']:+.1f} %")  # fmt: skip
            cpu = clusters[name].cpu[1:]  # without the warm-up pass
            own, compute, loop, client, runs = (sum(c[i] for c in cpu) for i in range(5))
            print(f"  in the worker: a run's thread off the CPU {100 * (own - compute) / own:.1f} %"
                  f" of its time (waiting for the GIL or the core), the event loop "
                  f"{1e3 * loop / runs:.1f} ms of CPU per run; this process (client, scheduler, "
                  f"nanny) {1e3 * client / runs:.1f} ms per run")  # fmt: skip
        t1, t2 = t["1 worker"], t["2 workers"]
        efficiency = 100 * t1 / (2 * t2)
        print(f"parallel efficiency, 2 workers against 1: {efficiency:.0f} % (goal >= 80 %)")

        if args.paired:
            # each run in the reference process and in each 1-worker cluster in turn (the
            # order alternating), timed inside the call: the load drifts little within a pair
            ones = {k: c for k, c in clusters.items() if k.startswith("1 worker")}
            names = ["loop", *ones]
            times: dict[str, list[float]] = {name: [] for name in names}
            for i, spec in enumerate(specs):
                for name in names if i % 2 == 0 else names[::-1]:
                    if name == "loop":
                        times[name].append(reference.apply(_one, (spec,)))
                    else:
                        future = ones[name].client.submit(_one, spec, pure=False)
                        times[name].append(future.result())
            for name in ones:
                ratios = [w / r for w, r in zip(times[name], times["loop"], strict=True)]
                slower = 100 * (statistics.median(ratios) - 1)
                print(f"paired, run by run ({n} pairs): a run in the worker ({name}) against the "
                      f"plain process, median {slower:+.1f} %")  # fmt: skip

        if args.processes > 0:
            # the process-to-process spread: fresh processes for every sample
            samples = []
            for k in range(args.processes):
                loop, wall, own, inside, speed = _fresh_sample(specs, design)
                samples.append((loop, wall, own, inside))
                print(f"  fresh processes {k + 1} (crba {speed:.2f} us): loop {loop / n:.3f} "
                      f"s/run, in the worker {inside / n:.3f} s/run, dask {wall / n:.3f} s/run: "
                      f"{100 * (wall - loop) / loop:+.1f} % against the loop, "
                      f"{100 * (wall - inside) / inside:+.1f} % against the loop in the worker"
                      f"  {_load()}", flush=True)  # fmt: skip
            loops, walls_, owns, insides = (np.array(x) for x in zip(*samples, strict=True))
            print(
                f"over {args.processes} fresh pairs of processes (per-sample median, range; "
                "the ratio of the mean times with its seeded bootstrap 95 % interval over "
                "the samples):"
            )
            _overhead("per-run overhead of the dask path against the plain loop", walls_, loops)
            _overhead("  the dask path against the loop in the same worker process", walls_,
                      insides, goal=False)  # fmt: skip
            _overhead("  dask's own (wall time against the runs' own time)", walls_, owns,
                      goal=False)  # fmt: skip
            _overhead("  the loop in the worker against the plain loop", insides, loops,
                      goal=False)  # fmt: skip

        if args.neighbour:
            # the plain loop with the other core idle, 10 % busy and 100 % busy, palindromic
            duties = (0.0, 0.1, 1.0)
            spent: dict[float, list[float]] = {d: [] for d in duties}
            for _ in range(2 * args.rounds):
                for d in duties + duties[::-1]:
                    spent[d].append(_with_neighbour(reference, specs, d))
            idle = statistics.median(spent[0.0])
            for d in duties:
                m = statistics.median(spent[d])
                print(f"plain loop, the other core {100 * d:3.0f} % busy: {m / n:.3f} s/run, "
                      f"{100 * (m - idle) / idle:+.1f} % (median of {len(spent[d])} passes; "
                      f"range {min(spent[d]) / n:.3f}-{max(spent[d]) / n:.3f} s/run)")  # fmt: skip

        if args.measure_1000:
            big = campaign_specs(range(250), (1, 2, 3), ablation=True)
            wall, _ = clusters["2 workers"].run(big)
            print(f"1000-run campaign (experiments 1-3 + ablation, 250 seeds), 2 workers: "
                  f"{wall:.0f} s measured ({wall / 60:.1f} min; + "
                  f"{clusters['2 workers'].startup:.0f} s start-up)")  # fmt: skip
        else:
            print(f"1000-run campaign, 2 workers: about {1000 * t2 / n:.0f} s "
                  f"({1000 * t2 / n / 60:.1f} min) extrapolated from the {n} runs of experiments "
                  "2 and 3 (experiment 1 differs; --measure-1000 measures it)")  # fmt: skip
    finally:
        # in reverse: each cluster restores the logging level it found when it started
        for c in reversed(clusters.values()):
            c.close()
        reference.terminate()
        reference.join()
    print(f"after: {_load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
