"""One closed loop (docs/method.md s.14): the Monte Carlo runs the tracker that ships.

``vsplan.simulate`` with the gate, the speed and acceleration limits and the abort active is,
run by run, ``vsplan.execute(SimulatedArm(model, seed, run=r), CaptureController(...))``: the
same plant, the same step, the same numbers. And both agree with LQG-MP's prediction.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import vsplan
from vsplan.arm import SimulatedArm


def _ur5_scene():
    """A scene unlike the shipped one: the UR5, a camera ahead of and above the flange, a
    target reached by a curved time-parameterised path."""
    robot = vsplan.models.load("ur5")
    q_goal = np.radians([20.0, -100.0, 95.0, -85.0, -90.0, 10.0])
    q_start = q_goal + np.radians([6.0, -4.0, 5.0, 3.0, -2.0, 4.0])
    q_mid = 0.5 * (q_goal + q_start) + np.radians([2.0, 1.0, -1.0, 0.0, 1.0, 0.0])
    hand_eye = np.eye(4)
    hand_eye[:3, 3] = (0.03, -0.02, -0.10)
    cam = vsplan.EyeInHandCamera(hand_eye, vsplan.CameraNoise(k_xy=0.004, k_z=0.006))
    sigma = np.radians([0.02, 0.03, 0.03, 0.02, 0.02, 0.02])
    target = robot.fk(q_goal)
    model = vsplan.Model(robot, cam, target, sigma, 0.04)
    speed, accel = np.radians(25.0), np.radians(70.0)
    q = vsplan.time_parameterize(np.vstack([q_start, q_mid, q_goal]), 0.04, speed, accel)
    box = vsplan.ToleranceBox(target[:3, 3], np.full(3, 0.002))
    settings = vsplan.TrackerSettings(max_joint_speed=speed * 1.5, max_joint_accel=accel * 1.5,
                                      gate_probability=0.999, abort_deviation=0.05)
    return model, q, box, settings


@pytest.fixture(scope="module")
def ur5():
    return _ur5_scene()


def test_simulate_is_the_controller_on_the_simulated_arm_run_by_run(ur5):
    model, q, box, settings = ur5
    runs, seed = 400, 17
    sim = vsplan.simulate(model, q, box, runs, seed=seed, settings=settings, threads=2)
    assert sim.runs == runs and sim.diverged == 0
    lo, hi = box.center - box.half_width, box.center + box.half_width
    hits = 0
    for r in range(runs):
        arm = SimulatedArm(model, seed=seed, run=r)
        controller = vsplan.CaptureController(model, q, settings=settings)
        log = vsplan.execute(arm, controller)
        p = arm.tool_position()
        # The same plant and the same step: the same number, to the last bit.
        assert np.array_equal(p, np.asarray(sim.final_positions[r])), r
        assert bool(sim.aborted_runs[r]) == controller.aborted
        assert int(sim.steps_run[r]) == log.periods
        hits += bool(np.all((p >= lo) & (p <= hi))) and not controller.aborted
    assert hits == sim.successes


def test_the_limits_and_the_gate_are_active_in_the_monte_carlo(ur5):
    model, q, box, settings = ur5
    # An acceleration limit below what the trajectory itself needs clips the commands and changes
    # the outcome (check_limits=False: such a trajectory is refused otherwise).
    tight = settings.replace(max_joint_accel=np.radians(60.0), check_limits=False)
    free = settings.replace(max_joint_speed=None, max_joint_accel=None)
    a = vsplan.simulate(model, q, box, 200, seed=3, settings=tight, keep_runs=True)
    b = vsplan.simulate(model, q, box, 200, seed=3, settings=free, keep_runs=True)
    assert not np.array_equal(np.asarray(a.final_positions), np.asarray(b.final_positions))
    # A controller with the tight settings, stepped on run 0, reports clipped commands.
    c = vsplan.CaptureController(model, q, settings=tight)
    vsplan.execute(SimulatedArm(model, seed=3, run=0), c)
    assert c.limited > 0
    # An abort bound below the drift aborts runs; they count as failures.
    twitchy = settings.replace(abort_deviation=1e-4)
    s = vsplan.simulate(model, q, box, 100, seed=3, settings=twitchy)
    assert s.aborted > 0 and s.successes <= s.runs - s.aborted


def test_the_prediction_agrees_with_the_shipping_loop(ur5):
    """LQG-MP's exact probability against 2x10^4 runs of the tracker with its gate and limits:
    within max(1 point, 3 standard errors) (docs/method.md s.15)."""
    model, q, box, settings = ur5
    belief = vsplan.propagate(model, q)
    p = vsplan.success_probability(np.asarray(belief.ee_mean[-1]), np.asarray(belief.ee_cov[-1]), box,
                                   method="exact")
    runs = 20000
    sim = vsplan.simulate(model, belief, box, runs, seed=8, settings=settings, keep_runs=False)
    se = math.sqrt(p * (1 - p) / runs)
    assert 0.2 < p < 0.98, p
    assert abs(sim.success_rate - p) <= max(0.01, 3 * se), (sim.success_rate, p)


def test_a_belief_reuses_its_gains_and_gives_the_same_numbers(ur5):
    model, q, box, settings = ur5
    belief = vsplan.propagate(model, q)
    a = vsplan.simulate(model, belief, box, 50, seed=2, settings=settings)
    b = vsplan.simulate(model, q, box, 50, seed=2, settings=settings)
    assert np.array_equal(np.asarray(a.final_positions), np.asarray(b.final_positions))
    c = vsplan.CaptureController(model, belief, settings=settings)
    assert c.steps == q.shape[0] - 1
    with pytest.raises(ValueError, match="alpha"):
        vsplan.simulate(model, belief, box, 10, alpha=2.0)


def test_abort_ramps_down_within_the_acceleration_limit_on_the_arm(ur5):
    model, q, box, settings = ur5
    s = settings.replace(abort_deviation=1e-4)
    c = vsplan.CaptureController(model, q, settings=s)
    log = vsplan.execute(SimulatedArm(model, seed=1, run=0), c)
    assert log.aborted and c.finished
    u = np.vstack([np.zeros(6), log.u])
    assert np.all(np.abs(np.diff(u, axis=0)) <= np.asarray(c.settings.max_joint_accel) * model.tau * (1 + 1e-12))
    assert np.all(log.u[-1] == 0)


def test_tracker_settings_bad_input():
    with pytest.raises(ValueError, match="gate_probability"):
        vsplan.TrackerSettings(gate_probability=1.5)
    with pytest.raises(ValueError, match="not a tracker setting"):
        vsplan.TrackerSettings(max_speed=1.0)
    s = vsplan.TrackerSettings(alpha=2.0)
    assert s.alpha == 2.0 and s.beta == 1.0 and s.check_limits
    with pytest.raises(ValueError, match="alpha"):
        s.replace(alpha=-1.0).validate(6)
