"""The closed loop: contact sub-stepping, phases, force holding, divergence, bad scenarios."""

from __future__ import annotations

import dataclasses
import inspect
import json

import numpy as np
import pinocchio as pin
import pytest
from fixture_control import LANDING, FixtureImpedance

from spacepeg import paper
from spacepeg.contact import Environment, contact
from spacepeg.errors import ConfigurationError, SimulationDiverged
from spacepeg.model import Arm, perturbed_arm
from spacepeg.plant import FixedBasePlant, SubstepPolicy
from spacepeg.sensor import ForceSensor
from spacepeg.servo import JointCommand
from spacepeg.simulate import simulate_assembly
from spacepeg.stiffness import compliance
from spacepeg.task import PHASES, TaskSettings

NOMINAL = paper.X_DST_POSITION[:2]
PLANT_DEFAULTS = {f.name: f for f in dataclasses.fields(SubstepPolicy)}
"""The plant's integration settings and their defaults (`plant.SubstepPolicy`)."""


@pytest.fixture(scope="module")
def plant():
    return Arm.paper()


@pytest.fixture(scope="module")
def fixture(plant):
    Km = compliance(plant, paper.Q_INI1, 5000.0).stiffness
    return lambda: FixtureImpedance(perturbed_arm(plant, seed=0), Km)


_PLANT_KEYS = ("integrator", "dynamics", "substep_factor", "max_substeps", "energy_limit")


def _run(arm, controller, offset, t_end=paper.PLANNING_TIME + LANDING, **kw):
    """One run of `controller` on `arm` with the hole at NOMINAL + offset [m]; `kw` sets the
    plant's integration settings and the task's."""
    env = Environment.default(center=NOMINAL + np.asarray(offset, float))
    plant_kw = {k: kw.pop(k) for k in _PLANT_KEYS if k in kw}
    plant = FixedBasePlant(arm, env, paper.Q_INI1, **plant_kw)
    return simulate_assembly(plant, controller, TaskSettings(**kw), ForceSensor(), t_end)


@pytest.fixture(scope="module")
def reference_run(plant, fixture):
    """Hole 4.5 mm off the nominal position: approach, settle, search, insertion, done."""
    return _run(plant, fixture(), (0.004, 0.002))


@pytest.mark.slow
def test_phases_in_order_and_inserted(reference_run):
    log = reference_run
    seen = [p for i, p in enumerate(log.phase) if i == 0 or p != log.phase[i - 1]]
    assert seen == list(PHASES[:5])  # no jam: "backoff" never entered
    assert log.inserted and not log.search_exhausted
    assert log.hole_found_time == pytest.approx(
        log.t[np.argmax(log.phase == "insertion")], abs=0.011
    )
    depth = log.environment.hole.surface_z - log.tool_position[log.phase == "done", 2]
    assert depth.max() >= log.environment.hole.insertion_depth - 0.5e-3


@pytest.mark.slow
def test_fixture_holds_30N_in_steady_state(plant, fixture):
    # hole far outside the spiral: the peg rests on the plate; a long settle shows the hold
    log = _run(plant, fixture(), (0.03, 0.0), settle_time=2.0, t_end=5.0 + LANDING)
    settle = log.t[log.phase == "settle"]
    steady = (log.phase == "settle") & (log.t > settle[-1] - 0.8)
    fz = log.contact_wrench[steady, 2]
    assert np.all(np.abs(fz - 30.0) <= 2.0), (fz.min(), fz.max())


@pytest.mark.slow
def test_halving_the_step_changes_the_peak_by_less_than_2_percent(plant, fixture):
    peaks = []
    default = PLANT_DEFAULTS["substep_factor"].default
    for factor in (default, default / 2):
        log = _run(plant, fixture(), (0.004, 0.002), substep_factor=factor, t_end=4.0 + LANDING)
        peaks.append(np.linalg.norm(log.contact_wrench[:, :3], axis=1).max())
        assert log.substeps.max() > 1  # contact did need sub-steps
    assert peaks[0] > 10.0
    assert abs(peaks[1] - peaks[0]) / peaks[1] < 0.02, peaks


