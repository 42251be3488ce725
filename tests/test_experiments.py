"""The paper's experiments: insertion, determinism, Table 3's arithmetic, bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from spacepeg import paper
from spacepeg.errors import ConfigurationError
from spacepeg.experiments import (
    METRICS,
    ExperimentMetrics,
    ExperimentResult,
    draw_hole_offset,
    experiment_metrics,
    load_experiment,
    metric_header,
    run_experiment,
    table3,
)
from spacepeg.simulate import SimulationLog


@pytest.fixture(scope="module")
def results():
    return {n: run_experiment(n, seed=0) for n in (1, 2, 3)}


@pytest.mark.slow
def test_all_three_insert_with_seed_0(results):
    for n, r in results.items():
        assert r.metrics.inserted, n
        assert np.isfinite(r.metrics.hole_found_time)
        assert r.contact_wrench.shape == (len(r.t), 6) and r.base_wrench.shape == (len(r.t), 6)
        assert set(r.phase) <= {"approach", "settle", "search", "insertion", "done"}


@pytest.mark.slow
def test_experiments_share_the_draws_but_not_the_posture(results):
    np.testing.assert_array_equal(results[1].hole_offset, results[3].hole_offset)
    np.testing.assert_array_equal(results[1].q0, paper.Q_INI1)
    np.testing.assert_array_equal(results[1].kc, paper.KC_INITIAL)
    np.testing.assert_array_equal(results[2].q0, results[3].q0)
    assert not np.allclose(results[2].kc, paper.KC_INITIAL)
    assert results[3].critic is not None and results[2].critic is None


@pytest.mark.slow
def test_metrics_follow_their_definitions(results):
    r = results[2]
    m = r.metrics
    f = np.linalg.norm(r.contact_wrench[:, :3], axis=1)
    assert m.peak_contact_force == pytest.approx(f.max())
    after = r.t >= m.hole_found_time
    assert m.sudden_change == pytest.approx(f[after].max() - 30.0)
    assert m.peak_base_force == pytest.approx(np.linalg.norm(r.base_wrench[:, :3], axis=1).max())
    assert experiment_metrics(r.log).as_json() == m.as_json()


@pytest.mark.slow
def test_same_seed_gives_identical_numbers(results):
    again = run_experiment(3, seed=0)
    np.testing.assert_array_equal(again.contact_wrench, results[3].contact_wrench)
    np.testing.assert_array_equal(again.critic.weights, results[3].critic.weights)
    assert again.metrics.as_json() == results[3].metrics.as_json()


@pytest.mark.slow
def test_ablation_differs_only_by_the_compensation(results):
    plain = run_experiment(3, seed=0, compensation=False)
    assert plain.critic is None and not plain.compensation
    assert plain.metrics.inserted
    np.testing.assert_array_equal(plain.hole_offset, results[3].hole_offset)
    assert not np.array_equal(plain.contact_wrench, results[3].contact_wrench)


def _fake(n, sudden, base):
    m = ExperimentMetrics(sudden + 30.0, sudden, base, np.nan, 4.0, True)
    z = np.zeros((1, 6))
    return ExperimentResult(n, np.zeros(1), z, z, np.array(["done"]), m, paper.Q_INI1,
                            paper.KC_INITIAL, np.zeros(2), 0, False, None)  # fmt: skip


def test_table3_reproduces_the_papers_own_arithmetic():
    """Fed the paper's peaks, table3 gives its 90 % and 51 %/54 % (docs/paper-deviations.md)."""
    rows = table3([_fake(1, 114 - 30, 1086), _fake(2, 77 - 30, 534), _fake(3, 38 - 30, 500)]).rows
    assert rows["3"]["reduction_sudden"] == pytest.approx(0.90, abs=0.005)
    assert rows["2"]["reduction_base"] == pytest.approx(0.51, abs=0.005)
    assert rows["3"]["reduction_base"] == pytest.approx(0.54, abs=0.005)
    # experiment 2's "47 %" matches neither definition (44 % by overshoot)
    assert rows["2"]["reduction_sudden"] == pytest.approx(0.44, abs=0.005)


