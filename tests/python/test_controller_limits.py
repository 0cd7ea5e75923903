"""No online controller without limits (issue 26): CaptureController, ReplanningController and
PbvsController refuse to start without a joint speed or acceleration limit unless unlimited=True;
with the scenario's limits a trajectory that jumps a joint 40 deg in one period is refused, as by
vsplan evaluate and the C interface."""

from __future__ import annotations

import numpy as np
import pytest

import vsplan


@pytest.fixture(scope="module")
def setup():
    sc = vsplan.scenario.load_default()
    model = sc.model()
    plan = vsplan.plan(model, sc.q_start, sc.box(), candidates=1, seed=1, alpha=sc.alpha, beta=sc.beta, check_runs=0)
    return sc, model, np.asarray(plan.best_trajectory)


def test_a_capture_controller_needs_limits(setup):
    sc, model, q = setup
    with pytest.raises(ValueError, match=r"settings: no joint speed or acceleration limit.*unlimited=True"):
        vsplan.CaptureController(model, q, alpha=sc.alpha, beta=sc.beta)
    with pytest.raises(ValueError, match=r"no joint speed or acceleration limit"):
        vsplan.CaptureController(model, q, settings=vsplan.TrackerSettings(alpha=sc.alpha, beta=sc.beta))
    assert not vsplan.CaptureController(model, q, alpha=sc.alpha, beta=sc.beta, unlimited=True).done
    assert not vsplan.CaptureController(model, q, settings=sc.tracker_settings()).done
    assert not vsplan.CaptureController(model, q, max_joint_speed=sc.motion_limits()[0]).done


def test_a_jump_of_one_joint_is_refused_with_the_scenario_limits(setup):
    sc, model, q = setup
    bad = q.copy()
    k = len(q) // 2
    bad[k:, 2] += np.radians(40.0)
    with pytest.raises(ValueError, match=r"row|joint 3"):
        vsplan.CaptureController(model, bad, settings=sc.tracker_settings())
    with pytest.raises(ValueError, match=r"no joint speed or acceleration limit"):
        vsplan.CaptureController(model, bad, alpha=sc.alpha, beta=sc.beta)


def test_pbvs_and_replanning_controllers_need_limits(setup):
    sc, model, q = setup
    from vsplan.arm import SimulatedArm

    arm = SimulatedArm(model)
    with pytest.raises(ValueError, match=r"max_joint_speed: none given.*unlimited=True"):
        vsplan.PbvsController(model, arm, sc.q_start)
    vsplan.PbvsController(model, arm, sc.q_start, max_joint_speed=sc.motion_limits()[0])
    vsplan.PbvsController(model, arm, sc.q_start, unlimited=True)
    with pytest.raises(ValueError, match=r"settings: no joint speed or acceleration limit"):
        vsplan.ReplanningController(model, sc.q_start, sc.box(), candidates=1, alpha=sc.alpha, beta=sc.beta)
    rc = vsplan.ReplanningController(model, sc.q_start, sc.box(), candidates=1, alpha=sc.alpha, beta=sc.beta,
                                     settings=sc.tracker_settings())
    assert rc.settings.max_joint_speed is not None
