"""The functions behind each ``vsplan`` command, for scripts.

Each takes a scenario (a :class:`vsplan.Scenario`, a path, or None for the shipped paper
scenario), writes its files to the output folder and returns the report as a dict (the
same document ``--json`` prints)::

    import vsplan
    report = vsplan.run_demo(output="out", seed=1)
    print(report["prediction"]["exact"], report["montecarlo"]["success_rate"])

The scenario and the output folder are the two positional arguments of every ``run_*``; the
rest are keyword-only, in one order: seed, runs, candidates, what to read, check, the
command's own options, force, progress.

Seeds: the planner and the probabilities use the scenario's seed ``s``; the Monte Carlo of
the planned trajectory ``s + 1``; the Monte Carlo of the PBVS loop ``s + 2``.
"""

from __future__ import annotations

import functools
import threading
import time
from pathlib import Path
from typing import Any, Callable, TypeVar

import numpy as np

from vsplan import _core, calibrate, files, mapping, models, replanning, report, toml_edit
from vsplan import scenario as scenarios
from vsplan import urdf as urdf_files
from vsplan.control import REPLAN_CANDIDATES, REPLAN_MARGIN, REPLAN_PERIOD_S
from vsplan.experiment import run_experiment
from vsplan.optimization import optimize as optimize_trajectory, probability_grid
from vsplan.pipeline import (FIGURE_POINTS, SILENT, Progress, check_trajectory, check_verdict,
                             engine_busy, gaussian_summary, limit_kwargs, plan_candidates, plan_options,
                             predict, resolve_scenario, simulate_plan, simulation_summary, target_error,
                             tracker_settings)
from vsplan.scenario import Scenario, load

__all__ = ["Progress", "engine_busy", "check_verdict", "tracker_settings", "run_demo", "run_plan", "run_evaluate", "run_validate", "run_pbvs", "run_map", "run_replan",
           "run_experiment", "run_calibrate", "list_models",
           "OUTPUT_FILES"]

T = TypeVar("T")


class _Figures:
    """vsplan.figures, imported on first use: matplotlib stays out of ``import vsplan``."""

    def __getattr__(self, name: str) -> Any:
        from vsplan import figures as module

        return getattr(module, name)


figures = _Figures()

#: Files each command writes into its output folder.
OUTPUT_FILES: dict[str, list[str]] = {
    "plan": ["plan.json", "trajectory.csv", "scenario.toml", "candidates.png", "ranking.png"],
    "evaluate": ["evaluation.json", "scenario.toml", "final_spread.png", "truncation.png"],
    "validate": ["validation.json", "trajectory.csv", "scenario.toml", "tube.png", "final_spread.png"],
    "pbvs": ["pbvs.json", "scenario.toml", "pbvs_tube.png", "pbvs_final_spread.png"],
    "demo": ["report.json", "report.html", "trajectory.csv", "scenario.toml", "candidates.png", "ranking.png",
             "tube.png", "pbvs_tube.png", "final_spread.png", "truncation.png", "comparison.png",
             "trajectory_optimized.csv", "optimized.png", "gains.png", "plotly.min.js"],
    # vsplan plan --optimize
    "plan_optimize": ["plan.json", "trajectory.csv", "scenario.toml", "candidates.png", "ranking.png",
                      "optimized.png", "gains.png"],
    "map": ["map.json", "map.csv", "map.html", "trajectory.csv", "scenario.toml", "map_slices.png", "map_3d.png",
            "plotly.min.js"],
    "replan": ["replan.json", "trajectory.csv", "scenario.toml", "replan.png"],
}


# Helpers


_outputs = threading.local()


def _cleans_up(fn: Callable[..., T]) -> Callable[..., T]:
    """A command that fails or is interrupted removes the files it had started writing and
    the output folder if it made it, so that running it again is not blocked."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> T:
        made: list[tuple[Path, bool, list[Path]]] = []
        stack = _outputs.__dict__.setdefault("stack", [])
        stack.append(made)
        try:
            return fn(*args, **kwargs)
        except BaseException:
            for folder, created, fresh in made:
                for path in fresh:
                    try:
                        path.unlink(missing_ok=True)
                    except OSError:
                        pass
                if created:
                    try:
                        folder.rmdir()   # only when empty: never someone else's files
                    except OSError:
                        pass
            raise
        finally:
            stack.pop()

    return wrapper


def _output(sc: Scenario, output: str | Path | None, command: str, force: bool) -> Path:
    folder = report.output_folder(output, sc.output, OUTPUT_FILES[command], force)
    created = not folder.exists()
    fresh = [folder / n for n in OUTPUT_FILES[command] if not (folder / n).exists()]
    folder.mkdir(parents=True, exist_ok=True)
    stack = getattr(_outputs, "stack", None)
    if stack:
        stack[-1].append((folder, created, fresh))
    return folder


def _header(command: str, sc: Scenario, folder: Path) -> dict:
    return {
        "command": command,
        "seed": sc.seed,
        "seeds": {"planner": sc.seed, "probability": sc.seed, "montecarlo": sc.seed + 1, "pbvs_montecarlo": sc.seed + 2},
        "versions": report.versions(),
        "output": str(folder),
        "scenario": sc.summary() | {"description": sc.description},
    }


def _plan_figures(folder: Path, sc: Scenario, info: dict, cands: list, beliefs: list,
                  simulated: dict[int, float] | None = None) -> dict[str, str]:
    other_method = "truncation" if sc.method == "exact" else "exact"
    figures.candidates(folder / "candidates.png", [np.asarray(b.ee_mean) for b in beliefs], info["probabilities"],
                       info["best"], [np.asarray(b.ee_cov) for b in beliefs], sc.box_center, sc.box_half_width)
    figures.ranking(folder / "ranking.png", info["probabilities"], info["best"],
                    other=info[f"probabilities_{other_method}"], method=sc.method, other_method=other_method,
                    simulated=simulated)
    return {"Candidate tool paths with 3-sigma ellipsoids (paper Fig. 8)": "candidates.png",
            "Candidates ranked by predicted success probability": "ranking.png"}


# --------------------------------------------------------------------------------------
# The optimisation (docs/method.md s.16)


def _exact_probabilities(info: dict) -> np.ndarray:
    """The candidates' exact probabilities (what optimize maximises), whatever the ranking method."""
    return np.asarray(info["probabilities"] if info["method"] == "exact" else info["probabilities_exact"], float)


def _optimize_budget(sc: Scenario) -> dict:
    """The scenario's [optimize] section: candidates, max_evaluations, max_seconds (None: none)."""
    o = sc.optimize_settings
    return {"candidates": o.candidates, "max_evaluations": o.max_evaluations, "max_seconds": o.max_seconds}


def _with_tracker(sc: Scenario, alpha: float, beta: float) -> Scenario:
    """The scenario with these LQR weights (what a trajectory was optimised for)."""
    if alpha == sc.alpha and beta == sc.beta:
        return sc
    return sc.replace(lqg__alpha=float(alpha), lqg__beta=float(beta))


