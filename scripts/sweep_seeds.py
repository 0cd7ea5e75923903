#!/usr/bin/env python3
"""Does the plan's number hold at every seed? For each seed: `vsplan plan S --seed k` (with its
closed-loop check), then `vsplan validate S --seed k --trajectory <that plan> --runs N`, and the
agreement rule (docs/method.md s.15) on the validation. Prints one row per seed and a summary;
exits 1 when a seed disagrees without the plan's own check having said so.

    scripts/sweep_seeds.py paper --seeds 1-10 --runs 20000
    scripts/sweep_seeds.py my.toml --seeds 1,2,5 --runs 5000 --json
    scripts/sweep_seeds.py paper --quick     # the test suite's: seeds 1-2, 1000 runs, checks of 300, 4 candidates
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import vsplan
from vsplan import api


def seeds_from(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-", 1)
            out.extend(range(int(a), int(b) + 1))
        else:
            out.append(int(part))
    return out


def sweep(scenario: str, seeds: list[int], runs: int, check: int | None = None, candidates: int | None = None) -> dict:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in seeds:
            p = api.run_plan(scenario, output=Path(tmp) / f"plan-{k}", seed=k, check=check, candidates=candidates)
            traj = Path(p["output"]) / "trajectory.csv"
            v = api.run_validate(scenario, output=Path(tmp) / f"validate-{k}", seed=k, trajectory=traj, runs=runs)
            pred, mc = v["prediction"]["exact"], v["montecarlo"]["success_rate"]
            chk = p["check"]
            rows.append({"seed": k, "predicted": pred, "simulated": mc, "runs": runs,
                         "agrees": bool(vsplan.prediction_agrees(pred, mc, runs)),
                         "check_runs": chk.get("runs", 0), "check_rate": chk.get("success_rate"),
                         "check_agrees": chk.get("agrees"), "check_tries": len(chk.get("tries", [])),
                         "clip_probability": p["prediction"]["validity"].get("clip_probability"),
                         "abort_probability": p["prediction"]["validity"].get("abort_probability"),
                         "duration_s": p["prediction"]["duration_s"], "plan_s": p["timing_s"]["plan"]})
    agree = sum(r["agrees"] for r in rows)
    unflagged = [r["seed"] for r in rows if not r["agrees"] and r["check_agrees"] is not False]
    return {"scenario": scenario, "runs": runs, "rows": rows, "agree": agree, "seeds": len(rows),
            "disagree_unflagged": unflagged}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenario", help="scenario file or shipped name")
    ap.add_argument("--seeds", default=None, help="seeds, e.g. 1-10 or 1,3,5 (default 1-10; --quick 1-2)")
    ap.add_argument("--runs", type=int, default=None,
                    help="validation Monte Carlo runs per seed (default 20000; --quick 1000)")
    ap.add_argument("--check", type=int, default=None, help="the plan's check runs (default: the scenario's; --quick 300)")
    ap.add_argument("--candidates", type=int, default=None, help="candidates (default: the scenario's; --quick 4)")
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    ap.add_argument("--quick", action="store_true", help="a short run for the test suite")
    a = ap.parse_args(argv)
    for name, full, quick in (("seeds", "1-10", "1-2"), ("runs", 20000, 1000), ("check", None, 300),
                              ("candidates", None, 4)):
        if getattr(a, name) is None:
            setattr(a, name, quick if a.quick else full)
    out = sweep(a.scenario, seeds_from(a.seeds), a.runs, a.check, a.candidates)
    if a.json:
        print(json.dumps(out, indent=1))
    else:
        print(f"{out['scenario']}: validation over {a.runs} runs per seed")
        print(" seed  predicted  simulated  agrees | plan check: rate  agrees tries | clip<=  abort<=  dur_s  plan_s")
        for r in out["rows"]:
            cr = "-" if r["check_rate"] is None else f"{100 * r['check_rate']:6.2f} %"
            print(f"{r['seed']:5d}  {100 * r['predicted']:7.2f} %  {100 * r['simulated']:7.2f} %  {str(r['agrees']):6s} |"
                  f" {cr:>16s}  {str(r['check_agrees']):6s} {r['check_tries']:5d} | {r['clip_probability']:.3f}"
                  f"  {r['abort_probability']:.3f}  {r['duration_s']:5.2f}  {r['plan_s']:6.2f}")
        print(f"{out['agree']} of {out['seeds']} seeds agree; disagreeing without the plan saying so: "
              f"{out['disagree_unflagged'] or 'none'}")
    return 1 if out["disagree_unflagged"] else 0


if __name__ == "__main__":
    sys.exit(main())
