"""Campaigns on dask: the same seeds give the same rows on any number of workers, resumed or not,
and a campaign killed at any point leaves only whole rows behind."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from spacepeg.campaign import (
    CAMPAIGN_COLUMNS,
    METRIC_COLUMNS,
    NAMED_METRICS,
    RunSpec,
    _Row,
    _write_part,
    campaign_specs,
    compact,
    load_campaign,
    local_cluster,
    plot_campaign,
    run_campaign,
    run_specs,
)
from spacepeg.errors import ConfigurationError
from spacepeg.experiment_setup import ExperimentSetup

SEEDS, EXPERIMENTS = [3, 4], (2, 3)


@pytest.fixture(scope="module")
def client():
    from dask.distributed import Client

    with local_cluster(2) as cluster, Client(cluster) as c:
        yield c


@pytest.fixture(scope="module")
def two_workers(client, tmp_path_factory):
    path = tmp_path_factory.mktemp("two") / "c.parquet"
    return run_campaign(SEEDS, EXPERIMENTS, path=path, client=client, progress=False)


def _same_rows(a, b) -> None:
    """Every column but the wall time equal, bit for bit (NaN where NaN)."""
    import pandas as pd

    pd.testing.assert_frame_equal(
        a.to_frame().drop(columns=["wall_time"]), b.to_frame().drop(columns=["wall_time"]),
        check_exact=True,
    )  # fmt: skip


def _raw_rows(path: Path) -> list[tuple[str, int]]:
    parts = [p for p in path.glob("*.parquet") if not p.name.startswith(".")]
    table = pa.concat_tables([pq.read_table(p) for p in parts])
    return list(zip(table["experiment"].to_pylist(), table["seed"].to_pylist(), strict=True))


@pytest.mark.slow  # closed-loop runs on a dask cluster
def test_rows_have_every_column_and_metric(two_workers):
    frame = two_workers.to_frame()
    assert tuple(frame.columns) == CAMPAIGN_COLUMNS
    assert set(METRIC_COLUMNS) <= set(frame.columns)
    assert len(frame) == len(SEEDS) * len(EXPERIMENTS)
    assert (frame["error"] == "").all()
    assert (frame["wall_time"] > 0).all()
    # experiment 3's controller terms are measured, experiment 2's are not
    assert frame.loc[frame.experiment == "3", "term_ks_rms"].notna().all()
    assert frame.loc[frame.experiment == "2", "term_ks_rms"].isna().all()


@pytest.mark.slow  # closed-loop runs on a dask cluster
def test_one_worker_two_workers_and_resumed_give_identical_rows(two_workers, client, tmp_path):
    one = run_campaign(SEEDS, EXPERIMENTS, path=tmp_path / "one.parquet", workers=1,
                       progress=False)  # fmt: skip
    _same_rows(one, two_workers)

    # interrupted after k = 1 finished run, then resumed
    path, seen = tmp_path / "resumed.parquet", []

    def stop(row):
        seen.append(row)
        raise KeyboardInterrupt

    specs = campaign_specs(SEEDS, EXPERIMENTS)
    with pytest.raises(KeyboardInterrupt):
        run_specs(specs, path, client=client, batch=1, progress=False, on_run=stop)
    partial = load_campaign(path)
    assert len(partial.frame) == 1
    with pytest.raises(ConfigurationError, match="resume"):
        run_specs(specs, path, client=client, progress=False)
    resumed = run_specs(specs, path, client=client, resume=True, progress=False)
    _same_rows(resumed, two_workers)
    rows = _raw_rows(path)
    assert len(rows) == len(set(rows)) == len(specs)


def test_resume_refuses_other_parameters(client, tmp_path):
    spec = RunSpec("2", ExperimentSetup(2, seed=3))
    run_specs([spec], tmp_path / "c.parquet", client=client, progress=False)
    other = RunSpec("2", ExperimentSetup(2, seed=3, design=(np.zeros(7), np.full(7, 5000.0))))
    with pytest.raises(ConfigurationError, match="parameter hash"):
        run_specs([other], tmp_path / "c.parquet", client=client, resume=True, progress=False)


def _worker_callbacks(dask_worker) -> list[str]:
    return sorted(dask_worker.periodic_callbacks)


def test_local_workers_run_without_the_profiler_unless_asked(client):
    import dask
    from dask.distributed import Client

    key = "distributed.worker.profile.enabled"
    for names in client.run(_worker_callbacks).values():  # the module's cluster: the default
        assert "profile" not in names and "heartbeat" in names
    with dask.config.set({key: False}):
        with local_cluster(1, profile=True) as cluster, Client(cluster) as c:
            assert all("profile" in names for names in c.run(_worker_callbacks).values())
        assert dask.config.get(key) is False  # the cluster's setting did not leak out


@pytest.mark.slow  # closed-loop runs on a dask cluster
def test_hidden_partial_files_are_never_read(two_workers, tmp_path):
    import shutil

    path = tmp_path / "copy.parquet"
    shutil.copytree(two_workers.path, path)
    # what a kill during a write leaves: a truncated hidden temporary file
    data = next(path.glob("part-*.parquet")).read_bytes()
    (path / ".part-x.parquet.tmp").write_bytes(data[: len(data) // 2])
    (path / ".part-y.parquet").write_bytes(data[: len(data) // 2])
    _same_rows(load_campaign(path), two_workers)


@pytest.mark.slow  # closed-loop runs on a dask cluster
def test_a_killed_campaign_resumes_and_reads(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1] / "src")}
    out = tmp_path / "killed"
    argv = [sys.executable, "-m", "spacepeg", "campaign", "--seeds", "4", "--first-seed", "3",
            "--workers", "1", "--batch", "1", "--out", str(out)]  # fmt: skip
    proc = subprocess.Popen(argv, env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)  # fmt: skip
    dataset = out / "campaign.parquet"
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None:
            if len(list(dataset.glob("part-*.parquet"))) >= 2:
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the campaign finished before it could be killed"
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the CLI and its dask workers, mid-campaign
        proc.wait()
    partial = load_campaign(dataset)
    assert 2 <= len(partial.frame) < 12
    done = subprocess.run([*argv, "--resume"], env=env, capture_output=True, text=True,
                          timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stderr
    result = load_campaign(dataset)
    assert len(result.frame) == 12
    rows = _raw_rows(dataset)
    assert len(rows) == len(set(rows)) == 12
    assert (out / "campaign.md").read_text().count("| 1 |") == 1
    # the runs before the kill are the same as the ones the resumed campaign would make
    merged = result.to_frame().set_index(["experiment", "seed"])
    before = partial.to_frame().set_index(["experiment", "seed"])
    cols = [m for m in METRIC_COLUMNS if m in before.columns]
    assert merged.loc[before.index, cols].equals(before[cols])


@pytest.mark.slow  # closed-loop runs on a dask cluster
def test_rows_from_before_a_metric_existed_read_with_nan(two_workers, client, tmp_path):
    path = tmp_path / "old.parquet"
    path.mkdir()
    old = pq.read_table(next(two_workers.path.glob("part-*.parquet"))).drop_columns(["jammed"])
    pq.write_table(old, path / "part-0.parquet")
    frame = load_campaign(path).to_frame()
    assert tuple(frame.columns) == CAMPAIGN_COLUMNS and frame["jammed"].isna().all()
    with pytest.raises(ConfigurationError, match="another version"):
        run_specs(campaign_specs(SEEDS, EXPERIMENTS), path, client=client, resume=True,
                  progress=False)  # fmt: skip


@pytest.mark.slow  # closed-loop runs on a dask cluster
def test_compact_keeps_every_row_in_one_part(two_workers, tmp_path):
    import shutil

    path = tmp_path / "copy.parquet"
    shutil.copytree(two_workers.path, path)
    _write_part(path, two_workers.to_frame().head(1).to_dict("records"))  # a duplicate row
    assert len(list(path.glob("part-*.parquet"))) >= 2
    compact(path)
    assert len(list(path.glob("part-*.parquet"))) == 1
    rows = _raw_rows(path)
    assert len(rows) == len(set(rows)) == len(two_workers.frame)
    _same_rows(load_campaign(path), two_workers)


@pytest.mark.slow  # closed-loop runs on a dask cluster
def test_summary_is_the_statistics_of_the_rows(two_workers):
    values = two_workers.values("2", "peak_base_force")
    stats = two_workers.summary()["2"]["peak_base_force"]
    assert stats["mean"] == pytest.approx(values.mean())
    assert stats["std"] == pytest.approx(values.std(ddof=1))
    assert stats["median"] == pytest.approx(np.median(values))
    assert stats["n"] == 2 and stats["unit"] == "N"
    table = two_workers.markdown()
    assert "| 2 |" in table and "base force peak, whole run [N]" in table


@pytest.mark.slow  # closed-loop runs on a dask cluster
def test_plot_is_written(two_workers, tmp_path):
    path = plot_campaign(two_workers, tmp_path / "c.png")
    assert path.stat().st_size > 5000


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"seeds": []}, "non-empty"), ({"seeds": [-1]}, "seeds"), ({"experiments": (5,)}, "unknown"),
     ({"workers": 0}, "workers"), ({"base": "floating-x"}, "base")],
)  # fmt: skip
def test_bad_input(kwargs, match, tmp_path):
    with pytest.raises(ConfigurationError, match=match):
        run_campaign(**{"progress": False, "path": tmp_path / "c", **kwargs})


def test_unreachable_scheduler_is_a_configuration_error(tmp_path, monkeypatch):
    monkeypatch.setattr("spacepeg.campaign.CONNECT_TIMEOUT", "1s")
    with pytest.raises(ConfigurationError, match="scheduler"):
        run_campaign([0], (2,), path=tmp_path / "c", scheduler="tcp://127.0.0.1:9",
                     progress=False)  # fmt: skip
    assert not (tmp_path / "c").exists(), "the dataset folder is made only once connected"


def test_the_scheduler_variable_is_used_when_no_address_is_given(tmp_path, monkeypatch):
    """SPACEPEG_SCHEDULER names the cluster instead of a local one: an unreachable one is the
    same clear error, naming the variable's address."""
    monkeypatch.setattr("spacepeg.campaign.CONNECT_TIMEOUT", "1s")
    monkeypatch.setenv("SPACEPEG_SCHEDULER", "tcp://127.0.0.1:9")
    with pytest.raises(ConfigurationError, match=re.escape("tcp://127.0.0.1:9")):
        run_campaign([0], (2,), path=tmp_path / "c", progress=False)