def _do_optimize(sc: Scenario, model: Any, box: Any, plan: Any, info: dict, cands: list,
                 progress: Progress) -> tuple[int, Any, dict]:
    """vsplan.optimize from each of the plan's most likely candidates ([optimize] candidates);
    the best result: (candidate index, Optimized, its summary for the report)."""
    budget = _optimize_budget(sc)
    lim = limit_kwargs(sc)
    paths = list(plan.paths)
    results = []
    for i in info["ranking"][: budget["candidates"]]:
        o = progress.task(f"optimising candidate {i}", optimize_trajectory, model, cands[i], box, alpha=sc.alpha,
                          beta=sc.beta, seed=sc.seed, max_evaluations=budget["max_evaluations"],
                          max_seconds=budget["max_seconds"], path=np.asarray(paths[i]), P0=sc.P0,
                          max_joint_speed=lim["max_joint_speed"], max_joint_accel=lim["max_joint_accel"],
                          settings=tracker_settings(sc))
        results.append((int(i), o))
    # The most likely result; within 1e-4 of it (no real difference), the shortest, then the
    # higher-ranked start.
    top = max(o.probability for _, o in results)
    best_i, best = min((r for r in results if r[1].probability >= top - 1e-4), key=lambda r: r[1].duration)
    exact = _exact_probabilities(info)
    summary = best.to_dict() | {
        "candidate": best_i,
        "best_candidate": int(info["best"]),
        "best_candidate_probability": float(exact[info["best"]]),
        "gain_over_best_candidate": float(best.probability - exact[info["best"]]),
        "budget": budget,
        "starts": [{"candidate": i, "initial_probability": o.initial_probability, "probability": o.probability,
                    "alpha": o.alpha, "beta": o.beta, "duration_s": o.duration, "gains": dict(o.gains),
                    "evaluations": o.evaluations, "seconds": o.seconds} for i, o in results],
    }
    return best_i, best, summary


def _optimization_figures(folder: Path, sc: Scenario, model: Any, box: Any, start_belief: Any, start_prob: float,
                          start_index: int, opt: Any) -> dict[str, str]:
    """optimized.png (the optimised trajectory beside the best candidate) and gains.png (the
    probability over alpha and beta for the optimised path)."""
    runs = [{"label": f"best RRT candidate {start_index}", "ee_mean": np.asarray(start_belief.ee_mean),
             "ee_cov": np.asarray(start_belief.ee_cov), "tau": sc.tau, "probability": start_prob},
            {"label": "optimised", "ee_mean": np.asarray(opt.belief.ee_mean), "ee_cov": np.asarray(opt.belief.ee_cov),
             "tau": sc.tau, "probability": opt.probability}]
    figures.optimized(folder / "optimized.png", runs, sc.box_center, sc.box_half_width)
    la = np.log10([sc.alpha, opt.alpha])
    lb = np.log10([sc.beta, opt.beta])
    alphas = 10.0 ** np.linspace(la.min() - 2.0, la.max() + 2.0, 19)
    betas = 10.0 ** np.linspace(lb.min() - 2.0, lb.max() + 2.0, 17)
    lim = limit_kwargs(sc)
    kw = dict(seed=sc.seed, P0=sc.P0, max_joint_speed=lim["max_joint_speed"], max_joint_accel=lim["max_joint_accel"])
    grid = probability_grid(model, opt.trajectory, box, alphas, betas, **kw)
    # The two marked weights' own values on this path (they lie between the grid's points).
    at_start = float(probability_grid(model, opt.trajectory, box, [sc.alpha], [sc.beta], **kw)[0, 0])
    at_chosen = float(probability_grid(model, opt.trajectory, box, [opt.alpha], [opt.beta], **kw)[0, 0])
    figures.gains_contour(folder / "gains.png", alphas, betas, grid, chosen=(opt.alpha, opt.beta),
                          start=(sc.alpha, sc.beta), chosen_probability=at_chosen, start_probability=at_start,
                          title="Predicted success over the LQR weights, on the optimised path")
    return {"The optimised trajectory beside the best RRT candidate: paths, spread, final ellipses": "optimized.png",
            "Predicted success over the LQR weights alpha and beta, for the optimised path": "gains.png"}


# --------------------------------------------------------------------------------------
# The commands


def list_models(urdf: str | Path | None = None, *, xacro_args: dict | None = None, package_path=None,
                trust_xacro: bool | None = None) -> dict:
    """The shipped robot models: name, dof, joint types and limits (rad or m). With ``urdf``
    (a .urdf or .xacro file), the chains it holds instead (vsplan.urdf.describe), under "urdf";
    a .xacro expanded safely unless ``trust_xacro`` (docs/security.md)."""
    if urdf is not None:
        return report.jsonable({"command": "models", "urdf": urdf_files.describe(urdf, xacro_args, package_path=package_path,
                                                                                    trust_xacro=trust_xacro)})

    out = []
    for name in models.names():
        r = models.load(name)
        out.append({"name": name, "dof": int(r.dof), "joint_types": r.joint_types,
                    "joint_limits": np.asarray(r.joint_limits),
                    "flange_distance_at_zero_m": float(np.linalg.norm(np.asarray(r.fk(np.zeros(r.dof)))[:3, 3]))})
    return report.jsonable({"command": "models", "models": out})


def list_scenarios() -> dict:
    """The scenarios shipped in the package (``vsplan scenarios``): name, description, robot and
    output folder of each; any of them is a scenario argument by name and a start for
    :func:`init_scenario`."""
    out = []
    for name in scenarios.shipped():
        sc = load(name)
        out.append({"name": name, "description": sc.description, "file": str(scenarios.shipped_path(name)),
                    "robot": sc.robot_model or str(sc.urdf), "dof": int(sc.dof), "output_folder": str(sc.output)})
    return report.jsonable({"command": "scenarios", "scenarios": out})


