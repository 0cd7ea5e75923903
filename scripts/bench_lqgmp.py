#!/usr/bin/env python3
"""LQG-MP propagation speed: the engine (from C++ and from Python) against plain NumPy.

The scene is the paper's (python/vsplan/data/scenarios/paper.toml, read here): a PUMA 560, the
camera 15 cm behind and 5 cm beside the flange, the target the flange pose at the goal
configuration, and a straight joint-space line of 100 control periods from the start
configuration (both inside the arm's joint limits, which propagate checks). The NumPy
baseline computes the same equations of docs/method.md s.1-5 at every step (DH forward kinematics,
geometric Jacobian, h, the analytic H, N, LQR and Kalman gains, F_t, G_t, R_t, J X J') with
plain NumPy arrays, as a Python user would write it. All timings are best of several runs in
this same process, so the ratio is measured under the same machine load.

    .venv/bin/python scripts/bench_lqgmp.py [--steps 100] [--build-dir build/wheel] [--quick]

--quick (for the test suite): 20 steps, a few repeats; the same checks and output.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import vsplan

ROOT = Path(__file__).resolve().parents[1]
DEG = np.pi / 180.0

# PUMA 560, standard DH (Corke), as compiled into the engine: rows (a, alpha, d).
PUMA_DH = np.array(
    [[0.0, np.pi / 2, 0.0], [0.4318, 0.0, 0.0], [0.0203, -np.pi / 2, 0.15005],
     [0.0, np.pi / 2, 0.4318], [0.0, -np.pi / 2, 0.0], [0.0, 0.0, 0.0]]
)


def scene(steps: int):
    """The paper scenario's arm, start, goal, joint noise and period; the camera's noise model is
    the default (the paper's, which the NumPy baseline below writes out)."""
    sc = vsplan.scenario.load_default()
    robot = vsplan.models.load("puma560")
    q_goal, q_start, sigma = np.asarray(sc.q_goal), np.asarray(sc.q_start), np.asarray(sc.joint_noise_std)
    hand_eye = np.eye(4)
    hand_eye[:3, 3] = (0.0, 0.05, -0.15)
    model = vsplan.Model(robot, vsplan.EyeInHandCamera(hand_eye, vsplan.CameraNoise()), robot.fk(q_goal), sigma, sc.tau)
    s = np.linspace(0.0, 1.0, steps + 1)[:, None]
    return model, (1 - s) * q_start + s * q_goal


# ---------------------------------------------------------------- plain NumPy, docs/method.md s.1-5

def skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def fk_jacobian(q):
    T = np.eye(4)
    zs, ps = [], []
    for (a, alpha, d), qi in zip(PUMA_DH, q):
        zs.append(T[:3, 2].copy())
        ps.append(T[:3, 3].copy())
        c, s, ca, sa = np.cos(qi), np.sin(qi), np.cos(alpha), np.sin(alpha)
        T = T @ np.array([[c, -s * ca, s * sa, a * c], [s, c * ca, -c * sa, a * s], [0, sa, ca, d], [0, 0, 0, 1.0]])
    p = T[:3, 3]
    J = np.zeros((6, len(q)))
    for i, (z, o) in enumerate(zip(zs, ps)):
        J[:3, i] = np.cross(z, p - o)
        J[3:, i] = z
    return T, J


def theta_u(R):
    c = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    th = np.arccos(c)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return v / 2.0 if th < 1e-8 else th / (2.0 * np.sin(th)) * v


def camera(T, J, hand_eye, target, k=(0.005, 0.008, 0.035, 0.042, 1e-4, 1e-4)):
    bTc = T @ hand_eye
    cRb = bTc[:3, :3].T
    t = cRb @ (target[:3, 3] - bTc[:3, 3])
    tu = theta_u(cRb @ target[:3, :3])
    th = np.linalg.norm(tu)
    c2 = 1.0 / 12.0 if th < 1e-2 else 1.0 / th**2 - 1.0 / (2.0 * th * np.tan(th / 2.0))
    S = skew(tu)
    Lw = np.eye(3) - 0.5 * S + c2 * S @ S
    W = cRb @ J[3:]
    H = np.vstack([-cRb @ J[:3] + skew(cRb @ (target[:3, 3] - T[:3, 3])) @ W, -Lw @ W])
    d = np.linalg.norm(t)
    phi = np.arctan2(np.hypot(t[0], t[1]), t[2])
    std = np.array([k[0] * d + k[4], k[0] * d + k[4], k[1] * d + k[4],
                    k[2] * phi**2 + k[5], k[2] * phi**2 + k[5], k[3] * phi**2 + k[5]])
    return H, np.diag(std**2)


def propagate_numpy(q_traj, hand_eye, target, sigma, tau, alpha=1.0, beta=1.0):
    n = q_traj.shape[1]
    l = len(q_traj) - 1
    I = np.eye(n)
    A, B, C, D = I, tau * I, alpha * I, beta * I
    M = np.diag(sigma**2)
    S = C
    L = [None] * l
    for t in range(l - 1, -1, -1):
        L[t] = -np.linalg.solve(B.T @ S @ B + D, B.T @ S @ A)
        S = C + A.T @ S @ A + A.T @ S @ B @ L[t]
    P = M.copy()
    R = np.zeros((2 * n, 2 * n))
    R[:n, :n] = P
    T, J = fk_jacobian(q_traj[0])
    ee_cov = [J[:3] @ P @ J[:3].T]
    Z = np.zeros((n, 6))
    for t in range(1, l + 1):
        T, J = fk_jacobian(q_traj[t])
        H, N = camera(T, J, hand_eye, target)
        Pm = A @ P @ A.T + M
        K = Pm @ H.T @ np.linalg.inv(H @ Pm @ H.T + N)
        IKH = I - K @ H
        P = IKH @ Pm @ IKH.T + K @ N @ K.T
        P = 0.5 * (P + P.T)
        F = np.block([[A, B @ L[t - 1]], [K @ H @ A, A + B @ L[t - 1] - K @ H @ A]])
        G = np.block([[I, Z], [K @ H, K]])
        Q = np.block([[M, Z], [Z.T, N]])
        R = F @ R @ F.T + G @ Q @ G.T
        R = 0.5 * (R + R.T)
        ee_cov.append(J[:3] @ R[:n, :n] @ J[:3].T)
    return R, np.array(ee_cov)


def best_seconds(f, repeats):
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def find_bench(build_dir: str | None) -> Path | None:
    dirs = [Path(build_dir)] if build_dir else [ROOT / "build" / "wheel"]
    for d in dirs:
        for cand in (d / "bench_lqgmp", d / "tests" / "bench" / "bench_lqgmp"):
            if cand.is_file():
                return cand
    return None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=None, help="control periods (default 100; --quick 20)")
    ap.add_argument("--repeats", type=int, default=None, help="engine runs, best of (default 300; --quick 5)")
    ap.add_argument("--numpy-repeats", type=int, default=None, help="default 5; --quick 1")
    ap.add_argument("--build-dir", help="folder with the bench_lqgmp program (default build/wheel)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="a short run for the test suite (fewer steps and repeats)")
    args = ap.parse_args()
    for name, full, quick in (("steps", 100, 20), ("repeats", 300, 5), ("numpy_repeats", 5, 1)):
        if getattr(args, name) is None:
            setattr(args, name, quick if args.quick else full)
    if args.steps < 1:
        ap.error("--steps: expected >= 1")

    model, q = scene(args.steps)
    he, tgt, sig, tau = model.camera.hand_eye, model.target, model.joint_noise_std, model.tau

    # The two implementations must agree before their times mean anything.
    b = vsplan.propagate(model, q)
    R_np, ee_np = propagate_numpy(q, he, tgt, sig, tau)
    rel = max(np.abs(b.R[-1] - R_np).max() / np.abs(R_np).max(), np.abs(b.ee_cov - ee_np).max() / np.abs(ee_np).max())
    if rel > 1e-6:
        print(f"bench_lqgmp: engine and NumPy disagree (relative {rel:.2e})", file=sys.stderr)
        return 1

    py_s = best_seconds(lambda: vsplan.propagate(model, q), args.repeats)
    np_s = best_seconds(lambda: propagate_numpy(q, he, tgt, sig, tau), args.numpy_repeats)
    out = {
        "steps": args.steps,
        "dof": model.dof,
        "engine_from_python_us": py_s * 1e6,
        "engine_from_python_us_per_step": py_s * 1e6 / args.steps,
        "numpy_us": np_s * 1e6,
        "numpy_us_per_step": np_s * 1e6 / args.steps,
        "ratio_numpy_over_engine_python": np_s / py_s,
        "agreement_rel": rel,
    }
    exe = find_bench(args.build_dir)
    if exe is not None:
        cpp_repeats = args.repeats if args.quick else max(args.repeats, 1000)
        res = subprocess.run([str(exe), str(args.steps), str(cpp_repeats)], capture_output=True, text=True, check=True)
        cpp = json.loads(res.stdout.strip().splitlines()[-1])
        out["engine_from_cpp_us"] = cpp["propagate_us"]
        out["engine_from_cpp_us_per_step"] = cpp["propagate_us_per_step"]
        out["gains_only_cpp_us"] = cpp["gains_us"]
        out["ratio_numpy_over_engine_cpp"] = np_s * 1e6 / cpp["propagate_us"]
        # docs/method.md s.20: the position-servo model (the state doubles), same run.
        out["servo_engine_from_cpp_us"] = cpp.get("servo_propagate_us")
        out["servo_over_integrator_cpp"] = cpp.get("servo_over_integrator")
    else:
        out["engine_from_cpp_us"] = None
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"LQG-MP, {args.steps} steps, {model.dof}-DOF PUMA 560 (engine vs NumPy agree to {rel:.1e})")
    if out["engine_from_cpp_us"] is not None:
        print(f"  engine from C++    {out['engine_from_cpp_us']:9.1f} us  ({out['engine_from_cpp_us_per_step']:.3f} us/step)"
              f"  gains only {out['gains_only_cpp_us']:.1f} us")
    else:
        print("  engine from C++    (bench_lqgmp not found; build with VSPLAN_BUILD_TESTS=ON or pass --build-dir)")
    print(f"  engine from Python {out['engine_from_python_us']:9.1f} us  ({out['engine_from_python_us_per_step']:.3f} us/step)")
    print(f"  plain NumPy        {out['numpy_us']:9.1f} us  ({out['numpy_us_per_step']:.3f} us/step)")
    ratio_line = f"  NumPy / engine: {out['ratio_numpy_over_engine_python']:.0f}x from Python"
    if out["engine_from_cpp_us"] is not None:
        ratio_line += f", {out['ratio_numpy_over_engine_cpp']:.0f}x from C++"
    print(ratio_line)
    if out.get("servo_engine_from_cpp_us") is not None:
        print(f"  position servo     {out['servo_engine_from_cpp_us']:9.1f} us  from C++, "
              f"{out['servo_over_integrator_cpp']:.2f}x the integrator's (the state doubles; target <= 2.5x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
