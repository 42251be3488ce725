"""The plant's parts and the steppable loop (docs/loop.md): composition, sections, ClosedLoop."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from fixture_control import LANDING, FixtureImpedance

from spacepeg import paper
from spacepeg.contact import Environment
from spacepeg.errors import ConfigurationError
from spacepeg.model import Arm, perturbed_arm
from spacepeg.plant import (
    AttitudeControl,
    BaseColumns,
    ComposedPlant,
    FixedBase,
    FixedBasePlant,
    FloatingBase,
    FreeFloatingPlant,
    RigidJoints,
    StepRecord,
    StepwisePlant,
    SubstepPolicy,
    TargetBody,
    WorldTarget,
)
from spacepeg.servo import JointCommand
from spacepeg.simulate import AFTER_DONE, ClosedLoop, RunEnd, SimulationLog, simulate_assembly
from spacepeg.stiffness import compliance
from spacepeg.task import TaskSettings

NOMINAL = paper.X_DST_POSITION[:2]


@pytest.fixture(scope="module")
def arm():
    return Arm.paper()


@pytest.fixture(scope="module")
def env():
    return Environment.default(center=NOMINAL + np.array([0.004, 0.002]))


@pytest.fixture(scope="module")
def controller(arm):
    Km = compliance(arm, paper.Q_INI1, 5000.0).stiffness
    return lambda: FixtureImpedance(perturbed_arm(arm, seed=0), Km)


class ViscousJoints(RigidJoints):
    """docs/loop.md's example: rigid joints with viscous friction b [N m s/rad]."""

    name = "viscous"

    def __init__(self, friction):
        self.friction = np.asarray(friction, float)

    def hold(self, command, t, pad=0):
        held = super().hold(command, t, pad)
        D = held.D.copy()
        D[pad:, pad:] += np.diag(self.friction)
        return held._replace(D=D)


class MeasuredTarget(WorldTarget):
    """docs/loop.md's example: the plate at a measured hole position [m]."""

    name = "measured"

    def __init__(self, environment, measured_xy):
        hole = dataclasses.replace(environment.hole, center=tuple(map(float, measured_xy)))
        super().__init__(dataclasses.replace(environment, hole=hole))


def _swing(plant, steps=300):
    """`steps` 1 ms steps under a servo pulling 0.05 rad off the start: (q, v) per step."""
    n = plant.n
    q0 = plant.q0
    cmd = JointCommand(np.zeros(n), q0 + 0.05, np.zeros(n), 300.0 * np.eye(n), 10.0 * np.eye(n))
    plant.reset()
    out = [plant.step(cmd, k * 1e-3, 1e-3) for k in range(steps)]
    return np.array([s.q for s in out]), np.array([s.v for s in out])


def test_presets_are_composed_plants_with_their_parts(arm, env):
    fixed = FixedBasePlant(arm, env, paper.Q_INI1)
    floating = FreeFloatingPlant(arm, env, paper.Q_INI1)
    assert isinstance(fixed, ComposedPlant) and isinstance(fixed.base, FixedBase)
    assert isinstance(floating.base, FloatingBase) and floating.floating and not fixed.floating
    assert type(fixed.joints) is RigidJoints and isinstance(fixed.target, WorldTarget)
    assert fixed.dynamics == "compiled" and floating.dynamics == "compiled"
    # what the floating period does not compile steps through Pinocchio
    for base in (FloatingBase(project=False), FloatingBase(attitude=AttitudeControl())):
        plant = ComposedPlant(arm, env, paper.Q_INI1, base=base)
        assert plant.dynamics == ("compiled" if base.project else "pinocchio")
    assert FreeFloatingPlant(arm, env, paper.Q_INI1, joints="flexible").dynamics == "pinocchio"
    assert FreeFloatingPlant(arm, env, paper.Q_INI1, integrator="full").dynamics == "pinocchio"
    assert FreeFloatingPlant(arm, env, paper.Q_INI1, target=TargetBody()).dynamics == "pinocchio"
    assert FreeFloatingPlant(arm, env, paper.Q_INI1, dynamics="pinocchio").dynamics == "pinocchio"
    with pytest.raises(ConfigurationError, match="dynamics"):
        FreeFloatingPlant(arm, env, paper.Q_INI1, target=TargetBody(), dynamics="compiled")
    assert fixed.policy == SubstepPolicy() and floating.record(3).sections.keys() == {
        "base",
        "momentum",
    }
    assert fixed.record(3).sections == {}