def test_load_of_a_missing_dataset_names_it(tmp_path):
    with pytest.raises(ConfigurationError, match="does not exist"):
        load_campaign(tmp_path / "nothing")


@pytest.mark.slow  # closed-loop runs on a dask cluster
def test_ctrl_c_stops_cleanly_and_keeps_the_finished_runs(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1] / "src")}
    out = tmp_path / "interrupted"
    # 30 seeds (90 runs): far more than can finish between the second part file and the signal
    argv = [sys.executable, "-m", "spacepeg", "campaign", "--seeds", "30", "--workers", "2",
            "--batch", "1", "--out", str(out)]  # fmt: skip

    # the CLI as a terminal starts it: SIGINT at its default disposition. A shell without job
    # control starts background commands with SIGINT ignored, and Python keeps an ignored
    # SIGINT ignored (no KeyboardInterrupt): a test suite run as such a job handed that on,
    # and the campaign ran to its end through the signal
    def default_sigint() -> None:
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    proc = subprocess.Popen(argv, env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_sigint)  # fmt: skip
    dataset = out / "campaign.parquet"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        if len(list(dataset.glob("part-*.parquet"))) >= 2:
            break
        time.sleep(0.05)
    assert proc.poll() is None, f"the campaign ended before the signal: {proc.stderr.read()}"
    os.killpg(proc.pid, signal.SIGINT)  # a terminal's Ctrl-C: the CLI and its workers
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130
    lines = [x for x in err.replace("\r", "\n").splitlines() if x and not x.startswith("campaign")]
    assert len(lines) == 1 and "interrupted; finished runs are kept" in lines[0], lines
    kept = load_campaign(dataset)
    assert 2 <= len(kept.frame) < 90
    assert (kept.frame["error"] == "").all()


