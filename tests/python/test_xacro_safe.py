"""Robot descriptions are data unless trusted (issue 26): a hostile .xacro runs no code, reads no
environment variable and no file outside its folder and the package path, through every way in
(Robot.from_urdf, vsplan.urdf, scenarios, `vsplan models`); a refusal names the construct, the file
and the line; trust_xacro=True / --trust-xacro / robot.trust_xacro allow the full language."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

import vsplan
from vsplan import Robot, urdf
from vsplan.cli import main

pytest.importorskip("xacro")

HEAD = '<?xml version="1.0"?>\n<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro">\n'
ARM = """  <link name="base"/><link name="a"/>
  <joint name="j" type="revolute"><parent link="base"/><child link="a"/>
    <origin xyz="0 0 {z}"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>
"""


def xacro_file(folder: Path, body: str, z: str = "0.1", name: str = "evil.xacro") -> Path:
    p = folder / name
    p.write_text(HEAD + body + "\n" + ARM.format(z=z))
    return p


@pytest.fixture
def marker(tmp_path):
    return tmp_path / "ran"


def hostile(marker: Path) -> dict[str, tuple[str, str]]:
    """name -> (xacro body, what the refusal names)."""
    m = str(marker)
    return {
        # xacro: the property's text is not evaluated, ${p} pastes it into $(eval ...), which runs it.
        "eval": (f"<xacro:property name=\"p\" value=\"open('{m}', 'w').close() or 1\"/>\n"
                 "<link name=\"l$(eval ${p})\"/>", "$(eval"),
        "comprehension": ("<xacro:property name=\"x\" value=\"${[c for c in ().__class__.__base__.__subclasses__()]}\"/>"
                          "\n<link name=\"l${x}\"/>", ".__class__"),
        "nested": ("<link name=\"l${[python.vars(math) for i in [1]]}\"/>", "vars"),
        "type": ("<link name=\"l${python.type(1)}\"/>", "type"),
        "env": ("<link name=\"l$(env HOME)\"/>", "$(env"),
        "optenv": ("<link name=\"l$(optenv HOME none)\"/>", "$(optenv"),
        "cwd": ("<link name=\"l$(cwd)\"/>", "$(cwd"),
        "lambda": ("<link name=\"l${(lambda: 1)()}\"/>", "lambda"),
        "big": ("<link name=\"l${'a' * 10**9}\"/>", "*"),
        "power": ("<link name=\"l${10**10**10}\"/>", "**"),
        "many": ("<link name=\"l${len([[0] * 10**6 for i in range(10**6)])}\"/>", "more than"),
        "format": ("<link name=\"l${'x'.format(1)}\"/>", ".format"),
    }


@pytest.mark.parametrize("case", list(hostile(Path("m"))))
def test_hostile_xacro_is_refused_naming_the_construct_and_line(tmp_path, marker, case, monkeypatch):
    monkeypatch.setenv("HOME", "/secret-home-value")
    body, needle = hostile(marker)[case]
    path = xacro_file(tmp_path, body)
    with pytest.raises(ValueError) as e:
        Robot.from_urdf(path, "base", "a")
    msg = str(e.value)
    assert "refused" in msg and str(path) in msg and needle in msg, msg
    assert "line 3" in msg or "line 4" in msg or case in ("big", "power", "many"), msg
    assert "trust_xacro" in msg and "\n" not in msg
    assert "secret-home-value" not in msg
    assert not marker.exists()


def test_includes_and_yaml_outside_the_folder_and_the_search_path_are_refused(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "secret.xacro").write_text(HEAD + '<link name="stolen"/></robot>')
    (outside / "secret.yaml").write_text("name: stolen\n")
    folder = tmp_path / "robot"
    folder.mkdir()
    (folder / "ok.yaml").write_text("z: 0.25\n")
    inc = xacro_file(folder, f'<xacro:include filename="{outside / "secret.xacro"}"/>')
    with pytest.raises(ValueError, match=r"refused at '.*evil.xacro' line 3: the file '.*secret.xacro' is outside"):
        urdf.read(inc)
    rel = xacro_file(folder, '<xacro:include filename="../outside/secret.xacro"/>', name="rel.xacro")
    with pytest.raises(ValueError, match=r"is outside the xacro file's folder and the package search path"):
        urdf.read(rel)
    yml = xacro_file(folder, f"<xacro:property name=\"y\" value=\"${{xacro.load_yaml('{outside / 'secret.yaml'}')}}\"/>"
                             "<link name=\"${y['name']}\"/>", name="yaml.xacro")
    with pytest.raises(ValueError, match=r"secret.yaml' is outside"):
        urdf.read(yml)
    # A symbolic link inside the folder to a file outside is outside too.
    (folder / "link.xacro").symlink_to(outside / "secret.xacro")
    via_link = xacro_file(folder, '<xacro:include filename="link.xacro"/>', name="via.xacro")
    with pytest.raises(ValueError, match=r"is outside"):
        urdf.read(via_link)
    # Allowed: a YAML file in the folder, and the outside folder once it is on the search path.
    good = xacro_file(folder, "<xacro:property name=\"y\" value=\"${xacro.load_yaml('ok.yaml')}\"/>", z="${y['z']}",
                      name="good.xacro")
    assert Robot.from_urdf(good, "base", "a").fk([0.0])[2, 3] == pytest.approx(0.25)
    assert "stolen" in urdf.read(inc, package_path=outside).xml


def test_a_fifo_or_device_included_is_refused_at_once(tmp_path):
    fifo = tmp_path / "pipe.xacro"
    os.mkfifo(fifo)
    path = xacro_file(tmp_path, '<xacro:include filename="pipe.xacro"/>')
    with pytest.raises(ValueError, match=r"pipe.xacro: not a regular file"):
        urdf.read(path)
    with pytest.raises(ValueError, match=r"pipe.xacro: not a regular file"):
        urdf.read(fifo)


def test_trusted_files_get_the_full_language(tmp_path, marker, monkeypatch):
    monkeypatch.setenv("VSPLAN_TEST_Z", "0.5")
    path = xacro_file(tmp_path, f"<xacro:property name=\"p\" value=\"open('{marker}', 'w').close() or 1\"/>"
                                "<xacro:if value=\"$(eval ${p})\"></xacro:if>", z="$(env VSPLAN_TEST_Z)")
    robot = Robot.from_urdf(path, "base", "a", trust_xacro=True)
    assert marker.exists() and robot.fk([0.0])[2, 3] == pytest.approx(0.5)
    marker.unlink()
    with urdf.trusting():
        assert "0.5" in urdf.read(path).xml
    assert marker.exists()
    with pytest.raises(ValueError, match="trust_xacro: expected True or False"):
        urdf.read(path, trust_xacro="yes")


def test_the_safe_language_expands_real_descriptions(tmp_path):
    """What real xacro files use still works: math, properties, macros, conditionals, string
    methods, comprehensions, YAML tables, $(arg), $(find), $(dirname)."""
    body = """<xacro:arg name="n" default="3"/>
  <xacro:property name="d" value="${radians(90) / pi * 0.2}"/>
  <xacro:property name="names" value="${[ 'p' + str(i) for i in range(int('$(arg n)')) if i % 2 == 0 ]}"/>
  <xacro:property name="t" value="${dict(a=1, b=[1, 2])}"/>
  <xacro:macro name="m" params="k:=1 *inner"><link name="m_${k}"/></xacro:macro>
  <xacro:m k="${len(names)}"><x/></xacro:m>
  <xacro:if value="${t['b'][1] == 2 and 'A'.lower() in 'abc'}"><link name="${'-'.join(names).upper()}"/></xacro:if>
  <link name="${'x_y'.split('_')[1]}_${math.floor(2.7)}_${python.abs(-2)}_${max(1, 4)}"/>
  <link name="dir_${'$(dirname)'.endswith('0') or 'x'}"/>"""
    path = xacro_file(tmp_path, body, z="${d}")
    xml = urdf.read(path).xml
    for name in ("m_2", "P0-P2", "y_2_2_4", "dir_"):
        assert f'name="{name}' in xml, xml
    assert '<origin xyz="0 0 0.1"/>' in xml


def test_the_shipped_xacro_test_arm_still_expands():
    data = Path(__file__).resolve().parents[1] / "data" / "xacro"
    robot = Robot.from_urdf(data / "packages" / "so_arm_description" / "urdf" / "arm.xacro", "base_link",
                            "gripper_frame", package_path=data / "packages")
    assert robot.dof == 5


def test_macro_bombs_are_bounded(tmp_path, monkeypatch):
    from vsplan import _xacro_safe

    monkeypatch.setattr(_xacro_safe, "MAX_MACRO_CALLS", 500)   # the default's 100000 take a while
    levels = "".join(f'<xacro:macro name="m{i}"><xacro:m{i - 1}/><xacro:m{i - 1}/><xacro:m{i - 1}/><xacro:m{i - 1}/>'
                     f'<xacro:m{i - 1}/><xacro:m{i - 1}/><xacro:m{i - 1}/><xacro:m{i - 1}/></xacro:macro>'
                     for i in range(1, 8))
    path = xacro_file(tmp_path, '<xacro:macro name="m0"><x/></xacro:macro>' + levels + "<xacro:m7/>")
    with pytest.raises(ValueError, match=r"macro calls more than 500 in one expansion"):
        urdf.read(path)


SCENARIO = """
[robot]
urdf = "{urdf}"
base_link = "base"
tip_link = "a"
{extra}
[camera]
hand_eye_xyz_m = [0.0, 0.0, -0.15]
[target]
xyz_m = [0.0, 0.0, 0.5]
[start]
q_deg = [0.0]
[motion]
tau_s = 0.05
joint_noise_std_deg = [0.02]
[tolerance]
half_width_mm = [3.0, 3.0, 3.0]
"""


def test_scenarios_and_commands_refuse_a_hostile_robot(tmp_path, marker, capsys):
    path = xacro_file(tmp_path, f"<xacro:property name=\"p\" value=\"open('{marker}', 'w').close() or 1\"/>"
                                "<xacro:if value=\"$(eval ${p})\"></xacro:if>")
    sc = tmp_path / "s.toml"
    sc.write_text(SCENARIO.format(urdf=path, extra=""))
    with pytest.raises(vsplan.scenario.ScenarioError, match=r"s.toml:3: robot.urdf: .*refused at '.*evil.xacro' line 3: \$\(eval"):
        vsplan.scenario.load(sc)
    for argv in (["models", "--urdf", str(path)], ["plan", str(sc), "-o", str(tmp_path / "out")],
                 ["calibrate", "joints", str(tmp_path / "none.csv"), "--scenario", str(sc)],
                 ["map", str(sc), "-o", str(tmp_path / "out")]):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert "refused" in err and "$(eval" in err and len(err.strip().splitlines()) == 1, err
    assert not marker.exists()
    # Trusted through the key, the Python API and the command line: the file's code runs.
    sc.write_text(SCENARIO.format(urdf=path, extra="trust_xacro = true"))
    assert vsplan.scenario.load(sc).trust_xacro and marker.exists()
    marker.unlink()
    sc.write_text(SCENARIO.format(urdf=path, extra=""))
    assert vsplan.scenario.load(sc, trust_xacro=True).robot().dof == 1 and marker.exists()
    marker.unlink()
    assert main(["models", "--urdf", str(path), "--trust-xacro", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["urdf"]["chains"][0]["dof"] == 1
    assert marker.exists()
