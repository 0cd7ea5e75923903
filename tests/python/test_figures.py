"""Figures on synthetic arrays: each writes a readable PNG; the geometry helpers draw what
they claim (ellipsoid surface at k sigma, box edges)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image
import matplotlib.text
import numpy as np
import pytest
from scipy.stats import norm

from vsplan import figures as F

CENTER = np.array([0.2, 0.66, 0.2])
HALF = np.full(3, 0.0025)
# docs/method.md s.6's worked covariance, mm^2 -> m^2.
SIGMA = np.array([[0.9198, 0.0921, 0.5957], [0.0921, 1.2549, 0.1591], [0.5957, 0.1591, 2.7584]]) * 1e-6


def _png(path: Path, min_w: int = 500, min_h: int = 400) -> np.ndarray:
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = matplotlib.image.imread(path)
    h, w = img.shape[:2]
    assert w >= min_w and h >= min_h, (w, h)
    # Not blank: a good part of the pixels differ from white.
    assert (img[..., :3] < 0.9).any(axis=2).mean() > 0.01
    return img


def _paths(n_paths=4, n=40, seed=0):
    rng = np.random.default_rng(seed)
    s = np.linspace(0, 1, n)[:, None]
    start = CENTER + np.array([0.05, -0.2, 0.2])
    paths = [start + (CENTER - start) * s + np.sin(np.pi * s) * rng.normal(0, 0.05, 3) for _ in range(n_paths)]
    covs = [np.array([SIGMA * (0.2 + si) for si in s[:, 0]]) for _ in range(n_paths)]
    return paths, covs, rng.uniform(0.4, 0.9, n_paths)


def test_ellipsoid_mesh_lies_on_the_k_sigma_surface():
    c = np.array([1.0, -2.0, 0.5])
    X, Y, Z = F._ellipsoid_mesh(c, SIGMA, 3.0)
    d = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1) - c
    m2 = np.einsum("ni,ij,nj->n", d, np.linalg.inv(SIGMA), d)
    np.testing.assert_allclose(m2, 9.0, rtol=1e-9)
    # magnified about the centre
    X2, _, _ = F._ellipsoid_mesh(c, SIGMA, 3.0, scale=10.0)
    np.testing.assert_allclose(X2 - c[0], 10.0 * (X - c[0]), rtol=1e-12, atol=1e-15)


def test_box_edges():
    lo, hi = np.array([-1.0, -2.0, -3.0]), np.array([1.0, 2.0, 3.0])
    edges = F._box_edges(lo, hi)
    assert len(edges) == 12
    lengths = sorted(round(float(np.linalg.norm(q - p)), 9) for p, q in edges)
    assert lengths == [2.0] * 4 + [4.0] * 4 + [6.0] * 4


def test_round_down_nice():
    assert [F._round_down_nice(x) for x in (1.0, 1.9, 2.0, 4.99, 5.0, 9.9, 23.0, 730.0)] == \
        [1, 1, 2, 2, 5, 5, 20, 500]


def test_candidates(tmp_path):
    paths, covs, probs = _paths()
    _png(F.candidates(tmp_path / "c.png", paths, probs, int(np.argmax(probs)), covs, CENTER, HALF), 1000)
    with pytest.raises(ValueError, match="probabilities"):
        F.candidates(tmp_path / "x.png", paths, probs[:2], 0)
    with pytest.raises(ValueError, match="at least one"):
        F.candidates(tmp_path / "x.png", [], [], 0)


def test_tube_and_its_checks(tmp_path):
    paths, covs, _ = _paths(1)
    t = np.arange(40) * 0.05
    rng = np.random.default_rng(1)
    traces = paths[0][None] + rng.normal(0, 3e-4, (6, 40, 3))
    _png(F.tube(tmp_path / "t.png", t, paths[0], covs[0], traces, box_half_width=HALF))
    with pytest.raises(ValueError, match="expected \\(40, 3\\)"):
        F.tube(tmp_path / "x.png", t, paths[0][:10], covs[0])


def test_final_spread_truncation_ranking_comparison(tmp_path):
    rng = np.random.default_rng(2)
    pts = rng.multivariate_normal(CENTER, SIGMA, 300)
    _png(F.final_spread(tmp_path / "f.png", CENTER, SIGMA, CENTER, HALF, pts, probability=0.84, simulated=0.83))
    # Truncation steps computed here independently (docs/method.md s.6 with SciPy).
    m, P, steps = CENTER.copy(), SIGMA.copy(), []
    for axis in range(3):
        for side in (1, -1):
            a = np.zeros(3)
            a[axis] = side
            b = side * CENTER[axis] + HALF[axis]
            s = np.sqrt(a @ P @ a)
            al = (b - a @ m) / s
            lam = norm.pdf(al) / norm.cdf(al)
            pa = P @ a
            m, P = m - pa * lam / s, P - np.outer(pa, pa) * (al * lam + lam**2) / s**2
            steps.append((norm.cdf(al), m, P))
    assert abs(np.prod([s[0] for s in steps]) - 0.851) < 1e-3   # docs/method.md s.6's worked check
    _png(F.truncation(tmp_path / "tr.png", CENTER, SIGMA, CENTER, HALF, steps), 1000)
    with pytest.raises(ValueError, match="6 truncation steps"):
        F.truncation(tmp_path / "x.png", CENTER, SIGMA, CENTER, HALF, steps[:5])
    _png(F.ranking(tmp_path / "r.png", [0.6, 0.8, 0.7], 1, other=[0.61, 0.79, 0.72], simulated={1: 0.78}))
    with pytest.raises(ValueError, match="non-empty"):
        F.ranking(tmp_path / "x.png", [], 0)
    pb = rng.multivariate_normal(CENTER, 4 * SIGMA, 300)
    _png(F.comparison(tmp_path / "cmp.png", pts, pb, CENTER, HALF, (CENTER, SIGMA), (CENTER, 4 * SIGMA),
                      rates=(0.84, 0.5)), 1000)


# --------------------------------------------------------------------------------------
# What each figure is to show at a glance (issue 25): checked on the drawn matplotlib objects,
# kept by `drawn` as each figure is saved.


@pytest.fixture
def drawn(monkeypatch):
    """The figures the figures module saves, by file name, each drawn (tick labels and extents set)
    with its renderer as ``test_renderer``."""
    figs = {}
    real = F._save

    def keep(fig, path):
        fig.canvas.draw()                          # the canvas goes when the figure is closed
        fig.test_renderer = fig.canvas.get_renderer()
        figs[Path(path).name] = fig
        return real(fig, path)

    monkeypatch.setattr(F, "_save", keep)
    return figs


def _texts(fig) -> list[str]:
    return [t.get_text() for t in fig.findobj(matplotlib.text.Text) if t.get_text()]


def _crowded_3d_axes(fig) -> list[str]:
    """The axes of the figure's 3-D plots whose tick labels run into each other: the ticks' spacing
    along the drawn axis line (pixels) is less than a label's extent in that direction. (A 3-D
    tick label's own position is not kept after drawing; its size and the axis line are.)"""
    r = fig.test_renderer
    crowded = []
    for n_ax, ax in enumerate(fig.axes):
        if ax.name != "3d":
            continue
        for name, axis in zip("xyz", (ax.xaxis, ax.yaxis, ax.zaxis)):
            x, y = axis.line.get_data()
            ends = ax.transData.transform(np.c_[x, y])
            d = ends[-1] - ends[0]
            length = float(np.hypot(*d))
            lo, hi = sorted(axis.get_view_interval())
            n = sum(lo <= v <= hi for v in axis.get_majorticklocs())
            u = np.abs(d) / max(length, 1e-9)
            sizes = [t.get_window_extent(r) for t in axis.get_ticklabels() if t.get_text()]
            extent = max((b.width * u[0] + b.height * u[1] for b in sizes), default=0.0)
            if n > 1 and length / (n - 1) < 1.05 * extent:
                crowded.append(f"axes {n_ax} {name}: {n} labels, {length / (n - 1):.0f} px apart, {extent:.0f} px wide")
    return crowded


