"""Property-based tests of the readers (Hypothesis): generated bad scenario documents and
trajectory CSVs get a ScenarioError / ValueError naming the input from Python, exit 2 from the
command line, an error string naming the file from the C interface; never another exception.

Bounded in time: a fixed number of examples per property, derandomized so that CI is
reproducible. VSPLAN_HYPOTHESIS=explore runs many more, randomly, to find the next bug."""

from __future__ import annotations

import io
import os
import re
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vsplan import cli, report
from vsplan import scenario as S

from conftest import c_create

EXPLORE = os.environ.get("VSPLAN_HYPOTHESIS") == "explore"
FAST = settings(max_examples=1000 if EXPLORE else 60, deadline=None, derandomize=not EXPLORE, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
SLOW = settings(FAST, max_examples=200 if EXPLORE else 15)

BASE = {
    "scenario": {"name": "fuzz", "seed": 3},
    "robot": {"model": "puma560"},
    "camera": {"hand_eye_xyz_m": [0.0, 0.05, -0.15]},
    "target": {"goal_deg": [86.0, 52.17, -158.17, -8.0, -82.0, 0.0]},
    "start": {"q_deg": [85.4, 76.4, -156.0, -14.2, -80.8, -3.4]},
    "motion": {"tau_s": 0.05, "joint_noise_std_deg": [0.01, 0.05, 0.03, 0.02, 0.01, 0.02]},
    "planner": {"candidates": 1, "method": "truncation", "goal": "goal_deg"},
    "montecarlo": {"runs": 0, "threads": 1},
}
KEYS = [(s, k) for s, keys in S.SCHEMA.items() for k in keys]

# TOML values of every kind, including the awkward ones (huge integers, nan, inf, control
# characters, empty and nested arrays, inline tables).
scalars = st.one_of(
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=20),
    st.booleans(),
)
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=8),
                                                        st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                      max_leaves=20)
names = st.one_of(st.sampled_from([k for _, k in KEYS] + list(S.SCHEMA)), st.text(min_size=1, max_size=12))


@st.composite
def documents(draw) -> str:
    """The base scenario with a few keys set to random values, some deleted, some added."""
    doc = {s: dict(v) for s, v in BASE.items()}
    for _ in range(draw(st.integers(1, 4))):
        action = draw(st.sampled_from(["set", "set", "delete", "add"]))
        if action == "set":
            sec, key = draw(st.sampled_from(KEYS))
            doc.setdefault(sec, {})[key] = draw(values)
        elif action == "delete":
            sec = draw(st.sampled_from(sorted(doc)))
            if doc[sec]:
                doc[sec].pop(draw(st.sampled_from(sorted(doc[sec]))))
        else:
            sec = draw(st.one_of(st.sampled_from(list(S.SCHEMA)), names))
            doc.setdefault(sec, {})[draw(names)] = draw(values)
    return S._dump(doc)


def raw_text() -> st.SearchStrategy[str]:
    """Text that is mostly TOML-shaped: pieces of a scenario and random characters."""
    pieces = st.sampled_from(["[scenario]", "[robot]", "[motion]", "[[x]]", "tau_s", "=", " = ", "[", "]", "{", "}",
                              '"', "'''", '"""', ",", ".", "#", "\n", "1e30", "nan", "-inf", "0x1F", "2022-01-01",
                              "true", "\\u0000", "\r\n", "\t", "model = \"puma560\""])
    return st.lists(st.one_of(pieces, st.text(max_size=4)), max_size=40).map("".join)


def scenario_verdict(text: str, source: str = "fuzz.toml"):
    """Load from text: a Scenario or a ScenarioError naming the source, nothing else."""
    try:
        return S.loads(text, source=source)
    except S.ScenarioError as e:
        msg = str(e)
        assert msg.startswith(source + ":") or msg.startswith(source + " "), msg
        assert "\n" not in msg, msg
        return e


@FAST
@given(documents())
def test_generated_scenarios_are_loaded_or_refused_naming_the_file(text):
    scenario_verdict(text)


@FAST
@given(raw_text())
def test_random_text_is_refused_naming_the_file(text):
    scenario_verdict(text)