def test_composed_plant_equals_its_preset(arm, env):
    """The same parts by hand give the preset's bits, on both bases."""
    for preset, base in (
        (FixedBasePlant(arm, env, paper.Q_INI1, dynamics="pinocchio"), FixedBase()),
        (FreeFloatingPlant(arm, env, paper.Q_INI1, dynamics="pinocchio"), FloatingBase()),
        (FreeFloatingPlant(arm, env, paper.Q_INI1), FloatingBase()),
    ):
        by_hand = ComposedPlant(arm, env, paper.Q_INI1, base=base, dynamics=preset.dynamics)
        for a, b in zip(_swing(preset, 100), _swing(by_hand, 100), strict=True):
            np.testing.assert_array_equal(a, b)


def test_the_presets_take_their_parts_as_values_or_as_keyword_shorthands(arm, env):
    """`policy=` or its fields, `base=` or spacecraft/base_pose/attitude_control: the same
    plant; a value and its own shorthand together, or a keyword of neither, is refused."""
    policy = SubstepPolicy(substep_factor=0.05, min_substeps=8)
    by_value = FixedBasePlant(arm, env, paper.Q_INI1, policy=policy)
    by_keywords = FixedBasePlant(arm, env, paper.Q_INI1, substep_factor=0.05, min_substeps=8)
    assert by_value.policy == by_keywords.policy == policy != SubstepPolicy()
    # a field given beside the value replaces the value's
    assert FixedBasePlant(arm, env, paper.Q_INI1, policy=policy, min_substeps=4).policy == (
        dataclasses.replace(policy, min_substeps=4)
    )
    wheels = AttitudeControl()
    floating = FreeFloatingPlant(arm, env, paper.Q_INI1, attitude_control=wheels, max_substeps=64)
    assert floating.base.attitude is wheels and floating.policy.max_substeps == 64
    base = FloatingBase(attitude=wheels)
    assert FreeFloatingPlant(arm, env, paper.Q_INI1, base=base).base.attitude is wheels
    with pytest.raises(ConfigurationError, match="together with attitude_control"):
        FreeFloatingPlant(arm, env, paper.Q_INI1, base=FloatingBase(), attitude_control=wheels)
    with pytest.raises(ConfigurationError, match="'substeps'"):
        FixedBasePlant(arm, env, paper.Q_INI1, substeps=8)
    with pytest.raises(ConfigurationError, match="policy"):
        FixedBasePlant(arm, env, paper.Q_INI1, policy={"min_substeps": 8})
    with pytest.raises(ConfigurationError, match="'pose'"):
        FreeFloatingPlant(arm, env, paper.Q_INI1, pose=None)


def test_one_part_value_sets_up_many_plants(arm, env):
    """A part given to a plant is copied: two plants of one FloatingBase do not share state."""
    base = FloatingBase()
    one = ComposedPlant(arm, env, paper.Q_INI1, base=base)
    two = ComposedPlant(arm, env, paper.Q_INI1, base=base)
    a = _swing(one, 50)
    _swing(two, 20)  # stepping the second must not move the first's bus
    assert one.base is not two.base
    np.testing.assert_array_equal(_swing(one, 50)[0], a[0])


def test_a_new_joint_model_plugs_in(arm, env):
    """docs/loop.md's ViscousJoints: zero friction is the rigid plant to the bit; friction
    takes energy out of the swing."""
    rigid = ComposedPlant(arm, env, paper.Q_INI1, dynamics="pinocchio")
    free = ComposedPlant(arm, env, paper.Q_INI1, joints=ViscousJoints(np.zeros(7)))
    assert free.dynamics == "pinocchio"  # the compiled period is the rigid chain's only
    for a, b in zip(_swing(rigid), _swing(free), strict=True):
        np.testing.assert_array_equal(a, b)
    damped = ComposedPlant(arm, env, paper.Q_INI1, joints=ViscousJoints(np.full(7, 50.0)))
    v_rigid, v_damped = _swing(rigid)[1], _swing(damped)[1]
    assert np.abs(v_damped).max() < 0.9 * np.abs(v_rigid).max()


