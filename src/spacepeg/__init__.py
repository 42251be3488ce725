"""spacepeg: compliant peg-in-hole assembly with space manipulators.

The paper's pipeline, one module each: `paper` (its data) -> `dh` (DH table -> URDF) ->
`model` (`Arm`, Pinocchio kinematics and dynamics) -> `stiffness` (Eqs. 4-19) -> `optimize`
(Eqs. 20-24) -> `trajectory` and `contact` (Section 5 set-up) -> `control` (Eqs. 25-44) ->
`task`, `sensor`, `plant` and `simulate` (the closed loop) -> `experiments` (Table 3) and
`experiment_setup` (an experiment's whole set-up and its builder) -> `viz` and `cli`; beyond
the paper, `campaign` (robustness runs on dask, Parquet results), `study` (the paper's claims
with confidence intervals), `impact` and `predictors` (what sets the force at a contact event)
and `floating` (a free-floating spacecraft base).
"""

from __future__ import annotations

from importlib import import_module

from . import paper
from .dh import DHTable as DHTable
from .dh import build_urdf as build_urdf
from .dh import paper_dh_table as paper_dh_table
from .dh import write_urdf as write_urdf
from .errors import ConfigurationError as ConfigurationError
from .errors import ModelError as ModelError
from .errors import SimulationDiverged as SimulationDiverged
from .errors import SpacepegError as SpacepegError
from .errors import UnreachablePoseError as UnreachablePoseError
from .errors import ViewerError as ViewerError
from .model import STANDARD_GRAVITY as STANDARD_GRAVITY
from .model import Arm as Arm
from .model import OperationalSpace as OperationalSpace
from .model import chain_of as chain_of
from .model import example_robot_package_dir as example_robot_package_dir
from .model import example_robot_urdf as example_robot_urdf
from .model import perturbed_arm as perturbed_arm

__version__ = "0.1.0"

