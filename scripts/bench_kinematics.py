#!/usr/bin/env python3
"""FK + Jacobian per call, in microseconds: the engine from C++ (tests/bench/bench_kinematics.cpp),
the engine from Python (robot.fk + robot.jacobian), and a plain NumPy DH implementation as the
baseline, all measured in this run. Prints the figures and their ratios.

    .venv/bin/python scripts/bench_kinematics.py [--build-dir DIR] [--calls N] [--quick]

--quick (for the test suite): 5000 C++ calls a batch and Python batches of 0.02 s instead of
0.3 s; the same checks and output.

The C++ program is looked for in DIR (default: build/wheel, the build of scripts/setup --tests, which
configures with VSPLAN_BUILD_TESTS=ON). A DIR holding a development tree (DIR/python/vsplan)
is also what gets imported.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

# UR5 standard DH, as in the engine's compiled-in "ur5" (m, rad).
UR5_A = np.array([0, -0.425, -0.39225, 0, 0, 0])
UR5_ALPHA = np.array([np.pi / 2, 0, 0, np.pi / 2, -np.pi / 2, 0])
UR5_D = np.array([0.089159, 0, 0, 0.10915, 0.09465, 0.0823])


def numpy_fk_jacobian(q, a=UR5_A, alpha=UR5_ALPHA, d=UR5_D):
    """Standard DH FK and the geometric Jacobian [v; w] at the flange, plain NumPy."""
    n = len(q)
    T = np.eye(4)
    z = np.empty((n, 3))
    o = np.empty((n, 3))
    for i in range(n):
        z[i] = T[:3, 2]
        o[i] = T[:3, 3]
        ct, st = np.cos(q[i]), np.sin(q[i])
        ca, sa = np.cos(alpha[i]), np.sin(alpha[i])
        A = np.array([[ct, -st * ca, st * sa, a[i] * ct], [st, ct * ca, -ct * sa, a[i] * st], [0, sa, ca, d[i]], [0, 0, 0, 1.0]])
        T = T @ A
    J = np.empty((6, n))
    J[:3] = np.cross(z, T[:3, 3] - o).T
    J[3:] = z.T
    return T, J


def per_call_us(fn, qs, min_time: float = 0.3):
    """Best of three batches of calls over a pool of configurations, in microseconds."""
    best = float("inf")
    for _ in range(3):
        calls = 0
        t0 = time.perf_counter()
        while True:
            for q in qs:
                fn(q)
            calls += len(qs)
            dt = time.perf_counter() - t0
            if dt >= min_time:
                break
        best = min(best, dt / calls * 1e6)
    return best


def find_bench(build_dir: Path) -> Path:
    for cand in (build_dir / "bench_kinematics", build_dir / "tests" / "bench" / "bench_kinematics"):
        if cand.is_file():
            return cand
    sys.exit(
        f"bench_kinematics: no C++ benchmark program in {build_dir}; run scripts/setup --tests (it builds with "
        "VSPLAN_BUILD_TESTS=ON) or pass --build-dir of a build configured with -DVSPLAN_BUILD_TESTS=ON"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build-dir", type=Path, default=ROOT / "build" / "wheel")
    ap.add_argument("--calls", type=int, default=None, help="calls per C++ batch (default 200000; --quick 5000)")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    ap.add_argument("--quick", action="store_true", help="a short run for the test suite")
    args = ap.parse_args(argv)
    if args.calls is None:
        args.calls = 5000 if args.quick else 200000
    batch_s = 0.02 if args.quick else 0.3
    build_dir = args.build_dir.resolve()
    if (build_dir / "python" / "vsplan").is_dir():
        sys.path.insert(0, str(build_dir / "python"))
    import vsplan

    bench = find_bench(build_dir)
    urdf = vsplan.models.urdf_path("ur5_urdf")
    out = subprocess.run([str(bench), str(args.calls), "ur5_urdf", urdf, "base_link", "tool0"], capture_output=True, text=True, check=True)
    cpp = {row["model"]: row for row in map(json.loads, out.stdout.splitlines())}

    robot = vsplan.models.load("ur5")
    rng = np.random.default_rng(0)
    qs = [rng.uniform(-np.pi, np.pi, 6) for _ in range(256)]
    # Same numbers from both implementations, or the comparison means nothing.
    for q in qs[:8]:
        T, J = numpy_fk_jacobian(q)
        assert np.allclose(T, robot.fk(q), atol=1e-12) and np.allclose(J, robot.jacobian(q), atol=1e-12)
    py_us = per_call_us(lambda q: (robot.fk(q), robot.jacobian(q)), qs, batch_s)
    np_us = per_call_us(numpy_fk_jacobian, qs, batch_s)
    cpp_us = cpp["ur5"]["fk_jacobian_us"]

    figures = {
        "cpp_fk_jacobian_us": {k: v["fk_jacobian_us"] for k, v in cpp.items()},
        "cpp_fk_us": {k: v["fk_us"] for k, v in cpp.items()},
        "python_fk_plus_jacobian_us": py_us,
        "numpy_dh_fk_jacobian_us": np_us,
        "ratio_numpy_over_cpp": np_us / cpp_us,
        "ratio_numpy_over_python": np_us / py_us,
        "ratio_python_over_cpp": py_us / cpp_us,
    }
    if args.json:
        print(json.dumps(figures, indent=2))
        return 0
    print(f"FK + Jacobian per call, UR5 (6 DOF), vsplan {vsplan.__version__}, C++ program {bench}")
    print(f"  C++   robot.fk_jacobian            {cpp_us:9.3f} us")
    print(f"  Python robot.fk + robot.jacobian   {py_us:9.3f} us")
    print(f"  NumPy DH (baseline, this run)      {np_us:9.3f} us")
    print(f"  ratios: NumPy / C++ = {np_us / cpp_us:.0f}x, NumPy / Python = {np_us / py_us:.1f}x, "
          f"Python / C++ = {py_us / cpp_us:.1f}x")
    print("  C++ per model (fk_jacobian, fk only):")
    for name, row in sorted(cpp.items()):
        print(f"    {name:>10s}  dof {row['dof']}  {row['fk_jacobian_us']:7.3f} us  {row['fk_us']:7.3f} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
