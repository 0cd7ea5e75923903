"""Fixtures shared by the Python tests."""

from __future__ import annotations

import numpy as np
import pytest

import vsplan


@pytest.fixture(scope="module")
def scene():
    """The shipped paper scenario, its model, and the straight trajectory start -> goal at the
    scenario's speed limits (60 deg/s^2): (scenario, model, q_traj)."""
    sc = vsplan.scenario.load_default()
    model = sc.model()
    q = vsplan.time_parameterize(np.vstack([sc.q_start, sc.q_goal]), sc.tau, sc.max_joint_speed,
                                 np.full(6, np.radians(60.0)))
    return sc, model, q


@pytest.fixture(scope="session")
def c_lib():
    """The INSTALLED libvsplan.so through ctypes, with the scenario-reading calls declared
    (skipped only when VSPLAN_DEV_TREE=1, a development tree without the installed SDK)."""
    import ctypes
    import os
    from pathlib import Path

    path = Path(vsplan.__file__).resolve().parent / "lib" / "libvsplan.so"
    if not path.is_file():
        if os.environ.get("VSPLAN_DEV_TREE") == "1":
            pytest.skip("VSPLAN_DEV_TREE=1: no installed libvsplan.so next to the package")
        pytest.fail(f"the installed package has no C library at {path}")
    L = ctypes.CDLL(str(path))
    L.vsplan_last_error.restype = ctypes.c_char_p
    L.vsplan_controller_create.restype = ctypes.c_void_p
    L.vsplan_controller_create.argtypes = [ctypes.c_char_p, ctypes.c_char_p]
    L.vsplan_controller_destroy.argtypes = [ctypes.c_void_p]
    L.vsplan_scenario_keys.restype = ctypes.c_char_p
    return L


def c_create(lib, scenario, trajectory=None) -> tuple[bool, str]:
    """vsplan_controller_create through ctypes: (accepted, the error message)."""
    c = lib.vsplan_controller_create(str(scenario).encode(), None if trajectory is None else str(trajectory).encode())
    if c:
        lib.vsplan_controller_destroy(c)
        return True, ""
    return False, lib.vsplan_last_error().decode()
