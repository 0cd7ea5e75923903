"""One JSON name per quantity across every command's --json (issue 25 item 8).

Every command runs once, through ``python -m vsplan ... --json``, on one small scenario whose
numbers are chosen so that they cannot turn up by chance (seed 424243, tau 0.04 s, LQR weights
1.3 and 0.7, ...). Its document on stdout and every JSON file it writes are gathered, and:

(a) every command printed one JSON document and wrote the JSON files it lists;
(b) every leaf holding a number the scenario fixes (in SI units, or in the file's deg / mm / ms)
    carries the name the scenario summary (``doc["scenario"]``) gives that number;
(c) the glossary: a name with a unit suffix has one unit in every document, and the unit the
    schema gives it (in SI: the schema's deg and mm are rad and m in JSON); an interval is
    ``<quantity>_ci`` or ``<quantity>_ci_<unit>``, beside its estimate; the old names are gone.

The scenario summary is the reference (``joint_noise_std_rad``, ``tau_s``, ``q_start_rad``); the
fits of ``vsplan calibrate`` and of ``vsplan experiment`` use the same names, so that a fitted
value is found under the name of the value it replaces.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import vsplan
from vsplan import calibrate

HERE = Path(__file__).resolve().parent
SMALL = HERE.parent / "data" / "scenarios" / "small.toml"

# The scenario's numbers, in file units: each one distinct from every other number a document
# holds, so that finding it names it.
SEED = 424243
TAU_S = 0.04
JOINT_NOISE_STD_DEG = [0.011, 0.047, 0.029, 0.021, 0.012, 0.019]
HALF_WIDTH_MM = [2.6, 2.7, 2.8]
ALPHA, BETA = 1.3, 0.7
PBVS_GAIN = 0.45
CAMERA = {"k_xy": 0.0051, "k_z": 0.0083, "k_rxy": 0.0351, "k_rz": 0.0419, "floor_t_m": 1.1e-4, "floor_r_rad": 1.2e-4}

# A member of one of these tables is the named quantity for the role its key names
# (doc["seeds"]["planner"] is the planner's seed).
ROLE_TABLES = {"seeds": "seed"}
# A name with one of these prefixes is the quantity in that role (optimization.initial_alpha is
# the alpha the optimisation started from).
ROLE_PREFIXES = ("initial_",)

# The names each quantity had somewhere before they were made one (old name -> its name now):
# none may come back, in any document, as a key of a value or of a table.
OLD_NAMES = {
    "ci_rad": "joint_noise_std_ci_rad",              # calibrate joints: fit.ci_rad
    "std_rad": "joint_noise_std_rad",                # experiment: calibration.joints.std_rad
    "std": "joint_noise_std_rad",                    # calibrate joints: fit.models.<actuator>.std
    "ci": "<quantity>_ci[_<unit>]",                  # calibrate: fit.ci, fit.models.<actuator>.ci
    "time_constant_s": "servo_time_constant_s",      # experiment, fit.models.<actuator>
    "time_constant_ci": "servo_time_constant_ci_s",  # fit.models.<actuator>
    "time_constant_ci_s": "servo_time_constant_ci_s",  # experiment: calibration.joints
    "estimates": "the fitted names (k_xy, ..., floor_t_m, pixel_std_px)",   # calibrate camera: fit.estimates
    "noise": "the fitted names (k_xy, ..., floor_t_m)",                     # experiment: calibration.camera.noise
    "floor_t": "floor_t_m",                          # scenario.camera_noise, calibrate camera
    "floor_r": "floor_r_rad",
    "pixel_std": "pixel_std_px",                     # calibrate camera --model points
    # A Monte Carlo's 95 % interval of its success rate is "confidence_interval" beside
    # "success_rate" everywhere: the name ../design's API fixes for the experiment's report, and
    # the Python attribute's (Simulation.confidence_interval); "success_rate_ci" may not appear.
    "success_rate_ci": "confidence_interval",
    "abort_deviation": "abort_deviation_rad",        # experiment: planned.tracker
    "max_joint_speed": "max_joint_speed_rad_s",
    "max_joint_accel": "max_joint_accel_rad_s2",
    # experiment: mujoco (the physics arm's settings), now the scenario file's names
    "timestep": "timestep_s", "servo_time_constant": "servo_time_constant_s", "armature": "armature_kgm2",
    "damping": "damping_Nms", "friction": "friction_Nm", "torque_noise": "torque_noise_Nm",
    "link_density": "link_density_kg_m3", "image_width": "image_width_px",
    "image_height": "image_height_px", "focal": "focal_px", "principal": "principal_px", "tag_size": "tag_size_m",
    "detector_blur": "detector_blur_px",
}

# Names the schema also has, with a unit, for another quantity: a JSON name -> why it is not that one.
HOMONYMS = {"margin": "replan.margin is vsplan replan --margin, a probability; camera.margin_px is pixels"}

# Unit suffixes (longest first) and what the schema's file units are in JSON (SI).
UNITS = ("kg_m3", "rad_s2", "deg_s2", "rad_s", "deg_s", "mm_s", "m_s", "kgm2", "Nms", "Nm", "m2", "rad", "deg",
         "mm", "ms", "px", "m", "s")
SI = {"deg": "rad", "mm": "m", "deg_s": "rad_s", "deg_s2": "rad_s2", "mm_s": "m_s", "ms": "s"}
# Other units a number of the scenario may be written in: (factor from SI, unit).
OTHER_UNITS = {"rad": [(180 / math.pi, "deg")], "m": [(1e3, "mm")], "s": [(1e3, "ms")]}


def split_unit(key: str) -> tuple[str, str | None]:
    """(stem, unit) of a key: "joint_noise_std_ci_rad" -> ("joint_noise_std_ci", "rad")."""
    for u in UNITS:
        if key.endswith("_" + u) and len(key) > len(u) + 1:
            return key[: -len(u) - 1], u
    return key, None


def ci_name(key: str) -> str:
    """The name of the interval of ``key``: "floor_t_m" -> "floor_t_ci_m", "k_xy" -> "k_xy_ci"."""
    stem, unit = split_unit(key)
    return f"{stem}_ci" + (f"_{unit}" if unit else "")


# --------------------------------------------------------------------------------------
# (a) The documents


def _run(*args) -> str:
    env = dict(os.environ, MPLBACKEND="Agg")
    r = subprocess.run([sys.executable, "-m", "vsplan", *map(str, args), "--json", "--quiet"], capture_output=True,
                       text=True, env=env, timeout=300)
    assert r.returncode == 0, f"vsplan {' '.join(map(str, args))}: exit {r.returncode}\n{r.stderr[-2000:]}"
    return r.stdout


def _mujoco_unavailable() -> str | None:
    from vsplan.mujoco_arm import MujocoUnavailable, import_mujoco

    try:
        import_mujoco()
    except MujocoUnavailable as e:
        return str(e)
    return None


@pytest.fixture(scope="module")
def gathered(tmp_path_factory):
    """{document name: document}: each command's --json and each JSON file the commands wrote;
    and the reason the experiment was left out (None when it ran)."""
    base = tmp_path_factory.mktemp("json_names")
    sc = vsplan.scenario.load(SMALL).replace(
        scenario__seed=SEED, motion__tau_s=TAU_S, motion__joint_noise_std_deg=JOINT_NOISE_STD_DEG,
        tolerance__half_width_mm=HALF_WIDTH_MM, lqg__alpha=ALPHA, lqg__beta=BETA, pbvs__gain=PBVS_GAIN,
        pbvs__steps=60, planner__candidates=2, planner__check_runs=200, montecarlo__runs=12, montecarlo__traces=2,
        optimize__candidates=1, optimize__max_evaluations=40,
        map__lower_mm=[167.0, 632.0, 172.0], map__upper_mm=[227.0, 692.0, 232.0], map__counts=[2, 1, 1],
        map__candidates=2,
        mujoco__image_width_px=480, mujoco__image_height_px=360, mujoco__focal_px=[195.0, 195.0],
        mujoco__torque_noise_Nm=[0.65, 6.3, 1.45, 0.7, 0.35, 0.7],
        **{f"camera__{k}": v for k, v in CAMERA.items()})
    scenario = sc.save(base / "names.toml")
    points = sc.replace(camera__model="points", camera__focal_px=[600.0, 600.0],
                        camera__principal_point_px=[320.0, 240.0], camera__image_size_px=[640, 480],
                        camera__marker_side_m=0.04, camera__marker_xyz_m=[0.0, 0.05, 0.0], camera__pixel_std_px=0.5,
                        **{f"camera__{k}": None for k in CAMERA}).save(base / "points.toml")
    model = vsplan.scenario.load(scenario).model()
    calibrate.record_joint_log(model, sc.q_start, periods=60, seed=3, path=base / "joints.csv")
    configurations = calibrate.calibration_configurations(model, count=4, seed=1)
    calibrate.record_camera_log(model, configurations, repeats=5, seed=1, path=base / "camera.csv")
    pmodel = vsplan.scenario.load(points).model()
    calibrate.record_camera_log(pmodel, calibrate.calibration_configurations(pmodel, count=4, seed=1, distance=(0.9, 1.5)),
                                repeats=5, seed=1, path=base / "camera_points.csv")

    out = lambda name: ["--output", base / name]  # noqa: E731
    commands = {
        "demo": ["demo", scenario, "--runs", 12, "--check", 0, *out("demo")],
        "plan": ["plan", scenario, "--check", 0, *out("plan")],
        "plan --optimize": ["plan", scenario, "--optimize", "--check", 0, *out("optimize")],
        "evaluate": ["evaluate", scenario, "--trajectory", base / "plan" / "trajectory.csv", "--runs", 12,
                     "--check", 0, *out("evaluate")],
        "validate": ["validate", scenario, "--runs", 12, *out("validate")],
        "pbvs": ["pbvs", scenario, "--runs", 12, *out("pbvs")],
        "map": ["map", scenario, *out("map")],
        "replan": ["replan", scenario, "--runs", 2, "--candidates", 2, "--period", 0.5, *out("replan")],
        "calibrate camera": ["calibrate", "camera", base / "camera.csv"],
        "calibrate camera --model points": ["calibrate", "camera", base / "camera_points.csv", "--model", "points",
                                            "--scenario", points],
        "calibrate joints": ["calibrate", "joints", base / "joints.csv", "--scenario", scenario],
        "models": ["models"],
        "models --urdf": ["models", "--urdf", Path(vsplan.__file__).parent / "data" / "models" / "ur5_urdf.urdf"],
        "scenarios": ["scenarios"],
        "init": ["init", base / "mine.toml"],
    }
    skipped = _mujoco_unavailable()
    if skipped is None:
        commands["experiment"] = ["experiment", scenario, "--runs", 2, "--workers", 1, *out("experiment")]
    docs: dict[str, dict] = {}
    for name, args in commands.items():
        text = _run(*args)
        doc = json.loads(text)         # exactly one document: json.loads refuses anything after it
        assert isinstance(doc, dict), name
        docs[f"vsplan {name} --json"] = doc
        for f in doc.get("files", []):
            if f.endswith(".json"):
                path = Path(doc["output"]) / f
                assert path.is_file(), f"vsplan {name}: lists {f}, not written"
                docs[f"{name}: {f}"] = json.loads(path.read_text())
    # Every JSON file written, listed or not.
    for path in sorted(base.rglob("*.json")):
        docs.setdefault(f"{path.parent.name}: {path.name}", json.loads(path.read_text()))
    return docs, skipped


EXPECTED_FILES = {"demo": "report.json", "plan": "plan.json", "plan --optimize": "plan.json",
                  "evaluate": "evaluation.json", "validate": "validation.json", "pbvs": "pbvs.json",
                  "map": "map.json", "replan": "replan.json", "experiment": "experiment.json"}


def test_every_command_printed_its_document_and_wrote_its_files(gathered):
    docs, skipped = gathered
    names = {"demo", "plan", "plan --optimize", "evaluate", "validate", "pbvs", "map", "replan", "calibrate camera",
             "calibrate camera --model points", "calibrate joints", "models", "models --urdf", "scenarios", "init"}
    if skipped is None:
        names.add("experiment")
    for name in names:
        assert f"vsplan {name} --json" in docs, name
        if name in EXPECTED_FILES:
            assert f"{name}: {EXPECTED_FILES[name]}" in docs, (name, sorted(docs))
    # What a written file holds is the document printed.
    for name, file in EXPECTED_FILES.items():
        if f"vsplan {name} --json" in docs:
            printed, written = docs[f"vsplan {name} --json"], docs[f"{name}: {file}"]
            assert set(printed) == set(written), name


def test_the_experiment_is_compared(gathered):
    docs, skipped = gathered
    if skipped is not None:
        pytest.skip(f"vsplan experiment not compared: the physics arm is unavailable here: {skipped}")
    assert "experiment: experiment.json" in docs


# --------------------------------------------------------------------------------------
# Walking a document


def leaves(doc, path=()):
    """(path, key, value) of every value in ``doc`` that is not an object (numbers, strings,
    lists of numbers, null); lists of objects are walked into."""
    if isinstance(doc, dict):
        for k, v in doc.items():
            if isinstance(v, dict):
                yield from leaves(v, path + (k,))
            elif isinstance(v, list) and any(isinstance(x, dict) for x in v):
                for i, x in enumerate(v):
                    yield from leaves(x, path + (k, i))
            else:
                yield path, k, v


def keys(doc, path=()):
    """(path, key) of every key in ``doc``, of values and of tables."""
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield path, k
            yield from keys(v, path + (k,))
    elif isinstance(doc, list):
        for i, x in enumerate(doc):
            yield from keys(x, path + (i,))


def where(doc_name: str, path: tuple, key: str) -> str:
    return f"{doc_name}: " + ".".join(map(str, path + (key,)))


def name_of(path: tuple, key: str) -> str:
    """The quantity's name a leaf carries: its key, or its table's for a table by role; without a
    role prefix."""
    parent = next((p for p in reversed(path) if isinstance(p, str)), None)
    name = ROLE_TABLES.get(parent, key) if parent is not None else key
    for prefix in ROLE_PREFIXES:
        if name.startswith(prefix):
            name = name[len(prefix):]
    return name


# --------------------------------------------------------------------------------------
# (b) A number the scenario fixes has the summary's name


def _reference() -> dict[str, object]:
    """The scenario summary's name -> value (SI) of the numbers the scenario fixes."""
    sc = vsplan.scenario.load(SMALL)
    return {
        "seed": SEED,
        "tau_s": TAU_S,
        "q_start_rad": np.asarray(sc.q_start, dtype=float).tolist(),
        "joint_noise_std_rad": np.radians(JOINT_NOISE_STD_DEG).tolist(),
        "alpha": ALPHA,
        "beta": BETA,
        "pbvs_gain": PBVS_GAIN,
        "box_half_width_m": (np.asarray(HALF_WIDTH_MM) * 1e-3).tolist(),
        **CAMERA,
    }


