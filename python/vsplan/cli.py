"""The ``vsplan`` command line: plan eye-in-hand visual-servo captures under uncertainty.

Commands: demo, plan, evaluate, validate, pbvs, map, replan, calibrate, experiment, init, scenarios,
models. Start your own scenario with ``vsplan init my.toml`` (``vsplan scenarios`` lists the shipped
ones). Each command writes its files to an output folder (the scenario's ``output.folder`` unless
``--output``), never overwriting a file without ``--force``. ``--json`` prints exactly one JSON document on stdout; messages and
progress bars go to stderr. Exit status: 0 done, 1 the engine failed (e.g. no path found),
2 bad input (scenario, arguments, files).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from typing import Any, Callable

import numpy as np

from vsplan import _core, api, files, report, urdf
from vsplan.scenario import ScenarioError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """argparse, with its usage errors as one line plus a hint (exit status 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _common(p: argparse.ArgumentParser, scenario: bool = True, output: bool = True) -> None:
    if scenario:
        p.add_argument("scenario", nargs="?", default=None, metavar="SCENARIO.toml",
                       help="scenario file (default: the shipped paper scenario)")
    p.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    p.add_argument("--json", action="store_true", help="print one JSON document on stdout, nothing else")
    if output:
        p.add_argument("--output", "-o", default=None, metavar="DIR",
                       help="output folder (default: the scenario's output.folder)")
        p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.add_argument("--quiet", "-q", action="store_true", help="no messages or progress bars on stderr")
    if scenario:
        _trust(p)


def _trust(p: argparse.ArgumentParser) -> None:
    p.add_argument("--trust-xacro", action="store_true",
                   help="expand a .xacro robot with the full xacro language (it may run code, read environment "
                        "variables and any file); by default a robot file is data (docs/robots.md, docs/security.md)")


def _check(p: argparse.ArgumentParser) -> None:
    p.add_argument("--check", type=int, default=None, metavar="N",
                   help="closed-loop Monte Carlo runs that check the chosen plan against its prediction "
                        "(default: the scenario's planner.check_runs; 0: no check)")


def _runs(p: argparse.ArgumentParser, help_: str, default: int | None = None) -> None:
    p.add_argument("--runs", "-n", type=int, default=default, metavar="N", help=help_)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="vsplan", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"vsplan {_core.__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)

    d = sub.add_parser("demo", help="the paper's capture experiment end to end, with a report",
                       description="Plan candidates, rank them by success probability, predict the chosen one's "
                                   "spread, compare the plain PBVS loop, validate both by Monte Carlo; write "
                                   "report.json, report.html, trajectory.csv, scenario.toml and the figures.")
    _common(d)
    _runs(d, "Monte Carlo runs for each loop (default: the scenario's montecarlo.runs)")
    d.add_argument("--candidates", type=int, default=None, help="candidate trajectories (default: the scenario's)")
    _check(d)
    d.set_defaults(func=_cmd_demo)

    ex = sub.add_parser("experiment", help="the paper's experiment on a physics arm (MuJoCo)",
                        description="Calibrate the camera and joint noise on a MuJoCo arm (rendered camera, "
                                    "AprilTag detection), plan and predict with the calibrated model, execute the "
                                    "chosen trajectory and plain PBVS N times each, and report predicted against "
                                    "measured success with 95 % intervals (experiment.json, report.html, figures, "
                                    "a GIF). Needs the optional extra: pip install 'vsplan[mujoco]'.")
    _common(ex)
    _runs(ex, "executions of each loop (default 100)", default=100)
    ex.add_argument("--arm", default="mujoco", choices=["mujoco"], help="the arm to run on (default mujoco)")
    ex.add_argument("--workers", type=int, default=None, help="worker processes (default: up to 2)")
    ex.set_defaults(func=_cmd_experiment)

    pl = sub.add_parser("plan", help="plan, rank and write the chosen trajectory",
                        description="Plan candidate trajectories, rank them by predicted success probability and "
                                    "write the most likely one to trajectory.csv (plus plan.json and figures).")
    _common(pl)
    pl.add_argument("--candidates", type=int, default=None, help="candidate trajectories (default: the scenario's)")
    pl.add_argument("--optimize", action="store_true",
                    help="then optimise the most likely candidates (LQR weights, timing, shape; the scenario's "
                         "[optimize] budget) and write the best result, with the LQR weights it found")
    _check(pl)
    pl.set_defaults(func=_cmd_plan)

    ev = sub.add_parser("evaluate", help="predict the success probability of a given trajectory",
                        description="Predict (LQG-MP; truncation and exact box probability) the success of a "
                                    "trajectory CSV (t_s, q1_rad, ...; one row per control period), optionally "
                                    "with a Monte Carlo of the closed loop.")
    _common(ev)
    ev.add_argument("--trajectory", "-t", required=True, metavar="FILE", help="trajectory CSV (as `vsplan plan` writes)")
    _runs(ev, "Monte Carlo runs (default 0: prediction only)", default=0)
    ev.add_argument("--no-limit-check", action="store_true",
                    help="evaluate a trajectory outside the joint, speed or acceleration limits (analysis only)")
    _check(ev)
    ev.set_defaults(func=_cmd_evaluate)

    va = sub.add_parser("validate", help="predicted against simulated success",
                        description="Plan (or read --trajectory), predict the success probability and check it "
                                    "against a closed-loop Monte Carlo of the full nonlinear system.")
    _common(va)
    _runs(va, "Monte Carlo runs (default: the scenario's montecarlo.runs)")
    va.add_argument("--trajectory", "-t", default=None, metavar="FILE", help="validate this trajectory instead of planning")
    va.add_argument("--no-limit-check", action="store_true",
                    help="validate a trajectory outside the joint, speed or acceleration limits (analysis only)")
    va.set_defaults(func=_cmd_validate)

    pb = sub.add_parser("pbvs", help="the plain PBVS baseline: predicted spread and Monte Carlo",
                        description="Run the plain PBVS loop from the start configuration: its predicted spread "
                                    "and success probability, and its Monte Carlo.")
    _common(pb)
    _runs(pb, "Monte Carlo runs (default: the scenario's montecarlo.runs)")
    pb.set_defaults(func=_cmd_pbvs)

    mp = sub.add_parser("map", help="the success probability over a region of target poses, and the best target",
                        description="For each target of the scenario's [map] section (a grid over a region of the "
                                    "workspace, or a list of positions; orientation 'fixed' or 'facing'), plan "
                                    "map.candidates trajectories and keep the best predicted success probability. "
                                    "Prints the best target; writes map.json, map.csv, map.html, the best target's "
                                    "trajectory.csv, a heat map per slice and a 3-D view. Runs on the engine's "
                                    "threads, or on a Dask cluster with --scheduler (the same numbers).")
    _common(mp)
    mp.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="a Dask distributed scheduler, e.g. tcp://host:8786 (pip install 'vsplan[dask]')")
    mp.set_defaults(func=_cmd_map)
    for action in mp._actions:
        if action.dest == "force":
            action.help = "overwrite existing output files, and map more than map.max_targets grid targets"

    rp = sub.add_parser("replan", help="re-planning online on the simulated arm, against the fixed plan",
                        description="Run the re-planning controller (a re-plan of --candidates every --period s "
                                    "in a worker thread, taken when it predicts --margin more success) on the "
                                    "simulated arm N times through vsplan.execute, and the fixed first plan on the "
                                    "same arms; write replan.json, the first plan's trajectory.csv and replan.png "
                                    "(when it switched).")
    _common(rp)
    _runs(rp, f"simulated runs of each (default {api.REPLAN_RUNS})", default=api.REPLAN_RUNS)
    rp.add_argument("--period", type=float, default=api.REPLAN_PERIOD_S, metavar="S",
                    help=f"re-planning period, s (default {api.REPLAN_PERIOD_S:g})")
    rp.add_argument("--candidates", type=int, default=api.REPLAN_CANDIDATES,
                    help=f"candidates per re-plan (default {api.REPLAN_CANDIDATES})")
    rp.add_argument("--margin", type=float, default=api.REPLAN_MARGIN,
                    help=f"predicted success a re-plan must add to be taken (default {api.REPLAN_MARGIN:g})")
    rp.set_defaults(func=_cmd_replan)

    ca = sub.add_parser("calibrate", help="noise parameters from logs (camera or joints), with 95 %% intervals",
                        description="Fit the camera's measurement noise (camera LOG.csv: repeated pose6 "
                                    "measurements at static configurations) or the arm's per-period joint noise "
                                    "(joints LOG.csv: measured positions and commanded velocities; every actuator "
                                    "model, integrator, position_servo and velocity_lag, is fitted per joint with its "
                                    "time constant, the models are compared by likelihood, the residuals tested for "
                                    "whiteness; a log may hold several motions, with a segment column or a t_s that "
                                    "restarts) by maximum likelihood, with 95 % intervals. Prints a scenario TOML fragment, or updates "
                                    "the scenario given with --write (other keys and comments kept; a key already "
                                    "set to another value is replaced only with --force). The CSV formats are in "
                                    "docs/calibration.md.")
    ca.add_argument("what", choices=["camera", "joints"],
                    help="which to fit: the camera's noise, or the joints' actuator and noise")
    ca.add_argument("log", metavar="LOG.csv", help="the log file")
    ca.add_argument("--model", choices=["paper", "points"], default=None,
                    help="camera noise model (default: the scenario's camera.model, else paper)")
    ca.add_argument("--scenario", default=None, metavar="SCENARIO.toml",
                    help="the scenario whose camera the log is of (for --model points; default: --write's)")
    ca.add_argument("--write", default=None, metavar="SCENARIO.toml", help="update this scenario file with the fit")
    ca.add_argument("--force", action="store_true",
                    help="replace keys the scenario already sets to other values, and an existing --figure file")
    ca.add_argument("--figure", default=None, metavar="FILE.png",
                    help="camera: write the fitted noise against the measured spread")
    ca.add_argument("--json", action="store_true", help="print one JSON document on stdout, nothing else")
    ca.add_argument("--quiet", "-q", action="store_true", help="no messages on stderr")
    _trust(ca)
    ca.set_defaults(func=_cmd_calibrate, seed=None)

    it = sub.add_parser("init", help="write a scenario to start from (a commented copy of a shipped one)",
                        description="Write FILE, a scenario to edit: a shipped scenario (--from, default paper) "
                                    "with its comments, named after FILE and writing into its own output folder "
                                    "(FILE's stem + '-output'). Then: vsplan plan FILE.")
    it.add_argument("file", metavar="FILE.toml", help="the scenario file to write")
    it.add_argument("--from", dest="start", default="paper", metavar="NAME",
                    help="the shipped scenario to start from (vsplan scenarios lists them; default paper)")
    it.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    it.add_argument("--json", action="store_true", help="print one JSON document on stdout, nothing else")
    it.add_argument("--quiet", "-q", action="store_true", help="no messages on stderr")
    it.set_defaults(func=_cmd_init)

    ss = sub.add_parser("scenarios", help="list the shipped scenarios",
                        description="List the scenarios shipped with vsplan: each is a SCENARIO argument by name "
                                    "(vsplan plan uncertain_target) and a start for vsplan init --from.")
    ss.add_argument("--json", action="store_true", help="print one JSON document on stdout, nothing else")
    ss.add_argument("--quiet", "-q", action="store_true", help=argparse.SUPPRESS)
    ss.set_defaults(func=_cmd_scenarios)

    m = sub.add_parser("models", help="list the shipped robot models, or the chains of a URDF/xacro file",
                       description="List the robot models shipped with vsplan (use one as robot.model); with "
                                   "--urdf FILE, the base-to-tip chains FILE holds (their links, movable joints "
                                   "and fixed tool frames), to choose robot.base_link and robot.tip_link.")
    m.add_argument("--urdf", default=None, metavar="FILE", help="a .urdf or .xacro file: list its chains")
    m.add_argument("--xacro-arg", action="append", default=[], metavar="NAME=VALUE",
                   help="an argument of the .xacro file (repeatable)")
    m.add_argument("--package-path", default=None, metavar="PATH",
                   help=f"folders where package:// and $(find) look, '{os.pathsep}'-separated "
                        "(default $VSPLAN_PACKAGE_PATH, else $ROS_PACKAGE_PATH)")
    m.add_argument("--json", action="store_true", help="print one JSON document on stdout, nothing else")
    m.add_argument("--quiet", "-q", action="store_true", help=argparse.SUPPRESS)
    _trust(m)
    m.set_defaults(func=_cmd_models, seed=None)
    return p


