"""One scenario reader: the same bad files get the same verdict and the same dotted key (and
line) from `vsplan plan` and from the C interface's vsplan_controller_create (through ctypes,
loading the installed libvsplan.so), over a set of files generated from the schema."""

from __future__ import annotations

import io
import math
import re
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest

import vsplan
from vsplan import cli
from vsplan import scenario as S
from vsplan.toml_edit import toml_value

from conftest import c_create


@pytest.fixture(scope="module")
def lib(c_lib):
    return c_lib


# A valid scenario as a table, in file units: the paper's capture, cut to one candidate.
def base_table() -> dict:
    return {
        "scenario": {"name": "parity", "seed": 4},
        "robot": {"model": "puma560"},
        "camera": {"hand_eye_xyz_m": [0.0, 0.05, -0.15]},
        "target": {"goal_deg": [86.0, 52.17, -158.17, -8.0, -82.0, 0.0]},
        "start": {"q_deg": [85.4, 76.4, -156.0, -14.2, -80.8, -3.4]},
        "motion": {"tau_s": 0.05, "joint_noise_std_deg": [0.01, 0.05, 0.03, 0.02, 0.01, 0.02],
                   "max_joint_speed_deg_s": [20.0, 20.0, 20.0, 30.0, 30.0, 30.0]},
        "planner": {"candidates": 1, "method": "truncation", "goal": "goal_deg"},
        "pbvs": {"steps": 20},
        "montecarlo": {"runs": 0, "traces": 0, "threads": 1},
    }


def model_table(name: str) -> dict:
    """A valid scenario for a shipped model: the capture pose at the middle of the joint
    ranges (clipped to +-90 deg), the start 3 deg away on every joint, the camera behind the tool."""
    robot = vsplan.models.load(name)
    lim = np.degrees(np.asarray(robot.joint_limits))
    goal = np.clip(lim.mean(axis=1), -90, 90) + 20.0
    goal = np.minimum(goal, lim[:, 1] - 5)
    t = base_table()
    t["robot"] = {"model": name}
    t["camera"] = {"hand_eye_xyz_m": [0.0, 0.0, -0.15]}
    t["target"] = {"goal_deg": [round(float(g), 3) for g in goal]}
    t["start"] = {"q_deg": [round(float(g) - 3.0, 3) for g in goal]}
    t["motion"] = {"tau_s": 0.05, "joint_noise_std_deg": [0.01] * robot.dof}
    return t


def with_value(key: str, value) -> dict:
    sec, name = key.split(".")
    t = base_table()
    t.setdefault(sec, {})[name] = value
    return t


def without(key: str) -> dict:
    sec, name = key.split(".")
    t = base_table()
    t.get(sec, {}).pop(name, None)
    return t


class Raw(str):
    """TOML text for a value, written as is (values the writer would not produce)."""


def dump(table: dict) -> str:
    out = []
    for sec, keys in table.items():
        if not isinstance(keys, dict):
            out.insert(0, f"{sec} = {keys if isinstance(keys, Raw) else toml_value(keys)}")
            continue
        out.append(f"\n[{sec}]")
        for k, v in keys.items():
            out.append(f"{k} = {v if isinstance(v, Raw) else toml_value(v)}")
    return "\n".join(out) + "\n"


