"""The installed package carries a usable C++ SDK: a small CMake project finds it with
find_package(vsplan), links vsplan::vsplan, builds, runs, and agrees with the Python module.

In a development tree (PYTHONPATH=<build>/python) there is no installed SDK; set
VSPLAN_DEV_TREE=1 there to skip this test. Anywhere else a missing SDK is a failure.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import vsplan

CONSUMER = Path(__file__).resolve().parents[1] / "packaging" / "consumer"


def run(cmd, **kw):
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, **kw)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def sdk_dir() -> str:
    try:
        return vsplan.cmake_dir()
    except FileNotFoundError as e:
        if os.environ.get("VSPLAN_DEV_TREE") == "1":
            pytest.skip(f"development tree without an installed SDK (VSPLAN_DEV_TREE=1): {e}")
        pytest.fail(
            f"vsplan at {Path(vsplan.__file__).parent} has no installed C++ SDK ({e}). Run the tests against the "
            "installed package (scripts/test), or set VSPLAN_DEV_TREE=1 to skip this test in a build tree."
        )


def test_consumer_project_builds_against_the_installed_sdk(tmp_path):
    cmake_dir = sdk_dir()
    cmake = shutil.which("cmake")
    assert cmake, "cmake is not on PATH; scripts/setup installs it"
    assert (Path(cmake_dir) / "vsplanConfigVersion.cmake").is_file()
    build = tmp_path / "build"
    env = {k: v for k, v in os.environ.items() if k != "LD_LIBRARY_PATH"}  # the RPATH must do
    run([cmake, "-S", str(CONSUMER), "-B", str(build), f"-DCMAKE_PREFIX_PATH={cmake_dir}",
         "-DCMAKE_BUILD_TYPE=Release"], env=env)
    run([cmake, "--build", str(build), "-j", "2"], env=env)
    exe = build / "consumer"
    out = run([str(exe), "ur5"], env=env)
    m = re.search(r"vsplan (\S+) model=ur5 dof=6 tool_position=\[(\S+), (\S+), (\S+)\] ik_success=1", out)
    assert m, f"unexpected consumer output: {out!r}"
    assert m.group(1) == vsplan.__version__
    q = 0.1 * np.arange(1, 7)
    np.testing.assert_allclose([float(m.group(i)) for i in (2, 3, 4)], vsplan.models.load("ur5").fk(q)[:3, 3], atol=1e-6)
    # The library's own errors reach the consumer as exceptions.
    bad = subprocess.run([str(exe), "no_such_model"], capture_output=True, text=True, env=env, timeout=60)
    assert bad.returncode == 2
    assert "no compiled-in robot model 'no_such_model'" in bad.stderr