@pytest.mark.slow
def test_centred_peg_falls_in_without_landing(plant, fixture):
    """Hole where the plan expects it: the peg drops into the bore, never resting on the plate."""
    log = _run(plant, fixture(), (0.0, 0.0))
    assert log.inserted
    surface = log.environment.hole.surface_z
    # no contact at all: the guarded move creeps on until the tip is below the lowest plate the
    # +-5 mm allow, and the hole counts as found there
    task = TaskSettings()
    assert "search" not in set(log.phase)
    found = np.flatnonzero(log.t >= log.hole_found_time)[0]
    assert not np.any(np.linalg.norm(log.contact_wrench[:found, :3], axis=1) > 0)
    travel = task.standoff + task.surface_uncertainty + task.found_depth
    settle = log.t[np.argmax(log.phase == "settle")]
    assert log.hole_found_time <= settle + travel / task.guard_speed + 0.05
    assert log.tool_position[log.phase == "settle", 2].min() < surface - 1e-3


@pytest.mark.slow
def test_offset_beyond_capture_lands_on_plate(plant, fixture):
    env = Environment.default(center=NOMINAL + np.array([0.006, 0.0]))
    assert 0.006 > env.hole.capture_range
    log = _run(plant, fixture(), (0.006, 0.0), t_end=3.0 + LANDING)
    first = np.argmax(np.linalg.norm(log.contact_wrench[:, :3], axis=1) > 0)
    state = contact(
        env, log.tool_rotation[first], log.tool_position[first], np.zeros(3), np.zeros(3)
    )
    # on the plate: its top or the top corner's rounding, never the chamfer's 45-degree face
    assert set(state.kinds) <= {"rim-plane", "rim-chamfer"} and "rim-plane" in state.kinds
    assert np.all(state.normals[:, 2] > np.cos(np.pi / 4) + 1e-3), state.normals


@pytest.mark.slow
def test_search_runs_out_cleanly(plant, fixture):
    """A hole beyond the spiral's reach plus the capture range: the spiral runs to its end,
    the peg presses there for `exhausted_hold`, and the run ends before the time limit."""
    log = _run(plant, fixture(), (0.0, 0.013), t_end=None)
    assert log.search_exhausted and not log.inserted and log.hole_found_time is None
    assert "insertion" not in set(log.phase) and log.phase[-1] == "done"
    assert log.t[-1] < TaskSettings().time_limit - 1.0


@pytest.mark.slow
def test_deterministic(plant, fixture):
    a = _run(plant, fixture(), (0.004, 0.002), t_end=3.2 + LANDING)
    b = _run(plant, fixture(), (0.004, 0.002), t_end=3.2 + LANDING)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.contact_wrench, b.contact_wrench)


@pytest.mark.slow
def test_base_wrench_is_momentum_balance(reference_run, plant):
    """Base force = -dp/dt + contact force, p the arm's linear momentum (from the log)."""
    log, data = reference_run, plant.model.createData()
    p = np.array(
        [
            pin.computeCentroidalMomentum(plant.model, data, q, v).linear
            for q, v in zip(log.q, log.v, strict=True)
        ]
    )
    dt = log.t[1] - log.t[0]
    dpdt = np.gradient(p, dt, axis=0)
    # compare away from impacts, where the 1 ms differences resolve the motion
    smooth = np.linalg.norm(np.gradient(log.contact_wrench[:, :3], dt, axis=0), axis=1) < 50.0
    err = log.base_wrench[:, :3] - (-dpdt + log.contact_wrench[:, :3])
    assert (
        np.median(np.linalg.norm(err[smooth], axis=1)) < 0.05 * np.abs(log.base_wrench[:, :3]).max()
    )


