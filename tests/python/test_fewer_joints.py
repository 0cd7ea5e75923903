"""Arms with fewer than 6 joints (a 5-joint SO-101-like arm): inverse kinematics reaches the
position and as much of the orientation as the arm allows, and says what it could not; the
camera's 6-D measurement (H is 6 x 5), the plan, the LQG-MP prediction and the Monte Carlo."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import vsplan
from vsplan import Robot

DATA = Path(__file__).resolve().parents[1] / "data"


def rot(axis, angle):
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    T = np.eye(4)
    T[:3, :3] = np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K
    return T


def angle_between(R1, R2):
    return math.acos(max(-1.0, min(1.0, (np.trace(R1.T @ R2) - 1) / 2)))


@pytest.fixture(scope="module")
def arm():
    return Robot.from_urdf(str(DATA / "so101_like.urdf"), "base_link", "gripper_frame_link")


Q_GOAL = np.array([0.3, 0.5, 0.6, 0.5, 0.2])


def test_reachable_poses_are_reached_whole(arm):
    rng = np.random.default_rng(5)
    L = arm.joint_limits
    for k in range(10):
        T = arm.fk(rng.uniform(0.8 * L[:, 0], 0.8 * L[:, 1]))
        r = arm.ik(T, rng.uniform(L[:, 0], L[:, 1]), seed=k)
        assert r.success and r.position_reached and r.message == ""
        assert r.position_error < 1e-9 and r.orientation_error < 1e-7


@pytest.mark.parametrize("tilt", [0.05, 0.3, 1.0])
def test_an_unreachable_orientation_is_turned_to_as_far_as_the_arm_allows(arm, tilt):
    T0 = arm.fk(Q_GOAL)
    T = T0 @ rot([1, 2, 0.5], tilt)
    r = arm.ik(T, Q_GOAL, seed=1)
    assert r.position_reached and not r.success
    assert r.position_error < 1e-9
    np.testing.assert_allclose(arm.fk(r.q)[:3, 3], T[:3, 3], atol=1e-9)
    # No worse than the configuration the target was made from, inside the limits, and a
    # stationary point of the orientation error among the motions that keep the position and
    # move only the joints that are not at a limit.
    assert 1e-4 < r.orientation_error <= tilt + 1e-9
    assert r.orientation_error == pytest.approx(angle_between(arm.fk(r.q)[:3, :3], T[:3, :3]), abs=1e-9)
    L = arm.joint_limits
    assert np.all(r.q >= L[:, 0] - 1e-12) and np.all(r.q <= L[:, 1] + 1e-12)
    free = (r.q > L[:, 0] + 1e-6) & (r.q < L[:, 1] - 1e-6)
    J = arm.jacobian(r.q)[:, free]
    Jp, Jo = J[:3], J[3:]
    N = np.eye(J.shape[1]) - np.linalg.pinv(Jp) @ Jp
    # (a gradient of 1e-4 leaves at most ~1e-8 rad to gain)
    assert np.linalg.norm((Jo @ N).T @ r.orientation_residual) < 1e-4
    assert "the position is reached" in r.message and "a 5-joint arm cannot set all three rotations" in r.message
    assert "position_reached=True" in repr(r)


def test_an_unreachable_position_is_reported(arm):
    T = arm.fk(Q_GOAL)
    T[:3, 3] += [2.0, 0, 0]
    r = arm.ik(T, Q_GOAL, seed=0, max_restarts=5)
    assert not r.success and not r.position_reached
    assert r.position_error > 1.0
    assert r.message.startswith("the position is not reached")


def test_the_camera_measurement_jacobian_is_6_by_5(arm):
    cam = vsplan.EyeInHandCamera(np.array([[1, 0, 0, 0], [0, 1, 0, 0.03], [0, 0, 1, -0.05], [0, 0, 0, 1.0]]))
    target = arm.fk(Q_GOAL) @ rot([0, 0, 1], 0.2)
    q = Q_GOAL + 0.05
    H = cam.measurement_jacobian(arm, q, target)
    assert H.shape == (6, 5)
    h = 1e-6
    fd = np.column_stack([(cam.measure(arm, q + h * e, target) - cam.measure(arm, q - h * e, target)) / (2 * h)
                          for e in np.eye(5)])
    np.testing.assert_allclose(H, fd, atol=1e-6)
    assert cam.noise_cov(arm, q, target).shape == (6, 6)


@pytest.fixture(scope="module")
def capture(arm):
    """A capture whose target orientation the arm cannot take (tilted 0.3 rad off every
    configuration's): planned from IK of the capture pose, predicted, and simulated."""
    target = arm.fk(Q_GOAL) @ rot([1, -1, 0.3], 0.3)
    cam = vsplan.EyeInHandCamera(np.array([[1, 0, 0, 0], [0, 1, 0, 0.03], [0, 0, 1, -0.05], [0, 0, 0, 1.0]]))
    model = vsplan.Model(arm, cam, target, np.radians([0.05, 0.08, 0.08, 0.05, 0.05]), 0.05)
    q_start = Q_GOAL + np.radians([6.0, -5.0, 4.0, 5.0, -4.0])
    guess = vsplan.ToleranceBox(target[:3, 3], [0.002, 0.002, 0.002])
    plan = vsplan.plan(model, q_start, guess, candidates=3, seed=4, beta=0.01)
    return dict(target=target, model=model, q_start=q_start, plan=plan)


def test_a_5_joint_arm_plans_a_capture(arm, capture):
    plan, target = capture["plan"], capture["target"]
    traj = plan.best_trajectory
    assert traj.shape[1] == 5
    np.testing.assert_allclose(traj[0], capture["q_start"], atol=1e-12)
    T_end = arm.fk(traj[-1])
    np.testing.assert_allclose(T_end[:3, 3], target[:3, 3], atol=1e-7)
    ik = arm.ik(target, Q_GOAL, seed=1)
    assert 0 < plan.goal_orientation_error <= ik.orientation_error + 1e-3
    assert plan.goal_orientation_error == pytest.approx(angle_between(T_end[:3, :3], target[:3, :3]), abs=1e-6)


def test_a_5_joint_prediction_agrees_with_its_monte_carlo(capture):
    model, traj = capture["model"], capture["plan"].best_trajectory
    belief = vsplan.propagate(model, traj, beta=0.01)
    assert belief.state_cov.shape == (len(traj), 5, 5)
    assert belief.H[-1].shape == (6, 5) and belief.K[-1].shape == (5, 6)
    mean, cov = belief.ee_mean[-1], belief.ee_cov[-1]
    # A box of about one standard deviation a side, so that the rate is near the middle.
    box = vsplan.ToleranceBox(capture["target"][:3, 3], 1.2 * np.sqrt(np.diag(cov)))
    p = vsplan.success_probability(mean, cov, box, method="exact")
    assert 0.2 < p < 0.9
    runs = 2000
    sim = vsplan.simulate(model, traj, box, runs, seed=7, beta=0.01)
    assert sim.diverged == 0
    se = math.sqrt(p * (1 - p) / runs)
    assert abs(sim.success_rate - p) < 3.5 * se + 0.005
    np.testing.assert_allclose(np.diag(sim.final_cov), np.diag(cov), rtol=0.12)
