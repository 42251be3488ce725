"""An experiment's set-up: the paper's values, every check in one place, a frozen, picklable
value, and the one builder's wiring; a set-up runs the same numbers as the keyword form."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

from spacepeg import paper
from spacepeg.contact import Environment
from spacepeg.control import (
    DisturbanceObserverImpedance,
    ImpedanceController,
    SlidingModeImpedanceController,
    SlidingModeParams,
)
from spacepeg.critic import ZeroSumCritic
from spacepeg.errors import ConfigurationError
from spacepeg.experiment_setup import (
    DESIGN_SOURCES,
    JOINTS,
    TARGETS,
    ExperimentSetup,
    build_assembly,
    placed_environment,
)
from spacepeg.experiments import EXPERIMENTS, resolve_hole_offset, run_experiment
from spacepeg.floating import SpacecraftBase
from spacepeg.optimize import StiffnessOptimum
from spacepeg.plant import FixedBasePlant, FreeFloatingPlant
from spacepeg.task import TaskSettings

INI = (paper.Q_INI1, paper.KC_INITIAL)
"""Experiment 1's design (q0 [rad], kc [N m/rad]): given, a set-up needs no optimiser."""


def _optimum(q: np.ndarray, kc: np.ndarray) -> StiffnessOptimum:
    """A made-up optimum at (q [rad], kc [N m/rad]): only its posture and gains are read."""
    one = np.ones(1)
    return StiffnessOptimum(
        q=q, kc=kc, value=1.0, flexibility=1.0, flexibility_initial=2.0, q0=paper.Q_INI1,
        kc_initial=paper.KC_INITIAL, history=one, flexibility_history=one,
        pose_error=(0.0, 0.0), n_evaluations=1, iterations_run=0, converged=True,
        n_rejected=0, axis=np.array([0.0, 0.0, 1.0]), task="pose",
    )  # fmt: skip


@pytest.mark.parametrize("n", [1, 2, 3])
def test_the_papers_setup_of_each_experiment(n):
    setup = ExperimentSetup.paper(n)
    assert (setup.experiment, setup.seed, setup.hole_offset) == (n, 0, "paper")
    assert setup.design is None and setup.compensation is True
    assert setup.sliding_mode is None and setup.task is None and setup.environment is None
    assert (setup.base, setup.spacecraft) == ("fixed", None)
    assert (setup.joints, setup.target, setup.attitude_control) == ("rigid", None, None)
    assert setup.target_name == "world"
    assert setup.substep_factor is None and setup.min_substeps is None and setup.optimum is None
    assert setup.transition == "hold"
    assert setup.changes() == {"hole_offset": "paper"}
    assert ExperimentSetup.paper(n, seed=4, base="floating").changes() == {
        "seed": 4, "hole_offset": "paper", "base": "floating",
    }  # fmt: skip
    assert set(DESIGN_SOURCES) == set(EXPERIMENTS)
    assert JOINTS == ("rigid", "flexible") and TARGETS == ("world", "bus")