def test_a_row_travels_as_one_pickle():
    """The task's result crosses to the client in a few frames, not one per value: dask
    serialises a bare dict value by value (some 40 frames for a row)."""
    from distributed.protocol import dumps, loads
    from distributed.protocol.serialize import Serialize

    row = {name: float(i) for i, name in enumerate(CAMPAIGN_COLUMNS)}
    row.update(experiment="3", version="x", params_hash="0" * 16, error="")
    bare = dumps({"data": {"k": Serialize(row)}})
    wrapped = dumps({"data": {"k": Serialize(_Row(row))}})
    assert len(bare) > len(CAMPAIGN_COLUMNS) / 2  # what the wrapper is for
    assert len(wrapped) <= 4
    assert loads(wrapped)["data"]["k"].values == row


def _in_memory(seeds=(0,)):
    """A CampaignResult of made-up rows (no runs): experiments 1 and 2 over `seeds`."""
    import pandas as pd

    from spacepeg.campaign import CampaignResult

    rows = []
    for e in ("1", "2"):
        for s in seeds:
            row = dict.fromkeys(METRIC_COLUMNS, 1.0 + s)
            row.update(experiment=e, seed=s, inserted=True, jammed=False, jam_retries=0,
                       error="")  # fmt: skip
            rows.append(row)
    return CampaignResult(pd.DataFrame(rows))


