"""The paper's data in one place: Tables 1-3, the initial and optimised postures, Section 5.

All values are in SI units and radians. Where the paper gives degrees, the constant whose name
ends in ``_DEG`` keeps the printed figure and the unsuffixed constant holds the conversion. The
paper is "A Control Method of Space Manipulator for Peg-in-Hole Assembly Task Considering
Equivalent Stiffness Optimization" (an open-access journal article).
"""

from __future__ import annotations

from typing import Any

import numpy as np

N_JOINTS = 7

# Table 1: standard (distal) DH parameters. Joint i rotates about z_{i-1}; the link transform is
# Rz(theta) Tz(d) Tx(a) Rx(alpha). The theta column equals Q_INI1 (the joint variable IS theta).
DH_ALPHA_DEG = np.array([-90.0, 90.0, 0.0, 0.0, 90.0, -90.0, 0.0])
DH_A_MM = np.array([0.0, 0.0, 544.9, 500.9, 0.0, 0.0, 0.0])
DH_THETA_DEG = np.array([0.0, -90.0, 0.0, 90.0, -90.0, -90.0, 0.0])
DH_D_MM = np.array([166.8, 183.1, -52.0, 0.0, 0.0, -121.1, 0.0])

DH_ALPHA = np.deg2rad(DH_ALPHA_DEG)
"""alpha_i [rad], shape (7,)."""
DH_A = DH_A_MM * 1e-3
"""a_i [m], shape (7,)."""
DH_D = DH_D_MM * 1e-3
"""d_i [m], shape (7,)."""

# Table 2: masses [kg] and centres of mass [m] in each link's own DH frame i (the Robotics
# Toolbox convention the paper used: Link.r is the COM in frame i). Row 0 is the base.
BASE_MASS = 1.82
BASE_COM = np.array([0.0, 0.0, 0.032161])
LINK_MASSES = np.array([8.5, 8.5, 10.8, 6.3, 2.13, 2.3, 1.9])
LINK_COMS = np.array(
    [
        [0.0, -0.00754, 0.00864],
        [0.0, 0.00754, 0.00864],
        [-0.45495, 0.0, 0.24168],
        [-0.5013, 0.00475, 0.32914],
        [0.0, 0.11454, 0.00521],
        [-0.00451, -0.12413, 0.0],
        [0.0, -0.00354, -0.00771],
    ]
)

# Section 5.1: links 3 and 4 are aluminium tubes (outer diameter, wall) [m].
TUBE_OUTER_DIAMETER = {3: 0.096, 4: 0.070}
TUBE_WALL = {3: 0.005, 4: 0.005}
ALUMINIUM_E = 69e9
"""Young's modulus of aluminium [Pa] (6061-T6; the paper says only "aluminum")."""
ALUMINIUM_G = 26e9
"""Shear modulus of aluminium [Pa] (6061-T6)."""

PEG_MASS = 5.0
"""Mass of the peg clamped by the end tool [kg]."""
TOOL_OFFSET = 0.092
"""Peg tip below the flange along the flange z-axis [m]: tool = flange * Rx(pi) * Tz(0.092)."""

Q_INI1_DEG = np.array([0.0, -90.0, 0.0, 90.0, -90.0, -90.0, 0.0])
Q_INI1 = np.deg2rad(Q_INI1_DEG)
"""Initial configuration of experiments 1 [rad], shape (7,)."""
Q_INI2_DEG = np.array([-4.5, -96.8, 0.4, 90.3, -90.7, -96.8, 4.5])
Q_INI2 = np.deg2rad(Q_INI2_DEG)
"""The paper's optimised configuration [rad] (its tool sits about 4.4 mm off X_INI)."""

