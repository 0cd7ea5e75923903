"""The ``vsplan`` command line."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

import vsplan
from vsplan import models


def _models_info() -> list[dict]:
    out = []
    for name in models.names():
        r = models.load(name)
        lim = np.degrees(r.joint_limits) if all(t == "R" for t in r.joint_types) else r.joint_limits
        out.append({"name": name, "dof": r.dof, "joint_types": r.joint_types,
                    "joint_limits": r.joint_limits.tolist(),
                    "reach_m": float(np.linalg.norm(r.fk(np.zeros(r.dof))[:3, 3])),
                    "_lim_display": lim})
    return out


def cmd_models(args: argparse.Namespace) -> int:
    info = _models_info()
    if args.json:
        json.dump({"models": [{k: v for k, v in m.items() if not k.startswith("_")} for m in info]},
                  sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    for m in info:
        print(f"{m['name']:12s} dof={m['dof']}  joints={m['joint_types']}  "
              f"|p(q=0)|={m['reach_m']:.3f} m")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="vsplan", description=__doc__)
    p.add_argument("--version", action="version", version=f"vsplan {vsplan.__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    m = sub.add_parser("models", help="list the shipped robot models")
    m.add_argument("--json", action="store_true", help="one JSON document on stdout")
    m.set_defaults(func=cmd_models)
    d = sub.add_parser("demo", help="the paper's capture scenario, end to end")
    d.add_argument("--json", action="store_true", help="one JSON document on stdout")
    d.set_defaults(func=cmd_models)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ValueError as e:
        print(f"vsplan: error: {e}", file=sys.stderr)
        return 2
