"""The paper's experiments: insertion, determinism, Table 3's arithmetic, bad input."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pinocchio as pin
import pytest
from spread import assert_close, assert_rel

from spacepeg import paper
from spacepeg.contact import Environment
from spacepeg.errors import ConfigurationError
from spacepeg.experiments import (
    METRICS,
    TRANSITION_WINDOW,
    ExperimentMetrics,
    ExperimentResult,
    draw_hole_offset,
    experiment_metrics,
    hole_offset_range,
    load_experiment,
    metric_header,
    paper_arm,
    paper_hole_offset,
    run_experiment,
    table3,
)
from spacepeg.simulate import SimulationLog
from spacepeg.task import TaskSettings
from spacepeg.trajectory import spiral_search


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
    fb = np.linalg.norm(r.base_wrench[:, :3], axis=1)
    after = r.t >= m.hole_found_time
    assert m.peak_after_found == pytest.approx(f[after].max())
    # the transition window: from the last sample on the plate (tip at most 0.1 mm below its
    # top) before the hole is found, TRANSITION_WINDOW long
    top = r.log.environment.hole.surface_z
    start = r.t[(r.t < m.hole_found_time) & (r.log.tool_position[:, 2] >= top - 1e-4)][-1]
    win = (r.t >= start) & (r.t <= start + TRANSITION_WINDOW)
    assert m.transition_window_peak == pytest.approx(f[win].max())
    assert m.transition_window_peak_instant == pytest.approx(r.log.contact_peak[win].max())
    assert m.contact_loss == pytest.approx(f[win].min())
    assert m.transition_base_force == pytest.approx(fb[win].max())
    assert m.sudden_change == pytest.approx(m.transition_peak - 30.0)
    assert 0.0 <= m.transition_peak <= m.transition_window_peak
    assert m.peak_base_force == pytest.approx(fb.max())
    assert not m.jammed and m.jam_retries == 0
    assert experiment_metrics(r.log, arm=paper_arm()).as_json() == m.as_json()


@pytest.mark.slow
def test_the_first_impact_follows_its_definition():
    """Experiment 1, seed 5: the peg loses contact in the window and strikes the chamfer.
    The impact found by walking the log's contact intervals, its surfaces from the log, and the
    normal speed against a finite difference of the contact point's logged positions."""
    from spacepeg.contact import contact, surface_name

    r = run_experiment(1, seed=5)
    m, log = r.metrics, r.log
    f = np.linalg.norm(log.contact_wrench[:, :3], axis=1)
    top = log.environment.hole.surface_z
    start = r.t[(r.t < m.hole_found_time) & (log.tool_position[:, 2] >= top - 1e-4)][-1]
    win = np.flatnonzero((r.t >= start) & (r.t <= start + TRANSITION_WINDOW))
    free = np.flatnonzero(log.contact_peak[win] == 0.0)
    assert free.size  # the contact is lost in the window
    onset = win[free[0]] + np.flatnonzero(log.contact_peak[win[free[0]] :] > 0.0)[0]
    end = onset
    while end - onset < 4 and f[end + 1] >= f[end] and log.contact_peak[end + 1] > 0:
        end += 1
    assert m.transition_peak == f[onset : end + 1].max() and m.transition_peak > 30.0
    peak = onset + int(np.argmax(log.contact_peak[onset : end + 1]))
    assert m.transition_peak_instant == log.contact_peak[peak]
    assert m.transition_event == surface_name(int(log.contact_surfaces[peak])) == "chamfer"
    assert m.insertion_peak == f[end + 1 :].max()
    # the point's normal speed from its logged positions (the tool's pose), a central difference
    R, p = log.tool_rotation[peak], log.tool_position[peak]
    st = contact(log.environment, R, p, np.zeros(3), np.zeros(3))
    j = int(np.argmax(st.normal_forces))
    local = R.T @ (st.points[j] - p)
    assert not log.contact_peak[onset - 2 : onset].any()  # in free flight before onset
    n, dt = st.normals[j], r.t[1] - r.t[0]

    def normal_velocity(k):  # the point's, from the joint state by the arm's Jacobian
        twist = paper_arm().jacobian(log.q[k], "local_world_aligned") @ log.v[k]
        return float((twist[:3] + np.cross(twist[3:], log.tool_rotation[k] @ local)) @ n)

    u1, u2 = normal_velocity(onset - 1), normal_velocity(onset - 2)
    assert m.impact_normal_speed == -u1
    # against the point's logged positions: over the last free step it moved by the mean of
    # its two end velocities plus half a sub-step h of their change (semi-implicit Euler
    # advances each sub-step with its end velocity); the velocity changes by ~40 % per ms
    # here (the push accelerates the point), so the test resolves the sample it is taken at
    x = [float((log.tool_position[k] + log.tool_rotation[k] @ local) @ n) for k in
         (onset - 2, onset - 1)]  # fmt: skip
    h = dt / log.substeps[onset - 1]
    moved = dt * 0.5 * (u1 + u2) + 0.5 * h * (u1 - u2)
    assert x[1] - x[0] == pytest.approx(moved, rel=0.01)
    # the effective mass at the sample before onset, along that normal at that point
    from spacepeg.impact import effective_mass

    mass = effective_mass(paper_arm(), log.q[onset - 1], st.normals[j], local)
    assert m.impact_normal_mass == pytest.approx(mass, rel=1e-12)
    assert np.isfinite(m.impact_normal_push)


