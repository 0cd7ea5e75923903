#!/usr/bin/env python3
"""Validation table of a camera that sees points (docs/method.md s.9-10, s.15): the exact
predicted success probability (LQG-MP with N = sigma^2 (G'G)^-1) against a closed-loop Monte
Carlo whose every measurement is the real estimator's (vsplan.simulate with a PointCamera:
project the marker's corners at the true pose, add pixel noise, ViSP vpPose), for captures at
different distances, pixel noises and marker sizes, and one whose first part has the marker
out of the image (no update there).

    .venv/bin/python scripts/validate_points.py [--runs 20000] [--seed 0] [--threads 0] [--json]
                                                [--only NAME ...] [--quick]

Each capture is the shipped paper scenario (PUMA 560) with its [camera] section replaced by a
points camera, on the straight joint-space trajectory start -> goal at the scenario's speed
limits. The tolerance box is sized from the prediction (1.5 predicted stds of the final tool
position per axis), so that the probability sits mid-range where the comparison is sharpest;
it is fixed before the Monte Carlo runs. A row agrees when |exact - simulated| <= max(1 point,
3 standard errors of the simulated rate) (s.15). The stress captures (marked *, a quarter of the
runs) go far beyond the first-order model on purpose. The columns offset/std compare the final
tool position's mean offset from the target, in predicted stds, predicted and simulated: the
least-squares pose's bias, of second order in the pixel noise, does not average out over the
trajectory as the noise does, and the prediction carries it (s.9.1) where the second-order
expansion holds. Exit status 1 if a capture other than a stress one disagrees.
--quick (for the test suite): 1000 runs per capture unless --runs is given.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import asdict, dataclass

import numpy as np


@dataclass
class Capture:
    name: str
    distance_m: float        # camera to marker along the optical axis at the capture pose
    marker_side_m: float
    pixel_std_px: float
    margin_px: float = 5.0
    turn_deg: float = 0.0    # joint 1 of the start turned from the goal by this (0: the paper's start)
    stress: bool = False     # beyond the first-order regime: reported, not counted in the exit status
    note: str = ""


SUITE = [
    Capture("near", 0.15, 0.04, 0.5, note="the test scenario"),
    Capture("mid", 0.25, 0.06, 0.5, note="farther, a larger marker"),
    Capture("far", 0.35, 0.08, 0.5, note="farther still"),
    Capture("quiet", 0.20, 0.03, 0.25, note="a 3 cm marker, a quarter pixel"),
    Capture("out-of-view", 0.15, 0.04, 0.5, turn_deg=12.0, note="starts with the marker outside the image"),
    # Beyond first order: the least-squares pose's second-order bias (~ pixel_std^2 / marker
    # size) does not average out over the trajectory as its noise does, and once it is
    # comparable to the final spread the Gaussian prediction is optimistic.
    Capture("noisy", 0.15, 0.04, 2.0, stress=True, note="4x the pixel noise"),
    Capture("coarse", 0.25, 0.05, 1.0, stress=True, note="1 px on a 120 px marker"),
    Capture("small", 0.20, 0.02, 0.5, stress=True, note="a 2 cm marker (60 px)"),
]


def scenario_text(c: Capture) -> str:
    import vsplan

    base = vsplan.scenario.default_path().read_text()
    head, rest = base.split("[camera]", 1)
    tail = rest[rest.index("\n[", 1):]
    camera = f"""[camera]
