#!/usr/bin/env python3
"""Speed of the points camera beside the pose-noise (paper) camera, in the same run.

- the per-call cost of the camera in the hot path (C++ bench_point_camera: evaluate with z, H,
  N; the simulated measurement = projection + pixel noise + estimate_pose);
- a LQG-MP step (propagate over a 200-period trajectory, per period) with each camera;
- the closed-loop Monte Carlo (simulate) with each camera on 2 threads, in rollout-steps/s
  (runs x periods / s); with the points camera every measurement is a pose estimated from
  noisy pixels.

Both cameras see the paper scenario's target (tests/python/test_point_scenario.py's points
camera: a 4 cm marker beside the grasp point, 640 x 480, 0.5 px noise). Best of several
repeats; the machine's load is printed with the numbers.

    .venv/bin/python scripts/bench_points.py [--runs 2000] [--build-dir build/wheel] [--quick]

--quick (for the test suite): 100 runs, one repeat of each timing (three of the propagation).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np

import vsplan

ROOT = Path(__file__).resolve().parents[1]


def models():
    sc = vsplan.scenario.load_default()
    paper = sc.model()
    K = vsplan.CameraIntrinsics(600.0, 600.0, 320.0, 240.0, 640, 480)
    pts = vsplan.PointCamera.square_marker(0.04) + np.array([0.0, 0.05, 0.0])
    cam = vsplan.PointCamera(sc.hand_eye, K, pts, pixel_std=0.5, margin_px=5.0)
    points = vsplan.Model(paper.robot, cam, paper.target, paper.joint_noise_std, paper.tau)
    q = vsplan.time_parameterize(np.vstack([sc.q_start, sc.q_goal]), sc.tau, sc.max_joint_speed,
                                 np.full(6, np.radians(60.0)))
    # A longer trajectory for steady per-step timings: the same path at a tenth of the speed.
    s = np.linspace(0, 1, 201)[:, None]
    q_long = (1 - s) * q[0] + s * q[-1]
    return sc, paper, points, q, q_long


def best(f, repeats: int) -> float:
    out = 1e300
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        out = min(out, time.perf_counter() - t0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=None, help="Monte Carlo runs (default 2000; --quick 100)")
    ap.add_argument("--build-dir", default=str(ROOT / "build" / "wheel"))
    ap.add_argument("--quick", action="store_true", help="a short run for the test suite")
    args = ap.parse_args()
    if args.runs is None:
        args.runs = 100 if args.quick else 2000
    repeats = dict(camera=1, propagate=3, simulate=1) if args.quick else dict(camera=5, propagate=30, simulate=3)
    sc, paper, points, q, q_long = models()
    w = dict(alpha=sc.alpha, beta=sc.beta)
    box = sc.box()
    res: dict = {"load_average": os.getloadavg(), "cores": os.cpu_count()}
    exe = Path(args.build_dir) / "bench_point_camera"
    if exe.is_file():
        res["camera_calls"] = json.loads(subprocess.run([str(exe), str(repeats["camera"])], capture_output=True,
                                                        text=True, check=True).stdout)
    steps = len(q_long) - 1
    for name, m in (("paper", paper), ("points", points)):
        t = best(lambda: vsplan.propagate(m, q_long, **w), repeats["propagate"])
        res[f"lqgmp_step_us_{name}"] = 1e6 * t / steps
    l = len(q) - 1
    for name, m in (("paper", paper), ("points", points)):
        t = best(lambda: vsplan.simulate(m, q, box, runs=args.runs, seed=1, threads=2, **w), repeats["simulate"])
        res[f"montecarlo_rollout_steps_per_s_{name}"] = args.runs * l / t
    res["montecarlo_runs"] = args.runs
    res["montecarlo_periods"] = l
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
