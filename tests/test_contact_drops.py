"""Energy at every contact: a passive arm dropped onto each site of the plate (issue 35).

A passive arm (zero servo command, no friction, no gravity) flies at constant kinetic energy
until its peg strikes the plate, and Hunt-Crossley contact can only take energy out. Each case
drops the paper's arm, tilted 0, 2 or 5 deg on joint 6 (the tool leans by that angle about
world y), at 2-50 mm/s onto one site:

* "flat": the plate's top face, far from the hole (a flat peg lands on its whole rim);
* "rim": the rounded top corner of the hole (the lowest rim sphere over the arc's middle);
* "chamfer": the 45-degree chamfer's middle;
* "corner": the rounded entry-edge corner between chamfer and bore, struck by the rim;
* "entry edge": the peg moving sideways inside the bore, its side striking the entry edge
  (the tip leaning away from the wall; a flat peg meets bore and edge together);
* "bore": the same, the tip leaning toward the wall: the rim strikes the bore wall.

The plate is placed from the contact model's own first touch (a bisection on the gap along
the motion), so that the touch falls inside a measurement step, `fraction` of the way through
it, after a free flight; the intended kind of contact is checked at that pose. The criterion
is the issue's: kinetic energy after the impact (and long after) at most 1.005 times before,
on both integrators. The restitution's agreement with the law is
`benchmarks/restitution_convergence.py`'s and `test_contact_events.py`'s.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from spacepeg import paper
from spacepeg.contact import Environment, HoleGeometry, contact
from spacepeg.experiments import paper_arm
from spacepeg.plant import FixedBasePlant
from spacepeg.servo import JointCommand

SITES = ("flat", "rim", "chamfer", "corner", "entry edge", "bore")
TILTS = (0.0, 2.0, 5.0)  # [deg]
SPEEDS = (0.002, 0.01, 0.03, 0.05)  # [m/s]
KINDS = {  # the kind of contact expected at the first touch
    "flat": "rim-plane",
    "rim": "rim-chamfer",  # the corner arcs count as rim-chamfer (contact.py)
    "chamfer": "rim-chamfer",
    "corner": "rim-chamfer",
    "entry edge": "edge-side",
    "bore": "rim-bore",
}
GAIN = 5e-3  # [-] the bound: KE after <= 1.005 KE before


def _pose(tilt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q0, tool rotation, tool origin) of the paper's posture tilted by `tilt` [rad]."""
    arm = paper_arm()
    q0 = paper.Q_INI1.copy()
    q0[5] += tilt  # Q_INI1's tool points straight down; joint 6 tilts it about world y
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, q0)
    tool = data.oMf[arm.tool_id]
    return q0, tool.rotation.copy(), tool.translation.copy()


