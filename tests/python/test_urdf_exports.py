"""URDF files as CAD exporters write them, against the NumPy reference in urdf_reference.py.

Exporters print joint origins and axes to 5-6 digits: rolls of 3.14159 and 1.5708 instead of
pi and pi/2, residues such as 4.18253e-17, axes such as ``0 0 -1`` or ``0 0.7071 0.7071``
(not quite unit). The engine turns each joint onto its own frame's z axis when it builds the
chain; these tests hold every built rotation to 1e-12 and pose and Jacobian to 1e-10.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from urdf_reference import UrdfChain
from vsplan import Robot

DATA = Path(__file__).resolve().parents[1] / "data"

CHAINS = [
    ("so101_like.urdf", "base_link", "gripper_frame_link", 5),
    ("so101_like.urdf", "base_link", "jaw_link", 6),
    ("so101_like.urdf", "shoulder_link", "camera_link", 4),
    ("arm6_cad_export.urdf", "world", "tcp", 6),
    ("arm6_cad_export.urdf", "base", "flange", 6),
    ("arm6_cad_export.urdf", "l2", "l5", 3),
    ("arm6_industrial.urdf", "world", "tool0", 6),
    ("arm7_redundant.urdf", "arm7_link0", "arm7_hand_tcp", 7),
]


def orthonormality(R: np.ndarray) -> float:
    return float(max(np.abs(R.T @ R - np.eye(3)).max(), abs(np.linalg.det(R) - 1)))


def random_q(rng, robot):
    L = robot.joint_limits
    return rng.uniform(L[:, 0], L[:, 1])


@pytest.mark.parametrize("file,base,tip,dof", CHAINS)
def test_pose_jacobian_and_frames_match_numpy(file, base, tip, dof):
    ref = UrdfChain(DATA / file, base, tip)
    robot = Robot.from_urdf(str(DATA / file), base, tip)
    assert robot.dof == ref.dof == dof
    assert robot.joint_types == ref.types
    assert robot.joint_names == ref.names
    rng = np.random.default_rng(16)
    for k in range(50):
        q = np.zeros(dof) if k == 0 else random_q(rng, robot)
        T = robot.fk(q)
        np.testing.assert_allclose(T, ref.fk(q), rtol=0, atol=1e-10)
        np.testing.assert_allclose(robot.jacobian(q), ref.jacobian(q), rtol=0, atol=1e-10)
        assert orthonormality(T[:3, :3]) < 1e-12
        F = robot.joint_frames(q)
        assert F.shape == (dof, 4, 4)
        for i, (w, o) in enumerate(ref.joint_axes(q)):
            assert orthonormality(F[i, :3, :3]) < 1e-12
            np.testing.assert_allclose(F[i, :3, 2], w, rtol=0, atol=1e-10)
            if robot.joint_types[i] == "R":
                off = F[i, :3, 3] - o
                assert np.linalg.norm(off - off.dot(w) * w) < 1e-10  # origin on the axis
        np.testing.assert_allclose(F[-1] @ robot.flange_from_last_joint @ robot.tool, T, rtol=0, atol=1e-12)


ROLLS = [3.14159, -3.14159, 1.5708, -1.5708, 0.0, 4.18253e-17, np.pi, -np.pi / 2, 2.5]
AXES = ["0 0 1", "0 0 -1", "0 0.7071 0.7071", "-1 0 0", "0 -1 0", "0.57735 0.57735 -0.57735",
        "1e-06 0 -1", "0 0 -0.99999", "2.65359e-06 0 1"]


def one_joint(rpy, axis, kind="revolute"):
    return f"""<robot name="one">
  <link name="a"/><link name="b"/><link name="c"/>
  <joint name="j" type="{kind}"><parent link="a"/><child link="b"/>
    <origin xyz="0.01 -0.02 0.3" rpy="{rpy[0]!r} {rpy[1]!r} {rpy[2]!r}"/><axis xyz="{axis}"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="k" type="revolute"><parent link="b"/><child link="c"/>
    <origin xyz="0.1 0 0" rpy="{rpy[2]!r} {rpy[0]!r} {rpy[1]!r}"/><axis xyz="{axis}"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>"""


def test_every_rounded_roll_and_axis_builds_exact_rotations():
    """A seeded sweep over origins rolled by rounded +-pi, +-pi/2 and axes near +-z."""
    rng = np.random.default_rng(3)
    worst_pose = worst_rot = 0.0
    for trial in range(300):
        rpy = [ROLLS[i] for i in rng.integers(len(ROLLS), size=3)]
        axis = AXES[trial % len(AXES)]
        kind = "prismatic" if trial % 7 == 0 else "revolute"
        xml = one_joint(rpy, axis, kind)
        robot = Robot.from_urdf_string(xml, "a", "c")
        ref = UrdfChain(xml=xml, base_link="a", tip_link="c")
        for q in (np.zeros(2), rng.uniform(-3, 3, 2)):
            T = robot.fk(q)
            worst_pose = max(worst_pose, np.abs(T - ref.fk(q)).max(), np.abs(robot.jacobian(q) - ref.jacobian(q)).max())
            worst_rot = max(worst_rot, orthonormality(T[:3, :3]),
                            *(orthonormality(F[:3, :3]) for F in robot.joint_frames(q)))
    assert worst_pose < 1e-12, worst_pose
    assert worst_rot < 1e-12, worst_rot


def test_the_so101_first_joint_rolled_by_rounded_pi():
    """The case that showed the fault: rpy="3.14159 4.18253e-17 -3.14159" gave diagonals of 1.0000342."""
    robot = Robot.from_urdf(str(DATA / "so101_like.urdf"), "base_link", "shoulder_link")
    T = robot.fk(np.zeros(1))
    assert orthonormality(T[:3, :3]) < 1e-15
    np.testing.assert_allclose(T, UrdfChain(DATA / "so101_like.urdf", "base_link", "shoulder_link").fk([0.0]),
                               rtol=0, atol=1e-15)


def test_joint_frames_checks_q():
    robot = Robot.from_urdf(str(DATA / "so101_like.urdf"), "base_link", "gripper_frame_link")
    with pytest.raises(ValueError, match="q: expected .*length 5"):
        robot.joint_frames(np.zeros(6))


def test_a_mistyped_link_names_the_closest_ones():
    path = str(DATA / "so101_like.urdf")
    with pytest.raises(ValueError, match=r"tip_link: no link named 'gripper_frame' in .*; closest: 'gripper_frame_link'"):
        Robot.from_urdf(path, "base_link", "gripper_frame")
    with pytest.raises(ValueError, match=r"base_link: no link named 'Base_Link' .*closest: 'base_link'"):
        Robot.from_urdf(path, "Base_Link", "jaw_link")
    with pytest.raises(ValueError, match=r"not below base_link 'jaw_link' .*; links above 'wrist_link': 'base_link', "
                                         r"'shoulder_link', 'upper_arm_link', 'lower_arm_link'"):
        Robot.from_urdf(path, "jaw_link", "wrist_link")
