#!/usr/bin/env python3
"""Plan the paper's capture scenario and print the candidates ranked by success probability.

    python scripts/plan_paper.py [--scenario FILE] [--candidates N] [--seed S] [--method exact|truncation]
                                 [--planner NAME] [--threads T] [--top K] [--quick]

Reads python/vsplan/data/scenarios/paper.toml (or --scenario) through vsplan.scenario.
--quick (for the test suite): 4 candidates unless --candidates is given.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import vsplan


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default=None, help="scenario TOML (default: the shipped paper scenario)")
    ap.add_argument("--candidates", type=int, default=None, help="default: the scenario's")
    ap.add_argument("--seed", type=int, default=None, help="default: the scenario's")
    ap.add_argument("--method", default=None, choices=("exact", "truncation"))
    ap.add_argument("--planner", default=None, choices=vsplan.planner_names())
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--top", type=int, default=10, help="rows of the ranking to print")
    ap.add_argument("--quick", action="store_true", help="a short run for the test suite (4 candidates)")
    args = ap.parse_args(argv)
    if args.quick and args.candidates is None:
        args.candidates = 4

    sc = vsplan.scenario.load(args.scenario) if args.scenario else vsplan.scenario.load_default()
    model, box = sc.model(), sc.box()
    kw = dict(candidates=args.candidates or sc.candidates, seed=sc.seed if args.seed is None else args.seed,
              planner=args.planner or (sc.planner if sc.planner in vsplan.planner_names() else "rrtconnect"),
              method=args.method or sc.method, alpha=sc.alpha, beta=sc.beta, P0=sc.P0, threads=args.threads)
    if sc.max_joint_speed is not None:
        kw["max_joint_speed"] = sc.max_joint_speed
    accel = getattr(sc, "max_joint_accel", None)
    if accel is not None:
        kw["max_joint_accel"] = accel
    p = vsplan.plan(model, sc.q_start, box, **kw)

    print(f"scenario {sc.name}: {sc.description}")
    print(f"start (deg)  {np.round(np.degrees(sc.q_start), 2).tolist()}")
    print(f"{len(p.goals)} goal configurations (deg), nearest first:")
    for i, g in enumerate(p.goals):
        print(f"  goal {i}: {np.round(np.degrees(g), 2).tolist()}")
    print(f"{len(p.candidates)} candidates ({kw['planner']}, seed {kw['seed']}, method {kw['method']}); "
          f"{p.planner_runs} planner runs, {p.planner_failures} without an exact solution, "
          f"{p.duplicates} near-duplicates replaced")
    print(f"{'rank':>4} {'cand':>4} {'P(success)':>10} {'steps':>5} {'time s':>7} {'goal':>4}  source")
    for rank, i in enumerate(p.ranking[: args.top]):
        c = p.candidates[i]
        print(f"{rank:>4} {i:>4} {p.probabilities[i]:>10.4f} {len(c) - 1:>5} {(len(c) - 1) * model.tau:>7.2f} "
              f"{p.goal_index[i]:>4}  {p.sources[i]}")
    straight = [i for i, s in enumerate(p.sources) if s == "straight"]
    if straight:
        print(f"best straight line: P = {max(p.probabilities[i] for i in straight):.4f}; "
              f"chosen: candidate {p.best}, P = {p.probabilities[p.best]:.4f}")
    cov = p.best_belief.ee_cov[-1] * 1e6
    print("final tool covariance of the chosen trajectory (mm^2):")
    for row in cov:
        print("  " + "  ".join(f"{v:9.5f}" for v in row))
    t = p.timing
    print("timing (s): " + ", ".join(f"{k} {v:.4f}" for k, v in t.items()))
    for r in p.rejected:
        print(f"note: {r}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
