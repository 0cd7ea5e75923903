"""Figures of a capture study (matplotlib, PNG); every axis in mm.

Each function takes plain NumPy arrays in SI units (m, m^2, s), draws one figure on a
matplotlib Figure of its own (:func:`new_figure`: an Agg canvas, never pyplot, so the caller's
backend is left as it is), writes it to ``path`` and returns the path. They mirror the paper's figures:

- :func:`candidates`   tool paths in 3-D with 3-sigma ellipsoids along them (Fig. 8)
- :func:`tube`         simulated traces against the predicted 3-sigma tube (Fig. 10, Fig. 11)
- :func:`final_spread` the final 3-sigma ellipsoid and the simulated end points against the
                       tolerance box (Fig. 12)
- :func:`truncation`   the six truncation steps of the success probability (Fig. 13)
- :func:`ranking`      the candidates ranked by success probability
- :func:`comparison`   final positions of the planned trajectory and of plain PBVS side by side
- :func:`optimized`    the optimised trajectory beside the best candidate (docs/method.md s.16)
- :func:`gains_contour` the success probability over the LQR weights alpha and beta (coloured by
                       the failure probability on a log scale, so that 97 % and 99 % differ)
- :func:`view3d_html`  an interactive 3-D view (plotly) of the candidates, the chosen path's
                       3-sigma tube and the box, opening zoomed on the capture
                       (:func:`view3d_figure`, :func:`zoomed_scene`), with :func:`write_plotlyjs`
                       for offline pages
- :func:`orientation_bands`, :func:`orientation_marginals`  the rotation error's predicted
                       spread over time and at the end against the angle limits (docs/method.md s.11)

and, for a camera that sees points (docs/method.md s.9-10):

- :func:`image_plane`        the marker's projected points along a trajectory, with the image
                             border and margin, marking the steps without a measurement
- :func:`measurement_spread` the predicted pose covariance N = sigma^2 (G'G)^-1 against the
                             spread of estimate_pose over simulated noisy pixels

with :func:`image_track` and :func:`pose_spread`, which compute their arrays from the engine's
camera, and :func:`point_camera_figures`, which draws both for a report; and, for the probability
map over targets (docs/method.md s.17):

- :func:`map_slices`   a heat map of the predicted success probability per slice of the region
- :func:`map_3d`       the targets in 3-D, coloured by probability
- :func:`map_view3d_html` the same as an interactive plotly view, with the best target's tool path
- :func:`replan_switches` when the re-planning controller switched, and its success against the fixed plan

and, for the experiment on the physics arm (vsplan.experiment): :func:`calibration_camera`,
:func:`calibration_joints` and :func:`camera_frames`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import matplotlib
import matplotlib.cm
import matplotlib.colors
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse, Patch, Rectangle
from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator, NullFormatter

from vsplan import files

__all__ = ["new_figure", "subplots", "candidates", "tube", "final_spread", "truncation", "ranking", "comparison", "image_track", "pose_spread",
           "image_plane", "measurement_spread", "point_camera_figures", "optimized", "gains_contour",
           "write_plotlyjs", "view3d_html", "view3d_figure", "zoomed_scene", "scene_view", "ranking_limits", "map_slices", "map_3d", "map_view3d_html",
           "replan_switches", "calibration_camera", "calibration_joints", "camera_frames",
           "orientation_bands", "orientation_marginals"]

MM = 1e3
AXES = "xyz"
PLAN_COLOR = "#1f77b4"
PBVS_COLOR = "#d62728"
BOX_COLOR = "#2ca02c"
DPI = 110


_SUBPLOTS_KEYS = ("sharex", "sharey", "squeeze", "width_ratios", "height_ratios", "subplot_kw", "gridspec_kw")


def new_figure(**figure_kw) -> Figure:
    """A matplotlib Figure of its own with an Agg canvas: never pyplot, so drawing leaves the
    caller's backend and figure manager (a Jupyter session's) as they are."""
    fig = Figure(**figure_kw)
    FigureCanvasAgg(fig)
    return fig


def subplots(nrows: int = 1, ncols: int = 1, **kw):
    """(figure, axes) as pyplot.subplots gives them, on :func:`new_figure`."""
    sub = {k: kw.pop(k) for k in _SUBPLOTS_KEYS if k in kw}
    fig = new_figure(**kw)
    return fig, fig.subplots(nrows, ncols, **sub)


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    files.save_figure(fig, path, dpi=DPI, bbox_inches="tight")
    return path


def _ellipsoid_mesh(center: np.ndarray, cov: np.ndarray, k: float, scale: float = 1.0, n: int = 18):
    """Surface points of the k-sigma ellipsoid of cov (semi-axes V sqrt(D) k, docs/method.md s.5),
    magnified `scale` times about its centre."""
    w, V = np.linalg.eigh(0.5 * (cov + cov.T))
    A = V * np.sqrt(np.clip(w, 0.0, None)) * k * scale
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n // 2 + 1))
    sphere = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)])
    pts = np.einsum("ij,jkl->ikl", A, sphere) + center[:, None, None]
    return pts[0], pts[1], pts[2]


def _round_down_nice(x: float) -> float:
    """x rounded down to 1, 2 or 5 times a power of ten (a readable magnification)."""
    e = 10.0 ** np.floor(np.log10(x))
    m = x / e
    return float(e * (5 if m >= 5 else 2 if m >= 2 else 1))


def _box_edges(lower: np.ndarray, upper: np.ndarray):
    """The 12 edges of an axis-aligned box, each a (2, 3) segment."""
    c = np.array([[lower[i] if (j >> i) & 1 == 0 else upper[i] for i in range(3)] for j in range(8)])
    return [(c[a], c[b]) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]


def _draw_box3d(ax, lower, upper, **kw):
    for i, (p, q) in enumerate(_box_edges(lower, upper)):
        ax.plot(*np.stack([p, q]).T, color=BOX_COLOR, lw=1.4, label="tolerance box" if i == 0 else None, **kw)


def _plane_axes(ax, a: int, b: int, ext: float) -> None:
    """A square +-ext mm view of the (a, b) plane of the deviation from the target."""
    ax.set_xlim(-ext, ext)
    ax.set_ylim(-ext, ext)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel(f"{AXES[a]} - {AXES[a]}_target (mm)")
    ax.set_ylabel(f"{AXES[b]} - {AXES[b]}_target (mm)")


def _ellipse2d(ax, mean2: np.ndarray, cov2: np.ndarray, k: float, **kw):
    w, V = np.linalg.eigh(0.5 * (cov2 + cov2.T))
    w = np.clip(w, 0.0, None)
    angle = np.degrees(np.arctan2(V[1, 1], V[0, 1]))
    e = Ellipse(mean2, 2 * k * np.sqrt(w[1]), 2 * k * np.sqrt(w[0]), angle=angle, fill=False, **kw)
    ax.add_patch(e)
    return e


def _set_equal_3d(ax, pts: np.ndarray):
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    mid, half = (lo + hi) / 2, max((hi - lo).max() / 2, 1e-9) * 1.05
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_box_aspect((1, 1, 1))


def _few_ticks_3d(ax, n: int = 5) -> None:
    """At most n ticks on each axis of a 3-D plot, so that the labels of a small panel do not
    run into each other."""
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(n))


def candidates(path: str | Path, paths: Sequence[np.ndarray], probabilities: Sequence[float],
               best: int, ellipsoid_covs: Sequence[np.ndarray] | None = None,
               box_center: np.ndarray | None = None, box_half_width: np.ndarray | None = None,
               *, k: float = 3.0, count: int = 9, magnify: float | None = None,
               title: str = "Candidate tool paths with 3-sigma ellipsoids") -> Path:
    """Fig. 8: tool paths (each (n_i, 3), m) in 3-D, coloured by success probability (left),
    and the chosen path with the k-sigma ellipsoids of ``ellipsoid_covs[best]``
    ((n_best, 3, 3), m^2) at ``count`` points along it (right). The ellipsoids are a few mm
    across on paths tens of cm long, so they are magnified (the factor is in the legend)."""
    if len(paths) == 0:
        raise ValueError("paths: expected at least one candidate path, got none")
    probabilities = np.asarray(probabilities, dtype=float)
    if probabilities.shape != (len(paths),):
        raise ValueError(f"probabilities: expected ({len(paths)},), got {probabilities.shape}")
    fig = new_figure(figsize=(14, 6.8))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    allpts = np.concatenate([np.asarray(p) for p in paths]) * MM
    cmap = matplotlib.colormaps["viridis"]
    pmin, pmax = float(probabilities.min()), float(probabilities.max())
    norm = matplotlib.colors.Normalize(vmin=100 * pmin, vmax=100 * max(pmax, pmin + 1e-9))
    order = np.argsort(probabilities)  # the best drawn last, on top
    for i in order:
        if i == best:
            continue
        p = np.asarray(paths[i]) * MM
        ax.plot(*p.T, color=cmap(norm(100 * probabilities[i])), lw=1.0, alpha=0.8)
    pb = np.asarray(paths[best]) * MM
    ax.plot(*pb.T, color=PBVS_COLOR, lw=3.0, label=f"chosen: candidate {best}, P = {probabilities[best]:.3f}")
    ax.plot([], [], color=cmap(0.5), lw=1.0, label=f"other candidates ({len(paths) - 1})")
    ax.scatter(*pb[0], color="k", s=30, label="start", depthshade=False)
    if box_center is not None:
        ax.scatter(*(np.asarray(box_center) * MM), color=BOX_COLOR, marker="*", s=140, label="target",
                   depthshade=False)
    _set_equal_3d(ax, allpts)
    _few_ticks_3d(ax)
    for name, setl in (("x", ax.set_xlabel), ("y", ax.set_ylabel), ("z", ax.set_zlabel)):
        setl(f"{name} (mm)")
    ax.set_title(f"{len(paths)} candidates, coloured by predicted success")
    ax.legend(loc="upper left", fontsize=8)
    sm = matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=ax, shrink=0.6, pad=0.08, label="predicted success (%)")

    ax2 = fig.add_subplot(1, 2, 2, projection="3d")
    ax2.plot(*pb.T, color=PBVS_COLOR, lw=2.0, label=f"candidate {best} (chosen)")
    pts = [pb]
    if ellipsoid_covs is not None:
        covs = np.asarray(ellipsoid_covs[best], dtype=float)
        span = max(float(np.ptp(pb, axis=0).max()), 1e-6)
        if magnify is None:
            # The largest k-sigma semi-axis drawn at about 20 % of the path's extent.
            biggest = max(float(np.sqrt(max(np.linalg.eigvalsh(c).max(), 0.0))) for c in covs)
            magnify = _round_down_nice(max(1.0, 0.20 * span / max(k * biggest * MM, 1e-12)))
        idx = np.unique(np.linspace(0, len(pb) - 1, max(2, count)).round().astype(int))
        for j in idx:
            X, Y, Z = _ellipsoid_mesh(pb[j], covs[j] * MM * MM, k, magnify, n=16)
            ax2.plot_surface(X, Y, Z, color=PLAN_COLOR, alpha=0.5, linewidth=0, shade=True, zorder=1)
            pts.append(np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1))
        ax2.plot([], [], color=PLAN_COLOR, alpha=0.5, lw=6,
                 label=f"{k:g}-sigma ellipsoids, magnified x{magnify:g}")
    ax2.scatter(*pb[0], color="k", s=30, label="start", depthshade=False)
    if box_center is not None:
        ax2.scatter(*(np.asarray(box_center) * MM), color=BOX_COLOR, marker="*", s=140, label="target",
                    depthshade=False)
    _set_equal_3d(ax2, np.concatenate(pts))
    _few_ticks_3d(ax2)
    for name, setl in (("x", ax2.set_xlabel), ("y", ax2.set_ylabel), ("z", ax2.set_zlabel)):
        setl(f"{name} (mm)")
    ax2.set_title("the chosen path and its predicted spread")
    ax2.legend(loc="upper left", fontsize=8)
    fig.suptitle(title)
    return _save(fig, path)


def tube(path: str | Path, t: np.ndarray, mean: np.ndarray, cov: np.ndarray,
         traces: np.ndarray | None = None, *, reference: np.ndarray | None = None,
         box_half_width: np.ndarray | None = None, k: float = 3.0, color: str = PLAN_COLOR,
         title: str = "Simulated traces against the predicted 3-sigma tube",
         ylim_mm: Sequence[float] | None = None, runs_label: str = "simulated") -> Path:
    """Fig. 10 / 11: per axis, the simulated tool positions (``traces`` (runs, n, 3), m)
    against the predicted mean ``mean`` (n, 3) and its k-sigma band from ``cov`` (n, 3, 3),
    all as deviations from ``reference`` (n, 3), default the predicted mean, in mm, over time
    ``t`` (n,) in s. The tolerance half widths are drawn at the end. ``runs_label`` names where
    the traces come from in the legend ("measured" for runs on an arm)."""
    t = np.asarray(t, dtype=float)
    mean = np.asarray(mean, dtype=float)
    cov = np.asarray(cov, dtype=float)
    n = t.size
    if mean.shape != (n, 3) or cov.shape != (n, 3, 3):
        raise ValueError(f"mean, cov: expected ({n}, 3) and ({n}, 3, 3) for {n} times, got {mean.shape} and {cov.shape}")
    ref = mean if reference is None else np.asarray(reference, dtype=float)
    std = np.sqrt(np.clip(np.einsum("nii->ni", cov), 0.0, None))
    fig, axs = subplots(3, 1, figsize=(8.5, 7.5), sharex=True)
    for a, ax in enumerate(axs):
        dm = (mean[:, a] - ref[:, a]) * MM
        ax.fill_between(t, dm - k * std[:, a] * MM, dm + k * std[:, a] * MM, color=color, alpha=0.22,
                        label=f"predicted {k:g}-sigma tube")
        ax.plot(t, dm, color=color, lw=1.5, label="predicted mean")
        if traces is not None and len(traces):
            tr = np.asarray(traces, dtype=float)
            m = min(tr.shape[1], n)
            for r, trace in enumerate(tr):
                ax.plot(t[:m], (trace[:m, a] - ref[:m, a]) * MM, color="0.25", lw=0.5, alpha=0.55,
                        label=f"{runs_label} runs ({len(tr)})" if r == 0 else None)
        if box_half_width is not None:
            h = float(box_half_width[a]) * MM
            ax.errorbar([t[-1]], [(ref[-1, a] - ref[-1, a])], yerr=[[h], [h]], color=BOX_COLOR, capsize=5, lw=2,
                        label="tolerance at the end")
        ax.set_ylabel(f"{AXES[a]} deviation (mm)")
        ax.grid(alpha=0.3)
        if ylim_mm is not None:
            ax.set_ylim(*ylim_mm)
    axs[-1].set_xlabel("time (s)")
    axs[0].legend(loc="upper left", fontsize=8, ncol=2)
    axs[0].set_title(title)
    fig.align_ylabels(axs)
    return _save(fig, path)


def _draw_projection(ax, a: int, b: int, mean: np.ndarray, cov: np.ndarray, center: np.ndarray,
                     half: np.ndarray, points: np.ndarray | None, k: float, color: str, label: str,
                     runs_label: str = "simulated"):
    ax.add_patch(Rectangle((-half[a], -half[b]), 2 * half[a], 2 * half[b], fill=False, ec=BOX_COLOR, lw=1.8,
                           label="tolerance box"))
    if points is not None and len(points):
        d = (np.asarray(points) - center) * MM
        ax.scatter(d[:, a], d[:, b], s=4, color="0.3", alpha=0.5, label=f"{runs_label} end points ({len(d)})")
    m = (mean - center) * MM
    _ellipse2d(ax, m[[a, b]], cov[np.ix_([a, b], [a, b])] * MM * MM, k, ec=color, lw=2, label=label)
    ax.plot(*m[[a, b]], "+", color=color, ms=10)


def final_spread(path: str | Path, mean: np.ndarray, cov: np.ndarray, box_center: np.ndarray,
                 box_half_width: np.ndarray, points: np.ndarray | None = None, *, k: float = 3.0,
                 probability: float | None = None, simulated: float | None = None,
                 title: str = "Final 3-sigma ellipsoid against the tolerance box",
                 runs_label: str = "simulated") -> Path:
    """Fig. 12: the final tool position's k-sigma ellipsoid (``mean`` (3,), ``cov`` (3, 3), m)
    and simulated end points ``points`` (runs, 3) against the box, in 3-D and in the three
    coordinate planes, as mm from the box centre; ``simulated`` their success rate.
    ``runs_label`` names where the end points and the rate come from ("measured" for runs on
    an arm)."""
    mean, cov = np.asarray(mean, float), np.asarray(cov, float)
    center, half = np.asarray(box_center, float), np.asarray(box_half_width, float) * MM
    fig = new_figure(figsize=(11, 9))
    ax3 = fig.add_subplot(2, 2, 1, projection="3d")
    _draw_box3d(ax3, -half, half)
    X, Y, Z = _ellipsoid_mesh((mean - center) * MM, cov * MM * MM, k)
    ax3.plot_surface(X, Y, Z, color=PLAN_COLOR, alpha=0.35, linewidth=0)
    ax3.plot([], [], color=PLAN_COLOR, lw=6, alpha=0.4, label=f"predicted {k:g}-sigma ellipsoid")
    if points is not None and len(points):
        d = (np.asarray(points) - center) * MM
        ax3.scatter(*d.T, s=3, color="0.3", alpha=0.4, label=f"{runs_label} end points")
    ext = max(float(half.max()), float(np.abs(np.concatenate([X.ravel(), Y.ravel(), Z.ravel()])).max())) * 1.1
    for setlim in (ax3.set_xlim, ax3.set_ylim, ax3.set_zlim):
        setlim(-ext, ext)
    ax3.set_box_aspect((1, 1, 1))
    for axis in (ax3.xaxis, ax3.yaxis, ax3.zaxis):
        axis.set_major_locator(MaxNLocator(5))
    ax3.set_xlabel("x (mm)")
    ax3.set_ylabel("y (mm)")
    ax3.set_zlabel("z (mm)")
    ax3.legend(loc="upper left", fontsize=7)
    for pos, (a, b) in zip((2, 3, 4), ((0, 1), (0, 2), (1, 2))):
        ax = fig.add_subplot(2, 2, pos)
        _draw_projection(ax, a, b, mean, cov, center, half, points, k, PLAN_COLOR,
                         f"predicted {k:g}-sigma", runs_label)
        ax.set_xlabel(f"{AXES[a]} - {AXES[a]}_target (mm)")
        ax.set_ylabel(f"{AXES[b]} - {AXES[b]}_target (mm)")
        ax.set_aspect("equal")
        ax.autoscale_view()
        lim = ext
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.grid(alpha=0.3)
        if pos == 2:
            ax.legend(loc="upper right", fontsize=7)
    sub = []
    if probability is not None:
        sub.append(f"predicted success {100 * probability:.1f} %")
    if simulated is not None:
        sub.append(f"{runs_label} {100 * simulated:.1f} %")
    fig.suptitle(title + (f"\n({', '.join(sub)})" if sub else ""))
    return _save(fig, path)


_PLANE_NAMES = {(0, 1): "x <= upper", (0, -1): "x >= lower", (1, 1): "y <= upper", (1, -1): "y >= lower",
                (2, 1): "z <= upper", (2, -1): "z >= lower"}


def truncation(path: str | Path, mean: np.ndarray, cov: np.ndarray, box_center: np.ndarray,
               box_half_width: np.ndarray, steps: Sequence[tuple], *, k: float = 3.0,
               planes: Sequence[tuple[int, int]] | None = None,
               title: str = "Success probability by sequential truncation") -> Path:
    """Fig. 13: the six truncations (docs/method.md s.6). ``steps`` holds per plane
    (probability, mean (3,), cov (3, 3)) after the cut; ``planes`` the (axis, side) of each
    (default x<=, x>=, y<=, y>=, z<=, z>=). Each panel shows, in the plane of the cut axis and
    the next one, the Gaussian before (dashed) and after (solid) the cut."""
    if len(steps) != 6:
        raise ValueError(f"steps: expected 6 truncation steps, got {len(steps)}")
    planes = list(planes or [(0, 1), (0, -1), (1, 1), (1, -1), (2, 1), (2, -1)])
    center, half = np.asarray(box_center, float), np.asarray(box_half_width, float) * MM
    fig, axs = subplots(2, 3, figsize=(13, 8.5))
    prev_m, prev_c = np.asarray(mean, float), np.asarray(cov, float)
    total = 1.0
    ext = max(float(half.max()), k * float(np.sqrt(np.diag(prev_c)).max()) * MM + float(np.abs((prev_m - center) * MM).max())) * 1.15
    for i, (ax, st, (axis, side)) in enumerate(zip(axs.ravel(), steps, planes)):
        p, m, c = float(st[0]), np.asarray(st[1], float), np.asarray(st[2], float)
        total *= p
        a, b = axis, (axis + 1) % 3
        ax.add_patch(Rectangle((-half[a], -half[b]), 2 * half[a], 2 * half[b], fill=False, ec=BOX_COLOR, lw=1.0,
                               ls=":", label="tolerance box"))
        _ellipse2d(ax, ((prev_m - center) * MM)[[a, b]], prev_c[np.ix_([a, b], [a, b])] * MM * MM, k, ec="0.4",
                   ls="--", lw=1.3, label="before")
        _ellipse2d(ax, ((m - center) * MM)[[a, b]], c[np.ix_([a, b], [a, b])] * MM * MM, k, ec=PLAN_COLOR, lw=2,
                   label="after")
        cut = side * half[a]
        ax.axvline(cut, color=PBVS_COLOR, lw=2, label="cutting plane")
        ax.axvspan(cut, side * ext * 2, color=PBVS_COLOR, alpha=0.08)
        _plane_axes(ax, a, b, ext)
        ax.set_title(f"step {i + 1}: {_PLANE_NAMES[(axis, side)]}\nPr = {p:.4f}, product = {total:.4f}", fontsize=10)
        if i == 0:
            ax.legend(loc="lower left", fontsize=7)
        prev_m, prev_c = m, c
    fig.suptitle(f"{title}: P = {total:.4f} ({k:g}-sigma ellipses)")
    fig.tight_layout()
    return _save(fig, path)


def ranking_limits(probabilities: Sequence[float], other: Sequence[float] | None = None,
                   simulated: dict[int, float] | None = None) -> tuple[float, float]:
    """The ranking chart's axis, in %: the range the candidates span (with the other method's
    and the simulated rates), padded, with room above for the legend; not 0-100 %, so that
    candidates a fraction of a point apart are told apart."""
    shown = [100 * np.asarray(probabilities, dtype=float)]
    if other is not None:
        shown.append(100 * np.asarray(other, dtype=float))
    if simulated:
        shown.append(100 * np.asarray(list(simulated.values()), dtype=float))
    vals = np.concatenate([np.ravel(v) for v in shown])
    vals = vals[np.isfinite(vals)]
    lo, hi = (float(vals.min()), float(vals.max())) if vals.size else (0.0, 100.0)
    pad = max(0.15 * (hi - lo), 0.05)
    return max(0.0, lo - pad), hi + 2.5 * pad


def ranking(path: str | Path, probabilities: Sequence[float], best: int,
            *, other: Sequence[float] | None = None, method: str = "exact", other_method: str = "truncation",
            simulated: dict[int, float] | None = None, title: str = "Candidates ranked by success probability") -> Path:
    """The candidates sorted by success probability (``probabilities``, by ``method``), the
    chosen one marked; ``other`` the same by a second method, ``simulated`` Monte Carlo rates
    for some candidates (index -> rate)."""
    p = np.asarray(probabilities, dtype=float)
    if p.ndim != 1 or p.size == 0:
        raise ValueError(f"probabilities: expected a non-empty 1-D array, got shape {p.shape}")
    order = np.argsort(-p, kind="stable")
    fig, ax = subplots(figsize=(max(6.0, 0.32 * p.size + 2.5), 4.8))
    x = np.arange(p.size)
    colors = [PBVS_COLOR if i == best else PLAN_COLOR for i in order]
    ax.bar(x, 100 * p[order], color=colors, width=0.7)
    handles = [Patch(color=PLAN_COLOR, label=f"predicted ({method})"),
               Patch(color=PBVS_COLOR, label=f"chosen: candidate {best} ({100 * p[best]:.1f} %)")]
    if other is not None:
        o = np.asarray(other, dtype=float)
        ax.plot(x, 100 * o[order], "D", color="k", ms=4, label=f"predicted ({other_method})")
    if simulated:
        xs = [int(np.where(order == i)[0][0]) for i in simulated]
        ax.plot(xs, [100 * v for v in simulated.values()], "o", mfc="none", mec="#ff7f0e", mew=2, ms=9,
                label="simulated (Monte Carlo)")
    ax.set_xticks(x)
    ax.set_xticklabels([str(i) for i in order], fontsize=8 if p.size > 20 else 10)
    ax.set_xlabel("candidate (sorted by predicted probability)")
    ax.set_ylabel("success probability (%)")
    ax.set_ylim(*ranking_limits(p, other, simulated))
    ax.grid(axis="y", alpha=0.3)
    handles += ax.get_legend_handles_labels()[0]
    ax.legend(handles=handles, loc="upper right", fontsize=8)
    ax.set_title(title)
    return _save(fig, path)


def comparison(path: str | Path, planned: np.ndarray, pbvs: np.ndarray, box_center: np.ndarray,
               box_half_width: np.ndarray, planned_pred: tuple[np.ndarray, np.ndarray] | None = None,
               pbvs_pred: tuple[np.ndarray, np.ndarray] | None = None, *, k: float = 3.0,
               rates: tuple[float, float] | None = None,
               title: str = "Final positions: planned trajectory vs plain PBVS") -> Path:
    """End points of the planned trajectory (``planned`` (runs, 3), m) and of plain PBVS
    (``pbvs``) in the three coordinate planes against the box, with the predicted k-sigma
    ellipses (mean, cov) of each when given."""
    center, half = np.asarray(box_center, float), np.asarray(box_half_width, float) * MM
    fig, axs = subplots(1, 3, figsize=(14, 5))
    pts = [np.asarray(planned, float), np.asarray(pbvs, float)]
    allp = np.concatenate([(p - center) * MM for p in pts if len(p)] or [np.zeros((1, 3))])
    ext = max(float(half.max()) * 1.5, float(np.percentile(np.abs(allp), 99.5)) * 1.15)
    for pred in (planned_pred, pbvs_pred):
        if pred is not None:
            reach = np.abs((np.asarray(pred[0]) - center) * MM) + k * np.sqrt(np.diag(np.asarray(pred[1]))) * MM
            ext = max(ext, float(reach.max()) * 1.08)
    names = ["planned (LQG)", "plain PBVS"]
    if rates is not None:
        names = [f"{names[0]}: {100 * rates[0]:.1f} % in box", f"{names[1]}: {100 * rates[1]:.1f} % in box"]
    for ax, (a, b) in zip(axs, ((0, 1), (0, 2), (1, 2))):
        ax.add_patch(Rectangle((-half[a], -half[b]), 2 * half[a], 2 * half[b], fill=False, ec=BOX_COLOR, lw=2,
                               label="tolerance box"))
        for p, col, name, pred in zip(pts, (PLAN_COLOR, PBVS_COLOR), names, (planned_pred, pbvs_pred)):
            d = (p - center) * MM
            ax.scatter(d[:, a], d[:, b], s=5, color=col, alpha=0.45, label=name)
            if pred is not None:
                m = (np.asarray(pred[0]) - center) * MM
                c = np.asarray(pred[1]) * MM * MM
                _ellipse2d(ax, m[[a, b]], c[np.ix_([a, b], [a, b])], k, ec=col, lw=2)
        _plane_axes(ax, a, b, ext)
    axs[0].legend(loc="upper left", fontsize=8)
    fig.suptitle(title + (f" (ellipses: predicted {k:g}-sigma)" if planned_pred is not None else ""))
    fig.tight_layout()
    return _save(fig, path)


# --------------------------------------------------------------------------------------
# A camera that sees points (docs/method.md s.9-10)

POSE6 = ("t_x", "t_y", "t_z", "theta u_x", "theta u_y", "theta u_z")
MRAD = 1e3


def image_track(camera, robot, q_traj: np.ndarray, target: np.ndarray) -> dict:
    """The marker's points in the image along ``q_traj`` ((l+1, dof), rad) for a
    vsplan.PointCamera: ``pixels`` (l+1, n, 2) by the pinhole model of docs/method.md s.9 (NaN
    where a point is behind the camera), ``visible`` (l+1,) bool (camera.visible: every point in
    front and inside the image by the margin, the steps with a measurement update, s.10)."""
    q_traj = np.atleast_2d(np.asarray(q_traj, dtype=float))
    P = np.asarray(camera.points, dtype=float)
    K = camera.intrinsics
    pix = np.full((q_traj.shape[0], P.shape[0], 2), np.nan)
    seen = np.zeros(q_traj.shape[0], dtype=bool)
    for t, q in enumerate(q_traj):
        cTo = np.asarray(camera.camera_to_target(robot.fk(q), target))
        p = P @ cTo[:3, :3].T + cTo[:3, 3]
        front = p[:, 2] > 0
        z = np.where(front, p[:, 2], 1.0)
        pix[t, :, 0] = np.where(front, K.u0 + K.px * p[:, 0] / z, np.nan)
        pix[t, :, 1] = np.where(front, K.v0 + K.py * p[:, 1] / z, np.nan)
        seen[t] = bool(camera.visible(robot, q, target))
    return {"pixels": pix, "visible": seen}


def _nearest_theta_u(tu: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """theta-u of the same rotation nearest ``ref``: (theta - 2 pi) u is the same rotation as
    theta u, so estimates near theta = pi are compared on the same side as the truth."""
    theta = float(np.linalg.norm(tu))
    if theta < 1e-12:
        return tu
    alt = tu * (1.0 - 2.0 * np.pi / theta)
    return alt if np.linalg.norm(alt - ref) < np.linalg.norm(tu - ref) else tu


def pose_spread(camera, robot, q_traj: np.ndarray, target: np.ndarray, *, steps: int | Sequence[int] = 4,
                samples: int = 400, seed: int = 0) -> dict:
    """The measurement spread of a vsplan.PointCamera along ``q_traj``, predicted against
    sampled (docs/method.md s.9): at ``steps`` periods (a count, spread evenly over the steps
    with a measurement from the first to the last, or the indices themselves) the points are
    projected at the nominal, ``samples`` times perturbed by N(0, pixel_std^2) per coordinate
    and turned into a pose by camera.estimate_pose (no guess, as the Monte Carlo does).

    Returns ``steps`` (k,), ``time_steps`` (every visible step, for the predicted curve),
    ``predicted_std_all`` (len(time_steps), 6), ``truth`` (k, 6) pose6 at the nominal,
    ``predicted_cov`` (k, 6, 6) = N = sigma^2 (G'G)^-1, ``sampled_cov`` (k, 6, 6),
    ``sampled_mean`` (k, 6), ``predicted_std`` and ``sampled_std`` (k, 6), ``std_se`` (k, 6)
    the standard error of a sample std (s / sqrt(2 (m - 1))), ``robust_std`` (k, 6) 1.4826 x the
    median absolute deviation (the std of the Gaussian core, blind to the few flipped poses a
    planar marker can give), ``outliers`` (k,) estimates beyond the 0.9999 quantile of
    chi-square(6) in N's metric, ``deviations`` (k, m, 6) estimate minus truth, ``samples``
    (k,) poses found, ``failures`` (k,) estimates that raised. Units: m and rad."""
    q_traj = np.atleast_2d(np.asarray(q_traj, dtype=float))
    seen = np.array([bool(camera.visible(robot, q, target)) for q in q_traj])
    seen[0] = seen[0] and q_traj.shape[0] == 1  # period 0 has no update (docs/method.md s.10)
    vis = np.flatnonzero(seen)
    if vis.size == 0:
        raise ValueError("q_traj: the target is visible at no step, so there is no measurement spread to show")
    if np.isscalar(steps):
        k = max(1, min(int(steps), vis.size))
        chosen = vis[np.unique(np.round(np.linspace(0, vis.size - 1, k)).astype(int))]
    else:
        chosen = np.asarray(steps, dtype=int)
        bad = [int(t) for t in chosen if not (0 <= t < len(seen) and seen[t])]
        if bad:
            raise ValueError(f"steps: the target is not visible (no measurement) at step(s) {bad}")
    rng = np.random.default_rng(seed)
    sigma = float(camera.pixel_std)
    out = {k_: [] for k_ in ("truth", "predicted_cov", "sampled_cov", "sampled_mean", "deviations", "samples",
                             "failures")}
    for t in chosen:
        q = q_traj[t]
        z = np.asarray(camera.measure(robot, q, target), dtype=float)
        uv = np.asarray(camera.project(z), dtype=float)
        N = np.asarray(camera.noise_cov(robot, q, target), dtype=float)
        dev, fail = [], 0
        for _ in range(int(samples)):
            try:
                zh = np.asarray(camera.estimate_pose(uv + rng.normal(0.0, sigma, uv.shape)), dtype=float)
            except RuntimeError:
                fail += 1
                continue
            zh[3:] = _nearest_theta_u(zh[3:], z[3:])
            dev.append(zh - z)
        dev = np.asarray(dev).reshape(-1, 6)
        out["truth"].append(z)
        out["predicted_cov"].append(N)
        out["sampled_cov"].append(np.cov(dev.T) if len(dev) > 1 else np.full((6, 6), np.nan))
        out["sampled_mean"].append(dev.mean(axis=0) if len(dev) else np.full(6, np.nan))
        out["deviations"].append(dev)
        out["samples"].append(len(dev))
        out["failures"].append(fail)
    res: dict = {"steps": chosen, "samples": np.asarray(out["samples"]), "failures": np.asarray(out["failures"])}
    for k_ in ("truth", "predicted_cov", "sampled_cov", "sampled_mean"):
        res[k_] = np.asarray(out[k_])
    res["deviations"] = out["deviations"]
    res["predicted_std"] = np.sqrt(np.einsum("kii->ki", res["predicted_cov"]))
    res["sampled_std"] = np.sqrt(np.einsum("kii->ki", res["sampled_cov"]))
    res["std_se"] = res["sampled_std"] / np.sqrt(2.0 * np.maximum(res["samples"][:, None] - 1, 1))
    res["robust_std"] = np.array([1.4826 * np.median(np.abs(d - np.median(d, axis=0)), axis=0) if len(d)
                                  else np.full(6, np.nan) for d in res["deviations"]])
    chi2_6_9999 = 33.1075  # scipy.stats.chi2.ppf(0.9999, 6)
    res["outliers"] = np.array([int((np.einsum("ni,ij,nj->n", d, np.linalg.pinv(N), d) > chi2_6_9999).sum())
                                for d, N in zip(res["deviations"], res["predicted_cov"])])
    res["time_steps"] = vis
    res["predicted_std_all"] = np.array([np.sqrt(np.diag(np.asarray(camera.noise_cov(robot, q_traj[t], target))))
                                         for t in vis])
    return res


def image_plane(path: str | Path, pixels: np.ndarray, width: int, height: int, margin_px: float = 0.0,
                visible: np.ndarray | None = None, *, tau: float | None = None,
                title: str = "The marker in the image along the trajectory") -> Path:
    """The target points' pixels ``pixels`` (l+1, n, 2) (NaN: behind the camera) along a
    trajectory, coloured by time, with the image border (pixel centres 0..width-1,
    0..height-1) and the margin inside it; the marker's outline at the first and last step;
    the steps where ``visible`` (l+1,) is False (no measurement, docs/method.md s.10) in red.
    ``tau`` (s) labels the colour scale in seconds, else in steps."""
    pix = np.asarray(pixels, dtype=float)
    L, n = pix.shape[0], pix.shape[1]
    seen = np.ones(L, dtype=bool) if visible is None else np.asarray(visible, dtype=bool)
    scale = 1.0 if tau is None else float(tau)
    fig, ax = subplots(figsize=(9, 7.2))
    ax.add_patch(Rectangle((0, 0), width - 1, height - 1, fill=False, ec="k", lw=1.6, label="image border"))
    if margin_px > 0:
        ax.add_patch(Rectangle((margin_px, margin_px), width - 1 - 2 * margin_px, height - 1 - 2 * margin_px,
                               fill=False, ec="k", ls="--", lw=1.0, label=f"margin ({margin_px:g} px)"))
    cmap = matplotlib.colormaps["viridis"]
    norm = matplotlib.colors.Normalize(0.0, max(L - 1, 1) * scale)
    for i in range(n):
        ax.plot(pix[:, i, 0], pix[:, i, 1], color="0.75", lw=0.8, zorder=1)
    tt = np.repeat(np.arange(L) * scale, n)
    flat = pix.reshape(-1, 2)
    ok = np.repeat(seen, n) & np.isfinite(flat).all(axis=1)
    sc = ax.scatter(flat[ok, 0], flat[ok, 1], c=tt[ok], cmap=cmap, norm=norm, s=9, zorder=2,
                    label="visible (measurement update)")
    bad = ~np.repeat(seen, n) & np.isfinite(flat).all(axis=1)
    if bad.any():
        ax.scatter(flat[bad, 0], flat[bad, 1], marker="x", color=PBVS_COLOR, s=14, lw=0.8, zorder=3,
                   label=f"not visible: no update ({int((~seen).sum())} steps)")
    for t, style, lab in ((0, dict(ls=":", color="0.35"), "marker at the start"),
                          (L - 1, dict(ls="-", color="k"), "marker at the end")):
        c = pix[t]
        if np.isfinite(c).all():
            ring = np.vstack([c, c[:1]])
            ax.plot(ring[:, 0], ring[:, 1], lw=1.4, label=lab, zorder=4, **style)
    fin = flat[np.isfinite(flat).all(axis=1)]
    lo = np.array([0.0, 0.0]) if fin.size == 0 else np.maximum(fin.min(axis=0), [-width, -height])
    hi = np.array([width - 1.0, height - 1.0]) if fin.size == 0 else np.minimum(fin.max(axis=0), [2 * width, 2 * height])
    lo, hi = np.minimum(lo, [0.0, 0.0]), np.maximum(hi, [width - 1.0, height - 1.0])
    pad = 0.04 * (hi - lo)
    ax.set_xlim(lo[0] - pad[0], hi[0] + pad[0])
    ax.set_ylim(hi[1] + pad[1], lo[1] - pad[1])  # v grows downwards, as in the image
    ax.set_aspect("equal")
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    ax.grid(alpha=0.25)
    fig.colorbar(sc, ax=ax, shrink=0.8, label="time (s)" if tau is not None else "step")
    ax.legend(loc="best", fontsize=7)
    ax.set_title(f"{title}\n({int(seen.sum())} of {L} steps with the target visible, {n} points)")
    return _save(fig, path)


def measurement_spread(path: str | Path, spread: dict, *, tau: float | None = None, k: float = 3.0,
                       title: str = "Pose measurement spread: predicted N against estimate_pose") -> Path:
    """The predicted std of each pose6 component (sqrt(diag N), a line over every visible step)
    against the std of estimate_pose over simulated noisy pixels at the sampled steps (markers,
    +-2 standard errors), and at the last sampled step the estimates' scatter in three planes
    with N's k-sigma ellipse. ``spread``: as :func:`pose_spread` returns; t in mm, theta-u in
    mrad."""
    scale = 1.0 if tau is None else float(tau)
    unit = np.array([MM] * 3 + [MRAD] * 3)
    names = ["mm"] * 3 + ["mrad"] * 3
    fig = new_figure(figsize=(13, 11))
    steps_all = np.asarray(spread["time_steps"])
    pred_all = np.asarray(spread["predicted_std_all"], dtype=float)
    # The curve breaks where the target is out of view (no N there).
    cut = np.flatnonzero(np.diff(steps_all) > 1) + 1
    ts = np.insert(steps_all * scale, cut, np.nan)
    pred_all = np.insert(pred_all, cut, np.nan, axis=0)
    tk = np.asarray(spread["steps"]) * scale
    for c in range(6):
        ax = fig.add_subplot(3, 3, c + 1)
        ax.plot(ts, pred_all[:, c] * unit[c], color=PLAN_COLOR, lw=1.6, label="predicted sqrt(N_ii)")
        ax.errorbar(tk, spread["sampled_std"][:, c] * unit[c], yerr=2 * spread["std_se"][:, c] * unit[c], fmt="o",
                    color=PBVS_COLOR, ms=5, capsize=3, label=f"estimate_pose ({int(np.min(spread['samples']))}+ samples)")
        ax.plot(tk, spread["robust_std"][:, c] * unit[c], "D", mfc="none", color="0.3", ms=6,
                label="estimate_pose, 1.4826 MAD")
        ax.set_title(f"std of {POSE6[c]} ({names[c]})", fontsize=9)
        ax.set_xlabel("time (s)" if tau is not None else "step")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        if c == 0:
            ax.legend(fontsize=7)
    dev = np.asarray(spread["deviations"][-1])
    N = np.asarray(spread["predicted_cov"][-1])
    for pos, (a, b) in zip((7, 8, 9), ((0, 1), (0, 4), (1, 3))):
        ax = fig.add_subplot(3, 3, pos)
        if len(dev):
            ax.scatter(dev[:, a] * unit[a], dev[:, b] * unit[b], s=4, color="0.35", alpha=0.5,
                       label=f"estimate_pose - truth ({len(dev)})")
        u2 = unit[[a, b]]
        _ellipse2d(ax, np.zeros(2), N[np.ix_([a, b], [a, b])] * np.outer(u2, u2), k, ec=PLAN_COLOR, lw=2,
                   label=f"predicted {k:g}-sigma of N")
        ax.plot(0, 0, "+", color=PLAN_COLOR, ms=10)
        ax.set_xlabel(f"{POSE6[a]} ({names[a]})")
        ax.set_ylabel(f"{POSE6[b]} ({names[b]})")
        ax.autoscale_view()
        ax.grid(alpha=0.3)
        if pos == 7:
            ax.legend(fontsize=7)
    last = int(spread["steps"][-1])
    out = int(np.sum(spread["outliers"]))
    fig.suptitle(f"{title}\n(scatter: step {last}" + (f", t = {last * scale:.2f} s" if tau is not None else "") +
                 f"; {out} of {int(np.sum(spread['samples']))} estimates beyond chi-square(6) 0.9999 in N's metric)")
    fig.tight_layout()
    return _save(fig, path)


def point_camera_figures(folder: str | Path, camera, robot, q_traj: np.ndarray, target: np.ndarray,
                         *, tau: float | None = None, samples: int = 300, seed: int = 0) -> tuple[dict, dict]:
    """Both figures of a points camera for a report in ``folder``: image_plane.png and
    measurement_spread.png. Returns ({caption: file name}, numbers for the report: the sampled
    steps, predicted and sampled stds (m, rad), samples and failures, the visible steps)."""
    folder = Path(folder)
    track = image_track(camera, robot, q_traj, target)
    K = camera.intrinsics
    image_plane(folder / "image_plane.png", track["pixels"], K.width, K.height, float(camera.margin_px),
                track["visible"], tau=tau)
    figs = {"The marker's points in the image along the chosen trajectory, with the border and margin":
            "image_plane.png"}
    numbers: dict = {"visible_steps": int(track["visible"][1:].sum()), "steps": int(len(track["visible"]) - 1)}
    try:
        spread = pose_spread(camera, robot, q_traj, target, samples=samples, seed=seed)
    except ValueError as e:
        numbers["spread"] = str(e)
        return figs, numbers
    measurement_spread(folder / "measurement_spread.png", spread, tau=tau)
    figs["Pose measurement spread: predicted N against estimate_pose from noisy pixels"] = "measurement_spread.png"
    numbers["spread"] = {"steps": spread["steps"], "predicted_std": spread["predicted_std"],
                         "sampled_std": spread["sampled_std"], "std_standard_error": spread["std_se"],
                         "robust_std": spread["robust_std"], "sampled_mean": spread["sampled_mean"],
                         "outliers": spread["outliers"], "samples": spread["samples"], "failures": spread["failures"]}
    return figs, numbers


# --------------------------------------------------------------------------------------
# The probability map over targets (docs/method.md s.17)

MAP_CMAP = "viridis"
MAX_MAP_SLICES = 12


def _cell_edges(c: np.ndarray) -> np.ndarray:
    """Edges of the cells centred on the sorted coordinates c (one point: a cell 1 mm wide)."""
    c = np.asarray(c, dtype=float)
    if c.size == 1:
        return np.array([c[0] - 0.5e-3, c[0] + 0.5e-3])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])


def _map_norm(P: np.ndarray, reach: np.ndarray, scale: float = 1.0):
    """The colour scale of a map: the reachable targets' range (a flat map would be one colour
    on 0..1), at least 0.01 wide; ``scale`` = 100 gives it in %."""
    vals = P[reach]
    if vals.size == 0:
        return matplotlib.colors.Normalize(0.0, scale)
    lo, hi = float(vals.min()), float(vals.max())
    if hi - lo < 0.01:
        mid = 0.5 * (lo + hi)
        lo, hi = max(0.0, mid - 0.005), min(1.0, mid + 0.005)
        lo, hi = (hi - 0.01, hi) if hi - lo < 0.01 and hi == 1.0 else (lo, lo + 0.01) if hi - lo < 0.01 else (lo, hi)
    return matplotlib.colors.Normalize(scale * lo, scale * hi)


def map_slices(path: str | Path, axes: Sequence[np.ndarray], probabilities: np.ndarray, best: int,
               *, reachable: np.ndarray | None = None, slice_axis: int | None = None) -> Path:
    """Heat maps of the predicted success probability over a grid of targets, one panel per
    slice. axes: the grid's x, y, z coordinates (m); probabilities (nx, ny, nz); best: the flat
    (C-order) index of the best target, starred; reachable (nx, ny, nz) bool, unreachable cells
    grey and crossed. slice_axis: the axis held fixed in each panel (default: z, or the axis
    with one point when there is one). At most MAX_MAP_SLICES panels, evenly spaced."""
    P = np.asarray(probabilities, dtype=float)
    shape = P.shape
    reach = np.ones(shape, dtype=bool) if reachable is None else np.asarray(reachable, dtype=bool)
    if slice_axis is None:
        ones = [i for i in range(3) if shape[i] == 1]
        slice_axis = ones[-1] if ones else 2
    a, b = [i for i in range(3) if i != slice_axis]
    n = shape[slice_axis]
    picks = np.unique(np.round(np.linspace(0, n - 1, min(n, MAX_MAP_SLICES))).astype(int))
    best_idx = np.unravel_index(best, shape) if best >= 0 else None
    cols = min(len(picks), 4)
    rows = int(np.ceil(len(picks) / cols))
    fig, axs = subplots(rows, cols, figsize=(3.6 * cols + 1.2, 3.3 * rows + 0.6), squeeze=False)
    cmap = matplotlib.colormaps[MAP_CMAP].with_extremes(bad="#cccccc")
    norm = _map_norm(P, reach, 100.0)    # in %, as the cells are written
    annotate = shape[a] * shape[b] <= 100
    ea, eb = _cell_edges(axes[a]) * MM, _cell_edges(axes[b]) * MM
    for p_i, s in enumerate(picks):
        ax = axs[p_i // cols][p_i % cols]
        sl = [slice(None)] * 3
        sl[slice_axis] = s
        Z = np.ma.masked_where(~reach[tuple(sl)], 100 * P[tuple(sl)])   # (n_a, n_b), %
        ax.pcolormesh(ea, eb, Z.T, cmap=cmap, norm=norm, shading="flat")
        if annotate:
            hidden = np.ma.getmaskarray(Z)
            for i in range(shape[a]):
                for j in range(shape[b]):
                    if not hidden[i, j]:
                        v = float(Z[i, j])
                        ax.text(axes[a][i] * MM, axes[b][j] * MM, f"{v:.1f}", ha="center", va="center",
                                fontsize=6.5, color="white" if norm(v) < 0.55 else "black")
        ua = np.argwhere(~reach[tuple(sl)])
        if ua.size:
            ax.plot(np.asarray(axes[a])[ua[:, 0]] * MM, np.asarray(axes[b])[ua[:, 1]] * MM, "x", color="#777777",
                    ms=4, lw=0)
        if best_idx is not None and best_idx[slice_axis] == s:
            ax.plot(axes[a][best_idx[a]] * MM, axes[b][best_idx[b]] * MM, "*", color="#d62728", ms=14,
                    markeredgecolor="white", label="best target")
            ax.legend(loc="upper right", fontsize=8)
        ax.set_title(f"{AXES[slice_axis]} = {axes[slice_axis][s] * MM:.1f} mm", fontsize=10)
        ax.set_xlabel(f"{AXES[a]} (mm)")
        if p_i % cols == 0:
            ax.set_ylabel(f"{AXES[b]} (mm)")
        ax.set_aspect("equal", adjustable="box")
    for p_i in range(len(picks), rows * cols):
        axs[p_i // cols][p_i % cols].axis("off")
    sm = matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=axs.ravel().tolist(), shrink=0.85, label="predicted success (%)")
    title = "Probability map: the best of the planned trajectories to each target, in % (grey x: unreachable)"
    if n > len(picks):
        title += f" ({len(picks)} of {n} slices)"
    fig.suptitle(title, fontsize=11)
    return _save(fig, path)


def map_3d(path: str | Path, positions: np.ndarray, probabilities: np.ndarray, best: int,
           reachable: np.ndarray | None = None, *, start: np.ndarray | None = None) -> Path:
    """The targets in 3-D (positions (K, 3), m), coloured by predicted success probability;
    unreachable targets grey crosses, the best a red star, the tool's start position (3,) a
    black square."""
    X = np.asarray(positions, dtype=float) * MM
    P = np.asarray(probabilities, dtype=float)
    reach = np.ones(P.shape, dtype=bool) if reachable is None else np.asarray(reachable, dtype=bool)
    fig = new_figure(figsize=(7.5, 6.2))
    ax = fig.add_subplot(projection="3d")
    norm = _map_norm(P, reach, 100.0)
    sc = ax.scatter(X[reach, 0], X[reach, 1], X[reach, 2], c=100 * P[reach], cmap=MAP_CMAP, norm=norm, s=28,
                    depthshade=False)
    if (~reach).any():
        ax.scatter(X[~reach, 0], X[~reach, 1], X[~reach, 2], marker="x", color="#999999", s=18,
                   label=f"unreachable ({int((~reach).sum())})")
    pts = [X]
    if best >= 0:
        ax.scatter(*X[best], marker="*", color="#d62728", s=260, edgecolor="white",
                   label=f"best target: {100 * P[best]:.2f} %")
    if start is not None:
        s0 = np.asarray(start, dtype=float) * MM
        ax.scatter(*s0, marker="s", color="black", s=40, label="tool at the start")
        pts.append(s0[None])
    _set_equal_3d(ax, np.vstack(pts))
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    fig.colorbar(sc, ax=ax, shrink=0.7, pad=0.1, label="predicted success (%)")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(f"Probability map: {P.size} targets, {int(reach.sum())} reachable")
    return _save(fig, path)
# The optimisation (docs/method.md s.16)


def _plain_log_y(ax) -> None:
    """A log y axis labelled in plain numbers (0.3, 0.5, 1, 2, 3, ...), not as powers of ten
    (3x10^0): major ticks at 1, 2, 3 and 5 times each power of ten, the minor ones unlabelled."""
    ax.set_yscale("log")
    ax.yaxis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 3.0, 5.0), numticks=12))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.6g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())


def optimized(path: str | Path, runs: Sequence[dict], box_center: np.ndarray, box_half_width: np.ndarray,
              *, k: float = 3.0, title: str = "The optimised trajectory beside the best RRT candidate") -> Path:
    """The optimised trajectory beside the plan's best candidate: their tool paths (3-D), their
    k-sigma spread along each axis over time, and their final k-sigma ellipses in the x-y and x-z
    planes against the box. ``runs``: one dict per trajectory with "label", "ee_mean" (n, 3) m,
    "ee_cov" (n, 3, 3) m^2, "tau" s and "probability"; drawn in order, the first in blue."""
    if len(runs) == 0:
        raise ValueError("runs: expected at least one trajectory, got none")
    colors = [PLAN_COLOR, PBVS_COLOR, "#ff7f0e", "#9467bd"]
    center, half = np.asarray(box_center, float), np.asarray(box_half_width, float) * MM
    fig = new_figure(figsize=(13, 9.5))
    ax3 = fig.add_subplot(2, 2, 1, projection="3d")
    axt = fig.add_subplot(2, 2, 2)
    planes = [fig.add_subplot(2, 2, 3), fig.add_subplot(2, 2, 4)]
    pts, ext = [], float(half.max()) * 1.2
    for i, r in enumerate(runs):
        c = colors[i % len(colors)]
        mean, cov = np.asarray(r["ee_mean"], float), np.asarray(r["ee_cov"], float)
        label = f"{r['label']}: P = {100 * r['probability']:.2f} %, {(mean.shape[0] - 1) * r['tau']:.2f} s"
        ax3.plot(*(mean * MM).T, color=c, lw=2.0, label=label)
        pts.append(mean * MM)
        t = np.arange(mean.shape[0]) * r["tau"]
        std = np.sqrt(np.clip(np.einsum("nii->ni", cov), 0, None)) * MM
        for a, ls in zip(range(3), ("-", "--", ":")):
            axt.plot(t, k * std[:, a], color=c, ls=ls, lw=1.5,
                     label=f"{r['label']}, {AXES[a]}")
        fstd = k * std[-1]
        for ax, (a, b) in zip(planes, ((0, 1), (0, 2))):
            m2 = (mean[-1, [a, b]] - center[[a, b]]) * MM
            c2 = cov[-1][np.ix_([a, b], [a, b])] * MM * MM
            _ellipse2d(ax, m2, c2, k, color=c, lw=2.0, label=f"{r['label']} (final {k:g}-sigma)")
            ext = max(ext, float(np.abs(m2).max() + fstd[[a, b]].max()) * 1.15)
    ax3.scatter(*(center * MM), color=BOX_COLOR, marker="*", s=140, label="target", depthshade=False)
    _set_equal_3d(ax3, np.concatenate(pts))
    _few_ticks_3d(ax3, 4)
    for name, setl in (("x", ax3.set_xlabel), ("y", ax3.set_ylabel), ("z", ax3.set_zlabel)):
        setl(f"{name} (mm)")
    ax3.legend(loc="upper left", fontsize=7)
    ax3.set_title("tool paths")
    axt.set_xlabel("t (s)")
    axt.set_ylabel(f"{k:g}-sigma of the tool position (mm)")
    _plain_log_y(axt)
    axt.grid(alpha=0.3)
    axt.legend(fontsize=7, ncol=2)
    axt.set_title("predicted spread along the trajectory")
    for ax, (a, b) in zip(planes, ((0, 1), (0, 2))):
        ax.add_patch(Rectangle((-half[a], -half[b]), 2 * half[a], 2 * half[b], fill=False, color=BOX_COLOR, lw=1.5,
                               label="tolerance box"))
        _plane_axes(ax, a, b, ext)
        ax.legend(loc="upper right", fontsize=7)
    fig.suptitle(title)
    return _save(fig, path)


# Success levels a colour bar of failure probability is labelled with (in %), the high end dense.
_SUCCESS_TICKS = (0.0, 50.0, 80.0, 90.0, 95.0, 97.0, 98.0, 99.0, 99.5, 99.8, 99.9, 99.95, 99.98, 99.99, 99.995,
                  99.998, 99.999)


def _failure_scale(P: np.ndarray) -> tuple[np.ndarray, float, float]:
    """A success probability grid (fractions) as -log10 of the failure probability 1 - P, so that
    the high end, where the candidates and the optimum lie, is spread out (97 % and 99 % are a
    factor 3 apart in failure). Returns (the transformed grid, its low and high end); a failure
    below 1e-6 counts as 1e-6."""
    fail = np.clip(1.0 - np.asarray(P, dtype=float), 1e-6, 1.0)
    Z = -np.log10(fail)
    finite = Z[np.isfinite(Z)]
    if finite.size == 0:
        raise ValueError("probabilities: no finite value to draw")
    lo, hi = float(finite.min()), float(finite.max())
    if hi - lo < 0.05:                       # a flat grid: a narrow band around it
        lo, hi = max(0.0, lo - 0.05), hi + 0.05
    return Z, lo, hi


def _success_ticks(lo: float, hi: float, most: int = 9) -> tuple[list[float], list[str]]:
    """Colour-bar ticks of a -log10(1 - P) scale between lo and hi, at readable success levels
    (in %: 90, 95, 97, 99, 99.5, ...), at most ``most`` of them, with the ends' own values when
    fewer than three levels fall inside."""
    levels = [s for s in _SUCCESS_TICKS if lo - 1e-9 <= -np.log10(max(1.0 - s / 100.0, 1e-6)) <= hi + 1e-9]
    while len(levels) > most:                # every other level, keeping the highest
        keep = levels[::2]
        levels = keep if keep[-1] == levels[-1] else keep + [levels[-1]]
    if len(levels) < 3:
        ends = [100.0 * (1.0 - 10.0 ** -lo), 100.0 * (1.0 - 10.0 ** -hi)]
        levels = sorted(set(levels) | {float(f"{e:.3g}") for e in ends})
    ticks = [-np.log10(max(1.0 - s / 100.0, 1e-6)) for s in levels]
    return ticks, [f"{s:g}" for s in levels]


def gains_contour(path: str | Path, alphas: np.ndarray, betas: np.ndarray, probabilities: np.ndarray,
                  *, chosen: tuple[float, float] | None = None, start: tuple[float, float] | None = None,
                  chosen_probability: float | None = None, start_probability: float | None = None,
                  title: str = "Predicted success over the LQR weights") -> Path:
    """The predicted success probability over a grid of LQR weights (``probabilities``
    (len(betas), len(alphas))), as filled contours over log10 alpha and log10 beta, with the
    start's and the chosen weights marked (their probabilities, when given, in the legend).
    The colours follow the failure probability 1 - P on a log scale, labelled in success %:
    the high end, where 97 % and 99 % lie, is as spread out as the low end. The gains depend on
    alpha / beta only (docs/method.md s.3), so the contours are diagonal lines."""
    A, B = np.meshgrid(np.log10(np.asarray(alphas, float)), np.log10(np.asarray(betas, float)))
    P = np.asarray(probabilities, float)
    if P.shape != A.shape:
        raise ValueError(f"probabilities: expected {A.shape} (len(betas), len(alphas)), got {P.shape}")
    Z, lo, hi = _failure_scale(P)
    fig, ax = subplots(figsize=(7.5, 6))
    levels = np.linspace(lo, hi, 25)
    cs = ax.contourf(A, B, Z, levels=levels, cmap="viridis", extend="neither")
    ticks, labels = _success_ticks(lo, hi)
    ax.contour(A, B, Z, levels=[t for t in ticks if lo < t < hi], colors="k", linewidths=0.5, alpha=0.6)
    bar = fig.colorbar(cs, ax=ax, ticks=ticks)
    bar.ax.set_yticklabels(labels)
    bar.set_label("predicted success (%), log scale of the failure 1 - P")

    def marked(name: str, p: float | None) -> str:
        return name if p is None else f"{name}: {100 * p:.1f} %"

    if start is not None:
        ax.plot(np.log10(start[0]), np.log10(start[1]), "o", mfc="w", mec="k", mew=1.5, ms=10,
                label=marked("start weights", start_probability))
    if chosen is not None:
        ax.plot(np.log10(chosen[0]), np.log10(chosen[1]), "*", color=PBVS_COLOR, mec="w", ms=16,
                label=marked("optimised weights", chosen_probability))
    ax.set_xlabel("log10 alpha (state weight)")
    ax.set_ylabel("log10 beta (input weight)")
    if start is not None or chosen is not None:
        ax.legend(loc="lower right", fontsize=8, framealpha=0.9)
    ax.set_title(title)
    return _save(fig, path)


def write_plotlyjs(folder: str | Path, *, name: str = "plotly.min.js") -> Path:
    """plotly.js (from the plotly Python package) written into ``folder``, for pages that must
    work offline; an existing file of the same size is kept."""
    from plotly.offline import get_plotlyjs

    js = get_plotlyjs()
    path = Path(folder) / name
    if os.path.islink(path) or not (path.is_file() and path.stat().st_size == len(js.encode("utf-8"))):
        files.write_atomic(path, js)
    return path


# plotly's 3-D scene: each axis's range maps onto +-aspectratio / 2 of the scene's own units, the
# camera's center and eye are in those units, the default eye at (1.25, 1.25, 1.25), and the
# perspective's vertical field of view is 45 degrees: at a distance d the view is
# 2 d tan(22.5 deg) units high.
_PLOTLY_EYE = np.array([1.25, 1.25, 1.25])
_PLOTLY_VIEW_PER_DISTANCE = 2.0 * np.tan(np.pi / 8)
_PLOTLY_MIN_DISTANCE = 0.25     # above plotly's zoom limit (0.1) and near clip plane (0.01)


def zoomed_scene(points_mm: np.ndarray, focus_mm: np.ndarray, view_mm: float) -> dict:
    """A plotly 3-D scene (layout.scene) that opens on ``focus_mm`` (3,) with ``view_mm`` of the
    scene from the bottom of the view to its top (at the focus), axes in mm to the same scale, and every point of
    ``points_mm`` (N, 3) inside the axis ranges, so that scrolling out shows all of them (plotly
    clips what lies outside the ranges). The scene box's units are stretched (aspect ratios
    above 1) where the view is so small that the camera would else sit closer than plotly's
    zoom limit."""
    pts = np.asarray(points_mm, dtype=float).reshape(-1, 3)
    focus = np.asarray(focus_mm, dtype=float).reshape(3)
    pts = np.vstack([pts[np.isfinite(pts).all(axis=1)], focus])
    if not (np.isfinite(view_mm) and view_mm > 0):
        raise ValueError(f"view_mm: expected a positive size, got {view_mm!r}")
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.03 * max(float((hi - lo).max()), view_mm)
    lo, hi = lo - pad, hi + pad
    rng = hi - lo
    # The camera's distance for view_mm high, with the longest range spanning `stretch` units.
    base = view_mm / _PLOTLY_VIEW_PER_DISTANCE / float(rng.max())
    stretch = max(1.0, _PLOTLY_MIN_DISTANCE / base)
    aspect = stretch * rng / rng.max()
    center = (focus - 0.5 * (lo + hi)) / rng * aspect
    eye = center + _PLOTLY_EYE / np.linalg.norm(_PLOTLY_EYE) * base * stretch
    xyz = "xyz"
    scene = {f"{c}axis": dict(range=[float(lo[i]), float(hi[i])], title=f"{c} (mm)", autorange=False)
             for i, c in enumerate(xyz)}
    scene.update(aspectmode="manual", aspectratio={c: float(aspect[i]) for i, c in enumerate(xyz)},
                 camera=dict(center={c: float(center[i]) for i, c in enumerate(xyz)},
                             eye={c: float(eye[i]) for i, c in enumerate(xyz)}, up=dict(x=0, y=0, z=1)))
    return scene


def scene_view(scene: dict) -> tuple[np.ndarray, float]:
    """What a plotly scene opens on: (the point the camera looks at, mm; how many mm of the scene
    the view is high there), from its axis ranges, aspect ratios and camera (the inverse of
    :func:`zoomed_scene`, for checks)."""
    lo = np.array([scene[f"{c}axis"]["range"][0] for c in "xyz"], dtype=float)
    hi = np.array([scene[f"{c}axis"]["range"][1] for c in "xyz"], dtype=float)
    aspect = np.array([scene["aspectratio"][c] for c in "xyz"], dtype=float)
    center = np.array([scene["camera"]["center"][c] for c in "xyz"], dtype=float)
    eye = np.array([scene["camera"]["eye"][c] for c in "xyz"], dtype=float)
    rng = hi - lo
    focus = 0.5 * (lo + hi) + center / aspect * rng
    mm_per_unit = float(rng.max() / aspect.max())
    return focus, float(np.linalg.norm(eye - center)) * _PLOTLY_VIEW_PER_DISTANCE * mm_per_unit


def view3d_figure(paths: Sequence[np.ndarray], probabilities: Sequence[float], best: int, ee_mean: np.ndarray,
                  ee_cov: np.ndarray, box_center: np.ndarray, box_half_width: np.ndarray, *, k: float = 3.0,
                  count: int = 40, optimized_path: np.ndarray | None = None, view_mm: float | None = None):
    """The plotly figure of :func:`view3d_html`. It opens zoomed on the capture (the box centre,
    ``view_mm`` high; default 8 box half widths, at least 4 k-sigma of the final spread and
    10 mm) so that the box and the end of the tube can be seen; the paths are in the axis
    ranges, so scrolling out shows them whole. The tube has an ellipsoid at ``count`` steps
    spread over the path and at up to ``count`` more inside the opening view."""
    import plotly.graph_objects as go

    probabilities = np.asarray(probabilities, float)
    traces = []
    everything = []
    for i, p in enumerate(paths):
        p = np.asarray(p, float) * MM
        everything.append(p)
        if i == best:
            continue
        traces.append(go.Scatter3d(x=p[:, 0], y=p[:, 1], z=p[:, 2], mode="lines",
                                   line=dict(color="rgba(31,119,180,0.45)", width=2),
                                   name=f"candidate {i}: {100 * probabilities[i]:.2f} %",
                                   legendgroup="candidates", showlegend=i == (0 if best != 0 else 1)))
    mean = np.asarray(ee_mean, float) * MM
    everything.append(mean)
    traces.append(go.Scatter3d(x=mean[:, 0], y=mean[:, 1], z=mean[:, 2], mode="lines",
                               line=dict(color=PBVS_COLOR, width=6),
                               name=f"chosen: candidate {best}, {100 * probabilities[best]:.2f} %"))
    if optimized_path is not None:
        o = np.asarray(optimized_path, float) * MM
        everything.append(o)
        traces.append(go.Scatter3d(x=o[:, 0], y=o[:, 1], z=o[:, 2], mode="lines",
                                   line=dict(color="#ff7f0e", width=5, dash="dash"), name="optimised"))
    cov = np.asarray(ee_cov, float) * MM * MM
    center_mm = np.asarray(box_center, float) * MM
    half_mm = np.asarray(box_half_width, float) * MM
    if view_mm is None:
        final_std = float(np.sqrt(max(np.linalg.eigvalsh(0.5 * (cov[-1] + cov[-1].T)).max(), 0.0)))
        view_mm = max(8.0 * float(half_mm.max()), 4.0 * k * final_std, 10.0)
    idx = np.linspace(0, len(mean) - 1, max(2, count)).round().astype(int)
    near = np.flatnonzero(np.abs(mean - center_mm).max(axis=1) <= 0.5 * view_mm)
    if near.size:
        idx = np.concatenate([idx, near[np.linspace(0, near.size - 1, min(count, near.size)).round().astype(int)]])
    for n, j in enumerate(np.unique(idx)):
        X, Y, Z = _ellipsoid_mesh(mean[j], cov[j], k, 1.0, n=14)
        everything.append(np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1))
        traces.append(go.Surface(x=X, y=Y, z=Z, opacity=0.35, showscale=False,
                                 colorscale=[[0, PLAN_COLOR], [1, PLAN_COLOR]], name=f"{k:g}-sigma tube",
                                 legendgroup="tube", showlegend=n == 0, hoverinfo="skip"))
    lo, hi = center_mm - half_mm, center_mm + half_mm
    xs, ys, zs = [], [], []
    for a, b in _box_edges(lo, hi):
        xs += [a[0], b[0], None]
        ys += [a[1], b[1], None]
        zs += [a[2], b[2], None]
    everything.append(np.stack([lo, hi]))
    traces.append(go.Scatter3d(x=xs, y=ys, z=zs, mode="lines", line=dict(color=BOX_COLOR, width=4),
                               name="tolerance box"))
    fig = go.Figure(traces)
    fig.update_layout(scene=zoomed_scene(np.concatenate(everything), center_mm, view_mm),
                      height=650, margin=dict(l=0, r=0, t=50, b=0), legend=dict(x=0, y=1),
                      title=dict(text=f"The capture: the tolerance box and the chosen path's {k:g}-sigma tube, "
                                      f"(the view {view_mm:.0f} mm high)<br><sub>scroll out for the whole candidate "
                                      "paths; drag to turn</sub>", font=dict(size=14)))
    return fig


def view3d_html(paths: Sequence[np.ndarray], probabilities: Sequence[float], best: int, ee_mean: np.ndarray,
                ee_cov: np.ndarray, box_center: np.ndarray, box_half_width: np.ndarray, *, k: float = 3.0,
                count: int = 40, optimized_path: np.ndarray | None = None, div_id: str = "view3d",
                view_mm: float | None = None) -> str:
    """An interactive 3-D view (a plotly <div>, without plotly.js itself): the candidate tool
    paths (each (n_i, 3), m), the chosen path's k-sigma tube (the ellipsoids of ``ee_cov``
    (n, 3, 3) along ``ee_mean`` (n, 3), true scale) and the tolerance box; ``optimized_path``
    (n', 3), the optimised trajectory's tool path. Axes in mm. It opens zoomed on the capture
    (:func:`view3d_figure`)."""
    import plotly.io as pio

    fig = view3d_figure(paths, probabilities, best, ee_mean, ee_cov, box_center, box_half_width, k=k, count=count,
                        optimized_path=optimized_path, view_mm=view_mm)
    return pio.to_html(fig, include_plotlyjs=False, full_html=False, div_id=div_id)


def map_view3d_html(positions: np.ndarray, probabilities: np.ndarray, best: int, reachable: np.ndarray,
                    *, best_path: np.ndarray | None = None, start: np.ndarray | None = None,
                    div_id: str = "mapview3d") -> str:
    """The probability map as an interactive 3-D view (a plotly <div>, without plotly.js): the
    targets (positions (K, 3), m) coloured by predicted success, the unreachable grey, the best
    starred, and the tool path of its trajectory (best_path (n, 3), m). Axes in mm."""
    import plotly.graph_objects as go
    import plotly.io as pio

    X = np.asarray(positions, dtype=float) * MM
    P = np.asarray(probabilities, dtype=float)
    reach = np.asarray(reachable, dtype=bool)
    norm = _map_norm(P, reach, 100.0)
    idx = np.flatnonzero(reach)
    traces = [go.Scatter3d(x=X[reach, 0], y=X[reach, 1], z=X[reach, 2], mode="markers",
                           marker=dict(size=5, color=100 * P[reach], colorscale="Viridis", cmin=norm.vmin,
                                       cmax=norm.vmax, colorbar=dict(title="success (%)")),
                           text=[f"target {k}: {100 * P[k]:.2f} %" for k in idx], hoverinfo="text",
                           name="reachable targets")]
    if (~reach).any():
        traces.append(go.Scatter3d(x=X[~reach, 0], y=X[~reach, 1], z=X[~reach, 2], mode="markers",
                                   marker=dict(size=3, color="#999999", symbol="x"), name="unreachable",
                                   text=[f"target {k}: unreachable" for k in np.flatnonzero(~reach)],
                                   hoverinfo="text"))
    if best >= 0:
        traces.append(go.Scatter3d(x=[X[best, 0]], y=[X[best, 1]], z=[X[best, 2]], mode="markers",
                                   marker=dict(size=10, color=PBVS_COLOR, symbol="diamond"),
                                   name=f"best target {best}: {100 * P[best]:.2f} %"))
    if best_path is not None:
        b = np.asarray(best_path, dtype=float) * MM
        traces.append(go.Scatter3d(x=b[:, 0], y=b[:, 1], z=b[:, 2], mode="lines", line=dict(color=PBVS_COLOR, width=5),
                                   name="its tool path"))
    if start is not None:
        s0 = np.asarray(start, dtype=float) * MM
        traces.append(go.Scatter3d(x=[s0[0]], y=[s0[1]], z=[s0[2]], mode="markers",
                                   marker=dict(size=6, color="black", symbol="square"), name="tool at the start"))
    fig = go.Figure(traces)
    fig.update_layout(scene=dict(xaxis_title="x (mm)", yaxis_title="y (mm)", zaxis_title="z (mm)", aspectmode="data"),
                      height=650, margin=dict(l=0, r=0, t=30, b=0), legend=dict(x=0, y=1),
                      title="Probability map: predicted success per target (drag to turn, scroll to zoom)")
    return pio.to_html(fig, include_plotlyjs=False, full_html=False, div_id=div_id)


def replan_switches(path: str | Path, switch_steps: Sequence[Sequence[int]], tau: float, steps: int,
                    rates: dict[str, tuple[float, tuple[float, float]]], *, predicted: float | None = None) -> Path:
    """The re-planning controller's Monte Carlo (docs/method.md s.18): left, when the runs switched
    to a re-planned trajectory (a histogram over the capture's time, s; ``steps`` its periods at
    the start); right, the simulated success rates with their 95 % intervals (``rates``: label ->
    (rate, (lo, hi))), and the first plan's prediction."""
    fig, (a, b) = subplots(1, 2, figsize=(11.0, 4.2), gridspec_kw={"width_ratios": [1.6, 1.0]})
    times = np.array([t * tau for run in switch_steps for t in run], dtype=float)
    runs = len(switch_steps)
    switched = sum(1 for run in switch_steps if run)
    edges = (np.arange(max(steps, 1) + 2) - 0.5) * tau    # one bin per control period
    if times.size:
        a.hist(times, bins=edges, color=PLAN_COLOR)
    else:
        a.text(0.5, 0.5, "no run switched", ha="center", va="center", transform=a.transAxes, color="#555555")
    a.set_xlim(0.0, max(steps, 1) * tau)
    a.set_xlabel("time of the switch (s)")
    a.set_ylabel("switches")
    a.set_title(f"{int(times.size)} switches in {switched} of {runs} runs")
    a.yaxis.set_major_locator(MaxNLocator(integer=True))
    labels = list(rates)
    vals = np.array([100 * rates[k][0] for k in labels])
    lo = np.array([100 * rates[k][1][0] for k in labels])
    hi = np.array([100 * rates[k][1][1] for k in labels])
    x = np.arange(len(labels))
    # Bars from 0 on a 0-100 % axis (their heights compare), each rate written on its bar.
    b.bar(x, vals, color=[PLAN_COLOR, PBVS_COLOR][: len(labels)] if len(labels) <= 2 else PLAN_COLOR, width=0.6)
    b.errorbar(x, vals, yerr=[vals - lo, hi - vals], fmt="none", ecolor="k", capsize=6, label="95 % interval")
    for xi, v, h_ in zip(x, vals, hi):
        inside = v >= 12.0                   # half way up the bar, else above its interval
        b.text(xi, v / 2 if inside else h_ + 2.0, f"{v:.1f} %", ha="center", va="center" if inside else "bottom",
               fontsize=10, color="white" if inside else "black", fontweight="bold")
    if predicted is not None:
        b.axhline(100 * predicted, color="k", ls="--", lw=1, label=f"first plan, predicted {100 * predicted:.1f} %")
    b.set_xticks(x, labels)
    b.set_ylim(0.0, 100.0)
    b.set_ylabel("simulated success (%)")
    b.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), fontsize=8, ncol=2, frameon=False)
    b.set_title("the same simulated arms, run by run")
    fig.suptitle("Re-planning online: when it switched, and what it gave", fontsize=11)
    fig.tight_layout()
    return _save(fig, path)


