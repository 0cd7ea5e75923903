"""The public Python API's shape (STYLE.md "Keyword-only beyond the obvious"; API.md).

Every run_* takes the scenario and the output folder positionally and nothing else; what API.md
shows positionally stays positional; the names the README uses are exported; no module is
shadowed by a function."""

from __future__ import annotations

import inspect
import types

import pytest

import vsplan
from vsplan import api

POSITIONAL = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)


def _positional(fn) -> list[str]:
    return [p.name for p in inspect.signature(fn).parameters.values() if p.kind in POSITIONAL and p.name != "self"]


@pytest.mark.parametrize("name", ["run_plan", "run_evaluate", "run_validate", "run_pbvs", "run_demo", "run_map",
                                  "run_replan", "run_calibrate"])
def test_every_command_takes_scenario_and_output_then_keywords(name):
    fn = getattr(vsplan, name)
    assert fn is getattr(api, name)
    assert _positional(fn) == ["scenario", "output"]
    with pytest.raises(TypeError):
        fn(None, None, 5)           # run_validate(sc, "out", 5) no longer means runs=5


def test_the_keywords_come_in_one_order():
    order = ["seed", "runs", "candidates", "trajectory", "check", "check_limits", "optimize", "scheduler", "period",
             "margin", "what", "log", "model", "write", "force", "progress"]
    for name in ("run_plan", "run_evaluate", "run_validate", "run_pbvs", "run_demo", "run_map", "run_replan",
                 "run_calibrate"):
        kws = [p for p in inspect.signature(getattr(api, name)).parameters if p not in ("scenario", "output")]
        known = [k for k in kws if k in order]
        assert known == sorted(known, key=lambda k: order.index(k)), (name, kws)


@pytest.mark.parametrize("fn, leading", [
    (vsplan.run_experiment, ["scenario", "runs", "arm", "seed", "output"]),
    (vsplan.calibrate_joints, ["q_measured", "qd_commanded", "tau", "segments"]),
    (vsplan.calibrate_camera, ["measurements", "model", "camera"]),
    (vsplan.probability_map, ["model", "q_start", "box", "targets", "candidates", "seed", "alpha", "beta",
                              "scheduler"]),
    (vsplan.optimize, ["model", "q_traj", "box", "alpha", "beta", "seed", "max_evaluations"]),
    (vsplan.ReplanningController, ["model", "q_start", "box", "period", "candidates", "alpha", "beta", "seed"]),
    (vsplan.arm.MujocoArm, ["scenario", "seed"]),
    (vsplan.execute, ["arm", "controller"]),
    (vsplan.scenario.load, ["path"]),
    (vsplan.api.tracker_settings, ["sc"]),
])
def test_what_api_md_shows_positionally_stays_positional(fn, leading):
    assert _positional(fn) == leading


def test_the_readme_names_are_exported():
    for name in ("run_replan", "run_calibrate", "StopToken", "WatchdogTripped", "tracker_settings", "Controller",
                 "run_experiment", "PbvsController", "ReplanningController", "optimize", "Optimized"):
        assert name in vsplan.__all__ and hasattr(vsplan, name), name
    assert callable(vsplan.api.tracker_settings) and vsplan.experiment.PbvsController is vsplan.PbvsController


def test_no_module_is_shadowed_by_a_function():
    import importlib
    import pkgutil

    for info in pkgutil.iter_modules(vsplan.__path__):
        attr = getattr(vsplan, info.name, None)
        if attr is not None:
            assert isinstance(attr, types.ModuleType), f"vsplan.{info.name} is a {type(attr).__name__}, not the module"
            assert attr is importlib.import_module(f"vsplan.{info.name}")
    assert callable(vsplan.optimize) and vsplan.optimization.optimize is vsplan.optimize
