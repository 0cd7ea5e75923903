"""The C interface (vsplan_c.h) through ctypes, loading the INSTALLED libvsplan.so.

Skipped only when VSPLAN_DEV_TREE=1 (a development tree without the installed SDK);
otherwise a missing library is a failure."""

from __future__ import annotations

import ctypes
import math
import os
from pathlib import Path

import numpy as np
import pytest

import vsplan

DEV_TREE = os.environ.get("VSPLAN_DEV_TREE") == "1"
PAPER = str(vsplan.scenario.default_path())

c_double_p = ctypes.POINTER(ctypes.c_double)


def _library_path() -> Path:
    return Path(vsplan.__file__).resolve().parent / "lib" / "libvsplan.so"


@pytest.fixture(scope="module")
def lib():
    path = _library_path()
    if not path.is_file():
        if DEV_TREE:
            pytest.skip("VSPLAN_DEV_TREE=1: no installed libvsplan.so next to the package")
        pytest.fail(f"the installed package has no C library at {path}; install vsplan with pip (scripts/setup)")
    L = ctypes.CDLL(str(path))
    L.vsplan_version.restype = ctypes.c_char_p
    L.vsplan_last_error.restype = ctypes.c_char_p
    L.vsplan_controller_create.restype = ctypes.c_void_p
    L.vsplan_controller_create.argtypes = [ctypes.c_char_p, ctypes.c_char_p]
    L.vsplan_controller_destroy.argtypes = [ctypes.c_void_p]
    L.vsplan_controller_step.argtypes = [ctypes.c_void_p, c_double_p, c_double_p]
    for name in ("done", "aborted", "dof", "steps", "t", "reset"):
        getattr(L, f"vsplan_controller_{name}").argtypes = [ctypes.c_void_p]
    L.vsplan_controller_rejected.argtypes = [ctypes.c_void_p]
    L.vsplan_controller_rejected.restype = ctypes.c_long
    L.vsplan_controller_period.argtypes = [ctypes.c_void_p]
    L.vsplan_controller_period.restype = ctypes.c_double
    L.vsplan_controller_nominal.argtypes = [ctypes.c_void_p, ctypes.c_int, c_double_p]
    for name in ("measure", "noise_std", "tool_position"):
        getattr(L, f"vsplan_controller_{name}").argtypes = [ctypes.c_void_p, c_double_p, c_double_p]
    L.vsplan_controller_estimate.argtypes = [ctypes.c_void_p, c_double_p]
    L.vsplan_controller_target_offset.argtypes = [ctypes.c_void_p, c_double_p, c_double_p]
    L.vsplan_controller_box.argtypes = [ctypes.c_void_p, c_double_p, c_double_p]
    return L


def arr(n):
    return (ctypes.c_double * n)()


def ptr(a):
    return ctypes.cast(a, c_double_p)


def from_np(x):
    a = arr(len(x))
    for i, v in enumerate(x):
        a[i] = float(v)
    return a


@pytest.fixture
def controller(lib):
    c = lib.vsplan_controller_create(PAPER.encode(), None)
    assert c, lib.vsplan_last_error().decode()
    yield c
    lib.vsplan_controller_destroy(c)


def test_version_and_shape(lib, controller):
    assert lib.vsplan_version().decode() == vsplan.__version__
    sc = vsplan.scenario.load_default()
    assert lib.vsplan_controller_dof(controller) == 6
    assert lib.vsplan_controller_period(controller) == pytest.approx(sc.tau)
    # Without a trajectory file: the straight path start -> goal under the scenario's speed limits.
    q_ref = vsplan.time_parameterize(np.vstack([sc.q_start, sc.q_goal]), sc.tau, sc.max_joint_speed,
                                     sc.max_joint_accel)
    assert lib.vsplan_controller_steps(controller) == q_ref.shape[0] - 1
    for t in (0, 7, q_ref.shape[0] - 1):
        q = arr(6)
        assert lib.vsplan_controller_nominal(controller, t, ptr(q)) == 0
        np.testing.assert_allclose(list(q), q_ref[t], atol=1e-12)


def test_cpp_reader_knows_the_python_schema(lib):
    lib.vsplan_scenario_keys.restype = ctypes.c_char_p
    cpp = set(lib.vsplan_scenario_keys().decode().split(","))
    py = {f"{s}.{k}" for s, keys in vsplan.scenario.SCHEMA.items() for k in keys}
    assert cpp == py