def init_scenario(path: str | Path, *, start: str = "paper", force: bool = False) -> dict:
    """Write a scenario to start from at ``path`` (``vsplan init``): the shipped scenario
    ``start`` (see :func:`list_scenarios`) with its comments, renamed after the file and writing
    into its own output folder (``<stem>-output`` beside it), checked by loading it. An existing
    file is kept unless ``force``; the write is atomic."""
    names = scenarios.shipped()
    if start not in names:
        raise ValueError(f"--from: expected a shipped scenario ({', '.join(names)}; vsplan scenarios), got {start!r}")
    path = Path(path)
    if path.suffix != ".toml":
        raise ValueError(f"FILE: expected a scenario file name ending in .toml, got {str(path)!r}")
    if not path.parent.is_dir():
        raise ValueError(f"FILE: {str(path)!r}: the folder {str(path.parent)!r} does not exist")
    files.check_output(path, force)
    stem = path.stem
    source = scenarios.shipped_path(start)
    text = files.read_text(source, "scenario", 1 << 20)
    text, _ = toml_edit.set_keys(text, {("scenario", "name"): stem, ("output", "folder"): f"{stem}-output"},
                                 force=True, source=str(source))
    nl = "\r\n" if "\r\n" in text else "\n"
    header = (f"# {path.name}: started from vsplan's shipped scenario '{start}' (vsplan init). Edit it, then run{nl}"
              f"# `vsplan plan {path.name}`; every key, its unit and its range: docs/scenario_keys.md.{nl}{nl}")
    files.write_atomic(path, header + text)
    sc = load(path)   # what was written is a valid scenario
    # "file" as `vsplan scenarios` names a scenario's file ("scenario" is a summary everywhere else)
    return report.jsonable({"command": "init", "file": str(path), "from": start,
                            "name": sc.name, "output_folder": str(sc.output)})


@_cleans_up
def run_plan(scenario: Scenario | str | Path | None = None, output: str | Path | None = None, *,
             seed: int | None = None, candidates: int | None = None, check: int | None = None,
             optimize: bool = False, force: bool = False, progress: Progress | None = None) -> dict:
    """Plan candidates, rank them by success probability, write the chosen trajectory
    (trajectory.csv), plan.json and the candidate and ranking figures.

    ``check``: closed-loop Monte Carlo runs of the chosen plan (docs/method.md s.19; None: the
    scenario's planner.check_runs, 0: none); plan.json["check"] says whether it agrees.

    ``optimize``: then optimise the most likely candidates (the scenario's [optimize] section;
    docs/method.md s.16) and write the best result instead: trajectory.csv carries the LQR
    weights found (a ``# vsplan tracker:`` line that evaluate and validate read), scenario.toml
    has them as lqg.alpha and lqg.beta, plan.json["optimization"] says what each part gained,
    and optimized.png and gains.png show it."""
    progress = progress or SILENT
    sc = resolve_scenario(scenario, seed=seed, candidates=candidates)
    folder = _output(sc, output, "plan_optimize" if optimize else "plan", force)
    model, box = sc.model(), sc.box()
    t0 = time.perf_counter()
    timing: dict[str, float] = {}
    plan, info, cands, beliefs = plan_candidates(sc, model, box, progress, check_runs=check)
    timing["plan"] = time.perf_counter() - t0
    _, pred, _ = predict(sc, model, box, cands[info["best"]], belief=beliefs[info["best"]])
    figs = _plan_figures(folder, sc, info, cands, beliefs)
    doc = _header("plan", sc, folder) | {"plan": info, "check": info["check"]}
    out_sc, q = sc, cands[info["best"]]
    if optimize:
        t1 = time.perf_counter()
        start_i, opt, summary = _do_optimize(sc, model, box, plan, info, cands, progress)
        timing["optimize"] = time.perf_counter() - t1
        out_sc, q = _with_tracker(sc, opt.alpha, opt.beta), opt.trajectory
        _, opt_pred, _ = predict(out_sc, model, box, q, belief=opt.belief)
        doc["optimization"] = summary | {"start_prediction": pred, "truncation": opt_pred["truncation"],
                                         "final_std_mm": opt_pred["final_std_mm"]}
        pred = opt_pred
        figs |= _optimization_figures(folder, sc, model, box, beliefs[start_i],
                                      float(_exact_probabilities(info)[start_i]), start_i, opt)
    report.write_trajectory(folder / "trajectory.csv", q, sc.tau, hold_steps=0 if optimize else info["hold_steps"])
    if optimize:
        report.append_tracker(folder / "trajectory.csv", out_sc.alpha, out_sc.beta)
    out_sc.save(folder / "scenario.toml")
    timing["total"] = time.perf_counter() - t0
    doc |= {"prediction": pred, "files": ["plan.json", "trajectory.csv", "scenario.toml", *figs.values()],
            "timing_s": timing}
    report.write_json(folder / "plan.json", doc)
    return report.jsonable(doc)


@_cleans_up
def run_evaluate(scenario: Scenario | str | Path | None = None, output: str | Path | None = None, *,
                 seed: int | None = None, runs: int = 0, trajectory: str | Path | np.ndarray,
                 check: int | None = None, check_limits: bool = True, force: bool = False,
                 progress: Progress | None = None) -> dict:
    """Predict the success probability of a given trajectory (a CSV file or an (l+1, dof)
    array, rad), by truncation and exactly; with ``runs`` > 0 also by Monte Carlo.

    The prediction is checked in closed loop (docs/method.md s.19): by that Monte Carlo, else by
    ``check`` runs (None: the scenario's planner.check_runs; 0: none); evaluation.json["check"].

    The trajectory must stay within the arm's joint limits and the scenario's joint speed
    and acceleration limits (the planner's defaults where it gives none), else ValueError
    names the row, the joint and the limit; ``check_limits=False`` evaluates it anyway."""
    progress = progress or SILENT
    sc = resolve_scenario(scenario, seed=seed)
    if runs < 0:
        raise ValueError(f"runs: expected an integer >= 0, got {runs}")
    tracker = None
    if isinstance(trajectory, (str, Path)):
        q = report.read_trajectory(trajectory, sc.dof, sc.tau)
        source = str(trajectory)
        tracker = report.read_tracker(trajectory)
        if tracker is not None:   # the weights it was optimised for (docs/method.md s.16)
            sc = _with_tracker(sc, tracker["alpha"], tracker["beta"])
    else:
        q = np.asarray(trajectory, dtype=float)
        source = "trajectory"
    model, box = sc.model(), sc.box()
    check_trajectory(sc, model, q, source, check_limits)
    folder = _output(sc, output, "evaluate", force)
    t0 = time.perf_counter()
    belief, pred, steps = progress.task("predicting (LQG-MP)", predict, sc, model, box, q, check_limits=check_limits)
    doc = _header("evaluate", sc, folder) | {"trajectory": source, "prediction": pred,
                                             "limits_checked": bool(check_limits)}
    if tracker is not None:
        doc["tracker_from_trajectory"] = tracker
    points, rate = None, None
    check_runs = sc.check_runs if check is None else int(check)
    if check_runs < 0:
        raise ValueError(f"check: expected an integer >= 0 (0: no closed-loop check), got {check_runs}")
    if runs > 0 or check_runs > 0:
        n = runs if runs > 0 else check_runs
        sim = progress.task(f"Monte Carlo ({n} runs)", simulate_plan, sc, model, box, belief, n, sc.seed + 1,
                            False, check_limits=check_limits, stoppable=True)
        mc = simulation_summary(sim, sc.seed + 1)
        if runs > 0:
            doc["montecarlo"] = mc
            points, rate = np.asarray(sim.final_positions), float(sim.success_rate)
        doc["check"] = _mc_check(pred, mc)
    else:
        doc["check"] = {"runs": 0}
    mean, cov = np.asarray(belief.ee_mean[-1]), np.asarray(belief.ee_cov[-1])
    figures.final_spread(folder / "final_spread.png", mean, cov, sc.box_center, sc.box_half_width, points,
                         probability=pred["exact"], simulated=rate)
    figures.truncation(folder / "truncation.png", mean, cov, sc.box_center, sc.box_half_width,
                       [tuple(s) for s in steps], planes=[(s.axis, s.side) for s in steps])
    orientation_figs = _orientation_figures(folder, box, belief, pred)
    sc.save(folder / "scenario.toml")
    doc["files"] = ["evaluation.json", "scenario.toml", "final_spread.png", "truncation.png",
                    *orientation_figs.values()]
    doc["timing_s"] = {"total": time.perf_counter() - t0}
    report.write_json(folder / "evaluation.json", doc)
    return report.jsonable(doc)


