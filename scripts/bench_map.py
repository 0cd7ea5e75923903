#!/usr/bin/env python3
"""Benchmark of the probability map (vsplan.probability_map, docs/method.md s.17): a grid of
targets around the paper's target, `--candidates` trajectories planned to each, on the engine's
threads, beside a baseline measured in the same run: one vsplan.plan of the same candidates to one
target on one thread, times the number of targets over the threads (what a loop of plan calls
would cost with perfect parallelism), and the per-stage split (IK, planning, parameterisation,
evaluation) of those single plans.

    python scripts/bench_map.py [--targets 1000] [--candidates 8] [--threads 0] [--json] [--quick]

--quick (for the test suite): 27 targets x 2 candidates, a baseline of 3 single plans.

Target: 1000 targets x 8 candidates in at most 10 s on this project's 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time

import numpy as np

import vsplan


def grid(sc, n: int) -> np.ndarray:
    """n targets on a cube grid of 20 mm steps around the scenario's target (fixed orientation)."""
    side = math.ceil(n ** (1 / 3))
    offs = (np.arange(side) - (side - 1) / 2) * 0.02
    X, Y, Z = np.meshgrid(offs, offs, offs, indexing="ij")
    P = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])[:n]
    T = np.repeat(np.asarray(sc.target)[None], n, axis=0)
    T[:, :3, 3] += P
    return T


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--targets", type=int, default=None, help="default 1000; --quick 27")
    ap.add_argument("--candidates", type=int, default=None, help="default 8; --quick 2")
    ap.add_argument("--threads", type=int, default=0, help="0: all cores")
    ap.add_argument("--baseline-targets", type=int, default=None,
                    help="single plans timed for the baseline (default 40; --quick 3)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="a short run for the test suite")
    args = ap.parse_args(argv)
    for name, full, quick in (("targets", 1000, 27), ("candidates", 8, 2), ("baseline_targets", 40, 3)):
        if getattr(args, name) is None:
            setattr(args, name, quick if args.quick else full)

    sc = vsplan.scenario.load_default()
    model, box = sc.model(), sc.box()
    kw = dict(alpha=sc.alpha, beta=sc.beta, P0=sc.P0)
    if sc.max_joint_speed is not None:
        kw["max_joint_speed"] = sc.max_joint_speed
    T = grid(sc, args.targets)
    threads = args.threads or len(os.sched_getaffinity(0))

    # Baseline: single vsplan.plan calls, one thread each, to a sample of the same targets.
    sample = np.linspace(0, len(T) - 1, min(args.baseline_targets, len(T))).astype(int)
    singles, stages = [], {"ik": 0.0, "planning": 0.0, "parameterisation": 0.0, "evaluation": 0.0}
    model_k = lambda k: vsplan.Model(model.robot, model.camera, T[k], model.joint_noise_std, model.tau)  # noqa: E731
    vsplan.plan(model, sc.q_start, box, candidates=args.candidates, threads=1, **kw)   # warm-up
    for k in sample:
        bk = vsplan.ToleranceBox(T[k][:3, 3], sc.box_half_width)
        t0 = time.perf_counter()
        try:
            p = vsplan.plan(model_k(k), sc.q_start, bk, candidates=args.candidates, seed=int(k), threads=1, **kw)
        except (ValueError, RuntimeError):
            p = None
        singles.append(time.perf_counter() - t0)
        if p is not None:
            for s in stages:
                stages[s] += p.timing[s]
    one = statistics.mean(singles)
    baseline = one * len(T) / threads

    def run_map(**extra):
        c0, t0 = os.times(), time.perf_counter()
        pm = vsplan.probability_map(model, sc.q_start, box, T, candidates=args.candidates, seed=1,
                                    threads=args.threads, **kw, **extra)
        c1 = os.times()
        return pm, time.perf_counter() - t0, (c1.user - c0.user) + (c1.system - c0.system)

    pm, wall, cpu = run_map()
    # The map with vsplan.plan's own IK budget (32 starts), on a tenth of the targets.
    sub = T[: max(1, len(T) // 10)]
    c0, t0 = os.times(), time.perf_counter()
    vsplan.probability_map(model, sc.q_start, box, sub, candidates=args.candidates, seed=1, threads=args.threads,
                           ik_attempts=32, **kw)
    c1 = os.times()
    cpu32 = ((c1.user - c0.user) + (c1.system - c0.system)) * len(T) / len(sub)

    out = {"targets": len(T), "candidates": args.candidates, "threads": threads, "map_s": wall, "map_cpu_s": cpu,
           "map_idle_estimate_s": cpu / threads, "map_ik32_cpu_s": cpu32,
           "load_average": os.getloadavg()[0],
           "baseline_one_plan_s": one, "baseline_s": baseline, "reachable": int(pm.reachable.sum()),
           "best_probability": pm.best_probability,
           "stage_share": {s: v / max(sum(stages.values()), 1e-300) for s, v in stages.items()},
           "target_s": 10.0, "met": wall <= 10.0}
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"probability map: {len(T)} targets x {args.candidates} candidates on {threads} threads: {wall:.2f} s "
          f"({1e3 * wall / len(T):.2f} ms a target; {out['reachable']} reachable, best P {pm.best_probability:.4f})")
    print(f"baseline: one vsplan.plan of {args.candidates} candidates, 1 thread, mean of {len(sample)} targets: "
          f"{1e3 * one:.2f} ms; x {len(T)} / {threads} threads = {baseline:.2f} s "
          f"(the map at {wall / baseline:.2f}x of it)")
    print("  single plans' stages: " + ", ".join(f"{s} {100 * v:.0f} %" for s, v in out["stage_share"].items()))
    print(f"  the map's CPU time {cpu:.2f} s ({1e3 * cpu / len(T):.2f} ms a target), {cpu / threads:.2f} s on "
          f"{threads} free cores; with vsplan.plan's 32 IK starts (a tenth of the targets, scaled) "
          f"{cpu32:.2f} s CPU")
    print(f"  load average {out['load_average']:.1f} on {os.cpu_count()} cores (other processes share them: the "
          "wall time is above CPU / threads when the load exceeds the cores)")
    print(f"target 10 s: {'met' if out['met'] else 'MISSED'} (wall); "
          f"{'met' if cpu / threads <= 10.0 else 'MISSED'} (CPU / threads)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
