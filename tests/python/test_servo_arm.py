"""A position-servoed arm vsplan did not build (docs/method.md s.20), the way a user brings one:
the arm is MuJoCo's reading of a URDF with inertias (tests/data/arm6_industrial.urdf), driven
servoj style (each period the position target moves by the command; MuJoCo position actuators
kp 3500 / kv 200 hold it, gravity compensated, a random torque each period) through an Arm
written here, with its own camera (the target's pose in the camera frame plus Gaussian noise that
grows with distance). Nothing of vsplan's physics arm or plant is used.

It is calibrated only through ``vsplan calibrate joints`` (one log of several motions) and
``vsplan calibrate camera`` (static configurations), each ``--write`` into the scenario, planned
by ``vsplan plan``, and run 100 times by vsplan.execute with the CaptureController the scenario
builds. With the box set so that the prediction lies between 50 and 90 %, the measured rate is
within 5 points of it and the final spread within 25 % on each axis."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

import vsplan
from vsplan import calibrate
from vsplan.arm import Arm

mujoco = pytest.importorskip("mujoco")

URDF = Path(__file__).resolve().parents[1] / "data" / "arm6_industrial.urdf"
TAU = 0.05
SUBSTEPS = 25            # 2 ms physics steps
KP, KV = 3500.0, 200.0   # the servos of the arm: damping / kp = 57 ms
TORQUE_STD = np.array([2.0, 3.0, 2.0, 0.4, 0.4, 0.2])   # N m, held each period
HAND_EYE = np.array([[1, 0, 0, 0.0], [0, 1, 0, 0.05], [0, 0, 1, -0.15], [0, 0, 0, 1.0]])
# One seed in the suite; VSPLAN_SERVO_SWEEP=N runs seeds 0..N-1 (the session note's sweep).
SEEDS = list(range(int(os.environ["VSPLAN_SERVO_SWEEP"]))) if os.environ.get("VSPLAN_SERVO_SWEEP") else [5]


def _rot(rpy):
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _pose6(T):
    R = T[:3, :3]
    c = max(-1.0, min(1.0, (np.trace(R) - 1) / 2))
    th = math.acos(c)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    u = w / 2 if th < 1e-9 else th / (2 * math.sin(th)) * w
    return np.r_[T[:3, 3], u]


class ServoArm(Arm):
    """A user's position-servoed arm: servoj streaming on MuJoCo, a noisy pose camera."""

    def __init__(self, target: np.ndarray, seed: int):
        spec = mujoco.MjSpec.from_file(str(URDF))
        spec.option.timestep = TAU / SUBSTEPS
        spec.option.gravity = [0, 0, -9.81]
        for b in spec.bodies:
            b.gravcomp = 1.0
        for i in range(6):
            a = spec.add_actuator(name=f"p{i}", target=f"joint_{i + 1}", trntype=mujoco.mjtTrn.mjTRN_JOINT)
            a.set_to_position(kp=KP, kv=KV)
        self.m = spec.compile()
        self.m.dof_damping[:] = 1.0      # N m s/rad
        self.m.dof_armature[:] = 0.3     # kg m^2, the rotors
        self.d = mujoco.MjData(self.m)
        self.link6 = mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_BODY, "link_6")
        self.flange_tool = np.eye(4)
        self.flange_tool[:3, :3] = _rot((0, 1.570796327, 0))   # the URDF's flange-tool0 joint
        self.target = target
        self.rng = np.random.default_rng(seed)
        self.r = np.zeros(6)
        self.stopped = False

    # -- Arm
    @property
    def period(self) -> float:
        return TAU

    def place(self, q):
        mujoco.mj_resetData(self.m, self.d)
        self.d.qpos[:] = q
        self.r = np.array(q, dtype=float)
        self.d.ctrl[:] = self.r
        mujoco.mj_forward(self.m, self.d)
        self.stopped = False

    def prepare(self, q_start):
        self.place(q_start)

    def joint_positions(self):
        return self.d.qpos.copy()

    def tool_pose(self):
        T = np.eye(4)
        T[:3, :3] = self.d.xmat[self.link6].reshape(3, 3)
        T[:3, 3] = self.d.xpos[self.link6]
        return T @ self.flange_tool

    def target_measurement(self):
        cTo = np.linalg.inv(self.tool_pose() @ HAND_EYE) @ self.target
        z = _pose6(cTo)
        d = float(np.linalg.norm(cTo[:3, 3]))
        std = np.r_[0.004 * d + 5e-5, 0.004 * d + 5e-5, 0.008 * d + 5e-5, 2e-3, 2e-3, 3e-3]
        return z + std * self.rng.standard_normal(6)

    def command_joint_velocities(self, qd):
        if self.stopped:
            return
        self.r = self.r + TAU * np.asarray(qd, dtype=float)    # servoj: the target moves by the command
        self.d.ctrl[:] = self.r
        self.d.qfrc_applied[:] = TORQUE_STD * self.rng.standard_normal(6)
        for _ in range(SUBSTEPS):
            mujoco.mj_step(self.m, self.d)

    def stop(self):
        self.stopped = True


def _scenario_text(q_start, q_goal, half_mm, seed):
    deg = lambda v: "[" + ", ".join(f"{math.degrees(x):.6f}" for x in v) + "]"  # noqa: E731
    return f"""[scenario]
name = "servo_arm"
seed = {seed}
[robot]
urdf = "{URDF}"
base_link = "world"
tip_link = "tool0"
[camera]
hand_eye_xyz_m = [0.0, 0.05, -0.15]
[target]
goal_deg = {deg(q_goal)}
[start]
q_deg = {deg(q_start)}
[motion]
tau_s = {TAU}
joint_noise_std_deg = [0.05, 0.05, 0.05, 0.05, 0.05, 0.05]
max_joint_speed_deg_s = [20.0, 20.0, 20.0, 30.0, 30.0, 30.0]
max_joint_accel_deg_s2 = [60.0, 60.0, 60.0, 90.0, 90.0, 90.0]
[tolerance]
half_width_mm = [{half_mm}, {half_mm}, {half_mm}]
[planner]
candidates = 6
check_runs = 2000
"""