# --------------------------------------------------------------------------------------


def _progress(args: argparse.Namespace) -> api.Progress:
    if args.quiet:
        return api.Progress()
    tty = sys.stdout.isatty() and sys.stderr.isatty()
    return api.Progress(bars=tty, messages=False, counts=True)


def _check_count(name: str, value: int | None, minimum: int) -> None:
    if value is not None and value < minimum:
        raise ValueError(f"--{name}: expected an integer >= {minimum}, got {value}")


def _pct(x: Any) -> str:
    return "-" if x is None else f"{100 * x:6.2f} %"


def _print_prediction(title: str, pred: dict) -> None:
    print(f"{title}: predicted success {_pct(pred['truncation'])} (truncation), {_pct(pred['exact'])} (exact)")
    print(f"    final std x, y, z: {', '.join(f'{s:.3f}' for s in pred['final_std_mm'])} mm")
    v = pred.get("validity") or {}
    if v:   # docs/method.md s.19
        print(f"    validity: corrections clip with probability <= {_pct(v['clip_probability'])}, abort <= "
              f"{_pct(v['abort_probability'])}, a measurement gated {_pct(v['gate_probability'])}")
    if "final_rotation_error_std_rad" in pred:   # a box with angle limits: the numbers are 6-D
        std = ", ".join(f"{math.degrees(s):.3f}" for s in pred["final_rotation_error_std_rad"])
        lim = ", ".join(f"{math.degrees(s):.3g}" for s in pred.get("half_angle_rad", []))
        print(f"    pose (position and rotation error) in 6-D; position only {_pct(pred['exact_position'])} (exact); "
              f"final rotation error std {std} deg" + (f" against +-{lim} deg" if lim else ""))