def test_older_metrics_read_the_window_as_the_window():
    """Metrics written before the first impact was measured: their transition_peak was the
    window's maximum; it reads as transition_window_peak, the event's fields as NaN."""
    old = ExperimentMetrics(1.0, 5.0, 2.0, 0.1, 7.0, True, transition_peak=35.0,
                            transition_peak_instant=40.0).as_json()  # fmt: skip
    for key in ("transition_window_peak", "transition_window_peak_instant", "transition_event",
                "impact_normal_speed", "impact_normal_mass", "impact_normal_push",
                "insertion_peak"):  # fmt: skip
        del old[key]
    m = ExperimentMetrics.from_json(old)
    assert (m.transition_window_peak, m.transition_window_peak_instant) == (35.0, 40.0)
    assert np.isnan(m.transition_peak) and np.isnan(m.sudden_change)
    assert np.isnan(m.transition_peak_instant) and m.transition_event == ""
    new = ExperimentMetrics(1.0, 5.0, 2.0, 0.1, 7.0, True, transition_peak=35.0)
    assert ExperimentMetrics.from_json(new.as_json()).as_json() == new.as_json()


def test_hole_offsets_are_uniform_in_the_square():
    draws = np.array([draw_hole_offset(seed) for seed in range(4000)])
    assert draws.shape == (4000, 3)
    assert np.all(np.abs(draws) <= paper.X_DST_UNCERTAINTY)
    # uniform per axis (the plate's height too): each quarter of [-5, 5] mm holds a quarter of
    # the draws, the corners too
    for axis in (0, 1, 2):
        counts = np.histogram(draws[:, axis], bins=4, range=(-5e-3, 5e-3))[0]
        assert np.all(np.abs(counts - 1000) < 100), counts
    corners = np.all(np.abs(draws[:, :2]) > 4e-3, axis=1).mean()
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
    assert offset.shape == (3,) and offset[2] == 0.0  # the plate at its nominal height
    assert np.hypot(*offset[:2]) > env.capture_range
    assert np.all(np.abs(offset[:2]) <= paper.X_DST_UNCERTAINTY)  # inside the +-5 mm square
    plan = spiral_search(np.zeros(3))
    assert np.min(np.linalg.norm(plan.position[:, :2] - offset[:2], axis=1)) < 1e-4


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


@pytest.mark.slow
def test_table3_markdown_has_every_experiment(results):
    text = table3(results).markdown()
    for n in ("| 1 |", "| 2 |", "| 3 |", "(1086)", "(114)"):
        assert n in text


