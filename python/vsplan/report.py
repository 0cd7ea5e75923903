"""Reports of a run: JSON (every number, the seed, versions), the trajectory CSV, and a
one-page HTML summary with the figures."""

from __future__ import annotations

import datetime as _dt
import html
import json
import math
import platform
import sys
from pathlib import Path
from typing import Any, Iterable

import numpy as np

__all__ = ["jsonable", "versions", "write_json", "dumps", "write_trajectory", "read_trajectory",
           "write_html", "write_map_html", "OutputExists", "check_writable", "append_tracker", "read_tracker"]


from vsplan import _core, files
from vsplan.files import OutputExists  # noqa: E402  (one class: an output that may not be written)


# The style of every HTML page vsplan writes (the report, the map).
PAGE_STYLE = """<style>
body { font-family: system-ui, sans-serif; max-width: 1100px; margin: 2em auto; padding: 0 1em; color: #222; }
table { border-collapse: collapse; margin: 1em 0; }
td, th { border: 1px solid #bbb; padding: 0.35em 0.7em; text-align: right; }
td:first-child, th:first-child { text-align: left; }
th { background: #eef; }
figure { margin: 1.5em 0; } img { max-width: 100%; border: 1px solid #ddd; }
figcaption { color: #555; font-size: 0.95em; }
.small { color: #666; font-size: 0.85em; }
.verdict { padding: 0.6em 1em; border-radius: 4px; margin: 1em 0; }
.agrees { background: #e6f4ea; border: 1px solid #5a9; }
.disagrees { background: #fdecea; border: 2px solid #c33; color: #900; }
</style>"""


def figures_html(figures: dict[str, str], view3d: str | None = None) -> str:
    """The figures of a page (caption -> file name next to it), an interactive view's HTML first."""
    figs = "\n".join(
        f'<figure><img src="{html.escape(f)}" alt="{html.escape(cap)}"><figcaption>{html.escape(cap)}</figcaption></figure>'
        for cap, f in figures.items())
    return f'<section class="view3d">{view3d}</section>\n' + figs if view3d else figs


def html_page(title: str, body: str, scripts: Iterable[str] = ()) -> str:
    """Every page vsplan writes (the report, the map, the experiment): one head with the one
    style (PAGE_STYLE), ``scripts`` loaded by relative path (so the page works offline), ``body``."""
    heads = "".join(f'<script src="{html.escape(str(js))}"></script>\n' for js in scripts)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
{heads}<title>{html.escape(title)}</title>
{PAGE_STYLE}</head><body>
{body}
</body></html>
"""


def written_note(versions: dict, json_name: str, extra: str = "") -> str:
    """The page's last line: the versions, when it was written, where its numbers are."""
    v = versions
    return (f'<p class="small">vsplan {html.escape(v.get("vsplan", ""))}, numpy {html.escape(v.get("numpy", ""))},\n'
            f'Python {html.escape(v.get("python", ""))}; written {_dt.datetime.now().isoformat(timespec="seconds")}.\n'
            f"Every number is in {json_name} next to this page{extra}.</p>")


def verdict_html(report: dict) -> str:
    """The closed-loop checks of a report (docs/method.md s.15, s.19) as a banner: the plan's check
    and the report's own Monte Carlo, each predicted against simulated, a disagreement in red with
    what it means."""
    items = []
    chk = report.get("check") or {}
    if chk.get("runs"):
        items.append(("Closed-loop check of the chosen plan", chk.get("predicted"), chk.get("success_rate"),
                      chk.get("runs"), bool(chk.get("agrees")), chk.get("summary", "")))
    agr, mc, pred = report.get("agreement") or {}, report.get("montecarlo") or {}, report.get("prediction") or {}
    if agr and mc.get("runs"):
        items.append(("Monte Carlo of the chosen plan", pred.get("exact"), mc.get("success_rate"), mc.get("runs"),
                      bool(agr.get("agrees")), ""))
    out = []
    for title, p, r, n, ok, extra in items:
        word = ("agrees" if ok else "DOES NOT AGREE: the predicted probability does not hold for this plan; "
                "trust the simulated rate, and see the validity (clip, abort) in report.json")
        out.append(f'<p class="verdict {"agrees" if ok else "disagrees"}"><b>{html.escape(title)}</b>: predicted '
                   f'{_pct(p)}, simulated {_pct(r)} over {n} runs: {html.escape(word)}'
                   + (f'<br><span class="small">{html.escape(extra)}</span>' if extra else "") + "</p>")
    v = pred.get("validity") or {}
    if v:   # docs/method.md s.19: when the linear prediction holds
        out.append(f'<p class="small">Validity of the prediction (docs/method.md s.19): a correction clips with probability '
                   f'&le; {_pct(v.get("clip_probability"))} anywhere, &le; {_pct(v.get("late_clip_probability"))} where it '
                   f'persists to the capture; the run aborts with probability &le; {_pct(v.get("abort_probability"))}; '
                   f'a measurement is gated with probability {_pct(v.get("gate_probability"))}.</p>')
    plan = report.get("plan") or {}
    if plan.get("actuator", "integrator") != "integrator":   # docs/method.md s.20
        out.append(f'<p class="small">Actuator: {html.escape(str(plan["actuator"]))} (docs/method.md s.20); the trajectory '
                   f'holds the goal for its last {int(plan.get("hold_steps", 0))} periods '
                   f'({float(plan.get("hold_s", 0.0)):.3g} s) while the joints settle, and the prediction covers the hold.</p>')
    return "\n".join(out)