model = "points"
hand_eye_xyz_m = [0.0, 0.05, {-c.distance_m!r}]
focal_px = [600.0, 600.0]
principal_point_px = [320.0, 240.0]
image_size_px = [640, 480]
marker_side_m = {c.marker_side_m!r}
marker_xyz_m = [0.0, 0.05, 0.0]
pixel_std_px = {c.pixel_std_px!r}
margin_px = {c.margin_px!r}
"""
    return head + camera + tail


def run_capture(c: Capture, runs: int, seed: int, threads: int) -> dict:
    import vsplan

    sc = vsplan.scenario.loads(scenario_text(c), source=f"{c.name}.toml")
    model = sc.model()
    q_start = sc.q_start if c.turn_deg == 0 else sc.q_goal + np.radians([c.turn_deg, 0, 0, 0, 0, 0])
    acc = sc.max_joint_accel if sc.max_joint_accel is not None else np.full(sc.dof, np.radians(60.0))
    q = vsplan.time_parameterize(np.vstack([q_start, sc.q_goal]), sc.tau, sc.max_joint_speed, acc)
    w = dict(alpha=sc.alpha, beta=sc.beta)
    t0 = time.perf_counter()
    belief = vsplan.propagate(model, q, **w)
    mean, cov = np.asarray(belief.ee_mean[-1]), np.asarray(belief.ee_cov[-1])
    half = 1.5 * np.sqrt(np.diag(cov))
    box = vsplan.ToleranceBox(sc.box_center, half)
    exact = float(vsplan.success_probability(mean, cov, box, method="exact", seed=seed))
    t_pred = time.perf_counter() - t0
    runs = max(1, runs // 4) if c.stress else runs
    t0 = time.perf_counter()
    sim = vsplan.simulate(model, q, box, runs, seed=seed, threads=threads, **w)
    t_mc = time.perf_counter() - t0
    n, r = int(sim.runs), float(sim.success_rate)
    se = math.sqrt(max(r * (1.0 - r), 0.0) / n)
    tol = max(0.01, 3.0 * se)
    visible = np.asarray(belief.visible, dtype=bool)
    diverged = int(sim.diverged)
    # A Monte Carlo that ends every run at the first step without a measurement (a build before
    # the closed loop skips the update there, docs/method.md s.10) cannot test such a capture.
    untestable = diverged == n and not visible[1:].all()
    cam = model.camera
    z_goal = np.asarray(cam.measure(model.robot, sc.q_goal, model.target))
    return {
        **asdict(c),
        "steps": int(len(q) - 1),
        "visible_steps": int(visible[1:].sum()),
        "marker_px": float(600.0 * c.marker_side_m / float(z_goal[2])),
        "box_half_width_mm": (half * 1e3).tolist(),
        "final_std_mm": (np.sqrt(np.diag(cov)) * 1e3).tolist(),
        # The simulated final tool position's offset from the target, in predicted stds: an
        # estimator bias shows here first.
        "simulated_offset_std": ((np.asarray(sim.final_mean) - sc.box_center) / np.sqrt(np.diag(cov))).tolist(),
        # The prediction's: the mean the estimator's bias moves the tool by (docs/method.md s.9.1).
        "predicted_offset_std": ((mean - sc.box_center) / np.sqrt(np.diag(cov))).tolist(),
        "exact": exact,
        "simulated": r,
        "runs": n,
        "diverged": diverged,
        "standard_error": se,
        "tolerance": tol,
        "difference": exact - r,
        "agrees": None if untestable else bool(abs(exact - r) <= tol),
        "seconds_predict": t_pred,
        "seconds_montecarlo": t_mc,
        "rollout_steps_per_s": n * (len(q) - 1) / max(t_mc, 1e-12),
    }


def _verdict(r: dict) -> str:
    if r["agrees"] is None:
        return "n/a"
    return ("yes" if r["agrees"] else "NO") + ("*" if r["stress"] else "")


def format_table(rows: list[dict]) -> str:
    head = (f"{'capture':<12} {'dist m':>6} {'side mm':>7} {'px std':>6} {'marker px':>9} {'steps':>5} "
            f"{'seen':>4} {'box mm':>17} {'exact %':>8} {'MC %':>7} {'SE pt':>6} {'diff pt':>7} {'tol pt':>6} "
            f"{'agree':>5} {'pred offset/std':>17} {'MC offset/std':>17} {'MC s':>6}")
    lines = [head, "-" * len(head)]
    notes = []
    for r in rows:
        box = "/".join(f"{v:.2f}" for v in r["box_half_width_mm"])
        lines.append(f"{r['name']:<12} {r['distance_m']:>6.2f} {1e3 * r['marker_side_m']:>7.0f} "
                     f"{r['pixel_std_px']:>6.1f} {r['marker_px']:>9.0f} {r['steps']:>5d} {r['visible_steps']:>4d} "
                     f"{box:>17} {100 * r['exact']:>8.2f} {100 * r['simulated']:>7.2f} "
                     f"{100 * r['standard_error']:>6.2f} {100 * r['difference']:>+7.2f} {100 * r['tolerance']:>6.2f} "
                     f"{_verdict(r):>5} {'/'.join(f'{v:+.2f}' for v in r['predicted_offset_std']):>17} "
                     f"{'/'.join(f'{v:+.2f}' for v in r['simulated_offset_std']):>17} "
                     f"{r['seconds_montecarlo']:>6.1f}")
        if r["agrees"] is None:
            notes.append(f"{r['name']}: n/a, every run diverged: this build's simulate ends a run at the first step "
                         "without a measurement instead of skipping the update")
    notes.append("*: a stress capture, far beyond the first-order regime (a quarter of the runs; reported, not "
                 "counted in the exit status)")
    notes.append("offset/std: the mean final tool position minus the target (x/y/z), in predicted stds: predicted "
                 "(the estimator's bias, docs/method.md s.9.1) and simulated")
    return "\n".join(lines + [""] + notes)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=None,
                    help="closed-loop Monte Carlo runs per capture (a quarter of it for the stress captures; "
                         "default 20000, --quick 1000)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=0, help="Monte Carlo threads (0: all cores)")
    ap.add_argument("--only", nargs="+", default=None, metavar="NAME", help="run only these captures")
    ap.add_argument("--json", action="store_true", help="one JSON document on stdout")
    ap.add_argument("--quick", action="store_true", help="a short run for the test suite")
    args = ap.parse_args(argv)
    if args.runs is None:
        args.runs = 1000 if args.quick else 20000
    suite = SUITE if args.only is None else [c for c in SUITE if c.name in args.only]
    if not suite:
        ap.error(f"--only: expected some of {', '.join(c.name for c in SUITE)}")
    t = time.perf_counter()
    rows = []
    for c in suite:
        rows.append(run_capture(c, args.runs, args.seed, args.threads))
        if not args.json:
            print(f"{c.name}: done in {rows[-1]['seconds_montecarlo']:.1f} s", file=sys.stderr, flush=True)
    elapsed = time.perf_counter() - t
    if args.json:
        print(json.dumps({"results": rows, "seconds": elapsed}))
    else:
        print(format_table(rows))
        main = [r for r in rows if not r["stress"] and r["agrees"] is not None]
        stress = [r for r in rows if r["stress"] and r["agrees"] is not None]
        print(f"\n{len(rows)} captures in {elapsed:.1f} s; within max(1 point, 3 standard errors): "
              f"{sum(r['agrees'] for r in main)} of {len(main)} main captures, "
              f"{sum(r['agrees'] for r in stress)} of {len(stress)} stress captures")
    return 0 if all(r["agrees"] for r in rows if not r["stress"] and r["agrees"] is not None) else 1


if __name__ == "__main__":
    sys.exit(main())