def test_perturbed_arm_is_five_percent_off(plant):
    off = perturbed_arm(plant, seed=3)
    ratios = [off.model.inertias[j].mass / plant.model.inertias[j].mass for j in range(1, 8)]
    np.testing.assert_allclose(np.abs(np.array(ratios) - 1.0), 0.05, atol=1e-12)
    np.testing.assert_allclose(
        off.tool_pose(paper.Q_INI1).homogeneous, plant.tool_pose(paper.Q_INI1).homogeneous
    )
    with pytest.raises(ConfigurationError, match="model error"):
        perturbed_arm(plant, error=1.5)


class _Wild:
    def reset(self, q0):
        pass

    def __call__(self, obs):
        n = obs.q.shape[0]
        return JointCommand(
            np.full(n, 500.0), obs.q, np.zeros(n), np.zeros((n, n)), np.zeros((n, n))
        )


@pytest.mark.slow
def test_divergence_raises_with_time_and_state(plant):
    with pytest.raises(SimulationDiverged, match="diverged at t") as info:
        _run(plant, _Wild(), (0.0, 0.0), t_end=3.0 + LANDING)
    assert info.value.time > 0 and "q" in info.value.state


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"t_end": -1.0}, "t_end"),
        ({"control_dt": 0.0015}, "whole multiple"),
        ({"q0": np.full(7, np.nan)}, "NaN"),
        ({"nominal_xy": np.array([np.nan, 0.0])}, "NaN"),
        ({"force": -5.0}, "force"),
        ({"substep_factor": 0.0}, "substep_factor"),
        ({"max_substeps": 0}, "max_substeps"),
        ({"energy_limit": np.inf}, "energy_limit"),
        ({"environment": "plate"}, "Environment"),
        ({"force_range": -1.0}, "force_range"),
    ],
)
def test_invalid_settings(plant, change, match):
    """Bad task, plant, sensor or loop settings raise before the run starts."""
    t_end = change.pop("t_end", 1.0)
    plant_kw = {k: change.pop(k) for k in (*_PLANT_KEYS, "q0", "environment") if k in change}
    sensor_kw = {k: change.pop(k) for k in ("force_range",) if k in change}
    with pytest.raises(ConfigurationError, match=match):
        arm_plant = FixedBasePlant(
            plant,
            plant_kw.pop("environment", Environment.default(center=NOMINAL)),
            plant_kw.pop("q0", paper.Q_INI1),
            **plant_kw,
        )
        simulate_assembly(arm_plant, _Wild(), TaskSettings(**change), ForceSensor(**sensor_kw),
                          t_end)  # fmt: skip


# --- the hot loop's fast paths ---------------------------------------------------------------


@pytest.mark.slow
def test_simulator_contact_path_is_contact_bit_for_bit(reference_run, rng):
    """The loop's unchecked `_contact_load` returns `contact`'s wrench and the sum of the
    normal stiffnesses 1.5 F / delta that sets the sub-steps, exactly, on the poses of a run."""
    from spacepeg.contact import _contact_load

    log, env = reference_run, reference_run.environment
    kinds = set()
    for i in range(0, len(log.t), 2):
        v, w = rng.normal(0.0, 0.01, 3), rng.normal(0.0, 0.05, 3)
        for R in (log.tool_rotation[i], np.asfortranarray(log.tool_rotation[i])):  # Pinocchio's
            st = contact(env, R, log.tool_position[i], v, w)
            wrench, stiffness, damping = _contact_load(env, R, log.tool_position[i], v, w)
            if not st.in_contact:
                assert wrench is None and stiffness == 0.0 and damping == 0.0
                continue
            kinds.update(st.kinds)
            np.testing.assert_array_equal(wrench, st.wrench)
            depths = np.maximum(st.depths, 1e-12)
            assert stiffness == float(np.sum(1.5 * np.maximum(st.normal_forces, 0.0) / depths))
            friction = env.friction * st.normal_forces.sum() / env.friction_velocity
            assert damping == pytest.approx(friction, rel=1e-12)
    # the run's poses cover the plate, the chamfer and the hole's inside
    assert {"rim-plane", "rim-chamfer"} <= kinds and kinds & {"rim-bore", "edge-side"}


