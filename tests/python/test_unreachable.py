"""An unreachable target explained (issue 25): when the capture pose is reached only outside the
joint limits the message names the joint, its value and its limits (it said "IK failed ... inside
the joint limits; best residual 1e-17 m"); from the command line it also names the scenario file
and the [target] key."""

from __future__ import annotations

import re

import numpy as np
import pytest

import vsplan
from vsplan import scenario
from vsplan.cli import main


def test_a_pose_reached_only_outside_the_limits_names_the_joint():
    sc = scenario.load_default()
    model = sc.model()
    robot = model.robot
    q_goal = sc.q_goal
    # Every joint limited to a few degrees about the goal but joint 5, whose range stops 20 deg
    # short of it: each IK solution of the pose has joint 5 outside its limits.
    lim = np.column_stack([q_goal - np.radians(5.0), q_goal + np.radians(5.0)])
    lim[4] = [q_goal[4] + np.radians(20.0), q_goal[4] + np.radians(60.0)]
    tight = robot.with_joint_limits(lim)
    m = vsplan.Model(tight, model.camera, model.target, model.joint_noise_std, model.tau)
    q_start = np.clip(sc.q_start, lim[:, 0], lim[:, 1])
    with pytest.raises(ValueError) as e:
        vsplan.plan(m, q_start, sc.box(), candidates=1, seed=1, check_runs=0)
    msg = str(e.value)
    assert "unreachable" in msg and "only outside the joint limits" in msg, msg
    found = re.search(r"joint (\d) '([^']*)' at (-?\d+\.\d) deg, outside its limits \[(-?\d+\.\d) deg, (-?\d+\.\d) deg\]", msg)
    assert found, msg
    j = int(found.group(1)) - 1
    assert j == 4 and found.group(2) == robot.joint_names[4]
    value, lo, hi = (float(found.group(k)) for k in (3, 4, 5))
    assert not lo <= value <= hi
    assert abs(lo - np.degrees(lim[4, 0])) < 0.06 and abs(hi - np.degrees(lim[4, 1])) < 0.06
    # The value is where the pose is reached: the goal's joint 5 (or a turn away from it).
    assert min(abs(value - np.degrees(q_goal[4]) + 360 * k) for k in (-1, 0, 1)) < 0.5


def test_the_command_line_names_the_file_and_the_key(tmp_path, capsys):
    text = scenario.default_path().read_text()
    text = text.replace("goal_deg = [86.0, 52.17, -158.17, -8.0, -82.0, 0.0]", "xyz_m = [2.5, 0.0, 0.3]")
    path = tmp_path / "far.toml"
    path.write_text(text)
    assert main(["plan", str(path), "--candidates", "1", "--check", "0", "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "target.xyz_m" in err and "unreachable" in err, err
    assert len(err.strip().splitlines()) == 1