# --------------------------------------------------------------------------------------
# The experiment on the physics arm (vsplan.experiment)


def calibration_camera(path: str | Path, distance: np.ndarray, angle: np.ndarray, measured_std: np.ndarray,
                       position_std, rotation_std,
                       *, title: str = "Camera noise: spread of the AprilTag pose at static poses vs the calibrated "
                                    "paper model") -> Path:
    """The camera calibration of the experiment: at each static pose (``distance`` (K,) m to the
    tag, viewing ``angle`` (K,) rad off the optical axis) the measured std of each pose6
    component (``measured_std`` (K, 6), m and rad) against the fitted model, each term against
    the variable it depends on: the position terms against the distance
    (``position_std(d)`` -> (len(d), 3), m), the rotation terms against the viewing angle
    (``rotation_std(phi)`` -> (len(phi), 3), rad), drawn as curves over the range measured."""
    d = np.asarray(distance, dtype=float).ravel()
    phi = np.asarray(angle, dtype=float).ravel()
    sd = np.asarray(measured_std, dtype=float)
    if d.size == 0 or phi.shape != d.shape or sd.shape != (d.size, 6):
        raise ValueError(f"distance, angle, measured_std: expected (K,), (K,) and (K, 6) for K >= 1 poses, got "
                         f"{d.shape}, {phi.shape} and {sd.shape}")
    fig, axes = subplots(2, 3, figsize=(12, 6.8))
    names = ["x", "y", "z", "rx", "ry", "rz"]
    d_grid = np.linspace(d.min(), d.max(), 100) if np.ptp(d) > 0 else d[:1]
    p_grid = np.linspace(phi.min(), phi.max(), 100) if np.ptp(phi) > 0 else phi[:1]
    pos = np.asarray(position_std(d_grid), dtype=float).reshape(len(d_grid), 3)
    rot = np.asarray(rotation_std(p_grid), dtype=float).reshape(len(p_grid), 3)
    for i, ax in enumerate(axes.flat):
        if i < 3:
            x, xs, fit, scale, unit = d * 1e3, d_grid * 1e3, pos[:, i], MM, "mm"
            ax.set_xlabel("viewing distance (mm)")
        else:
            x, xs, fit, scale, unit = phi * DEG, p_grid * DEG, rot[:, i - 3], DEG, "deg"
            ax.set_xlabel("viewing angle off the optical axis (deg)")
        ax.plot(x, sd[:, i] * scale, "o", color=PLAN_COLOR, label="measured std at a pose")
        ax.plot(xs, fit * scale, "-" if len(xs) > 1 else "s", color="#ff7f0e", label="fitted model")
        ax.set_title(names[i])
        ax.set_ylabel(f"std ({unit})")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return _save(fig, path)


