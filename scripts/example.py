#!/usr/bin/env python3
"""vsplan from Python, in a few lines: the commands as functions, then the engine by hand.

    .venv/bin/python scripts/example.py [OUTPUT_DIR]
"""

import sys
import tempfile
from pathlib import Path

import numpy as np

import vsplan

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="vsplan-example-"))

# 1. The shipped paper scenario, cut down so that this runs in seconds.
scenario = vsplan.scenario.load_default().replace(planner__candidates=4, montecarlo__runs=200)

# 2. What `vsplan plan` does: plan, rank, write the chosen trajectory.
plan = vsplan.run_plan(scenario, output=out / "plan", force=True)
print(f"chosen candidate {plan['plan']['best']} of {plan['plan']['count']}: "
      f"predicted success {100 * plan['prediction']['exact']:.1f} %")

# 3. What `vsplan validate --trajectory` does: the same trajectory against a Monte Carlo.
check = vsplan.run_validate(scenario, output=out / "validate", trajectory=out / "plan" / "trajectory.csv", force=True)
mc = check["montecarlo"]
print(f"simulated: {mc['successes']} of {mc['runs']} runs in the box ({100 * mc['success_rate']:.1f} %)")

# 4. The same prediction by hand with the engine (docs/method.md s.3-6).
model, box = scenario.model(), scenario.box()
q_traj = np.loadtxt(out / "plan" / "trajectory.csv", delimiter=",", skiprows=1)[:, 1:]
belief = vsplan.propagate(model, q_traj, alpha=scenario.alpha, beta=scenario.beta, P0=scenario.P0)
p = vsplan.success_probability(belief.ee_mean[-1], belief.ee_cov[-1], box, method="exact", seed=scenario.seed)
print(f"by hand: predicted success {100 * p:.1f} %, final 3-sigma semi-axes "
      f"{np.round(1e3 * np.linalg.norm(belief.ellipsoid(belief.ee_mean.shape[0] - 1)[1], axis=0), 2)} mm")
print(f"files in {out}")
