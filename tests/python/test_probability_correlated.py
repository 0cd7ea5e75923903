"""The exact box probability (docs/method.md s.6) on strongly correlated and nearly singular 3-D
covariances like a tool's final spread (one dominant direction, correlations up to 0.9999,
eigenvalues down to 1e-6 of the largest), centred and offset in a +-2.5 mm box: the reported
error must cover the true one.

The reference is not SciPy's multivariate_normal.cdf: on these covariances SciPy at abseps=1e-8
is itself off by up to 5e-4 on about 3 % of the boxes (its own Genz rule meets the same thin
layers). Instead: condition on one coordinate, take the rectangle probability of the other two
(a bivariate normal) exactly from Owen's T, and integrate the one remaining dimension adaptively.
Done with each of the three coordinates as the outer one, it agrees with itself to 1e-9 on
every box below, and with SciPy to 1e-9 where SciPy is reliable (well-conditioned boxes)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import ndtr, owens_t
from scipy.stats import multivariate_normal

import vsplan

HALF = 2.5e-3  # m, the paper's box


def _owen(h, num, sq):
    """T(h, num / (h sq)), with the h = 0 limit T(0, +-inf) = +-1/4."""
    if h == 0.0:
        return 0.25 * np.sign(num)
    return owens_t(h, num / (h * sq))


def bvn_cdf(h, k, r, sq):
    """P(X <= h, Y <= k) for standard X, Y with correlation r; sq = sqrt(1 - r^2), passed in
    so that it keeps its accuracy when r is close to +-1."""
    if h == -np.inf or k == -np.inf:
        return 0.0
    if h == np.inf:
        return float(ndtr(k))
    if k == np.inf:
        return float(ndtr(h))
    if sq == 0.0:
        return float(ndtr(min(h, k))) if r > 0 else max(float(ndtr(h) - ndtr(-k)), 0.0)
    beta = 0.5 if (h * k < 0 or (h * k == 0 and h + k < 0)) else 0.0
    return float(0.5 * ndtr(h) + 0.5 * ndtr(k) - _owen(h, k - r * h, sq) - _owen(k, h - r * k, sq) - beta)


def box3_reference(mean, cov, lower, upper, outer=0):
    """P(lower <= y <= upper), y ~ N(mean, cov) in 3-D: the outer coordinate by adaptive
    quadrature (split where the conditional means cross the other limits), the other two exactly."""
    mean, cov, lower, upper = (np.asarray(v, float) for v in (mean, cov, lower, upper))
    rest = [j for j in range(3) if j != outer]
    s0 = np.sqrt(cov[outer, outer])
    slope = cov[rest, outer] / cov[outer, outer]
    cond = cov[np.ix_(rest, rest)] - np.outer(cov[rest, outer], cov[rest, outer]) / cov[outer, outer]
    s = np.sqrt(np.diag(cond))
    r = float(np.clip(cond[0, 1] / (s[0] * s[1]), -1.0, 1.0))
    sq = float(np.sqrt(max(np.linalg.det(cov) / cov[outer, outer], 0.0)) / (s[0] * s[1]))

    def integrand(z):
        m = slope * z * s0
        lo = (lower[rest] - mean[rest] - m) / s
        hi = (upper[rest] - mean[rest] - m) / s
        p = (bvn_cdf(hi[0], hi[1], r, sq) - bvn_cdf(lo[0], hi[1], r, sq) - bvn_cdf(hi[0], lo[1], r, sq)
             + bvn_cdf(lo[0], lo[1], r, sq))
        return np.exp(-0.5 * z * z) / np.sqrt(2 * np.pi) * max(p, 0.0)

    a = max((lower[outer] - mean[outer]) / s0, -40.0)
    b = min((upper[outer] - mean[outer]) / s0, 40.0)
    cuts = sorted({(lim - mean[rest[j]]) / (slope[j] * s0) for j in range(2) if slope[j] != 0
                   for lim in (lower[rest[j]], upper[rest[j]])})
    edges = [a] + [z for z in cuts if a < z < b] + [b]
    return sum(quad(integrand, x, y, epsabs=1e-13, epsrel=1e-13, limit=2000)[0] for x, y in zip(edges, edges[1:]))


def random_rotation(rng):
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    return Q * np.sign(np.diag(R))


def tool_like_boxes(count, seed, eigenvalues=None):
    """(mean, cov) pairs: a random rotation times diag(1, r1, r2) with r log-uniform in
    [1e-6, 1] (or the given relative eigenvalues), the dominant standard deviation 0.5-3 mm;
    half of them centred in the box, half offset by up to a half-width on each axis."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        ev = np.asarray(eigenvalues, float) if eigenvalues is not None else np.concatenate(
            [[1.0], 10.0 ** rng.uniform(-6.0, 0.0, size=2)])
        Q = random_rotation(rng)
        sd = rng.uniform(0.5e-3, 3e-3)
        cov = Q @ np.diag(ev) @ Q.T * sd**2
        cov = 0.5 * (cov + cov.T)
        mean = np.zeros(3) if k % 2 == 0 else rng.uniform(-1.0, 1.0, size=3) * HALF
        out.append((mean, cov))
    return out