def _equal(value, ref) -> bool:
    """A seed is an integer; a measured quantity a float (a count like 40 evaluations is not 40 ms)."""
    if isinstance(ref, int):
        return type(value) is int and value == ref
    if isinstance(ref, float):
        return type(value) is float and math.isclose(value, ref, rel_tol=1e-9)
    if not isinstance(value, list) or len(value) != len(ref) or not all(type(x) is float for x in value):
        return False
    return bool(np.allclose(value, ref, rtol=1e-9, atol=0.0))


def _scaled(ref, factor):
    return ref * factor if isinstance(ref, float) else (np.asarray(ref) * factor).tolist()


def test_a_number_the_scenario_fixes_has_the_summary_name_everywhere(gathered):
    docs, _ = gathered
    reference = _reference()
    for name, doc in docs.items():    # the reference itself: each summary holds them under these names
        if "scenario" in doc and isinstance(doc["scenario"], dict) and "seed" in doc["scenario"]:
            s = doc["scenario"]
            flat = s | s.get("camera_noise", {})
            for q, ref in reference.items():
                assert q in flat and _equal(flat[q], ref), f"{name}: scenario.{q} = {flat.get(q)!r}, expected {ref!r}"
    wrong, found = [], {q: set() for q in reference}
    for doc_name, doc in docs.items():
        for path, key, value in leaves(doc):
            for q, ref in reference.items():
                si_unit = split_unit(q)[1]
                scales = [(1.0, si_unit)] + ([] if isinstance(ref, int) else OTHER_UNITS.get(si_unit, []))
                for factor, unit in scales:
                    if _equal(value, ref if factor == 1.0 else _scaled(ref, factor)):
                        found[q].add((doc_name, path, key))
                        if name_of(path, key) != q:
                            wrong.append(f"{where(doc_name, path, key)} holds {q}" +
                                         ("" if unit == si_unit else f" in {unit}"))
    assert not wrong, "a number the scenario fixes under another name:\n  " + "\n  ".join(sorted(wrong))
    # The check saw each one in every summary, and the ones a command reports beside its summary
    # there too (the seeds, the tracker's weights, the calibrated log's period, ...).
    summaries = sum(1 for d in docs.values() if isinstance(d.get("scenario"), dict))
    for q, places in found.items():
        assert len({d for d, _, _ in places}) >= summaries >= 10, (q, summaries, sorted(places))
    outside = {q: {(d, p, k) for d, p, k in places if not p or p[0] != "scenario"} for q, places in found.items()}
    for q in ("seed", "tau_s", "alpha", "beta", "pbvs_gain"):
        assert outside[q], f"{q}: found only in the scenario summaries"


