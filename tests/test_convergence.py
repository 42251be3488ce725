"""The closed loop against a fine reference: the 1 ms step and its sub-steps converged.

The step-halving tests of `tests/test_simulate.py` halve `substep_factor`, which never changes
a step that a contact begins in, and nothing there refines the 1 ms step itself. Here the
reference takes at least 64 sub-steps in every 1 ms step (`min_substeps=64`, in free flight
too): the fixture's run and experiments 1-3 in the paper's scenario, whose transition in the
paper's reading ("hold") is a fast onset (the peg falls off the chamfer with no contact and
strikes the far bore wall), against the defaults (`plant.MIN_SUBSTEPS` = 4). The errors
measured are in docs/performance.md.

What converges is the physics: the instant peak (the largest force of any sub-step) and the
impulse of the strike. The peak of the 1 ms means (the sensor's samples, `transition_peak`)
of a pulse shorter than the step also depends on where in the step the pulse falls: a shift
of microseconds splits it differently between two samples. In the fixture's run the 1 ms
peak moved from 126 to 105 N between 16 and 128 sub-steps while the instant peak stayed at
166 N within 0.2 %; it is asserted only for experiments 1-3 (where it agreed within 3 %).
These are the window's figures (`transition_window_peak`, what `transition_peak` was before
it became the first impact); the first impact is checked beside them (`_same_impact`).
"""

from __future__ import annotations

import numpy as np
import pytest
from fixture_control import LANDING, FixtureImpedance

from spacepeg import paper
from spacepeg.contact import Environment
from spacepeg.experiments import experiment_metrics, paper_arm, run_experiment
from spacepeg.model import perturbed_arm
from spacepeg.plant import FixedBasePlant
from spacepeg.simulate import simulate_assembly
from spacepeg.stiffness import compliance

FINE = 64  # sub-steps per 1 ms step of the reference
TOLERANCE = 0.04  # relative, on each transition window figure (measured: at most 2.8 %)
IMPACT_TOLERANCE = 0.08
"""Relative, on the first impact's instant peak (`transition_peak_instant`): measured 5.3 %
(experiment 1's chamfer impact, 97.8 N against the reference's 103.3 N) and 6.1 % (the
fixture's); slow impacts with the loop pushing converge less than the window's strike."""


def _relative(a: float, b: float) -> float:
    return abs(a - b) / abs(b)


def _same_impact(default, fine) -> None:
    """The first impact: the same surfaces, its instant peak within IMPACT_TOLERANCE (both 0
    N without an impact)."""
    assert default.transition_event == fine.transition_event
    a, b = default.transition_peak_instant, fine.transition_peak_instant
    if b == 0.0:
        assert a == 0.0
    else:
        assert _relative(a, b) < IMPACT_TOLERANCE, ("transition_peak_instant", a, b)


@pytest.mark.slow
@pytest.mark.parametrize("n", [1, 2, 3])
def test_the_experiments_agree_with_a_fine_reference(n):
    default = run_experiment(n, hole_offset="paper").metrics
    fine = run_experiment(n, hole_offset="paper", min_substeps=FINE).metrics
    assert default.inserted and fine.inserted
    assert default.hole_found_time == pytest.approx(fine.hole_found_time, abs=0.02)
    for name in ("transition_window_peak", "transition_base_force",
                 "transition_window_peak_instant"):  # fmt: skip
        a, b = getattr(default, name), getattr(fine, name)
        assert _relative(a, b) < TOLERANCE, (n, name, a, b)
    _same_impact(default, fine)


@pytest.mark.slow
def test_the_fixture_agrees_with_a_fine_reference():
    arm = paper_arm()
    env = Environment.default(center=paper.X_DST_POSITION[:2] + np.array([0.004, 0.002]))
    Km = compliance(arm, paper.Q_INI1, 5000.0).stiffness
    metrics, impulses = [], []
    for floor in (None, FINE):
        kw = {} if floor is None else {"min_substeps": floor}
        plant = FixedBasePlant(arm, env, paper.Q_INI1, **kw)
        controller = FixtureImpedance(perturbed_arm(arm, seed=0), Km)
        log = simulate_assembly(plant, controller, t_end=paper.PLANNING_TIME + LANDING)
        metrics.append(experiment_metrics(log))
        found = np.flatnonzero(log.t >= log.hole_found_time)[0]
        window = slice(found, found + 500)  # the 0.5 s after the hole is found
        impulses.append(float(np.linalg.norm(log.contact_impulse[window, :3].sum(axis=0))))
    default, fine = metrics
    assert default.hole_found_time == pytest.approx(fine.hole_found_time, abs=0.02)
    for name in ("transition_window_peak_instant", "peak_contact_instant", "landing_peak"):
        a, b = getattr(default, name), getattr(fine, name)
        assert _relative(a, b) < TOLERANCE, (name, a, b)
    _same_impact(default, fine)
    a, b = impulses
    assert _relative(a, b) < TOLERANCE, ("transition impulse", a, b)