def _print_mc(title: str, mc: dict) -> None:
    lo, hi = mc["confidence_interval"]
    print(f"{title}: simulated {mc['successes']} of {mc['runs']} in the box = {_pct(mc['success_rate'])} "
          f"(95 % {100 * lo:.1f} to {100 * hi:.1f} %), diverged {mc['diverged']}, aborted {mc.get('aborted', 0)}")
    print(f"    final std x, y, z: {', '.join(f'{s:.3f}' for s in mc['final_std_mm'])} mm")


def _print_plan(info: dict) -> None:
    probs = info["probabilities"]
    print(f"planned {info['count']} candidates; ranked by {info['method']} probability (those whose late corrections "
          "are likely to clip last):")
    for rank, i in enumerate(info["ranking"][:5]):
        mark = "  <- chosen" if i == info["best"] else ""
        clip = info.get("clip_probabilities")
        room = f", clip <= {_pct(clip[i])}" if clip is not None and len(clip) > i else ""
        print(f"  {rank + 1:2d}. candidate {i:3d}: {_pct(probs[i])}, {info['durations_s'][i]:.2f} s{room}{mark}")
    if info["count"] > 5:
        print(f"  ... {info['count'] - 5} more")
    no_room = sum(info.get("no_room", []))
    if no_room:   # docs/method.md s.19
        print(f"  {no_room} of {info['count']} candidates have no room for their corrections inside the limits "
              "(timed at 0.2 of them; see plan.json 'rejected')")