LOWER, UPPER = np.full(3, -HALF), np.full(3, HALF)
BOXES = tool_like_boxes(300, seed=2026) + tool_like_boxes(60, seed=7, eigenvalues=[1.0, 1e-3, 1e-6])


@pytest.fixture(scope="module")
def references():
    return [box3_reference(m, c, LOWER, UPPER) for m, c in BOXES]


def test_the_generator_makes_tool_like_covariances():
    rho = []
    for _, c in BOXES:
        s = np.sqrt(np.diag(c))
        rho.append(np.abs((c / np.outer(s, s))[np.triu_indices(3, 1)]).max())
    rho = np.array(rho)
    # Strong correlations are the point: most boxes have one above 0.9, many above 0.997.
    assert np.mean(rho > 0.9) > 0.5 and np.mean(rho > 0.997) > 0.15, np.quantile(rho, [0.1, 0.5, 0.9])


def test_reference_agrees_with_itself_and_with_scipy_where_scipy_is_reliable(references):
    # Another outer coordinate is another computation: on a spread of boxes they agree to 1e-9.
    for k in range(0, len(BOXES), 25):
        m, c = BOXES[k]
        assert abs(box3_reference(m, c, LOWER, UPPER, outer=2) - references[k]) < 1e-9, k
    # Well-conditioned boxes: SciPy (Genz's method at a tight tolerance) is an independent check.
    rng = np.random.default_rng(3)
    for _ in range(3):
        Q = random_rotation(rng)
        c = Q @ np.diag([1.0, 0.5, 0.2]) @ Q.T * 1.5e-6
        m = rng.uniform(-1.0, 1.0, 3) * 1e-3
        ref = box3_reference(m, c, LOWER, UPPER)
        sp = multivariate_normal.cdf(UPPER, m, c, lower_limit=LOWER, abseps=1e-8, releps=0, maxpts=2_000_000)
        assert abs(ref - sp) < 5e-8, (ref, sp)


def test_reported_error_covers_the_true_error_on_correlated_boxes(references):
    # 3.5 standard errors from 8 shifts: |t_7| > 3.5 about 1 % of the time; allow 2 %. Before the
    # quintic transform, 30-40 % of these were not covered and the worst miss was 1e-2.
    misses, worst = [], 0.0
    for k, ((m, c), ref) in enumerate(zip(BOXES, references)):
        r = vsplan.mvn_box_probability(m, c, LOWER, UPPER, abs_tol=1e-4, seed=k)
        assert r.error <= 1e-4, k
        d = abs(r.value - ref)
        worst = max(worst, d)
        if d > r.error + 1e-9:
            misses.append((k, d, r.error))
    assert len(misses) <= 0.02 * len(BOXES), misses
    assert worst <= 2e-4, (worst, misses)


def test_nearly_singular_boxes_every_seed_within_the_tolerance():
    # Eigenvalues 1 / 1e-3 / 1e-6, centred and offset: off by 7e-4 with a reported error of 1e-16
    # before. Now every seed lands within 1.5 times the tolerance, nearly all within their error.
    runs = covered = 0
    for k in range(4):
        m, c = BOXES[300 + k]
        ref = box3_reference(m, c, LOWER, UPPER)
        for seed in range(10):
            r = vsplan.mvn_box_probability(m, c, LOWER, UPPER, seed=seed)
            assert abs(r.value - ref) <= 1.5e-4, (k, seed, r.value, ref, r.error)
            runs += 1
            covered += abs(r.value - ref) <= r.error + 1e-9
    assert covered >= runs - 2, (covered, runs)