def calibration_joints(path: str | Path, std_rad: np.ndarray, ci_rad: np.ndarray, periods: int) -> Path:
    """The joint calibration of the experiment: the per-period std of each joint's motion noise
    (``std_rad`` (dof,)) with its 95 % interval (``ci_rad`` (dof, 2)), in degrees."""
    std = np.degrees(np.asarray(std_rad, dtype=float).ravel())
    ci = np.degrees(np.asarray(ci_rad, dtype=float)).reshape(std.size, 2)
    fig, ax = subplots(figsize=(7, 4))
    x = np.arange(std.size) + 1
    ax.bar(x, std, color=PLAN_COLOR, alpha=0.7, label="calibrated std per period")
    ax.errorbar(x, std, yerr=[std - ci[:, 0], ci[:, 1] - std], fmt="none", color="k", capsize=4, label="95 % interval")
    ax.set_xticks(x)
    ax.set_xlabel("joint")
    ax.set_ylabel("deg per period")
    ax.set_title(f"Joint motion noise from {periods} periods of commanded motion")
    ax.legend()
    fig.tight_layout()
    return _save(fig, path)


def camera_frames(path: str | Path, frames: Sequence[tuple], *, names: Sequence[str] = ("start", "half way",
                                                                                      "capture pose")) -> Path:
    """The eye-in-hand camera's images (``frames``: (grey image (h, w), detection or None) each;
    a detection has ``corners`` (4, 2) px, ``id`` and ``cTo`` (4, 4)), side by side, the
    detected tag outlined, its first corner marked, each titled with its name and the tag's
    distance (a title above the image, not clipped)."""
    if len(frames) == 0:
        raise ValueError("frames: expected at least one camera image, got none")
    fig, axes = subplots(1, len(frames), figsize=(4.2 * len(frames), 3.9), squeeze=False)
    for i, (ax, (img, det)) in enumerate(zip(axes[0], frames)):
        name = names[i] if i < len(names) else f"image {i + 1}"
        ax.imshow(img, cmap="gray", vmin=0, vmax=255)
        if det is not None:
            c = np.asarray(det.corners)
            cc = np.vstack([c, c[:1]])
            ax.plot(cc[:, 0], cc[:, 1], "-", color=BOX_COLOR, lw=1.5)
            ax.plot(c[0, 0], c[0, 1], "o", color=PBVS_COLOR, ms=4)
            z = np.asarray(det.cTo)[2, 3]
            ax.set_title(f"{name}: tag {det.id} at {z * MM:.0f} mm", fontsize=10)
        else:
            ax.set_title(f"{name}: no tag detected", fontsize=10)
        ax.set_axis_off()
    fig.tight_layout()
    return _save(fig, path)