def test_a_new_target_plugs_in(arm, env, controller):
    """docs/loop.md's MeasuredTarget: the plant's hole is where the target puts it; measured
    where the environment has it, the run is the preset's bit for bit."""
    at = NOMINAL + np.array([0.004, 0.002])
    plant = ComposedPlant(arm, MeasuredTarget(env, at), paper.Q_INI1)
    assert plant.environment.hole.center == pytest.approx(tuple(at))
    t_end = paper.PLANNING_TIME + LANDING
    log = simulate_assembly(plant, controller(), TaskSettings(), t_end=t_end)
    ref = simulate_assembly(FixedBasePlant(arm, env, paper.Q_INI1), controller(),
                            TaskSettings(), t_end=t_end)  # fmt: skip
    np.testing.assert_array_equal(log.q, ref.q)  # the same hole: the same run
    moved = ComposedPlant(arm, MeasuredTarget(env, at + 0.003), paper.Q_INI1)
    assert moved.environment.hole.center == pytest.approx(tuple(at + 0.003))


def test_parts_reject_bad_input(arm, env):
    with pytest.raises(ConfigurationError, match="expected an Environment"):
        WorldTarget("plate")
    with pytest.raises(ConfigurationError, match="target ="):
        ComposedPlant(arm, "plate", paper.Q_INI1)
    with pytest.raises(ConfigurationError, match="min_substeps"):
        SubstepPolicy(min_substeps=0)
    with pytest.raises(ConfigurationError, match="max_substeps"):
        SubstepPolicy(max_substeps=2.5)
    with pytest.raises(ConfigurationError, match="substep_factor"):
        SubstepPolicy(substep_factor=-1.0)
    with pytest.raises(ConfigurationError, match="spacecraft"):
        FloatingBase(spacecraft="bus")
    with pytest.raises(ConfigurationError, match="integrator"):
        ComposedPlant(arm, env, paper.Q_INI1, integrator="rk4")


def test_record_is_written_by_name():
    """A section's columns are written by field name, whatever their order."""
    from spacepeg.plant import BaseSample, PlantState

    record = StepRecord.zeros(2, 7, {"base": BaseColumns.zeros(2)})
    sample = BaseSample(np.arange(3.0), np.eye(3) * 2, np.arange(6.0))
    import pinocchio as pin

    state = PlantState(np.ones(7), np.ones(7), pin.SE3.Identity(), np.zeros(6), np.zeros(6), 3,
                       True, np.zeros(6), 1.5, {"base": sample})  # fmt: skip
    record.write(1, state)
    base = record.sections["base"]
    np.testing.assert_array_equal(base.twist[1], np.arange(6.0))
    np.testing.assert_array_equal(base.position[1], np.arange(3.0))
    assert record.contact_peak[1] == 1.5 and record.substeps[1] == 3
    assert state.base.translation.tolist() == [0.0, 1.0, 2.0]
    rows = record.rows(1)
    assert rows.q.shape == (1, 7) and rows.sections["base"].twist.shape == (1, 6)


def test_closed_loop_steps_to_the_same_log(arm, env, controller):
    """Stepping the loop by hand gives simulate_assembly's log, bit for bit."""
    t_end = 3.0
    ref = simulate_assembly(FixedBasePlant(arm, env, paper.Q_INI1), controller(), t_end=t_end)
    loop = ClosedLoop(FixedBasePlant(arm, env, paper.Q_INI1), controller(), t_end=t_end)
    with pytest.raises(ConfigurationError, match="reset"):
        loop.step()
    loop.reset()
    periods = 0
    while not loop.done:
        assert loop.outcome == "running"
        loop.step()
        periods += 1
    assert periods == 300 and loop.outcome == "time limit"
    log = loop.log()
    for f in dataclasses.fields(SimulationLog):
        a, b = getattr(log, f.name), getattr(ref, f.name)
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b, err_msg=f.name)
    with pytest.raises(ConfigurationError, match="ended"):
        loop.step()