def test_scenario_read_in_cpp_matches_the_python_loader(lib, controller):
    """The C++ TOML reader builds the same model as vsplan.scenario (camera, target, noise)."""
    sc = vsplan.scenario.load_default()
    model = sc.model()
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = sc.q_start + rng.normal(0, 0.05, 6)
        z, s = arr(6), arr(6)
        assert lib.vsplan_controller_measure(controller, ptr(from_np(q)), ptr(z)) == 0
        assert lib.vsplan_controller_noise_std(controller, ptr(from_np(q)), ptr(s)) == 0
        np.testing.assert_allclose(list(z), model.camera.measure(model.robot, q, model.target), atol=1e-12)
        N = np.asarray(model.camera.noise_cov(model.robot, q, model.target))
        np.testing.assert_allclose(list(s), np.sqrt(np.diag(N)), rtol=1e-12)
    c, h = arr(3), arr(3)
    assert lib.vsplan_controller_box(controller, ptr(c), ptr(h)) == 0
    np.testing.assert_allclose(list(c), sc.box_center, atol=1e-12)
    np.testing.assert_allclose(list(h), sc.box_half_width, atol=1e-15)


def test_steps_match_the_python_controller(lib, controller, tmp_path):
    sc = vsplan.scenario.load_default()
    model = sc.model()
    nominal = []
    for t in range(lib.vsplan_controller_steps(controller) + 1):
        q = arr(6)
        lib.vsplan_controller_nominal(controller, t, ptr(q))
        nominal.append(list(q))
    q_traj = np.array(nominal)
    # The C controller takes the scenario's speed and acceleration limits.
    py = vsplan.CaptureController(model, q_traj, alpha=sc.alpha, beta=sc.beta, P0=sc.P0, max_joint_speed=sc.max_joint_speed,
                                  max_joint_accel=sc.max_joint_accel)
    arm = vsplan.arm.SimulatedArm(model, seed=11, q0=q_traj[0] + np.radians(0.02), outlier_steps=[9],
                                  dropout_steps=[4])
    u = arr(6)
    flags_seen = 0
    while not lib.vsplan_controller_done(controller):
        z = arm.target_measurement()
        flags = lib.vsplan_controller_step(controller, None if z is None else ptr(from_np(z)), ptr(u))
        assert flags >= 0, lib.vsplan_last_error().decode()
        flags_seen |= flags
        up = py.step(z)
        np.testing.assert_allclose(list(u), up, rtol=0, atol=1e-12)
        arm.command_joint_velocities(np.array(list(u)))
    assert flags_seen & 4 and flags_seen & 2 and flags_seen & 32     # rejected, missing, done
    assert lib.vsplan_controller_rejected(controller) == py.rejected == 1
    # After done: zeros and the after-end flag.
    flags = lib.vsplan_controller_step(controller, None, ptr(u))
    assert flags & 128 and list(u) == [0.0] * 6
    assert lib.vsplan_controller_reset(controller) == 0 and lib.vsplan_controller_t(controller) == 0

    # A trajectory CSV as vsplan writes it gives the same controller.
    path = tmp_path / "trajectory.csv"
    vsplan.report.write_trajectory(path, q_traj, sc.tau)
    c2 = lib.vsplan_controller_create(PAPER.encode(), str(path).encode())
    assert c2, lib.vsplan_last_error().decode()
    try:
        assert lib.vsplan_controller_steps(c2) == q_traj.shape[0] - 1
        z = np.asarray(model.camera.measure(model.robot, q_traj[0], model.target))
        u2 = arr(6)
        lib.vsplan_controller_step(c2, ptr(from_np(z)), ptr(u2))
        lib.vsplan_controller_step(controller, ptr(from_np(z)), ptr(u))
        assert list(u2) == list(u)
    finally:
        lib.vsplan_controller_destroy(c2)


def test_nan_measurement_is_rejected_and_counted(lib, controller):
    u = arr(6)
    z = from_np([0.0, 0.0, 0.3, math.nan, 0.0, 0.0])
    flags = lib.vsplan_controller_step(controller, ptr(z), ptr(u))
    assert flags & 8
    assert lib.vsplan_controller_rejected(controller) == 1
    assert all(math.isfinite(v) for v in u)