def test_the_short_table_has_the_chosen_metrics_only():
    """Issue 26, 9: the command prints a few columns; campaign.md keeps every metric."""
    result = _in_memory((0, 1))
    short = result.markdown(["inserted", "sudden_change"])
    head = short.splitlines()[0]
    assert (
        head
        == "| experiment | runs | inserted [share] | sudden change (transition peak - F_d) [N] |"
    )
    assert "| 1 | 2 | 100% | 1.50 ± 0.71 (1.50) |" in short
    # every metric but the named ones (the outcome, the transition's event: counts, on request)
    named = len(NAMED_METRICS)
    assert named == 2
    assert result.markdown().splitlines()[0].count("|") == len(METRIC_COLUMNS) - named + 3
    with pytest.raises(ConfigurationError, match=r"metrics \['peak'\] are unknown"):
        result.markdown(["peak"])


def test_the_campaign_figure_speaks_the_metric_vocabulary(tmp_path, monkeypatch):
    """Issue 26, 9: panel titles are the metrics' labels, y axes a quantity with its unit, and
    one seed is "1 seeded hole offset"."""
    from spacepeg import _io
    from spacepeg.experiments import METRICS

    drawn = []
    monkeypatch.setattr(_io, "atomic_savefig", lambda fig, path: drawn.append(fig) or path)
    plot_campaign(_in_memory(), tmp_path / "c.png")
    (fig,) = drawn
    titles = [ax.get_title() for ax in fig.axes]
    names = ("sudden_change", "peak_base_force", "force_rms_error_search")
    assert titles == [METRICS[n].label for n in names]
    assert [ax.get_ylabel() for ax in fig.axes] == ["force [N]"] * 3
    assert fig._suptitle.get_text() == "1 seeded hole offset and model errors"


# --- the parameters a run is hashed by ------------------------------------------------------
PAPER_OPTIMUM_DESIGN = (
    (0.0026994014559096335, -1.5668090426311867, -0.0002629055996783558, 1.5706366125696913,
     -1.5703737069700132, -1.5668090426311867, -0.002699401455909633),
    (1676.121717129769, 4289.0561029377, 3694.8828401580977, 1000.0, 1000.0,
     3104.604580676085, 3653.7848972545653),
)  # fmt: skip
"""`experiments.paper_optimum()`'s posture [rad] and gains [N m/rad], as the committed study
ran them, written out: the hashes below need no optimiser."""

