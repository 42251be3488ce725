"""The assembly as a Gymnasium environment: Gymnasium's own checks, seeding, the zero action as
`run_experiment`, the action's effect on the controller, the reward and the episode's ends."""

from __future__ import annotations

import dataclasses
import importlib
import subprocess
import sys
import warnings

import numpy as np
import pinocchio as pin
import pytest

# declared in [test]: a missing one is an installation fault, never a skip (tests/ci_skips.py)
gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import spacepeg.gym as sg  # noqa: E402
from spacepeg import paper  # noqa: E402
from spacepeg.control import ImpedanceController, SlidingModeImpedanceController  # noqa: E402
from spacepeg.errors import (  # noqa: E402
    ConfigurationError,
    MissingDependencyError,
    SimulationDiverged,
    SpacepegError,
)
from spacepeg.experiments import experiment_metrics, paper_arm, run_experiment  # noqa: E402
from spacepeg.simulate import ClosedLoop, SimulationLog  # noqa: E402
from spacepeg.task import PHASES, TaskSettings  # noqa: E402

SEED = 3  # a drawn hole 4.6 mm off x_dst: approach, settle, search, insertion, done


def _episode(env, actions, seed):
    """(observations, rewards, terminated, truncated, infos) of `env` from reset(seed) under
    `actions` (a function of the step index), to the episode's end."""
    obs, info = env.reset(seed=seed)
    out = [[obs], [], [], [], [info]]
    k = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(actions(k))
        for column, value in zip(out, (obs, reward, terminated, truncated, info), strict=True):
            column.append(value)
        k += 1
        if terminated or truncated:
            return out


def _assert_same_log(a: SimulationLog, b: SimulationLog) -> None:
    for f in dataclasses.fields(SimulationLog):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=f.name)
    assert a.internals.keys() == b.internals.keys()
    for key in a.internals:
        np.testing.assert_array_equal(a.internals[key], b.internals[key], err_msg=key)


def _same_bits(a, b) -> bool:
    """Every field of two metrics equal, NaN to NaN."""
    pairs = zip(dataclasses.astuple(a), dataclasses.astuple(b), strict=True)
    return all(np.array_equal(x, y, equal_nan=isinstance(x, float)) for x, y in pairs)


# ------------------------------------------------------------------- the module and its id
def test_without_gymnasium_the_import_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "gymnasium", None)  # import gymnasium now fails
    monkeypatch.delitem(sys.modules, "spacepeg.gym")
    with pytest.raises(MissingDependencyError) as info:
        importlib.import_module("spacepeg.gym")
    err = info.value
    assert isinstance(err, SpacepegError) and isinstance(err, ImportError)
    assert (err.package, err.extra) == ("gymnasium", "gym")
    assert 'pip install "spacepeg[gym]"' in str(err)


def test_import_spacepeg_does_not_import_gymnasium():
    code = "import sys, spacepeg; print('gymnasium' in sys.modules, 'spacepeg.gym' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "False"]


def test_the_id_is_registered_once_and_makes_the_environment():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # gymnasium warns when an id is registered again
        importlib.reload(sg)
    assert gymnasium.spec(sg.ENV_ID).entry_point == "spacepeg.gym:PegInHoleEnv"
    env = gymnasium.make(sg.ENV_ID, experiment=2, base="floating", time_limit=0.05)
    assert type(env.unwrapped).__name__ == "PegInHoleEnv"
    assert env.unwrapped.setup is None and env.unwrapped.floating
    env.close()


# ------------------------------------------------------------------- Gymnasium's own checks
@pytest.mark.parametrize("base", ["fixed", "floating"])
def test_check_env_passes_without_a_warning(base):
    env = gymnasium.make(sg.ENV_ID, experiment=3, base=base, time_limit=0.2)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)  # made through gymnasium.make: it has a spec to check
    assert [str(w.message) for w in caught] == []


def test_an_async_vector_env_of_two_workers_steps_and_closes():
    envs = gymnasium.make_vec(
        sg.ENV_ID, num_envs=2, vectorization_mode="async", base="floating", time_limit=0.1
    )
    try:
        obs, info = envs.reset(seed=[1, 2])
        assert obs["q"].shape == (2, 7) and obs["base_rate"].shape == (2, 3)
        single, _ = sg.PegInHoleEnv(3, base="floating").reset(seed=2)
        for key, value in single.items():  # the worker's episode is the env's of its seed
            np.testing.assert_array_equal(obs[key][1], value, err_msg=key)
        for _ in range(5):
            obs, reward, _, _, info = envs.step(np.zeros((2, 4)))
        assert reward.shape == (2,) and list(info["outcome"]) == ["running", "running"]
        assert envs.observation_space.contains(obs)
    finally:
        envs.close()


