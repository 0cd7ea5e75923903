#!/usr/bin/env python3
"""Success-probability speed: the engine's exact box probability and truncation (from C++ and
from Python) against SciPy's multivariate_normal.cdf and a plain NumPy truncation.

The case is the paper's final covariance (docs/method.md s.6) centred in a +-2.5 mm box; and a 6-D
pose box (docs/method.md s.11): the same position block with a correlated rotation error of
0.2-0.35 deg std in a +-2.5 mm, +-0.5 deg box. The exact
method runs at abs_tol 1e-4 with a new seed on every call; SciPy's cdf (also Genz's method) runs
with its defaults and with abseps=1e-4, the same absolute tolerance. The values are checked to
agree before anything is timed. All timings are best of several batches in this same process,
so the ratios are measured under the same machine load.

    .venv/bin/python scripts/bench_probability.py [--build-dir build/wheel] [--json] [--quick]

--quick (for the test suite): 20 engine calls and 1 SciPy call a batch; the same checks.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from scipy.stats import multivariate_normal, norm

import vsplan

ROOT = Path(__file__).resolve().parents[1]
COV = np.array([[0.9198, 0.0921, 0.5957], [0.0921, 1.2549, 0.1591], [0.5957, 0.1591, 2.7584]]) * 1e-6
HALF = 0.0025
HALF_ANGLE = np.radians(0.5)


def pose_cov6() -> np.ndarray:
    """A 6-D [position; rotation error] covariance: the paper's position block, rotation stds
    0.2-0.35 deg, correlations of 0.1-0.4 between and within the blocks."""
    s = np.concatenate([np.sqrt(np.diag(COV)), np.radians([0.25, 0.35, 0.2])])
    Cp = COV / np.outer(s[:3], s[:3])
    C = np.eye(6)
    C[:3, :3] = Cp
    C[3:, 3:] = [[1.0, 0.3, -0.1], [0.3, 1.0, 0.2], [-0.1, 0.2, 1.0]]
    C[:3, 3:] = [[0.4, -0.2, 0.1], [0.1, 0.3, -0.2], [-0.3, 0.1, 0.2]]
    C[3:, :3] = C[:3, 3:].T
    assert np.linalg.eigvalsh(C).min() > 0.05
    return C * np.outer(s, s)


def truncation_numpy(mean, cov, lower, upper):
    """docs/method.md s.6 in plain NumPy/SciPy, planes x<=, x>=, y<=, y>=, z<=, z>=."""
    mu, P, prob = np.array(mean, float), np.array(cov, float), 1.0
    for axis in range(3):
        for side in (1.0, -1.0):
            a = np.zeros(3)
            a[axis] = side
            b = upper[axis] if side > 0 else -lower[axis]
            s = np.sqrt(a @ P @ a)
            alpha = (b - a @ mu) / s
            lam = norm.pdf(alpha) / norm.cdf(alpha)
            Pa = P @ a
            mu = mu - Pa * lam / s
            P = P - np.outer(Pa, Pa) * (alpha * lam + lam**2) / s**2
            prob *= norm.cdf(alpha)
    return prob


def best_us(f, calls, batches=5):
    f()
    best = np.inf
    for _ in range(batches):
        t0 = time.perf_counter()
        for _ in range(calls):
            f()
        best = min(best, (time.perf_counter() - t0) / calls)
    return best * 1e6


def find_bench(build_dir: str | None) -> Path | None:
    dirs = [Path(build_dir)] if build_dir else [ROOT / "build" / "wheel"]
    for d in dirs:
        for cand in (d / "bench_probability", d / "tests" / "bench" / "bench_probability"):
            if cand.is_file():
                return cand.resolve()
    return None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=None, help="engine calls per batch (default 300; --quick 20)")
    ap.add_argument("--scipy-calls", type=int, default=None, help="default 5; --quick 1")
    ap.add_argument("--build-dir", help="folder with the bench_probability program (default build/wheel)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="a short run for the test suite")
    args = ap.parse_args()
    for name, full, quick in (("calls", 300, 20), ("scipy_calls", 5, 1)):
        if getattr(args, name) is None:
            setattr(args, name, quick if args.quick else full)

    mean = np.zeros(3)
    box = vsplan.ToleranceBox(mean, [HALF] * 3)
    lo, hi = box.lower, box.upper

    exact = vsplan.mvn_box_probability(mean, COV, lo, hi, abs_tol=1e-4, seed=0)
    sp_default = multivariate_normal.cdf(hi, mean, COV, lower_limit=lo)
    sp_1e4 = multivariate_normal.cdf(hi, mean, COV, lower_limit=lo, abseps=1e-4)
    trunc = vsplan.success_probability(mean, COV, box, method="truncation")
    trunc_np = truncation_numpy(mean, COV, lo, hi)
    if abs(exact.value - sp_default) > 5e-4 or abs(trunc - trunc_np) > 1e-12:
        print(f"bench_probability: disagreement: exact {exact.value} vs SciPy {sp_default}, "
              f"truncation {trunc} vs NumPy {trunc_np}", file=sys.stderr)
        return 1

    seeds = iter(range(10**9))
    py_exact = best_us(lambda: vsplan.mvn_box_probability(mean, COV, lo, hi, abs_tol=1e-4, seed=next(seeds)), args.calls)
    py_trunc = best_us(lambda: vsplan.success_probability(mean, COV, box, method="truncation"), args.calls * 5)
    np_trunc = best_us(lambda: truncation_numpy(mean, COV, lo, hi), max(args.calls // 10, 5))
    sp_def_us = best_us(lambda: multivariate_normal.cdf(hi, mean, COV, lower_limit=lo), args.scipy_calls, 3)
    sp_1e4_us = best_us(lambda: multivariate_normal.cdf(hi, mean, COV, lower_limit=lo, abseps=1e-4), args.scipy_calls, 3)

    out = {
        "exact_value": exact.value, "exact_error": exact.error, "exact_evaluations": exact.evaluations,
        "scipy_value": float(sp_default), "scipy_value_abseps_1e-4": float(sp_1e4),
        "truncation_value": trunc,
        "exact_from_python_us": py_exact, "truncation_from_python_us": py_trunc,
        "numpy_truncation_us": np_trunc,
        "scipy_cdf_us": sp_def_us, "scipy_cdf_abseps_1e-4_us": sp_1e4_us,
        "ratio_scipy_over_exact_python": sp_def_us / py_exact,
        "ratio_scipy_1e-4_over_exact_python": sp_1e4_us / py_exact,
        "ratio_numpy_over_truncation_python": np_trunc / py_trunc,
    }
    # The 6-D pose box (docs/method.md s.11).
    cov6, mean6 = pose_cov6(), np.zeros(6)
    box6 = vsplan.ToleranceBox(np.zeros(3), [HALF] * 3, half_angle=[HALF_ANGLE] * 3)
    lo6, hi6 = box6.lower_bounds, box6.upper_bounds
    exact6 = vsplan.mvn_box_probability(mean6, cov6, lo6, hi6, abs_tol=1e-4, seed=0)
    sp6 = multivariate_normal.cdf(hi6, mean6, cov6, lower_limit=lo6, abseps=1e-6, releps=0, maxpts=4_000_000)
    if abs(exact6.value - sp6) > 5e-4:
        print(f"bench_probability: 6-D disagreement: exact {exact6.value} vs SciPy {sp6}", file=sys.stderr)
        return 1
    py_exact6 = best_us(lambda: vsplan.mvn_box_probability(mean6, cov6, lo6, hi6, abs_tol=1e-4, seed=next(seeds)),
                        max(args.calls // 3, 5))
    py_trunc6 = best_us(lambda: vsplan.success_probability(mean6, cov6, box6, method="truncation"), args.calls * 2)
    sp6_def_us = best_us(lambda: multivariate_normal.cdf(hi6, mean6, cov6, lower_limit=lo6), args.scipy_calls, 3)
    sp6_1e4_us = best_us(lambda: multivariate_normal.cdf(hi6, mean6, cov6, lower_limit=lo6, abseps=1e-4),
                         args.scipy_calls, 3)
    # Loose limits (+-10 deg, far beyond the spread): dropped, the 3-D computation's cost.
    loose6 = vsplan.ToleranceBox(np.zeros(3), [HALF] * 3, half_angle=[np.radians(10.0)] * 3)
    py_loose6 = best_us(lambda: vsplan.success_probability(mean6, cov6, loose6, method="exact", seed=next(seeds)),
                        args.calls)
    out |= {
        "pose6_loose_exact_from_python_us": py_loose6,
        "pose6_exact_value": exact6.value, "pose6_exact_error": exact6.error,
        "pose6_exact_evaluations": exact6.evaluations, "pose6_scipy_value": float(sp6),
        "pose6_truncation_value": vsplan.success_probability(mean6, cov6, box6, method="truncation"),
        "pose6_exact_from_python_us": py_exact6, "pose6_truncation_from_python_us": py_trunc6,
        "pose6_scipy_cdf_us": sp6_def_us, "pose6_scipy_cdf_abseps_1e-4_us": sp6_1e4_us,
        "pose6_ratio_scipy_1e-4_over_exact_python": sp6_1e4_us / py_exact6,
    }
    exe = find_bench(args.build_dir)
    if exe is not None:
        res = subprocess.run([str(exe), str(args.calls)], capture_output=True, text=True, check=True)
        cpp = json.loads(res.stdout.strip().splitlines()[-1])
        out.update({f"cpp_{k}": v for k, v in cpp.items()})
        out["ratio_scipy_over_exact_cpp"] = sp_def_us / cpp["exact_us"]
        out["ratio_scipy_1e-4_over_exact_cpp"] = sp_1e4_us / cpp["exact_us"]
        out["pose6_ratio_scipy_1e-4_over_exact_cpp"] = sp6_1e4_us / cpp["pose6_exact_us"]
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"Box probability, paper covariance in a +-{HALF * 1e3:.1f} mm box: exact {exact.value:.5f} "
          f"(+-{exact.error:.1e}, {exact.evaluations} evaluations), SciPy {sp_default:.5f}, truncation {trunc:.5f}")
    if exe is not None:
        print(f"  exact, C++          {cpp['exact_us']:9.1f} us  ({cpp['exact_mean_evaluations']:.0f} evaluations, "
              f"{cpp['exact_ns_per_evaluation']:.0f} ns each; target <= 200 us)")
        print(f"  truncation, C++     {cpp['truncation_us']:9.2f} us")
        print(f"  Monte Carlo 1e6, C++ {cpp['montecarlo_ms']:8.1f} ms")
    else:
        print("  engine from C++     (bench_probability not found; build with VSPLAN_BUILD_TESTS=ON or pass --build-dir)")
    print(f"  exact, Python       {py_exact:9.1f} us")
    print(f"  truncation, Python  {py_trunc:9.2f} us")
    print(f"  SciPy mvn.cdf       {sp_def_us:9.1f} us (defaults), {sp_1e4_us:.1f} us (abseps=1e-4)")
    print(f"  NumPy truncation    {np_trunc:9.1f} us")
    line = (f"  SciPy / exact: {out['ratio_scipy_over_exact_python']:.0f}x from Python "
            f"({out['ratio_scipy_1e-4_over_exact_python']:.0f}x at abseps=1e-4)")
    if exe is not None:
        line += f", {out['ratio_scipy_over_exact_cpp']:.0f}x from C++"
    print(line)
    print(f"  NumPy / truncation: {out['ratio_numpy_over_truncation_python']:.0f}x from Python")
    print(f"6-D pose box (+-{HALF * 1e3:.1f} mm, +-{np.degrees(HALF_ANGLE):.2g} deg): exact {exact6.value:.5f} "
          f"(+-{exact6.error:.1e}, {exact6.evaluations} evaluations), SciPy {sp6:.5f}, "
          f"truncation {out['pose6_truncation_value']:.5f}")
    if exe is not None:
        print(f"  exact, C++          {cpp['pose6_exact_us']:9.1f} us  ({cpp['pose6_exact_mean_evaluations']:.0f} evaluations, "
              f"{cpp['pose6_exact_ns_per_evaluation']:.0f} ns each; target <= 2000 us)")
    print(f"  exact, Python       {py_exact6:9.1f} us  (target <= 2000 us)")
    print(f"  truncation, Python  {py_trunc6:9.2f} us")
    print(f"  exact, loose limits {py_loose6:9.1f} us  (+-10 deg: the angle limits' tails dropped, the 3-D cost)")
    print(f"  SciPy mvn.cdf       {sp6_def_us:9.1f} us (defaults), {sp6_1e4_us:.1f} us (abseps=1e-4)")
    line6 = f"  SciPy (abseps=1e-4) / exact: {out['pose6_ratio_scipy_1e-4_over_exact_python']:.1f}x from Python"
    if exe is not None:
        line6 += f", {out['pose6_ratio_scipy_1e-4_over_exact_cpp']:.1f}x from C++"
    print(line6)
    return 0


if __name__ == "__main__":
    sys.exit(main())
