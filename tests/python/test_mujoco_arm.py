"""The physics arm (vsplan.arm.MujocoArm): kinematics equal to Robot.fk for DH and URDF chains,
the rendered tag detected where it truly is, the rendered window equal to the full image, the
execute() safety (errors, Ctrl-C, a lost tag), and the bad inputs. Skipped, with the reason,
only where MuJoCo cannot be imported."""

from __future__ import annotations

import math

import numpy as np
import pytest

import vsplan

from vsplan.mujoco_arm import MujocoArm, MujocoSettings, MujocoUnavailable, import_mujoco, tag_in_view  # noqa: E402

try:
    import_mujoco()     # chooses the offscreen OpenGL before MuJoCo is first imported
except MujocoUnavailable as e:
    pytest.skip(f"the physics arm is unavailable here: {e}", allow_module_level=True)


@pytest.fixture(scope="module")
def paper():
    return vsplan.scenario.load_default()


@pytest.fixture(scope="module")
def arm(paper):
    a = MujocoArm(paper, seed=3)
    yield a
    a.close()


def _random_q(robot, rng, n):
    lim = np.asarray(robot.joint_limits)
    lo, hi = np.maximum(lim[:, 0], -math.pi), np.minimum(lim[:, 1], math.pi)
    return [lo + (hi - lo) * rng.random(robot.dof) for _ in range(n)]


@pytest.mark.parametrize("model", ["puma560", "ur5", "ur10", "ur5_urdf"])
def test_kinematics_equal_robot_fk(model):
    from vsplan.mujoco_arm import build_spec

    mj = import_mujoco()
    robot = vsplan.models.load(model)
    tool = vsplan.scenario.transform([0.01, 0.02, 0.05], [0.1, -0.2, 0.3])
    robot = robot.with_tool(np.asarray(robot.tool) @ tool)
    target = vsplan.scenario.transform([0.4, 0.1, 0.2], [math.pi, 0, 0])
    m = build_spec(mj, robot, np.eye(4), target, MujocoSettings(), 0.05).compile()
    d = mj.MjData(m)
    site = mj.mj_name2id(m, mj.mjtObj.mjOBJ_SITE, "tool")
    rng = np.random.default_rng(4)
    for q in _random_q(robot, rng, 8):
        d.qpos[:] = q
        mj.mj_kinematics(m, d)
        T = np.eye(4)
        T[:3, :3] = d.site_xmat[site].reshape(3, 3)
        T[:3, 3] = d.site_xpos[site]
        assert np.abs(T - np.asarray(robot.fk(q))).max() < 1e-9


def test_arm_reports_robot_fk(arm, paper):
    for q in _random_q(arm.robot, np.random.default_rng(1), 4):
        arm.place(q)
        assert np.abs(arm.true_tool_pose() - np.asarray(arm.robot.fk(q))).max() < 1e-9
        assert np.abs(arm.joint_positions() - q).max() < 1e-5     # 2^20 encoder counts


def test_detected_tag_agrees_with_the_true_pose(arm, paper):
    px = arm.settings.focal[0]
    s = arm.settings.tag_size
    for q in (paper.q_start, 0.5 * (paper.q_start + paper.q_goal), paper.q_goal):
        arm.place(q)
        z = np.array([arm.target_measurement() for _ in range(5)])
        truth = arm.true_measurement()
        d = truth[2]
        err = z.mean(axis=0) - truth
        # A pixel at depth d is d / px sideways and d^2 / (px s) in depth (the tag's size).
        assert np.all(np.abs(err[:2]) < 2.0 * d / px), err
        assert abs(err[2]) < 2.0 * d * d / (px * s), err
        assert np.all(np.abs(err[3:]) < 0.05), err      # the printed frame, not ViSP's (half a turn apart)


def test_rendered_window_matches_the_full_image(arm, paper):
    arm.place(0.3 * paper.q_start + 0.7 * paper.q_goal)
    arm.window = False
    full = np.array([arm.target_measurement() for _ in range(4)]).mean(axis=0)
    arm.window = True
    win = np.array([arm.target_measurement() for _ in range(4)]).mean(axis=0)
    assert arm.last_image.shape[0] < arm.settings.image_height
    d = full[2]
    assert np.all(np.abs(win[:3] - full[:3]) < 1.0 * d / arm.settings.focal[0] * np.array([1, 1, 20]))