@_cleans_up
def run_validate(scenario: Scenario | str | Path | None = None, output: str | Path | None = None, *,
                 seed: int | None = None, runs: int | None = None, trajectory: str | Path | None = None,
                 check_limits: bool = True, force: bool = False, progress: Progress | None = None) -> dict:
    """Predicted against simulated: plan (or read ``trajectory``), predict, then the
    closed-loop Monte Carlo on the full nonlinear system. A given trajectory is checked
    against the limits as in :func:`run_evaluate` (``check_limits=False`` to skip)."""
    progress = progress or SILENT
    sc = resolve_scenario(scenario, seed=seed, runs=runs)
    if sc.runs < 1:
        raise ValueError("runs: expected at least 1 Monte Carlo run to validate against, got 0")
    given = None if trajectory is None else report.read_trajectory(trajectory, sc.dof, sc.tau)
    tracker = None if trajectory is None else report.read_tracker(trajectory)
    if tracker is not None:   # the weights it was optimised for (docs/method.md s.16)
        sc = _with_tracker(sc, tracker["alpha"], tracker["beta"])
    model, box = sc.model(), sc.box()
    if given is not None:
        check_trajectory(sc, model, given, str(trajectory), check_limits)
    folder = _output(sc, output, "validate", force)
    t0 = time.perf_counter()
    doc = _header("validate", sc, folder)
    planned = None
    if given is None:
        _, info, cands, beliefs = plan_candidates(sc, model, box, progress)
        q = cands[info["best"]]
        planned = beliefs[info["best"]]
        doc["plan"] = info
    else:
        q = given
        doc["trajectory"] = str(trajectory)
        if tracker is not None:
            doc["tracker_from_trajectory"] = tracker
    belief, pred, _ = predict(sc, model, box, q, check_limits=check_limits, belief=planned)
    doc["limits_checked"] = bool(check_limits)
    sim = progress.task(f"Monte Carlo ({sc.runs} runs)", simulate_plan, sc, model, box, belief, sc.runs, sc.seed + 1,
                        True, check_limits=check_limits, stoppable=True)
    mc = simulation_summary(sim, sc.seed + 1)
    doc |= {"prediction": pred, "montecarlo": mc, "agreement": _agreement(pred, mc)}
    _tube(folder / "tube.png", belief, sim, sc, "LQG tracking of the chosen trajectory: simulated vs predicted")
    figures.final_spread(folder / "final_spread.png", belief.ee_mean[-1], belief.ee_cov[-1], sc.box_center,
                         sc.box_half_width, np.asarray(sim.final_positions), probability=pred["exact"],
                         simulated=mc["success_rate"])
    point_figs = _point_figures(folder, sc, model, q, doc)
    point_figs |= _orientation_figures(folder, box, belief, pred)
    report.write_trajectory(folder / "trajectory.csv", q, sc.tau)
    sc.save(folder / "scenario.toml")
    doc["files"] = OUTPUT_FILES["validate"] + list(point_figs.values())
    doc["timing_s"] = {"total": time.perf_counter() - t0}
    report.write_json(folder / "validation.json", doc)
    return report.jsonable(doc)


def _mc_check(pred: dict, mc: dict) -> dict:
    """A Monte Carlo of the scenario's tracker as the closed-loop check of a prediction (s.19)."""
    return {"runs": mc["runs"], "seed": mc["seed"], "successes": mc["successes"], "aborted": mc["aborted"],
            "success_rate": mc["success_rate"], "confidence_interval": list(mc["confidence_interval"]),
            "predicted": pred["exact"], "agrees": bool(_core.prediction_agrees(pred["exact"], mc["success_rate"],
                                                                                 mc["runs"]))}


def _agreement(pred: dict, mc: dict) -> dict:
    """Does the prediction agree with the simulation (the one rule, docs/method.md s.15)? And is
    it inside the simulated rate's 95 % interval?"""
    lo, hi = mc["confidence_interval"]
    rate, runs = float(mc["success_rate"]), int(mc["runs"])
    return {"agrees": bool(_core.prediction_agrees(pred["exact"], rate, runs)),
            "tolerance": float(_core.agreement_tolerance(pred["exact"], runs)),
            "exact_minus_simulated": pred["exact"] - mc["success_rate"],
            "truncation_minus_simulated": pred["truncation"] - mc["success_rate"],
            "exact_inside_interval": bool(lo <= pred["exact"] <= hi),
            **({"target_blind_minus_simulated": pred["target_blind_exact"] - mc["success_rate"]}
               if "target_blind_exact" in pred else {}),
            "predicted_over_simulated_std": np.asarray(pred["final_std_mm"]) / np.maximum(
                np.asarray(mc["final_std_mm"]), 1e-300)}


def _tube(path: Path, pred: Any, sim: Any, sc: Scenario, title: str, color: str = "#1f77b4",
          ylim: tuple[float, float] | None = None) -> None:
    mean = np.asarray(pred.ee_mean)
    t = np.arange(mean.shape[0]) * sc.tau
    traces = None if sim is None or sim.traces is None else np.asarray(sim.traces)[: sc.traces]
    figures.tube(path, t, mean, np.asarray(pred.ee_cov), traces, box_half_width=sc.box_half_width, color=color,
                 title=title, ylim_mm=ylim)


def _orientation_figures(folder: Path, box: Any, belief: Any, pred: dict) -> dict[str, str]:
    """With angle limits in the box (docs/method.md s.11): the rotation error's 3-sigma band over
    time and its final marginals against the limits. None without."""
    if not box.has_angles:
        return {}
    n = int(belief.steps) + 1
    if np.allclose(np.asarray(belief.pose_frame), np.asarray(box.orientation), rtol=0, atol=1e-12):
        mean, cov = np.asarray(belief.pose_mean), np.asarray(belief.pose_cov)
    else:
        stats = [belief.pose_stats(t, box.orientation) for t in range(n)]
        mean = np.stack([np.asarray(m) for m, _ in stats])
        cov = np.stack([np.asarray(c) for _, c in stats])
    t = np.arange(n) * float(belief.tau)
    figures.orientation_bands(folder / "orientation_bands.png", t, mean, cov, np.asarray(box.half_angle))
    figures.orientation_marginals(folder / "orientation_marginals.png", mean[-1], cov[-1], np.asarray(box.half_angle),
                                  probability=pred.get("exact"), position_probability=pred.get("exact_position"))
    return {"Rotation error: predicted 3-sigma band against the angle limits": "orientation_bands.png",
            "Final rotation error: predicted marginals against the angle limits": "orientation_marginals.png"}