def _gains_grid():
    """A success probability over the weights like the paper's: a logistic in log10(alpha / beta)
    from about 40 % to 99.2 %."""
    alphas, betas = 10.0 ** np.linspace(-2, 6, 19), 10.0 ** np.linspace(-4, 0, 17)
    A, B = np.meshgrid(np.log10(alphas), np.log10(betas))
    P = 0.4 + 0.592 / (1 + np.exp(-2.0 * (A - B - 1.5)))
    return alphas, betas, P


def test_gains_separates_the_high_end_and_its_ticks_are_levels(tmp_path, drawn):
    alphas, betas, P = _gains_grid()
    F.gains_contour(tmp_path / "gains.png", alphas, betas, P, chosen=(1e4, 1e-2), start=(1.0, 1e-2),
                    chosen_probability=0.991, start_probability=0.970, title="on the optimised path")
    fig = drawn["gains.png"]
    ax, bar = fig.axes
    assert ax.get_title() == "on the optimised path"
    labels = [t.get_text() for t in bar.get_yticklabels()]
    assert "97" in labels and "99" in labels and len(labels) <= 9
    # Readable levels: at most 3 decimals, no 37.67-like value between the ones of the scale.
    assert all(len(s.split(".")[-1]) <= 3 if "." in s else True for s in labels)
    assert set(labels) <= {f"{v:g}" for v in F._SUCCESS_TICKS}
    assert "success (%)" in bar.get_ylabel()
    # 97 % and 99.1 % are far apart on the colour scale (they were one colour on a linear one).
    Z, lo, hi = F._failure_scale(np.array([0.97, 0.991]))
    _, glo, ghi = F._failure_scale(P)
    assert (Z[1] - Z[0]) / (ghi - glo) > 0.2
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend == ["start weights: 97.0 %", "optimised weights: 99.1 %"]
    with pytest.raises(ValueError, match="probabilities"):
        F.gains_contour(tmp_path / "x.png", alphas, betas, P[:3])