def test_errors_come_back_as_codes_and_messages(lib, tmp_path):
    assert not lib.vsplan_controller_create(b"/no/such/file.toml", None)
    assert "no such scenario file" in lib.vsplan_last_error().decode()
    bad = tmp_path / "bad.toml"
    bad.write_text(Path(PAPER).read_text().replace("tau_s = 0.05", "tau = 0.05"))
    assert not lib.vsplan_controller_create(str(bad).encode(), None)
    msg = lib.vsplan_last_error().decode()
    assert "motion.tau" in msg and "unknown key" in msg
    bad.write_text(Path(PAPER).read_text().replace("k_xy = 0.005", "k_xy = 0.005 0.1"))
    assert not lib.vsplan_controller_create(str(bad).encode(), None)
    assert "bad.toml:" in lib.vsplan_last_error().decode()
    csv = tmp_path / "narrow.csv"
    csv.write_text("t_s,q1_rad,q2_rad\n0,0,0\n0.05,0,0\n")
    assert not lib.vsplan_controller_create(PAPER.encode(), str(csv).encode())
    assert "joint columns" in lib.vsplan_last_error().decode()
    # NULL pointers: an error code, not a crash.
    u = arr(6)
    assert lib.vsplan_controller_step(None, None, ptr(u)) == -1
    assert "controller" in lib.vsplan_last_error().decode()
    assert lib.vsplan_controller_done(None) == -1
    assert not lib.vsplan_controller_create(None, None)
    lib.vsplan_controller_destroy(None)


def test_a_trajectory_outside_the_limits_is_refused(lib, tmp_path):
    """The C interface refuses what Python refuses: a row beyond a joint limit, a last row
    faster than the scenario's speed limit; options.check_limits = 0 is the opt-out."""
    sc = vsplan.scenario.load_default()
    model = sc.model()
    q = vsplan.time_parameterize(np.vstack([sc.q_start, sc.q_goal]), sc.tau, sc.max_joint_speed,
                                 sc.max_joint_accel)
    lim = np.asarray(model.robot.joint_limits)
    beyond = q.copy()
    beyond[3, 3] += 2 * np.pi              # the same pose, beyond what the joint can reach
    assert beyond[3, 3] > lim[3, 1]
    jump = np.vstack([q, q[-1]])
    jump[-1, 5] += np.radians(100.0)          # 2000 deg/s against 30 deg/s
    cases = [(beyond, "row 3, joint 4: position"), (jump, f"row {q.shape[0]}, joint 6: speed")]

    class Options(ctypes.Structure):
        _fields_ = [("gate_probability", ctypes.c_double), ("abort_deviation_rad", ctypes.c_double),
                    ("max_joint_speed", c_double_p), ("max_joint_accel", c_double_p), ("check_limits", ctypes.c_int)]

    lib.vsplan_controller_options_default.restype = Options
    lib.vsplan_controller_create_ex.restype = ctypes.c_void_p
    lib.vsplan_controller_create_ex.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.POINTER(Options)]
    for i, (bad, msg) in enumerate(cases):
        path = tmp_path / f"bad{i}.csv"
        vsplan.report.write_trajectory(path, bad, sc.tau)
        assert not lib.vsplan_controller_create(PAPER.encode(), str(path).encode())
        err = lib.vsplan_last_error().decode()
        assert msg in err and ("joint limits" in err or "max_joint_speed" in err), err
        opts = lib.vsplan_controller_options_default()
        assert opts.check_limits == 1
        opts.check_limits = 0
        c = lib.vsplan_controller_create_ex(PAPER.encode(), str(path).encode(), ctypes.byref(opts))
        assert c, lib.vsplan_last_error().decode()
        lib.vsplan_controller_destroy(c)
    # The commands of a C controller stay within the scenario's limits whatever it is fed.
    c = lib.vsplan_controller_create(PAPER.encode(), None)
    u, prev = arr(6), np.zeros(6)
    rng = np.random.default_rng(3)
    try:
        while not lib.vsplan_controller_done(c):
            z = rng.normal(0, 1.0, 6) if rng.random() < 0.5 else None
            assert lib.vsplan_controller_step(c, None if z is None else ptr(from_np(z)), ptr(u)) >= 0
            now = np.array(list(u))
            assert np.all(np.abs(now) <= sc.max_joint_speed * (1 + 1e-12))
            assert np.all(np.abs(now - prev) <= sc.max_joint_accel * sc.tau * (1 + 1e-9) + 1e-15)
            prev = now
    finally:
        lib.vsplan_controller_destroy(c)


