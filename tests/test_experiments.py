"""The paper's experiments: insertion, determinism, Table 3's arithmetic, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from spacepeg import paper
from spacepeg.contact import Environment
from spacepeg.errors import ConfigurationError
from spacepeg.experiments import (
    TRANSITION_WINDOW,
    ExperimentMetrics,
    ExperimentResult,
    draw_hole_offset,
    experiment_metrics,
    hole_offset_range,
    paper_hole_offset,
    run_experiment,
    table3,
)
from spacepeg.trajectory import spiral_search


@pytest.fixture(scope="module")
def results():
    return {n: run_experiment(n, seed=0) for n in (1, 2, 3)}


def test_all_three_insert_with_seed_0(results):
    for n, r in results.items():
        assert r.metrics.inserted, n
        assert np.isfinite(r.metrics.hole_found_time)
        assert r.contact_wrench.shape == (len(r.t), 6) and r.base_wrench.shape == (len(r.t), 6)
        assert set(r.phase) <= {"approach", "settle", "search", "insertion", "done"}


def test_experiments_share_the_draws_but_not_the_posture(results):
    np.testing.assert_array_equal(results[1].hole_offset, results[3].hole_offset)
    np.testing.assert_array_equal(results[1].q0, paper.Q_INI1)
    np.testing.assert_array_equal(results[1].kc, paper.KC_INITIAL)
    np.testing.assert_array_equal(results[2].q0, results[3].q0)
    assert not np.allclose(results[2].kc, paper.KC_INITIAL)
    assert results[3].critic is not None and results[2].critic is None


def test_metrics_follow_their_definitions(results):
    r = results[2]
    m = r.metrics
    f = np.linalg.norm(r.contact_wrench[:, :3], axis=1)
    assert m.peak_contact_force == pytest.approx(f.max())
    fb = np.linalg.norm(r.base_wrench[:, :3], axis=1)
    after = r.t >= m.hole_found_time
    assert m.peak_after_found == pytest.approx(f[after].max())
    # the transition window: from the last sample on the plate (tip at most 0.1 mm below its
    # top) before the hole is found, TRANSITION_WINDOW long
    top = r.log.environment.hole.surface_z
    start = r.t[(r.t < m.hole_found_time) & (r.log.tool_position[:, 2] >= top - 1e-4)][-1]
    win = (r.t >= start) & (r.t <= start + TRANSITION_WINDOW)
    assert m.transition_peak == pytest.approx(f[win].max())
    assert m.contact_loss == pytest.approx(f[win].min())
    assert m.transition_base_force == pytest.approx(fb[win].max())
    assert m.sudden_change == pytest.approx(m.transition_peak - 30.0)
    assert m.peak_base_force == pytest.approx(fb.max())
    assert not m.jammed and m.jam_retries == 0
    assert experiment_metrics(r.log).as_json() == m.as_json()


def test_hole_offsets_are_uniform_in_the_square():
    draws = np.array([draw_hole_offset(seed) for seed in range(4000)])
    assert np.all(np.abs(draws) <= paper.X_DST_UNCERTAINTY)
    # uniform per axis: each quarter of [-5, 5] mm holds a quarter of the draws, the corners too
    for axis in (0, 1):
        counts = np.histogram(draws[:, axis], bins=4, range=(-5e-3, 5e-3))[0]
        assert np.all(np.abs(counts - 1000) < 100), counts
    corners = np.all(np.abs(draws) > 4e-3, axis=1).mean()
    assert corners == pytest.approx(0.04, abs=0.012)  # (1 mm / 5 mm)^2 of the square
    np.testing.assert_array_equal(draw_hole_offset(7), draw_hole_offset(7))


def test_offsets_off_the_plate_or_out_of_reach_are_errors():
    reach, limit = hole_offset_range()
    assert limit == pytest.approx(reach + Environment.default().capture_range)
    assert reach > 5e-3 * np.sqrt(2) + 1e-3  # the corners, with a margin
    with pytest.raises(ConfigurationError, match="off the plate"):
        run_experiment(3, hole_offset=(1.0, 1.0))
    with pytest.raises(ConfigurationError, match=r"12\.43 mm"):
        run_experiment(1, hole_offset=(0.02, 0.02))
    with pytest.raises(ConfigurationError, match="'paper'"):
        run_experiment(1, hole_offset="papers")


def test_paper_offset_is_on_the_search_path_outside_the_capture_range():
    offset = paper_hole_offset()
    env = Environment.default()
    assert np.hypot(*offset) > env.capture_range
    plan = spiral_search(np.zeros(3))
    assert np.min(np.linalg.norm(plan.position[:, :2] - offset, axis=1)) < 1e-4


def test_same_seed_gives_identical_numbers(results):
    again = run_experiment(3, seed=0)
    np.testing.assert_array_equal(again.contact_wrench, results[3].contact_wrench)
    np.testing.assert_array_equal(again.critic.weights, results[3].critic.weights)
    assert again.metrics.as_json() == results[3].metrics.as_json()


def test_ablation_differs_only_by_the_compensation(results):
    plain = run_experiment(3, seed=0, compensation=False)
    assert plain.critic is None and not plain.compensation
    assert plain.metrics.inserted
    np.testing.assert_array_equal(plain.hole_offset, results[3].hole_offset)
    assert not np.array_equal(plain.contact_wrench, results[3].contact_wrench)


def _fake(n, sudden, base):
    m = ExperimentMetrics(sudden + 30.0, sudden, base, np.nan, 4.0, True,
                          transition_peak=sudden + 30.0, transition_base_force=base)  # fmt: skip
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


def test_table3_markdown_has_every_experiment(results):
    text = table3(results).markdown()
    for n in ("| 1 |", "| 2 |", "| 3 |", "(1086)", "(114)"):
        assert n in text


def test_hole_offsets_are_seeded_and_distinct():
    draws = np.array([draw_hole_offset(s) for s in range(200)])
    assert len({tuple(d) for d in draws}) == 200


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


def test_design_overrides_the_posture_and_gains(results):
    # experiment 2 at its own optimum through `design`: the same run, bit for bit
    same = run_experiment(2, seed=0, design=(results[2].q0, results[2].kc))
    np.testing.assert_array_equal(same.contact_wrench, results[2].contact_wrench)
    # experiment 2's controller at experiment 1's design: "stiffness only" against experiment 2
    at_ini = run_experiment(2, seed=0, design=(paper.Q_INI1, paper.KC_INITIAL))
    np.testing.assert_array_equal(at_ini.q0, paper.Q_INI1)
    np.testing.assert_array_equal(at_ini.kc, paper.KC_INITIAL)
    assert at_ini.critic is None
    assert not np.array_equal(at_ini.contact_wrench, results[2].contact_wrench)
    with pytest.raises(ConfigurationError, match="design has 1 parts"):
        run_experiment(2, design=(paper.Q_INI1,))
    with pytest.raises(ConfigurationError, match="design kc"):
        run_experiment(2, design=(paper.Q_INI1, -paper.KC_INITIAL))


def test_sliding_mode_parameters_reach_the_controller(results):
    from spacepeg.control import SlidingModeParams

    same = run_experiment(3, seed=0, sliding_mode=SlidingModeParams())
    np.testing.assert_array_equal(same.contact_wrench, results[3].contact_wrench)
    thin = run_experiment(3, seed=0, sliding_mode=SlidingModeParams(epsilon=0.005))
    assert not np.array_equal(thin.contact_wrench, results[3].contact_wrench)
