#!/usr/bin/env python3
"""Benchmark of vsplan.optimize (docs/method.md s.16) on the shipped paper scenario: its best
candidate of 32 optimised over the LQR weights, the timing and the shape, with what each part
gained, beside baselines measured in the same run: one evaluation (LQG-MP propagation + exact
success probability of the final pose) and the plan itself. The time includes the closed-loop
check (a few Monte Carlos of 1000 runs, docs/method.md s.16).

    python scripts/bench_optimize.py [--repeats 3] [--max-evaluations 2000] [--json] [--quick]

Target: at most 2 s for the optimisation. SciPy is imported before the clock starts (its
import, about a second on a cold cache, is not the optimisation's).

--quick (for the test suite): 8 candidates, one optimisation of at most 60 evaluations, a
baseline of 20 evaluations.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import numpy as np

import vsplan


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=None, help="default 3; --quick 1")
    ap.add_argument("--max-evaluations", type=int, default=None, help="default 2000; --quick 60")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    ap.add_argument("--quick", action="store_true", help="a short run for the test suite")
    args = ap.parse_args(argv)
    for name, full, quick in (("repeats", 3, 1), ("max_evaluations", 2000, 60)):
        if getattr(args, name) is None:
            setattr(args, name, quick if args.quick else full)

    import scipy.optimize  # noqa: F401  (imported before timing)

    sc = vsplan.scenario.load_default()
    model, box = sc.model(), sc.box()
    lim = vsplan.pipeline.limit_kwargs(sc)
    kw = dict(max_joint_speed=lim["max_joint_speed"], max_joint_accel=lim["max_joint_accel"])

    t0 = time.perf_counter()
    plan = vsplan.plan(model, sc.q_start, box, candidates=8 if args.quick else sc.candidates, seed=sc.seed,
                       alpha=sc.alpha, beta=sc.beta, P0=sc.P0, probability_seed=sc.seed, **kw)
    plan_s = time.perf_counter() - t0
    q = np.asarray(plan.best_trajectory)
    path = np.asarray(plan.paths[plan.best])

    # Baseline: one evaluation, as optimize makes it.
    n = 20 if args.quick else 200
    t0 = time.perf_counter()
    for _ in range(n):
        b = vsplan.propagate(model, q, alpha=sc.alpha, beta=sc.beta, P0=sc.P0, **kw)
        vsplan.success_probability(np.asarray(b.ee_mean[-1]), np.asarray(b.ee_cov[-1]), box, method="exact",
                                   seed=sc.seed)
    eval_s = (time.perf_counter() - t0) / n

    walls, result = [], None
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        result = vsplan.optimize(model, q, box, alpha=sc.alpha, beta=sc.beta, seed=sc.seed,
                                 max_evaluations=args.max_evaluations, path=path, P0=sc.P0, **kw)
        walls.append(time.perf_counter() - t0)
    o = result
    out = {
        "scenario": sc.name, "candidates": len(plan.candidates), "plan_s": plan_s,
        "steps": int(q.shape[0] - 1), "one_evaluation_ms": 1e3 * eval_s,
        "optimize_best_s": min(walls), "optimize_median_s": statistics.median(walls),
        "evaluations": o.evaluations, "evaluations_x_one_evaluation_s": o.evaluations * eval_s,
        "overhead_per_evaluation_ms": 1e3 * (min(walls) / max(o.evaluations, 1) - eval_s),
        "initial_probability": o.initial_probability, "probability": o.probability, "gains": o.gains,
        "alpha": o.alpha, "beta": o.beta, "duration_s": o.duration, "initial_duration_s": o.initial_duration,
        "stopped": o.stopped, "target_s": 2.0, "within_target": min(walls) <= 2.0,
        "closed_loop_checks": len(o.checks), "checks": o.checks,
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"paper scenario: best of {out['candidates']} candidates ({out['steps']} steps), planned in "
          f"{1e3 * plan_s:.0f} ms")
    print(f"baseline: one evaluation (propagate + exact probability) {out['one_evaluation_ms']:.3f} ms")
    print(f"optimize: {out['optimize_best_s']:.3f} s best, {out['optimize_median_s']:.3f} s median of "
          f"{args.repeats}; {o.evaluations} evaluations ({o.stopped}) = {out['evaluations_x_one_evaluation_s']:.3f} s "
          f"of evaluations, {out['overhead_per_evaluation_ms']:.3f} ms overhead each (with {len(o.checks)} closed-loop "
          f"checks of 1000 runs); target <= 2 s: {'met' if out['within_target'] else 'NOT met'}")
    print(f"probability {100 * o.initial_probability:.3f} % -> {100 * o.probability:.3f} %: gains "
          f"{100 * o.gains['gains']:+.3f}, timing {100 * o.gains['timing']:+.3f}, shape {100 * o.gains['shape']:+.3f} "
          f"points")
    print(f"alpha {sc.alpha:g} -> {o.alpha:.4g}, beta {sc.beta:g} -> {o.beta:.4g}; duration "
          f"{o.initial_duration:.2f} s -> {o.duration:.2f} s; timing {o.timing}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