def test_success_ticks_thin_out_and_fall_back_to_the_ends():
    ticks, labels = F._success_ticks(0.0, 5.0)
    assert len(labels) <= 9 and labels[-1] == "99.999" and labels == sorted(labels, key=float)
    # A nearly flat grid: a narrow band around it, ticked at its ends when no level falls inside.
    _, lo, hi = F._failure_scale(np.array([0.962, 0.966]))
    ticks, labels = F._success_ticks(lo, hi)
    ends = 100 * (1 - 10.0 ** -np.array([lo, hi]))
    assert len(labels) >= 2 and all(ends[0] - 0.05 <= float(s) <= ends[1] + 0.05 for s in labels)
    assert ticks == sorted(ticks) and lo - 0.01 <= ticks[0] and ticks[-1] <= hi + 0.01


def test_orientation_bands_show_the_limits_beside_the_transient(tmp_path, drawn):
    n = 60
    t = np.arange(n) * 0.05
    mean = np.zeros((n, 6))
    s = np.clip(1 - t / t[-1], 0, 1) ** 3                      # a +-12 deg transient settling at 0
    mean[:, 3:] = np.radians(12.0) * s[:, None] * np.array([1.0, -1.0, 0.5])
    std = np.radians(0.02) * (1 + s)
    cov = np.zeros((n, 6, 6))
    cov[:, 3:, 3:] = np.eye(3) * (std**2)[:, None, None]
    half = np.radians([0.05, 0.05, 0.1])
    F.orientation_bands(tmp_path / "orientation_bands.png", t, mean, cov, half)
    fig = drawn["orientation_bands.png"]
    axs = np.array(fig.axes).reshape(3, 2)
    for a in range(3):
        whole, zoom = axs[a]
        h = np.degrees(half[a])
        assert whole.get_xlim()[0] <= t[0] and np.abs(whole.get_ylim()).max() > 5.0   # the transient, on the left
        lo, hi = zoom.get_ylim()
        assert -hi < -h and h < hi < 12 * h                                  # the limits stand apart, on the right
        assert zoom.get_xlim()[1] == pytest.approx(t[-1]) and zoom.get_xlim()[0] > t[0]
    with pytest.raises(ValueError, match="at least 2"):
        F.orientation_bands(tmp_path / "x.png", t[:1], mean[:1], cov[:1], half)


def test_replan_bars_start_at_zero_on_a_0_100_axis(tmp_path, drawn):
    F.replan_switches(tmp_path / "replan.png", [[3], [], [5, 9]], 0.05, 40,
                      {"re-planning": (0.925, (0.80, 0.97)), "fixed plan": (0.30, (0.18, 0.45))}, predicted=0.95)
    bars = drawn["replan.png"].axes[1]
    assert bars.get_ylim() == (0.0, 100.0)
    assert [p.get_y() for p in bars.patches] == [0.0, 0.0]
    assert {"92.5 %", "30.0 %"} <= set(_texts(drawn["replan.png"]))