def _first_touch(make, R: np.ndarray, p: np.ndarray, lo: float, hi: float) -> float:
    """The gap g0 [m] along the motion at which the peg (R, p) just touches `make(g)`: touching
    at g = lo, clear at g = hi (checked), by bisection on the contact model's own contact."""
    zero = np.zeros(3)

    def touches(g: float) -> bool:
        return contact(make(g), R, p, zero, zero).in_contact

    assert touches(lo) and not touches(hi), (lo, hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if touches(mid) else (lo, mid)
    return hi


def setup(site: str, tilt_deg: float, speed: float, fraction: float):
    """(q0, joint velocity, environment, kinds at the touch) of one drop."""
    tilt = math.radians(tilt_deg)
    q0, R, p = _pose(tilt)
    env0 = Environment.default()
    hole, rho = env0.hole, env0.peg.edge_radius
    c = env0.derived
    reach = rho + hole.edge_radius
    # the rim sphere centres; the tip leans toward +x, its lowest sphere on the -x side
    rim = (R @ c.rim.T).T + p
    lateral = site in ("entry edge", "bore")
    flight = (1.0 if lateral else 8.0) + fraction  # [ms] before the touch (the bore is narrow)
    travel = speed * flight * 1e-3
    if not lateral:
        low = rim[np.argmin(rim[:, 2])] if tilt > 0 else rim[np.argmin(rim[:, 0])]
        u = (low[:2] - p[:2]) / np.linalg.norm(low[:2] - p[:2])  # from the axis to the low side
        # the struck sphere centre's distance from the hole axis; the hole lies on the peg's
        # side of it (the struck sphere is the one farthest from the hole axis)
        radial = {
            "rim": c.rb + c.ub - 0.5 * reach / math.sqrt(2.0),
            "chamfer": hole.radius + 0.5 * hole.chamfer,
            # the entry-edge arc's middle: the centre 22.5 deg above the arc centre's level
            "corner": c.rb - reach * math.cos(math.pi / 8),
        }
        if site == "flat":  # the whole peg over the top face, clear of the hole's outer radius
            centre = p[:2] + np.array([-0.032, -0.032])
        else:
            centre = low[:2] - radial[site] * u

        def make(g: float) -> Environment:  # the plate's top g below the tip centre
            return Environment(hole=HoleGeometry(center=(float(centre[0]), float(centre[1])),
                                                 surface_z=p[2] - g), friction=0.0)  # fmt: skip

        g0 = _first_touch(make, R, p, -5e-3, 5e-3)
        direction = np.array([0.0, 0.0, -1.0])
    else:
        # the tip 2 mm + rc sin(tilt) below the entry-edge line (the rim's high side still 1 mm
        # below it), the wall on +x ("bore": the tip leans toward it) or on -x ("entry edge":
        # the side, higher up, leads)
        sign = 1.0 if site == "bore" else -1.0
        surface = p[2] + 2e-3 + c.rim_radius * math.sin(tilt) + (hole.surface_z - c.zc)

        def make(g: float) -> Environment:  # the wall's gap g (0: touching a centred peg)
            centre = (float(p[0] - sign * (hole.clearance - g)), float(p[1]))
            return Environment(hole=HoleGeometry(center=centre, surface_z=surface), friction=0.0)

        # clear somewhere between the wall touching a centred peg and the far wall touching
        zero = np.zeros(3)
        clear = [g for g in np.linspace(0.0, 2.0 * hole.clearance, 81)
                 if not contact(make(g), R, p, zero, zero).in_contact]  # fmt: skip
        assert clear, (site, tilt_deg)  # the tilted peg fits in the bore at that depth
        g0 = _first_touch(make, R, p, -1e-3, clear[0])
        direction = np.array([sign, 0.0, 0.0])
    env = make(g0 + travel)
    arm = paper_arm()
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, q0)
    J = pin.computeFrameJacobian(arm.model, data, q0, arm.tool_id, pin.LOCAL_WORLD_ALIGNED)
    v0 = np.linalg.pinv(J) @ np.concatenate([speed * direction, np.zeros(3)])
    zero = np.zeros(3)
    assert not contact(env, R, p, zero, zero).in_contact, (site, tilt_deg, speed)
    # the kinds at the touch pose (the tool moved by the flight, 1 um further)
    hit = contact(env, R, p + (travel + 1e-6) * direction, zero, zero)
    return q0, v0, env, set(hit.kinds)


def drop(site: str, tilt_deg: float, speed: float, integrator: str, fraction: float = 0.37):
    """Kinetic energy before the impact, after it and at the end, and the touch's kinds."""
    arm = paper_arm()
    q0, v0, env, kinds = setup(site, tilt_deg, speed, fraction)
    plant = FixedBasePlant(arm, env, q0, integrator=integrator)
    plant.reset(q0, v0)
    n = arm.n
    zero = np.zeros((n, n))
    command = JointCommand(np.zeros(n), q0.copy(), np.zeros(n), zero, zero)
    model, data = arm.model, arm.model.createData()

    def energy(q, v) -> float:
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        return 0.5 * v @ M @ v

    e_before, states, touched = energy(q0, v0), [], []
    for k in range(120):
        st = plant.step(command, k * 1e-3, 1e-3)
        states.append((st.q.copy(), st.v.copy()))
        touched.append(st.in_contact)
        if len(touched) > 3 and any(touched) and not any(touched[-3:]):
            break
    hit = np.flatnonzero(touched)
    assert len(hit), f"{site}: no contact"
    after = energy(*states[hit[-1] + 1])
    end = energy(*states[-1])
    return {"before": e_before, "after": after, "end": end, "kinds": kinds,
            "first_step": int(hit[0]), "left": not touched[-1]}  # fmt: skip


def _check(site, tilt, speed, integrator):
    r = drop(site, tilt, speed, integrator)
    where = f"{site}, {tilt:g} deg, {speed * 1e3:g} mm/s, {integrator}"
    assert KINDS[site] in r["kinds"], (where, r["kinds"])
    assert r["first_step"] >= 1, where  # it flew first
    gain = max(r["after"], r["end"]) / r["before"] - 1.0
    assert gain <= GAIN, f"{where}: kinetic energy gained {gain:.3g}"
    return gain


@pytest.mark.parametrize("site", SITES)
@pytest.mark.parametrize("tilt", TILTS)
def test_a_drop_on_every_site_makes_no_energy_frozen(site, tilt):
    """The frozen integrator (the paper's): every site x tilt x 2-50 mm/s."""
    for speed in SPEEDS:
        _check(site, tilt, speed, "frozen")


@pytest.mark.parametrize("site", SITES)
@pytest.mark.parametrize("tilt", TILTS)
def test_a_drop_on_every_site_makes_no_energy_full(site, tilt):
    """The "full" integrator (Pinocchio and the numpy contact model at every sub-step)."""
    for speed in SPEEDS:
        _check(site, tilt, speed, "full")