# ------------------------------------------------------------------- seeding
def test_the_same_seed_gives_the_same_episode_bit_for_bit():
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.2, 1.2, (400, 4))  # beyond the bounds too: clipped

    def run():
        env = sg.PegInHoleEnv(3, time_limit=3.0)
        return env, _episode(env, lambda k: actions[k], seed=11)

    (env_a, a), (env_b, b) = run(), run()
    assert len(a[1]) == 300 and a[3][-1] and not a[2][-1]  # 3 s: truncated
    np.testing.assert_array_equal(a[1], b[1])
    for x, y in zip(a[0], b[0], strict=True):
        assert x.keys() == y.keys()
        for key in x:
            np.testing.assert_array_equal(x[key], y[key], err_msg=key)
    assert all(env_a.observation_space.contains(x) for x in a[0])
    _assert_same_log(env_a.log(), env_b.log())
    # the actions did act: another episode of the same seed under the zero action differs
    zero = sg.PegInHoleEnv(3, time_limit=3.0)
    _episode(zero, lambda k: np.zeros(4), seed=11)
    assert not np.array_equal(zero.log().q, env_a.log().q)


def test_reset_without_a_seed_draws_the_next_from_the_seeded_generator():
    envs = [sg.PegInHoleEnv(1, time_limit=0.1) for _ in range(2)]
    for env in envs:
        env.reset(seed=5)
        assert env.setup.seed == 5
    for env in envs:
        env.reset()
    assert envs[0].setup.seed == envs[1].setup.seed != 5
    assert envs[0].setup.hole_offset is None  # the offset of each seed is its own draw


# ------------------------------------------------------------------- the zero action
def test_the_zero_action_is_run_experiment_bit_for_bit():
    env = sg.PegInHoleEnv(3, base="fixed")
    _, _, terminated, truncated, infos = _episode(env, lambda k: np.zeros(4), SEED)
    ref = run_experiment(3, seed=SEED)
    log = env.log()
    assert _same_bits(experiment_metrics(log, arm=paper_arm()), ref.metrics)
    _assert_same_log(log, ref.log)
    assert ref.metrics.inserted and "search" in log.phase
    assert terminated[-1] and not truncated[-1] and infos[-1]["outcome"] == "inserted"
    # the depth terms telescope to the depth the tip ends at
    depth = sum(info["reward_terms"]["depth"] for info in infos[1:])
    assert depth == pytest.approx(env.reward_weights.depth * infos[-1]["depth"], rel=1e-9)
    assert infos[-1]["depth"] > 0.01


@pytest.mark.slow
@pytest.mark.parametrize(("experiment", "base"), [(1, "fixed"), (2, "fixed"), (3, "floating")])
def test_the_zero_action_is_run_experiment_in_every_experiment_and_on_a_floating_base(
    experiment, base
):
    env = sg.PegInHoleEnv(experiment, base=base)
    _episode(env, lambda k: np.zeros(4), SEED)
    ref = run_experiment(experiment, seed=SEED, base=base)
    assert _same_bits(experiment_metrics(env.log(), arm=paper_arm()), ref.metrics)
    _assert_same_log(env.log(), ref.log)


# ------------------------------------------------------------------- the action
def test_decode_action_maps_the_bounds_and_clips():
    k, d, offset = sg.decode_action(np.zeros(4))
    assert (k, d) == (1.0, 1.0) and offset.tolist() == [0.0, 0.0]
    k, d, offset = sg.decode_action([1.0, -1.0, 0.5, -3.0])
    assert (k, d) == (2.0, 0.5)
    np.testing.assert_allclose(offset, [0.5e-3, -1.0e-3], rtol=0, atol=1e-18)
    for bad in ([0.0] * 3, [[0.0] * 4], "up", [np.nan, 0, 0, 0]):
        with pytest.raises(ConfigurationError, match="action"):
            sg.decode_action(bad)


def test_the_action_scales_the_axis_stiffness_and_the_damping_ratio():
    env = sg.PegInHoleEnv(3, time_limit=0.1)
    env.reset(seed=0)
    wrapper = env.controller
    inner = wrapper.controller
    K, servo = inner.stiffness, inner.servo
    env.step(np.zeros(4))
    assert inner.stiffness is K and inner.servo is servo  # untouched
    env.step(np.array([1.0, -1.0, 0.0, 0.0]))
    Kn = inner.stiffness
    assert Kn[2, 2] == pytest.approx(2.0 * K[2, 2], rel=1e-15)
    np.testing.assert_allclose(Kn[2, [0, 1, 3, 4, 5]], np.sqrt(2.0) * K[2, [0, 1, 3, 4, 5]])
    np.testing.assert_array_equal(np.delete(np.delete(Kn, 2, 0), 2, 1),
                                  np.delete(np.delete(K, 2, 0), 2, 1))  # fmt: skip
    np.testing.assert_array_equal(Kn, Kn.T)
    assert inner.servo.damping_ratio == 0.5 * servo.damping_ratio
    env.step(np.zeros(4))
    assert inner.stiffness is K and inner.servo is servo  # back to the experiment's own