PINNED_HASHES = {
    ("1", "hold"): "fbe81dcc55f0d68e", ("1", "release"): "0c0bbe5ccab05e5e",
    ("2", "hold"): "25e8c5f214e30e78", ("2", "release"): "eac4f599a86d5cd3",
    ("3", "hold"): "d2ffaf521c104c41", ("3", "release"): "e0a0f4e95a7e5eb4",
    ("3-no-compensation", "hold"): "f4651a7ca32ef86a",
    ("3-no-compensation", "release"): "2cea44e635abae30",
    ("2-at-q_ini1", "hold"): "024c32dc90d553e6", ("2-at-q_ini1", "release"): "14372592ba637555",
    ("3-eps0.05", "hold"): "c48098d9df104da7", ("3-eps0.05", "release"): "a16df01f56b33650",
    ("3-eps0.005", "hold"): "d4a7ba1f1a1bec0c", ("3-eps0.005", "release"): "d0a8a4c5942de3db",
    ("1-lossy", "hold"): "2e40c9ee2fb1ef3c", ("1-lossy", "release"): "66493f8f43e91b6c",
    ("3-lossy", "hold"): "736c9ff606736083", ("3-lossy", "release"): "a59b9e5e8ffaf65c",
    ("flex-ini-00", "hold"): "4b8d4367ee389ab1", ("flex-ini-00", "release"): "02743d4d61b341db",
}  # fmt: skip
"""`params_hash` of the study's specs at PAPER_OPTIMUM_DESIGN, as computed before runs were made
of `ExperimentSetup` (the committed rows of docs/study/study.parquet have them): an existing
dataset resumes only while they stay. A new version (`spacepeg.__version__`) or other paper
constants change them all, on purpose."""

CAMPAIGN_HASHES = {"1": "b12286dc8724753a", "2": "a230932cf2602a64", "3": "881a8b5f3daf5ade",
                   "3-no-compensation": "0f7cc23789620464"}  # fmt: skip
"""`params_hash` of `campaign_specs(ablation=True, base="floating")` at PAPER_OPTIMUM_DESIGN, as
computed before runs were made of `ExperimentSetup`: the plate in the world, as every floating
run had it then (its runs keep these hashes with target="world"; the floating base's default
is now the plate on the bus, whose runs hash anew)."""


def _optimum():
    from types import SimpleNamespace

    q, kc = PAPER_OPTIMUM_DESIGN
    return SimpleNamespace(q=np.array(q), kc=np.array(kc))  # what the specs read of an optimum


def _hand_specs():
    """Runs given by hand, with today's parameters dicts: (spec, its dict, its hash)."""
    from spacepeg.campaign import restitution_environment
    from spacepeg.control import SlidingModeParams
    from spacepeg.task import TaskSettings

    base = {
        "experiment": 2, "compensation": True, "design": None, "epsilon": None,
        "hole_offset": None, "base": "fixed", "transition": "hold", "restitution": None,
    }  # fmt: skip
    mixed = ExperimentSetup(
        3, hole_offset=(0.001, 0.0, 0.002), sliding_mode=SlidingModeParams(epsilon=0.05),
        environment=restitution_environment(0.5), task=TaskSettings(transition="release"),
        compensation=False,
    )  # fmt: skip
    return [
        (RunSpec("2", ExperimentSetup(2, seed=3)), base, "50c9b2979cad1605"),
        (RunSpec("g", ExperimentSetup(2, hole_offset=(0.001, -0.002))),
         {**base, "hole_offset": (0.001, -0.002)}, "f6b7012fd1086786"),
        (RunSpec("p", ExperimentSetup(1, hole_offset="paper")),
         {**base, "experiment": 1, "hole_offset": "paper"}, "b8177a77a234ff75"),
        (RunSpec("z", mixed),
         {**base, "experiment": 3, "compensation": False, "epsilon": 0.05,
          "hole_offset": (0.001, 0.0, 0.002), "transition": "release", "restitution": 0.5},
         "f518fba2cd8b124c"),
    ]  # fmt: skip


