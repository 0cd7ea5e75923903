#!/usr/bin/env python3
"""Writes docs/scenario_keys.md, the reference of every scenario key, from the schema file
python/vsplan/data/scenario_schema.toml (read with the standard library's tomllib).

    .venv/bin/python scripts/gen_scenario_keys.py            # rewrite docs/scenario_keys.md
    .venv/bin/python scripts/gen_scenario_keys.py --stdout   # print it (tests/python/test_docs.py compares)

The page is never edited by hand: tests/python/test_docs.py fails when it differs from this
script's output. Defaults that live in the engine (the schema's `engine_default`) are read from
the installed engine, vsplan._core, in file units; everything else comes from the schema alone."""

from __future__ import annotations

import argparse
import math
import sys
import tomllib
from pathlib import Path

from vsplan.toml_edit import toml_value  # the one TOML writer of the package

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = ROOT / "python" / "vsplan" / "data" / "scenario_schema.toml"
PAGE = ROOT / "docs" / "scenario_keys.md"

SECTIONS = {
    "scenario": "name, description and the seed of every random choice",
    "robot": "the arm: a shipped model or a URDF / xacro chain, and the tool",
    "camera": "the eye-in-hand camera: where it sits and its noise (paper model or a points camera)",
    "target": "the target pose, and its prior when it is known only roughly",
    "start": "the start configuration",
    "motion": "control period, joint noise, limits and the actuator model",
    "tolerance": "the tolerance box (position, optionally orientation)",
    "lqg": "the tracker: LQR weights, initial estimate, gate and abort",
    "planner": "candidate planning, ranking, timing and the closed-loop check",
    "pbvs": "the plain PBVS baseline",
    "montecarlo": "the closed-loop Monte Carlo",
    "optimize": "the optimisation budget of `vsplan plan --optimize` and `vsplan demo`",
    "map": "the probability map's targets (`vsplan map`)",
    "mujoco": "the physics arm of `vsplan experiment` (all optional)",
    "output": "where the commands write",
}


def engine_default(where: str) -> str:
    """The engine's default named by the schema, in file units (from the installed vsplan._core)."""
    from vsplan import _core  # the engine: these values are written once, there

    if where.startswith("CameraNoise."):
        return toml_value(float(getattr(_core.CameraNoise(), where.split(".", 1)[1]))) + " (engine)"
    if where == "TrackerSettings.gate_probability":
        return toml_value(float(_core.DEFAULT_GATE_PROBABILITY)) + " (engine)"
    if where == "TrackerSettings.abort_deviation":
        return toml_value(round(math.degrees(float(_core.DEFAULT_ABORT_DEVIATION)), 9)) + " (engine)"
    if where.startswith("MotionLimits.defaults."):
        vel, acc = _core.default_motion_limits(1)
        v = vel if where.endswith("max_joint_speed") else acc
        return toml_value(round(math.degrees(float(v[0])), 9)) + " each (engine)"
    raise SystemExit(f"{SCHEMA.name}: unknown engine_default {where!r}: teach scripts/gen_scenario_keys.py")


def kind(e: dict) -> str:
    t = e["type"]
    if e.get("choices"):
        return " \\| ".join(f'"{c}"' for c in e["choices"])
    if t == "vec":
        n = e.get("length")
        return f"{n} numbers" if n else "list of numbers"
    if t == "matrix":
        rows = f", at least {e['min_rows']}" if e.get("min_rows") else ""
        return f"rows of {e['columns']} numbers{rows}"
    if t == "table":
        return "table of strings"
    return t


def bound(x) -> str:
    if isinstance(x, int) and abs(x) >= 2**62:
        return "2^63-1"
    return toml_value(x)


def value_range(e: dict) -> str:
    lo, hi, pos = e.get("min"), e.get("max"), e.get("positive", False)
    if pos and hi is not None:
        r = f"> 0, <= {bound(hi)}"
    elif pos:
        r = "> 0"
    elif lo is not None and hi is not None:
        r = f"{bound(lo)} to {bound(hi)}"
    elif lo is not None:
        r = f">= {bound(lo)}"
    elif hi is not None:
        r = f"<= {bound(hi)}"
    elif e.get("nonempty"):
        r = "not empty"
    else:
        r = ""
    if r and e["type"] in ("vec", "matrix"):
        r += " each"
    return r


def default(e: dict) -> str:
    if e.get("required"):
        return "**required**"
    if "default" in e:
        return toml_value(e["default"])
    if e.get("engine_default"):
        return engine_default(e["engine_default"])
    return "-"


def render() -> str:
    with SCHEMA.open("rb") as f:
        keys = tomllib.load(f)["key"]
    sections: dict[str, list[dict]] = {}
    for e in keys:
        sections.setdefault(e["key"].split(".")[0], []).append(e)
    out = [
        "# Scenario keys",
        "",
        "<!-- Generated from python/vsplan/data/scenario_schema.toml by scripts/gen_scenario_keys.py;",
        "     do not edit: tests/python/test_docs.py keeps it equal. -->",
        "",
        "Every key of a scenario file, in the schema's order (the order `vsplan init` and the",
        "`scenario.toml` of every output write them). Units are in the key names (`_m`, `_mm`, `_deg`,",
        "`_s`, `_px`, ...); inside, vsplan works in m, rad and s. `dof numbers` is one per joint of the",
        "arm; rotations given as `rpy_deg` are roll, pitch, yaw about the fixed x, y, z axes,",
        "R = Rz(yaw) Ry(pitch) Rx(roll). A key without a default is optional unless it is **required**;",
        "\"(engine)\" marks a default that lives in the engine, as the engine has it. Ranges are",
        "inclusive. How to write a scenario, and the rules between keys: [scenarios.md](scenarios.md).",
        "",
        "Sections: " + ", ".join(f"[`[{s}]`](#{s})" for s in sections) + ".",
    ]
    for sec, entries in sections.items():
        out += ["", f"## {sec}", "", f"`[{sec}]`: {SECTIONS.get(sec, '')}.", "",
                "| key | type | default | range | meaning |", "| --- | --- | --- | --- | --- |"]
        for e in entries:
            out.append(f"| `{e['key']}` | {kind(e)} | {default(e)} | {value_range(e)} | {e['doc']} |")
    return "\n".join(out) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stdout", action="store_true", help="print the page instead of writing it")
    args = ap.parse_args()
    text = render()
    if args.stdout:
        sys.stdout.write(text)
    else:
        PAGE.write_text(text, encoding="utf-8")
        print(f"wrote {PAGE.relative_to(ROOT)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
