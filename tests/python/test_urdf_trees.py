"""URDF files that are not the serial arms the engine models (issue 26): closed loops and links
with several parents refused by name before anything walks them; floating, planar and mimic
joints and zero axes refused by the one check both `Robot.from_urdf` and `vsplan models` ask, so
that `vsplan models` lists exactly the chains `from_urdf` builds; deep trees without recursion;
URDF files read like every input (regular file, size, encoding). Hypothesis: random trees."""

from __future__ import annotations

import json
import os
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vsplan import Robot, urdf
from vsplan.cli import main

LIMIT = '<limit lower="-1" upper="1" effort="1" velocity="1"/>'


def joint(name, parent, child, kind="revolute", axis="0 0 1", extra=""):
    lim = LIMIT if kind in ("revolute", "prismatic") else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="0 0 0.1"/><axis xyz="{axis}"/>{lim}{extra}</joint>\n')


def robot(links, joints):
    return ('<robot name="t">\n' + "".join(f'<link name="{l}"/>\n' for l in links) + "".join(joints) + "</robot>\n")


def test_a_closed_loop_is_refused_by_name_everywhere(tmp_path, capsys):
    # b -> c -> b: each link one parent, the root r does not reach the loop.
    loop = robot(["r", "a", "b", "c"], [joint("j1", "r", "a"), joint("j2", "b", "c"), joint("j3", "c", "b")])
    # a has two parents: r (j1) and b (j3).
    two = robot(["r", "a", "b"], [joint("j1", "r", "a"), joint("j2", "a", "b"), joint("j3", "b", "a")])
    own = robot(["r", "a"], [joint("j1", "r", "a"), joint("j2", "a", "a")])
    for xml, match in ((loop, r"line \d+: joint 'j\d': a closed loop through link '[bc]'"),
                       (two, r"line 7: joint 'j3': link 'a' already has a parent, joint 'j1' \(line 5\)"),
                       (own, r"joint 'j2': link 'a' is its own parent")):
        for call in (lambda: Robot.from_urdf_string(xml, "r", "a"), lambda: urdf.chains(xml, "loop.urdf")):
            with pytest.raises(ValueError, match=match):
                call()
        path = tmp_path / "loop.urdf"
        path.write_text(xml)
        assert main(["models", "--urdf", str(path)]) == 2
        err = capsys.readouterr().err
        assert "a URDF is a tree" in err and len(err.strip().splitlines()) == 1


def test_mimic_floating_planar_and_zero_axis_joints_cut_the_chains():
    xml = robot(["world", "base", "l1", "l2", "finger", "tool", "p", "z"],
                [joint("float", "world", "base", "floating"), joint("a", "base", "l1"), joint("b", "l1", "l2"),
                 joint("fing", "l2", "finger", extra='<mimic joint="b" multiplier="1"/>'),
                 joint("t", "l2", "tool", "fixed"), joint("plan", "l2", "p", "planar"),
                 joint("zero", "l1", "z", axis="0 0 0")])
    found = urdf.chains(xml)
    assert [(c.base_link, c.tip_link, [n for n, _ in c.joints]) for c in found] == [("base", "l2", ["a", "b"])]
    assert found[0].tool_frames == ["tool"]
    # Exactly what from_urdf builds: the listed chain, and nothing through a refused joint.
    assert Robot.from_urdf_string(xml, "base", "l2").dof == 2
    for base, tip, match in (("world", "l2", r"joint 'float' is floating"), ("base", "finger", r"joint 'fing' mimics joint 'b'"),
                             ("base", "p", r"joint 'plan' is planar"), ("base", "z", r"joint 'zero'.*non-zero finite axis")):
        with pytest.raises(ValueError, match=match):
            Robot.from_urdf_string(xml, base, tip)
    notes = urdf.refused_joints(xml)
    assert len(notes) == 4 and any("mimics" in n for n in notes)