def _point_figures(folder: Path, sc: Scenario, model: Any, q: np.ndarray, doc: dict) -> dict[str, str]:
    """With a points camera (docs/method.md s.9-10): the image-plane view along q and the
    predicted against sampled measurement spread, their numbers in doc["point_camera"];
    {caption: file}, empty for the paper's camera."""
    if sc.camera_model != "points":
        return {}
    figs, doc["point_camera"] = figures.point_camera_figures(folder, model.camera, model.robot, q, model.target,
                                                             tau=sc.tau, seed=sc.seed + 3)
    return figs


def pbvs_pose_stats(model: Any, pred: Any, orientation: np.ndarray, *, step: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """(mean (6,), cov (6, 6)) of [position; rotation error about ``orientation``] of a PBVS
    prediction at ``step``: its joint covariance through the tool Jacobian (docs/method.md s.11)."""
    q = np.asarray(pred.q[step])
    X = np.asarray(pred.state_cov[step])
    J = np.asarray(model.robot.jacobian(q))
    T = np.asarray(model.robot.fk(q))
    m6, c6 = _core.pose_moments(T[:3, :3], np.asarray(pred.ee_mean[step]), np.zeros(6), J @ X @ J.T,
                                       orientation)
    return np.asarray(m6), np.asarray(c6)


def _do_pbvs(sc: Scenario, model: Any, box: Any, progress: Progress, traces: bool) -> tuple[Any, Any, dict]:
    kw: dict[str, Any] = {}
    if sc.max_joint_speed is not None:
        kw["max_joint_speed"] = sc.max_joint_speed
    pred = progress.task("predicting the PBVS loop", _core.predict_pbvs, model, sc.q_start, gain=sc.pbvs_gain,
                         steps=sc.pbvs_steps, P0=sc.P0, **kw)
    mean, cov = np.asarray(pred.ee_mean[-1]), np.asarray(pred.ee_cov[-1])
    p = {"steps": int(pred.steps), "converged_step": int(pred.converged_step),
         "truncation": float(pred.probability(box, method="truncation", model=model)),
         "exact": float(pred.probability(box, method="exact", seed=sc.seed, model=model)),
         "pbvs_gain": sc.pbvs_gain} | gaussian_summary(mean, cov)
    if box.has_angles:
        # The PBVS prediction's pose statistics at its end (docs/method.md s.11), scored in 6-D.
        m6, c6 = pbvs_pose_stats(model, pred, box.orientation)
        flat = _core.ToleranceBox(box.center, box.half_width)
        p |= {"exact_position": float(pred.probability(flat, method="exact", seed=sc.seed)),
              "truncation_position": float(pred.probability(flat, method="truncation")),
              "exact": float(_core.success_probability(m6, c6, box, method="exact", seed=sc.seed)),
              "truncation": float(_core.success_probability(m6, c6, box, method="truncation")),
              "final_rotation_error_mean_rad": m6[3:],
              "final_rotation_error_std_rad": np.sqrt(np.clip(np.diag(c6)[3:], 0, None))}
    out: dict[str, Any] = {"prediction": p}
    sim = None
    if sc.runs > 0:
        # Only what is reported is kept: the traces drawn and a bounded sample of end points
        # for the figures; the rate and the moments are over every run (docs/benchmarks.md, memory).
        sim = progress.task(f"Monte Carlo of PBVS ({sc.runs} runs)", _core.simulate_pbvs, model, sc.q_start, box,
                            sc.runs, seed=sc.seed + 2, gain=sc.pbvs_gain, steps=sc.pbvs_steps, threads=sc.threads,
                            keep_traces=sc.traces if traces else False, keep_runs=FIGURE_POINTS, P0=sc.P0,
                            stoppable=True, **kw)
        out["montecarlo"] = simulation_summary(sim, sc.seed + 2)
    return pred, sim, out


@_cleans_up
def run_pbvs(scenario: Scenario | str | Path | None = None, output: str | Path | None = None, *,
             seed: int | None = None, runs: int | None = None, force: bool = False,
             progress: Progress | None = None) -> dict:
    """The plain PBVS loop from the start configuration: its predicted spread and success
    probability, and its Monte Carlo."""
    progress = progress or SILENT
    sc = resolve_scenario(scenario, seed=seed, runs=runs)
    folder = _output(sc, output, "pbvs", force)
    model, box = sc.model(), sc.box()
    t0 = time.perf_counter()
    pred, sim, out = _do_pbvs(sc, model, box, progress, traces=True)
    _tube(folder / "pbvs_tube.png", pred, sim, sc, "Plain PBVS loop: simulated vs predicted", "#d62728")
    figures.final_spread(folder / "pbvs_final_spread.png", pred.ee_mean[-1], pred.ee_cov[-1], sc.box_center,
                         sc.box_half_width, None if sim is None else np.asarray(sim.final_positions),
                         probability=out["prediction"]["exact"],
                         simulated=None if sim is None else float(sim.success_rate),
                         title="PBVS: final 3-sigma ellipsoid against the tolerance box")
    sc.save(folder / "scenario.toml")
    doc = _header("pbvs", sc, folder) | {"pbvs": out, "files": OUTPUT_FILES["pbvs"],
                                         "timing_s": {"total": time.perf_counter() - t0}}
    report.write_json(folder / "pbvs.json", doc)
    return report.jsonable(doc)


@_cleans_up
def run_demo(scenario: Scenario | str | Path | None = None, output: str | Path | None = None, *,
             seed: int | None = None, runs: int | None = None, candidates: int | None = None,
             check: int | None = None, force: bool = False, progress: Progress | None = None) -> dict:
    """The paper's experiment end to end (docs/method.md s.8): plan candidates, rank them, pick
    the best (checked in closed loop, ``check`` runs: docs/method.md s.19), predict its spread,
    compare the plain PBVS loop, validate both by Monte Carlo; writes report.json, report.html,
    trajectory.csv, scenario.toml and the figures."""
    progress = progress or SILENT
    sc = resolve_scenario(scenario, seed=seed, runs=runs, candidates=candidates)
    folder = _output(sc, output, "demo", force)
    model, box = sc.model(), sc.box()
    timing: dict[str, float] = {}
    t0 = time.perf_counter()
    plan, info, cands, beliefs = plan_candidates(sc, model, box, progress, check_runs=check)
    timing["plan"] = time.perf_counter() - t0
    q = cands[info["best"]]
    t1 = time.perf_counter()
    # The plan's own belief of the chosen candidate: no second LQG pass.
    belief, pred, steps = predict(sc, model, box, q, belief=beliefs[info["best"]])
    timing["predict"] = time.perf_counter() - t1
    doc = _header("demo", sc, folder) | {"plan": info, "prediction": pred, "check": info["check"]}
    sim = None
    if sc.runs > 0:
        t1 = time.perf_counter()
        sim = progress.task(f"Monte Carlo ({sc.runs} runs)", simulate_plan, sc, model, box, belief, sc.runs, sc.seed + 1,
                            True, stoppable=True)
        doc["montecarlo"] = simulation_summary(sim, sc.seed + 1)
        doc["agreement"] = _agreement(pred, doc["montecarlo"])
        timing["montecarlo"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    pb_pred, pb_sim, pb = _do_pbvs(sc, model, box, progress, traces=True)
    doc["pbvs"] = pb
    timing["pbvs"] = time.perf_counter() - t1
    doc["comparison"] = _comparison(doc)
    t1 = time.perf_counter()
    opt_start, opt, doc["optimization"] = _demo_optimize(sc, model, box, plan, info, cands, progress)
    timing["optimize"] = time.perf_counter() - t1

    t1 = time.perf_counter()
    figs = _plan_figures(folder, sc, info, cands, beliefs,
                         None if sim is None else {info["best"]: float(sim.success_rate)})
    # The two tubes on the same scale, so that the spreads compare at a glance (Fig. 10 vs 11).
    ylim = _shared_ylim([(belief, sim), (pb_pred, pb_sim)], sc)
    _tube(folder / "tube.png", belief, sim, sc, "Planned trajectory (LQG tracking): simulated vs predicted 3-sigma",
          ylim=ylim)
    _tube(folder / "pbvs_tube.png", pb_pred, pb_sim, sc, "Plain PBVS loop: simulated vs predicted 3-sigma",
          "#d62728", ylim=ylim)
    mean, cov = np.asarray(belief.ee_mean[-1]), np.asarray(belief.ee_cov[-1])
    figures.final_spread(folder / "final_spread.png", mean, cov, sc.box_center, sc.box_half_width,
                         None if sim is None else np.asarray(sim.final_positions), probability=pred["exact"],
                         simulated=None if sim is None else float(sim.success_rate))
    figures.truncation(folder / "truncation.png", mean, cov, sc.box_center, sc.box_half_width,
                       [tuple(s) for s in steps], planes=[(s.axis, s.side) for s in steps])
    figs |= {"Planned trajectory: simulated traces against the predicted 3-sigma tube (Fig. 10)": "tube.png",
             "Plain PBVS: simulated traces against its predicted tube, same scale (Fig. 11)": "pbvs_tube.png",
             "Final 3-sigma ellipsoid and simulated end points against the tolerance box (Fig. 12)": "final_spread.png",
             "The six truncation steps of the success probability (Fig. 13)": "truncation.png"}
    figs |= _point_figures(folder, sc, model, q, doc)
    figs |= _orientation_figures(folder, box, belief, pred)
    if sim is not None and pb_sim is not None:
        figures.comparison(folder / "comparison.png", np.asarray(sim.final_positions), np.asarray(pb_sim.final_positions),
                           sc.box_center, sc.box_half_width, (mean, cov),
                           (np.asarray(pb_pred.ee_mean[-1]), np.asarray(pb_pred.ee_cov[-1])),
                           rates=(float(sim.success_rate), float(pb_sim.success_rate)))
        figs["Final positions: planned trajectory vs plain PBVS"] = "comparison.png"
    figs |= _optimization_figures(folder, sc, model, box, beliefs[opt_start],
                                  float(_exact_probabilities(info)[opt_start]), opt_start, opt)
    view3d, scripts = _view3d(folder, sc, info, beliefs, belief, opt)
    timing["figures"] = time.perf_counter() - t1
    report.write_trajectory(folder / "trajectory.csv", q, sc.tau, hold_steps=info["hold_steps"])
    report.write_trajectory(folder / "trajectory_optimized.csv", opt.trajectory, sc.tau)
    report.append_tracker(folder / "trajectory_optimized.csv", opt.alpha, opt.beta)
    sc.save(folder / "scenario.toml")
    timing["total"] = time.perf_counter() - t0
    doc["figures"] = list(figs.values())
    doc["files"] = ["report.json", "report.html", "trajectory.csv", "trajectory_optimized.csv", "scenario.toml",
                    *figs.values(), *scripts]
    doc["timing_s"] = timing
    doc = report.jsonable(doc)
    report.write_json(folder / "report.json", doc)
    report.write_html(folder / "report.html", doc, figs, view3d=view3d, scripts=scripts)
    return doc


def _demo_optimize(sc: Scenario, model: Any, box: Any, plan: Any, info: dict, cands: list,
                   progress: Progress) -> tuple[int, Any, dict]:
    """The demo's optimisation (docs/method.md s.16): the most likely candidates optimised, and
    the result's own Monte Carlo (seed s + 4) with the tracker found, to confirm the gain."""
    start, opt, summary = _do_optimize(sc, model, box, plan, info, cands, progress)
    opt_sc = _with_tracker(sc, opt.alpha, opt.beta)
    _, pred, _ = predict(opt_sc, model, box, opt.trajectory, belief=opt.belief)
    summary |= {"truncation": pred["truncation"], "final_std_mm": pred["final_std_mm"],
                "trajectory": "trajectory_optimized.csv"}
    if sc.runs > 0:
        sim = progress.task(f"Monte Carlo of the optimised trajectory ({sc.runs} runs)", simulate_plan, opt_sc, model,
                            box, opt.belief, sc.runs, sc.seed + 4, False, stoppable=True)
        summary["montecarlo"] = simulation_summary(sim, sc.seed + 4)
    return start, opt, summary


def _view3d(folder: Path, sc: Scenario, info: dict, beliefs: list, chosen: Any, opt: Any) -> tuple[str | None, list]:
    """The report's interactive 3-D view (plotly) and plotly.js written beside it, so that the
    page works offline: (the view's HTML, [script file names]); (None, []) without plotly."""
    try:
        html_div = figures.view3d_html([np.asarray(b.ee_nominal) for b in beliefs], info["probabilities"],
                                       info["best"], np.asarray(chosen.ee_mean), np.asarray(chosen.ee_cov),
                                       sc.box_center, sc.box_half_width,
                                       optimized_path=np.asarray(opt.belief.ee_nominal))
    except ImportError:
        return None, []
    js = figures.write_plotlyjs(folder)
    return html_div, [js.name]


def _comparison(doc: dict) -> dict:
    pred, pb = doc["prediction"], doc["pbvs"]
    out = {"planned_predicted_exact": pred["exact"], "pbvs_predicted_exact": pb["prediction"]["exact"],
           "planned_predicted_std_mm": pred["final_std_mm"], "pbvs_predicted_std_mm": pb["prediction"]["final_std_mm"]}
    if "montecarlo" in doc and "montecarlo" in pb:
        a, b = doc["montecarlo"], pb["montecarlo"]
        out |= {"planned_success_rate": a["success_rate"], "pbvs_success_rate": b["success_rate"],
                "planned_final_std_mm": a["final_std_mm"], "pbvs_final_std_mm": b["final_std_mm"],
                # > 1: PBVS ends more spread out than the planned trajectory (paper Fig. 10 vs 11).
                "pbvs_over_planned_spread": float(np.sqrt(np.trace(b["final_cov_m2"]) /
                                                          max(np.trace(a["final_cov_m2"]), 1e-300)))}
    return out


def _shared_ylim(pairs: list, sc: Scenario) -> tuple[float, float]:
    ext = float(np.max(sc.box_half_width)) * 1e3 * 1.3
    for pred, sim in pairs:
        mean = np.asarray(pred.ee_mean)
        std = np.sqrt(np.clip(np.einsum("nii->ni", np.asarray(pred.ee_cov)), 0, None))
        ext = max(ext, 3.0 * float(std.max()) * 1e3 * 1.15)
        if sim is not None and sim.traces is not None:
            tr = np.asarray(sim.traces)[: sc.traces]
            m = min(tr.shape[1], mean.shape[0])
            ext = max(ext, float(np.abs(tr[:, :m] - mean[None, :m]).max()) * 1e3 * 1.1)
    return (-ext, ext)


# --------------------------------------------------------------------------------------
# The probability map (docs/method.md s.17)


def _write_map_csv(path: Path, pm: Any) -> Path:
    """One row per target: index, position (mm), probability, reachable, the reason if not."""
    import csv

    reach = pm.reachable
    with files.atomic_open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["target", "x_mm", "y_mm", "z_mm", "probability", "reachable", "reason"])
        for k in range(len(pm)):
            x, y, z = (1e3 * pm.targets[k, :3, 3]).tolist()
            w.writerow([k, f"{x:.6g}", f"{y:.6g}", f"{z:.6g}", repr(float(pm.probabilities[k])),
                        int(reach[k]), pm.reasons[k]])
    return Path(path)


@_cleans_up
def run_map(scenario: Scenario | str | Path | None = None, output: str | Path | None = None, *,
            seed: int | None = None, scheduler: Any = None, force: bool = False,
            progress: Progress | None = None) -> dict:
    """The probability map of the scenario's [map] targets (vsplan.probability_map): map.json,
    map.csv, the best target's trajectory (trajectory.csv), map.html with a heat map per slice of
    the grid and a 3-D view. ``force``: overwrite files and allow more than map.max_targets."""
    progress = progress or SILENT
    sc = resolve_scenario(scenario, seed=seed)
    grid = mapping.grid_targets(sc, force=force)
    folder = _output(sc, output, "map", force)
    model, box = sc.model(), sc.box()
    candidates = sc.map_settings.candidates
    t0 = time.perf_counter()
    pm = progress.task(f"mapping {grid.targets.shape[0]} targets x {candidates} candidates", mapping.probability_map,
                       model, sc.q_start, box, grid.targets, candidates=candidates, seed=sc.seed, alpha=sc.alpha,
                       beta=sc.beta, scheduler=scheduler, threads=sc.threads, stoppable=True, counted=True,
                       **plan_options(sc))
    pm.grid, pm.axes = grid.shape, grid.axes
    info = pm.to_dict() | {"orientation": grid.orientation, "best_rpy_deg": None}
    written = ["map.json", "map.csv", "map.html", "scenario.toml"]
    figs: dict[str, str] = {}
    if pm.best >= 0:
        R = pm.best_target[:3, :3]   # R = Rz(yaw) Ry(pitch) Rx(roll), the scenario's convention
        info["best_rpy_deg"] = np.degrees([np.arctan2(R[2, 1], R[2, 2]), np.arcsin(np.clip(-R[2, 0], -1.0, 1.0)),
                                           np.arctan2(R[1, 0], R[0, 0])])
        report.write_trajectory(folder / "trajectory.csv", pm.best_trajectory, sc.tau)
        written.insert(3, "trajectory.csv")
        info["best_trajectory"] = {"file": "trajectory.csv", "steps": int(pm.best_trajectory.shape[0] - 1),
                                   "duration_s": float((pm.best_trajectory.shape[0] - 1) * sc.tau),
                                   "q_goal_rad": pm.best_trajectory[-1]}
    _write_map_csv(folder / "map.csv", pm)
    sc.save(folder / "scenario.toml")
    if grid.shape is not None:
        figures.map_slices(folder / "map_slices.png", grid.axes, pm.probability_grid(), pm.best,
                           reachable=pm.reachable.reshape(grid.shape))
        figs["Predicted success probability of the best trajectory to each target, per slice of the region"] = \
            "map_slices.png"
    figures.map_3d(folder / "map_3d.png", pm.positions, pm.probabilities, pm.best, pm.reachable,
                   start=np.asarray(model.robot.fk(sc.q_start))[:3, 3])
    figs["The targets in 3-D, coloured by predicted success probability"] = "map_3d.png"
    written += list(figs.values())
    view3d, scripts = None, []
    try:
        path = None
        if pm.best >= 0:
            robot = model.robot
            path = np.array([np.asarray(robot.fk(q))[:3, 3] for q in pm.best_trajectory])
        view3d = figures.map_view3d_html(pm.positions, pm.probabilities, pm.best, pm.reachable, best_path=path,
                                         start=np.asarray(model.robot.fk(sc.q_start))[:3, 3])
        scripts = [figures.write_plotlyjs(folder).name]
        written += scripts
    except ImportError:   # plotly missing: the page has the static figures only
        pass
    doc = _header("map", sc, folder) | {"map": info, "files": written,
                                        "timing_s": {"total": time.perf_counter() - t0, "map": pm.timing_s["total"]}}
    doc = report.jsonable(doc)
    report.write_json(folder / "map.json", doc)
    report.write_map_html(folder / "map.html", doc, figs, view3d=view3d, scripts=scripts)
    return doc


# --------------------------------------------------------------------------------------
# Re-planning online (docs/method.md s.18)

#: Simulated runs of each of re-planning and the fixed plan (a re-plan every period of every run:
#: far slower than the engine's Monte Carlo, whose montecarlo.runs is meant for thousands).
REPLAN_RUNS = 100


@_cleans_up
def run_replan(scenario: Scenario | str | Path | None = None, output: str | Path | None = None, *,
               seed: int | None = None, runs: int = REPLAN_RUNS, candidates: int = REPLAN_CANDIDATES,
               period: float = REPLAN_PERIOD_S, margin: float = REPLAN_MARGIN, force: bool = False,
               progress: Progress | None = None) -> dict:
    """The re-planning controller (vsplan.ReplanningController) on the simulated arm, ``runs``
    times, beside the fixed first plan on the same arms (vsplan.simulate_replanning): replan.json
    (both success rates, every switch), the first plan's trajectory.csv and replan.png (when it
    switched). Seeds: the plans ``s``, the arms ``s + 1``."""
    progress = progress or SILENT
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise ValueError(f"runs: expected an integer >= 1, got {runs!r}")
    sc = resolve_scenario(scenario, seed=seed)
    folder = _output(sc, output, "replan", force)
    model, box = sc.model(), sc.box()
    options = {k: v for k, v in plan_options(sc).items() if k != "P0"}
    t0 = time.perf_counter()
    try:
        res = progress.task(f"re-planning Monte Carlo ({runs} runs)", replanning.simulate_replanning, model,
                            sc.q_start, box, int(runs), stoppable=True, counted=True, seed=sc.seed + 1,
                            plan_seed=sc.seed, period=period,
                            candidates=candidates, alpha=sc.alpha, beta=sc.beta, margin=margin,
                            settings=tracker_settings(sc), target_offset=sc.target_offset_transform(), **options)
    except ValueError as e:
        raise ValueError(target_error(sc, str(e))) from None
    first = replanning.ReplanningController(model, sc.q_start, box, period=period, candidates=candidates,
                                            alpha=sc.alpha, beta=sc.beta, seed=sc.seed, margin=margin,
                                            settings=tracker_settings(sc), **options)
    first.close()
    q = first.initial_trajectory
    mean, se = res.paired_difference
    info = {"runs": res.runs, "period_s": first.period, "candidates": int(candidates), "margin": float(margin),
            "first_plan_predicted": res.initial_probability,
            "replanning": {"successes": res.successes, "success_rate": res.success_rate,
                           "confidence_interval": list(res.confidence_interval)},
            "fixed": {"successes": res.fixed_successes, "success_rate": res.fixed_success_rate,
                      "confidence_interval": list(res.fixed_confidence_interval)},
            "paired_difference": {"mean": mean, "standard_error": se},
            "target_prior_std": sc.target_prior_std, "target_offset": sc.target_offset,
            "switches": {"runs_that_switched": int(np.count_nonzero(res.replans)), "total": int(res.replans.sum()),
                         "steps": res.switch_steps, "times_s": [[t * sc.tau for t in run] for run in res.switch_steps]}}
    report.write_trajectory(folder / "trajectory.csv", q, sc.tau)
    sc.save(folder / "scenario.toml")
    figures.replan_switches(folder / "replan.png", res.switch_steps, sc.tau, int(q.shape[0] - 1),
                            {"re-planning": (res.success_rate, res.confidence_interval),
                             "fixed plan": (res.fixed_success_rate, res.fixed_confidence_interval)},
                            predicted=res.initial_probability)
    doc = _header("replan", sc, folder) | {"replan": info, "files": OUTPUT_FILES["replan"],
                                           "timing_s": {"total": time.perf_counter() - t0}}
    doc["seeds"] = {"planner": sc.seed, "arms": sc.seed + 1}
    doc = report.jsonable(doc)
    report.write_json(folder / "replan.json", doc)
    return doc


# --------------------------------------------------------------------------------------
# Calibration from logs (docs/method.md s.1, s.20)


def run_calibrate(scenario: Scenario | str | Path | None = None, output: str | Path | None = None, *,
                  what: str, log: str | Path, model: str | None = None, write: str | Path | None = None,
                  force: bool = False) -> dict:
    """Fit a noise model to a log (``vsplan calibrate joints|camera LOG.csv``).

    ``what``: "joints" (vsplan.calibrate_joints on a joint log: the actuator, the per-period joint
    noise) or "camera" (vsplan.calibrate_camera on a camera log; ``model`` "paper" or "points", by
    default the scenario's camera.model). ``scenario``: the arm the log was taken on (its dof and
    tau are checked; for model="points" its camera); default ``write``. ``output``: a figure file
    of the camera fit (refused if it exists, unless ``force``). ``write``: a scenario file whose
    keys are set to the fit (its other bytes kept; an existing value replaced only with ``force``;
    the result must load). Returns {"command", "what", "log", "fit", "toml", "warnings", and
    "figure" / "written" when asked}."""
    if what not in ("joints", "camera"):
        raise ValueError(f"what: expected 'joints' or 'camera', got {what!r}")
    if output is not None:   # before any work: the no-overwrite rule of every output (force replaces)
        files.check_output(output, force)
    if write is not None:
        files.check_output(write, True)   # it is edited in place, but never through a link
    source = scenario if scenario is not None else write
    sc = None if source is None else scenarios.resolve(source)
    named = None if sc is None else (str(source) if not isinstance(source, Scenario) else str(sc.source))
    warnings: list[str] = []
    if what == "joints":
        if model is not None or output is not None:
            raise ValueError("--model and --figure go with 'calibrate camera'")
        q, qd, tau, segments = calibrate.read_joint_log(log, with_segments=True)
        if sc is not None and q.shape[1] != sc.dof:
            raise ValueError(f"{log}: expected {sc.dof} joints (the arm of {named}), got {q.shape[1]}")
        if sc is not None and abs(tau - sc.tau) > 1e-6 * sc.tau:
            raise ValueError(f"{log}: t_s steps by {tau:g} s, but the control period of {named} is "
                             f"motion.tau_s = {sc.tau:g} s")
        cal = calibrate.calibrate_joints(q, qd, tau, segments=segments)
        warnings = list(cal.warnings)
    else:
        model = model or (sc.camera_model if sc is not None else "paper")
        camera = None
        if model == "points":
            if sc is None:
                raise ValueError("--model points: give the scenario of the camera (--scenario or --write)")
            camera = sc.camera()
        cal = calibrate.calibrate_camera(calibrate.read_camera_log(log), model=model, camera=camera)
    doc: dict = {"command": "calibrate", "what": what, "log": str(log), "fit": cal.to_dict(),
                 "toml": cal.to_toml(), "warnings": warnings}
    if output is not None:
        doc["figure"] = str(calibrate.figure(output, cal))
    if write is not None:
        path = Path(write)
        # The document's keys are edited (vsplan.toml_edit), its bytes otherwise kept (CRLF too);
        # the result is checked to be a valid scenario, then replaces the file atomically.
        text, changed = calibrate.update_scenario_text(files.read_text(path, "scenario", 1 << 20),
                                                       cal.scenario_values(), force=force, source=str(path))
        scenarios.loads(text, source=str(path), base_dir=path.resolve().parent)   # still a valid scenario
        if changed:
            files.write_atomic(path, text)
        doc["written"] = {"file": str(path), "changed": changed}
    return report.jsonable(doc)
