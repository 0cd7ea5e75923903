"""vsplan.execute under faults: every kind of bad camera frame counts for the watchdog, the
command stays within the speed and acceleration limits whatever the camera does, and the
log and the first error survive a failing arm."""

from __future__ import annotations

import numpy as np
import pytest

import vsplan
from vsplan.arm import Arm, SimulatedArm

FAULTS = ("nan", "short", "long", "outlier", "frozen", "dropped", "garbage", "inf", "matrix")


class FaultyCamera(Arm):
    """A SimulatedArm whose camera frames are replaced by a fault in the periods `bad(k)`."""

    def __init__(self, model, seed, fault, bad):
        self.sim = SimulatedArm(model, seed=seed)
        self.fault, self.bad = fault, bad
        self.k = 0
        self.last = None
        self.sent: list[np.ndarray] = []

    period = property(lambda self: self.sim.period)

    def prepare(self, q_start):
        self.sim.prepare(q_start)

    def joint_positions(self):
        return self.sim.joint_positions()

    def target_measurement(self):
        z = self.sim.target_measurement()
        k, self.k = self.k, self.k + 1
        if not self.bad(k) or z is None:
            self.last = z
            return z
        f = self.fault
        if f == "nan":
            return np.full(6, np.nan)
        if f == "inf":
            return np.where(np.arange(6) == 2, np.inf, z)
        if f == "short":
            return z[:5]
        if f == "long":
            return np.concatenate([z, [0.0]])
        if f == "matrix":
            return np.tile(z, (2, 1))
        if f == "outlier":
            return z + 0.3
        if f == "frozen":
            return self.last if self.last is not None else z
        if f == "dropped":
            return None
        if f == "garbage":
            return "frame"
        raise AssertionError(f)

    def command_joint_velocities(self, qd):
        self.sent.append(np.array(qd, dtype=float))
        self.sim.command_joint_velocities(qd)

    def stop(self):
        self.sim.stop()


def limited_controller(sc, model, q):
    return vsplan.CaptureController(model, q, alpha=sc.alpha, beta=sc.beta, max_joint_speed=sc.max_joint_speed,
                                    max_joint_accel=sc.max_joint_accel)


def assert_within_limits(sc, model, sent):
    u = np.array(sent)
    assert np.all(np.abs(u) <= sc.max_joint_speed * (1 + 1e-12)), np.abs(u).max(axis=0)
    du = np.diff(np.vstack([np.zeros(6), u]), axis=0)
    assert np.all(np.abs(du) <= sc.max_joint_accel * model.tau * (1 + 1e-9) + 1e-15)


@pytest.mark.parametrize("fault", FAULTS)
def test_a_camera_faulty_every_period_trips_the_watchdog(scene, fault):
    sc, model, q = scene
    arm = FaultyCamera(model, 3, fault, lambda k: k >= 1)   # frame 0 good (frozen needs one)
    c = limited_controller(sc, model, q)
    log = vsplan.execute(arm, c, max_stale=5)
    assert log.stop_reason == "watchdog: 5 stale measurements in a row", (fault, log.events)
    assert not log.done and log.periods == 6 and log.stale[1:].all() and not log.stale[0]
    assert log.valid_measurements == 1
    assert [e[0] for e in log.events if e[1] == "stale"] == [1, 2, 3, 4, 5]
    assert_within_limits(sc, model, arm.sent)
    with pytest.raises(vsplan.execution.WatchdogTripped):
        vsplan.execute(FaultyCamera(model, 3, fault, lambda k: k >= 1), limited_controller(sc, model, q),
                       raise_on_watchdog=True)


@pytest.mark.parametrize("fault", FAULTS)
def test_too_few_valid_measurements_is_reported(scene, fault):
    sc, model, q = scene
    # Two bad frames in three: never 5 in a row, but a third of the capture measured.
    arm = FaultyCamera(model, 4, fault, lambda k: k % 3 != 0)
    log = vsplan.execute(arm, limited_controller(sc, model, q), max_stale=5)
    n = log.periods
    assert log.done and n == q.shape[0] - 1
    assert log.valid_measurements == (n + 2) // 3
    assert log.stop_reason.startswith(f"watchdog: only {log.valid_measurements} of {n} periods had a usable "
                                      "measurement"), log.stop_reason
    assert_within_limits(sc, model, arm.sent)
    # With a lower bar the same capture is fine.
    arm = FaultyCamera(model, 4, fault, lambda k: k % 3 != 0)
    assert vsplan.execute(arm, limited_controller(sc, model, q), min_valid_fraction=0.3).stop_reason == "done"