@pytest.mark.slow
def test_table3_markdown_has_every_experiment(results):
    text = table3(results).markdown()
    for n in ("| 1 |", "| 2 |", "| 3 |", "(1086)", "(114)"):
        assert n in text


def test_hole_offsets_are_seeded_and_inside_the_disc():
    draws = np.array([draw_hole_offset(s) for s in range(200)])
    assert np.linalg.norm(draws, axis=1).max() <= paper.X_DST_UNCERTAINTY
    np.testing.assert_array_equal(draw_hole_offset(7), draw_hole_offset(7))
    assert len({tuple(d) for d in draws}) == 200


@pytest.mark.slow
def test_given_hole_offset_is_used():
    r = run_experiment(2, seed=1, hole_offset=(0.0, 0.0))
    np.testing.assert_array_equal(r.hole_offset, [0.0, 0.0])
    np.testing.assert_allclose(r.log.environment.hole.center, paper.X_DST_POSITION[:2])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n": 4}, "experiment 4"),
        ({"n": 1, "seed": -1}, "seed -1"),
        ({"n": 1, "hole_offset": (np.nan, 0.0)}, "NaN"),
        ({"n": 1, "hole_offset": (0.0, 0.0, 0.0)}, "shape"),
    ],
)
def test_bad_input(kwargs, match):
    with pytest.raises(ConfigurationError, match=match):
        run_experiment(**kwargs)


def test_table3_sudden_reduction_is_undefined_without_an_overshoot():
    rows = table3([_fake(1, -3.0, 20.0), _fake(2, -5.0, 10.0)]).rows
    assert rows["2"]["reduction_sudden"] is None
    assert rows["2"]["reduction_base"] == pytest.approx(0.5)


@pytest.mark.slow
def test_critic_residual_falls_in_the_closed_loop_and_its_weights_stay_bounded(results):
    """Experiment 3's critic, trained online on the run: the mean E_c = 1/2 H*^2 over its
    recorded stream is lower under the final weights than under the initial ones, and no
    weight leaves the projection's box."""
    critic = results[3].critic
    error = critic.stream_error()
    assert critic.updates == len(critic.samples) > 300
    assert error[-1] < 0.99 * error[0], (error[0], error[-1])
    bound = critic.params.weight_bound
    assert np.abs(np.array(critic.weight_trajectory)).max() <= bound


# ------------------------------------------------------------------------------- vocabulary
def test_every_metric_field_has_one_label_and_unit():
    names = [f.name for f in dataclasses.fields(ExperimentMetrics)]
    assert list(METRICS) == names
    labels = [m.label for m in METRICS.values()]
    assert len(set(labels)) == len(labels)
    assert metric_header("peak_base_force") == "base force peak [N]"
    assert metric_header("inserted") == "inserted"
    with pytest.raises(ConfigurationError, match="metric 'peak' is unknown"):
        metric_header("peak")


def test_metrics_line_and_json_use_the_vocabulary_and_round_trip():
    m = ExperimentMetrics(41.5, 11.5, 8.0, np.nan, 2.5, True)
    line = m.line()
    for name, (label, _unit) in METRICS.items():
        assert label in line, name
    assert "contact peak, whole run 41.50 N" in line and "hole found at 2.50 s" in line
    assert "contact force RMS error in search n/a" in line and "inserted True" in line
    back = ExperimentMetrics.from_json(m.as_json())
    assert back.as_json() == m.as_json() and np.isnan(back.force_rms_error_search)