def test_simulator_solve_is_numpy_solve(rng):
    from spacepeg.plant.integrators import solve as _solve

    for _ in range(200):
        a = rng.normal(size=(7, 7))
        a = a @ a.T + rng.uniform(0.01, 10.0) * np.eye(7)
        b = rng.normal(size=7)
        np.testing.assert_array_equal(_solve(a, b), np.linalg.solve(a, b))


@pytest.mark.slow
def test_halving_the_step_changes_the_peak_after_the_hole_is_found_by_less_than_2_percent(
    plant, fixture
):
    peaks = []
    default = PLANT_DEFAULTS["substep_factor"].default
    for factor in (default, default / 2):
        log = _run(plant, fixture(), (0.004, 0.002), substep_factor=factor, t_end=4.0 + LANDING)
        assert log.hole_found_time is not None
        after = log.t >= log.hole_found_time
        peaks.append(np.linalg.norm(log.contact_wrench[after, :3], axis=1).max())
    assert abs(peaks[1] - peaks[0]) / peaks[1] < 0.02, peaks


def _landed_supervisor(plant, **settings):
    """A supervisor whose approach ran out at the standoff without contact, then whose guarded
    move felt the plate: (supervisor, settings, tool pose on the plate, time of the touch)."""
    from spacepeg.task import Supervisor

    sc = TaskSettings(**settings)
    hole = Environment.default(center=NOMINAL + np.array([0.03, 0.0])).hole
    start = plant.tool_pose(paper.Q_INI1)
    sup = Supervisor(sc, hole, start)
    surface = hole.surface_z
    above = pin.SE3(start.rotation, np.array([*start.translation[:2], surface + sc.standoff]))
    free = np.zeros(3)
    t_end = sup.approach.duration + 0.02
    sup.update(t_end, above, free)  # the approach ran out at the standoff, without contact
    assert sup.phase == "settle"
    a, b = sup.update(t_end + 0.1, above, free), sup.update(t_end + 0.2, above, free)
    assert a.force[2] == 0.0 and b.force[2] == 0.0  # no press in free space
    dz = a.pose.translation[2] - b.pose.translation[2]
    assert dz == pytest.approx(sc.guard_speed * 0.1, rel=1e-9)  # creeping down
    assert a.pose.translation[2] == pytest.approx(surface + sc.standoff - sc.guard_speed * 0.1)
    on = pin.SE3(start.rotation, np.array([*start.translation[:2], surface]))
    touch = sup.update(t_end + 0.3, on, np.array([0.0, 0.0, 5.0]))  # the plate pushes up
    assert touch.force[2] == 0.0 and sup.surface_z == surface
    np.testing.assert_allclose(touch.pose.translation[2], surface)  # held at the measured tip
    return sup, sc, on, t_end + 0.3


