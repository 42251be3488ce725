"""spacepeg: compliant peg-in-hole assembly with space manipulators.

The paper's pipeline, one module each: `paper` (its data) -> `dh` (DH table -> URDF) ->
`model` (`Arm`, Pinocchio kinematics and dynamics) -> `stiffness` (Eqs. 4-19) -> `optimize`
(Eqs. 20-24) -> `trajectory` and `contact` (Section 5 set-up) -> `control` (Eqs. 25-44) ->
`task`, `sensor`, `plant` and `simulate` (the closed loop) -> `experiments` (Table 3) -> `viz`
and `cli`; beyond the paper, `campaign` (robustness runs on dask, Parquet results), `study`
(the paper's claims with confidence intervals) and `floating` (a free-floating spacecraft
base).
"""

from __future__ import annotations

from importlib import import_module

from . import paper
from .dh import DHTable, build_urdf, paper_dh_table, write_urdf
from .errors import (
    ConfigurationError,
    ModelError,
    SimulationDiverged,
    SpacepegError,
    UnreachablePoseError,
)
from .model import Arm, OperationalSpace, example_robot_package_dir, example_robot_urdf

__version__ = "0.1.0"

# Names re-exported from the modules further down the pipeline, loaded on first use so that
# `import spacepeg` stays fast and a lower layer never pulls in a higher one.
_LAZY = {
    "DEFAULT_BENDING": "stiffness",
    "DEFAULT_TORSIONAL": "stiffness",
    "FLEXIBILITY_READINGS": "stiffness",
    "Compliance": "stiffness",
    "Ellipsoid": "stiffness",
    "JointStiffness": "stiffness",
    "PaperJacobians": "stiffness",
    "TubeSection": "stiffness",
    "compliance": "stiffness",
    "compliance_batch": "stiffness",
    "compliance_ellipsoid": "stiffness",
    "default_links": "stiffness",
    "link_end_frame": "stiffness",
    "link_length": "stiffness",
    "paper_jacobians": "stiffness",
    "task_flexibility": "stiffness",
    "GainSensitivity": "optimize",
    "LateralStiffnessPenalty": "optimize",
    "StiffnessOptimum": "optimize",
    "gain_sensitivity": "optimize",
    "lateral_stiffness_penalty": "optimize",
    "null_space_projector": "optimize",
    "optimize_stiffness": "optimize",
    "plot_convergence": "optimize",
    "plot_posture": "optimize",
    "self_motion_postures": "optimize",
    "PathPlan": "trajectory",
    "SpiralPlan": "trajectory",
    "Profile": "trajectory",
    "approach_plan": "trajectory",
    "blended_path": "trajectory",
    "insertion_plan": "trajectory",
    "spiral_coverage_gap": "trajectory",
    "spiral_search": "trajectory",
    "SEARCH_HALF_SIDE": "trajectory",
    "SEARCH_RADIUS": "trajectory",
    "straight_line": "trajectory",
    "trapezoid_profile": "trajectory",
    "ContactState": "contact",
    "Environment": "contact",
    "contact_load": "contact",
    "HoleGeometry": "contact",
    "Material": "contact",
    "PegGeometry": "contact",
    "hertz_penetration": "contact",
    "hertz_stiffness": "contact",
    "hunt_crossley_force": "contact",
    "REFINE_GAIN": "contact",
    "REFINE_STEPS": "contact",
    "Controller": "servo",
    "JointCommand": "servo",
    "Observation": "servo",
    "Reference": "servo",
    "pose_error": "servo",
    "DisturbanceObserverImpedance": "control",
    "DisturbanceObserverParams": "control",
    "ImpedanceController": "control",
    "ImpedanceParams": "control",
    "ServoParams": "control",
    "SlidingModeImpedanceController": "control",
    "SlidingModeParams": "control",
    "CriticParams": "critic",
    "ZeroSumCritic": "critic",
    "INTEGRATORS": "plant",
    "FixedBasePlant": "plant",
    "Plant": "plant",
    "PlantState": "plant",
    "perturbed_arm": "plant",
    "ForceSensor": "sensor",
    "PHASES": "task",
    "Supervisor": "task",
    "TaskSettings": "task",
    "SimulationLog": "simulate",
    "simulate_assembly": "simulate",
    "EXPERIMENTS": "experiments",
    "ExperimentMetrics": "experiments",
    "ExperimentResult": "experiments",
    "Table3": "experiments",
    "TRANSITION_WINDOW": "experiments",
    "draw_hole_offset": "experiments",
    "experiment_metrics": "experiments",
    "hole_offset_range": "experiments",
    "paper_hole_offset": "experiments",
    "paper_optimum": "experiments",
    "plot_experiment": "experiments",
    "run_experiment": "experiments",
    "table3": "experiments",
    "CAMPAIGN_COLUMNS": "campaign",
    "CampaignResult": "campaign",
    "RunSpec": "campaign",
    "campaign_specs": "campaign",
    "compact": "campaign",
    "load_campaign": "campaign",
    "local_cluster": "campaign",
    "plot_campaign": "campaign",
    "run_campaign": "campaign",
    "run_specs": "campaign",
    "ARMS": "study",
    "COMPARISONS": "study",
    "VERDICT_RULE": "study",
    "Claim": "study",
    "PairedComparison": "study",
    "StudyReport": "study",
    "analyse": "study",
    "flexibility_designs": "study",
    "paired_comparison": "study",
    "rank_correlation": "study",
    "run_study": "study",
    "study_specs": "study",
    "verdict": "study",
    "results_markdown": "study",
    "write_report": "study",
    "plot_flexibility": "study",
    "plot_comparisons": "study",
    "FloatingArm": "floating",
    "FloatingLog": "floating",
    "JointInterpolation": "floating",
    "Momentum": "floating",
    "SpacecraftBase": "floating",
    "paper_approach": "floating",
    "simulate_free_floating": "floating",
    "Viewer": "viz",
    "export_html": "viz",
    "show": "viz",
}

__all__ = [
    "Arm",
    "ConfigurationError",
    "DHTable",
    "ModelError",
    "OperationalSpace",
    "SimulationDiverged",
    "SpacepegError",
    "UnreachablePoseError",
    "__version__",
    "build_urdf",
    "example_robot_package_dir",
    "example_robot_urdf",
    "paper",
    "paper_dh_table",
    "write_urdf",
]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'spacepeg' has no attribute {name!r}")
    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(__all__) | set(_LAZY))