def test_table3_keys_name_what_they_hold():
    """Issue 26, 5: the paper's transition peaks, its sudden changes (peak - F_d) and its base
    force at the collision, each under its own name beside ours."""
    rows = table3([_fake(1, 84.0, 1086), _fake(2, 47.0, 534), _fake(3, 8.0, 500)]).rows
    assert [rows[k]["paper_transition_peak"] for k in "123"] == [114.0, 77.0, 38.0]
    assert [rows[k]["paper_sudden_change"] for k in "123"] == [84.0, 47.0, 8.0]
    assert [rows[k]["paper_transition_base_force"] for k in "123"] == [1086.0, 534.0, 500.0]
    for k in "123":  # ours and the paper's measure the same quantity under each name
        assert rows[k]["sudden_change"] == rows[k]["paper_sudden_change"]
        assert rows[k]["transition_peak"] == rows[k]["paper_transition_peak"]
        assert rows[k]["transition_base_force"] == rows[k]["paper_transition_base_force"]
    assert not {"paper_peak_base_force"} & set(rows["1"])
    assert paper.TABLE3["3"]["sudden_change"] == paper.TABLE3["3"]["transition_peak"] - 30.0


def test_hole_offsets_are_seeded_and_distinct():
    draws = np.array([draw_hole_offset(s) for s in range(200)])
    assert len({tuple(d) for d in draws}) == 200


@pytest.mark.slow
def test_given_hole_offset_is_used():
    r = run_experiment(2, seed=1, hole_offset=(0.0, 0.0))
    np.testing.assert_array_equal(r.hole_offset, [0.0, 0.0, 0.0])  # the plate at its height
    np.testing.assert_allclose(r.log.environment.hole.center, paper.X_DST_POSITION[:2])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n": 4}, "experiment 4"),
        ({"n": 1, "seed": -1}, "seed -1"),
        ({"n": 1, "hole_offset": (np.nan, 0.0)}, "NaN"),
        ({"n": 1, "hole_offset": (0.0, 0.0, 0.0, 0.0)}, "shape"),
        ({"n": 1, "hole_offset": (0.0, 0.0, 0.006)}, "moves the plate"),
        ({"n": 1, "task": object()}, "TaskSettings"),
        ({"n": 1, "environment": object()}, "Environment"),
        ({"n": 1, "base": "moving"}, "base"),
        ({"n": 1, "spacecraft": object()}, "spacecraft"),
        ({"n": 1, "base": "floating", "spacecraft": object()}, "SpacecraftBase"),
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


# --- the paper's scenario, jams, the square's corners -------------------------------------------


@pytest.fixture(scope="module")
def paper_run():
    return run_experiment(1, hole_offset="paper")


@pytest.mark.slow  # full closed-loop experiments
def test_paper_scenario_finds_the_hole_after_its_search_time(paper_run):
    """The scenario searches as long as the paper's (PAPER_SEARCH_TIME, 1 s); the guarded
    landing starts the search later than the paper's timeline (docs/paper-deviations.md)."""
    from spacepeg.experiments import PAPER_SEARCH_TIME

    r = paper_run
    assert r.scenario == "paper" and r.metrics.inserted
    search = r.t[np.flatnonzero(r.phase == "search")[0]]
    # the peg must slide into the chamfer and sink found_depth below the measured surface
    assert r.metrics.hole_found_time - search == pytest.approx(PAPER_SEARCH_TIME, abs=0.4)
    assert "search" in set(r.phase)  # a real search ran: the peg landed on the plate
    # the contact is lost in the transition window: the peg leaves the plate for the hole
    assert r.metrics.contact_loss < 2.0