def test_static_arm_drifts_by_the_torque_noise_only(paper):
    a = MujocoArm(paper, seed=5)
    try:
        a.place(paper.q_start)
        Q = [a.true_joint_positions()]
        for _ in range(60):
            a.command_joint_velocities(np.zeros(6))
            Q.append(a.true_joint_positions())
        step = np.diff(np.array(Q), axis=0).std(axis=0)
        # The shipped torques are set for about the paper's per-period joint noise.
        assert np.all(step < 3 * np.asarray(paper.joint_noise_std)) and np.all(step > 0.3 * np.asarray(paper.joint_noise_std))
        a.settings.torque_noise = 0.0
        a._torque_std = np.zeros(6)
        a.place(paper.q_start)
        for _ in range(5):
            a.command_joint_velocities(np.zeros(6))
        assert np.abs(a.true_joint_positions() - paper.q_start).max() < 1e-9
    finally:
        a.close()


def test_encoders_quantise(paper):
    s = MujocoSettings.from_scenario(paper)
    s.encoder_counts = 1000
    a = MujocoArm(paper, settings=s)
    try:
        a.place(paper.q_start + 1e-3)
        q = a.joint_positions()
        step = 2 * math.pi / 1000
        assert np.allclose(q / step, np.round(q / step))
        assert np.abs(q - a.true_joint_positions()).max() <= step / 2 + 1e-12
    finally:
        a.close()


def _controller(sc, q_traj):
    return vsplan.CaptureController(sc.model(), q_traj, alpha=sc.alpha, beta=sc.beta, unlimited=True)


def _traj(sc):
    return vsplan.time_parameterize(np.vstack([sc.q_start, sc.q_goal]), sc.tau, sc.max_joint_speed,
                                    np.full(6, np.radians(60.0)))


def test_execute_stops_the_arm_on_an_error_and_on_ctrl_c(paper):
    q = _traj(paper)

    class Failing(MujocoArm):
        def target_measurement(self):
            if self.frames >= 5:
                raise RuntimeError("camera driver died")
            return super().target_measurement()

    a = Failing(paper, seed=1)
    try:
        with pytest.raises(RuntimeError, match="camera driver died") as info:
            vsplan.execute(a, _controller(paper, q))
        assert a.stopped and info.value.execution_log.periods == 5
        assert np.abs(a.data.qvel).max() < 0.02          # brought to rest
    finally:
        a.close()

    class Interrupted(MujocoArm):
        def command_joint_velocities(self, qd):
            if self.commands >= 8:
                raise KeyboardInterrupt
            super().command_joint_velocities(qd)

    b = Interrupted(paper, seed=2)
    try:
        log = vsplan.execute(b, _controller(paper, q))
        assert log.stop_reason == "interrupted" and b.stopped
        n = b.commands
        MujocoArm.command_joint_velocities(b, np.ones(6))
        assert b.commands == n and b.ignored_commands == 1    # a stopped arm ignores commands
    finally:
        b.close()


def test_lost_tag_trips_the_watchdog(paper):
    q = _traj(paper)
    a = MujocoArm(paper, seed=1)
    try:
        a.model.body_pos[a._target_id] += [5.0, 0.0, 0.0]      # the tag taken far out of view
        log = vsplan.execute(a, _controller(paper, q), max_stale=4)
        assert log.stop_reason.startswith("watchdog") and a.stopped and log.periods == 4
    finally:
        a.close()


def test_tag_in_view_along_the_straight_path(paper):
    s = MujocoSettings.from_scenario(paper)
    robot = paper.robot()
    assert tag_in_view(robot, paper.hand_eye, paper.target, s, paper.q_start)
    assert tag_in_view(robot, paper.hand_eye, paper.target, s, paper.q_goal)
    s.focal = (2000.0, 2000.0)
    assert not tag_in_view(robot, paper.hand_eye, paper.target, s, paper.q_goal)


