"""The command line end to end on a small scenario, through `python -m vsplan` in a subprocess:
exit codes, one JSON document on stdout that matches its schema, files written, no overwrite
without --force, and each kind of bad input (exit 2, one line, no traceback)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
SMALL = HERE.parent / "data" / "scenarios" / "small.toml"


def vsplan(*args: str, cwd: Path | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "vsplan", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=timeout)


# --------------------------------------------------------------------------------------
# A small JSON schema checker: required keys and their types, nested.

NUM = (int, float)
VEC3 = ("list", 3, NUM)
MAT3 = ("list", 3, ("list", 3, NUM))


def check_schema(doc, schema, where="$"):
    """schema: a type or tuple of types; a dict of key -> schema (all required); or
    ("list", n or None, item schema)."""
    if isinstance(schema, dict):
        assert isinstance(doc, dict), f"{where}: expected an object, got {type(doc).__name__}"
        for k, sub in schema.items():
            assert k in doc, f"{where}: missing key {k!r}"
            check_schema(doc[k], sub, f"{where}.{k}")
    elif isinstance(schema, tuple) and schema and schema[0] == "list":
        _, n, item = schema
        assert isinstance(doc, list), f"{where}: expected a list, got {type(doc).__name__}"
        if n is not None:
            assert len(doc) == n, f"{where}: expected {n} items, got {len(doc)}"
        for i, x in enumerate(doc):
            check_schema(x, item, f"{where}[{i}]")
    else:
        ok = isinstance(doc, bool) if schema is bool else isinstance(doc, schema) and not isinstance(doc, bool)
        assert ok, f"{where}: expected {schema}, got {type(doc).__name__} {doc!r}"
        if isinstance(doc, float):
            assert math.isfinite(doc), f"{where}: not finite"


def prob(x):
    assert 0.0 <= x <= 1.0
    return x


GAUSS = {"final_mean_m": VEC3, "final_cov_m2": MAT3, "final_std_mm": VEC3}
PREDICTION = GAUSS | {"truncation": NUM, "exact": NUM, "steps": int, "duration_s": NUM,
                      "truncation_steps": ("list", 6, {"axis": str, "side": str, "probability": NUM})}
MONTECARLO = GAUSS | {"runs": int, "seed": int, "successes": int, "success_rate": NUM,
                      "confidence_interval": ("list", 2, NUM), "diverged": int}
HEADER = {"command": str, "seed": int, "seeds": dict, "output": str, "files": ("list", None, str),
          "versions": {"vsplan": str, "numpy": str, "python": str},
          "scenario": {"name": str, "seed": int, "robot": str, "dof": int, "box_half_width_m": VEC3}}
PLAN = {"count": int, "best": int, "method": str, "probabilities": ("list", None, NUM),
        "ranking": ("list", None, int), "steps": ("list", None, int), "durations_s": ("list", None, NUM)}
DEMO = HEADER | {"plan": PLAN, "prediction": PREDICTION, "montecarlo": MONTECARLO,
                 "pbvs": {"prediction": GAUSS | {"truncation": NUM, "exact": NUM, "steps": int, "converged_step": int},
                          "montecarlo": MONTECARLO},
                 "comparison": {"planned_success_rate": NUM, "pbvs_success_rate": NUM,
                                "planned_final_std_mm": VEC3, "pbvs_final_std_mm": VEC3,
                                "pbvs_over_planned_spread": NUM},
                 "figures": ("list", None, str), "timing_s": {"total": NUM}}


def test_schema_checker_rejects():
    with pytest.raises(AssertionError, match="missing key 'b'"):
        check_schema({"a": 1}, {"a": int, "b": int})
    with pytest.raises(AssertionError, match="expected 3 items"):
        check_schema({"v": [1, 2]}, {"v": VEC3})
    with pytest.raises(AssertionError, match="expected"):
        check_schema({"a": "x"}, {"a": NUM})


# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    r = vsplan("demo", SMALL, "--output", out, "--json")
    return out, r


def test_demo_end_to_end(demo_run):
    out, r = demo_run
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)               # exactly one JSON document on stdout
    check_schema(doc, DEMO)
    assert doc["command"] == "demo" and doc["seed"] == 11 and doc["scenario"]["name"] == "small"
    assert doc["plan"]["count"] == 3 and doc["montecarlo"]["runs"] == 40 and doc["pbvs"]["montecarlo"]["runs"] == 40
    for p in (doc["prediction"]["truncation"], doc["prediction"]["exact"], doc["montecarlo"]["success_rate"],
              doc["pbvs"]["prediction"]["exact"], doc["pbvs"]["montecarlo"]["success_rate"]):
        prob(p)
    # The truncation's six probabilities multiply to the truncation estimate (docs/method.md s.6).
    steps = [s["probability"] for s in doc["prediction"]["truncation_steps"]]
    assert math.isclose(math.prod(steps), doc["prediction"]["truncation"], rel_tol=1e-9)
    # The chosen candidate is the most likely one.
    probs = doc["plan"]["probabilities"]
    assert probs[doc["plan"]["best"]] == max(probs) and doc["plan"]["ranking"][0] == doc["plan"]["best"]
    mc = doc["montecarlo"]
    assert mc["successes"] == round(mc["success_rate"] * mc["runs"])
    lo, hi = mc["confidence_interval"]
    assert lo <= mc["success_rate"] <= hi
    for name in ["report.json", "report.html", "trajectory.csv", "scenario.toml", *doc["figures"]]:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert len([f for f in doc["figures"] if f.endswith(".png")]) >= 6
    assert json.loads((out / "report.json").read_text()) == doc
    html = (out / "report.html").read_text()
    for f in doc["figures"]:
        assert f'src="{f}"' in html
    assert "predicted" in html and "PBVS" in html


def test_demo_outputs_are_usable(demo_run):
    out, _ = demo_run
    import vsplan as vp

    # The scenario written is the one that ran, and loads again.
    sc = vp.scenario.load(out / "scenario.toml")
    assert sc.seed == 11 and sc.runs == 40 and sc.candidates == 3
    # The trajectory CSV: t = k tau, dof joint columns, from the start configuration.
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert data.shape[1] == 7
    np.testing.assert_allclose(np.diff(data[:, 0]), sc.tau)
    np.testing.assert_allclose(data[0, 1:], sc.q_start, atol=1e-12)


def test_no_overwrite_without_force(demo_run):
    out, _ = demo_run
    before = (out / "report.json").read_bytes()
    r = vsplan("demo", SMALL, "--output", out, "--json")
    assert r.returncode == 2 and r.stdout == ""
    assert "exists" in r.stderr and "--force" in r.stderr and str(out) in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert (out / "report.json").read_bytes() == before


def test_plan_then_evaluate_the_written_trajectory(tmp_path):
    r = vsplan("plan", SMALL, "--output", tmp_path / "p", "--json", "--seed", "5")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    check_schema(doc, HEADER | {"plan": PLAN, "prediction": PREDICTION})
    assert doc["seed"] == 5
    traj = tmp_path / "p" / "trajectory.csv"
    assert traj.is_file() and (tmp_path / "p" / "candidates.png").is_file()

    r = vsplan("evaluate", SMALL, "--trajectory", traj, "--output", tmp_path / "e", "--json", "--seed", "5",
               "--runs", "30")
    assert r.returncode == 0, r.stderr
    ev = json.loads(r.stdout)
    check_schema(ev, HEADER | {"prediction": PREDICTION, "montecarlo": MONTECARLO})
    # Evaluating the chosen trajectory again gives the planner's numbers.
    for key in ("truncation", "exact"):
        assert math.isclose(ev["prediction"][key], doc["prediction"][key], rel_tol=1e-9, abs_tol=1e-12)
    np.testing.assert_allclose(ev["prediction"]["final_cov_m2"], doc["prediction"]["final_cov_m2"], rtol=1e-9)


def test_same_seed_same_numbers(tmp_path):
    a = vsplan("pbvs", SMALL, "--output", tmp_path / "a", "--json", "--runs", "20")
    b = vsplan("pbvs", SMALL, "--output", tmp_path / "b", "--json", "--runs", "20")
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    da, db = json.loads(a.stdout), json.loads(b.stdout)
    check_schema(da, HEADER | {"pbvs": {"prediction": GAUSS | {"exact": NUM}, "montecarlo": MONTECARLO}})
    assert da["pbvs"] == db["pbvs"]


def test_validate(tmp_path):
    r = vsplan("validate", SMALL, "--runs", "30", "--output", tmp_path, "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    check_schema(doc, HEADER | {"prediction": PREDICTION, "montecarlo": MONTECARLO,
                                "agreement": {"exact_minus_simulated": NUM, "exact_inside_interval": bool}})
    assert doc["montecarlo"]["runs"] == 30
    assert math.isclose(doc["agreement"]["exact_minus_simulated"],
                        doc["prediction"]["exact"] - doc["montecarlo"]["success_rate"], abs_tol=1e-12)
    assert (tmp_path / "tube.png").is_file() and (tmp_path / "validation.json").is_file()


def test_human_output_and_quiet(tmp_path):
    r = vsplan("plan", SMALL, "--output", tmp_path, "--quiet")
    assert r.returncode == 0, r.stderr
    assert "chosen" in r.stdout and "%" in r.stdout
    assert r.stderr == ""                     # quiet and not a terminal: nothing on stderr


def test_models():
    r = vsplan("models", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    check_schema(doc, {"models": ("list", None, {"name": str, "dof": int, "joint_types": str,
                                                 "joint_limits": ("list", None, ("list", 2, NUM))})})
    assert "puma560" in [m["name"] for m in doc["models"]]
    r = vsplan("models")
    assert r.returncode == 0 and "puma560" in r.stdout


@pytest.mark.parametrize("cmd", ["demo", "plan", "evaluate", "validate", "pbvs", "models"])
def test_help(cmd):
    r = vsplan(cmd, "--help")
    assert r.returncode == 0 and "usage: vsplan " + cmd in r.stdout
    if cmd != "models":
        for opt in ("--seed", "--json", "--output", "--quiet", "--force"):
            assert opt in r.stdout, opt


# --------------------------------------------------------------------------------------
# Bad input: exit 2, one line on stderr naming the problem, no traceback, nothing on stdout.


def bad(tmp_path: Path, old: str, new: str, *extra: str) -> str:
    text = SMALL.read_text()
    assert old in text
    p = tmp_path / "bad.toml"
    p.write_text(text.replace(old, new, 1))
    r = vsplan("plan", p, "--output", tmp_path / "out", "--json", *extra)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert r.stdout == ""
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert str(p) in lines[0]
    assert not (tmp_path / "out").exists()      # validation comes before any work
    return lines[0]


def test_misspelt_key(tmp_path):
    msg = bad(tmp_path, "tau_s = 0.05", "tau_sec = 0.05")
    assert "motion.tau_sec" in msg and "did you mean 'motion.tau_s'?" in msg


def test_vector_of_wrong_length(tmp_path):
    msg = bad(tmp_path, "joint_noise_std_deg = [0.01, 0.05, 0.03, 0.02, 0.01, 0.02]",
              "joint_noise_std_deg = [0.01, 0.05, 0.03, 0.02, 0.01]")
    assert "motion.joint_noise_std_deg" in msg and "6" in msg and "got a list of 5" in msg


def test_wrong_type(tmp_path):
    msg = bad(tmp_path, "candidates = 3", 'candidates = "three"')
    assert "planner.candidates: expected an integer" in msg


def test_out_of_range(tmp_path):
    msg = bad(tmp_path, "half_width_mm = [2.5, 2.5, 2.5]", "half_width_mm = [2.5, -1.0, 2.5]")
    assert "tolerance.half_width_mm[1]: out of range" in msg


def test_bad_input_files_and_arguments(tmp_path):
    r = vsplan("plan", tmp_path / "missing.toml", "--json")
    assert r.returncode == 2 and "no such scenario file" in r.stderr and "Traceback" not in r.stderr
    r = vsplan("evaluate", SMALL, "--trajectory", tmp_path / "none.csv", "--output", tmp_path / "o")
    assert r.returncode == 2 and "none.csv" in r.stderr and "Traceback" not in r.stderr
    wrong = tmp_path / "three.csv"
    wrong.write_text("0.1,0.2,0.3\n0.1,0.2,0.3\n")
    r = vsplan("evaluate", SMALL, "--trajectory", wrong, "--output", tmp_path / "o2")
    assert r.returncode == 2 and "expected 6 joint columns" in r.stderr and "Traceback" not in r.stderr
    r = vsplan("validate", SMALL, "--runs", "0", "--output", tmp_path / "o3")
    assert r.returncode == 2 and "--runs" in r.stderr and "Traceback" not in r.stderr
    r = vsplan("plan", "--bogus")
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_example_script_runs(tmp_path):
    script = HERE.parents[1] / "scripts" / "example.py"
    r = subprocess.run([sys.executable, str(script), str(tmp_path)], capture_output=True, text=True, timeout=120,
                       env=dict(os.environ, MPLBACKEND="Agg"))
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].startswith("chosen candidate") and lines[1].startswith("simulated:")
    # The hand-made prediction equals the command's.
    planned = json.loads((tmp_path / "plan" / "plan.json").read_text())["prediction"]["exact"]
    assert f"by hand: predicted success {100 * planned:.1f} %" in lines[2]
    assert (tmp_path / "validate" / "validation.json").is_file()


def test_type_stub_covers_the_engine_module():
    import ast

    import vsplan._core as core

    stub = Path(core.__file__).resolve().parent / "_core.pyi"
    assert (stub.parent / "py.typed").is_file()
    tree = ast.parse(stub.read_text())
    declared = {n.name for n in tree.body if isinstance(n, (ast.ClassDef, ast.FunctionDef))}
    declared |= {t.id for n in tree.body if isinstance(n, (ast.Assign, ast.AnnAssign))
                 for t in (n.targets if isinstance(n, ast.Assign) else [n.target]) if isinstance(t, ast.Name)}
    public = {n for n in dir(core) if not n.startswith("_")}
    assert public <= declared, f"not in _core.pyi (regenerate it): {sorted(public - declared)}"


def test_default_output_folder_is_never_overwritten(tmp_path):
    # Without --output the scenario's folder is used; a second run keeps the first run's
    # files and writes beside them, so the README's demo command can be run again.
    first = vsplan("plan", SMALL, "--json", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    def resolve(p: str) -> Path:
        return Path(p) if Path(p).is_absolute() else tmp_path / p

    out1 = resolve(json.loads(first.stdout)["output"])
    before = (out1 / "trajectory.csv").read_bytes()
    second = vsplan("plan", SMALL, "--json", "--seed", "9", cwd=tmp_path)
    assert second.returncode == 0, second.stderr
    out2 = resolve(json.loads(second.stdout)["output"])
    assert out2 != out1 and out2.name == out1.name + "-2"
    assert (out1 / "trajectory.csv").read_bytes() == before
    assert (out2 / "trajectory.csv").is_file()