def test_a_stalled_insertion_backs_off_retries_and_ends_jammed():
    """The supervisor's jam logic on a peg held stuck 2 mm into the hole with 40 N of axial
    force: it backs off after jam_time, re-inserts from the measured tip after backoff_time,
    and after jam_retries retries ends jammed; the plan never winds up more than
    windup_limit below the stuck tip. (No closed-loop run jams since the guarded landing:
    seeds 0-59 of experiments 1-3 and a chamfer landing at friction up to 0.8 all insert.)"""
    import pinocchio as pin

    from spacepeg.task import Supervisor

    task = TaskSettings()
    hole = Environment.default().hole
    start = pin.SE3(np.diag([1.0, -1.0, -1.0]), np.array([0.05, 0.8, hole.surface_z + 0.1]))
    sup = Supervisor(task, hole, start)
    sup.t_touch, sup.surface_z = 1.0, hole.surface_z  # landed on the plate
    sup.phase = "settle"
    stuck = pin.SE3(start.rotation, np.array([0.05, 0.8, hole.surface_z - 2e-3]))
    axial = np.array([0.0, 0.0, 40.0])  # the plate pushes the peg back up (tool z is down)
    t, dt, phases, lowest = 2.0, task.control_dt, [], np.inf
    while t < 2.0 + 4 * (task.jam_time + task.backoff_time + 0.5) and sup.phase != "done":
        ref = sup.update(t, stuck, axial)
        phases.append(sup.phase)
        if sup.phase == "insertion":
            lowest = min(lowest, float(ref.pose.translation[2]))
        t += dt
    assert sup.jammed and not sup.inserted and sup.phase == "done"
    assert sup.jam_retries == task.jam_retries and len(sup.jam_times) == task.jam_retries + 1
    assert phases.count("backoff") > 0
    assert lowest >= stuck.translation[2] - task.windup_limit - 1e-12
    gaps = np.diff(sup.jam_times)
    assert np.all(gaps >= task.jam_time + task.backoff_time - 1e-9)


EXPECTED_NOT_INSERTED: set = set()
"""The (experiment, case) runs of the square that end jammed instead of inserted, as measured.
Empty since the guarded landing (the contact-events issue): before it, experiment 1, seed 8
jammed on the chamfer. A change of the physics that changes this set must update it here,
with the reason."""


@pytest.mark.slow
@pytest.mark.parametrize("n", [1, 2, 3])
def test_all_experiments_insert_over_the_whole_square(n):
    """The square's corners and edge midpoints, and seeds 0-19 (docs/results.md): exactly the
    runs of EXPECTED_NOT_INSERTED fail to insert, and those end as a detected jam."""
    edges = [(5e-3, 5e-3), (5e-3, -5e-3), (-5e-3, 5e-3), (-5e-3, -5e-3),
             (5e-3, 0.0), (-5e-3, 0.0), (0.0, 5e-3), (0.0, -5e-3)]  # fmt: skip
    cases = [("offset", o) for o in edges] + [("seed", s) for s in range(20)]
    failed = set()
    for kind, value in cases:
        case = {"hole_offset": value} if kind == "offset" else {"seed": value}
        m = run_experiment(n, **case).metrics
        assert m.inserted or m.jammed, (case, m)
        if not m.inserted:
            failed.add((n, (kind, value)))
    assert failed == {e for e in EXPECTED_NOT_INSERTED if e[0] == n}


@pytest.mark.slow  # full closed-loop experiments
def test_experiment_3_on_a_floating_base(results):
    """The arm on the default 500 kg bus: it still inserts, and the bus turns and moves."""
    r = run_experiment(3, seed=0, base="floating")
    m, fixed = r.metrics, results[3].metrics
    assert r.base == "floating" and r.log.floating
    assert m.inserted and np.isfinite(m.hole_found_time)
    assert m.peak_base_attitude_error > 0.05 and m.peak_base_displacement > 1e-4
    assert m.peak_base_rate > 0.0
    # the metrics follow their definitions on the logged bus motion
    R0 = r.log.base_rotation[0]
    angles = [np.linalg.norm(pin.log3(R0.T @ R)) for R in r.log.base_rotation]
    assert m.peak_base_attitude_error == pytest.approx(np.rad2deg(max(angles)), rel=1e-6)
    shift = np.linalg.norm(r.log.base_position - r.log.base_position[0], axis=1)
    assert m.peak_base_displacement == pytest.approx(shift.max())
    rate = np.linalg.norm(r.log.base_twist[:, 3:], axis=1)
    assert m.peak_base_rate == pytest.approx(np.rad2deg(rate.max()))
    # on the fixed base the bus fields are undefined
    for name in ("peak_base_attitude_error", "peak_base_displacement", "peak_base_rate"):
        assert np.isnan(getattr(fixed, name))
        assert fixed.as_json()[name] is None