@pytest.mark.parametrize("xyz, ok", [("[0.0, 0.0, 0.0]", False), ("[0.0, 0.0, -0.005]", False),
                                     ("[0.0, 0.0, 0.02]", False), ("[0.0, 0.0, -0.02]", True),
                                     ("[0.0, 0.05, -0.15]", True)])
def test_one_verdict_on_the_camera_at_the_target(lib, tmp_path, xyz, ok):
    """A camera on (or just off) the target at the capture pose: Python and C give the same
    verdict with the same minimum distance, vsplan.MIN_TARGET_DEPTH."""
    text = Path(PAPER).read_text().replace("hand_eye_xyz_m = [0.0, 0.05, -0.15]", f"hand_eye_xyz_m = {xyz}")
    path = tmp_path / "camera.toml"
    path.write_text(text)
    c = lib.vsplan_controller_create(str(path).encode(), None)
    c_error = lib.vsplan_last_error().decode()
    try:
        vsplan.scenario.load(path)
        py_error = ""
    except vsplan.ScenarioError as e:
        py_error = str(e)
    if c:
        lib.vsplan_controller_destroy(c)
    assert bool(c) == ok and (py_error == "") == ok, (c_error, py_error)
    if not ok:
        for msg in (c_error, py_error):
            assert f"at least {vsplan._core.MIN_TARGET_DEPTH:g} m along its optical axis" in msg, msg
            assert "target: the target must be in front of the camera at the capture pose" in msg, msg


def test_box_angles_and_the_pose_test(lib, controller, tmp_path):
    """tolerance.half_angle_deg reaches the C interface: the limits, their frame (the target's), and
    the pose test at the goal (inside) and with the wrist turned past the limit (outside)."""
    lib.vsplan_controller_box_angles.argtypes = [ctypes.c_void_p, c_double_p, c_double_p]
    lib.vsplan_controller_in_box.argtypes = [ctypes.c_void_p, c_double_p]
    a, o = arr(3), arr(9)
    assert lib.vsplan_controller_box_angles(controller, ptr(a), ptr(o)) == 0   # the paper: position only
    sc = vsplan.scenario.load_default().replace(tolerance__half_angle_deg=[1.0, 1.0, 2.0])
    path = sc.save(tmp_path / "angles.toml")
    c = lib.vsplan_controller_create(str(path).encode(), None)
    assert c, lib.vsplan_last_error().decode()
    try:
        assert lib.vsplan_controller_box_angles(c, ptr(a), ptr(o)) == 1
        np.testing.assert_allclose(list(a), np.radians([1.0, 1.0, 2.0]), rtol=1e-12)
        np.testing.assert_allclose(np.reshape(list(o), (3, 3)), sc.target[:3, :3], atol=1e-12)
        box = sc.box()
        q_goal = sc.q_goal
        for dq6 in (0.0, 0.01, 0.03, 0.05):   # the last joint turns the tool about its axis
            q = q_goal.copy()
            q[5] += dq6
            want = box.contains(np.asarray(sc.model().robot.fk(q)))
            assert lib.vsplan_controller_in_box(c, ptr(from_np(q))) == int(want)
        q = q_goal.copy()
        q[5] += 0.05                                  # 2.9 deg > 2 deg about z
        assert lib.vsplan_controller_in_box(c, ptr(from_np(q))) == 0
        assert lib.vsplan_controller_in_box(c, ptr(from_np(q_goal))) == 1
    finally:
        lib.vsplan_controller_destroy(c)