# Every public name by the module it comes from, in the order of the paper's pipeline: the one
# list that `__all__` and the lazy loader are built from. The names imported above (written
# `X as X`, re-exported for type checkers) load with the package; the rest on first use, so
# that `import spacepeg` stays fast and a lower layer never pulls in a higher one.
# fmt: off
_EXPORTS: dict[str, tuple[str, ...]] = {
    "errors": (
        "ConfigurationError", "ModelError", "SimulationDiverged", "SpacepegError",
        "UnreachablePoseError", "ViewerError",
    ),
    "dh": ("DHTable", "build_urdf", "paper_dh_table", "write_urdf"),
    "model": (
        "STANDARD_GRAVITY", "Arm", "OperationalSpace", "chain_of", "example_robot_package_dir",
        "example_robot_urdf", "perturbed_arm",
    ),
    "stiffness": (
        "DEFAULT_BENDING", "DEFAULT_TORSIONAL", "FLEXIBILITY_READINGS", "Compliance", "Ellipsoid",
        "JointStiffness", "PaperJacobians", "StructuralStiffness", "TubeSection", "compliance",
        "compliance_batch", "compliance_ellipsoid", "default_links", "link_end_frame",
        "link_length", "paper_jacobians", "task_flexibility",
    ),
    "optimize": (
        "GainSensitivity", "LateralStiffnessPenalty", "PSOSettings", "StiffnessOptimum",
        "StiffnessProblem", "gain_sensitivity", "lateral_stiffness_penalty",
        "null_space_projector", "optimize_stiffness", "plot_convergence", "plot_posture",
        "self_motion_postures",
    ),
    "trajectory": (
        "SEARCH_HALF_SIDE", "SEARCH_RADIUS", "PathPlan", "Profile", "SpiralPlan", "approach_plan",
        "blended_path", "insertion_plan", "spiral_coverage_gap", "spiral_search", "straight_line",
        "trapezoid_profile",
    ),
    "contact": (
        "REFINE_GAIN", "REFINE_STEPS", "SURFACES", "ContactState", "Environment",
        "HoleGeometry", "Material", "PegGeometry", "contact_load", "hertz_penetration",
        "hertz_stiffness", "hunt_crossley_force", "surface_mask", "surface_name",
    ),
    "servo": ("Controller", "JointCommand", "Observation", "Reference", "pose_error"),
    "control": (
        "DisturbanceObserverImpedance", "DisturbanceObserverParams", "ImpedanceController",
        "ImpedanceParams", "ServoParams", "SlidingModeImpedanceController", "SlidingModeParams",
    ),
    "critic": ("CriticParams", "ZeroSumCritic"),
    "sensor": ("ForceSensor",),
    "task": ("PHASES", "TRANSITIONS", "Supervisor", "TaskSettings"),
    "plant": (
        "DYNAMICS", "INTEGRATORS", "MIN_SUBSTEPS", "REGISTRY", "AttitudeControl", "BaseSample",
        "BusTarget", "ComposedPlant", "FixedBase", "FixedBasePlant", "FlexibleJoints",
        "FloatingBase", "FreeBodyTarget", "FreeFloatingPlant", "Plant", "PlantState",
        "RigidJoints", "StepRecord", "SubstepPolicy", "TargetBody", "Vocabulary", "WorldTarget",
        "record_steps",
    ),
    "simulate": (
        "ClosedLoop", "RunEnd", "SimulationLog", "plan_in_base_frame", "simulate_assembly",
    ),
    "floating": ("FloatingArm", "Momentum", "SpacecraftBase"),
    "free_flight": (
        "FloatingLog", "JointInterpolation", "paper_approach", "simulate_free_floating",
    ),
    "impact": ("contact_stiffness", "effective_mass", "event_peak", "hertz_peak", "impact_peak"),
    "predictors": ("IMPACT_OBJECTIVES", "INDICES", "approach_speed", "design_indices"),
    "scenarios": ("OPTIMA", "index_optimum"),
    "arms": (
        "ArmGains", "TaskPlacement", "arm_gains", "arm_identity", "design_posture",
        "manipulability", "place_task", "without_geometry",
    ),
    "experiment_setup": (
        "DESIGN_SOURCES", "JOINTS", "TARGETS", "Assembly", "ExperimentSetup", "arm_optimum",
        "build_assembly", "placed_environment",
    ),
    "experiments": (
        "BASES", "EXPERIMENTS", "IMPACT_STEPS", "METRICS", "SCENARIOS", "SUMMARY_METRICS",
        "TRANSITION_WINDOW",
        "ExperimentMetrics", "ExperimentResult", "Table3", "draw_hole_offset",
        "experiment_metrics", "format_metric", "hole_offset_range", "load_experiment",
        "metric_header", "metrics_table", "paper_arm", "paper_hole_offset", "paper_optimum",
        "plot_experiment", "resolve_hole_offset", "run_experiment", "table3",
    ),
    "campaign": (
        "CAMPAIGN_COLUMNS", "RESTITUTION_SPEED", "CampaignOptions", "CampaignResult", "RunSpec",
        "campaign_specs", "compact", "load_campaign", "local_cluster", "plot_campaign",
        "run_campaign", "run_specs",
    ),
    "study": (
        "ARMS", "COMPARISONS", "IMPACT_INDEX", "PLANT_ARMS", "VERDICT_RULE", "Claim",
        "PairedComparison", "StudyArm", "StudyReport", "StudySize", "analyse",
        "analyse_readings", "claims_by_reading_markdown", "flexibility_designs",
        "paired_comparison", "plot_comparisons", "plot_flexibility", "plot_predictors",
        "rank_correlation", "results_markdown", "run_optima", "run_study", "study_designs",
        "study_specs", "verdict", "window_reading", "write_report",
    ),
    "viz": ("Viewer", "export_html", "show"),
}
# fmt: on

_LAZY = {name: module for module, names in _EXPORTS.items() for name in names}
"""name -> the module it is loaded from (on first use, unless imported above)."""

__all__ = ["paper", "__version__", *_LAZY]
"""Every name the package exports, eager and lazy (`from spacepeg import *` brings them all)."""


def __getattr__(name: str) -> object:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'spacepeg' has no attribute {name!r}")
    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
