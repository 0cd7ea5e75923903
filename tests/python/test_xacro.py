"""xacro robot descriptions (the xacro package from PyPI, no ROS), package search paths, and
`vsplan models --urdf`: loaded chains against the NumPy reference, and bad input named."""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path

import numpy as np
import pytest

import vsplan
from urdf_reference import UrdfChain
from vsplan import Robot, urdf

DATA = Path(__file__).resolve().parents[1] / "data"
XACRO = DATA / "xacro"
PACKAGES = XACRO / "packages"
ARM = PACKAGES / "so_arm_description" / "urdf" / "arm.xacro"

pytest.importorskip("xacro")


@pytest.fixture(autouse=True)
def no_ros_paths(monkeypatch):
    monkeypatch.delenv("VSPLAN_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)


def orthonormality(R):
    return float(np.abs(R.T @ R - np.eye(3)).max())


def check_against_reference(robot, xml, base, tip, seed=0):
    ref = UrdfChain(xml=xml, base_link=base, tip_link=tip)
    assert robot.dof == ref.dof and robot.joint_names == ref.names
    np.testing.assert_array_equal(robot.joint_limits, ref.limits)
    rng = np.random.default_rng(seed)
    for k in range(30):
        q = np.zeros(robot.dof) if k == 0 else rng.uniform(ref.limits[:, 0], ref.limits[:, 1])
        T = robot.fk(q)
        np.testing.assert_allclose(T, ref.fk(q), rtol=0, atol=1e-10)
        np.testing.assert_allclose(robot.jacobian(q), ref.jacobian(q), rtol=0, atol=1e-10)
        assert orthonormality(T[:3, :3]) < 1e-12


def test_macros_includes_and_find_through_the_package_path():
    robot = Robot.from_urdf(ARM, "base_link", "gripper_frame", package_path=str(PACKAGES))
    assert robot.dof == 5
    assert robot.joint_names == ["pan", "lift", "elbow", "wrist_flex", "wrist_roll"]
    xml = urdf.expand_xacro(ARM, package_path=PACKAGES).xml
    check_against_reference(robot, xml, "base_link", "gripper_frame")


def test_arguments_change_the_description():
    robot = Robot.from_urdf(str(ARM), "left_base_link", "left_wrist_roll_link",
                            xacro_args={"prefix": "left_", "wrist_yaw": True}, package_path=[PACKAGES])
    assert robot.dof == 6
    assert robot.joint_names[4] == "left_wrist_yaw"
    xml = urdf.expand_xacro(ARM, {"prefix": "left_", "wrist_yaw": "true"}, package_path=PACKAGES).xml
    check_against_reference(robot, xml, "left_base_link", "left_wrist_roll_link", seed=1)


@pytest.mark.parametrize("roll", ["3.14159", "-3.14159", "3.141592653589793", "2.5", "1.5708"])
def test_a_joint_rolled_by_an_argument(roll):
    """rolled_relative.xacro: a relative include, no packages, the first joint rolled by `roll`."""
    path = XACRO / "rolled_relative.xacro"
    robot = Robot.from_urdf(path, "base", "tool", xacro_args={"roll": roll})
    # Written out by hand: the same two joints as plain URDF.
    by_hand = f"""<robot name="r"><link name="base"/><link name="a_link"/><link name="b_link"/><link name="tool"/>
      <joint name="a" type="revolute"><parent link="base"/><child link="a_link"/>
        <origin xyz="0 0 0.1" rpy="{roll} 0 0"/><axis xyz="0 0 -1"/><limit lower="-3.14159" upper="3.14159" effort="3" velocity="4"/></joint>
      <joint name="b" type="revolute"><parent link="a_link"/><child link="b_link"/>
        <origin xyz="0.2 0 0" rpy="0 -1.5708 3.14159"/><axis xyz="0 0.7071 0.7071"/><limit lower="-3.14159" upper="3.14159" effort="3" velocity="4"/></joint>
      <joint name="tool_joint" type="fixed"><parent link="b_link"/><child link="tool"/><origin xyz="0 0 0.05" rpy="-3.14159 0 0"/></joint>
    </robot>"""
    check_against_reference(robot, by_hand, "base", "tool")


def test_the_search_path_from_the_environment(monkeypatch):
    monkeypatch.setenv("ROS_PACKAGE_PATH", os.pathsep.join(["/no/such/ros/folder", str(PACKAGES)]))
    assert Robot.from_urdf(ARM, "base_link", "jaw_link").dof == 6  # ROS's missing entries are skipped
    monkeypatch.setenv("VSPLAN_PACKAGE_PATH", str(PACKAGES / "so_arm_description"))
    assert Robot.from_urdf(ARM, "base_link", "jaw_link").dof == 6
    monkeypatch.setenv("VSPLAN_PACKAGE_PATH", "/no/such/folder")
    with pytest.raises(ValueError, match="VSPLAN_PACKAGE_PATH: the search path entry '/no/such/folder' does not exist"):
        Robot.from_urdf(ARM, "base_link", "jaw_link")


def test_missing_meshes_are_noted_not_fatal(caplog):
    with caplog.at_level(logging.INFO, logger="vsplan.urdf"):
        Robot.from_urdf(ARM, "base_link", "jaw_link", package_path=PACKAGES)
    notes = [r.getMessage() for r in caplog.records if r.name == "vsplan.urdf"]
    assert len(notes) == 1
    # base.stl is shipped with the test package; the six of the moving links are not.
    assert "6 mesh file(s) not found and ignored (kinematics does not need them)" in notes[0]
    assert "meshes/base.stl" not in notes[0]


def test_bad_xacro_input_is_named(tmp_path):
    with pytest.raises(ValueError, match=r"xacro_args: 'rol' not declared by '.*arm.xacro' \(its <xacro:arg> names: "
                                         r"prefix, roll, wrist_yaw\)"):
        Robot.from_urdf(ARM, "base_link", "jaw_link", xacro_args={"rol": "1"}, package_path=PACKAGES)
    with pytest.raises(ValueError, match=r"xacro '.*broken.xacro' does not expand: name 'no_such_property' is not defined"):
        Robot.from_urdf(XACRO / "broken.xacro", "base", "a")
    including = tmp_path / "outer.xacro"
    including.write_text(f'<robot name="o" xmlns:xacro="http://www.ros.org/wiki/xacro">'
                         f'<xacro:include filename="{XACRO / "broken.xacro"}"/></robot>')
    with pytest.raises(ValueError, match=r"outer.xacro' does not expand \(in '.*broken.xacro'\)"):
        Robot.from_urdf(including, "base", "a", package_path=XACRO)   # the included file's folder allowed
    with pytest.raises(ValueError, match=r"package_path: the search path entry '/no/such/folder' does not exist"):
        Robot.from_urdf(ARM, "base_link", "jaw_link", package_path="/no/such/folder")
    with pytest.raises(ValueError, match=r"package 'so_arm_description' not found on the package search path \(empty\)"):
        Robot.from_urdf(ARM, "base_link", "jaw_link")
    with pytest.raises(ValueError, match=r"xacro_args: given for '.*so101_like.urdf', which is not a .xacro file"):
        Robot.from_urdf(DATA / "so101_like.urdf", "base_link", "jaw_link", xacro_args={"a": "1"})
    with pytest.raises(ValueError, match=r"tip_link: no link named 'jaw' in '.*arm.xacro'; closest: 'jaw_link'"):
        Robot.from_urdf(ARM, "base_link", "jaw", package_path=PACKAGES)
    (tmp_path / "not_xml.xacro").write_text("<robot><link name='a'></robot>")
    with pytest.raises(ValueError, match=r"not_xml.xacro' does not expand: mismatched tag: line 1"):
        Robot.from_urdf(tmp_path / "not_xml.xacro", "a", "a")


# ---------------------------------------------------------------- scenario files

SCENARIO = """
[robot]
urdf = "{urdf}"
base_link = "base_link"
tip_link = "gripper_frame"
{extra}

[camera]
hand_eye_xyz_m = [0.0, 0.03, -0.05]

[target]
goal_deg = [10.0, 20.0, 30.0, 40.0, 10.0]

[start]
q_deg = [5.0, 15.0, 25.0, 35.0, 5.0]

[motion]
tau_s = 0.05
joint_noise_std_deg = [0.02, 0.02, 0.02, 0.02, 0.02]

[tolerance]
half_width_mm = [3.0, 3.0, 3.0]
"""


def write_scenario(tmp_path, extra, urdf_path=ARM):
    path = tmp_path / "arm.toml"
    path.write_text(SCENARIO.format(urdf=urdf_path, extra=extra))
    return path


def test_a_scenario_with_a_xacro_arm(tmp_path):
    rel = os.path.relpath(PACKAGES, tmp_path)
    sc = vsplan.scenario.load(write_scenario(tmp_path, f'package_path = "{rel}"\nxacro_args = {{ roll = "3.14159" }}'))
    ref = Robot.from_urdf(ARM, "base_link", "gripper_frame", package_path=PACKAGES)
    q = np.radians([10.0, 20.0, 30.0, 40.0, 10.0])
    np.testing.assert_allclose(sc.model().robot.fk(q), ref.fk(q), atol=1e-15)


@pytest.mark.parametrize("extra,match", [
    ('package_path = "/no/such/folder"', r"arm.toml:\d+: robot.package_path: the search path entry '/no/such/folder' does not exist"),
    ('package_path = "{pk}"\nxacro_args = {{ rol = "1" }}', r"arm.toml:\d+: robot.xacro_args: xacro_args: 'rol' not declared"),
    ("", r"arm.toml:\d+: robot.urdf: xacro '.*arm.xacro': package 'so_arm_description' not found"),
])
def test_bad_xacro_scenarios_name_the_key(tmp_path, extra, match):
    with pytest.raises(vsplan.scenario.ScenarioError, match=match):
        vsplan.scenario.load(write_scenario(tmp_path, extra.format(pk=PACKAGES)))


def test_xacro_args_need_a_xacro_file(tmp_path):
    with pytest.raises(vsplan.scenario.ScenarioError, match=r"robot.xacro_args: goes with a .xacro robot.urdf"):
        vsplan.scenario.load(write_scenario(tmp_path, 'xacro_args = { roll = "1" }', urdf_path=DATA / "so101_like.urdf"))


# ---------------------------------------------------------------- vsplan models --urdf

def test_the_chains_of_a_file():
    found = {c.tip_link: c for c in urdf.chains((DATA / "so101_like.urdf").read_text())}
    assert sorted(found) == ["gripper_link", "jaw_link"]
    g = found["gripper_link"]
    assert g.base_link == "base_link" and g.dof == 5
    assert [n for n, _ in g.joints] == ["shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll"]
    assert g.tool_frames == ["gripper_frame_link", "camera_link"]
    assert found["jaw_link"].dof == 6 and found["jaw_link"].tool_frames == []
    ur5 = urdf.chains(Path(vsplan.models.urdf_path("ur5_urdf")).read_text())
    assert [(c.tip_link, c.dof) for c in ur5] == [("wrist_3_link", 6)]
    assert "tool0" in ur5[0].tool_frames


def test_vsplan_models_urdf(capsys):
    from vsplan.cli import main

    assert main(["models", "--urdf", str(DATA / "so101_like.urdf")]) == 0
    out = capsys.readouterr().out
    assert 'base_link = "base_link"  tip_link = "gripper_link"  5 joints: shoulder_pan (revolute)' in out
    assert "gripper_frame_link, camera_link" in out
    assert main(["models", "--urdf", str(ARM), "--package-path", str(PACKAGES), "--xacro-arg", "wrist_yaw=true",
                 "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    chains = {c["tip_link"]: c for c in doc["urdf"]["chains"]}
    assert chains["wrist_roll_link"]["dof"] == 6 and "gripper_frame" in chains["wrist_roll_link"]["tool_frames"]
    assert any("mesh file(s) not found" in n for n in doc["urdf"]["notes"])
    assert main(["models", "--urdf", str(ARM), "--xacro-arg", "nope"]) == 2
    assert "--xacro-arg: expected NAME=VALUE" in capsys.readouterr().err
    assert main(["models", "--urdf", str(XACRO / "broken.xacro")]) == 2
    assert "does not expand" in capsys.readouterr().err


def test_the_c_interface_asks_for_expanded_urdf(tmp_path, c_lib):
    from conftest import c_create

    ok, err = c_create(c_lib, write_scenario(tmp_path, f'package_path = "{PACKAGES}"'))
    assert not ok
    assert "robot.urdf" in err and "is a xacro file: the Python front end expands it" in err
