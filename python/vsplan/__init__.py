"""vsplan: visual-servo capture planning under uncertainty.

Plans eye-in-hand PBVS capture motions for robot arms and predicts, before the arm moves,
the probability that the tool ends inside its tolerance box (LQG-MP with a Kalman filter and
an LQR tracker, success probability by sequential Gaussian truncation and exactly).
"""

from __future__ import annotations

from vsplan import _core
from vsplan._core import IKResult, JointType, Robot
from vsplan._core import Actuator, Belief, Camera, CameraNoise, EyeInHandCamera, Model, propagate
from vsplan._core import Validity, assess_validity
from vsplan._core import target_motion_jacobian, target_offset_transform
from vsplan._core import CameraIntrinsics, PointCamera
from vsplan._core import PbvsPrediction, Simulation, predict_pbvs, simulate, simulate_pbvs
from vsplan._core import ToleranceBox, TruncationStep, success_probability, truncation_steps
from vsplan._core import TruncationStepN, pose_moments
from vsplan._core import BoxProbability, mvn_box_probability, mvn_box_probability_mc
from vsplan._core import nominal_controls, path_duration, resample_path, time_parameterize
from vsplan._core import (BoxObstacle, Plan, SphereObstacle, WorkspaceChecker, plan,
                          planner_names)
from vsplan._core import CaptureController, GaussianPlant, StopToken, TrackerSettings
from vsplan._core import agreement_tolerance, chi_square6_cdf, chi_square6_quantile, prediction_agrees
from vsplan._core import check_trajectory_limits, default_motion_limits
from vsplan._core import (DEFAULT_ABORT_DEVIATION, DEFAULT_GATE_PROBABILITY, STEP_ABORTED, STEP_AFTER_END,
                          STEP_DONE, STEP_LIMITED, STEP_MEASUREMENT_INVALID, STEP_MEASUREMENT_MISSING,
                          STEP_MEASUREMENT_REJECTED, STEP_MEASUREMENT_USED, STEP_NO_UPDATE, STEP_NOT_VISIBLE)
from vsplan._core import PbvsLaw, TagDetection, TagDetector, tag36h11_count, tag36h11_image
from vsplan import models
from vsplan import arm
from vsplan.execution import ExecutionLog, WatchdogTripped, execute
from vsplan import calibrate
from vsplan.calibrate import CameraCalibration, JointCalibration, calibrate_camera, calibrate_joints
from vsplan import scenario
from vsplan.scenario import Scenario, ScenarioError
from vsplan.api import (list_models, run_calibrate, run_demo, run_evaluate, run_pbvs, run_plan, run_replan,
                        run_validate, tracker_settings)
from vsplan import mapping
from vsplan.mapping import ProbabilityMap, probability_map
from vsplan.api import run_map
from vsplan.replanning import ReplanningController, simulate_replanning
from vsplan import control
from vsplan.control import Controller, PbvsController
from vsplan.experiment import run_experiment
from vsplan.optimization import Optimized, optimize

__version__: str = _core.__version__

__all__ = [
    "IKResult",
    "JointType",
    "Robot",
    "Camera",
    "CameraNoise",
    "EyeInHandCamera",
    "CameraIntrinsics",
    "PointCamera",
    "Model",
    "Actuator",
    "target_offset_transform",
    "target_motion_jacobian",
    "Belief",
    "propagate",
    "Validity",
    "assess_validity",
    "Simulation",
    "simulate",
    "simulate_pbvs",
    "PbvsPrediction",
    "predict_pbvs",
    "ToleranceBox",
    "TruncationStep",
    "success_probability",
    "truncation_steps",
    "TruncationStepN",
    "pose_moments",
    "BoxProbability",
    "mvn_box_probability",
    "mvn_box_probability_mc",
    "time_parameterize",
    "path_duration",
    "nominal_controls",
    "resample_path",
    "plan",
    "Plan",
    "planner_names",
    "SphereObstacle",
    "BoxObstacle",
    "WorkspaceChecker",
    "models",
    "CaptureController",
    "StopToken",
    "TrackerSettings",
    "GaussianPlant",
    "prediction_agrees",
    "agreement_tolerance",
    "chi_square6_cdf",
    "chi_square6_quantile",
    "check_trajectory_limits",
    "default_motion_limits",
    "DEFAULT_ABORT_DEVIATION",
    "DEFAULT_GATE_PROBABILITY",
    "STEP_ABORTED",
    "STEP_AFTER_END",
    "STEP_DONE",
    "STEP_LIMITED",
    "STEP_MEASUREMENT_INVALID",
    "STEP_MEASUREMENT_MISSING",
    "STEP_MEASUREMENT_REJECTED",
    "STEP_MEASUREMENT_USED",
    "STEP_NO_UPDATE",
    "STEP_NOT_VISIBLE",
    "arm",
    "execute",
    "calibrate",
    "calibrate_joints",
    "calibrate_camera",
    "JointCalibration",
    "CameraCalibration",
    "ExecutionLog",
    "WatchdogTripped",
    "scenario",
    "Scenario",
    "ScenarioError",
    "run_demo",
    "run_plan",
    "run_evaluate",
    "run_validate",
    "run_pbvs",
    "run_map",
    "run_replan",
    "run_calibrate",
    "tracker_settings",
    "mapping",
    "probability_map",
    "ProbabilityMap",
    "ReplanningController",
    "simulate_replanning",
    "list_models",
    "run_experiment",
    "PbvsController",
    "Controller",
    "control",
    "optimize",
    "Optimized",
    "PbvsLaw",
    "TagDetector",
    "TagDetection",
    "tag36h11_image",
    "tag36h11_count",
    "cmake_dir",
    "__version__",
]


def cmake_dir() -> str:
    """The folder holding ``vsplanConfig.cmake`` of the installed SDK (for ``CMAKE_PREFIX_PATH``)."""
    from pathlib import Path

    here = Path(__file__).resolve().parent
    path = here / "lib" / "cmake" / "vsplan"
    if not (path / "vsplanConfig.cmake").is_file():
        raise FileNotFoundError(
            f"vsplan's CMake package is not installed next to {here}; "
            "install vsplan with pip (scripts/setup) to get the C++ SDK"
        )
    return str(path)