def _print_optimization(o: dict) -> None:
    g = o["gains"]
    print(f"optimised candidate {o['candidate']}: {_pct(o['initial_probability'])} -> {_pct(o['probability'])} "
          f"(best candidate {_pct(o['best_candidate_probability'])}); alpha {o['alpha']:.4g}, beta {o['beta']:.4g}, "
          f"{o['initial_duration_s']:.2f} s -> {o['duration_s']:.2f} s")
    print(f"    gained: gains {100 * g['gains']:+.3f}, timing {100 * g['timing']:+.3f}, shape {100 * g['shape']:+.3f} "
          f"points; {o['evaluations']} evaluations in {o['seconds']:.2f} s ({o['stopped']})")
    if o["timing"].get("headroom"):
        print(f"    re-timed with headroom for the tracker: acceleration at {o['timing']['accel_fraction']:.2f} of the limit "
              "(the closed loop agrees with the prediction)")


def _emit(args: argparse.Namespace, doc: dict, human: Callable[[dict], None]) -> int:
    if args.json:
        sys.stdout.write(report.dumps(doc))
    else:
        human(doc)
        if "output" in doc:
            print(f"wrote {', '.join(doc.get('files', []))} to {doc['output']}")
    sys.stdout.flush()
    return EXIT_OK


