"""Time parameterisation against a plain NumPy re-implementation of the rest-to-rest
trapezoid and against the limits on the sampled rows."""

from __future__ import annotations

import math

import numpy as np
import pytest

import vsplan


def trapezoid_duration(path: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> float:
    """Sum over segments of the time-optimal rest-to-rest time, joints synchronised."""
    total = 0.0
    for a, b in zip(path[:-1], path[1:]):
        d = np.abs(b - a)
        if not d.any():
            continue
        moving = d > 0
        # Per joint: distance d at speed v, acceleration a; the slowest joint sets the time.
        times = []
        for dj, vj, aj in zip(d[moving], vmax[moving], amax[moving]):
            if vj * vj / aj >= dj:
                times.append(2.0 * math.sqrt(dj / aj))
            else:
                times.append(vj / aj + dj / vj)
        # A common path parameter: the joint with the smallest speed and acceleration
        # ratio governs; for a single governing joint both reductions agree.
        v = np.min(vmax[moving] / d[moving])
        acc = np.min(amax[moving] / d[moving])
        seg = 2.0 * math.sqrt(1.0 / acc) if v * v / acc >= 1.0 else v / acc + 1.0 / v
        assert seg >= max(times) - 1e-12
        total += seg
    return total


def test_duration_matches_numpy_reference():
    rng = np.random.default_rng(4)
    for _ in range(20):
        path = rng.uniform(-1, 1, size=(int(rng.integers(2, 6)), 6))
        vmax = rng.uniform(0.2, 1.0, 6)
        amax = rng.uniform(0.3, 2.0, 6)
        ref = trapezoid_duration(path, vmax, amax)
        assert vsplan.path_duration(path, vmax, amax) == pytest.approx(ref, rel=1e-12)


def test_rows_one_period_apart_within_limits():
    rng = np.random.default_rng(5)
    tau = 0.05
    for _ in range(20):
        path = rng.uniform(-1.5, 1.5, size=(4, 6))
        vmax = rng.uniform(0.2, 1.0, 6)
        amax = rng.uniform(0.3, 2.0, 6)
        q = vsplan.time_parameterize(path, tau, vmax, amax)
        T = vsplan.path_duration(path, vmax, amax)
        assert q.shape == (math.ceil(T / tau - 1e-9) + 1, 6)
        assert np.array_equal(q[0], path[0]) and np.array_equal(q[-1], path[-1])
        assert np.all(np.abs(np.diff(q, axis=0)) <= vmax * tau * (1 + 1e-12))
        assert np.all(np.abs(np.diff(q, 2, axis=0)) <= amax * tau**2 * (1 + 1e-9) + 1e-15)
        # u* from the engine equals the forward differences
        u = vsplan.nominal_controls(q, tau)
        assert np.allclose(u[:-1], np.diff(q, axis=0) / tau) and not u[-1].any()


def test_velocity_only_and_scalar_limits():
    path = np.array([[0.0, 0.0], [1.0, 0.5]])
    assert vsplan.path_duration(path, 0.5) == pytest.approx(2.0)
    q = vsplan.time_parameterize(path, 0.1, 0.5)
    assert q.shape == (21, 2)
    # constant speed: equally spaced rows on the segment
    assert np.allclose(np.diff(q, axis=0), [0.05, 0.025])


def test_resample_path_equal_arc_length():
    path = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 1.0]])
    r = vsplan.resample_path(path, 5)
    assert np.allclose(np.linalg.norm(np.diff(r, axis=0), axis=1), 1.0)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(path=np.zeros((2, 2)), tau=0.0, max_joint_speed=1.0), "tau"),
        (dict(path=np.zeros((2, 2)), tau=0.1, max_joint_speed=[1.0, 1.0, 1.0]), "max_joint_speed"),
        (dict(path=np.zeros((2, 2)), tau=0.1, max_joint_speed=-1.0), "max_joint_speed"),
        (dict(path=np.zeros((2, 2)), tau=0.1, max_joint_speed=1.0, max_joint_accel=0.0), "max_joint_accel"),
        (dict(path=np.array([[0.0, np.nan]]), tau=0.1, max_joint_speed=1.0), "path"),
        (dict(path=np.zeros(3), tau=0.1, max_joint_speed=1.0), "path"),
    ],
)
def test_bad_input(kwargs, word):
    with pytest.raises(ValueError, match=word):
        vsplan.time_parameterize(**kwargs)


# ---------------------------------------------------------------- the limit check of given trajectories