def test_params_hash_of_todays_specs_is_pinned():
    """The parameters of the runs the campaign, the study and a user could give before runs
    were made of `ExperimentSetup` hash as they did, so their datasets still resume."""
    from spacepeg.campaign import params_hash
    from spacepeg.scenarios import OPTIMA
    from spacepeg.study import study_specs

    given = dict.fromkeys(OPTIMA, _optimum())  # the other optima's PSO is not what is pinned
    specs = study_specs(1, designs=2, offsets=1, epsilon_seeds=1, optimum=_optimum(),
                        optima=given)  # fmt: skip
    hashes = {(s.label, s.transition): params_hash(s) for s in specs}
    assert {k: hashes[k] for k in PINNED_HASHES} == PINNED_HASHES
    from dataclasses import replace

    floating = campaign_specs([0, 5], ablation=True, optimum=_optimum(), base="floating")
    world = [replace(s, setup=replace(s.setup, target="world")) for s in floating]
    assert {s.label: params_hash(s) for s in world} == CAMPAIGN_HASHES
    assert len({params_hash(s) for s in world}) == len(CAMPAIGN_HASHES)  # seeds not hashed
    on_bus = {s.label: params_hash(s) for s in floating}  # the default: the plate on the bus
    assert not set(on_bus.values()) & set(CAMPAIGN_HASHES.values())
    assert all(s.parameters()["target"] == "bus" for s in floating)
    fixed = {
        s.label: params_hash(s) for s in campaign_specs([1], ablation=True, optimum=_optimum())
    }
    assert fixed == {a: PINNED_HASHES[(a, "hold")] for a in CAMPAIGN_HASHES}
    for spec, parameters, pinned in _hand_specs():
        assert spec.parameters() == parameters
        assert params_hash(spec) == pinned, spec.label


def test_the_pinned_hashes_are_the_committed_study_rows():
    from pathlib import Path

    folder = Path(__file__).resolve().parents[1] / "docs" / "study" / "study.parquet"
    frame = load_campaign(folder).to_frame()
    for (label, reading), pinned in PINNED_HASHES.items():
        rows = frame[(frame["experiment"] == label) & (frame["transition"] == reading)]
        assert set(rows["params_hash"]) == {pinned}, (label, reading)


def test_other_fields_are_hashed_only_where_they_differ_from_their_defaults():
    from dataclasses import replace

    from spacepeg.campaign import params_hash, restitution_environment
    from spacepeg.contact import Environment
    from spacepeg.control import SlidingModeParams
    from spacepeg.floating import SpacecraftBase
    from spacepeg.task import TaskSettings

    plain = ExperimentSetup(2)
    today = RunSpec("2", plain).parameters()
    # the defaults, given explicitly, are today's parameters
    for same in (replace(plain, task=TaskSettings()), replace(plain, joints="rigid"),
                 replace(plain, target="world"), replace(plain, substep_factor=None),
                 replace(plain, gravity=False)):  # fmt: skip
        assert RunSpec("2", same).parameters() == today
    changed = {
        "substep_factor": (replace(plain, substep_factor=0.05), 0.05),
        "min_substeps": (replace(plain, min_substeps=4), 4),
        "spacecraft": (
            replace(plain, base="floating", spacecraft=SpacecraftBase(mass=300.0)),
            300.0,
        ),
        "task": (replace(plain, task=TaskSettings(time_limit=10.0)), 10.0),
        "sliding_mode": (replace(plain, sliding_mode=SlidingModeParams(K=20.0)), 20.0),
        "environment": (replace(plain, environment=Environment(friction=0.3)), 0.3),
        "gravity": (replace(plain, gravity=True), True),
    }
    hashes = {params_hash(RunSpec("2", plain))}
    for name, (setup, value) in changed.items():
        p = RunSpec("2", setup).parameters()
        extra = {k: v for k, v in p.items() if k not in today or v != today[k]}
        assert name in extra, name
        assert value in (extra[name].values() if isinstance(extra[name], dict) else [extra[name]])
        hashes.add(params_hash(RunSpec("2", setup)))
    assert len(hashes) == len(changed) + 1
    # a sliding mode of its epsilon alone, a restitution environment: today's keys only
    eps = RunSpec("3", ExperimentSetup(3, sliding_mode=SlidingModeParams(epsilon=0.05)))
    assert eps.parameters() == {**today, "experiment": 3, "epsilon": 0.05}
    lossy = RunSpec("1", ExperimentSetup(1, environment=restitution_environment(0.5)))
    assert lossy.parameters() == {**today, "experiment": 1, "restitution": 0.5}
    other = RunSpec("2", ExperimentSetup(2, environment=Environment(restitution=0.5)))
    assert other.parameters()["restitution"] is None  # not at RESTITUTION_SPEED
    assert other.parameters()["environment"]["restitution_speed"] == 1.0
    with pytest.raises(ConfigurationError, match="expected an ExperimentSetup"):
        RunSpec("2", 2)  # type: ignore[arg-type]