def test_closed_loop_periods_make_its_log_and_the_sensor_peek_is_the_next_read(
    arm, env, controller
):
    """`period()` after each step is that control period's rows of the log (up to the run's
    end), and `ForceSensor.peek()` after it is what the controller reads at the next step."""
    inner, seen = controller(), []

    class Spy:
        def reset(self, q0):
            inner.reset(q0)

        def __call__(self, obs):
            seen.append(obs.wrench.copy())
            return inner(obs)

    # the plate at its nominal height: the guarded move lands on it at about 5.5 s
    loop = ClosedLoop(FixedBasePlant(arm, env, paper.Q_INI1), Spy(), t_end=6.5)
    loop.reset()
    assert len(loop.period().q) == 0
    periods, peeks = [], [loop.sensor.peek()]
    while not loop.done:
        loop.step()
        periods.append(loop.period())
        peeks.append(loop.sensor.peek())
    log = loop.log()
    assert all(len(p.q) == 10 for p in periods)
    for name in ("q", "v", "contact_wrench", "base_wrench", "contact_peak"):
        rows = np.concatenate([getattr(p, name) for p in periods])
        np.testing.assert_array_equal(rows, getattr(log, name), err_msg=name)
    np.testing.assert_array_equal(np.array(peeks[:-1]), np.array(seen))
    assert np.abs(np.array(seen)).max() > 1.0  # the peg has landed: the reads are not zeros


def test_closed_loop_period_keeps_the_floating_sections(arm, env, controller):
    loop = ClosedLoop(FreeFloatingPlant(arm, env, paper.Q_INI1), controller(), t_end=0.05)
    loop.reset()
    twists = []
    while not loop.done:
        loop.step()
        twists.append(loop.period().sections["base"].twist)
    np.testing.assert_array_equal(np.concatenate(twists), loop.log().base_twist)


def test_closed_loop_log_midway_and_floating_sections(arm, env, controller):
    loop = ClosedLoop(FreeFloatingPlant(arm, env, paper.Q_INI1), controller(), t_end=1.0)
    loop.reset()
    for _ in range(10):
        loop.step()
    log = loop.log()
    assert len(log.t) == 100 and loop.t == pytest.approx(0.1)
    assert log.base_twist.shape == (100, 6) and log.floating
    assert set(log.section_arrays()) == {"base_position", "base_rotation", "base_twist",
                                         "momentum_correction"}  # fmt: skip
    back = SimulationLog.sections_from(log.section_arrays())
    np.testing.assert_array_equal(back["base"].rotation, log.base_rotation)


def test_run_end_rule():
    end = RunEnd(steps=1000)
    assert end.last(0, 10, None, 1e-3) is None
    assert end.last(990, 10, None, 1e-3) == 1000  # the time limit
    # done at 0.2 s: the log keeps the steps up to the first one past AFTER_DONE after it
    first = next(j for j in range(1000) if j * 1e-3 - 0.2 > AFTER_DONE)
    k0 = first - first % 10  # the control period that holds it
    assert end.last(k0 - 10, 10, 0.2, 1e-3) is None
    assert end.last(k0, 10, 0.2, 1e-3) == first + 1
    assert 0.69 < first * 1e-3 < 0.71


class _OwnPlant(StepwisePlant):
    """A plant of one's own that only steps: here a wrapped reference plant."""

    floating = False

    def __init__(self, inner):
        self.inner, self.n, self.environment, self.q0 = inner, inner.n, inner.environment, inner.q0

    def reset(self, q0=None, v0=None):
        return self.inner.reset(q0, v0)

    def step(self, command, t, dt):
        return self.inner.step(command, t, dt)


def test_a_plant_that_only_steps_runs_in_the_loop(arm, env, controller):
    inner = FixedBasePlant(arm, env, paper.Q_INI1, dynamics="pinocchio")
    own = simulate_assembly(_OwnPlant(inner), controller(), t_end=2.0)
    ref = simulate_assembly(FixedBasePlant(arm, env, paper.Q_INI1, dynamics="pinocchio"),
                            controller(), t_end=2.0)  # fmt: skip
    np.testing.assert_array_equal(own.q, ref.q)
    np.testing.assert_array_equal(own.contact_peak, ref.contact_peak)
