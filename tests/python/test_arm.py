"""vsplan.arm and vsplan.execute: the simulated arm, the watchdog, stops, the CSV log, and
the success rate of executed captures against the LQG-MP prediction."""

from __future__ import annotations

import math

import numpy as np
import pytest

import vsplan
from vsplan.arm import Arm, SimulatedArm


class FakeArm(Arm):
    """A noise-free arm whose camera goes stale (None or a frozen frame) from a given period,
    and whose commands can take longer than the period."""

    def __init__(self, model, q0, stale_from=10**9, frozen=False, command_delay=0.0, clock=None, fail_at=None):
        self.model, self.q = model, np.array(q0, dtype=float)
        self.k = 0
        self.stale_from, self.frozen = stale_from, frozen
        self.command_delay, self.clock = command_delay, clock
        self.fail_at = fail_at
        self.stops = 0
        self.last = None

    @property
    def period(self):
        return self.model.tau

    def joint_positions(self):
        return self.q.copy()

    def target_measurement(self):
        k = self.k
        if k >= self.stale_from:
            return None if not self.frozen else self.last
        self.last = np.asarray(self.model.camera.measure(self.model.robot, self.q, self.model.target))
        return self.last

    def command_joint_velocities(self, qd):
        if self.fail_at is not None and self.k == self.fail_at:
            raise RuntimeError("driver fault")
        if self.command_delay:
            self.clock.now += self.command_delay
        self.q = self.q + self.model.tau * np.asarray(qd)
        self.k += 1

    def stop(self):
        self.stops += 1


class FakeClock:
    def __init__(self):
        self.now = 0.0
        self.slept = []

    def __call__(self):
        return self.now

    def sleep(self, s):
        self.slept.append(s)
        self.now += s


def test_simulated_arm_is_the_monte_carlo_model(scene):
    sc, model, q = scene
    arm = SimulatedArm(model, seed=4, measurement_noise=False, motion_noise=False, q0=q[0])
    np.testing.assert_array_equal(arm.joint_positions(), q[0])
    z = arm.target_measurement()
    np.testing.assert_allclose(z, model.camera.measure(model.robot, q[0], model.target), atol=0)
    arm.command_joint_velocities(np.full(6, 0.1))
    np.testing.assert_allclose(arm.joint_positions(), q[0] + model.tau * 0.1, atol=1e-15)
    # Motion noise: one period's error has std sigma_j per joint.
    noisy = SimulatedArm(model, seed=5, q0=q[0], measurement_noise=False)
    steps = np.empty((4000, 6))
    for i in range(4000):
        before = noisy.joint_positions()
        noisy.command_joint_velocities(np.zeros(6))
        steps[i] = noisy.joint_positions() - before
    sig = np.asarray(model.joint_noise_std)
    np.testing.assert_allclose(steps.std(axis=0) / sig, 1.0, atol=5 * math.sqrt(0.5 / 4000))
    # Measurement noise: std sqrt(diag N(x)).
    cam = SimulatedArm(model, seed=6, q0=q[0], motion_noise=False)
    zs = np.array([cam.target_measurement() for _ in range(4000)])
    N = np.asarray(model.camera.noise_cov(model.robot, q[0], model.target))
    np.testing.assert_allclose(zs.std(axis=0) / np.sqrt(np.diag(N)), 1.0, atol=5 * math.sqrt(0.5 / 4000))


def test_simulated_arm_faults_and_bad_input(scene):
    sc, model, q = scene
    arm = SimulatedArm(model, seed=0, q0=q[0], dropout_steps=[1], outlier_steps=[2], stale_from=4)
    frames = [arm.target_measurement() for _ in range(6)]
    assert frames[1] is None
    assert np.max(np.abs(frames[2] - frames[0])) > 0.1
    np.testing.assert_array_equal(frames[4], frames[3])
    np.testing.assert_array_equal(frames[5], frames[3])
    assert [k for k, _ in arm.faults] == [1, 2, 4, 5]
    with pytest.raises(ValueError, match="qd"):
        arm.command_joint_velocities(np.zeros(5))
    with pytest.raises(ValueError, match="dropout_rate"):
        SimulatedArm(model, dropout_rate=2.0)
    with pytest.raises(ValueError, match="model"):
        SimulatedArm("ur5")
    with pytest.raises(RuntimeError, match="prepare"):
        SimulatedArm(model).joint_positions()


def test_execute_reaches_the_goal_and_logs(scene, tmp_path):
    sc, model, q = scene
    c = vsplan.CaptureController(model, q, unlimited=True)
    arm = SimulatedArm(model, seed=2, dropout_steps=[3, 4], outlier_steps=[7])
    log = vsplan.execute(arm, c, log_path=tmp_path / "run.csv")
    l = q.shape[0] - 1
    assert log.stop_reason == "done" and log.done and arm.stopped
    assert log.periods == l and log.q.shape == (l, 6) and log.u.shape == (l, 6) and log.z.shape == (l, 6)
    assert log.states.shape == (l + 1, 6)
    assert np.all(np.isnan(log.z[3])) and log.stale[3] and log.stale[4]
    # The outlier was rejected by the gate: that period had no usable measurement either.
    assert log.rejected == 1 and any(e[:2] == (7, "rejected") for e in log.events) and log.stale[7]
    assert log.valid_measurements == l - 3
    assert repr(log) == (f"ExecutionLog(periods={l}, stop_reason='done', done=True, aborted=False, "
                         f"rejected=1, events={len(log.events)}, valid_measurements={l - 3}, error=None)")
    assert np.linalg.norm(arm.tool_position() - sc.box_center) < 0.01
    cols = vsplan.ExecutionLog.read_csv(tmp_path / "run.csv")
    np.testing.assert_array_equal(cols["u3_rad_s"], log.u[:, 2])
    np.testing.assert_array_equal(cols["q6_rad"], log.q[:, 5])
    assert cols["stale"].sum() == 3
    with pytest.raises(FileExistsError):
        log.to_csv(tmp_path / "run.csv")
    log.to_csv(tmp_path / "run.csv", overwrite=True)
    with pytest.raises(FileExistsError):
        vsplan.execute(SimulatedArm(model), vsplan.CaptureController(model, q, unlimited=True), log_path=tmp_path / "run.csv")
    # A used controller is refused.
    with pytest.raises(ValueError, match="reset"):
        vsplan.execute(SimulatedArm(model), c)