# --------------------------------------------------------------------------------------
# (c) The glossary


def _schema_units() -> dict[str, set[str | None]]:
    """stem -> the units (SI) the scenario schema gives it."""
    units: dict[str, set[str | None]] = {}
    for section in vsplan.scenario.SCHEMA.values():
        for key in section:
            stem, unit = split_unit(key)
            units.setdefault(stem, set()).add(SI.get(unit, unit))
    return units


def test_a_name_has_one_unit_the_schema_one(gathered):
    docs, _ = gathered
    seen: dict[str, dict[str | None, list[str]]] = {}
    for doc_name, doc in docs.items():
        for path, key, _ in leaves(doc):
            stem, unit = split_unit(key)
            seen.setdefault(stem, {}).setdefault(unit, []).append(where(doc_name, path, key))
    problems = []
    for stem, by_unit in sorted(seen.items()):
        if len(by_unit) > 1:   # the same stem with two units, or with and without one
            problems.append(f"{stem}: " + "; ".join(f"{u or 'no unit'} at {w[0]}" for u, w in by_unit.items()))
    schema = _schema_units()
    for stem, by_unit in sorted(seen.items()):
        allowed = schema.get(stem)
        if allowed is None or allowed == {None} or (stem in HOMONYMS and set(by_unit) == {None}):
            continue
        for unit, at in by_unit.items():
            if unit not in allowed:
                problems.append(f"{at[0]}: the schema names {stem} in {sorted(map(str, allowed))}, here "
                                f"{unit or 'no unit'}")
    assert not problems, "names whose unit differs:\n  " + "\n  ".join(problems)


