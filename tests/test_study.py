"""The study: its statistics against closed forms and brute force, its verdict rule, and a small
study end to end (4 seeds, 4 designs) writing claims.md with every claim."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.stats import spearmanr
from spread import assert_rel

from spacepeg import paper
from spacepeg.errors import ConfigurationError
from spacepeg.study import (
    ARMS,
    COMPARISONS,
    FLEXIBLE_SUFFIX,
    LOSSY_RESTITUTION,
    PLANT_ARMS,
    SENSITIVITY_ARMS,
    flexibility_designs,
    paired_comparison,
    rank_correlation,
    study_specs,
    verdict,
)
from spacepeg.task import TRANSITIONS

# the optima the specs pin, given (the PSO runs are not what these tests check)
OPTIMA = {
    index: SimpleNamespace(q=paper.Q_INI1.copy(), kc=np.full(7, 1000.0 + 1000.0 * i))
    for i, index in enumerate(("radius", "axial", "effective_mass", "predicted_peak"))
}


def test_paired_comparison_statistics():
    rng = np.random.default_rng(3)
    ref = rng.uniform(20, 80, 60)
    treated = ref - 10 + rng.normal(0, 2, 60)
    treated[5] = np.nan  # left out as a pair
    c = paired_comparison(treated, ref, seed=1, resamples=4000)
    ok = np.isfinite(treated)
    d = treated[ok] - ref[ok]
    assert c.n == 59
    assert c.mean == pytest.approx(d.mean()) and c.median == pytest.approx(np.median(d))
    assert c.share_improved == pytest.approx(np.mean(d < 0))
    assert c.reduction == pytest.approx(1 - treated[ok].mean() / ref[ok].mean())
    # the bootstrap interval of a mean is close to mean +- 1.96 standard errors
    se = d.std(ddof=1) / np.sqrt(d.size)
    assert c.mean_ci[0] == pytest.approx(d.mean() - 1.96 * se, abs=0.25 * se)
    assert c.mean_ci[1] == pytest.approx(d.mean() + 1.96 * se, abs=0.25 * se)
    assert c.median_ci[0] <= c.median <= c.median_ci[1]
    assert c.reduction_ci[0] <= c.reduction <= c.reduction_ci[1]
    # seeded: the same seed gives the same interval, another seed another one
    assert paired_comparison(treated, ref, seed=1, resamples=4000) == c
    assert paired_comparison(treated, ref, seed=2, resamples=4000).mean_ci != c.mean_ci


def test_paired_comparison_bad_input():
    with pytest.raises(ConfigurationError, match="same length"):
        paired_comparison([1.0, 2.0], [1.0])
    with pytest.raises(ConfigurationError, match="resamples"):
        paired_comparison([1.0], [1.0], resamples=5)
    assert paired_comparison([np.nan], [1.0]).n == 0


def test_rank_correlation_is_spearmans():
    rng = np.random.default_rng(4)
    x = rng.uniform(size=40)
    y = -x + rng.normal(0, 0.3, 40)
    rho, (lo, hi), n = rank_correlation(x, y, seed=0)
    assert n == 40
    assert rho == pytest.approx(spearmanr(x, y).statistic, rel=1e-12)
    assert lo < rho < hi < 0


@pytest.mark.parametrize(
    ("ci", "figure", "expected"),
    [((0.5, 0.95), 0.9, "reproduces"), ((0.2, 0.6), 0.9, "same direction, smaller"),
     ((-0.1, 0.6), 0.9, "not shown"), ((-0.5, -0.1), 0.9, "contradicted"),
     ((0.1, 0.2), None, "reproduces"), ((np.nan, 0.2), None, "not shown")],
)  # fmt: skip
def test_verdict_rule(ci, figure, expected):
    assert verdict(ci, figure) == expected


def test_designs_keep_the_tool_pose_and_the_gain_bounds(paper_arm):
    designs = flexibility_designs(6, seed=0)
    assert len(designs) == 6 and len({d[0] for d in designs}) == 6
    pose = paper_arm.tool_pose(paper.Q_INI1)
    lo, hi = paper.KC_BOUNDS
    for label, q, kc in designs:
        assert np.all((kc >= lo) & (kc <= hi))
        position, angle = paper_arm.pose_error(q, pose)
        assert position < 1e-9 and angle < 1e-9, label
    moved = [d for d in designs if d[0].startswith("flex-self")]
    assert any(not np.allclose(q, paper.Q_INI1) for _, q, _ in moved)
    again = flexibility_designs(6, seed=0)
    assert all(np.array_equal(a[2], b[2]) for a, b in zip(designs, again, strict=True))


def test_specs_pair_every_arm_over_the_same_seeds():
    specs = study_specs(3, designs=2, offsets=2, optima=OPTIMA)
    # every arm and design (2 drawn + 4 optima) under both readings of the transition, the
    # plant arms (floating ones under "hold" only), the designs again on flexible joints
    floating = [a for a in PLANT_ARMS if "floating" in a]
    assert len(floating) == 6 and all(PLANT_ARMS[a].readings == ("hold",) for a in floating)
    rigid = 2 * (3 * len(ARMS) + 6 * 2)
    assert len(study_specs(3, designs=2, offsets=2, plant_seeds=0, optima=OPTIMA)) == rigid
    assert len(specs) == rigid + 2 * 3 * 3 + 3 * 6 + 2 * 6 * 2
    flexible = [s for s in specs if s.label.endswith(FLEXIBLE_SUFFIX)]
    assert len(flexible) == 2 * 6 * 2 and all(s.setup.joints == "flexible" for s in flexible)
    impact = next(s for s in specs if s.label == "2-impact")
    np.testing.assert_array_equal(impact.design[1], OPTIMA["predicted_peak"].kc)
    optimum = next(s for s in specs if s.label == "flex-opt-axial")
    np.testing.assert_array_equal(optimum.design[1], OPTIMA["axial"].kc)
    wheels = [s for s in specs if s.label.endswith("-floating-wheels")]
    assert len(wheels) == 9 and all(s.setup.attitude_control is not None for s in wheels)
    assert all(s.parameters()["target"] == "bus" for s in specs if "floating" in s.label)
    # never more plant seeds than seeds
    few = study_specs(2, designs=2, offsets=1, plant_seeds=500, optima=OPTIMA)
    assert sorted({s.seed for s in few if s.label == "1-flexible"}) == [0, 1]
    with pytest.raises(ConfigurationError, match="plant_seeds"):
        study_specs(2, designs=2, offsets=1, plant_seeds=-1, optima=OPTIMA)
    for reading in TRANSITIONS:
        by_arm = {}
        for s in specs:
            if s.transition == reading:
                by_arm.setdefault(s.label, []).append(s.seed)
        assert all(by_arm[a] == [0, 1, 2] for a in ARMS), reading
        assert all(by_arm[a] == [0, 1, 2] for a in PLANT_ARMS if a in by_arm), reading
    stiffness_only = next(s for s in specs if s.label == "2-at-q_ini1")
    assert stiffness_only.experiment == 2
    np.testing.assert_array_equal(stiffness_only.design[0], paper.Q_INI1)
    lossy = [s for s in specs if s.label.endswith("-lossy")]
    assert lossy and all(s.parameters()["restitution"] == LOSSY_RESTITUTION for s in lossy)
    assert all(s.setup.environment is None for s in specs if not s.label.endswith("-lossy"))
    for treated, reference, _ in COMPARISONS.values():
        assert treated in ARMS and reference in ARMS
    hold = study_specs(3, designs=2, offsets=2, transitions=("hold",), optima=OPTIMA)
    assert len(hold) == sum(s.transition == "hold" for s in specs)
    with pytest.raises(ConfigurationError, match="transition"):
        study_specs(3, designs=2, offsets=2, transitions=("lift",), optima=OPTIMA)


def test_each_arm_is_a_setup_pinned_to_the_studys_optimum():
    """An arm's specs are its set-up with the seed, the reading and, where its experiment runs
    at the optimum, the study's design: nothing of the set-up is restated."""
    from dataclasses import replace
    from types import SimpleNamespace

    from spacepeg.task import TaskSettings

    q, kc = paper.Q_INI1 + 0.01, np.full(7, 3000.0)
    specs = study_specs(2, designs=2, offsets=1, optimum=SimpleNamespace(q=q, kc=kc),
                        optima=OPTIMA)  # fmt: skip
    optimum = (tuple(q.tolist()), tuple(kc.tolist()))
    for spec in specs:
        if spec.label not in ARMS:
            continue
        arm = ARMS[spec.label].setup
        assert arm.seed == 0 and arm.task is None, spec.label
        design = optimum if spec.label in ("2", "3", "3-no-compensation", "3-eps0.05",
                                           "3-eps0.005", "3-lossy") else arm.design  # fmt: skip
        if spec.label == "2-impact":  # at the impact-aware optimum
            impact = OPTIMA["predicted_peak"]
            design = (tuple(impact.q.tolist()), tuple(impact.kc.tolist()))
        task = TaskSettings(transition=spec.transition)
        assert spec.setup == replace(arm, seed=spec.seed, task=task, design=design), spec.label
    assert ARMS["2-at-q_ini1"].setup.design == (tuple(paper.Q_INI1), tuple(paper.KC_INITIAL))
    assert ARMS["3-eps0.005"].setup.sliding_mode.epsilon == 0.005
    assert ARMS["1-lossy"].setup.environment.restitution == LOSSY_RESTITUTION
    assert all(isinstance(arm.description, str) for arm in ARMS.values())