def test_bad_input_is_named(paper, monkeypatch):
    with pytest.raises(ValueError, match="scenario"):
        MujocoArm(42)
    with pytest.raises(ValueError, match="seed"):
        MujocoArm(paper, seed=-1)
    s = MujocoSettings.from_scenario(paper)
    s.timestep = 0.003
    with pytest.raises(ValueError, match="mujoco.timestep"):
        MujocoArm(paper, settings=s)
    s = MujocoSettings.from_scenario(paper)
    s.link_density = 1e-12                      # massless links: MuJoCo refuses the model
    with pytest.raises(ValueError, match="robot: MuJoCo cannot build this arm"):
        MujocoArm(paper, settings=s)
    with pytest.raises(RuntimeError, match="prepare"):
        MujocoArm(paper).joint_positions()
    with pytest.raises(vsplan.ScenarioError, match="mujoco.tag_id"):
        paper.replace(mujoco__tag_id=600)
    import builtins

    real = builtins.__import__

    def no_mujoco(name, *args, **kwargs):
        if name == "mujoco":
            raise ImportError("No module named 'mujoco'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_mujoco)
    with pytest.raises(MujocoUnavailable, match=r"vsplan\[mujoco\]"):
        MujocoArm(paper)


def test_tag_image_is_the_family_code():
    img = vsplan.tag36h11_image(0)
    assert img.shape == (10, 10) and img.dtype == np.uint8
    assert np.all(img[0] == 255) and np.all(img[1, 1:9] == 0)
    assert vsplan.tag36h11_count() == 587
    with pytest.raises(ValueError, match="id"):
        vsplan.tag36h11_image(587)


def test_drives_with_feedforward_follow_the_kinematic_model(paper):
    """x_{t+1} = x_t + tau u_t (docs/method.md s.1) holds for feedforward drives; a plain
    velocity servo lags each new command by its time constant."""
    u = np.radians([5.0, -8.0, 6.0, 10.0, -10.0, 12.0])
    out = {}
    for ff in (False, True):
        s = MujocoSettings.from_scenario(paper)
        s.torque_noise, s.drive_feedforward = 0.0, ff
        a = MujocoArm(paper, settings=s)
        try:
            a.place(paper.q_start)
            a.command_joint_velocities(u)
            out[ff] = a.true_joint_positions() - paper.q_start - paper.tau * u
        finally:
            a.close()
    lag = s.servo_time_constant * np.abs(u)
    assert np.all(np.abs(out[False]) > 0.5 * lag)          # about u * T behind
    assert np.all(np.abs(out[True]) < 0.1 * lag)


@pytest.mark.parametrize("drive,T,expected", [("position", 0.05, "position_servo"), ("velocity", 0.02, "velocity_lag")])
def test_the_drives_are_identified_from_their_joint_log(paper, drive, T, expected):
    """docs/method.md s.20: a joint log of the physics arm's own drives (three motions from rest)
    is recognised by vsplan.calibrate_joints, with the drive's time constant (a position servo's
    slow pole sits at T, its fast one at T / 9)."""
    s = MujocoSettings.from_scenario(paper)
    s.drive, s.servo_time_constant, s.drive_feedforward = drive, T, False
    a = MujocoArm(paper, seed=4, settings=s)
    rng = np.random.default_rng(6)
    qs, us, seg = [], [], []
    try:
        for k in range(3):
            a.place(paper.q_start)
            u = np.zeros(6)
            for t in range(120):
                qs.append(a.joint_positions())
                u = 0.85 * u + 0.15 * rng.normal(0, math.radians(6), 6) if t < 119 else np.zeros(6)
                us.append(u.copy())
                seg.append(k)
                a.command_joint_velocities(u)
    finally:
        a.close()
    cal = vsplan.calibrate_joints(np.array(qs), np.array(us), paper.tau, segments=np.array(seg))
    assert cal.actuator == expected, cal.models
    well = cal.time_constant_ci[:, 1] < 10 * T      # joints whose lag the log resolves
    assert well.sum() >= 4
    # A position servo's gains put its pole at T; a velocity servo's gain is set from the inertia at
    # the start, which the motion, the coupling and the joint damping change by tens of percent.
    tol = 0.25 if drive == "position" else 0.5
    assert np.all(np.abs(cal.time_constant_s[well] / T - 1) < tol), cal.time_constant_s