def _cmd_demo(args: argparse.Namespace) -> int:
    _check_count("runs", args.runs, 0)
    _check_count("candidates", args.candidates, 1)
    _check_count("check", args.check, 0)
    doc = api.run_demo(args.scenario, output=args.output, seed=args.seed, runs=args.runs,
                       candidates=args.candidates, force=args.force, progress=_progress(args), check=args.check)

    def human(d: dict) -> None:
        _print_plan(d["plan"])
        _print_prediction("chosen trajectory", d["prediction"])
        print(api.check_verdict(d["check"]))
        if "montecarlo" in d:
            _print_mc("chosen trajectory", d["montecarlo"])
        _print_prediction("plain PBVS", d["pbvs"]["prediction"])
        if "montecarlo" in d["pbvs"]:
            _print_mc("plain PBVS", d["pbvs"]["montecarlo"])
        c = d["comparison"]
        if "pbvs_over_planned_spread" in c:
            print(f"PBVS ends {c['pbvs_over_planned_spread']:.2f} times as spread out as the planned trajectory")
        if "optimization" in d:
            _print_optimization(d["optimization"])
            if "montecarlo" in d["optimization"]:
                _print_mc("optimised trajectory", d["optimization"]["montecarlo"])
        print(f"total {d['timing_s']['total']:.1f} s; open {d['output']}/report.html")

    return _emit(args, doc, human)


def _cmd_plan(args: argparse.Namespace) -> int:
    _check_count("candidates", args.candidates, 1)
    _check_count("check", args.check, 0)
    doc = api.run_plan(args.scenario, output=args.output, seed=args.seed, candidates=args.candidates,
                       force=args.force, progress=_progress(args), optimize=args.optimize, check=args.check)

    def human(d: dict) -> None:
        _print_plan(d["plan"])
        if "optimization" in d:
            _print_optimization(d["optimization"])
        _print_prediction("chosen trajectory", d["prediction"])
        print(api.check_verdict(d["check"]))

    return _emit(args, doc, human)


def _warn_unchecked(args: argparse.Namespace) -> None:
    if getattr(args, "no_limit_check", False) and not args.quiet:
        print(f"vsplan {args.command}: warning: --no-limit-check: the trajectory is not checked against the "
              "joint, speed and acceleration limits; do not run it on an arm", file=sys.stderr)


def _cmd_evaluate(args: argparse.Namespace) -> int:
    _check_count("runs", args.runs, 0)
    _warn_unchecked(args)
    _check_count("check", args.check, 0)
    doc = api.run_evaluate(args.scenario, args.output, trajectory=args.trajectory, runs=args.runs, seed=args.seed,
                           force=args.force, progress=_progress(args), check_limits=not args.no_limit_check,
                           check=args.check)

    def human(d: dict) -> None:
        _print_prediction(f"trajectory {d['trajectory']}", d["prediction"])
        for s in d["prediction"]["truncation_steps"]:
            print(f"    {s['axis']} {s['side']}: {s['probability']:.4f}")
        if "montecarlo" in d:
            _print_mc("closed loop", d["montecarlo"])
        print(api.check_verdict(d["check"]))

    return _emit(args, doc, human)


def _cmd_validate(args: argparse.Namespace) -> int:
    _check_count("runs", args.runs, 1)
    _warn_unchecked(args)
    doc = api.run_validate(args.scenario, output=args.output, runs=args.runs, seed=args.seed,
                           trajectory=args.trajectory, force=args.force, progress=_progress(args),
                           check_limits=not args.no_limit_check)

    def human(d: dict) -> None:
        _print_prediction("predicted", d["prediction"])
        _print_mc("simulated", d["montecarlo"])
        a = d["agreement"]
        print(f"exact prediction {'inside' if a['exact_inside_interval'] else 'OUTSIDE'} the simulated 95 % interval "
              f"(difference {100 * a['exact_minus_simulated']:+.2f} points)")
        if "target_blind_exact" in d["prediction"]:
            print(f"uncertain target: the target-blind prediction {100 * d['prediction']['target_blind_exact']:.2f} % "
                  f"(difference {100 * a['target_blind_minus_simulated']:+.2f} points)")

    return _emit(args, doc, human)


def _cmd_pbvs(args: argparse.Namespace) -> int:
    _check_count("runs", args.runs, 0)
    doc = api.run_pbvs(args.scenario, output=args.output, runs=args.runs, seed=args.seed, force=args.force,
                       progress=_progress(args))

    def human(d: dict) -> None:
        p = d["pbvs"]["prediction"]
        _print_prediction("plain PBVS", p)
        conv = p["converged_step"]
        print(f"    nominal run {'converged at step ' + str(conv) if conv >= 0 else 'did not converge'} of {p['steps']}")
        if "montecarlo" in d["pbvs"]:
            _print_mc("plain PBVS", d["pbvs"]["montecarlo"])

    return _emit(args, doc, human)