def test_supervisor_presses_only_on_the_plate_and_holds_f_d_through_the_transition(plant):
    """Guarded move: F_d waits until the peg has stayed on the plate, ramps only while it
    does and runs back while it is off; found ("hold"): F_d is kept and the insertion runs
    straight on from the measured tip."""
    sup, sc, on, t0 = _landed_supervisor(plant)
    dt = sc.control_dt
    t = t0
    while t < t0 + sc.touch_persist - 1.5 * dt:  # resting: not yet pressing
        t += dt
        assert sup.update(t, on, np.zeros(3)).force[2] == 0.0
    forces = []
    for _ in range(10):  # on the plate: the ramp advances
        t += dt
        forces.append(sup.update(t, on, np.zeros(3)).force[2])
    pressed = np.array(forces)[np.array(forces) > 0.0]
    assert pressed.size >= 7 and np.all(np.diff(pressed) > 0.0)
    lifted = pin.SE3(on.rotation, on.translation + np.array([0.0, 0.0, 2 * sc.lift_tolerance]))
    off = [sup.update(t + (k + 1) * dt, lifted, np.zeros(3)).force[2] for k in range(5)]
    assert np.all(np.diff(off) < 0.0) and off[-1] < forces[-1]  # never pushed while off
    t += 5 * dt
    while sup.phase == "settle":  # back on the plate: the ramp completes, the search starts
        t += dt
        sup.update(t, on, np.array([0.0, 0.0, sc.force]))
    assert sup.phase == "search" and sup.update(t, on, np.zeros(3)).force[2] == sc.force
    sunk = pin.SE3(on.rotation, on.translation - [0.0, 0.0, 2 * sc.found_depth])
    found = sup.update(t + dt, sunk, np.zeros(3))
    assert sup.phase == "insertion" and sup.hole_found_time == t + dt
    assert found.force[2] == pytest.approx(sc.force)
    np.testing.assert_allclose(found.pose.translation[2], sunk.translation[2])  # from the tip
    later = sup.update(t + dt + 5 * sc.release_time, sunk, np.zeros(3))
    assert later.force[2] == pytest.approx(sc.force)  # still pressing: the paper's reading


def test_supervisor_release_reading_lets_go_of_f_d_in_the_hole(plant):
    """Found ("release"): F_d is released over release_time, the line from the surface."""
    sup, sc, on, t0 = _landed_supervisor(plant, transition="release")
    t, dt = t0, sc.control_dt
    while sup.phase == "settle":
        t += dt
        sup.update(t, on, np.array([0.0, 0.0, sc.force]))
    sunk = pin.SE3(on.rotation, on.translation - [0.0, 0.0, 2 * sc.found_depth])
    found = sup.update(t + dt, sunk, np.zeros(3))
    assert sup.phase == "insertion" and found.force[2] == pytest.approx(sc.force)
    np.testing.assert_allclose(found.pose.translation[2], on.translation[2])  # from the surface
    released = sup.update(t + dt + sc.release_time, sunk, np.zeros(3))
    assert released.force[2] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.slow
def test_a_plate_at_either_end_of_its_uncertainty_is_met_by_the_guarded_move(plant, fixture):
    """x_dst's +-5 mm includes the plate's height: 5 mm above the nominal it is below the
    standoff; 5 mm below, the guarded move reaches it before the deepest plate ends it."""
    sc = TaskSettings()
    assert sc.standoff > sc.surface_uncertainty
    for dz in (-5e-3, 5e-3):
        env = Environment.default(center=NOMINAL + np.array([0.03, 0.0]))
        env = Environment(hole=dataclasses.replace(env.hole, surface_z=env.hole.surface_z + dz))
        task = TaskSettings(nominal_surface_z=Environment.default().hole.surface_z)
        arm_plant = FixedBasePlant(plant, env, paper.Q_INI1)
        log = simulate_assembly(arm_plant, fixture(), task, ForceSensor(), 6.0 + LANDING)
        f = np.linalg.norm(log.contact_wrench[:, :3], axis=1)
        assert "search" in set(log.phase), dz  # landed, pressed, searched
        first = np.flatnonzero(f > 0)[0]
        assert log.phase[first] == "settle", dz  # met by the guarded move, not the approach
        land = f[first : np.flatnonzero(log.phase == "search")[0]]
        assert land.max() < 100.0, (dz, land.max())


