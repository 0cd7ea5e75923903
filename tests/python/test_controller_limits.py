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


DATA = __import__("pathlib").Path(__file__).resolve().parents[1] / "data"


def urdf_scene(xml_text=None):
    """A capture on the industrial arm of tests/data (its URDF gives velocity="4.36" and similar
    on every joint), or on a copy of that URDF edited by the caller."""
    path = DATA / "arm6_industrial.urdf"
    if xml_text is None:
        robot = vsplan.Robot.from_urdf(str(path), "base_link", "tool0")
    else:
        robot = vsplan.Robot.from_urdf_string(xml_text, "base_link", "tool0")
    q_goal = np.array([0.2, -0.4, 0.6, 0.1, 0.5, 0.3])
    q_start = q_goal + np.array([0.1, -0.08, 0.1, 0.05, -0.1, 0.1])
    hand_eye = np.eye(4)
    hand_eye[:3, 3] = [0.0, 0.05, -0.15]   # 15 cm behind and 5 cm beside the tool, as in the paper
    cam = vsplan.EyeInHandCamera(hand_eye, vsplan.CameraNoise())
    model = vsplan.Model(robot, cam, robot.fk(q_goal), np.radians([0.02] * 6), 0.05)
    s = np.linspace(0.0, 1.0, 21)[:, None]
    return model, (1 - s) * q_start + s * q_goal


def test_the_robot_description_gives_the_limits():
    import re

    model, q = urdf_scene()
    text = (DATA / "arm6_industrial.urdf").read_text()
    expected = [float(v) for v in re.findall(r'<limit [^>]*velocity="([^"]+)"', text)]
    assert len(expected) == 6
    np.testing.assert_allclose(model.robot.joint_speed_limits, expected)
    assert vsplan.models.load("puma560").joint_speed_limits is None   # DH: no description of speeds
    # No settings: the URDF's limits are the controller's; a jump of 40 deg in one period of
    # 0.05 s (14 rad/s, over every joint's limit) is refused, as with the scenario's limits.
    assert not vsplan.CaptureController(model, q).done
    bad = q.copy()
    bad[10:, 2] -= np.radians(40.0)
    with pytest.raises(ValueError, match=r"row 10, joint 3: .*speed"):
        vsplan.CaptureController(model, bad)
    assert not vsplan.CaptureController(model, bad, unlimited=True).done   # the explicit opt-out
    from vsplan.arm import SimulatedArm

    pc = vsplan.PbvsController(model, SimulatedArm(model), q[0])
    np.testing.assert_allclose(pc._law_args["max_joint_speed"], expected)
    rc = vsplan.ReplanningController(model, q[0], vsplan.ToleranceBox(np.asarray(model.target)[:3, 3], [0.01] * 3), candidates=1)
    np.testing.assert_allclose(rc.settings.max_joint_speed, expected)


def test_a_joint_without_a_speed_leaves_the_robot_without_limits():
    # velocity="0" is what URDF writers put for "not given": the robot then has no speed limits
    # (not limits on five joints and none on the sixth), and the controller refuses to start.
    text = (DATA / "arm6_industrial.urdf").read_text()
    first = text.index('velocity="')
    end = text.index('"', first + len('velocity="'))
    model, q = urdf_scene(text[:first] + 'velocity="0' + text[end:])
    assert model.robot.joint_speed_limits is None
    with pytest.raises(ValueError, match=r"robot description gives none"):
        vsplan.CaptureController(model, q)
    with pytest.raises(ValueError, match=r"velocity >= 0"):
        vsplan.Robot.from_urdf_string(text[:first] + 'velocity="-1' + text[end:], "base_link", "tool0")