# ------------------------------------------------------------------------------- vocabulary
def test_every_metric_field_has_one_label_and_unit():
    names = [f.name for f in dataclasses.fields(ExperimentMetrics)]
    assert list(METRICS) == names
    labels = [m.label for m in METRICS.values()]
    assert len(set(labels)) == len(labels)
    assert metric_header("peak_base_force") == "base force peak, whole run [N]"
    assert metric_header("inserted") == "inserted"
    with pytest.raises(ConfigurationError, match="metric 'peak' is unknown"):
        metric_header("peak")


def test_metrics_line_and_json_use_the_vocabulary_and_round_trip():
    m = ExperimentMetrics(41.5, 11.5, 8.0, np.nan, 2.5, True)
    line = m.line()
    for name, (label, _unit) in METRICS.items():
        assert label in line, name
    assert "contact peak, whole run 41.5 N" in line and "hole found at 2.5 s" in line
    assert "contact force RMS error in search n/a" in line and "inserted yes" in line
    back = ExperimentMetrics.from_json(m.as_json())
    assert back.as_json() == m.as_json() and np.isnan(back.force_rms_error_search)


def test_metrics_from_json_take_a_path_its_text_or_the_dict(tmp_path):
    """Issue 26, 4: the metrics.json of `spacepeg simulate --out` reads back from its path (str
    or Path), its text or its dict; anything else is a ConfigurationError naming the source."""
    import json

    m = ExperimentMetrics(41.5, 11.5, 8.0, np.nan, 2.5, True, jam_retries=2)
    path = tmp_path / "metrics.json"
    path.write_text(json.dumps(m.as_json()))
    for given in (path, str(path), path.read_text(), json.loads(path.read_text())):
        assert ExperimentMetrics.from_json(given).as_json() == m.as_json(), type(given)
    with pytest.raises(ConfigurationError, match=r"missing\.json"):
        ExperimentMetrics.from_json(tmp_path / "missing.json")
    with pytest.raises(ConfigurationError, match="no field 'jammed'"):
        ExperimentMetrics.from_json({k: v for k, v in m.as_json().items() if k != "jammed"})
    with pytest.raises(ConfigurationError, match="got list"):
        ExperimentMetrics.from_json([1, 2])  # type: ignore[arg-type]


def test_metrics_print_as_a_short_table_with_units_and_their_digits():
    """Issue 26, 9: a short table, one metric per row with its unit; small values keep their
    significant digits."""
    from spacepeg.experiments import SUMMARY_METRICS, format_metric, metrics_table

    m = ExperimentMetrics(41.5, 11.5, 1086.4, np.nan, 2.5, True, transition_peak=41.5,
                          peak_base_displacement=0.012345)  # fmt: skip
    text = metrics_table({"experiment 1": m, "3, no compensation": m})
    lines = text.splitlines()
    assert len(lines) == 1 + len(SUMMARY_METRICS) + 1  # the header, the summary, the bus shift
    assert lines[0].split() == ["experiment", "1", "3,", "no", "compensation"]
    assert max(len(line) for line in lines) < 100
    row = next(line for line in lines if line.startswith("base displacement peak [m]"))
    assert row.split()[-2:] == ["0.01235", "0.01235"]
    assert next(x for x in lines if x.startswith("inserted")).split()[-2:] == ["yes", "yes"]
    assert format_metric(1086.4) == "1086" and format_metric(np.nan) == "n/a"
    assert format_metric(3) == "3" and format_metric(False) == "no"
    assert "jam retries" not in text and "base force peak, whole run [N]" in text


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
        environment=Environment.default(center=paper.X_DST_POSITION[:2] + np.array([1e-3, -2e-3])),
    )  # fmt: skip
    m = experiment_metrics(log)
    return ExperimentResult(
        3, log.t, log.contact_wrench, log.base_wrench, log.phase, m, paper.Q_INI2,
        paper.KC_PAPER_OPTIMUM, np.array([0.001, -0.002, 0.0]), 4, True, log,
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
        loaded.log.environment.hole.center, paper.X_DST_POSITION[:2] + saved.hole_offset[:2]
    )


