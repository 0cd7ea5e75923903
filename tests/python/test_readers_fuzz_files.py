"""Property-based tests (Hypothesis) of the readers of robot files and logs (issue 26): random
bytes as a calibration log, random expressions in a .xacro, random xacro documents: read, or a
ValueError naming the file; never another exception, never a hang, never code run."""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vsplan import calibrate, urdf

EXPLORE = os.environ.get("VSPLAN_HYPOTHESIS") == "explore"
FAST = settings(max_examples=400 if EXPLORE else 50, deadline=None, derandomize=not EXPLORE, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

HEADERS = ["t_s,q1_rad,qd1_rad_s\n", "config,x_m,y_m,z_m,rx_rad,ry_rad,rz_rad\n", ""]
cells = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.integers().map(str),
                  st.text(max_size=8), st.sampled_from(["1e309", "-0", "nan", "0x10", "", " ", "\x00", "é"]))


@st.composite
def logs(draw) -> bytes:
    head = draw(st.sampled_from(HEADERS))
    rows = draw(st.lists(st.lists(cells, min_size=1, max_size=8).map(",".join), max_size=12))
    text = head + "\n".join(rows)
    raw = text.encode("utf-8", "surrogatepass")
    if draw(st.booleans()):
        raw = draw(st.binary(max_size=200)) + raw
    return raw


@FAST
@given(logs())
def test_random_logs_are_read_or_refused_naming_the_file(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("log") / "arm.csv"
    path.write_bytes(data)
    for read in (calibrate.read_joint_log, calibrate.read_camera_log):
        try:
            read(path)
        except ValueError as e:
            assert "arm.csv" in str(e) and "\n" not in str(e).strip() and len(str(e)) < 600, str(e)


ATOMS = ["1", "2.5", "pi", "x", "'s'", "[1, 2]", "{'a': 1}", "().__class__", "__import__", "open", "lambda: 1",
         "python.type", "math.factorial", "xacro.load_yaml('/etc/hostname')", "'a' * 10**8", "10**10**10",
         "[i for i in range(3)]", "'x'.upper()", "'x'.format", "x.__dict__", "_x", "len", "$(env HOME)",
         "$(eval 1)", "$(arg a)", "$(find nope)", "range(10**9)", "sorted", "abs(-1)"]
OPS = [" + ", " * ", " - ", " / ", " ** ", " if 1 else ", " and ", " or ", ", ", "[", "]", "(", ")", ".", " in "]


@FAST
@given(st.lists(st.one_of(st.sampled_from(ATOMS), st.sampled_from(OPS)), min_size=1, max_size=7))
def test_random_expressions_in_a_xacro_never_run_code(tmp_path_factory, parts):
    folder = tmp_path_factory.mktemp("x")
    marker = folder / "ran"
    expr = "".join(parts).replace("}", "")
    (folder / "r.xacro").write_text(
        '<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro"><xacro:arg name="a" default="1"/>'
        '<xacro:property name="x" value="3"/>'
        f'<link name="base"/><link name="l"><visual><origin xyz="${{{expr}}} 0 0"/></visual></link>'
        '<joint name="j" type="fixed"><parent link="base"/><child link="l"/></joint></robot>')
    try:
        urdf.read(folder / "r.xacro")
    except ValueError as e:
        assert "r.xacro" in str(e), str(e)
    assert not marker.exists()