def versions() -> dict[str, str]:
    """Versions of vsplan and of what it ran on."""
    import matplotlib
    import scipy

    return {
        "vsplan": _core.__version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "matplotlib": matplotlib.__version__,
        "python": platform.python_version(),
        "platform": platform.platform(),
    }


def jsonable(obj: Any) -> Any:
    """Plain JSON types from NumPy arrays and scalars, paths and tuples; non-finite floats
    become None (JSON has no NaN)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def dumps(doc: dict) -> str:
    """One JSON document, indented, with a final newline."""
    return json.dumps(jsonable(doc), indent=2, allow_nan=False) + "\n"


def write_json(path: str | Path, doc: dict) -> Path:
    """The document as JSON (:func:`dumps`), written atomically (vsplan.files.write_atomic)."""
    return files.write_atomic(path, dumps(doc))


def check_writable(folder: Path, names: Iterable[str], force: bool) -> None:
    """Before any work: the folder can be made and none of `names` exists in it unless `force`;
    none is a symbolic link, even with `force` (nothing is written through a link, so nothing
    outside the folder: vsplan.files.check_output)."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputExists(f"{folder}: the output folder is a file")
    for n in names:
        files.check_output(folder / n, force)


def output_folder(output: str | Path | None, default: Path, names: Iterable[str], force: bool) -> Path:
    """The folder a command writes ``names`` into, checked before any work (:func:`check_writable`).

    ``output`` given: that folder (an empty name is refused: it would be the current folder).
    None: ``default``, or when an earlier run's files are there its first free sibling
    (``<default>-2``, ``-3``, ...), so that the same command can be run again without ``force``
    and without losing anything; with ``force`` the default folder itself is overwritten."""
    names = list(names)
    if output is not None:
        if not str(output).strip():
            raise ValueError(f"--output: expected a folder name, got an empty string {str(output)!r}")
        folder = Path(output)
        check_writable(folder, names, force)
        return folder
    folder = Path(default)
    for k in range(2, 10000):
        try:
            check_writable(folder, names, force)
            return folder
        except OutputExists:
            if force or (folder.exists() and not folder.is_dir()):
                raise
            folder = Path(default).with_name(f"{Path(default).name}-{k}")
    raise OutputExists(f"{default}: no free output folder beside it; give --output")


#: The comment line that says how many last rows hold the goal (docs/method.md s.20).
HOLD_COMMENT = "# vsplan hold:"


def write_trajectory(path: str | Path, q_traj: np.ndarray, tau: float, *, hold_steps: int = 0) -> Path:
    """The trajectory as CSV: a header ``t_s,q1_rad,...``, one row per control period. With
    ``hold_steps`` > 0 a comment line ``# vsplan hold: the last N rows (S s) hold the goal``
    follows (the rows are in the file; the readers skip comments)."""
    q = np.asarray(q_traj, dtype=float)
    t = np.arange(q.shape[0]) * tau
    header = ",".join(["t_s"] + [f"q{i + 1}_rad" for i in range(q.shape[1])])
    with files.atomic_open(path, "w", newline="") as f:
        np.savetxt(f, np.column_stack([t, q]), delimiter=",", header=header, comments="", fmt="%.17g")
        if hold_steps > 0:
            f.write(f"{HOLD_COMMENT} the last {int(hold_steps)} rows ({hold_steps * tau:.6g} s) hold the goal "
                    "while the lagging joints settle (docs/method.md s.20)\n")
    return Path(path)


def read_trajectory(path: str | Path, dof: int, tau: float) -> np.ndarray:
    """A trajectory CSV (as written by :func:`write_trajectory`, or ``dof`` columns of joint
    angles in rad, with or without a time column) -> (l+1, dof). A time column must step by
    ``tau``. The engine's reader, the one the C interface uses: a first row none of whose cells
    is a number is the header; ValueError names the file and the line."""
    return np.asarray(_core.read_trajectory_csv(str(path), int(dof), float(tau)))