X_INI_POSITION = np.array([0.0520, 0.8051, 0.6197])
X_DST_POSITION = np.array([0.0520, 0.8051, 0.4697])
X_RPY_DEG = np.array([180.0, 0.0, 0.0])
X_RPY = np.deg2rad(X_RPY_DEG)
"""Tool orientation at X_INI and X_DST as roll-pitch-yaw [rad]."""
X_INI = np.concatenate([X_INI_POSITION, X_RPY])
"""Initial tool pose [x, y, z (m), roll, pitch, yaw (rad)] as given."""
X_DST = np.concatenate([X_DST_POSITION, X_RPY])
"""Destination tool pose [x, y, z (m), roll, pitch, yaw (rad)] as given (known to +-5 mm)."""
X_DST_UNCERTAINTY = 0.005
"""Uncertainty of X_DST in the plate plane, per axis [m]: the hole lies in the square
|x|, |y| <= 5 mm about X_DST ("an error of +-5 mm in x_dst")."""
SEARCH_END_TIME = 4.0
"""Experiment 1's search "ends at about the 4th second" (Section 5.2) [s]: the paper's scenario
(`experiments.paper_hole_offset`)."""

KC_INITIAL = np.full(N_JOINTS, 5000.0)
"""Joint controller gains before optimisation [N m/rad]."""
KC_PAPER_OPTIMUM = np.array([3080.0, 4253.0, 1000.0, 1000.0, 1000.0, 1000.0, 4696.0])
"""The paper's optimised joint controller gains [N m/rad]."""
KC_BOUNDS = (1000.0, 5000.0)
"""Gain bounds implied by the paper's optimum [N m/rad]."""

# Section 5: simulation and controller parameters.
PLANNING_TIME = 10.0
"""Total planning time T [s]."""
PLANNING_STEP = 0.01
"""Planning step dT [s]."""
CONTROL_RATE = 100.0
"""Controller rate [Hz]."""
MEASUREMENT_RATE = 1000.0
"""Force sensor and plant output rate [Hz]."""
MODEL_ERROR = 0.05
"""Relative error of the controller's dynamics parameters."""
FORCE_DESIRED = np.array([0.0, 0.0, 30.0, 0.0, 0.0, 0.0])
"""F_d [N, N m] along the tool axes: 30 N along the insertion axis."""
SENSOR_RANGE = 100.0
"""Force sensor range [N]."""

PSO: dict[str, Any] = {"n_particles": 50, "inertia": 0.8, "c1": 0.5, "c2": 0.5, "iterations": 100}
"""Particle swarm settings of experiment 2."""

SMC: dict[str, float] = {"k_pf": 0.35, "K": 2.0, "eta": 1.2, "Lambda": 0.1, "epsilon": 0.5}
"""Sliding-mode impedance parameters of experiment 3 (Eqs. 26-28)."""
CRITIC: dict[str, Any] = {
    "layers": (3, 6, 1),
    "weight_range": 10.0,
    "gamma": 1.1,
    "learning_rate": 0.3,
    "learning_rate_step": 0.001,
    "learning_rate_min": 0.005,
    "updates": 1000,
}
"""Zero-sum critic settings of experiment 3 (Eqs. 29-44)."""

TABLE3 = {
    "1": {"transition_peak": 114.0, "sudden_change": 84.0, "transition_base_force": 1086.0},
    "2": {
        "transition_peak": 77.0,
        "sudden_change": 47.0,
        "transition_base_force": 534.0,
        "reduction_sudden": 0.47,
        "reduction_base": 0.51,
    },
    "3": {
        "transition_peak": 38.0,
        "sudden_change": 8.0,
        "transition_base_force": 500.0,
        "reduction_sudden": 0.90,
        "reduction_base": 0.54,
    },
}
"""Table 3 of the paper, each key named for what it holds (the `ExperimentMetrics` names).

transition_peak: the contact force peak at the transition [N], what the paper prints in its
"sudden change in contact force" column; sudden_change: that peak minus F_d = 30 N [N], the
quantity the paper's stated reductions are computed from ((114 - 30) = 84 N against
(38 - 30) = 8 N is its 90 %); transition_base_force: the base force peak "at the moment of
collision" [N]; reduction_sudden, reduction_base: the reductions against experiment 1 the
paper states [-] (experiment 2's 47 % matches neither definition exactly:
docs/paper-deviations.md)."""