_BAD = [
    ({"experiment": 4}, "experiment 4"),
    ({"experiment": "1"}, "experiment '1'"),
    ({"experiment": [1]}, r"experiment \[1\]"),
    ({"seed": -1}, "seed -1"),
    ({"seed": 1.5}, "seed 1.5"),
    ({"seed": "a"}, "seed 'a'"),
    ({"base": "moving"}, "base = 'moving'"),
    ({"spacecraft": SpacecraftBase()}, 'base = "fixed"'),
    ({"base": "floating", "spacecraft": "bus"}, "spacecraft = 'bus'; expected a SpacecraftBase"),
    ({"task": "hold"}, "task = 'hold'; expected a TaskSettings"),
    ({"environment": 0.5}, "environment = 0.5; expected an Environment"),
    ({"sliding_mode": {"epsilon": 0.05}}, "sliding_mode = {'epsilon': 0.05}"),
    ({"optimum": (1, 2)}, r"optimum = \(1, 2\); expected a StiffnessOptimum"),
    ({"hole_offset": "papers"}, "'papers'"),
    ({"hole_offset": (np.nan, 0.0)}, "NaN"),
    ({"hole_offset": (0.0, 0.0, 0.0, 0.0)}, "shape"),
    ({"hole_offset": (0.0, 0.0, 0.006)}, "moves the plate"),
    ({"hole_offset": (1.0, 1.0)}, "off the plate"),
    ({"hole_offset": (0.02, 0.02)}, r"12\.43 mm"),
    ({"design": 5}, "design = 5; expected"),
    ({"design": (paper.Q_INI1,)}, "design has 1 parts"),
    ({"design": (paper.Q_INI1[:6], paper.KC_INITIAL)}, "design q0 has shape"),
    ({"design": (np.full(7, 4.0), paper.KC_INITIAL)}, "design q0 violates the joint limits"),
    ({"design": (paper.Q_INI1, "stiff")}, "design kc = 'stiff'"),
    ({"design": (paper.Q_INI1, -paper.KC_INITIAL)}, "design kc = .* expected gains > 0"),
    ({"joints": "springy"}, "joints = 'springy'; expected one of \\('rigid', 'flexible'\\)"),
    ({"target": "moon"}, "target = 'moon'; expected one of \\('world', 'bus'\\)"),
    ({"target": "bus"}, 'target = "bus" needs base = "floating"'),
    (
        {"base": "floating", "attitude_control": "pd"},
        "attitude_control = 'pd'; expected an AttitudeControl",
    ),
]


@pytest.mark.parametrize(("fields", "match"), [b[:2] for b in _BAD], ids=[str(b[0]) for b in _BAD])
def test_every_check_is_a_configuration_error_naming_the_value(fields, match):
    with pytest.raises(ConfigurationError, match=match):
        ExperimentSetup(**{"experiment": 2, **fields})
    # the keyword form of run_experiment checks the same, before anything runs
    keywords = dict(fields)
    with pytest.raises(ConfigurationError, match=match):
        run_experiment(keywords.pop("experiment", 2), **keywords)


def test_a_setup_is_frozen_and_its_values_are_normalised():
    setup = ExperimentSetup(
        2, seed=np.int64(3), hole_offset=np.array([1e-3, -2e-3]), design=[list(q) for q in INI]
    )
    with pytest.raises(dataclasses.FrozenInstanceError):
        setup.seed = 4  # type: ignore[misc]
    assert type(setup.seed) is int and setup.seed == 3
    assert setup.hole_offset == (1e-3, -2e-3)  # (x, y) stays two numbers
    assert setup.design == (tuple(paper.Q_INI1.tolist()), tuple(paper.KC_INITIAL.tolist()))
    assert all(type(x) is float for part in setup.design for x in part)
    with pytest.raises(ConfigurationError, match="seed -1"):
        dataclasses.replace(setup, seed=-1)  # a change is checked as a construction is


def test_a_setup_pickles_and_compares_by_value():
    task = TaskSettings(transition="release")
    setup = ExperimentSetup(
        3, seed=2, design=INI, sliding_mode=SlidingModeParams(epsilon=0.05), task=task,
        environment=Environment(restitution=0.5), base="floating",
        spacecraft=SpacecraftBase(mass=300.0), optimum=_optimum(*INI),
    )  # fmt: skip
    back = pickle.loads(pickle.dumps(setup))
    assert back == setup and hash(back) == hash(setup)
    assert back.task is not task and back.task.transition == "release"
    # settings made again compare equal (TaskSettings and SpacecraftBase do not by themselves)
    again = dataclasses.replace(
        setup, task=TaskSettings(transition="release"), spacecraft=SpacecraftBase(mass=300.0)
    )
    assert again == setup and len({setup, again, back}) == 1
    assert dataclasses.replace(setup, seed=3) != setup
    assert dataclasses.replace(setup, task=TaskSettings()) != setup
    assert setup != "a set-up"