# --------------------------------------------------------------------------------------
# The orientation tolerance (docs/method.md s.11)

DEG = 180.0 / np.pi
ROT_AXES = ("rx", "ry", "rz")


def _zoom_start(mean_deg: np.ndarray, std_deg: np.ndarray, half_deg: np.ndarray, k: float) -> int:
    """The first step of the end of a run shown zoomed: from there on every axis's k-sigma band
    stays within 3 times its final scale (the limit, or the final band where that is wider), and
    at least the last twentieth of the steps (two at the least)."""
    n = mean_deg.shape[0]
    reach = np.abs(mean_deg) + k * std_deg                         # (n, 3)
    scale = np.maximum(half_deg, reach[-1])
    inside = (reach <= 3.0 * scale).all(axis=1)
    outside = np.flatnonzero(~inside)
    start = int(outside[-1]) + 1 if outside.size else 0
    return int(min(start, n - max(2, int(np.ceil(n / 20)))))


def orientation_bands(path: str | Path, t: np.ndarray, pose_mean: np.ndarray, pose_cov: np.ndarray,
                      half_angle: np.ndarray, *, k: float = 3.0, color: str = PLAN_COLOR,
                      title: str = "Rotation error: predicted 3-sigma band against the angle limits") -> Path:
    """Per axis of the box's frame, the predicted rotation error (``pose_mean`` (n, 6), its last
    three columns, rad) and its k-sigma band (``pose_cov`` (n, 6, 6)) over time ``t`` (n,) s, in
    degrees, against the limits +-``half_angle`` (3,) rad. Left, the whole run (the transient of
    the motion sets the scale); right, the end of the run zoomed to the limits' scale (the steps
    from :func:`_zoom_start` on, shaded on the left), where the error decides the capture."""
    t = np.asarray(t, dtype=float)
    mean = np.asarray(pose_mean, dtype=float)
    cov = np.asarray(pose_cov, dtype=float)
    n = t.size
    if mean.shape != (n, 6) or cov.shape != (n, 6, 6):
        raise ValueError(f"pose_mean, pose_cov: expected ({n}, 6) and ({n}, 6, 6) for {n} times, got "
                         f"{mean.shape} and {cov.shape}")
    if n < 2:
        raise ValueError(f"t: expected at least 2 times, got {n}")
    half = np.asarray(half_angle, dtype=float).reshape(3)
    std = np.sqrt(np.clip(np.einsum("nii->ni", cov)[:, 3:], 0.0, None)) * DEG
    m_all = mean[:, 3:] * DEG
    s0 = _zoom_start(m_all, std, half * DEG, k)
    fig, axs = subplots(3, 2, figsize=(11.5, 7.8), sharex="col", gridspec_kw={"width_ratios": [1.25, 1.0]})
    for a in range(3):
        m, h = m_all[:, a], half[a] * DEG
        for ax, sel in ((axs[a, 0], slice(None)), (axs[a, 1], slice(s0, None))):
            ax.fill_between(t[sel], (m - k * std[:, a])[sel], (m + k * std[:, a])[sel], color=color, alpha=0.25,
                            label=f"predicted {k:g}-sigma band")
            ax.plot(t[sel], m[sel], color=color, lw=1.5, label="predicted mean")
            for sgn in (-1, 1):
                ax.axhline(sgn * h, color=BOX_COLOR, lw=1.6, ls="--", label="angle limit" if sgn > 0 else None)
            ax.grid(alpha=0.3)
        axs[a, 0].axvspan(t[s0], t[-1], color="0.85", alpha=0.6, lw=0,
                          label="zoomed on the right" if a == 0 else None)
        axs[a, 0].set_ylabel(f"{ROT_AXES[a]} error (deg)")
        zoom = axs[a, 1]
        lim = 1.12 * max(1.5 * h, float(np.max(np.abs(m[s0:]) + k * std[s0:, a])))
        zoom.set_ylim(-lim, lim)
        zoom.set_xlim(t[s0], t[-1])
        zoom.set_title(f"limit +-{h:.3g} deg", fontsize=9, loc="right")
    axs[-1, 0].set_xlabel("time (s)")
    axs[-1, 1].set_xlabel("time (s)")
    axs[0, 0].set_title("the whole run", fontsize=10)
    axs[0, 1].set_title(f"the end, zoomed (from {t[s0]:.2f} s)", fontsize=10, loc="left")
    handles, labels = axs[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=11)
    fig.align_ylabels(axs[:, 0])
    fig.tight_layout(rect=(0, 0.035, 1, 1))
    return _save(fig, path)


