"""mwr-opt: welding motion planning for a mobile welding robot.

A screw-theory velocity model (CasADi) moves the torch along a seam (a line,
an arc, a blended polyline or measured points) with its orientation held or
at travel and work angles relative to the seam; a D-H / Pinocchio model gives
forward kinematics, Jacobians and the inverse-kinematics correction, and the
start is found by IK. Coordinates everywhere:
``q = (y, θ1, θ2, θ3, θ4, θ5)`` [m, rad].

Public names are imported lazily, so ``import mwr_opt`` stays cheap.
"""

from __future__ import annotations

import importlib
import logging
from typing import Any

__version__ = "0.1.0"

_EXPORTS = {
    "Binding": "mwr_opt.screw",
    "CheckReport": "mwr_opt.check",
    "Geometry": "mwr_opt.problem",
    "IKResult": "mwr_opt.ik",
    "IKStatus": "mwr_opt.ik",
    "InfeasibleError": "mwr_opt.feasibility",
    "NLPError": "mwr_opt.nlp",
    "PlanStatus": "mwr_opt.solution",
    "Solution": "mwr_opt.solution",
    "SolutionError": "mwr_opt.solution",
    "Weights": "mwr_opt.problem",
    "JOINT_NAMES": "mwr_opt.coordinates",
    "Limits": "mwr_opt.problem",
    "MwrError": "mwr_opt.errors",
    "PlannerSettings": "mwr_opt.problem",
    "Problem": "mwr_opt.problem",
    "ProblemError": "mwr_opt.errors",
    "RobotModel": "mwr_opt.robot",
    "Seam": "mwr_opt.problem",
    "SeamPath": "mwr_opt.path",
    "SeamShape": "mwr_opt.problem",
    "StartError": "mwr_opt.start",
    "StartSummary": "mwr_opt.solution",
    "Torch": "mwr_opt.problem",
    "SingularityError": "mwr_opt.errors",
    "SpeedInterval": "mwr_opt.screw",
    "SweepError": "mwr_opt.sweeps",
    "assert_solution_close": "mwr_opt.testing",
    "check_problem": "mwr_opt.check",
    "compare_solutions": "mwr_opt.testing",
    "fixed_xyz_angles": "mwr_opt.robot",
    "joint_screws": "mwr_opt.screw",
    "linear_rates": "mwr_opt.screw",
    "load_problem": "mwr_opt.problem",
    "load_solution": "mwr_opt.solution",
    "plan": "mwr_opt.strategies",
    "solve_ik": "mwr_opt.ik",
    "with_values": "mwr_opt.problem",
    "speed_profile": "mwr_opt.feasibility",
    "sweep": "mwr_opt.sweeps",
    "problem_from_mapping": "mwr_opt.problem",
    "robot_model": "mwr_opt.robot",
    "seam_path": "mwr_opt.path",
    "speed_interval": "mwr_opt.screw",
    "view": "mwr_opt.view3d",
}

__all__ = sorted([*_EXPORTS, "__version__"])

logging.getLogger(__name__).addHandler(logging.NullHandler())


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'mwr_opt' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
