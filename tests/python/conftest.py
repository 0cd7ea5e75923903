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