def test_candidates_tick_labels_do_not_overlap(tmp_path, drawn):
    paths, covs, probs = _paths(8)
    paths[0] = paths[0] + np.linspace(0, 1, 40)[:, None] * np.array([-0.6, 0.2, 0.5])   # a far detour
    F.candidates(tmp_path / "candidates.png", paths, probs, int(np.argmax(probs)), covs, CENTER, HALF)
    assert _crowded_3d_axes(drawn["candidates.png"]) == []


def test_optimized_log_axis_has_plain_labels(tmp_path, drawn):
    paths, covs, _ = _paths(2)
    runs = [{"label": name, "ee_mean": p, "ee_cov": c * 4, "tau": 0.05, "probability": pr}
            for name, p, c, pr in zip(("best RRT candidate 3", "optimised"), paths, covs, (0.968, 0.991))]
    F.optimized(tmp_path / "optimized.png", runs, CENTER, HALF)
    spread = drawn["optimized.png"].axes[1]
    assert spread.get_yscale() == "log"
    labels = [t.get_text() for t in spread.get_yticklabels() + spread.get_yticklabels(minor=True) if t.get_text()]
    assert labels and all("10^" not in s and "times" not in s and "$" not in s for s in labels)
    assert all(float(s) > 0 for s in labels)


def test_map_slices_colour_bar_is_in_percent(tmp_path, drawn):
    axes = [np.array([0.1, 0.2, 0.3]), np.array([0.5, 0.6]), np.array([0.2])]
    P = np.array([[0.95, 0.97], [0.99, 0.93], [0.0, 0.96]])[:, :, None]
    reach = P > 0
    F.map_slices(tmp_path / "map_slices.png", axes, P, best=2, reachable=reach)
    fig = drawn["map_slices.png"]
    bar = fig.axes[-1]
    assert "%" in bar.get_ylabel()
    assert bar.get_ylim() == pytest.approx((93.0, 99.0))
    assert "97.0" in _texts(fig) and "0.97" not in _texts(fig)


def test_runs_on_an_arm_are_called_measured(tmp_path, drawn):
    paths, covs, _ = _paths(1)
    t = np.arange(40) * 0.05
    traces = paths[0][None] + np.random.default_rng(1).normal(0, 3e-4, (3, 40, 3))
    F.tube(tmp_path / "tube.png", t, paths[0], covs[0], traces, box_half_width=HALF, runs_label="measured")
    pts = np.random.default_rng(2).multivariate_normal(CENTER, SIGMA, 50)
    F.final_spread(tmp_path / "final_spread.png", CENTER, SIGMA, CENTER, HALF, pts, probability=0.84, simulated=0.8,
                   runs_label="measured")
    for name in ("tube.png", "final_spread.png"):
        texts = " ".join(_texts(drawn[name]))
        assert "measured" in texts and "simulated" not in texts, name
    assert "measured 80.0 %" in drawn["final_spread.png"]._suptitle.get_text()
    F.tube(tmp_path / "t2.png", t, paths[0], covs[0], traces, box_half_width=HALF)
    assert "simulated runs (3)" in _texts(drawn["t2.png"])


def test_calibration_camera_plots_each_term_against_its_variable(tmp_path, drawn):
    rng = np.random.default_rng(3)
    d = rng.uniform(0.15, 0.45, 10)
    phi = rng.uniform(np.radians(5), np.radians(20), 10)
    k = np.array([0.005, 0.005, 0.008])
    pos = lambda dd: np.asarray(dd)[:, None] * k                       # noqa: E731
    rot = lambda ph: 0.035 * np.asarray(ph)[:, None] ** 2 * np.ones(3)  # noqa: E731
    sd = np.hstack([pos(d), rot(phi)]) * rng.uniform(0.8, 1.2, (10, 6))
    F.calibration_camera(tmp_path / "calibration_camera.png", d, phi, sd, pos, rot)
    axs = np.array(drawn["calibration_camera.png"].axes).reshape(2, 3)
    for ax in axs[0]:
        assert "distance" in ax.get_xlabel()
        pts, fit = ax.get_lines()
        np.testing.assert_allclose(np.sort(pts.get_xdata()), np.sort(d * 1e3))
    for i, ax in enumerate(axs[1]):
        assert "angle" in ax.get_xlabel()
        pts, fit = ax.get_lines()
        np.testing.assert_allclose(np.sort(pts.get_xdata()), np.sort(np.degrees(phi)))
        x = np.radians(fit.get_xdata())
        np.testing.assert_allclose(fit.get_ydata(), np.degrees(rot(x)[:, i]), rtol=1e-12)
    with pytest.raises(ValueError, match="measured_std"):
        F.calibration_camera(tmp_path / "x.png", d, phi, sd[:, :3], pos, rot)