#: The comment line that carries a trajectory's tracker (the LQR weights it was optimised for).
TRACKER_COMMENT = "# vsplan tracker:"


def append_tracker(path: str | Path, alpha: float, beta: float) -> Path:
    """Append the tracker a trajectory CSV was optimised for (docs/method.md s.16) as a comment
    line ``# vsplan tracker: alpha = A, beta = B`` at its end: the trajectory readers skip it,
    and :func:`read_tracker` (so ``vsplan evaluate`` and ``vsplan validate``) reads it back."""
    path = Path(path)
    text = files.read_text(path, "trajectory", 64 << 20)
    return files.write_atomic(path, text + f"{TRACKER_COMMENT} alpha = {float(alpha)!r}, beta = {float(beta)!r}\n")


def read_tracker(path: str | Path) -> dict[str, float] | None:
    """The LQR weights a trajectory CSV carries ({"alpha", "beta"}), or None if it carries none.
    ValueError names the file when the line is there but not two positive numbers."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return None
    for line in reversed(lines):
        if not line.startswith(TRACKER_COMMENT):
            continue
        out: dict[str, float] = {}
        for part in line[len(TRACKER_COMMENT):].split(","):
            name, eq, value = part.partition("=")
            try:
                out[name.strip()] = float(value)
            except ValueError:
                pass
        if set(out) != {"alpha", "beta"} or not all(math.isfinite(v) and v > 0 for v in out.values()):
            raise ValueError(f"{path}: the tracker line {line.strip()!r}: expected alpha = A, beta = B with A, B > 0")
        return out
    return None


def _pct(x: Any) -> str:
    return "-" if x is None else f"{100 * float(x):.1f} %"


def _ci(ci: Any) -> str:
    return "" if not ci else f" [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]"


def write_html(path: str | Path, report: dict, figures: dict[str, str], *, view3d: str | None = None,
               scripts: Iterable[str] = ()) -> Path:
    """One page: the headline numbers in a short table (predicted vs simulated, PBVS vs
    planned, and the optimised trajectory where report["optimization"] has one) and the figures
    (``figures``: caption -> file name next to the page). ``view3d``: an interactive view's
    HTML (figures.view3d_html), placed before the figures; ``scripts``: JavaScript files next
    to the page that it needs (plotly.min.js), loaded by relative path so the page works
    offline."""
    path = Path(path)
    sc = report.get("scenario", {})
    pred = report.get("prediction", {})
    mc = report.get("montecarlo", {})
    pb = report.get("pbvs", {})
    pbp, pbm = pb.get("prediction", {}), pb.get("montecarlo", {})
    cmp_ = report.get("comparison", {})
    def fmt_std(v: Any) -> str:
        return "-" if not v else ", ".join("-" if x is None else f"{x:.2f}" for x in v)

    rows = [
        ("Planned trajectory (LQG tracking)", _pct(pred.get("truncation")), _pct(pred.get("exact")),
         _pct(mc.get("success_rate")) + _ci(mc.get("confidence_interval")), fmt_std(cmp_.get("planned_final_std_mm"))),
        ("Plain PBVS loop", _pct(pbp.get("truncation")), _pct(pbp.get("exact")),
         _pct(pbm.get("success_rate")) + _ci(pbm.get("confidence_interval")), fmt_std(cmp_.get("pbvs_final_std_mm"))),
    ]
    opt = report.get("optimization", {})
    if opt:
        om = opt.get("montecarlo", {})
        rows.append((f"Optimised (alpha {opt.get('alpha', 0):.3g}, beta {opt.get('beta', 0):.3g}, "
                     f"{opt.get('duration_s', 0):.2f} s)", _pct(opt.get("truncation")), _pct(opt.get("probability")),
                     _pct(om.get("success_rate")) + _ci(om.get("confidence_interval")),
                     fmt_std(om.get("final_std_mm") or opt.get("final_std_mm"))))
    table = "\n".join(f"<tr><td>{html.escape(a)}</td><td>{b}</td><td>{c}</td><td>{d}</td><td>{e}</td></tr>"
                      for a, b, c, d, e in rows)
    plan = report.get("plan", {})
    runs = mc.get("runs", 0)
    body = f"""<h1>vsplan: {html.escape(str(sc.get('name', '')))}</h1>
