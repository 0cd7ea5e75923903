"""The C++ example controller (cpp/examples/capture_controller) built out of tree against the
INSTALLED package, configured with nothing but CMAKE_PREFIX_PATH=vsplan.cmake_dir(), and run.

Skipped only when VSPLAN_DEV_TREE=1 (a development tree without the installed SDK)."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

import vsplan

EXAMPLE = Path(__file__).resolve().parents[2] / "cpp" / "examples" / "capture_controller"


def test_example_builds_against_the_installed_sdk_and_runs(tmp_path):
    try:
        prefix = vsplan.cmake_dir()
    except FileNotFoundError as e:
        if os.environ.get("VSPLAN_DEV_TREE") == "1":
            pytest.skip(f"VSPLAN_DEV_TREE=1: {e}")
        pytest.fail(f"the installed vsplan carries no CMake package: {e}")
    if shutil.which("cmake") is None:
        pytest.fail("cmake is not on PATH (scripts/setup installs it)")
    src = tmp_path / "capture_controller"
    shutil.copytree(EXAMPLE, src)
    build = tmp_path / "build"
    env = {k: v for k, v in os.environ.items() if k not in ("CMAKE_PREFIX_PATH", "LD_LIBRARY_PATH")}

    def run(*cmd, timeout=300):
        p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
        assert p.returncode == 0, f"{' '.join(map(str, cmd))} failed ({p.returncode}):\n{p.stdout}\n{p.stderr}"
        return p.stdout

    run("cmake", "-S", str(src), "-B", str(build), f"-DCMAKE_PREFIX_PATH={prefix}")
    run("cmake", "--build", str(build), "-j", "2")
    exe = build / "capture_controller"
    out = run(str(exe), "--runs", "200", "--seed", "3", timeout=120)
    assert "executed 200 captures: 200 completed" in out, out
    assert out.strip().endswith("OK"), out
    # The program links the installed library, not a build tree's.
    ldd = subprocess.run(["ldd", str(exe)], capture_output=True, text=True).stdout
    lib_dir = str(Path(prefix).resolve().parents[1])
    assert any("libvsplan.so" in ln and lib_dir in ln for ln in ldd.splitlines()), ldd