def test_sensitivity_arms_run_over_the_epsilon_seeds():
    specs = study_specs(6, designs=2, offsets=1, epsilon_seeds=2, transitions=("hold",),
                        optima=OPTIMA)  # fmt: skip
    for arm in SENSITIVITY_ARMS:
        assert sorted(s.seed for s in specs if s.label == arm) == [0, 1], arm
    assert sorted(s.seed for s in specs if s.label == "1") == list(range(6))


@pytest.mark.slow
def test_a_small_study_writes_every_claim(tmp_path):
    from dask.distributed import Client

    from spacepeg.campaign import local_cluster
    from spacepeg.cli import main
    from spacepeg.experiments import paper_optimum
    from spacepeg.study import results_markdown, run_study

    with local_cluster(2) as cluster, Client(cluster) as client:
        # the paper's optimum stands for the other indices' (their PSO is tested elsewhere)
        given = dict.fromkeys(("axial", "effective_mass", "predicted_peak"), paper_optimum())
        report = run_study(tmp_path, seeds=4, designs=4, offsets=2, plant_seeds=1,
                           client=client, progress=False, optima=given)  # fmt: skip
    claims = (tmp_path / "claims.md").read_text()
    for phrase in ("above the 100 N sensor range", "sudden change falls", "base force falls",
                   "reduced by 90 %", "reduced by 47 %", "reduced by 54 %", "reduced by 51 %",
                   "optimising the stiffness", "zero-sum compensation", "Rule:"):  # fmt: skip
        assert claims.count(phrase) >= 1, phrase
    assert len(report.claims) == 9
    assert all(c.verdict in {"reproduces", "same direction, smaller", "not shown",
                             "contradicted"} for c in report.claims)  # fmt: skip
    for name in ("flexibility.png", "comparisons.png", "predictors.png", "study.json",
                 "study-run.json"):  # fmt: skip
        assert (tmp_path / name).stat().st_size > 100, name
    assert report.flexibility["radius"]["n"] == 8  # 4 drawn and the 4 optima
    assert report.terms["term_ks_rms"]["n"] == 4
    # the design study on both plants, the plant arms, the optima recorded for the report
    assert set(report.predictors) == {"rigid", "flexible"}
    assert len(report.predictors["flexible"]["designs"]) == 8  # 4 drawn + 4 optima
    assert set(report.plant_arms) == set(PLANT_ARMS)
    assert all(v["failed"] == 0 for v in report.plant_arms.values())
    run = json.loads((tmp_path / "study-run.json").read_text())
    assert set(run["optima"]) == set(OPTIMA) and run["plant_seeds"] == 1
    # --report rebuilds the page from the Parquet rows alone, with the same claims
    page = tmp_path / "docs" / "results.md"
    page.parent.mkdir()
    assert main(["study", "--report", "--out", str(tmp_path), "--results", str(page)]) == 0
    assert (tmp_path / "claims.md").read_text() == claims  # rebuilt from the rows: the same
    text = page.read_text()
    assert report.claims_markdown() in text
    assert "`../study.parquet`" in text  # the rows, named relative to the page
    assert results_markdown(tmp_path, page, resamples=2000) == text


