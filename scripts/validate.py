#!/usr/bin/env python3
"""Validation table: the predicted success probability (LQG-MP, by truncation and exactly)
against 10^4 closed-loop Monte Carlo runs for each of the suite's captures (four arms, several
hand-eye transforms, box sizes and noise levels; python/vsplan/validation.py), and the plain PBVS
loop's linearised prediction against its own Monte Carlo.

    .venv/bin/python scripts/validate.py [--runs 10000] [--pbvs-runs 2000] [--seed 0] [--json]
                                         [--build-dir DIR] [--quick]

A row agrees when |exact - simulated| <= max(1.5 points, 3 standard errors). Exit status 1 if a
row disagrees. --build-dir with a development tree (DIR/python/vsplan) imports vsplan from it.
--quick (for the test suite): 1000 runs and 200 PBVS runs per scenario unless given.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=None,
                    help="LQG closed-loop runs per scenario (default 10000; --quick 1000)")
    ap.add_argument("--pbvs-runs", type=int, default=None,
                    help="PBVS runs per scenario (0: skip PBVS; default 2000; --quick 200)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--build-dir", type=Path, default=None)
    ap.add_argument("--quick", action="store_true", help="a short run for the test suite")
    args = ap.parse_args(argv)
    for name, full, quick in (("runs", 10000, 1000), ("pbvs_runs", 2000, 200)):
        if getattr(args, name) is None:
            setattr(args, name, quick if args.quick else full)
    if args.build_dir is not None and (args.build_dir / "python" / "vsplan").is_dir():
        sys.path.insert(0, str(args.build_dir.resolve() / "python"))
    from vsplan import validation

    t = time.perf_counter()
    results = validation.run_suite(runs=args.runs, seed=args.seed, threads=args.threads, pbvs_runs=args.pbvs_runs)
    elapsed = time.perf_counter() - t
    if args.json:
        print(json.dumps({"results": [r.as_dict() for r in results], "seconds": elapsed}))
    else:
        print(validation.format_table(results))
        print(f"\n{len(results)} scenarios in {elapsed:.1f} s; "
              f"{sum(r.agrees for r in results)} of {len(results)} within max(1.5 points, 3 standard errors)")
    return 0 if all(r.agrees for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
