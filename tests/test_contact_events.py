"""Contact events make no energy: a passive arm dropped onto the plate (issue: contact onset).

A passive arm (zero servo command, no friction, no gravity) moves at constant kinetic energy
until its peg strikes the plate; Hunt-Crossley contact can only take energy out. The peg is
tilted a little so that one rim sphere strikes first: a single point contact with a fixed
normal, whose impact is one degree of freedom along the generalised direction
W = [n; (c - p) x n] (the contact impulse's own direction), so that its restitution
-(W . V_after) / (W . V_before) is the closed form `restitution_from_damping` for any
effective mass. The gaps are chosen so that the first touch falls inside a 1 ms step.

Before the onset fix the landed code rebounded at e = 5.2 from 50 mm/s; before the contact
model's two fixes (one Hertz constant per sphere family, refinement of every local maximum
near contact) a drop onto the top corner at 10 mm/s left with 27 % more kinetic energy.
The tolerance GAIN_TOLERANCE is the semi-implicit step's own energy error, O((omega h)^2) at
the default sub-step bound omega h <= 0.075; `test_the_energy_error_shrinks_with_the_sub_step`
shows it is that.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from spacepeg import paper
from spacepeg.contact import Environment, HoleGeometry, restitution_from_damping
from spacepeg.experiments import paper_arm
from spacepeg.plant import FixedBasePlant
from spacepeg.servo import JointCommand

TILT = 0.03  # [rad] on joint 6: the tool leans about 1.7 deg, one rim sphere lowest
SITES = ("flat", "rim", "chamfer")
SPEEDS = (0.002, 0.01, 0.05)  # [m/s]
FRACTIONS = (0.37, 0.81)  # where inside its 1 ms step the first touch falls [-]
GAIN_TOLERANCE = 5e-3  # [-] of the approach energy: (omega h)^2 ~ 0.0056 at the default bound


def _posture() -> np.ndarray:
    q = paper.Q_INI1.copy()
    q[5] += TILT
    return q


def _setup(site: str, speed: float, fraction: float) -> tuple[Environment, np.ndarray]:
    """The plate placed so the lowest rim sphere strikes `site` after (8 + fraction) ms."""
    arm = paper_arm()
    q0 = _posture()
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, q0)
    tool = data.oMf[arm.tool_id]
    env0 = Environment.default()
    rim = (tool.rotation @ env0.derived.rim.T).T + tool.translation  # sphere centres [m]
    low = rim[np.argmin(rim[:, 2])]
    rho = env0.peg.edge_radius
    axis_xy = tool.translation[:2]
    u = (low[:2] - axis_xy) / np.linalg.norm(low[:2] - axis_xy)  # outward, toward the low side
    hole = env0.hole
    # radial distance of the sphere centre from the hole axis, and the surface's drop there
    if site == "flat":
        radial, drop = 0.045, 0.0
    elif site == "rim":  # over the rounded top corner, 0.1 mm inside the flat top's edge
        radial, drop = hole.outer_radius - 0.1e-3, 0.0
    else:  # over the 45-degree chamfer, at its middle
        radial, drop = hole.radius + 0.5 * hole.chamfer, 0.0
    centre = low[:2] + radial * u
    travel = speed * (8.0 + fraction) * 1e-3
    surface = low[2] - rho - travel + drop
    env = Environment(
        hole=HoleGeometry(center=(float(centre[0]), float(centre[1])), surface_z=surface),
        friction=0.0,
    )
    J = pin.computeFrameJacobian(arm.model, data, q0, arm.tool_id, pin.LOCAL_WORLD_ALIGNED)
    v0 = np.linalg.pinv(J) @ np.array([0.0, 0.0, -speed, 0.0, 0.0, 0.0])
    return env, v0


def drop(
    site: str, speed: float, fraction: float, integrator: str, substep_factor: float = 0.075
) -> dict:
    """Drop the passive arm onto `site`; energy and restitution of its first impact."""
    arm = paper_arm()
    q0 = _posture()
    env, v0 = _setup(site, speed, fraction)
    plant = FixedBasePlant(arm, env, q0, integrator=integrator, substep_factor=substep_factor)
    plant.reset(q0, v0)
    n = arm.n
    zero = np.zeros((n, n))
    command = JointCommand(np.zeros(n), q0.copy(), np.zeros(n), zero, zero)
    model, data = arm.model, arm.model.createData()
    states = []
    contact = []
    substeps = []
    impulse = np.zeros(6)  # about the world origin
    for k in range(60 if site != "chamfer" else 80):
        st = plant.step(command, k * 1e-3, 1e-3)
        states.append((st.q.copy(), st.v.copy()))
        contact.append(st.in_contact)
        substeps.append(st.substeps)
        impulse += st.contact_impulse
        if len(contact) > 3 and contact[-3] and not any(contact[-2:]):
            break
    touched = np.flatnonzero(contact)
    assert len(touched), f"{site} at {speed} m/s: no contact"
    first, last = touched[0], touched[-1]
    assert not contact[-1], "the peg is still on the plate"

    def twist_energy(k: int) -> tuple[np.ndarray, np.ndarray, float]:
        q, v = states[k]
        pin.forwardKinematics(model, data, q, v)
        tool = pin.updateFramePlacement(model, data, arm.tool_id)
        tw = pin.getFrameVelocity(model, data, arm.tool_id, pin.LOCAL_WORLD_ALIGNED)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        return tool.translation.copy(), np.concatenate([tw.linear, tw.angular]), 0.5 * v @ M @ v

    p_in, V_in, E_in = twist_energy(first - 1)
    _, V_out, E_out = twist_energy(last + 1)
    f, torque_origin = impulse[:3], impulse[3:]
    W = np.concatenate([f, torque_origin - np.cross(p_in, f)]) / np.linalg.norm(f)
    v_in = -(W @ V_in)
    v_out = W @ V_out
    # kinetic energy long after the rebound too (free flight keeps it)
    E_end = twist_energy(len(states) - 1)[2]
    return {
        "v_in": v_in,
        "e": v_out / v_in,
        "e_model": restitution_from_damping(env.damping, v_in),
        "gain": max(E_out, E_end) / E_in - 1.0,
        "first_step": int(first),
        "substeps": float(np.mean([substeps[k] for k in touched])),  # per contact step
    }


@pytest.mark.parametrize("integrator", ["frozen", "full"])
@pytest.mark.parametrize("site", SITES)
def test_a_passive_drop_makes_no_energy_and_rebounds_as_the_closed_form(site, integrator):
    """2-50 mm/s onto the flat face, the rim and the chamfer, first touch inside a step."""
    speeds = SPEEDS if integrator == "frozen" else SPEEDS[::2]
    for speed in speeds:
        for fraction in FRACTIONS if integrator == "frozen" else FRACTIONS[:1]:
            r = drop(site, speed, fraction, integrator)
            where = f"{site}, {speed * 1e3:g} mm/s, touch at +{fraction} ms, {integrator}"
            assert r["first_step"] >= 7, where  # it did fly first
            assert r["gain"] <= GAIN_TOLERANCE, f"{where}: kinetic energy gained {r['gain']:.3g}"
            # within 1 % of the law (measured at the default sub-step bound: 0.32 % at 2 mm/s
            # to 0.82 % at 50 mm/s, benchmarks/restitution_convergence.py)
            assert r["e"] == pytest.approx(r["e_model"], rel=0.01), where


def test_the_energy_error_shrinks_with_the_sub_step():
    """The small gain the slowest drops show is the integrator's: a finer sub-step bound takes
    it below a tenth of the tolerance, on the flat face and on the rim."""
    for site in ("flat", "rim"):
        coarse = drop(site, 0.002, 0.81, "frozen")
        fine = drop(site, 0.002, 0.81, "frozen", substep_factor=0.005)
        assert abs(fine["gain"]) < 0.1 * GAIN_TOLERANCE < coarse["gain"], site


FINE_FACTOR = 0.0025
"""A sub-step bound omega h <= 0.0025 (30 times the default's sub-steps, up to the 256 cap):
fine enough that the step's own energy error stays below the law's dissipation down to 1 mm/s
(measured: e / e_law - 1 of 0.7-1.5e-4 at 1 mm/s, 2.3-2.7e-3 at 50 mm/s)."""


@pytest.mark.parametrize("site", SITES)
def test_a_fine_sub_step_resolves_the_law_s_dissipation(site):
    """With omega h <= 0.0025 a drop never rebounds faster than it came, from 1 to 50 mm/s,
    and its restitution is within 1 % of the law from 10 mm/s up (0.5 % at 1-5 mm/s). The
    default bound (0.075) does not resolve it below about 30 mm/s: e up to 1.004 there, an
    error of the semi-implicit step that shrinks only linearly with the sub-step
    (benchmarks/restitution_convergence.py prints both, with the sub-steps each costs)."""
    for speed in (0.001, 0.002, 0.005, 0.01, 0.03, 0.05):
        r = drop(site, speed, 0.37, "frozen", substep_factor=FINE_FACTOR)
        where = f"{site}, {speed * 1e3:g} mm/s"
        assert r["e"] <= 1.0, f"{where}: e = {r['e']:.6f}"
        assert r["e"] == pytest.approx(r["e_model"], rel=0.01 if speed >= 0.01 else 0.005), where