def test_report_without_a_study_is_one_line(tmp_path, capsys):
    from spacepeg.cli import main

    assert main(["study", "--report", "--out", str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "study.parquet does not exist" in err


def test_committed_results_page_is_the_report_of_the_committed_study():
    """docs/results.md is exactly what `spacepeg study --report` makes of docs/study: no number
    on the page can drift from the Parquet rows it was generated from."""
    from pathlib import Path

    from spacepeg.study import results_markdown

    root = Path(__file__).resolve().parents[1]
    page = root / "docs" / "results.md"
    assert results_markdown(root / "docs" / "study", page) == page.read_text()


@pytest.mark.paths
@pytest.mark.slow
def test_a_seeded_sample_of_the_committed_rows_is_what_the_code_gives_now():
    """docs/study/study.parquet is what the current code computes: six rows drawn with a fixed
    seed, run again from their specs, equal field by field: names exactly, floats to 1e-7
    relative or 1e-9 in their unit (N, s, m, rad) where the value is near zero.

    The rows were computed on one machine under one BLAS kernel; rerun under another kernel
    they drift by rounding only. Tolerance: at least 10x the largest drift over
    the kernels (benchmarks/kernel_spread.py: 7.4e-9 relative, a transition base force under
    Nehalem; 3.5e-10 under Haswell itself). A change to the physics moves them by far more."""
    from pathlib import Path

    from spacepeg.campaign import METRIC_COLUMNS, _execute, load_campaign
    from spacepeg.study import load_run_info, run_optima

    folder = Path(__file__).resolve().parents[1] / "docs" / "study"
    frame = load_campaign(folder / "study.parquet").to_frame()
    run = load_run_info(folder)
    assert run is not None
    specs = study_specs(run["seeds"], designs=run["designs"], offsets=run["offsets"],
                        epsilon_seeds=run["epsilon_seeds"], plant_seeds=run.get("plant_seeds", 0),
                        optima=run_optima(run))  # fmt: skip
    index = {(s.label, s.seed, s.transition): s for s in specs}
    assert len(index) == len(frame)  # every committed row is a spec of that command
    rng = np.random.default_rng(2026)
    sample = frame.iloc[np.sort(rng.choice(len(frame), 6, replace=False))]
    columns = [*METRIC_COLUMNS, "hole_offset_x", "hole_offset_y", "hole_offset_z"]
    # a metric added after the committed study was run reads all NaN there: not compared
    columns = [c for c in columns if not frame[c].isna().all()]
    for _, row in sample.iterrows():
        fresh = _execute(index[(row["experiment"], int(row["seed"]), row["transition"])])
        assert fresh["error"] == row["error"]
        assert fresh["params_hash"] == row["params_hash"]
        for name in columns:
            a, b = fresh[name], row[name]
            if isinstance(b, float | np.floating) and np.isnan(b):
                assert np.isnan(a), (row["experiment"], row["seed"], name)
            elif isinstance(b, str | bool | np.bool_ | int | np.integer):  # outcome: a name
                assert a == b, (row["experiment"], row["seed"], name)
            else:
                assert_rel(name, a, b, 1e-7, 1e-9)


def _synthetic_rows(rng: np.random.Generator):
    """Rows shaped like a study's (every arm, the plant arms, designs on both plants) with
    made-up metrics: what the analysis does with them is checked, not the physics."""
    import pandas as pd

    from spacepeg.campaign import CAMPAIGN_COLUMNS, CampaignResult
    from spacepeg.predictors import INDICES

    rows = []

    def row(label, seed, **values):
        r = dict.fromkeys(CAMPAIGN_COLUMNS, np.nan)
        r.update(experiment=label, seed=seed, transition="hold", inserted=True, jammed=False,
                 error="", outcome="inserted", joints="rigid", target="world",
                 attitude="none", wheel_saturated=False)  # fmt: skip
        r.update(values)
        rows.append(r)

    for label in [*ARMS, *PLANT_ARMS]:
        for seed in range(6):
            peak = 60.0 + 10 * seed + (20.0 if "flexible" in label else 0.0)
            row(label, seed, sudden_change=peak - 30.0, transition_peak=peak,
                transition_base_force=peak + 5.0, peak_contact_force=peak + 1.0,
                peak_base_force=peak + 6.0, landing_peak=20.0,
                peak_wheel_torque=0.1 if "wheels" in label else np.nan,
                attitude="wheels" if "wheels" in label else "none")  # fmt: skip
    for d in range(8):
        index = {name: float(rng.uniform(1.0, 2.0)) for name in INDICES}
        index["predicted_peak"] = 100.0 + d  # ranks with the peak exactly
        for suffix in ("", FLEXIBLE_SUFFIX):
            for seed in range(3):
                peak = 50.0 + 5.0 * d + seed
                row(f"flex-d{d}{suffix}", seed, **index, transition_peak=peak,
                    sudden_change=peak - 30.0, transition_peak_instant=peak + 2.0,
                    transition_base_force=peak, peak_contact_force=peak,
                    joints="flexible" if suffix else "rigid")  # fmt: skip
    return CampaignResult(pd.DataFrame(rows)), rows


def test_analysis_ranks_every_index_and_pairs_the_plant_arms(rng):
    from spacepeg.study import analyse

    result, rows = _synthetic_rows(rng)
    report = analyse(result, resamples=100, optima=OPTIMA)
    assert set(report.predictors) == {"rigid", "flexible"}
    rigid = report.predictors["rigid"]
    assert len(rigid["designs"]) == 8
    cell = rigid["rho"]["predicted_peak"]["transition_peak"]
    assert cell["rho"] == pytest.approx(1.0) and cell["n"] == 8
    # each index as scipy ranks it against the designs' means
    means = {d: np.mean([r["transition_peak"] for r in rows if r["experiment"] == f"flex-d{d}"])
             for d in range(8)}  # fmt: skip
    mass = [next(r["effective_mass"] for r in rows if r["experiment"] == f"flex-d{d}")
            for d in range(8)]  # fmt: skip
    want = spearmanr(mass, [means[d] for d in range(8)]).statistic
    assert rigid["rho"]["effective_mass"]["transition_peak"]["rho"] == pytest.approx(want)
    # the sudden change is the peak - F_d: the same ranks
    same = rigid["rho"]["effective_mass"]
    assert same["sudden_change"]["rho"] == pytest.approx(same["transition_peak"]["rho"])
    # the flexibility hypothesis reads the rigid designs only
    assert report.flexibility["radius"]["n"] == 8
    # plant arms: each paired with its rigid fixed-base experiment over the shared seeds
    assert set(report.plant_arms) == set(PLANT_ARMS)
    c = report.plant_comparisons["2-flexible vs 2"]["transition"]
    assert c.n == 6 and c.mean == pytest.approx(20.0)
    assert report.plant_arms["1-floating-wheels"]["peak_wheel_torque"] == pytest.approx(0.1)
    assert "wheel_saturated" not in report.plant_arms["1-floating"]
    assert report.plant_arms["3-floating"]["outcomes"] == {"inserted": 6}
    text = report.predictors_markdown() + report.plant_arms_markdown() + report.optima_markdown()
    assert "effective mass [kg]" in text and "2-flexible" in text and "+1.00" in text
    assert "the indices whose 95 % interval against the transition peak excludes 0: " in text
    assert "predicted first peak [N] (rho +1.00)" in text
    json.dumps(report.as_json())  # JSON-ready


def test_the_study_records_its_versions_and_the_constraints_pin_them():
    """Issue 32, 3: study-run.json records the versions the numbers depend on, and
    constraints/study.txt pins the same versions of each (pip install -c)."""
    from pathlib import Path

    from spacepeg.study import STUDY_PACKAGES, environment_versions, load_run_info

    root = Path(__file__).resolve().parents[1]
    run = load_run_info(root / "docs" / "study")
    assert run is not None
    pins = dict(line.strip().split("==", 1)
                for line in (root / "constraints" / "study.txt").read_text().splitlines()
                if "==" in line and not line.startswith("#"))  # fmt: skip
    for name in STUDY_PACKAGES:
        assert run["versions"][name] == pins[name], name
    now = environment_versions()
    assert set(STUDY_PACKAGES) | {"python", "spacepeg", "blas_kernel"} <= now.keys()
    assert all(isinstance(v, str) and v for v in now.values())


def test_an_interrupted_study_leaves_no_empty_folder(tmp_path, monkeypatch):
    """Issue 32, 4: stopped before any run finished (here: while the optima are found), the
    study removes the folder it made."""
    from spacepeg import scenarios, study

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(scenarios, "index_optimum", interrupted)
    with pytest.raises(KeyboardInterrupt):
        study.run_study(tmp_path / "s", seeds=1, designs=1, offsets=1, client=object(),
                        progress=False)  # fmt: skip
    assert not (tmp_path / "s").exists()


def test_a_study_size_or_its_keyword_shorthands_make_the_same_runs(tmp_path, monkeypatch):
    """``run_study(size=StudySize(...))`` and its fields as keywords plan the same runs on the
    same options; a keyword of neither `StudySize` nor `CampaignOptions` is refused."""
    from spacepeg.campaign import CampaignOptions
    from spacepeg.study import StudySize, run, run_study

    seen = []

    class Stop(Exception):
        pass

    def record(specs, path, *, options):
        seen.append(([(s.label, s.setup) for s in specs], options))
        raise Stop

    monkeypatch.setattr(run, "run_specs", record)
    client = object()
    size = StudySize(seeds=2, designs=2, offsets=1, epsilon_seeds=1, plant_seeds=0)
    calls = [
        lambda p: run_study(p, size, options=CampaignOptions(client, progress=False),
                            optima=OPTIMA),
        lambda p: run_study(p, seeds=2, designs=2, offsets=1, epsilon_seeds=1, plant_seeds=0,
                            client=client, progress=False, optima=OPTIMA),
        lambda p: run_study(p, StudySize(seeds=5, designs=2, offsets=1, plant_seeds=0),
                            seeds=2, epsilon_seeds=1, client=client, progress=False,
                            optima=OPTIMA),
    ]  # fmt: skip
    for i, call in enumerate(calls):
        with pytest.raises(Stop):
            call(tmp_path / f"s{i}")
    assert len(seen) == 3 and len(seen[0][0]) > 0
    for specs, options in seen:
        assert options == CampaignOptions(client, progress=False)
        assert [label for label, _ in specs] == [label for label, _ in seen[0][0]]
        assert all(a == b for (_, a), (_, b) in zip(specs, seen[0][0], strict=True))
    with pytest.raises(ConfigurationError, match="'seed'"):
        run_study(tmp_path / "t", seed=2, optima=OPTIMA)
    with pytest.raises(ConfigurationError, match="size"):
        run_study(tmp_path / "u", {"seeds": 2}, optima=OPTIMA)
    assert not (tmp_path / "t").exists() and not (tmp_path / "u").exists()


def test_committed_rows_read_their_window_peak_under_its_new_name():
    """The committed rows were computed when transition_peak was the window's maximum: they
    read as transition_window_peak, and the first impact's columns (sudden_change, the window's
    maximum - F_d then, too) as NaN; the study's analysis reads the window back
    (`window_reading`), so its figures stay those of the stored columns."""
    from pathlib import Path

    import pyarrow.parquet as pq

    from spacepeg.campaign import load_campaign
    from spacepeg.study import window_reading

    folder = Path(__file__).resolve().parents[1] / "docs" / "study" / "study.parquet"
    raw = pq.read_table(sorted(folder.glob("*.parquet"))[0]).to_pandas()
    assert "transition_window_peak" not in raw.columns
    keys = ["experiment", "seed", "transition"]
    raw = raw.drop_duplicates(keys).sort_values(keys, kind="stable").reset_index(drop=True)
    frame = load_campaign(folder).to_frame()
    assert len(frame) == len(raw)
    np.testing.assert_array_equal(frame["transition_window_peak"], raw["transition_peak"])
    np.testing.assert_array_equal(frame["transition_window_peak_instant"],
                                  raw["transition_peak_instant"])  # fmt: skip
    for name in ("transition_peak", "transition_peak_instant", "sudden_change",
                 "impact_normal_speed", "insertion_peak", "transition_event"):  # fmt: skip
        assert frame[name].isna().all(), name
    read = window_reading(frame)
    np.testing.assert_array_equal(read["transition_peak"], raw["transition_peak"])
    np.testing.assert_array_equal(read["sudden_change"], raw["sudden_change"])