@pytest.mark.slow
def test_frozen_integrator_matches_full_pinocchio_sub_steps(plant, fixture, reference_run):
    """Holding M, b, J over each 1 ms step (the default) reproduces the integrator that calls
    Pinocchio at every sub-step: same phases, tool path to a micrometre, same peaks."""
    assert inspect.signature(FixedBasePlant).parameters["integrator"].default == "frozen"
    full = _run(plant, fixture(), (0.004, 0.002), integrator="full")
    fast = reference_run
    assert full.hole_found_time == fast.hole_found_time
    np.testing.assert_array_equal(full.phase, fast.phase)
    # the sub-step count follows the contact stiffness: it may differ by one at a threshold
    assert np.mean(full.substeps == fast.substeps) > 0.95
    assert full.substeps.mean() == pytest.approx(fast.substeps.mean(), rel=0.01)
    assert np.abs(full.tool_position - fast.tool_position).max() < 1e-6
    f_full, f_fast = (np.linalg.norm(x.contact_wrench[:, :3], axis=1) for x in (full, fast))
    # the instant peak agrees closely; the 1 ms mean of a sub-millisecond strike depends on
    # where in its step the pulse falls (tests/test_convergence.py)
    assert fast.contact_peak.max() == pytest.approx(full.contact_peak.max(), rel=2e-3)
    assert f_fast.max() == pytest.approx(f_full.max(), rel=1e-2)
    after = full.phase == "insertion"
    assert f_fast[after].max() == pytest.approx(f_full[after].max(), rel=5e-3)
    b_full, b_fast = (np.linalg.norm(x.base_wrench[:, :3], axis=1) for x in (full, fast))
    assert b_fast.max() == pytest.approx(b_full.max(), rel=1e-3)


def test_compiled_sub_step_helpers(rng):
    """The compiled rotation update is Pinocchio's exp3; the compiled sub-step count is the
    Python one; the compiled sensor transform is R^T w clipped per channel."""
    from spacepeg._plant_kernels import _rotation, sense, substeps

    for scale in (1e-9, 1e-5, 1e-2, 1.0):
        r = rng.normal(size=3) * scale
        R0 = pin.exp3(rng.normal(size=3))
        out = np.zeros((3, 3))
        _rotation(r[0], r[1], r[2], R0, out)
        np.testing.assert_allclose(out, pin.exp3(r) @ R0, rtol=0, atol=1e-15)
    dt, factor = ForceSensor().dt, PLANT_DEFAULTS["substep_factor"].default
    cap = PLANT_DEFAULTS["max_substeps"].default
    for k, expected in ((0.0, 1), (-1.0, 1), (np.nan, 1), (np.inf, cap), (1e12, cap)):
        assert substeps(k, 5.0, dt, factor, cap) == expected
    for k in (1e3, 3.3e7, 1e9):  # omega h <= factor with the fewest sub-steps
        n = substeps(k, 5.0, dt, factor, cap)
        omega = np.sqrt(k / 5.0)
        assert omega * dt / n <= factor < omega * dt / max(n - 1, 1e-9) or n == 1
    R = pin.exp3(rng.normal(size=3))
    w = rng.normal(0.0, 80.0, 6)
    limits = np.array([100.0] * 3 + [10.0] * 3)
    total, clipped = np.ones(6), np.zeros(6, dtype=bool)
    sense(R, w, limits, total, clipped)
    local = np.concatenate([R.T @ w[:3], R.T @ w[3:]])
    np.testing.assert_allclose(total, 1.0 + np.clip(local, -limits, limits), atol=1e-12)
    np.testing.assert_array_equal(clipped, np.abs(local) > limits)
    assert clipped.any() and not clipped.all()  # the draw clips some channels, not all


def test_unknown_integrator_is_refused():
    env = Environment.default(center=NOMINAL)
    with pytest.raises(ConfigurationError, match="integrator"):
        FixedBasePlant(Arm.paper(), env, paper.Q_INI1, integrator="rk4")