def test_3000_fixed_joints_without_a_recursion_limit(tmp_path, capsys):
    n = 3000
    links = ["base", "l0"] + [f"f{i}" for i in range(n)]
    joints = [joint("a", "base", "l0")] + [joint(f"x{i}", "l0" if i == 0 else f"f{i - 1}", f"f{i}", "fixed")
                                           for i in range(n)]
    xml = robot(links, joints)
    t0 = time.perf_counter()
    found = urdf.chains(xml)
    assert len(found) == 1 and len(found[0].tool_frames) == n
    assert Robot.from_urdf_string(xml, "base", f"f{n - 1}").dof == 1
    path = tmp_path / "deep.urdf"
    path.write_text(xml)
    assert main(["models", "--urdf", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["urdf"]["chains"][0]["dof"] == 1
    assert time.perf_counter() - t0 < 20


@pytest.mark.parametrize("kind", ["fifo", "device", "folder", "large", "utf16", "missing"])
def test_urdf_files_are_read_like_every_input(tmp_path, kind, capsys):
    path = tmp_path / "arm.urdf"
    if kind == "fifo":
        os.mkfifo(path)
        match = "not a regular file"
    elif kind == "device":
        path = "/dev/zero"
        match = "not a regular file"
    elif kind == "folder":
        path.mkdir()
        match = "is a folder"
    elif kind == "large":
        with open(path, "wb") as f:
            f.truncate(17 << 20)
        match = "URDF file too large: more than 16 MiB"
    elif kind == "utf16":
        path.write_bytes(robot(["a"], []).encode("utf-16"))
        match = "not UTF-8 text.*UTF-16"
    else:
        match = "no such URDF file"
    t0 = time.perf_counter()
    for call in (lambda: Robot.from_urdf(path, "a", "b"), lambda: urdf.read(path)):
        with pytest.raises(ValueError, match=match) as e:
            call()
        assert str(path) in str(e.value)
    assert main(["models", "--urdf", str(path)]) == 2
    assert str(path) in capsys.readouterr().err
    assert time.perf_counter() - t0 < 5


# ---------------------------------------------------------------- Hypothesis: random trees

KINDS = ["revolute", "continuous", "prismatic", "fixed", "floating", "planar", "mimic", "zero"]


@st.composite
def trees(draw):
    n = draw(st.integers(min_value=1, max_value=14))
    parents = [draw(st.integers(min_value=0, max_value=i)) for i in range(n)]  # link i+1's parent
    kinds = [draw(st.sampled_from(KINDS)) for _ in range(n)]
    joints = []
    for i, (p, k) in enumerate(zip(parents, kinds)):
        extra = '<mimic joint="j0"/>' if k == "mimic" and i > 0 else ""
        kind = {"mimic": "revolute", "zero": "revolute"}.get(k, k)
        joints.append(joint(f"j{i}", f"l{p}", f"l{i + 1}", kind, "0 0 0" if k == "zero" else "0 1 0", extra))
    order = draw(st.permutations(joints))
    return robot([f"l{i}" for i in range(n + 1)], order)


@settings(max_examples=60, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(trees())
def test_models_lists_exactly_what_from_urdf_builds(xml):
    found = urdf.chains(xml)
    listed = {(c.base_link, c.tip_link) for c in found}
    for c in found:
        r = Robot.from_urdf_string(xml, c.base_link, c.tip_link)
        assert r.dof == c.dof and r.joint_names == [n for n, _ in c.joints]
        for tool in c.tool_frames:
            assert Robot.from_urdf_string(xml, c.base_link, tool).dof == c.dof
        np.testing.assert_allclose(r.fk(np.zeros(r.dof))[3], [0, 0, 0, 1])
    # A chain from_urdf builds that ends a movable run is listed (no chain is missed).
    rows = {name: (par, kind, problem) for name, par, _, kind, problem in __import__("vsplan")._core.urdf_links(xml)}
    for name, (par, kind, problem) in rows.items():
        if not par or kind == "fixed" or problem:
            continue
        has_child = any(p == name and not pr for p, k, pr in rows.values())
        if has_child:
            continue
        assert any(tip == name for _, tip in listed), (name, listed)


@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(st.binary(max_size=400) | st.text(max_size=400).map(lambda s: s.encode("utf-8", "surrogatepass")))
def test_random_bytes_as_a_urdf_are_refused_naming_the_file(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("u") / "x.urdf"
    path.write_bytes(data)
    try:
        urdf.describe(path)
    except ValueError as e:
        assert "x.urdf" in str(e)


def test_the_c_interface_refuses_a_closed_loop_by_name(tmp_path, c_lib):
    """vsplan_controller_create returned NULL with 'std::bad_alloc' (under a memory cap; a host
    controller without one would take all memory): now the loop is named."""
    from conftest import c_create

    loop = robot(["r", "a", "b", "c"], [joint("j1", "r", "a"), joint("j2", "b", "c"), joint("j3", "c", "b")])
    (tmp_path / "loop.urdf").write_text(loop)
    (tmp_path / "s.toml").write_text(
        '[robot]\nurdf = "loop.urdf"\nbase_link = "r"\ntip_link = "a"\n[camera]\nhand_eye_xyz_m = [0.0, 0.0, -0.15]\n'
        "[target]\nxyz_m = [0.0, 0.0, 0.5]\n[start]\nq_deg = [0.0]\n[motion]\ntau_s = 0.05\n"
        "joint_noise_std_deg = [0.02]\n[tolerance]\nhalf_width_mm = [3.0, 3.0, 3.0]\n")
    ok, err = c_create(c_lib, tmp_path / "s.toml")
    assert not ok and "a closed loop through link" in err and "bad_alloc" not in err, err
