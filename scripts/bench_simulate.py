#!/usr/bin/env python3
"""Closed-loop Monte Carlo speed: vsplan.simulate (C++, threads=0 and threads=1) against the same
simulation written in NumPy, measured in this run, in rollout-steps per second.

The scene is the suite's "puma560-paper" capture (python/vsplan/validation.py): a PUMA 560, the
camera 15 cm behind and 5 cm beside the flange, a straight joint line of 100 control periods to
the capture pose, 10^4 runs. The NumPy baseline (tests/python/reference.py, numpy_lqg_rollouts) is VECTORISED OVER
THE RUNS: every period it does DH forward kinematics of all runs at once, the camera's cTo, theta-u,
the noise model, the LQR correction and the Kalman update with the same gains, so it is the fast
way to write this in NumPy, not a per-run Python loop. It runs on one core, so the per-core ratio
compares it with threads=1. Beside it, the plain per-run NumPy loop (the same function called
with one run at a time, so each period is a handful of small NumPy operations on one state, as
a straightforward NumPy loop over runs and steps would be) is timed on --loop-runs runs. The C++ benchmark program tests/bench/bench_simulate.cpp (a similar
PUMA scene) is run too when found in --build-dir (default build/wheel, the build of scripts/setup --tests).

Targets: >= 5e5 rollout-steps/s with all cores of this 2-core machine, and >= 100x the
NumPy loop per core; the per-core ratio is printed against both NumPy baselines.

    .venv/bin/python scripts/bench_simulate.py [--runs 10000] [--steps 100] [--build-dir DIR]
        [--versus OTHER_BUILD_DIR] [--quick]

--versus compares this build's C++ program with another version's (e.g. the previous release built
from its commit: `git worktree add /tmp/old <commit> && cmake -S /tmp/old -B /tmp/old/build -G Ninja
-DCMAKE_BUILD_TYPE=Release -DVSPLAN_BUILD_TESTS=ON -DVSPLAN_BUILD_PYTHON=OFF && ninja -C /tmp/old/build
bench_simulate`), interleaved, best of --repeat, with one thread and with all cores, so a machine
shared with other work slows both alike.

--quick (for the test suite): 300 runs, the NumPy loop over 2 runs, one repeat.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "python"))   # the NumPy reference model lives with the tests

import reference  # noqa: E402


def best_of(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=None, help="default 10000; --quick 300")
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--numpy-runs", type=int, default=None, help="runs of the NumPy baseline (default: --runs)")
    ap.add_argument("--loop-runs", type=int, default=None, help="runs of the per-run NumPy loop (default 40; --quick 2)")
    ap.add_argument("--repeat", type=int, default=None, help="default 3; --quick 1")
    ap.add_argument("--build-dir", type=Path, default=ROOT / "build" / "wheel")
    ap.add_argument("--versus", type=Path, default=None,
                    help="another version's build directory holding bench_simulate, timed interleaved with this one")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    ap.add_argument("--quick", action="store_true", help="a short run for the test suite")
    args = ap.parse_args(argv)
    for name, full, quick in (("runs", 10000, 300), ("loop_runs", 40, 2), ("repeat", 3, 1)):
        if getattr(args, name) is None:
            setattr(args, name, quick if args.quick else full)
    build_dir = args.build_dir.resolve()
    if (build_dir / "python" / "vsplan").is_dir():
        sys.path.insert(0, str(build_dir / "python"))
    import vsplan
    from vsplan import _core, validation

    sc = validation.default_suite()[0]
    b = validation.build_scenario(sc)
    m, box = b["model"], b["box"]
    s = np.linspace(0.0, 1.0, args.steps + 1)[:, None]
    q_traj = b["q_start"] + s * (b["q_goal"] - b["q_start"])
    belief = vsplan.propagate(m, q_traj)
    runs, steps = args.runs, args.steps
    total = runs * steps

    t_all = best_of(lambda: vsplan.simulate(m, q_traj, box, runs, seed=1, threads=0), args.repeat)
    t_one = best_of(lambda: vsplan.simulate(m, q_traj, box, runs, seed=1, threads=1), args.repeat)
    threads = vsplan.simulate(m, q_traj, box, 2, threads=0).threads

    np_runs = args.numpy_runs or runs
    noise = dict(k_xy=0.005, k_z=0.008, k_rxy=0.035, k_rz=0.042, floor_t=1e-4, floor_r=1e-4)
    gains = dict(L=np.array(belief.L), K=np.array(belief.K), H=np.array(belief.H), z_nominal=np.array(belief.z_nominal))
    P0 = np.diag(m.joint_noise_std ** 2)
    t_np = best_of(lambda: reference.numpy_lqg_rollouts(reference.PUMA560_DH, m.camera.hand_eye, m.target, noise,
                                                         m.joint_noise_std, m.tau, q_traj, P0=P0, runs=np_runs,
                                                         seed=1, **gains), 1)

    def per_run_loop():
        for r in range(args.loop_runs):
            reference.numpy_lqg_rollouts(reference.PUMA560_DH, m.camera.hand_eye, m.target, noise, m.joint_noise_std,
                                          m.tau, q_traj, P0=P0, runs=1, seed=r, **gains)

    t_loop = best_of(per_run_loop, 1)
    rate_loop = args.loop_runs * steps / t_loop

    rate_all, rate_one, rate_np = total / t_all, total / t_one, np_runs * steps / t_np
    out = dict(runs=runs, steps=steps, threads=threads, seconds_all_cores=t_all, seconds_one_thread=t_one,
               steps_per_second_all_cores=rate_all, steps_per_second_one_thread=rate_one,
               numpy_runs=np_runs, numpy_seconds=t_np, numpy_steps_per_second=rate_np,
               speedup_per_core_vs_vectorised=rate_one / rate_np, speedup_all_cores_vs_vectorised=rate_all / rate_np,
               numpy_loop_runs=args.loop_runs, numpy_loop_seconds=t_loop, numpy_loop_steps_per_second=rate_loop,
               speedup_per_core_vs_loop=rate_one / rate_loop,
               target_all_cores=5e5, target_speedup_per_core=100.0)

    for cand in (build_dir / "bench_simulate", build_dir / "tests" / "bench" / "bench_simulate"):
        if cand.is_file():
            for kind, n in (("lqg", runs), ("pbvs", max(1, runs // 20))):
                res = subprocess.run([str(cand), str(n), str(steps), "0", kind], capture_output=True, text=True,
                                     check=True)
                out[f"cpp_program_{kind}"] = json.loads(res.stdout.strip().splitlines()[-1])
            break

    if args.versus is not None:
        out["versus"] = versus(build_dir, args.versus.resolve(), runs, steps, max(args.repeat, 5))

    if args.json:
        print(json.dumps(out))
        return 0
    print(f"closed-loop Monte Carlo, {runs} runs x {steps} steps (PUMA 560 capture)")
    print(f"  vsplan.simulate threads=0 ({threads} threads): {t_all:7.3f} s  {rate_all:12.0f} rollout-steps/s  "
          f"(target >= 5e5: {'met' if rate_all >= 5e5 else 'NOT met'})")
    print(f"  vsplan.simulate threads=1:              {t_one:7.3f} s  {rate_one:12.0f} rollout-steps/s")
    print(f"  NumPy, vectorised over {np_runs} runs:    {t_np:7.3f} s  {rate_np:12.0f} rollout-steps/s")
    print(f"  NumPy loop, one run at a time ({args.loop_runs} runs): {t_loop:7.3f} s  {rate_loop:12.0f} rollout-steps/s")
    print(f"  per core vs the NumPy loop:       {rate_one / rate_loop:8.1f}x  (target >= 100x: "
          f"{'met' if rate_one / rate_loop >= 100 else 'NOT met'})")
    print(f"  per core vs vectorised NumPy:     {rate_one / rate_np:8.1f}x  (all cores: {rate_all / rate_np:.1f}x)")
    for kind in ("lqg", "pbvs"):
        c = out.get(f"cpp_program_{kind}")
        if c:
            print(f"  C++ program ({kind}, {c['runs']} runs, {c['threads']} threads): {c['steps_per_second']:12.0f} rollout-steps/s")
    v = out.get("versus")
    if v:
        for t in ("1", "0"):
            r = v[t]
            print(f"  C++ program, threads={t}, best of {r['repeat']} interleaved: this {r['this']:12.0f}, "
                  f"{v['other_dir']} {r['other']:12.0f} rollout-steps/s  (ratio {r['ratio']:.3f})")
    return 0


def find_program(d: Path) -> Path:
    for cand in (d / "bench_simulate", d / "tests" / "bench" / "bench_simulate"):
        if cand.is_file():
            return cand
    raise SystemExit(f"--versus/--build-dir: expected a build directory holding bench_simulate, got {d}")


def versus(this_dir: Path, other_dir: Path, runs: int, steps: int, repeat: int) -> dict:
    """Best-of-`repeat` rollout-steps/s of this build's and another build's C++ program, run
    alternately (threads=1, then threads=0 = all cores)."""
    import os

    progs = {"this": find_program(this_dir), "other": find_program(other_dir)}
    res: dict = {"other_dir": str(other_dir)}
    for threads in ("1", "0"):
        best = {"this": 0.0, "other": 0.0}
        for _ in range(repeat):
            for who, prog in progs.items():
                env = dict(os.environ, LD_LIBRARY_PATH=str(prog.parent))
                r = subprocess.run([str(prog), str(runs), str(steps), threads, "lqg"], capture_output=True, text=True,
                                   check=True, env=env)
                best[who] = max(best[who], json.loads(r.stdout.strip().splitlines()[-1])["steps_per_second"])
        res[threads] = dict(best, ratio=best["this"] / best["other"], repeat=repeat)
    return res


if __name__ == "__main__":
    sys.exit(main())
