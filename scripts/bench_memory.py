#!/usr/bin/env python3
"""Peak resident memory of long Monte Carlos from the command line, against the number of runs.

Runs the command line (`python -m vsplan pbvs --runs N` on the shipped paper scenario, by
default) once per N in a child process and reads the child's peak resident set size from the
kernel (os.wait4's ru_maxrss, the same figure as `/usr/bin/time -v`'s "Maximum resident set
size"). The first N (10^4) is the baseline of the same run: every larger N is shown as its
growth over it and as bytes per extra run. Memory is flat in the runs when that growth is a few
MB at most: the Monte Carlo tallies the runs and keeps only the traces drawn and a bounded
sample of end points (README: "Memory of long Monte Carlos").

    .venv/bin/python scripts/bench_memory.py [--runs 10000 100000 1000000] [--command pbvs]
                                             [--limit-mb 300] [--scenario FILE] [--report-every S]

--command validate measures `vsplan validate --trajectory T --runs N` instead, T being the
trajectory `vsplan plan` writes for the same scenario (planned once, outside the measurement).
Exit status 1 when a run fails or a peak exceeds --limit-mb (the bound of the README).
--quick (for the test suite): --runs 100 300 unless given.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _hwm_mb(pid: int) -> float | None:
    """The peak resident set size so far of a running process (VmHWM), MB."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


def measure(cmd: list[str], report_every: float = 0.0) -> dict:
    """Runs cmd; its peak RSS (MB), wall and CPU time (s), exit status and JSON output. With
    report_every > 0, the peak so far is printed on stderr that often while it runs."""
    t0 = time.perf_counter()
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        proc = subprocess.Popen(cmd, stdout=out, stderr=err)
        next_report = t0 + report_every
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            time.sleep(0.5)
            if report_every > 0 and time.perf_counter() >= next_report:
                next_report += report_every
                print(f"  ... {time.perf_counter() - t0:.0f} s: peak so far {_hwm_mb(proc.pid) or float('nan'):.1f} MB",
                      file=sys.stderr, flush=True)
        proc.returncode = os.waitstatus_to_exitcode(status)
        wall = time.perf_counter() - t0
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read().decode(errors="replace"), err.read().decode(errors="replace")
    doc = None
    if proc.returncode == 0:
        try:
            doc = json.loads(stdout)
        except ValueError:
            pass
    return {"rc": proc.returncode, "peak_mb": usage.ru_maxrss / 1024.0, "wall_s": wall,
            "cpu_s": usage.ru_utime + usage.ru_stime, "doc": doc, "stderr": stderr.strip()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, nargs="+", default=None,
                    help="Monte Carlo sizes; the first is the baseline (default 10^4 10^5 10^6; --quick 100 300)")
    ap.add_argument("--command", choices=["pbvs", "validate"], default="pbvs")
    ap.add_argument("--scenario", default=None, help="scenario file (default: the shipped paper scenario)")
    ap.add_argument("--report-every", type=float, default=0.0, metavar="S",
                    help="print the peak so far of a running command every S seconds on stderr")
    ap.add_argument("--limit-mb", type=float, default=300.0, help="fail when a peak exceeds this (default 300)")
    ap.add_argument("--quick", action="store_true", help="a short run for the test suite")
    args = ap.parse_args()
    if args.runs is None:
        args.runs = [100, 300] if args.quick else [10_000, 100_000, 1_000_000]

    base = [sys.executable, "-m", "vsplan"]
    scenario = [args.scenario] if args.scenario else []
    with tempfile.TemporaryDirectory(prefix="vsplan-bench-memory-") as tmp:
        work = Path(tmp)
        extra: list[str] = []
        if args.command == "validate":
            r = measure(base + ["plan", *scenario, "-o", str(work / "plan"), "--json", "--quiet"])
            if r["rc"] != 0:
                print(f"vsplan plan failed ({r['rc']}): {r['stderr']}", file=sys.stderr)
                return 1
            extra = ["--trajectory", str(work / "plan" / "trajectory.csv")]

        print(f"peak resident memory of `vsplan {args.command} --runs N` "
              f"({args.scenario or 'the shipped paper scenario'}; {os.cpu_count()} cores)")
        head = f"{'runs':>10} {'peak RSS MB':>12} {'vs baseline MB':>15} {'bytes/extra run':>16} {'wall s':>8} {'CPU s':>8}"
        print(head)
        print("-" * len(head))
        failed, base_row = False, None
        for n in args.runs:
            r = measure(base + [args.command, *scenario, *extra, "--runs", str(n), "-o", str(work / f"out-{n}"),
                                "--json", "--quiet"], args.report_every)
            if r["rc"] != 0 or r["doc"] is None:
                print(f"{n:>10} FAILED (exit {r['rc']}): {r['stderr'][-500:]}")
                failed = True
                continue
            mc = r["doc"]["pbvs"]["montecarlo"] if args.command == "pbvs" else r["doc"]["montecarlo"]
            assert int(mc["runs"]) == n, (mc["runs"], n)
            if base_row is None:
                base_row = (n, r["peak_mb"])
                growth, per_run = "(baseline)", "-"
            else:
                d = r["peak_mb"] - base_row[1]
                growth = f"{d:+.1f}"
                per_run = f"{d * 2**20 / (n - base_row[0]):+.2f}" if n != base_row[0] else "-"
            print(f"{n:>10} {r['peak_mb']:>12.1f} {growth:>15} {per_run:>16} {r['wall_s']:>8.1f} {r['cpu_s']:>8.1f}",
                  flush=True)
            if r["peak_mb"] > args.limit_mb:
                print(f"  peak {r['peak_mb']:.1f} MB exceeds --limit-mb {args.limit_mb:g}")
                failed = True
        return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
