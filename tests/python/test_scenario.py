"""Scenario files: loading into SI units, and one test per kind of validation error."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

import vsplan
from vsplan import scenario as S

DATA = Path(__file__).resolve().parents[1] / "data" / "scenarios"

BASE = """
[scenario]
name = "t"
seed = 3

[robot]
model = "puma560"

[camera]
hand_eye_xyz_m = [0.0, 0.05, -0.15]

[target]
goal_deg = [86.0, 52.17, -158.17, -8.0, -82.0, 0.0]

[start]
q_deg = [85.4, 76.4, -156.0, -14.2, -80.8, -3.4]

[motion]
tau_s = 0.05
joint_noise_std_deg = [0.01, 0.05, 0.03, 0.02, 0.01, 0.02]
"""


def _err(text: str, tmp_path: Path, name: str = "bad.toml") -> str:
    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(S.ScenarioError) as e:
        S.load(p)
    msg = str(e.value)
    # Every message names the file first, then the line where the key is (when it is in the file).
    assert re.match(re.escape(str(p)) + r"(:\d+)?: ", msg), msg
    assert "\n" not in msg
    return msg


def test_paper_scenario_in_si_units():
    s = S.load_default()
    assert s.name == "paper" and s.robot_model == "puma560" and s.dof == 6
    # Joint noise: the paper's stds in degrees, stored in rad (docs/method.md s.1).
    np.testing.assert_allclose(s.joint_noise_std, np.array([0.01, 0.05, 0.03, 0.02, 0.01, 0.02]) * math.pi / 180)
    np.testing.assert_allclose(s.box_half_width, [0.0025] * 3)
    np.testing.assert_allclose(s.q_goal, np.radians([86.0, 52.17, -158.17, -8.0, -82.0, 0.0]))
    # The target is fk(goal) computed independently from the shipped model.
    robot = vsplan.models.load("puma560")
    np.testing.assert_allclose(s.target, robot.fk(s.q_goal), atol=1e-12)
    np.testing.assert_allclose(s.box_center, s.target[:3, 3])
    # P0 defaults to diag(joint noise^2).
    np.testing.assert_allclose(s.P0, np.diag(s.joint_noise_std**2))
    assert s.tau == 0.05 and s.output == Path("vsplan-demo")
    # eTc from the file: a pure translation.
    np.testing.assert_allclose(s.hand_eye[:3, 3], [0.0, 0.05, -0.15])
    np.testing.assert_allclose(s.hand_eye[:3, :3], np.eye(3))
    # The start is inside the joint limits and sees the target.
    lim = robot.joint_limits
    assert np.all(s.q_start >= lim[:, 0]) and np.all(s.q_start <= lim[:, 1])


def test_shipped_by_name_and_listing():
    assert "paper" in S.shipped()
    assert S.load("paper").name == "paper"


def test_rpy_matches_axis_rotations():
    r, p, y = 0.3, -0.7, 1.9

    def rx(a):
        return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])

    def ry(a):
        return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])

    def rz(a):
        return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])

    np.testing.assert_allclose(S.rpy_to_matrix([r, p, y]), rz(y) @ ry(p) @ rx(r), atol=1e-15)


def test_pose_target_tool_and_p0(tmp_path):
    text = BASE.replace('goal_deg = [86.0, 52.17, -158.17, -8.0, -82.0, 0.0]',
                        'xyz_m = [0.2, 0.66, 0.2]\nrpy_deg = [180.0, 0.0, -90.0]')
    text = text.replace('model = "puma560"', 'model = "puma560"\ntool_xyz_m = [0.0, 0.0, 0.1]')
    text += "\n[lqg]\np0_std_deg = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]\n"
    p = tmp_path / "pose.toml"
    p.write_text(text)
    s = S.load(p)
    assert s.q_goal is None
    np.testing.assert_allclose(s.target[:3, 3], [0.2, 0.66, 0.2])
    np.testing.assert_allclose(s.target[:3, :3], S.rpy_to_matrix(np.radians([180.0, 0.0, -90.0])))
    np.testing.assert_allclose(s.P0, np.eye(6) * math.radians(0.1) ** 2)
    robot = s.robot()
    q = s.q_start
    flange = vsplan.models.load("puma560").fk(q)
    np.testing.assert_allclose(robot.fk(q)[:3, 3], flange[:3, 3] + 0.1 * flange[:3, 2], atol=1e-12)


def test_round_trip_through_toml(tmp_path):
    s = S.load_default()
    out = s.save(tmp_path / "again.toml")
    t = S.load(out)
    for f in ("target", "hand_eye", "q_start", "joint_noise_std", "P0", "box_half_width"):
        np.testing.assert_allclose(getattr(t, f), getattr(s, f))
    assert (t.seed, t.runs, t.candidates, t.method, t.planner) == (s.seed, s.runs, s.candidates, s.method, s.planner)


def test_replace_validates_like_a_file():
    s = S.load_default()
    t = s.replace(scenario__seed=7, montecarlo__runs=10)
    assert (t.seed, t.runs, s.seed) == (7, 10, 2022)
    with pytest.raises(S.ScenarioError, match=r"montecarlo\.runs: out of range"):
        s.replace(montecarlo__runs=-1)


def test_misspelt_key_suggests_the_right_one(tmp_path):
    msg = _err(BASE.replace("tau_s", "tau"), tmp_path)
    assert "motion.tau: unknown key" in msg and "did you mean 'motion.tau_s'?" in msg


def test_key_in_the_wrong_section_is_pointed_to(tmp_path):
    msg = _err(BASE + "\n[pbvs]\nruns = 3\n", tmp_path)
    assert "pbvs.runs: unknown key" in msg and "montecarlo.runs" in msg


def test_unknown_section(tmp_path):
    msg = _err(BASE + "\n[planer]\ncandidates = 3\n", tmp_path)
    assert "[planer]: unknown section" in msg and "did you mean 'planner'?" in msg


def test_vector_of_wrong_length(tmp_path):
    msg = _err(BASE.replace("[0.01, 0.05, 0.03, 0.02, 0.01, 0.02]", "[0.01, 0.05, 0.03]"), tmp_path)
    assert "motion.joint_noise_std_deg: expected a list of 6 numbers" in msg and "got a list of 3" in msg
    msg = _err(BASE.replace("[0.0, 0.05, -0.15]", "[0.0, 0.05]"), tmp_path)
    assert "camera.hand_eye_xyz_m: expected a list of 3 numbers" in msg


def test_wrong_type(tmp_path):
    msg = _err(BASE.replace("tau_s = 0.05", 'tau_s = "fast"'), tmp_path)
    assert "motion.tau_s: expected a number" in msg and "'fast'" in msg
    msg = _err(BASE.replace("seed = 3", "seed = 2.5"), tmp_path)
    assert "scenario.seed: expected an integer" in msg
    msg = _err(BASE.replace("[0.01, 0.05, 0.03, 0.02, 0.01, 0.02]", '[0.01, 0.05, "x", 0.02, 0.01, 0.02]'), tmp_path)
    assert "motion.joint_noise_std_deg[2]: expected a number" in msg
    msg = _err(BASE + '\n[planner]\nmethod = "exactly"\n', tmp_path)
    assert "planner.method: expected one of 'exact', 'truncation'" in msg and "did you mean 'exact'?" in msg


def test_out_of_range(tmp_path):
    msg = _err(BASE.replace("tau_s = 0.05", "tau_s = -0.05"), tmp_path)
    assert "motion.tau_s: out of range: expected a number > 0" in msg and "-0.05" in msg
    msg = _err(BASE + "\n[tolerance]\nhalf_width_mm = [2.5, 0.0, 2.5]\n", tmp_path)
    assert "tolerance.half_width_mm[1]: out of range" in msg
    msg = _err(BASE + "\n[planner]\ncandidates = 0\n", tmp_path)
    assert "planner.candidates: out of range: expected an integer >= 1" in msg


def test_joint_outside_limits(tmp_path):
    msg = _err(BASE.replace("-80.8", "-113.9"), tmp_path)
    assert "start.q_deg[4]: out of range" in msg and "[-100.00, 100.00] deg" in msg


def test_missing_and_conflicting_keys(tmp_path):
    msg = _err(BASE.replace("q_deg = [85.4, 76.4, -156.0, -14.2, -80.8, -3.4]", ""), tmp_path)
    assert "start.q_deg: missing" in msg
    msg = _err(BASE.replace('model = "puma560"', 'model = "puma561"'), tmp_path)
    assert "robot.model: expected a shipped model" in msg and "did you mean 'puma560'?" in msg
    msg = _err(BASE.replace("[target]", "[target]\nxyz_m = [0.1, 0.2, 0.3]"), tmp_path)
    assert "target: expected exactly one of target.goal_deg" in msg
    msg = _err(BASE.replace('model = "puma560"', 'model = "puma560"\nurdf = "arm.urdf"'), tmp_path)
    assert "robot: expected exactly one of robot.model" in msg


def test_target_behind_the_camera(tmp_path):
    msg = _err(BASE.replace("[0.0, 0.05, -0.15]", "[0.0, 0.05, 0.15]"), tmp_path)
    assert "in front of the camera" in msg


def test_not_toml_and_missing_file(tmp_path):
    msg = _err("[scenario\nname=", tmp_path)
    assert "not valid TOML" in msg
    with pytest.raises(S.ScenarioError, match="no such scenario file"):
        S.load(tmp_path / "nope.toml")


def test_urdf_robot_relative_to_the_file(tmp_path):
    urdf = tmp_path / "arm" / "two.urdf"
    urdf.parent.mkdir()
    links = "".join(f'<link name="l{i}"/>' for i in range(4))
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
        f'<origin xyz="0 0 {0.3 if i else 0.0}" rpy="{-1.5708 if i == 1 else 0} 0 0"/><axis xyz="0 0 1"/>'
        f'<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>' for i in range(3))
    urdf.write_text(f'<robot name="three">{links}{joints}</robot>')
    text = f"""