def bad_trajectories(sc, model, q):
    """The two faults of a given trajectory: a wrist row beyond its joint limit (+2 pi), and a
    last row that jumps far faster than the speed limit; with the row and joint each names."""
    lim = np.asarray(model.robot.joint_limits)
    beyond = q.copy()
    beyond[5, 4] += 2 * np.pi              # the same pose, but the joint cannot go there
    assert beyond[5, 4] > lim[4, 1]
    jump = np.vstack([q, q[-1]])
    jump[-1, 5] += np.radians(6600.0) * sc.tau
    jump[-1, 5] = min(jump[-1, 5], lim[5, 1] - 1e-3)   # fast, yet inside the joint limit
    return [(beyond, r"row 5, joint 5: position .* outside the joint limits"),
            (jump, rf"row {q.shape[0]}, joint 6: speed .* exceeds the limit max_joint_speed")]


def test_given_trajectories_outside_the_limits_are_refused_everywhere(scene):
    sc, model, q = scene
    box = vsplan.ToleranceBox(sc.box_center, sc.box_half_width)
    lim = dict(max_joint_speed=sc.max_joint_speed, max_joint_accel=sc.max_joint_accel)
    vsplan._core.check_trajectory_limits(model.robot, q, sc.tau, **lim)   # the planned kind passes
    for bad, msg in bad_trajectories(sc, model, q):
        with pytest.raises(ValueError, match=msg):
            vsplan._core.check_trajectory_limits(model.robot, bad, sc.tau, **lim)
        with pytest.raises(ValueError, match="q_traj: " + msg):
            vsplan.propagate(model, bad, **lim)
        with pytest.raises(ValueError, match="q_traj: " + msg):
            vsplan.simulate(model, bad, box, 3, **lim)
        with pytest.raises(ValueError, match="q_traj: " + msg):
            vsplan.CaptureController(model, bad, max_joint_speed=sc.max_joint_speed, max_joint_accel=sc.max_joint_accel)
        # The explicit opt-out, for analysis.
        vsplan.propagate(model, bad, check_limits=False, **lim)
        vsplan.CaptureController(model, bad, max_joint_speed=sc.max_joint_speed, check_limits=False)
    # Without a speed limit only the joint limits are known, and still checked.
    beyond = bad_trajectories(sc, model, q)[0][0]
    for call in (lambda: vsplan.propagate(model, beyond), lambda: vsplan.CaptureController(model, beyond),
                 lambda: vsplan.simulate(model, beyond, box, 2)):
        with pytest.raises(ValueError, match="outside the joint limits"):
            call()
    # Acceleration: a sudden reversal of joint 2 (the one that moves most) in the middle.
    rev = q.copy()
    k = q.shape[0] // 2
    rev[k:, 1] = 2 * rev[k - 1, 1] - rev[k:, 1]
    with pytest.raises(ValueError, match=rf"row {k - 1}, joint 2: acceleration .* max_joint_accel"):
        vsplan.propagate(model, rev, **lim)


def test_the_limit_check_from_the_command_line(scene, tmp_path):
    from vsplan import cli, report

    sc, model, q = scene
    for i, (bad, msg) in enumerate(bad_trajectories(sc, model, q)):
        path = report.write_trajectory(tmp_path / f"bad{i}.csv", bad, sc.tau)
        for cmd in (["evaluate", "--trajectory", str(path)], ["validate", "--trajectory", str(path), "--runs", "2"]):
            out = tmp_path / f"out{i}{cmd[0]}"
            assert cli.main([*cmd, "-q", "--output", str(out)]) == 2
            assert not out.exists()    # refused before any work
        assert cli.main(["evaluate", "--trajectory", str(path), "-q", "--output", str(tmp_path / f"ok{i}"),
                         "--no-limit-check"]) == 0


def test_bad_limits_of_the_check(scene):
    sc, model, q = scene
    with pytest.raises(ValueError, match="max_joint_speed"):
        vsplan._core.check_trajectory_limits(model.robot, q, sc.tau, max_joint_speed=-1.0)
    with pytest.raises(ValueError, match="tau"):
        vsplan._core.check_trajectory_limits(model.robot, q, 0.0)
    with pytest.raises(ValueError, match=r"q_traj: expected an array of shape \(l\+1, 6\)"):
        vsplan._core.check_trajectory_limits(model.robot, q[:, :5], sc.tau)
    nan = q.copy()
    nan[2, 1] = np.nan
    with pytest.raises(ValueError, match="q_traj"):
        vsplan._core.check_trajectory_limits(model.robot, nan, sc.tau)