def test_compiled_implicit_step_solves_the_implicit_system(rng, plant):
    """v+ = A^-1 (M v + h tau) of A = M + h D + h^2 K, as numpy's solve gives it (also in
    place, out = v)."""
    from spacepeg._plant_kernels import _implicit_factor, _implicit_velocity

    for _ in range(20):
        M = plant.mass_matrix(paper.Q_INI1 + rng.normal(0.0, 0.3, 7))
        X, Y = rng.normal(size=(2, 7, 7))
        K, D = X @ X.T * 1e4, Y @ Y.T * 1e2
        h = rng.uniform(1e-6, 1e-3)
        v, tau = rng.normal(size=7), rng.normal(size=7) * 100.0
        L, inv_diag, out = np.zeros((7, 7)), np.empty(7), np.empty(7)
        _implicit_factor(M, D, K, h, L, inv_diag)
        A = M + h * D + h * h * K
        np.testing.assert_allclose(np.tril(L) @ np.tril(L).T, A, rtol=1e-12, atol=1e-14)
        want = np.linalg.solve(A, M @ v + h * tau)
        _implicit_velocity(L, inv_diag, M, v, h, tau, np.empty(7), out)
        np.testing.assert_allclose(out, want, rtol=1e-10, atol=1e-12)
        _implicit_velocity(L, inv_diag, M, v, h, tau, np.empty(7), v)  # in place
        np.testing.assert_array_equal(v, out)


@pytest.mark.slow
def test_progress_bar_ends_at_100_percent_in_simulated_seconds(plant, fixture, capsys):
    # the centred peg falls in and the run stops well before the plan's end
    env = Environment.default(center=NOMINAL)
    log = simulate_assembly(FixedBasePlant(plant, env, paper.Q_INI1), fixture(), TaskSettings(),
                            ForceSensor(), progress=True)  # fmt: skip
    err = capsys.readouterr().err
    last = err.replace("\r", "\n").strip().splitlines()[-1]
    assert log.t[-1] < 0.9 * TaskSettings().time_limit  # the run did end early
    simulated = len(log.t) * (log.t[1] - log.t[0])
    assert "100%" in last and f"{simulated:.1f}/{simulated:.1f} s simulated" in last, last


def test_the_first_run_says_once_that_the_kernels_compile(tmp_path, monkeypatch, capsys):
    """Issue 26, 8: with no compiled kernel in the process or in numba's disk cache, the first
    progress bar is preceded by one line saying so; never again in the process, and never
    once the cache holds the kernels."""
    import importlib
    import types

    from spacepeg import _first_run

    index = tmp_path / "frozen_period.nbi"
    cache = types.SimpleNamespace(_cache_file=types.SimpleNamespace(_index_path=str(index)))
    for module, name in _first_run.KERNELS:
        stub = types.SimpleNamespace(signatures=[], _cache=cache)
        monkeypatch.setattr(importlib.import_module(f"spacepeg.{module}"), name, stub)
    monkeypatch.setattr(_first_run, "_announced", False)
    assert not _first_run.kernels_compiled()
    assert _first_run.announce_compilation() and not _first_run.announce_compilation()
    assert capsys.readouterr().err == _first_run.COMPILING_NOTICE + "\n"
    index.write_text("")  # numba's cache index: the kernels load from disk
    monkeypatch.setattr(_first_run, "_announced", False)
    assert _first_run.kernels_compiled() and not _first_run.announce_compilation()
    assert "first run only" in _first_run.COMPILING_NOTICE


def test_the_first_run_notice_watches_the_kernels_a_run_calls():
    """Issue 32, 4: the notice's check names exactly the kernels a fixed-base experiment calls
    first (it once named one the run no longer called, so it printed on every run). In a fresh
    process: no kernel of the list has a signature before the run, each has one after it, and
    the cache then holds them all (kernels_compiled)."""
    import subprocess
    import sys

    code = """
import importlib, json
from spacepeg import _first_run
import spacepeg as sp
mods = [(importlib.import_module('spacepeg.' + m), n) for m, n in _first_run.KERNELS]
before = [bool(getattr(m, n).signatures) for m, n in mods]
sp.run_experiment(2, seed=1, progress=False)
after = [bool(getattr(m, n).signatures) for m, n in mods]
print(json.dumps([before, after, _first_run.kernels_compiled()]))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    before, after, cached = json.loads(out.stdout.strip().splitlines()[-1])
    assert not any(before) and all(after) and cached