@pytest.mark.parametrize(
    ("n", "kind"),
    [(1, DisturbanceObserverImpedance), (2, ImpedanceController),
     (3, SlidingModeImpedanceController)],
)  # fmt: skip
def test_the_builder_wires_each_experiments_controller(n, kind):
    setup = ExperimentSetup(n, seed=1, hole_offset=(1e-3, -2e-3, 1e-3), design=INI)
    a = build_assembly(setup)
    assert type(a.controller) is kind and type(a.plant) is FixedBasePlant
    assert (a.critic is not None) == (n == 3)
    if n == 3:
        assert type(a.critic) is ZeroSumCritic and a.controller.critic is a.critic
        assert a.controller.params == SlidingModeParams()
        assert build_assembly(dataclasses.replace(setup, compensation=False)).critic is None
    np.testing.assert_array_equal(a.q0, paper.Q_INI1)
    np.testing.assert_array_equal(a.kc, paper.KC_INITIAL)
    np.testing.assert_array_equal(a.offset, [1e-3, -2e-3, 1e-3])
    assert a.scenario == "given"
    # the plate at x_dst + offset, the plan believing in the nominal plate
    nominal = Environment.default()
    assert a.plant.environment == placed_environment(nominal, a.offset)
    assert a.plant.environment.hole.surface_z == pytest.approx(nominal.hole.surface_z + 1e-3)
    assert a.task.nominal_surface_z == nominal.hole.surface_z
    assert a.task.transition == "hold"


def test_the_builder_takes_each_design_source_and_the_floating_base():
    q = paper.Q_INI1 + 0.01
    kc = np.full(7, 3000.0)
    at_optimum = build_assembly(ExperimentSetup(2, optimum=_optimum(q, kc)))
    np.testing.assert_array_equal(at_optimum.q0, q)
    np.testing.assert_array_equal(at_optimum.kc, kc)
    own = build_assembly(ExperimentSetup(1, optimum=_optimum(q, kc)))  # experiment 1: q_ini1
    np.testing.assert_array_equal(own.q0, paper.Q_INI1)
    bus = SpacecraftBase(mass=800.0)
    floating = build_assembly(ExperimentSetup(1, base="floating", spacecraft=bus))
    assert type(floating.plant) is FreeFloatingPlant and floating.plant.spacecraft is bus
    offset, scenario = resolve_hole_offset(None, 0)
    np.testing.assert_array_equal(floating.offset, offset)
    assert scenario == floating.scenario == "seed"
    # the plant's settings reach it, and the plant checks them
    fine = build_assembly(ExperimentSetup(1, substep_factor=0.05, min_substeps=4))
    assert (fine.plant.substep_factor, fine.plant.min_substeps) == (0.05, 4)
    with pytest.raises(ConfigurationError, match="min_substeps"):
        build_assembly(ExperimentSetup(1, min_substeps=0))


def test_pinned_design_makes_the_optimum_explicit():
    q, kc = paper.Q_INI1 + 0.01, np.full(7, 3000.0)
    opt = _optimum(q, kc)
    pinned = ExperimentSetup(3).pinned_design(opt)
    assert pinned == (tuple(q.tolist()), tuple(kc.tolist()))
    assert ExperimentSetup(1).pinned_design(opt) is None  # Q_INI1 is a constant
    given = ExperimentSetup(2, design=INI)
    assert given.pinned_design(opt) == given.design


@pytest.mark.parametrize("n", [1, 3])
def test_a_setup_runs_the_numbers_of_the_keyword_form(n):
    """A short run (7 s of simulated time: the landing, the hole found at 6.6 s) of either
    form: the same numbers."""
    fields = {"seed": 2, "design": INI, "task": TaskSettings(time_limit=7.0),
              "hole_offset": (2e-3, 1e-3)}  # fmt: skip
    by_keywords = run_experiment(n, **fields)
    setup = ExperimentSetup(n, **fields)
    by_setup = run_experiment(setup)
    assert by_setup.metrics.as_json() == by_keywords.metrics.as_json()
    np.testing.assert_array_equal(by_setup.contact_wrench, by_keywords.contact_wrench)
    np.testing.assert_array_equal(by_setup.log.q, by_keywords.log.q)
    assert np.linalg.norm(by_setup.contact_wrench, axis=1).max() > 0  # it touched the plate
    for name in ("n", "seed", "compensation", "scenario", "base", "transition"):
        assert getattr(by_setup, name) == getattr(by_keywords, name), name
    assert by_setup.compensation == (n == 3)
    # keywords with a set-up replace its fields
    moved = run_experiment(setup, seed=3)
    assert moved.seed == 3
    assert moved.metrics.as_json() == run_experiment(n, **{**fields, "seed": 3}).metrics.as_json()