<p>{html.escape(str(sc.get('description', '')))}</p>
<p>Robot <b>{html.escape(str(sc.get('robot', '')))}</b>, {plan.get('count', '-')} candidate trajectories,
chosen candidate {plan.get('best', '-')}; tolerance box &plusmn;{', '.join(f'{1e3 * h:g}' for h in sc.get('box_half_width_m', []))} mm{angle_text(sc)};
seed {report.get('seed', '-')}; {runs} Monte Carlo runs each.</p>
{verdict_html(report)}
<table>
<tr><th></th><th>predicted (truncation)</th><th>predicted (exact)</th><th>simulated (95 % interval)</th><th>final std x, y, z (mm)</th></tr>
{table}
</table>
{figures_html(figures, view3d)}
{written_note(report.get("versions", {}), "report.json")}"""
    page = html_page(f"vsplan report: {sc.get('name', '')}", body, scripts)
    return files.write_atomic(path, page)


def write_map_html(path: str | Path, report: dict, figures: dict[str, str], *, top: int = 10,
                   view3d: str | None = None, scripts: Iterable[str] = ()) -> Path:
    """The probability map's page (``vsplan map``): the best target, its probability and its
    trajectory file, the ``top`` most likely targets, the unreachable ones with their reasons,
    and the figures (``figures``: caption -> file name next to the page); ``view3d`` an
    interactive view's HTML (figures.map_view3d_html) with ``scripts`` (plotly.min.js) beside it."""
    path = Path(path)
    sc = report.get("scenario", {})
    m = report.get("map", {})
    v = report.get("versions", {})
    probs = [0.0 if p is None else float(p) for p in m.get("probabilities", [])]
    pos = m.get("positions_m", [])
    reasons = m.get("reasons", {})
    order = sorted(range(len(probs)), key=lambda k: -probs[k])
    rows = "\n".join(
        f"<tr><td>{k}</td><td>{', '.join(f'{1e3 * x:.1f}' for x in pos[k])}</td><td>{_pct(probs[k])}</td></tr>"
        for k in order[:top] if str(k) not in reasons)
    best = m.get("best", -1)
    traj = m.get("best_trajectory") or {}
    if best is not None and best >= 0:
        rpy = m.get("best_rpy_deg") or []
        head = (f"<p>Best target: <b>{best}</b> at ({', '.join(f'{1e3 * x:.1f}' for x in m.get('best_position_m', []))}) mm"
                + (f", roll-pitch-yaw ({', '.join(f'{x:.1f}' for x in rpy)}) deg" if rpy else "")
                + f", predicted success <b>{_pct(m.get('best_probability'))}</b>; its trajectory "
                f"(<a href=\"{html.escape(traj.get('file', ''))}\">{html.escape(traj.get('file', ''))}</a>, "
                f"{traj.get('steps', '-')} steps, {traj.get('duration_s', 0.0):.2f} s) is written as "
                "<code>vsplan plan</code> writes its chosen one.</p>")
    else:
        head = "<p><b>No target is reachable</b> from the start configuration; the reasons are listed below.</p>"
    unreach = "\n".join(f"<tr><td>{html.escape(k)}</td><td style=\"text-align:left\">{html.escape(r)}</td></tr>"
                        for k, r in list(reasons.items())[:top])
    more = f"<p class=\"small\">... and {len(reasons) - top} more (map.csv).</p>" if len(reasons) > top else ""
    grid = m.get("grid")
    body = f"""<h1>vsplan map: {html.escape(str(sc.get('name', '')))}</h1>
<p>{html.escape(str(sc.get('description', '')))}</p>
<p>Robot <b>{html.escape(str(sc.get('robot', '')))}</b>; {m.get('targets', 0)} targets
({'a ' + ' x '.join(map(str, grid)) + ' grid' if grid else 'a list'}, orientation {html.escape(str(m.get('orientation', '')))}),
{m.get('reachable', 0)} reachable; {m.get('candidates', '-')} candidate trajectories planned to each;
tolerance box &plusmn;{', '.join(f'{1e3 * h:g}' for h in sc.get('box_half_width_m', []))} mm; seed {m.get('seed', '-')};
{html.escape(str(m.get('scheduler', '')))}, {m.get('timing_s', {}).get('total', 0.0):.1f} s.</p>
{head}
<h2>The most likely targets</h2>
<table>
<tr><th>target</th><th>position x, y, z (mm)</th><th>predicted success</th></tr>
{rows}
</table>
{'<h2>Unreachable targets</h2><table><tr><th>target</th><th>reason</th></tr>' + unreach + '</table>' + more if reasons else ''}
{figures_html(figures, view3d)}
{written_note(v, "map.json", ", one row per target in map.csv")}"""
    page = html_page(f"vsplan map: {sc.get('name', '')}", body, scripts)
    return files.write_atomic(path, page)


def angle_text(sc: dict) -> str:
    """The box's rotation-error limits for the page (docs/method.md s.11), or nothing."""
    a = sc.get("box_half_angle_rad")
    if not a:
        return ""
    return " and &plusmn;" + ", ".join(f"{math.degrees(x):.3g}" for x in a) + " deg of rotation error (success in 6-D)"


def eprint(*args: Any) -> None:
    print(*args, file=sys.stderr, flush=True)