def test_table3_footnotes_explain_every_slash():
    text = table3([_fake(1, -3.0, 20.0), _fake(2, -5.0, 10.0)]).markdown()
    table, notes = text.split("\n\n")
    assert "/ᵃ" in table and "/ᵇ" in table and "/ " not in table
    assert notes.count("\n") == 1
    assert "experiment 1 is the reference" in notes and "stays below F_d = 30 N" in notes
    assert "[N]" in table.splitlines()[0]


# ------------------------------------------------------------------------------- save / load
def _synthetic_result(tmp_path=None) -> ExperimentResult:
    rng = np.random.default_rng(3)
    n = 50
    log = SimulationLog(
        t=np.arange(n) * 1e-3, q=rng.standard_normal((n, 7)), v=rng.standard_normal((n, 7)),
        tool_position=rng.standard_normal((n, 3)), tool_rotation=rng.standard_normal((n, 3, 3)),
        plan_position=rng.standard_normal((n, 3)), contact_wrench=rng.standard_normal((n, 6)),
        base_wrench=rng.standard_normal((n, 6)), phase=np.array(["search"] * 20 + ["done"] * 30),
        substeps=rng.integers(1, 9, n), internals={"e_z": rng.standard_normal(n)},
        hole_found_time=0.021, inserted=True, search_exhausted=False,
    )  # fmt: skip
    m = experiment_metrics(log)
    return ExperimentResult(
        3, log.t, log.contact_wrench, log.base_wrench, log.phase, m, paper.Q_INI2,
        paper.KC_PAPER_OPTIMUM, np.array([0.001, -0.002]), 4, True, log,
    )  # fmt: skip


def _assert_same(loaded: ExperimentResult, saved: ExperimentResult) -> None:
    assert loaded.metrics.as_json() == saved.metrics.as_json()
    assert (loaded.n, loaded.seed, loaded.compensation) == (saved.n, saved.seed, saved.compensation)
    for key in ("q0", "kc", "hole_offset", "t", "contact_wrench", "base_wrench", "phase"):
        np.testing.assert_array_equal(getattr(loaded, key), getattr(saved, key), err_msg=key)
    for f in dataclasses.fields(SimulationLog):
        a, b = getattr(loaded.log, f.name), getattr(saved.log, f.name)
        if isinstance(b, np.ndarray):
            np.testing.assert_array_equal(a, b, err_msg=f.name)
        elif f.name == "internals":
            assert set(a) == {k for k, v in b.items() if np.asarray(v).dtype.kind in "biuf"}
            for k in a:
                np.testing.assert_array_equal(a[k], b[k])
        elif f.name != "environment":
            assert a == b, f.name
    np.testing.assert_allclose(
        loaded.log.environment.hole.center, paper.X_DST_POSITION[:2] + saved.hole_offset
    )


def test_experiment_result_round_trip_npz(tmp_path):
    saved = _synthetic_result()
    path = saved.save(tmp_path / "run.npz")
    assert oct(path.stat().st_mode & 0o777) == "0o644"
    with np.load(path, allow_pickle=False) as z:  # a plain npz: numpy opens it, no pickle
        assert {"metrics", "parameters", "log.t", "log.contact_wrench"} <= set(z.files)
    _assert_same(load_experiment(path), saved)
    assert experiment_metrics(load_experiment(path).log).as_json() == saved.metrics.as_json()


def test_load_experiment_rejects_other_files(tmp_path):
    (tmp_path / "x.npz").write_text("not an archive")
    with pytest.raises(ConfigurationError, match="cannot load experiment"):
        load_experiment(tmp_path / "x.npz")
    np.savez(tmp_path / "y.npz", a=np.zeros(2))
    with pytest.raises(ConfigurationError, match=r"written by ExperimentResult\.save"):
        load_experiment(tmp_path / "y.npz")
    with pytest.raises(ConfigurationError, match="is a folder"):
        _synthetic_result().save(tmp_path)


@pytest.mark.slow
def test_a_real_run_round_trips(results, tmp_path):
    saved = results[3]
    _assert_same(load_experiment(saved.save(tmp_path / "exp3.npz")), saved)