def test_one_registry_names_the_parts_everywhere():
    """The set-up, the plant, the scenarios and the command line speak of the parts by the
    registry's names, each the part class's own `name`."""
    from spacepeg import plant, scenarios
    from spacepeg.cli import _parser
    from spacepeg.plant import REGISTRY

    assert JOINTS == REGISTRY["joints"].names == plant.JOINT_MODELS == ("rigid", "flexible")
    assert TARGETS == REGISTRY["target"].names == plant.TARGETS == ("world", "bus")
    assert scenarios.BASES == REGISTRY["base"].names == plant.BASES == ("fixed", "floating")
    for vocabulary in REGISTRY.values():
        assert all(cls.name == name for name, cls in vocabulary.parts.items())
        assert vocabulary.default == vocabulary.names[0] and set(vocabulary.help) == set(
            vocabulary.names
        )
    simulate = next(
        a for a in _parser()._subparsers._group_actions[0].choices["simulate"]._actions
        if a.dest == "joints"
    )  # fmt: skip
    assert tuple(simulate.choices) == JOINTS
    with pytest.raises(ConfigurationError, match=r"joints = 'elastic'; expected one of"):
        REGISTRY["joints"].check("elastic")


def test_a_setup_holds_a_joint_part_its_name_a_shorthand():
    """``joints=FlexibleJoints()`` is ``joints="flexible"`` (the same set-up and params_hash);
    a part with another K_T is a set-up of its own, written in one line, and its plant and
    its campaign row's indices use that K_T."""
    from spacepeg import campaign
    from spacepeg.campaign import RunSpec, params_hash
    from spacepeg.plant import FlexibleJoints, RigidJoints
    from spacepeg.study import StudyArm

    named, part = ExperimentSetup(2, joints="flexible"), ExperimentSetup(2, joints=FlexibleJoints())
    assert part == named and part.joints == "flexible" and hash(part) == hash(named)
    assert ExperimentSetup(2, joints=RigidJoints()) == ExperimentSetup(2)
    assert params_hash(RunSpec("2", part)) == params_hash(RunSpec("2", named))
    soft = FlexibleJoints(stiffness=2.0e4)
    arm = StudyArm("experiment 2 on joints of K_T = 2e4 N m/rad", ExperimentSetup(2, joints=soft))
    setup = dataclasses.replace(arm.setup, design=INI)
    assert setup.joints is soft and setup.joints_name == "flexible" and setup != named
    assert setup.changes()["joints"] == {
        "name": "flexible", "stiffness": 2.0e4, "rotor_inertia": None, "damping": None
    }  # fmt: skip
    assert params_hash(RunSpec("2", setup)) != params_hash(
        RunSpec("2", dataclasses.replace(named, design=INI))
    )
    assert pickle.loads(pickle.dumps(setup)) == setup
    joints = build_assembly(setup).plant.joints
    np.testing.assert_array_equal(joints.stiffness, np.full(7, 2.0e4))
    assert campaign._plant_columns(setup)["joints"] == "flexible"
    q, kc = (np.array(x) for x in INI)
    softer = campaign._indices(q, kc, setup)["apparent_stiffness"]
    default = campaign._indices(q, kc, dataclasses.replace(named, design=INI))
    assert softer < default["apparent_stiffness"]  # softer springs, a softer closed loop

    class ViscousJoints(RigidJoints):
        pass

    with pytest.raises(ConfigurationError, match="ViscousJoints"):
        ExperimentSetup(2, joints=ViscousJoints())
    with pytest.raises(ConfigurationError, match="stiffness"):
        ExperimentSetup(2, joints=FlexibleJoints(stiffness=-1.0))
