#!/usr/bin/env python3
"""Benchmark of the planning stage on the paper's scenario: 100 candidates planned,
time-parameterised and evaluated (LQG-MP + success probability), with the split between
IK, planning, parameterisation and evaluation, beside baselines measured in the same run:
the same plan on one thread, and the simplest plan (the straight line to the nearest IK goal).

    python scripts/bench_plan.py [--candidates 100] [--repeats 5] [--method exact] [--build-dir DIR] [--quick]

Target: at most 1 s on a 2-core machine, aim 0.1 s (re-planning at 10 Hz). And what `vsplan plan`
pays for a number that holds (docs/method.md s.19): the scenario's plan with room to correct and
the closed-loop check of 2000 runs against the old path (every candidate timed at the limits, no
check), target at most 1.3x.
The C++ program bench_plan is run too when found in build/wheel/ or --build-dir.

--quick (for the test suite): 8 candidates, one repeat, checks of 200 runs, the command on
the scenario cut to 8 candidates.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import vsplan

ROOT = Path(__file__).resolve().parent.parent


def measure(run, repeats: int) -> dict:
    walls, plans = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        p = run()
        walls.append(time.perf_counter() - t0)
        plans.append(p)
    k = min(range(repeats), key=walls.__getitem__)
    best = plans[k]
    return {"best_s": walls[k], "median_s": statistics.median(walls), "timing": dict(best.timing),
            "candidates": len(best.candidates), "probability": float(best.probabilities[best.best]),
            "source": best.sources[best.best]}


def find_binary(build_dir: str | None) -> Path | None:
    dirs = [Path(build_dir)] if build_dir else [ROOT / "build" / "wheel"]
    for d in dirs:
        for cand in (d / "bench_plan", d / "tests" / "bench" / "bench_plan"):
            if cand.is_file():
                return cand.resolve()
    return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--candidates", type=int, default=None, help="default 100; --quick 8")
    ap.add_argument("--repeats", type=int, default=None, help="default 5; --quick 1")
    ap.add_argument("--method", default="exact", choices=("exact", "truncation"))
    ap.add_argument("--build-dir", default=None, help="folder holding the C++ bench_plan program")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    ap.add_argument("--quick", action="store_true", help="a short run for the test suite")
    args = ap.parse_args(argv)
    for name, full, quick in (("candidates", 100, 8), ("repeats", 5, 1)):
        if getattr(args, name) is None:
            setattr(args, name, quick if args.quick else full)
    check = 200 if args.quick else 2000

    sc = vsplan.scenario.load_default()
    if args.quick:
        sc = sc.replace(planner__candidates=8, planner__check_runs=check)
    model, box = sc.model(), sc.box()
    kw = dict(seed=sc.seed, planner="rrtconnect", method=args.method, alpha=sc.alpha, beta=sc.beta, P0=sc.P0,
              check_runs=0)
    if sc.max_joint_speed is not None:
        kw["max_joint_speed"] = sc.max_joint_speed

    def plan(**extra):
        return lambda: vsplan.plan(model, sc.q_start, box, **{**kw, **extra})

    plan(candidates=4)()  # warm-up: first-touch allocations, page faults
    rows = {
        "planner, all cores": measure(plan(candidates=args.candidates, threads=0), args.repeats),
        "planner, 1 thread": measure(plan(candidates=args.candidates, threads=1), args.repeats),
        "straight line only": measure(plan(candidates=1, threads=0), args.repeats),
    }
    # The scenario's own plan (vsplan plan): the old path against room to correct plus the check.
    full = vsplan.pipeline.plan_kwargs(sc, check_runs=check) | {"method": args.method}
    old = full | {"limit_fraction": 1.0, "check_runs": 0}
    now = f"vsplan plan now: room + check ({check} runs)"
    rows["vsplan plan before: at the limits, no check"] = measure(
        lambda: vsplan.plan(model, sc.q_start, box, **old), args.repeats)
    rows[now] = measure(lambda: vsplan.plan(model, sc.q_start, box, **full), args.repeats)
    rows[now]["ratio_to_before"] = rows[now]["best_s"] / rows["vsplan plan before: at the limits, no check"]["best_s"]
    # The command itself (figures and files included), both ways.
    import tempfile

    def command(scenario, check):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            vsplan.run_plan(scenario, output=Path(tmp) / "out", check=check)
            return time.perf_counter() - t0

    before_sc = sc.replace(planner__limit_fraction=1.0)
    cmd_before = min(command(before_sc, 0) for _ in range(max(1, args.repeats // 2)))
    cmd_now = min(command(sc, None) for _ in range(max(1, args.repeats // 2)))
    out_cmd = {"before_s": cmd_before, "now_s": cmd_now, "ratio": cmd_now / cmd_before}
    out = {"scenario": sc.name, "candidates": args.candidates, "method": args.method, "results": rows,
           "command": out_cmd}

    binary = find_binary(args.build_dir)
    if binary is not None:
        res = subprocess.run([str(binary), str(args.candidates), str(args.repeats), args.method],
                             capture_output=True, text=True, check=True)
        out["cpp"] = [json.loads(line) for line in res.stdout.splitlines() if line.strip()]

    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    main_row = rows["planner, all cores"]
    print(f"scenario {sc.name}: {args.candidates} candidates, method {args.method}, best of {args.repeats}")
    print(f"{'configuration':<44} {'wall s':>8} {'median':>8} {'ik':>8} {'planning':>9} {'param.':>8} "
          f"{'eval.':>8} {'P(best)':>8}  best from")
    for name, r in rows.items():
        t = r["timing"]
        print(f"{name:<44} {r['best_s']:>8.4f} {r['median_s']:>8.4f} {t['ik']:>8.4f} {t['planning']:>9.4f} "
              f"{t['parameterisation']:>8.4f} {t['evaluation']:>8.4f} {r['probability']:>8.4f}  {r['source']}")
    one = rows["planner, 1 thread"]["best_s"]
    line = rows["straight line only"]["best_s"]
    print(f"speed-up from threads: {one / main_row['best_s']:.2f}x; "
          f"{args.candidates} candidates cost {main_row['best_s'] / line:.1f}x the straight-line plan; "
          f"target 1 s: {'met' if main_row['best_s'] <= 1.0 else 'MISSED'}, aim 0.1 s: "
          f"{'met' if main_row['best_s'] <= 0.1 else 'missed'}")
    ratio = rows[now]["ratio_to_before"]
    print(f"vsplan.plan with room and the closed-loop check: {ratio:.2f}x the old path (the engine alone)")
    print(f"the command vsplan plan (figures and files): {out_cmd['now_s']:.2f} s against {out_cmd['before_s']:.2f} s "
          f"before, {out_cmd['ratio']:.2f}x (target 1.3x: {'met' if out_cmd['ratio'] <= 1.3 else 'MISSED'})")
    if "cpp" in out:
        print(f"C++ program {binary}:")
        for r in out["cpp"]:
            print(f"  {r['config']:<18} {r['seconds']:.4f} s (ik {r['ik']:.4f}, planning {r['planning']:.4f}, "
                  f"param. {r['parameterisation']:.4f}, eval. {r['evaluation']:.4f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