[robot]
urdf = "arm/two.urdf"
base_link = "l0"
tip_link = "l3"
[camera]
hand_eye_xyz_m = [0.0, 0.0, -0.2]
[target]
goal_deg = [0.0, 10.0, 20.0]
[start]
q_deg = [0.0, 0.0, 0.0]
[motion]
joint_noise_std_deg = [0.01, 0.01, 0.01]
"""
    p = tmp_path / "urdf.toml"
    p.write_text(text)
    s = S.load(p)
    assert s.dof == 3 and s.urdf == urdf.resolve()
    direct = vsplan.Robot.from_urdf(str(urdf), "l0", "l3")
    np.testing.assert_allclose(s.target, direct.fk(np.radians([0.0, 10.0, 20.0])), atol=1e-12)
    # The written scenario stands alone: the URDF path is absolute.
    assert str(urdf.resolve()) in s.to_toml()
    msg = _err(text.replace("tip_link = \"l3\"", "tip_link = \"l9\""), tmp_path, "urdf_bad.toml")
    assert "robot.urdf:" in msg and "l9" in msg


@pytest.mark.parametrize("path", sorted(DATA.glob("*.toml")), ids=lambda p: p.stem)
def test_test_scenarios_load(path):
    assert S.load(path).dof == 6


def test_schema_file_is_the_one_the_engine_reads():
    from vsplan import _core

    assert S.SCHEMA_PATH.read_text() == _core.scenario_schema()
    assert _core.scenario_keys() == [f"{s}.{k}" for s, keys in S.SCHEMA.items() for k in keys]


def test_typed_sections_come_from_the_schema():
    """[optimize], [map] and [mujoco] as typed settings, every default the schema's (no default
    written twice), and the physics arm's ranges the schema's."""
    import dataclasses

    from vsplan.mujoco_arm import MujocoSettings

    S = vsplan.scenario.SCHEMA
    sc = vsplan.scenario.load_default()
    o = sc.optimize_settings
    assert (o.candidates, o.max_evaluations) == (S["optimize"]["candidates"].default,
                                                 S["optimize"]["max_evaluations"].default)
    assert o.max_seconds is None and S["optimize"]["max_seconds"].default == 0.0
    assert sc.replace(optimize__max_seconds=2.5).optimize_settings.max_seconds == 2.5
    m = sc.map_settings
    assert (m.candidates, m.max_targets, m.orientation) == tuple(S["map"][k].default
                                                                 for k in ("candidates", "max_targets", "orientation"))
    # Every field of MujocoSettings is a [mujoco] key; the defaults of those with one are the schema's.
    from vsplan import mujoco_arm

    keys = {field: key for key, field in mujoco_arm._FILE_KEYS.items()}
    d = MujocoSettings()
    for f in dataclasses.fields(MujocoSettings):
        assert keys[f.name] in S["mujoco"], f.name
        default = S["mujoco"][keys[f.name]].default
        if default is not None:
            assert getattr(d, f.name) == (tuple(default) if isinstance(default, list) else default), f.name
    s = MujocoSettings.from_scenario(sc)
    assert s.max_stale == sc.raw["mujoco"]["max_stale"]
    s.validate(sc.dof, sc.tau)
    for name, bad, key in (("image_noise", 150.0, "image_noise"), ("settle_periods", 5000, "settle_periods"),
                           ("drive", "torque", "drive"), ("timestep", 0.0, "timestep_s")):
        t = dataclasses.replace(s, **{name: bad})
        with pytest.raises(ValueError, match=f"mujoco.{name}"):
            t.validate(sc.dof, sc.tau)
        with pytest.raises(vsplan.ScenarioError, match=f"mujoco.{key}"):
            sc.replace(**{f"mujoco__{key}": bad})