@SLOW
@given(doc=documents())
def test_command_line_and_c_interface_agree_on_generated_files(doc, tmp_path_factory, c_lib):
    folder = tmp_path_factory.mktemp("fuzz")
    path = folder / "doc.toml"
    path.write_text(doc, encoding="utf-8")
    verdict = scenario_verdict(doc, source=str(path))
    ok, cmsg = c_create(c_lib, path)
    if isinstance(verdict, S.ScenarioError):
        assert not ok, f"accepted by the C interface: {verdict}"
        assert cmsg.split(": ", 1)[1] == str(verdict), (cmsg, str(verdict))
        err, out = io.StringIO(), io.StringIO()
        with redirect_stderr(err), redirect_stdout(out):
            code = cli.main(["plan", str(path), "--json", "--output", str(folder / "out")])
        assert code == 2, err.getvalue()
        assert str(path) in err.getvalue() and len(err.getvalue().strip().splitlines()) == 1
    else:
        # Loadable in Python: the C interface reads the same values (it may still refuse to
        # build a controller on them, e.g. an IK failure, but never as a reading error).
        assert ok or "controller" in cmsg or "trajectory" in cmsg, cmsg


@SLOW
@given(st.text(max_size=60))
def test_any_description_round_trips(description):
    sc = S.loads(S._dump(BASE))
    again = S.loads(sc.replace(scenario__description=description).to_toml())
    assert again.description == description


# ---------------------------------------------------------------- trajectory CSV

cells = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**20, 10**20).map(str),
    st.sampled_from(["", " ", "nan", "NaN", "-inf", "t_s", "q1_rad", "1e400", "+1", "--1", "0x10", "1,5", "\ufeff0", "é"]),
    st.text(max_size=5),
)


@st.composite
def csv_texts(draw) -> str:
    width = draw(st.integers(1, 8))
    rows = draw(st.lists(st.lists(cells, min_size=width, max_size=width), max_size=6))
    if draw(st.booleans()):
        rows.insert(0, ["t_s"] + [f"q{i}_rad" for i in range(1, width)])
    sep = draw(st.sampled_from([",", ",", ";", "\t"]))
    end = draw(st.sampled_from(["\n", "\r\n", "\r"]))
    bom = draw(st.sampled_from(["", "\ufeff"]))
    return bom + end.join(sep.join(r) for r in rows) + draw(st.sampled_from(["", end]))


def csv_verdict(path: Path, dof: int, tau: float):
    try:
        q = report.read_trajectory(path, dof, tau)
    except ValueError as e:
        assert str(path) in str(e) and "\n" not in str(e), str(e)
        return e
    assert q.shape[1] == dof and q.shape[0] >= 2 and np.all(np.isfinite(q))
    return q


@FAST
@given(text=csv_texts(), dof=st.integers(1, 7))
def test_generated_csv_files_are_read_or_refused_naming_the_file(text, dof, tmp_path_factory):
    path = tmp_path_factory.mktemp("csv") / "t.csv"
    path.write_bytes(text.encode("utf-8", "surrogatepass"))
    csv_verdict(path, dof, 0.05)


@SLOW
@given(text=csv_texts())
def test_c_interface_reads_csv_files_as_python_does(text, tmp_path_factory, c_lib):
    path = tmp_path_factory.mktemp("csv") / "t.csv"
    path.write_bytes(text.encode("utf-8", "surrogatepass"))
    verdict = csv_verdict(path, 6, 0.05)
    ok, cmsg = c_create(c_lib, S.default_path(), path)
    if isinstance(verdict, ValueError):
        assert not ok and cmsg.split(": ", 1)[1] == str(verdict), (cmsg, str(verdict))
    elif not ok:
        # Read, but not a trajectory a controller may be built on (it jumps, for example).
        assert str(path) in cmsg or "q_traj" in cmsg or "trajectory" in cmsg, cmsg


@FAST
@given(data=st.binary(max_size=200))
def test_random_bytes_are_refused_or_read(data, tmp_path_factory):
    folder = tmp_path_factory.mktemp("bytes")
    (folder / "t.csv").write_bytes(data)
    csv_verdict(folder / "t.csv", 2, 0.05)
    (folder / "s.toml").write_bytes(data)
    with pytest.raises(S.ScenarioError, match=re.escape(str(folder / "s.toml"))):
        S.load(folder / "s.toml")