def cases() -> list[tuple[str, str, str | None]]:
    """(name, TOML text, the dotted key the error must name, or None for a valid file)."""
    out: list[tuple[str, str, str | None]] = []
    for sec, keys in S.SCHEMA.items():
        for name, k in keys.items():
            key = f"{sec}.{name}"
            # Misspelt: the last letter dropped.
            out.append((f"{key}-misspelt", dump(with_value(f"{sec}.{name[:-1]}", 1)), f"{sec}.{name[:-1]}"))
            wrong = {"str": 5, "int": "three", "float": "fast", "bool": 1, "vec": 2.5, "matrix": 1.0,
                     "table": 3}[k.kind]
            out.append((f"{key}-type", dump(with_value(key, wrong)), key))
            if k.required:
                out.append((f"{key}-missing", dump(without(key)), key))
            if k.kind in ("int", "float"):
                if k.min is not None:
                    out.append((f"{key}-below", dump(with_value(key, k.min - 1)), key))
                if k.max is not None:
                    big = Raw(f"{float(k.max) * 10 + 10:.6g}") if k.kind == "int" else k.max * 2 + 1
                    out.append((f"{key}-above", dump(with_value(key, big)), key))
                if k.positive:
                    out.append((f"{key}-zero", dump(with_value(key, 0)), key))
                if k.kind == "float":
                    out.append((f"{key}-nan", dump(with_value(key, Raw("nan"))), key))
                    out.append((f"{key}-inf", dump(with_value(key, Raw("-inf"))), key))
                else:
                    out.append((f"{key}-fraction", dump(with_value(key, 2.5)), key))
            if k.kind == "vec":
                n = 6 if k.length == "dof" else int(k.length or 3)   # any length: 3 as good
                good = [0.01] * n
                short = good[:-1]
                out.append((f"{key}-length", dump(with_value(key, short)), key))
                out.append((f"{key}-element", dump(with_value(key, [*good[:1], "x", *good[2:]])), f"{key}[1]"))
                out.append((f"{key}-nan-element", dump(with_value(key, Raw("[" + ", ".join(["nan"] * n) + "]"))),
                            f"{key}[0]"))
                if k.positive or k.min is not None:
                    out.append((f"{key}-negative", dump(with_value(key, [*good[:1], -1.0, *good[2:]])), f"{key}[1]"))
            if k.choices:
                out.append((f"{key}-bogus", dump(with_value(key, "bogus")), key))
            if k.nonempty:
                out.append((f"{key}-empty", dump(with_value(key, "")), key))
    # Whole-file problems.
    t = base_table()
    t["planer"] = {"candidates": 3}
    out.append(("unknown-section", dump(t), "[planer]"))
    t = base_table()
    t["runs"] = 3
    out.append(("top-level-key", dump(t), "runs"))
    t = base_table()
    t["pbvs"]["runs"] = 3
    out.append(("wrong-section", dump(t), "pbvs.runs"))
    out.append(("not-toml", "[scenario\nname =", None))
    out.append(("nested-array", "[scenario]\nname = " + "[" * 5000 + "]" * 5000 + "\n", None))
    out.append(("seed-1e30", dump(with_value("scenario.seed", 1e30)), "scenario.seed"))
    out.append(("runs-negative", dump(with_value("montecarlo.runs", -5)), "montecarlo.runs"))
    out.append(("method-bogus", dump(with_value("planner.method", "bogus")), "planner.method"))
    out.append(("candidates-zero", dump(with_value("planner.candidates", 0)), "planner.candidates"))
    out.append(("model-unknown", dump(with_value("robot.model", "ur55")), "robot.model"))
    t = base_table()
    t["robot"]["urdf"] = "arm.urdf"
    out.append(("model-and-urdf", dump(t), "robot"))
    t = base_table()
    t["target"]["xyz_m"] = [0.1, 0.2, 0.3]
    out.append(("two-targets", dump(t), "target"))
    out.append(("joint-limit", dump(with_value("start.q_deg", [85.4, 76.4, -156.0, -14.2, -113.9, -3.4])),
                "start.q_deg[4]"))
    out.append(("behind-camera", dump(with_value("camera.hand_eye_xyz_m", [0.0, 0.05, 0.15])), "target"))
    return out


# The valid files: the largest seed the schema allows, and every shipped model.
def valid_cases() -> list[tuple[str, str]]:
    out = [("seed-max", dump(with_value("scenario.seed", 2**63 - 1)))]
    out += [(f"model-{name}", dump(model_table(name))) for name in vsplan.models.names()]
    return out


def via_cli(path: Path, tmp: Path) -> tuple[int, str]:
    err, outbuf = io.StringIO(), io.StringIO()
    with redirect_stderr(err), redirect_stdout(outbuf):
        code = cli.main(["plan", str(path), "--output", str(tmp / (path.stem + "-out")), "--json", "--quiet"])
    return code, err.getvalue().strip()


def via_c(lib, path: Path) -> tuple[bool, str]:
    return c_create(lib, path)


def where(msg: str, path: Path) -> tuple[str, str] | None:
    """(line, dotted key) named right after the file in a message, line '' when none."""
    m = re.search(re.escape(str(path)) + r"(?::(\d+))?: (\S+?):? ", msg)
    return (m.group(1) or "", m.group(2)) if m else None


def test_c_interface_lists_the_schema_keys(lib):
    assert lib.vsplan_scenario_keys().decode().split(",") == [f"{s}.{k}" for s, ks in S.SCHEMA.items() for k in ks]


def test_bad_files_get_the_same_verdict_and_key(lib, tmp_path):
    checked = 0
    for name, text, key in cases():
        path = tmp_path / f"{name}.toml"
        path.write_text(text)
        code, msg = via_cli(path, tmp_path)
        ok, cmsg = via_c(lib, path)
        assert code == 2, (name, code, msg)
        assert "\n" not in msg and "Traceback" not in msg, (name, msg)
        assert not ok, (name, "accepted by the C interface")
        assert where(msg, path) is not None, (name, msg)
        assert where(msg, path) == where(cmsg, path), (name, msg, cmsg)
        if key is not None:
            assert where(msg, path)[1] == key, (name, msg)
        checked += 1
    assert checked > 150


def test_good_files_load_in_both(lib, tmp_path):
    for name, text in valid_cases():
        path = tmp_path / f"{name}.toml"
        path.write_text(text)
        ok, cmsg = via_c(lib, path)
        assert ok, (name, cmsg)
        code, msg = via_cli(path, tmp_path)
        assert code == 0, (name, msg)


def test_the_largest_seed_is_kept_exactly():
    sc = S.loads(dump(with_value("scenario.seed", 2**63 - 1)))
    assert sc.seed == 2**63 - 1
    with pytest.raises(S.ScenarioError, match=r"<string>:4: not valid TOML: .*not representable in 64 bits"):
        S.loads(dump(with_value("scenario.seed", Raw(str(2**63)))))


def test_nan_inf_and_fractional_integers_are_refused_with_the_key():
    for key, v, what in [("motion.tau_s", Raw("nan"), "not finite"), ("scenario.seed", 2.5, "expected an integer"),
                         ("montecarlo.runs", Raw("1e30"), "out of range")]:
        with pytest.raises(S.ScenarioError, match=re.escape(key) + ": .*" + what):
            S.loads(dump(with_value(key, v)), source="x.toml")
    assert math.isfinite(S.loads(dump(base_table())).tau)