def _cmd_map(args: argparse.Namespace) -> int:
    doc = api.run_map(args.scenario, output=args.output, seed=args.seed, scheduler=args.scheduler, force=args.force,
                      progress=_progress(args))

    def human(d: dict) -> None:
        m = d["map"]
        print(f"mapped {m['targets']} targets ({m['reachable']} reachable), {m['candidates']} candidates each, "
              f"in {m['timing_s']['total']:.1f} s on {m['scheduler']}")
        if m["best"] < 0:
            print("no target is reachable from the start configuration (reasons in map.csv)")
            return
        p = ", ".join(f"{1e3 * x:.1f}" for x in m["best_position_m"])
        print(f"best target {m['best']} at ({p}) mm: predicted success {_pct(m['best_probability'])}")
        order = np.argsort(-np.asarray(m["probabilities"], dtype=float), kind="stable")
        for rank, k in enumerate(order[:5]):
            q = ", ".join(f"{1e3 * x:.1f}" for x in m["positions_m"][k])
            print(f"  {rank + 1:2d}. target {int(k):5d} ({q}) mm: {_pct(m['probabilities'][k])}")
        print(f"its trajectory: {d['output']}/trajectory.csv; open {d['output']}/map.html")

    return _emit(args, doc, human)


def _cmd_replan(args: argparse.Namespace) -> int:
    _check_count("runs", args.runs, 1)
    _check_count("candidates", args.candidates, 1)
    doc = api.run_replan(args.scenario, output=args.output, seed=args.seed, runs=args.runs, period=args.period,
                         candidates=args.candidates, margin=args.margin, force=args.force, progress=_progress(args))

    def human(d: dict) -> None:
        r = d["replan"]
        for name, key in (("re-planning", "replanning"), ("fixed plan", "fixed")):
            m = r[key]
            lo, hi = m["confidence_interval"]
            print(f"{name:12s} simulated {m['successes']} of {r['runs']} = {_pct(m['success_rate'])} "
                  f"(95 % {100 * lo:.1f} to {100 * hi:.1f} %)")
        sw = r["switches"]
        pd = r["paired_difference"]
        print(f"switched {sw['total']} times in {sw['runs_that_switched']} of {r['runs']} runs; paired difference "
              f"{100 * pd['mean']:+.2f} +- {100 * pd['standard_error']:.2f} points; first plan predicted "
              f"{_pct(r['first_plan_predicted'])}")

    return _emit(args, doc, human)


def _cmd_calibrate(args: argparse.Namespace) -> int:
    doc = api.run_calibrate(args.scenario, args.figure, what=args.what, log=args.log, model=args.model,
                            write=args.write, force=args.force)
    if not args.quiet:
        for w in doc.get("warnings", []):
            print(f"warning: {args.log}: {w}", file=sys.stderr)

    def human(d: dict) -> None:
        if "written" in d:
            ch = d["written"]["changed"]
            print(f"{d['written']['file']}: " + (f"set {', '.join(ch)}" if ch else "already has these values"))
            print(d["toml"], end="")
        else:
            print(d["toml"], end="")
        if "figure" in d and not args.quiet:
            print(f"wrote {d['figure']}", file=sys.stderr)

    return _emit(args, doc, human)


def _cmd_experiment(args: argparse.Namespace) -> int:
    _check_count("runs", args.runs, 1)
    if args.workers is not None:
        _check_count("workers", args.workers, 1)
    doc = api.run_experiment(args.scenario, runs=args.runs, arm=args.arm, seed=args.seed, output=args.output,
                         workers=args.workers, force=args.force, progress=_progress(args))

    def human(d: dict) -> None:
        for name, key in (("planned trajectory", "planned"), ("plain PBVS", "pbvs")):
            part = d[key]
            m = part["measured"]
            lo, hi = m["confidence_interval"]
            print(f"{name:18s} predicted {100 * part['predicted']:5.1f} %   measured on the arm "
                  f"{m['successes']}/{m['runs']} = {100 * m['success_rate']:5.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]   "
                  f"gap {part['gap_points']:+.1f} points" + (f"   lost {m['lost']}" if m["lost"] else ""))
        print(f"total {d['timing_s']['total']:.1f} s; open {d['output']}/report.html")

    return _emit(args, doc, human)