def test_watchdog_stops_on_stale_measurements(scene):
    sc, model, q = scene
    for frozen in (False, True):
        arm = FakeArm(model, q[0], stale_from=6, frozen=frozen)
        c = vsplan.CaptureController(model, q, unlimited=True)
        log = vsplan.execute(arm, c, max_stale=4)
        assert log.stop_reason == "watchdog: 4 stale measurements in a row", frozen
        assert arm.stops == 1 and not log.done
        assert log.periods == 6 + 4
        assert [e[0] for e in log.events if e[1] == "stale"] == [6, 7, 8, 9]
        # Stale frames were not fed to the controller: it predicted.
        assert c.missing == 4 and c.rejected == 0
    # Fewer in a row than the limit: logged, not stopped.
    arm = FakeArm(model, q[0], stale_from=q.shape[0] - 3)
    log = vsplan.execute(arm, vsplan.CaptureController(model, q, unlimited=True), max_stale=5)
    assert log.stop_reason == "done" and log.stale.sum() == 2
    with pytest.raises(vsplan.execution.WatchdogTripped):
        vsplan.execute(FakeArm(model, q[0], stale_from=2), vsplan.CaptureController(model, q, unlimited=True), max_stale=2,
                       raise_on_watchdog=True)


def test_watchdog_missed_periods_in_realtime(scene):
    sc, model, q = scene
    clock = FakeClock()
    arm = FakeArm(model, q[0], command_delay=1.5 * model.tau, clock=clock)
    arm.command_delay = 0.0
    # On time: sleeps to each deadline.
    log = vsplan.execute(arm, vsplan.CaptureController(model, q, unlimited=True), realtime=True, clock=clock, sleep=clock.sleep)
    assert log.stop_reason == "done" and not log.missed.any()
    np.testing.assert_allclose(np.diff(log.time_s), model.tau, rtol=1e-9)
    # Overrunning: three missed periods in a row stop the arm.
    clock = FakeClock()
    arm = FakeArm(model, q[0], command_delay=1.5 * model.tau, clock=clock)
    log = vsplan.execute(arm, vsplan.CaptureController(model, q, unlimited=True), realtime=True, max_missed=3, clock=clock,
                         sleep=clock.sleep)
    assert log.stop_reason == "watchdog: 3 missed periods in a row"
    assert log.missed.sum() == 3 and arm.stops == 1


def test_exceptions_and_ctrl_c_stop_the_arm(scene):
    sc, model, q = scene
    arm = FakeArm(model, q[0], fail_at=5)
    with pytest.raises(RuntimeError, match="driver fault") as info:
        vsplan.execute(arm, vsplan.CaptureController(model, q, unlimited=True))
    assert arm.stops == 1
    assert info.value.execution_log.stop_reason.startswith("exception: RuntimeError")
    assert info.value.execution_log.periods == 5

    class Interrupting(FakeArm):
        def target_measurement(self):
            if self.k == 3:
                raise KeyboardInterrupt
            return super().target_measurement()

    arm = Interrupting(model, q[0])
    log = vsplan.execute(arm, vsplan.CaptureController(model, q, unlimited=True))
    assert log.stop_reason == "interrupted" and arm.stops == 1 and log.periods == 3


def test_execute_bad_input(scene):
    sc, model, q = scene
    c = vsplan.CaptureController(model, q, unlimited=True)
    with pytest.raises(ValueError, match="arm"):
        vsplan.execute(object(), c)
    with pytest.raises(ValueError, match="controller"):
        vsplan.execute(SimulatedArm(model), object())
    with pytest.raises(ValueError, match="max_stale"):
        vsplan.execute(SimulatedArm(model), c, max_stale=0)
    with pytest.raises(ValueError, match="start_tolerance"):
        vsplan.execute(FakeArm(model, q[0] + 0.1), c, start_tolerance=0.01)


def test_executed_captures_succeed_at_the_predicted_rate(scene):
    """150 executions through SimulatedArm + CaptureController: the success rate is within
    4 standard errors (+2 points) of LQG-MP's predicted probability (exact box integral)."""
    sc, model, q = scene
    box = vsplan._core.ToleranceBox(sc.box_center, sc.box_half_width)
    belief = vsplan.propagate(model, q)
    p = vsplan._core.success_probability(belief.ee_mean[-1], belief.ee_cov[-1], box, method="exact")
    runs, hits = 150, 0
    for seed in range(runs):
        arm = SimulatedArm(model, seed=1000 + seed)
        log = vsplan.execute(arm, vsplan.CaptureController(model, q, unlimited=True))
        assert log.done, log.stop_reason
        hits += bool(np.all(np.abs(arm.tool_position() - sc.box_center) <= sc.box_half_width))
    rate = hits / runs
    se = math.sqrt(p * (1 - p) / runs)
    assert 0.05 < p < 0.95     # the check has power only away from 0 and 1
    assert abs(rate - p) <= 4 * se + 0.02, (rate, p)