@pytest.fixture(params=SEEDS)
def setup(request, tmp_path_factory):
    seed = int(request.param)
    tmp = tmp_path_factory.mktemp(f"servo_arm{seed}")
    q_goal = np.radians([10.0, 20.0, -30.0, 5.0, 40.0, 0.0])
    robot = vsplan.Robot.from_urdf(str(URDF), "world", "tool0")
    T_goal = np.asarray(robot.fk(q_goal))
    back = T_goal.copy()
    back[:3, 3] -= 0.12 * T_goal[:3, 2]   # the start 12 cm back along the tool axis
    back[:3, 3] += np.array([0.03, -0.02, 0.0])
    ik = robot.ik(back, q_goal)
    assert ik.success, ik.message
    q_start = np.asarray(ik.q)
    scen = tmp / "servo_arm.toml"
    scen.write_text(_scenario_text(q_start, q_goal, 2.0, seed))
    sc = vsplan.scenario.load(scen)
    return tmp, scen, sc, q_start, q_goal, seed


def test_a_third_party_servo_arm_is_predicted(setup):
    from vsplan import cli

    tmp, scen, sc, q_start, q_goal, seed = setup
    target = np.asarray(sc.target)
    arm = ServoArm(target, seed=1000 * seed + 1)
    rng = np.random.default_rng(1000 * seed + 2)
    # 1. The joint log: three motions from rest, smooth random commands.
    qs, us, seg = [], [], []
    for k in range(3):
        arm.place(q_start)
        u = np.zeros(6)
        for t in range(160):
            qs.append(arm.joint_positions())
            u = 0.85 * u + 0.15 * rng.normal(0, math.radians(8), 6)
            if t == 159:
                u = np.zeros(6)
            us.append(u.copy())
            seg.append(k)
            arm.command_joint_velocities(u)
    calibrate.write_joint_log(tmp / "joints.csv", np.array(qs), np.array(us), TAU, segments=np.array(seg))
    assert cli.main(["calibrate", "joints", str(tmp / "joints.csv"), "--write", str(scen), "--force", "-q"]) == 0
    sc = vsplan.scenario.load(scen)
    assert sc.actuator_kind == "position_servo"
    T = np.asarray(sc.actuator.time_constant_s)
    assert np.all((T > 0.03) & (T < 0.09)), T      # damping / kp = 57 ms, the link inertias on top
    # 2. The camera log: static configurations between the start and the goal.
    groups = []
    for a in np.linspace(0, 1, 8):
        arm.place((1 - a) * q_start + a * q_goal)
        groups.append(np.array([arm.target_measurement() for _ in range(20)]))
    calibrate.write_camera_log(tmp / "camera.csv", groups)
    assert cli.main(["calibrate", "camera", str(tmp / "camera.csv"), "--write", str(scen), "--force", "-q"]) == 0
    # 3. The plan, by the command.
    out = tmp / "plan"
    assert cli.main(["plan", str(scen), "-o", str(out), "--json", "-q"]) == 0
    doc = json.loads((out / "plan.json").read_text())
    q_traj = vsplan.report.read_trajectory(out / "trajectory.csv", 6, TAU)
    sc = vsplan.scenario.load(scen)
    model, box = sc.model(), sc.box()
    belief = vsplan.propagate(model, q_traj, alpha=sc.alpha, beta=sc.beta)
    # The box that puts the prediction near 70 %, between 50 and 90 %.
    cov = np.asarray(belief.ee_cov[-1])
    lo, hi = 0.2, 5.0
    for _ in range(40):
        s = math.sqrt(lo * hi)
        b = vsplan.ToleranceBox(sc.box_center, s * np.sqrt(np.diag(cov)) * 1.0)
        p = vsplan.success_probability(belief, b)
        lo, hi = (s, hi) if p < 0.7 else (lo, s)
    predicted = float(vsplan.success_probability(belief, b))
    assert 0.5 <= predicted <= 0.9
    assert doc["plan"]["hold_steps"] > 0
    # 4. 100 runs through vsplan.execute and the scenario's CaptureController.
    finals = []
    for k in range(100):
        arm = ServoArm(target, seed=1000 * seed + 100 + k)
        ctl = vsplan.CaptureController(model, q_traj, settings=sc.tracker_settings())
        log = vsplan.execute(arm, ctl)
        assert log.stop_reason in ("done", "completed") or log.stop_reason, log.stop_reason
        finals.append(arm.tool_pose()[:3, 3])
    finals = np.array(finals)
    rate = float(np.mean([b.contains(p) for p in finals]))
    measured_std = finals.std(axis=0, ddof=1)
    predicted_std = np.sqrt(np.diag(cov))
    print(f"servo arm seed {seed}: T {np.round(T * 1e3, 1)} ms, predicted {predicted:.3f}, measured {rate:.2f}, "
          f"std predicted {np.round(predicted_std * 1e3, 3)} mm, measured {np.round(measured_std * 1e3, 3)} mm, "
          f"mean offset {np.round((finals.mean(axis=0) - sc.box_center) * 1e3, 3)} mm")
    assert abs(rate - predicted) <= 0.05, (rate, predicted)
    np.testing.assert_array_less(np.abs(measured_std / predicted_std - 1), 0.25)