def test_an_uncertain_target_from_the_scenario(lib, tmp_path):
    # [target] prior_std_mm / prior_std_deg reach the C controller: its estimate of the target's
    # error follows the Python controller's on the same measurements, step by step.
    sc = vsplan.scenario.load_default().replace(target__prior_std_mm=[3, 2, 3], target__prior_std_deg=[0.5, 0.5, 0.5])
    path = sc.save(tmp_path / "uncertain.toml")
    c = lib.vsplan_controller_create(str(path).encode(), None)
    assert c, lib.vsplan_last_error().decode()
    try:
        q_traj = []
        for t in range(lib.vsplan_controller_steps(c) + 1):
            q = arr(6)
            lib.vsplan_controller_nominal(c, t, ptr(q))
            q_traj.append(list(q))
        q_traj = np.array(q_traj)
        model = sc.model()
        py = vsplan.CaptureController(model, q_traj, alpha=sc.alpha, beta=sc.beta, P0=sc.P0,
                                      max_joint_speed=sc.max_joint_speed, max_joint_accel=sc.max_joint_accel)
        off = vsplan.target_offset_transform([0.003, -0.002, 0.001, 0.0, 0.0, np.radians(0.5)])
        arm = vsplan.arm.SimulatedArm(model, seed=3, q0=q_traj[0], target_offset=off)
        u, d, T = arr(6), arr(6), arr(16)
        while not lib.vsplan_controller_done(c):
            z = arm.target_measurement()
            assert lib.vsplan_controller_step(c, None if z is None else ptr(from_np(z)), ptr(u)) >= 0
            up = py.step(z)
            np.testing.assert_allclose(list(u), up, rtol=0, atol=1e-12)
            assert lib.vsplan_controller_target_offset(c, ptr(d), ptr(T)) == 0
            np.testing.assert_allclose(list(d), py.estimated_target_offset, rtol=0, atol=1e-12)
            arm.command_joint_velocities(np.array(list(u)))
        np.testing.assert_allclose(np.array(list(T)).reshape(4, 4), py.believed_target, atol=1e-12)
        assert np.linalg.norm(np.array(list(d))[:3] - [0.003, -0.002, 0.001]) < 2e-3
        x = arr(6)
        assert lib.vsplan_controller_estimate(c, ptr(x)) == 0   # the joints' part only (dof doubles)
        np.testing.assert_allclose(list(x), py.estimate, rtol=0, atol=1e-12)
        assert lib.vsplan_controller_target_offset(c, None, None) == -1
        assert b"d_out" in lib.vsplan_last_error()
    finally:
        lib.vsplan_controller_destroy(c)


def test_a_servo_arm_from_the_scenario(lib, tmp_path):
    # [motion] actuator reaches the C controller (docs/method.md s.20): it tracks the lagging joints
    # the Python controller tracks, command for command, on a simulated servo arm.
    sc = vsplan.scenario.load_default().replace(motion__actuator="position_servo",
                                                motion__servo_time_constant_s=[0.06] * 6)
    path = sc.save(tmp_path / "servo.toml")
    model = sc.model()
    plan = vsplan.plan(model, sc.q_start, sc.box(), candidates=1, q_goal=sc.q_goal, check_runs=0,
                       **{"max_joint_speed": sc.max_joint_speed, "max_joint_accel": sc.max_joint_accel})
    q_traj = np.asarray(plan.candidates[plan.best])
    assert plan.hold_steps > 0
    csv = vsplan.report.write_trajectory(tmp_path / "trajectory.csv", q_traj, sc.tau, hold_steps=plan.hold_steps)
    c = lib.vsplan_controller_create(str(path).encode(), str(csv).encode())
    assert c, lib.vsplan_last_error().decode()
    try:
        assert lib.vsplan_controller_steps(c) == q_traj.shape[0] - 1
        row = arr(6)
        lib.vsplan_controller_nominal(c, q_traj.shape[0] - 1, ptr(row))
        np.testing.assert_array_equal(list(row), q_traj[-1])   # the commanded rows
        py = vsplan.CaptureController(model, q_traj, settings=sc.tracker_settings())
        arm = vsplan.arm.SimulatedArm(model, seed=5, q0=q_traj[0])
        u = arr(6)
        while not lib.vsplan_controller_done(c):
            z = arm.target_measurement()
            assert lib.vsplan_controller_step(c, None if z is None else ptr(from_np(z)), ptr(u)) >= 0
            np.testing.assert_allclose(list(u), py.step(z), rtol=0, atol=1e-12)
            arm.command_joint_velocities(np.array(list(u)))
        x = arr(6)
        assert lib.vsplan_controller_estimate(c, ptr(x)) == 0   # the joints, not the servo targets
        np.testing.assert_allclose(list(x), py.estimate, rtol=0, atol=1e-12)
        assert np.abs(arm.joint_positions() - q_traj[-1]).max() < 2e-3
    finally:
        lib.vsplan_controller_destroy(c)