def test_rows_round_trip_through_parquet_with_every_column(tmp_path):
    """`_execute`'s rows, of a short run and of a run the plant refuses, keep their columns,
    in order, and their values through a Parquet part."""
    import pandas as pd

    from spacepeg import paper
    from spacepeg.campaign import _execute, params_hash
    from spacepeg.control import SlidingModeParams
    from spacepeg.task import TaskSettings

    ini = (paper.Q_INI1, paper.KC_INITIAL)
    short = ExperimentSetup(3, seed=1, design=ini, sliding_mode=SlidingModeParams(epsilon=0.05),
                            task=TaskSettings(time_limit=2.0, transition="release"))  # fmt: skip
    refused = ExperimentSetup(2, seed=2, design=ini, hole_offset=(1e-3, 2e-3), substep_factor=-1.0)
    specs = [RunSpec("3-short", short), RunSpec("2-refused", refused)]
    rows = [_execute(s) for s in specs]
    assert all(tuple(row) == CAMPAIGN_COLUMNS for row in rows)
    ran, failed = rows
    assert ran["error"] == "" and ran["epsilon"] == 0.05 and ran["transition"] == "release"
    assert ran["controller"] == 3 and ran["compensation"] and np.isnan(ran["restitution"])
    assert failed["error"].startswith("ConfigurationError: substep_factor = -1.0")
    assert (failed["hole_offset_x"], failed["hole_offset_y"], failed["hole_offset_z"]) == (
        1e-3, 2e-3, 0.0,
    )  # fmt: skip
    assert [r["params_hash"] for r in rows] == [params_hash(s) for s in specs]
    path = tmp_path / "c.parquet"
    path.mkdir()
    _write_part(path, rows)
    frame = load_campaign(path).to_frame()
    assert tuple(frame.columns) == CAMPAIGN_COLUMNS
    expected = pd.DataFrame(rows).sort_values(["experiment", "seed"]).reset_index(drop=True)
    pd.testing.assert_frame_equal(frame, expected, check_dtype=False, check_exact=True)


@contextlib.contextmanager
def _peer(reply: bytes | None):
    """A TCP server on 127.0.0.1 that accepts and then sends `reply` (None: says nothing, as an
    HTTP server waiting for a request does); its address."""
    import socket
    import threading

    server = socket.create_server(("127.0.0.1", 0))
    server.settimeout(0.2)
    stop, held = threading.Event(), []

    def serve():
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except OSError:
                continue
            held.append(conn)
            if reply is not None:
                conn.sendall(reply)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    finally:
        stop.set()
        thread.join()
        for conn in held:
            conn.close()
        server.close()


@pytest.mark.parametrize(
    "reply, match",
    [(None, "nothing answered"),  # an HTTP server: accepts, waits for a request
     (b"\xff" * 64, "does not speak dask's protocol"),  # stray bytes: a huge frame length
     (b"HTTP/1.0 400 Bad Request\r\n\r\n", "does not speak dask's protocol")],
)  # fmt: skip
def test_a_peer_that_is_not_a_scheduler_is_refused_in_bounded_time(reply, match, tmp_path):
    """Issue 32, 4: what accepts a connection but is no dask scheduler fails within
    `PROBE_TIMEOUT` with a ConfigurationError, and nothing is written."""
    from spacepeg.campaign import PROBE_TIMEOUT

    with _peer(reply) as address:
        with pytest.raises(ConfigurationError, match=match) as info:
            run_campaign([0], (2,), path=tmp_path / "c", scheduler=address, progress=False)
    assert address in str(info.value) and "cannot reach the dask scheduler" in str(info.value)
    assert PROBE_TIMEOUT <= 2.5
    assert not (tmp_path / "c").exists()


