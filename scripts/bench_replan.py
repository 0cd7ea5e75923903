#!/usr/bin/env python3
"""Benchmark of one re-plan of vsplan.ReplanningController (docs/method.md s.18) on the paper's
scenario: `--candidates` continuations planned from the current trajectory's next point of rest,
the spliced trajectory and the rest of the current one predicted (LQG-MP + exact probability),
on the worker's one thread; beside a baseline measured in the same run: vsplan.plan of the same
candidates from the start configuration on one thread (the first plan). And the same re-plan with
an uncertain target (docs/method.md s.12): the model with a 15 mm, 3 deg prior, the estimate 2.4 cm
and 5.7 deg off, so that the re-plan goes to the believed target (inverse kinematics, the model
re-centred, both plans' mean end poses).

    python scripts/bench_replan.py [--candidates 16] [--repeats 20] [--json] [--quick]

--quick (for the test suite): 4 candidates, 2 repeats.

Target: at most 20 ms for 16 candidates, so re-planning at 10 Hz (period 0.1 s) holds with room.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

import numpy as np

import vsplan


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--candidates", type=int, default=None, help="default 16; --quick 4")
    ap.add_argument("--repeats", type=int, default=None, help="default 20; --quick 2")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="a short run for the test suite")
    args = ap.parse_args(argv)
    for name, full, quick in (("candidates", 16, 4), ("repeats", 20, 2)):
        if getattr(args, name) is None:
            setattr(args, name, quick if args.quick else full)

    sc = vsplan.scenario.load_default()
    model, box = sc.model(), sc.box()
    st = vsplan.TrackerSettings(alpha=sc.alpha, beta=sc.beta, P0=sc.P0, max_joint_speed=sc.max_joint_speed,
                                max_joint_accel=sc.max_joint_accel)
    rc = vsplan.ReplanningController(model, sc.q_start, box, period=0.1, candidates=args.candidates, alpha=sc.alpha,
                                     beta=sc.beta, seed=sc.seed, settings=st, wait=True)
    q = rc.initial_trajectory
    P = np.asarray(sc.P0)
    e = np.zeros(model.dof)

    def time_it(fn) -> list[float]:
        fn()   # warm-up
        out = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            fn()
            out.append(time.perf_counter() - t0)
        return out

    z6 = np.zeros(6)
    replan = time_it(lambda: rc._propose(0, 0, q, e, P, z6, e))
    prior = np.r_[[0.015] * 3, [np.radians(3.0)] * 3]
    um = vsplan.Model(model.robot, model.camera, model.target, model.joint_noise_std, model.tau, target_prior_std=prior)
    # Timed at the limits (limit_fraction=1), as in the re-planning tests: with the default room
    # (docs/method.md s.19) this scene's best first plan is a straight line, which has no point of
    # rest to re-plan from.
    urc = vsplan.ReplanningController(um, sc.q_start, box, period=0.1, candidates=args.candidates, alpha=sc.alpha,
                                      beta=sc.beta, seed=sc.seed, settings=st, wait=True, limit_fraction=1.0)
    uq = urc.initial_trajectory
    d = np.array([0.02, -0.01, 0.01, np.radians(4), 0.0, np.radians(-4)])
    uP = np.asarray(vsplan.propagate(um, uq).P0)
    probe = urc._propose(0, 0, uq, e, uP, d, e)
    if probe.q_traj is None:
        raise SystemExit(f"the uncertain-target re-plan planned nothing: {probe.error or 'no point of rest'}")
    uncertain = time_it(lambda: urc._propose(0, 0, uq, e, uP, d, e))
    urc.close()
    first = time_it(lambda: vsplan.plan(model, sc.q_start, box, candidates=args.candidates, seed=sc.seed, check_runs=0,
                                        alpha=sc.alpha, beta=sc.beta, P0=sc.P0, threads=1,
                                        max_joint_speed=sc.max_joint_speed, max_joint_accel=sc.max_joint_accel))
    rc.close()
    out = {"candidates": args.candidates, "repeats": args.repeats,
           "replan_median_ms": 1e3 * statistics.median(replan), "replan_best_ms": 1e3 * min(replan),
           "baseline_plan_median_ms": 1e3 * statistics.median(first), "baseline_plan_best_ms": 1e3 * min(first),
           "uncertain_target_replan_median_ms": 1e3 * statistics.median(uncertain),
           "uncertain_target_replan_best_ms": 1e3 * min(uncertain),
           "load_average": os.getloadavg()[0], "target_ms": 20.0,
           "met": max(statistics.median(replan), statistics.median(uncertain)) <= 0.020}
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"one re-plan of {args.candidates} candidates (1 thread): median {out['replan_median_ms']:.1f} ms, "
          f"best {out['replan_best_ms']:.1f} ms")
    print(f"the same with an uncertain target, to the believed one: median "
          f"{out['uncertain_target_replan_median_ms']:.1f} ms, best {out['uncertain_target_replan_best_ms']:.1f} ms")
    print(f"baseline: vsplan.plan of {args.candidates} candidates from the start (1 thread): median "
          f"{out['baseline_plan_median_ms']:.1f} ms, best {out['baseline_plan_best_ms']:.1f} ms")
    print(f"load average {out['load_average']:.1f}; target 20 ms: {'met' if out['met'] else 'MISSED'} (median)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