def test_commands_stay_within_the_limits_under_random_faults(scene):
    """Seeded sweep: each period the camera is fine or shows one of the faults at random; the
    command never exceeds the speed limit nor changes faster than the acceleration limit."""
    sc, model, q = scene
    rng = np.random.default_rng(7)
    for trial in range(12):
        pattern = rng.random(400) < rng.uniform(0.05, 0.6)
        fault = FAULTS[trial % len(FAULTS)]
        arm = FaultyCamera(model, 100 + trial, fault, lambda k, p=pattern: bool(p[k]))
        log = vsplan.execute(arm, limited_controller(sc, model, q), max_stale=4)
        assert arm.sent, fault
        assert_within_limits(sc, model, arm.sent)
        assert log.periods == len(arm.sent)


def test_joint_positions_of_the_wrong_length_fail_at_once(scene, tmp_path):
    sc, model, q = scene

    class Arm5(SimulatedArm):
        def joint_positions(self):
            return super().joint_positions()[:5]

    arm = Arm5(model, seed=0)
    with pytest.raises(ValueError, match=r"arm.joint_positions\(\): expected 6 joint positions") as info:
        vsplan.execute(arm, vsplan.CaptureController(model, q, unlimited=True), log_path=tmp_path / "run.csv")
    assert arm.commands == 0 and arm.stopped
    assert info.value.execution_log.periods == 0
    assert (tmp_path / "run.csv").exists()

    class NanArm(SimulatedArm):
        def joint_positions(self):
            q = super().joint_positions()
            if self.commands == 3:
                q[1] = np.nan
            return q

    arm = NanArm(model, seed=0)
    with pytest.raises(ValueError, match="finite joint positions") as info:
        vsplan.execute(arm, vsplan.CaptureController(model, q, unlimited=True))
    assert arm.commands == 3 and info.value.execution_log.periods == 3


def test_log_path_is_checked_before_the_first_command(scene, tmp_path):
    sc, model, q = scene
    for bad, err in ((tmp_path / "missing" / "run.csv", FileNotFoundError), (tmp_path, IsADirectoryError)):
        arm = SimulatedArm(model, seed=0)
        with pytest.raises(err, match="log_path"):
            vsplan.execute(arm, vsplan.CaptureController(model, q, unlimited=True), log_path=bad)
        assert arm.commands == 0
    (tmp_path / "file").write_text("x")
    arm = SimulatedArm(model, seed=0)
    with pytest.raises(FileNotFoundError, match="not a folder"):
        vsplan.execute(arm, vsplan.CaptureController(model, q, unlimited=True), log_path=tmp_path / "file" / "run.csv")
    with pytest.raises(ValueError, match="min_valid_fraction"):
        vsplan.execute(arm, vsplan.CaptureController(model, q, unlimited=True), min_valid_fraction=1.5)
    with pytest.raises(ValueError, match="start_tolerance"):
        vsplan.execute(arm, vsplan.CaptureController(model, q, unlimited=True), start_tolerance=-1.0)
    assert arm.commands == 0


def test_the_first_error_is_kept_when_stop_fails_too(scene, tmp_path):
    sc, model, q = scene

    class Broken(SimulatedArm):
        def command_joint_velocities(self, qd):
            if self.commands == 4:
                raise RuntimeError("driver fault")
            super().command_joint_velocities(qd)

        def stop(self):
            super().stop()
            raise OSError("stop failed: bus down")

    arm = Broken(model, seed=1)
    with pytest.raises(RuntimeError, match="driver fault") as info:
        vsplan.execute(arm, vsplan.CaptureController(model, q, unlimited=True), log_path=tmp_path / "run.csv")
    err = info.value
    assert isinstance(err.stop_error, OSError)
    assert any("stop failed" in n for n in getattr(err, "__notes__", ["stop failed"]))
    log = err.execution_log
    assert log.periods == 4 and "driver fault" in log.error
    assert any(e[1] == "stop_failed" for e in log.events)
    text = (tmp_path / "run.csv").read_text()
    assert "# stop_reason: exception: RuntimeError: driver fault" in text and "# error: RuntimeError" in text

    # Only stop() fails: that is the error, with the log.
    class BadStop(SimulatedArm):
        def stop(self):
            raise OSError("stop failed")

    with pytest.raises(OSError, match="stop failed") as info:
        vsplan.execute(BadStop(model, seed=1), vsplan.CaptureController(model, q, unlimited=True))
    assert info.value.execution_log.done


def test_a_non_finite_command_is_never_sent(scene):
    sc, model, q = scene

    class Controller(vsplan.CaptureController):
        def step(self, z):
            u = super().step(z)
            return u if self.t < 3 else u * np.nan

    arm = SimulatedArm(model, seed=0)
    with pytest.raises(RuntimeError, match="finite"):
        vsplan.execute(arm, Controller(model, q, unlimited=True))
    assert arm.commands == 2 and arm.stopped