def test_camera_frames_titles_are_inside_the_image(tmp_path, drawn):
    class Det:
        id = 0
        corners = np.array([[100.0, 100.0], [140.0, 100.0], [140.0, 140.0], [100.0, 140.0]])
        cTo = np.eye(4)

    Det.cTo[2, 3] = 0.449
    img = np.zeros((360, 480))
    F.camera_frames(tmp_path / "camera_frames.png", [(img, Det()), (img, None), (img, Det())])
    fig = drawn["camera_frames.png"]
    r = fig.test_renderer
    titles = [ax.title for ax in fig.axes]
    assert [t.get_text() for t in titles] == ["start: tag 0 at 449 mm", "half way: no tag detected",
                                              "capture pose: tag 0 at 449 mm"]
    for t in titles:
        assert t.get_window_extent(r).y1 <= fig.bbox.y1 and t.get_window_extent(r).x0 >= fig.bbox.x0
    img_png = matplotlib.image.imread(tmp_path / "camera_frames.png")
    assert img_png.shape[0] > 300


def test_3d_view_opens_on_the_capture_with_the_paths_in_range():
    pytest.importorskip("plotly")
    paths, covs, probs = _paths(4)
    best = int(np.argmax(probs))
    fig = F.view3d_figure(paths, probs, best, paths[best], covs[best], CENTER, HALF)
    scene = fig.layout.scene.to_plotly_json()
    focus, height = F.scene_view(scene)
    np.testing.assert_allclose(focus, CENTER * 1e3, atol=1e-6)
    assert 4 * HALF.max() * 1e3 <= height <= 0.2 * np.ptp(np.concatenate(paths), axis=0).max() * 1e3
    cam = scene["camera"]
    eye = np.array([cam["eye"][c] for c in "xyz"]) - np.array([cam["center"][c] for c in "xyz"])
    assert np.linalg.norm(eye) >= 0.1                        # not closer than plotly lets the camera be
    for i, c in enumerate("xyz"):                            # everything is in range: scrolling out shows it
        lo, hi = scene[f"{c}axis"]["range"]
        for p in paths:
            assert lo <= p[:, i].min() * 1e3 and p[:, i].max() * 1e3 <= hi
    # An explicit size is kept; a bad one is refused.
    _, h2 = F.scene_view(F.view3d_figure(paths, probs, best, paths[best], covs[best], CENTER, HALF,
                                         view_mm=40.0).layout.scene.to_plotly_json())
    assert h2 == pytest.approx(40.0)
    with pytest.raises(ValueError, match="view_mm"):
        F.zoomed_scene(np.zeros((2, 3)), np.zeros(3), 0.0)


def test_drawing_leaves_the_host_backend_alone(tmp_path):
    """Importing vsplan, its figures, the calibration and the experiment, and drawing, keep the
    backend the host chose (a Jupyter session's): no matplotlib.use, no pyplot (STYLE.md). In a
    fresh interpreter, since this one imported the figures already."""
    import os
    import subprocess
    import sys

    code = f"""
import sys, matplotlib
matplotlib.use("svg")
before = matplotlib.get_backend()
import vsplan, vsplan.figures, vsplan.calibrate, vsplan.experiment
p = vsplan.figures.ranking({str(tmp_path / "r.png")!r}, [0.5, 0.7, 0.6], 1)
assert p.read_bytes()[:8] == b"\\x89PNG\\r\\n\\x1a\\n"
assert matplotlib.get_backend() == before, (before, matplotlib.get_backend())
assert "matplotlib.pyplot" not in sys.modules
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=os.environ.copy(),
                       timeout=120)
    assert r.returncode == 0, r.stderr


def test_import_vsplan_loads_no_matplotlib():
    import os
    import subprocess
    import sys

    code = "import sys, vsplan; assert 'matplotlib' not in sys.modules, 'matplotlib loaded by import vsplan'"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=os.environ.copy(),
                       timeout=120)
    assert r.returncode == 0, r.stderr