def test_experiment_result_round_trip_npz(tmp_path):
    saved = _synthetic_result()
    path = saved.save(tmp_path / "run.npz")
    assert oct(path.stat().st_mode & 0o777) == "0o644"
    with np.load(path, allow_pickle=False) as z:  # a plain npz: numpy opens it, no pickle
        assert {"metrics", "parameters", "log.t", "log.contact_wrench"} <= set(z.files)
    _assert_same(load_experiment(path), saved)
    loaded = load_experiment(path).log
    assert experiment_metrics(loaded, arm=paper_arm()).as_json() == saved.metrics.as_json()


def test_a_saved_run_keeps_its_own_plate(tmp_path):
    """A run whose plate is not the paper's placement (another arm's, another environment)
    reads back with its own plate; a file written before runs stored theirs keeps loading,
    on the paper's placement."""
    from spacepeg.contact import HoleGeometry

    base = _synthetic_result()
    env = Environment(hole=HoleGeometry(center=(0.3125, -0.1172), surface_z=0.2468),
                      friction=0.3, restitution=0.5)  # fmt: skip
    log = dataclasses.replace(base.log, environment=env)
    saved = dataclasses.replace(base, log=log, metrics=experiment_metrics(log))
    path = saved.save(tmp_path / "own.npz")
    loaded = load_experiment(path)
    assert loaded.log.environment == env
    assert loaded.log.environment.hole.center == (0.3125, -0.1172)
    assert experiment_metrics(loaded.log).as_json() == saved.metrics.as_json()
    # the same file as written before the environment was stored: the paper's placement
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    parameters = json.loads(str(arrays["parameters"]))
    del parameters["environment"]
    arrays["parameters"] = np.array(json.dumps(parameters))
    np.savez_compressed(tmp_path / "old.npz", **arrays)
    old = load_experiment(tmp_path / "old.npz")
    hole = old.log.environment.hole
    np.testing.assert_allclose(hole.center, paper.X_DST_POSITION[:2] + saved.hole_offset[:2])
    assert hole.surface_z == Environment.default().hole.surface_z + saved.hole_offset[2]
    # a run without an environment stays without one
    bare = dataclasses.replace(base, log=dataclasses.replace(base.log, environment=None))
    assert load_experiment(bare.save(tmp_path / "bare.npz")).log.environment is None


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


@pytest.mark.slow  # full closed-loop experiments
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


@pytest.mark.slow  # full closed-loop experiments
def test_sliding_mode_parameters_reach_the_controller(results):
    from spacepeg.control import SlidingModeParams

    same = run_experiment(3, seed=0, sliding_mode=SlidingModeParams())
    np.testing.assert_array_equal(same.contact_wrench, results[3].contact_wrench)
    thin = run_experiment(3, seed=0, sliding_mode=SlidingModeParams(epsilon=0.005))
    assert not np.array_equal(thin.contact_wrench, results[3].contact_wrench)


@pytest.mark.paths
@pytest.mark.slow
@pytest.mark.parametrize("n", [1, 2, 3])
def test_compiled_plant_gives_the_pinocchio_plants_experiment(n, monkeypatch):
    """The paper's experiments on the compiled dynamics (the default) and on Pinocchio's (the
    reference), seed 1: the same phases and hole-found time, and metrics within 1e-6 relative
    (the step-halving tests allow 2 %), joint angles to 2e-9 rad.

    Tolerances: at least 10x the largest drift over the BLAS kernels (benchmarks/
    kernel_spread.py: metrics 6.9e-8 relative, joint angles 2.0e-10 rad, both experiment 1
    under Haswell)."""
    from functools import partial

    from spacepeg import experiment_setup

    fast = run_experiment(n, seed=1)
    monkeypatch.setattr(
        experiment_setup,
        "FixedBasePlant",
        partial(experiment_setup.FixedBasePlant, dynamics="pinocchio"),
    )
    ref = run_experiment(n, seed=1)
    assert fast.metrics.hole_found_time == ref.metrics.hole_found_time
    assert fast.metrics.inserted == ref.metrics.inserted
    np.testing.assert_array_equal(fast.phase, ref.phase)
    for name in ("peak_contact_force", "peak_base_force", "transition_peak",
                 "transition_base_force", "peak_after_found"):  # fmt: skip
        assert_rel(name, getattr(fast.metrics, name), getattr(ref.metrics, name), 1e-6, 1e-9)
    assert_close("q", fast.log.q, ref.log.q, 2e-9, scale=1.0)


