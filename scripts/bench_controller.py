#!/usr/bin/env python3
"""Benchmark of one CaptureController step: C++ (tests/bench/bench_controller.cpp) beside
the Python binding, in the same run.

Target: one C++ step in at most 5 us. Prints mean, median, p99, p99.99 and the worst case
over 10^5 steps, for the stored-gain path (every measurement used) and the online path
(every fifth measurement missing), and the Python step's cost as a ratio to the C++ mean.
The worst case is wall time on a shared machine: a preemption by another process shows up
there, so the count of steps over 5 us is printed too.

    scripts/bench_controller.py [--build-dir DIR] [--steps N] [--json] [--quick]

--quick (for the test suite): 2000 steps instead of 10^5; the same output.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def find_binary(build_dir: str | None) -> Path:
    dirs = [Path(build_dir).resolve()] if build_dir else [ROOT / "build" / "wheel"]
    for d in dirs:
        for cand in (d / "bench_controller", d / "tests" / "bench" / "bench_controller"):
            if cand.is_file():
                return cand
    raise SystemExit(f"bench_controller: no C++ benchmark binary in {', '.join(map(str, dirs))}; build with "
                     "VSPLAN_BUILD_TESTS=ON (scripts/setup --tests does) or pass --build-dir")


def run_cpp(binary: Path, steps: int, dropouts: bool) -> dict:
    args = [str(binary), "--steps", str(steps)] + (["--dropouts"] if dropouts else [])
    out = subprocess.run(args, check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def run_python(steps: int) -> dict:
    import numpy as np

    import vsplan

    sc = vsplan.scenario.load_default()
    model = sc.model()
    q = vsplan.time_parameterize(np.vstack([sc.q_start, sc.q_goal]), sc.tau, np.radians([20, 20, 20, 20, 20, 20.0]),
                                 np.full(6, np.radians(60.0)))
    # The same controller as the C++ program's: no joint speed or acceleration limits (the binding
    # builds one only when asked with unlimited=True).
    c = vsplan.CaptureController(model, q, unlimited=True)
    zs = [np.asarray(model.camera.measure(model.robot, x + np.radians(0.01), model.target)) for x in q]
    l = q.shape[0] - 1
    times = []
    k = 0
    clock = time.perf_counter
    while k < steps:
        c.reset()
        for t in range(l):
            if k >= steps:
                break
            z = zs[t]
            t0 = clock()
            c.step(z)
            times.append(clock() - t0)
            k += 1
    times.sort()
    us = [v * 1e6 for v in times]
    return {"steps": len(us), "mean_us": sum(us) / len(us), "median_us": us[len(us) // 2],
            "p99_us": us[int(0.99 * (len(us) - 1))], "worst_us": us[-1]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build-dir", help="folder holding bench_controller (default build/wheel)")
    ap.add_argument("--steps", type=int, default=None, help="steps timed (default 10^5; --quick 2000)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="a short run for the test suite")
    args = ap.parse_args()
    if args.steps is None:
        args.steps = 2000 if args.quick else 100_000
    if args.steps < 1:
        ap.error("--steps: expected N >= 1")
    binary = find_binary(args.build_dir)
    stored = run_cpp(binary, args.steps, False)
    online = run_cpp(binary, args.steps, True)
    py = run_python(min(args.steps, 100_000))
    doc = {"cpp_stored_gains": stored, "cpp_online_cov": online, "python": py,
           "python_over_cpp_mean": py["mean_us"] / stored["mean_us"],
           "python_over_cpp_median": py["median_us"] / stored["median_us"],
           "target_us": 5.0, "meets_target_median": max(stored["median_us"], online["median_us"]) <= 5.0}
    if args.json:
        print(json.dumps(doc, indent=2))
        return 0
    for name, r in (("C++ step, stored gains", stored), ("C++ step, online covariance", online)):
        print(f"{name:30s} mean {r['mean_us']:7.3f} us  median {r['median_us']:6.3f}  p99 {r['p99_us']:6.3f}  "
              f"p99.99 {r['p9999_us']:9.3f}  worst {r['worst_us']:9.3f} us  ({r['over_5us']} of {r['steps']} over 5 us)")
    print(f"{'Python step (binding)':30s} mean {py['mean_us']:7.3f} us  median {py['median_us']:6.3f}  "
          f"p99 {py['p99_us']:6.3f}  worst {py['worst_us']:9.3f} us")
    print(f"Python / C++ (stored gains): {doc['python_over_cpp_mean']:.1f}x mean, {doc['python_over_cpp_median']:.1f}x median")
    print(f"target 5 us per C++ step: {'met' if doc['meets_target_median'] else 'NOT met'} (median); "
          f"worst case {max(stored['worst_us'], online['worst_us']):.2f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