_INTERVAL = re.compile(r"(^|_)ci($|_)|interval$")


def test_an_interval_is_named_after_its_estimate(gathered):
    docs, _ = gathered
    problems, count = [], 0

    def visit(doc_name, obj, path=()):
        nonlocal count
        if isinstance(obj, dict):
            for k, v in obj.items():
                if _INTERVAL.search(k) and not isinstance(v, (bool, dict)):
                    count += 1
                    stem, unit = split_unit(k)
                    estimate = stem[:-3] + ("_" + unit if unit else "") if stem.endswith("_ci") else None
                    if k == "confidence_interval":   # a success rate's (the API's name for it)
                        estimate = "success_rate"
                    if estimate is None or estimate not in obj:
                        problems.append(f"{where(doc_name, path, k)}: an interval is <quantity>_ci[_<unit>] beside "
                                        "<quantity>[_<unit>] (a success rate's: confidence_interval)")
                visit(doc_name, v, path + (k,))
        elif isinstance(obj, list):
            for i, x in enumerate(obj):
                visit(doc_name, x, path + (i,))

    for doc_name, doc in docs.items():
        visit(doc_name, doc)
    assert not problems, "\n  ".join(problems)
    assert count >= 20, count     # the Monte Carlos' and the fits' intervals were seen