def test_the_action_shifts_the_plan_along_the_tool_axes():
    env = sg.PegInHoleEnv(2, time_limit=0.1)
    env.reset(seed=0)
    inner, poses = env.controller.controller, []

    def spy(obs):  # what the experiment's controller receives
        poses.append(obs.reference.pose.copy())
        return inner(obs)

    env.controller.controller = spy
    env.step(np.zeros(4))
    plan = env.loop.supervisor.reference(0.0).pose  # the plan at the first step, unshifted
    env.step(np.array([0.0, 0.0, 1.0, -0.5]))
    unshifted = env.loop.supervisor.reference(0.01).pose
    assert poses[0].isApprox(plan, 1e-12)
    # the shift is along the plan's own x and y (the tool's): 1 mm and -0.5 mm
    local = pin.log6(unshifted.actInv(poses[1])).vector
    np.testing.assert_allclose(local, [1e-3, -0.5e-3, 0, 0, 0, 0], atol=1e-12)


def test_the_action_controller_needs_an_impedance():
    with pytest.raises(ConfigurationError, match="TaskImpedance"):
        sg.ActionController(lambda obs: None)


# ------------------------------------------------------------------- observation and reward
def test_the_observation_is_the_sensor_the_pose_and_the_phase():
    env = sg.PegInHoleEnv(3, time_limit=2.0)
    obs, info = env.reset(seed=0)
    assert info["outcome"] == "running" and obs["phase"].tolist() == [1, 0, 0, 0, 0, 0]
    assert obs["wrench"].tolist() == [0.0] * 6 and "base_rate" not in obs
    np.testing.assert_array_equal(obs["q"], env.assembly.q0)
    tool = env.loop.state.tool
    hole = env._hole
    expected = hole.rotation.T @ (tool.translation - hole.translation)
    np.testing.assert_allclose(obs["pose_error"][:3], expected)
    # the nominal hole's frame: its z along the insertion (world -Z), the tool near it
    np.testing.assert_allclose(hole.rotation[:, 2], [0, 0, -1], atol=1e-3)
    assert np.abs(obs["pose_error"][3:]).max() < 0.01
    for _ in range(10):
        obs, *_ = env.step(np.zeros(4))
    np.testing.assert_array_equal(obs["wrench"], env.loop.sensor.peek())
    assert obs["phase"][PHASES.index(env.loop.supervisor.phase)] == 1.0
    assert obs.keys() == env.observation_space.keys()


def test_the_floating_base_observes_the_bus_attitude_and_rate():
    env = sg.PegInHoleEnv(3, base="floating", time_limit=1.0)
    obs, _ = env.reset(seed=0)
    assert obs["base_attitude"].tolist() == [0.0] * 3
    for _ in range(50):
        obs, *_, info = env.step(np.zeros(4))
    state = env.loop.state
    np.testing.assert_array_equal(obs["base_rate"], state.base_twist[3:])
    assert 0 < np.linalg.norm(obs["base_attitude"]) < 0.01
    rates = np.linalg.norm(env.loop.period().sections["base"].twist[:, 3:], axis=1)
    assert info["reward_terms"]["base"] == -env.reward_weights.base_rate * rates.mean()


def test_the_reward_charges_the_force_above_the_sensor_range_and_the_base_force():
    weights = sg.RewardWeights(force=2.0, base_force=0.5)
    env = sg.PegInHoleEnv(3, sensor_range=20.0, reward=weights, hole_offset=(0.0045, 0.0))
    env.reset(seed=0)
    assert env.loop.sensor.force_range == 20.0
    assert env.observation_space["wrench"].high.tolist() == [20.0] * 3 + [10.0] * 3
    charged = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(np.zeros(4))
        period, terms = env.loop.period(), info["reward_terms"]
        excess = max(period.contact_peak.max() - 20.0, 0.0)
        assert terms["force"] == -2.0 * excess
        force = np.linalg.norm(period.base_wrench[:, :3], axis=1).mean()
        assert terms["base"] == -0.5 * force
        assert reward == sum(terms.values())
        assert np.abs(obs["wrench"][:3]).max() <= 20.0
        charged += excess > 0
        if terminated or truncated or charged > 3:
            break
    assert charged > 3  # the landing and the press exceed a 20 N range


# ------------------------------------------------------------------- the episode's ends
def test_the_time_limit_truncates_and_step_after_the_end_is_refused():
    env = sg.PegInHoleEnv(3, time_limit=0.1)
    with pytest.raises(ConfigurationError, match="reset"):
        env.step(np.zeros(4))
    with pytest.raises(ConfigurationError, match="reset"):
        env.log()
    out = _episode(env, lambda k: np.zeros(4), seed=0)
    assert len(out[1]) == 10 and out[3][-1] and not out[2][-1]
    assert out[4][-1]["outcome"] == "time limit"
    with pytest.raises(ConfigurationError, match="reset"):
        env.step(np.zeros(4))