def _cmd_init(args: argparse.Namespace) -> int:
    doc = api.init_scenario(args.file, start=args.start, force=args.force)

    def human(d: dict) -> None:
        print(f"wrote {d['file']} (from the shipped scenario '{d['from']}'; output folder {d['output_folder']}); "
              f"edit it, then: vsplan plan {d['file']}")

    return _emit(args, doc, human)


def _cmd_scenarios(args: argparse.Namespace) -> int:
    doc = api.list_scenarios()

    def human(d: dict) -> None:
        for s in d["scenarios"]:
            print(f"{s['name']:18s} {s['robot']} ({s['dof']} DOF), output {s['output_folder']}: {s['description']}")
        print("a name is a SCENARIO argument (vsplan plan NAME); vsplan init FILE --from NAME starts your own")

    return _emit(args, doc, human)


def _cmd_models(args: argparse.Namespace) -> int:
    if args.urdf is not None or args.xacro_arg or args.package_path is not None:
        return _cmd_models_urdf(args)
    doc = api.list_models()

    def human(d: dict) -> None:
        for m in d["models"]:
            lim = np.asarray(m["joint_limits"], dtype=float)
            print(f"{m['name']:10s} {m['dof']} DOF  joints {m['joint_types']}  "
                  f"|flange| at q = 0: {m['flange_distance_at_zero_m']:.3f} m  "
                  f"limits (deg): {' '.join(f'[{lo:.0f},{hi:.0f}]' for lo, hi in np.degrees(lim))}")

    return _emit(args, doc, human)


def _cmd_models_urdf(args: argparse.Namespace) -> int:
    if args.urdf is None:
        raise ValueError("--xacro-arg and --package-path go with --urdf FILE")
    xacro_args = {}
    for item in args.xacro_arg:
        name, eq, value = item.partition("=")
        if not eq or not name:
            raise ValueError(f"--xacro-arg: expected NAME=VALUE, got {item!r}")
        xacro_args[name] = value
    doc = api.list_models(urdf=args.urdf, xacro_args=xacro_args or None, package_path=args.package_path)

    def human(d: dict) -> None:
        u = d["urdf"]
        print(f"{u['file']}: robot '{u['robot']}', {u['links']} links, {u['movable_joints']} movable joints")
        if not u["chains"]:
            print("  no chain with a movable joint")
        for c in u["chains"]:
            joints = ", ".join(f"{j['name']} ({j['type']})" for j in c["joints"])
            print(f"  base_link = \"{c['base_link']}\"  tip_link = \"{c['tip_link']}\"  {c['dof']} joints: {joints}")
            print(f"      links: {' -> '.join(c['links'])}")
            if c["tool_frames"]:
                print(f"      fixed to {c['tip_link']} (also a tip_link, a tool frame): {', '.join(c['tool_frames'])}")
        if u["chains"] and len(u["chains"][0]["base_frames"]) > 1:
            print(f"  fixed to the root (also a base_link): {', '.join(u['chains'][0]['base_frames'][1:])}")
        for note in u["notes"]:
            print(f"  note: {note}")

    return _emit(args, doc, human)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    seed = getattr(args, "seed", None)
    if seed is not None and not 0 <= seed <= 2**63 - 1:   # the option's fault, not the scenario file's
        print(f"vsplan {args.command}: error: --seed: expected an integer from 0 to {2**63 - 1}, got {seed}",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        with urdf.trusting(bool(getattr(args, "trust_xacro", False))):
            return int(args.func(args) or 0)
    except (ScenarioError, report.OutputExists) as e:
        print(f"vsplan: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (ValueError, OSError) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        if isinstance(e, OSError) and msg.startswith("[Errno"):   # the cause in words, with the file
            msg = files.os_error_message(e) if e.filename else (e.strerror or msg)
        print(f"vsplan {args.command}: error: {msg}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except RuntimeError as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"vsplan {args.command}: failed: {msg}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("vsplan: interrupted", file=sys.stderr)
        if api.engine_busy():
            # An engine call that cannot be stopped is still running in a worker thread: leave now
            # (its outputs are written only after it returns, so nothing is half-written), since
            # shutting the interpreter down under it would abort the process.
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(130)
        return 130
