"""Every Python script under scripts/ runs, in its quick mode (--quick: fewer runs, steps and
repeats, the same code and output), as a program with this interpreter: exit status 0 and the
line that says what it measured. So that none rots again (issue 25: bench_lqgmp.py had stopped
on a start outside the joint limits, and nothing ran it).

The benchmarks also run their C++ programs from build/wheel/ (scripts/setup --tests builds them): the
two that cannot run without theirs (bench_controller, bench_kinematics) fail when the program is
missing, except under VSPLAN_DEV_TREE=1 (a development tree without the installed build), where
they are skipped with the reason. No script needs an optional extra (MuJoCo, Dask)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = ROOT / "scripts"
BUILD = ROOT / "build" / "wheel"

NUM = r"[0-9]+(?:\.[0-9]+)?"

# script: (arguments, lines the output must hold (regular expressions, each matched against a
# whole line), the C++ program it cannot run without or None). example.py has no quick mode: it
# runs in seconds as it is.
CASES: dict[str, tuple[list[str], list[str], str | None]] = {
    "bench_controller.py": (["--quick"], [rf"C\+\+ step, stored gains\s+mean\s+{NUM} us .*\(\d+ of 2000 over 5 us\)",
                                          rf"Python step \(binding\)\s+mean\s+{NUM} us.*",
                                          r"target 5 us per C\+\+ step: (met|NOT met) \(median\).*"],
                            "bench_controller"),
    "bench_kinematics.py": (["--quick"], [rf"\s+C\+\+\s+robot\.fk_jacobian\s+{NUM} us",
                                          rf"\s+NumPy DH \(baseline, this run\)\s+{NUM} us"], "bench_kinematics"),
    "bench_lqgmp.py": (["--quick"], [r"LQG-MP, 20 steps, 6-DOF PUMA 560 \(engine vs NumPy agree to .*\)",
                                     rf"\s+engine from Python\s+{NUM} us .*"], None),
    "bench_map.py": (["--quick"], [rf"probability map: 27 targets x 2 candidates on \d+ threads: {NUM} s .*"], None),
    "bench_memory.py": (["--quick"], [rf"\s+100\s+{NUM}\s+\(baseline\).*", rf"\s+300\s+{NUM}\s+[+-]{NUM}\s+.*"], None),
    "bench_optimize.py": (["--quick"], [rf"probability {NUM} % -> {NUM} %: gains .*",
                                        rf"optimize: {NUM} s best, .*"], None),
    "bench_plan.py": (["--quick"], [rf"planner, all cores\s+{NUM}\s+{NUM}\s+.*",
                                    rf"the command vsplan plan \(figures and files\): {NUM} s against .*"], None),
    "bench_points.py": (["--quick"], [], None),          # one JSON document: checked below
    "bench_probability.py": (["--quick"], [rf"Box probability, paper covariance in a \+-2\.5 mm box: exact 0\.\d+ .*",
                                           rf"\s+exact, Python\s+{NUM} us.*"], None),
    "bench_replan.py": (["--quick"], [rf"one re-plan of 4 candidates \(1 thread\): median {NUM} ms, best {NUM} ms"],
                        None),
    "bench_simulate.py": (["--quick"], [r"closed-loop Monte Carlo, 300 runs x 100 steps \(PUMA 560 capture\)",
                                        rf"\s+vsplan\.simulate threads=1:\s+{NUM} s\s+\d+ rollout-steps/s"], None),
    "stub_types.py": (["--stdout", str(Path(__file__).resolve().parents[2] / "python" / "vsplan" / "_core.pyi")],
                      [r"def simulate\(model: Model, q_traj: numpy\.typing\.ArrayLike, box: ToleranceBox, .*"], None),
    "gen_scenario_keys.py": (["--stdout"], [r"# Scenario keys", r"\| `scenario\.seed` \| int \| .*"], None),
    "example.py": ([], [rf"chosen candidate \d+ of 4: predicted success {NUM} %",
                        rf"simulated: \d+ of 200 runs in the box \({NUM} %\)"], None),
    "plan_paper.py": (["--quick"], [r"4 candidates \(rrtconnect, seed 2022, method exact\).*",
                                    r"\s+0\s+\d+\s+0\.\d{4}\s+\d+\s+.*"], None),
    "sweep_seeds.py": (["paper", "--quick"], [r"2 of 2 seeds agree; disagreeing without the plan saying so: none"],
                       None),
    "validate.py": (["--quick"], [rf"5 scenarios in {NUM} s; 5 of 5 within max\(1\.5 points, 3 standard errors\)"],
                    None),
    "validate_points.py": (["--quick"], [rf"8 captures in {NUM} s; within .*: 5 of 5 main captures, .*"], None),
}


def test_every_script_has_a_case():
    """A script added to scripts/ without a case here fails, rather than going untested."""
    assert sorted(p.name for p in SCRIPTS.glob("*.py")) == sorted(CASES)


@pytest.mark.parametrize("name", sorted(CASES))
def test_script_runs_in_its_quick_mode(name, tmp_path):
    args, expected, program = CASES[name]
    if program is not None and not (BUILD / program).is_file():
        if os.environ.get("VSPLAN_DEV_TREE") == "1":
            pytest.skip(f"VSPLAN_DEV_TREE=1: no C++ benchmark program {BUILD / program}")
        pytest.fail(f"{name} needs the C++ program {BUILD / program}; scripts/setup --tests builds it")
    if name == "example.py":
        args = [str(tmp_path / "out")]
    r = subprocess.run([sys.executable, str(SCRIPTS / name), *args], capture_output=True, text=True, timeout=180,
                       cwd=tmp_path, env=dict(os.environ, MPLBACKEND="Agg"))
    assert r.returncode == 0, f"{name} {' '.join(args)}: exit {r.returncode}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    assert "Traceback" not in r.stderr, r.stderr
    lines = r.stdout.splitlines()
    for pattern in expected:
        assert any(re.fullmatch(pattern, line) for line in lines), f"{name}: no line matching {pattern!r}:\n{r.stdout}"
    if name == "bench_points.py":
        doc = json.loads(r.stdout)
        assert doc["montecarlo_runs"] == 100
        for key in ("lqgmp_step_us_paper", "lqgmp_step_us_points", "montecarlo_rollout_steps_per_s_paper",
                    "montecarlo_rollout_steps_per_s_points"):
            assert doc[key] > 0, key