def orientation_marginals(path: str | Path, mean6: np.ndarray, cov6: np.ndarray, half_angle: np.ndarray,
                          *, probability: float | None = None, position_probability: float | None = None,
                          title: str = "Final rotation error: predicted marginals against the angle limits") -> Path:
    """The final rotation error's predicted Gaussian marginal per axis (from ``mean6`` (6,) and
    ``cov6`` (6, 6) of [position; rotation error], rad), in degrees, with the limits shaded, the
    probability inside each limit written beside it; ``probability`` (6-D) and
    ``position_probability`` (3-D) in the title."""
    from scipy.stats import norm

    m = np.asarray(mean6, dtype=float).reshape(6)[3:] * DEG
    s = np.sqrt(np.clip(np.diag(np.asarray(cov6, dtype=float).reshape(6, 6))[3:], 0.0, None)) * DEG
    half = np.asarray(half_angle, dtype=float).reshape(3) * DEG
    fig, axs = subplots(1, 3, figsize=(11, 3.6))
    for a, ax in enumerate(axs):
        sd = max(s[a], 1e-12)
        ext = max(1.3 * half[a], abs(m[a]) + 4 * sd)
        x = np.linspace(-ext, ext, 400)
        ax.plot(x, norm.pdf(x, m[a], sd), color=PLAN_COLOR, lw=1.8, label="predicted")
        ax.axvspan(-half[a], half[a], color=BOX_COLOR, alpha=0.12, label="within the limit")
        for sgn in (-1, 1):
            ax.axvline(sgn * half[a], color=BOX_COLOR, lw=1.5, ls="--")
        inside = norm.cdf(half[a], m[a], sd) - norm.cdf(-half[a], m[a], sd)
        ax.set_title(f"{ROT_AXES[a]}: {100 * inside:.1f} % within +-{half[a]:.3g} deg", fontsize=9)
        ax.set_xlabel(f"{ROT_AXES[a]} error (deg)")
        ax.set_yticks([])
        ax.grid(alpha=0.3)
    axs[0].legend(loc="upper left", fontsize=7)
    sub = []
    if probability is not None:
        sub.append(f"predicted success in 6-D {100 * probability:.1f} %")
    if position_probability is not None:
        sub.append(f"position only {100 * position_probability:.1f} %")
    fig.suptitle(title + (f"\n({', '.join(sub)})" if sub else ""), fontsize=10)
    fig.tight_layout()
    return _save(fig, path)