def test_scenario_is_the_summary_wherever_it_appears(gathered):
    """doc["scenario"] is the scenario summary in every document that has one (a scenario's file is
    "file", as `vsplan scenarios` and `vsplan init` name it)."""
    docs, _ = gathered
    bad = [where(d, p, k) for d, doc in docs.items() for p, k in keys(doc) if k == "scenario"
           and not isinstance(_at(doc, p)[k], dict)]
    assert not bad, bad
    assert docs["vsplan init --json"]["file"].endswith("mine.toml")


def _at(doc, path):
    for p in path:
        doc = doc[p]
    return doc


def test_the_old_names_are_gone(gathered):
    docs, _ = gathered
    found = [f"{where(d, p, k)}: now {OLD_NAMES[k]}" for d, doc in docs.items() for p, k in keys(doc) if k in OLD_NAMES]
    assert not found, "old names:\n  " + "\n  ".join(sorted(found))


def test_the_fits_carry_the_scenario_names(gathered):
    """calibrate and the experiment's calibration: a fitted value has the name of the value it
    replaces (the scenario summary's), its interval <name>_ci[_<unit>]."""
    docs, skipped = gathered
    joints = docs["vsplan calibrate joints --json"]["fit"]
    fits = [joints] + list(joints["models"].values())
    camera = [docs["vsplan calibrate camera --json"]["fit"]]
    if skipped is None:
        cal = docs["experiment: experiment.json"]["calibration"]
        fits.append(cal["joints"])
        camera.append(cal["camera"])
    for fit in fits:
        assert {"joint_noise_std_rad", "joint_noise_std_ci_rad", "servo_time_constant_s",
                "servo_time_constant_ci_s"} <= set(fit), sorted(fit)
    for fit in camera:
        assert set(CAMERA) | {ci_name(k) for k in CAMERA} <= set(fit), sorted(fit)
    points = docs["vsplan calibrate camera --model points --json"]["fit"]
    assert {"pixel_std_px", "pixel_std_ci_px"} <= set(points), sorted(points)
    if skipped is None:   # the physics arm's settings: the scenario file's [mujoco] names
        from vsplan.mujoco_arm import _FILE_KEYS

        mujoco = docs["experiment: experiment.json"]["mujoco"]
        assert set(mujoco) == set(_FILE_KEYS), sorted(set(mujoco) ^ set(_FILE_KEYS))
