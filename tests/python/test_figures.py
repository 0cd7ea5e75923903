"""Figures on synthetic arrays: each writes a readable PNG; the geometry helpers draw what
they claim (ellipsoid surface at k sigma, box edges)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image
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