def test_the_probe_accepts_a_scheduler_and_refuses_a_worker():
    """The probe's positive side: a real dask scheduler passes it; one of its workers answers
    dask's protocol but is refused by name."""
    from distributed import LocalCluster

    from spacepeg.campaign import probe_scheduler

    options = dict(processes=False, threads_per_worker=1, dashboard_address=None)
    with LocalCluster(n_workers=1, host="127.0.0.1", protocol="tcp", **options) as cluster:
        probe_scheduler(cluster.scheduler_address)
        worker = next(iter(cluster.scheduler_info["workers"]))
        with pytest.raises(ConfigurationError, match="not a scheduler"):
            probe_scheduler(worker)


def test_an_interrupt_before_any_run_finished_leaves_nothing(tmp_path, monkeypatch):
    """Issue 32, 4: Ctrl-C before the first row is written removes the dataset folder the call
    made (nothing half-made is left); a folder that was there before (--resume) is kept."""
    from spacepeg import campaign

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(campaign, "_run_todo", interrupted)
    fresh = tmp_path / "fresh.parquet"
    with pytest.raises(KeyboardInterrupt):
        campaign.run_specs(campaign_specs([0]), fresh, client=object(), progress=False)
    assert not fresh.exists()
    kept = tmp_path / "kept.parquet"
    kept.mkdir()
    with pytest.raises(KeyboardInterrupt):
        campaign.run_specs(campaign_specs([0]), kept, client=object(), progress=False)
    assert kept.is_dir()


def test_the_cli_says_nothing_was_written_when_interrupted_before_any_run(
    tmp_path, monkeypatch, capsys
):
    """The command's one line matches what is on disk: nothing, before any run finished."""
    from spacepeg import campaign
    from spacepeg.cli import main

    @contextlib.contextmanager
    def no_cluster(*args, **kwargs):
        yield object()

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(campaign, "connect", no_cluster)
    monkeypatch.setattr(campaign, "_run_todo", interrupted)
    code = main(["campaign", "--seeds", "1", "--out", str(tmp_path / "c")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 130
    assert err == ["spacepeg: interrupted before any run finished; nothing was written"]
    assert not (tmp_path / "c" / "campaign.parquet").exists()


def test_campaign_options_or_their_keyword_shorthands_run_the_same(tmp_path, monkeypatch):
    """``options=CampaignOptions(...)`` and its fields as keywords reach the runs' loop alike
    (`run_campaign`, `run_specs`); a shorthand beside the value replaces its field; a keyword
    of neither is refused before any cluster is reached."""
    from spacepeg import campaign
    from spacepeg.campaign import CampaignOptions

    seen = []

    class Stop(Exception):
        pass

    def record(c, todo, path, total, progress, batch, flush_seconds, on_run):
        seen.append((c, [s.setup for s in todo], progress, on_run))
        raise Stop

    monkeypatch.setattr(campaign, "_run_todo", record)
    client, on_run = object(), print
    calls = [
        lambda p: run_campaign([0], [1], path=p, options=CampaignOptions(client, progress=False,
                                                                         on_run=on_run)),
        lambda p: run_campaign([0], [1], path=p, client=client, progress=False, on_run=on_run),
        lambda p: run_campaign([0], [1], path=p, options=CampaignOptions(client, on_run=on_run),
                               progress=False),
        lambda p: run_specs(campaign_specs([0], [1]), p, client=client, progress=False,
                            on_run=on_run),
    ]  # fmt: skip
    for i, call in enumerate(calls):
        with pytest.raises(Stop):
            call(tmp_path / f"c{i}.parquet")
    assert len(seen) == 4 and all(s[0] is client and s[3] is on_run for s in seen)
    assert all(s[1:3] == seen[0][1:3] for s in seen) and seen[0][2] is False
    with pytest.raises(ConfigurationError, match="'worker'"):
        run_specs(campaign_specs([0], [1]), tmp_path / "x.parquet", worker=2)
    with pytest.raises(ConfigurationError, match="options"):
        run_campaign([0], [1], path=tmp_path / "y.parquet", options={"workers": 2})
    assert not (tmp_path / "x.parquet").exists() and not (tmp_path / "y.parquet").exists()