def test_any_other_end_of_the_loop_terminates(monkeypatch):
    # an outcome the loop may name later ("unreachable", "singular"): a termination
    monkeypatch.setattr(
        ClosedLoop, "outcome", property(lambda self: "singular" if self.done else "running")
    )
    env = sg.PegInHoleEnv(3, time_limit=0.05)
    out = _episode(env, lambda k: np.zeros(4), seed=0)
    assert out[2][-1] and not out[3][-1] and out[4][-1]["outcome"] == "singular"


def test_a_diverged_simulation_terminates_with_its_penalty(monkeypatch):
    env = sg.PegInHoleEnv(3, time_limit=1.0)
    env.reset(seed=0)
    env.step(np.zeros(4))

    def diverge(*args, **kwargs):
        raise SimulationDiverged("kinetic energy 1e9 J", time=0.01)

    monkeypatch.setattr(env.loop.plant, "advance", diverge)
    obs, reward, terminated, truncated, info = env.step(np.zeros(4))
    assert (reward, terminated, truncated) == (-10.0, True, False)
    assert info["outcome"] == "diverged" and env.observation_space.contains(obs)
    with pytest.raises(ConfigurationError, match="reset"):
        env.step(np.zeros(4))


# ------------------------------------------------------------------- the options
def test_the_options_reach_the_set_up():
    env = sg.PegInHoleEnv("impedance", transition="release", time_limit=0.1, compensation=False)
    env.reset(seed=2)
    setup = env.setup
    assert setup.experiment == 2 and setup.transition == "release"
    np.testing.assert_array_equal(setup.design[0], paper.Q_INI1)
    np.testing.assert_array_equal(setup.design[1], paper.KC_INITIAL)
    assert type(env.controller.controller) is ImpedanceController
    task = TaskSettings(force=20.0)
    env = sg.PegInHoleEnv(3, task=task, transition="release", hole_offset="paper")
    env.reset(seed=1, options={"hole_offset": (0.001, 0.0)})
    assert env.setup.task.force == 20.0 and env.setup.transition == "release"
    assert env.setup.hole_offset == (0.001, 0.0) and env.template.hole_offset == "paper"
    assert isinstance(env.controller.controller, SlidingModeImpedanceController)
    assert env.loop.end.steps == 25_000  # the task's time limit, as run_experiment's


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"experiment": 4}, "experiment = 4"),
        ({"experiment": "smc"}, "'smc'"),
        ({"base": "orbit"}, "'orbit'"),
        ({"hole_offset": (0.2, 0.0)}, "hole"),
        ({"transition": "jump"}, "'jump'"),
        ({"sensor_range": -1.0}, "sensor_range"),
        ({"time_limit": 0.0}, "time_limit"),
        ({"reward": {"depth": 1.0}}, "RewardWeights"),
        ({"spacecraft_mass": 500.0}, "'spacecraft_mass'"),
        ({"task": "hold", "transition": "hold"}, "TaskSettings"),
    ],
)
def test_bad_options_are_configuration_errors_naming_the_value(options, match):
    with pytest.raises(ConfigurationError, match=match):
        sg.PegInHoleEnv(**options)


def test_bad_reset_options_and_weights_are_refused():
    env = sg.PegInHoleEnv(3, time_limit=0.1)
    with pytest.raises(ConfigurationError, match="'offset'"):
        env.reset(seed=0, options={"offset": (0, 0)})
    with pytest.raises(ConfigurationError, match="seed"):
        env.reset(seed=-1)
    with pytest.raises(ConfigurationError, match="depth"):
        sg.RewardWeights(depth=-1.0)


@pytest.mark.slow
@pytest.mark.parametrize("base", ["fixed", "floating"])
def test_an_inserted_episode_ends_at_the_depth_reached(base):
    """Issue 32, 4: an episode that ends "inserted" reports the full depth at its end, on a fixed
    and on a floating base. The depth is taken in the plate's frame (with the plate on the bus
    it moves with the bus: measured in the world it read 8.3 mm), and with
    `keep_inserted_depth` the supervisor keeps the depth reached while F_d is released."""
    from spacepeg.task import TaskSettings

    env = sg.PegInHoleEnv(3, base=base, hole_offset="paper",
                          task=TaskSettings(keep_inserted_depth=True))  # fmt: skip
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape)
    while True:
        _, _, terminated, truncated, info = env.step(zero)
        if terminated or truncated:
            break
    assert info["outcome"] == "inserted"
    assert info["depth"] == pytest.approx(env._full_depth, abs=0.5e-3)