def test_substep_factor_reaches_the_plant_and_is_checked():
    """run_experiment's substep_factor reaches the plant, whose check turns a bad value into a
    ConfigurationError naming it (its effect on the sub-steps: the slow test below)."""
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ConfigurationError, match="substep_factor"):
            run_experiment(2, seed=1, substep_factor=bad)


@pytest.mark.slow
def test_halving_the_substep_factor_in_an_experiment():
    """Experiment 2, seed 1: halving the factor doubles the sub-steps in contact and moves the
    transition's instant peak and base forces by less than the 2 % of the step-halving tests;
    the 1 ms peak of the strike, a sample of a sub-millisecond pulse, by less than 5 %
    (tests/test_convergence.py)."""
    default = run_experiment(2, seed=1)
    finer = run_experiment(2, seed=1, substep_factor=0.0375)
    # the steps in contact of both runs (free flight keeps the floor of plant.MIN_SUBSTEPS)
    contact = (np.linalg.norm(default.contact_wrench[:, :3], axis=1) > 0) & (
        np.linalg.norm(finer.contact_wrench[: len(default.t), :3], axis=1) > 0
    )
    ratio = finer.log.substeps[contact].mean() / default.log.substeps[contact].mean()
    assert 1.7 < ratio < 2.3, ratio
    for name, bound in (("transition_peak_instant", 0.02), ("transition_base_force", 0.02),
                        ("peak_base_force", 0.02), ("transition_peak", 0.05)):  # fmt: skip
        a, b = getattr(default.metrics, name), getattr(finer.metrics, name)
        assert abs(b - a) < bound * abs(a), (name, a, b)


@pytest.mark.slow
@pytest.mark.parametrize("base", ["fixed", "floating"])
def test_the_inserted_peg_keeps_its_depth_while_f_d_is_released(base):
    """Issue 32, 4: under the "hold" reading F_d is released once the peg is in. Following the
    insertion's planned line (the default, as the committed study ran), the peg rises back out
    by several mm within the run's last 0.5 s; with `TaskSettings(keep_inserted_depth=True)`
    the reference holds the depth the tip reached: it ends within 2 mm below where it was at
    "done" and never above it by more than 0.1 mm. Fixed and floating base (heights in the
    frame of the plate, which rides on the bus)."""
    from spacepeg.task import TaskSettings

    def heights(r):
        z = r.log.tool_position[:, 2]
        if base == "floating":
            bus = r.log.sections["base"]
            z = np.einsum("kji,kj->ki", bus.rotation, r.log.tool_position - bus.position)[:, 2]
        return z, int(np.flatnonzero(r.log.phase == "done")[0])

    for n in (2, 3):
        held = run_experiment(n, seed=0, hole_offset="paper", base=base,
                              task=TaskSettings(keep_inserted_depth=True))  # fmt: skip
        followed = run_experiment(n, seed=0, hole_offset="paper", base=base)
        assert held.metrics.inserted and followed.metrics.inserted, n
        z, done = heights(held)
        assert z[done:].max() - z[done] < 1e-4, n
        assert z[done] - z[-1] < 2e-3, n
        z, done = heights(followed)
        assert z[-1] - z[done] > 3e-3, n  # what the option mends: the peg rose back out
        # before "done" the two runs are the same run
        np.testing.assert_array_equal(held.log.q[:done], followed.log.q[:done])
