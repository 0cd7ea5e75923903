"""The exact box probability (docs/method.md s.6) in six dimensions, the pose box of s.11, against
SciPy's multivariate_normal.cdf run at a far tighter tolerance: random centred, non-centred,
one-sided and nearly singular cases at a tight tolerance, and the honesty of the reported error
(it should cover the true error for nearly every seed)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import multivariate_normal

import vsplan


def scipy_ref(mean, cov, lower, upper, abseps):
    # SciPy does not take -inf lower and +inf upper everywhere equally well: clip to 40 sigma.
    s = np.sqrt(np.diag(cov))
    lo = np.maximum(lower, mean - 40 * s)
    hi = np.minimum(upper, mean + 40 * s)
    return float(multivariate_normal.cdf(hi, mean, cov, lower_limit=lo, abseps=abseps, releps=0, maxpts=40_000_000))


def correlated_cov(rng, n, smallest=0.05):
    """A random correlation structure scaled by random standard deviations; `smallest` is the
    smallest eigenvalue of the correlation matrix (nearly singular when tiny)."""
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    ev = np.concatenate([[smallest], rng.uniform(0.3, 2.0, size=n - 1)])
    A = Q @ np.diag(ev) @ Q.T
    d = np.sqrt(np.diag(A))
    R = A / np.outer(d, d)
    s = rng.uniform(0.5, 2.0, size=n)
    return R * np.outer(s, s)


def cases():
    """(name, mean, cov, lower, upper): 6-D boxes of every kind the planner sees and more."""
    rng = np.random.default_rng(2026)
    out = []
    for k in range(3):  # centred
        cov = correlated_cov(rng, 6)
        h = rng.uniform(1.0, 2.5, size=6) * np.sqrt(np.diag(cov))
        out.append((f"centred{k}", np.zeros(6), cov, -h, h))
    for k in range(3):  # non-centred: the mean off the centre by up to a standard deviation
        cov = correlated_cov(rng, 6)
        s = np.sqrt(np.diag(cov))
        h = rng.uniform(1.0, 2.5, size=6) * s
        mean = rng.uniform(-1.0, 1.0, size=6) * s
        out.append((f"offset{k}", mean, cov, -h, h))
    for k in range(2):  # one-sided: some limits infinite
        cov = correlated_cov(rng, 6)
        s = np.sqrt(np.diag(cov))
        lo = -rng.uniform(0.5, 2.0, size=6) * s
        hi = rng.uniform(0.5, 2.0, size=6) * s
        lo[[0, 3]] = -np.inf
        hi[[1, 5]] = np.inf
        out.append((f"onesided{k}", np.zeros(6), cov, lo, hi))
    for k in range(2):  # nearly singular: a correlation eigenvalue of 1e-3
        cov = correlated_cov(rng, 6, smallest=1e-3)
        s = np.sqrt(np.diag(cov))
        h = rng.uniform(1.0, 2.5, size=6) * s
        out.append((f"singular{k}", 0.3 * s, cov, -h, h))
    return out


CASES = cases()


@pytest.mark.parametrize("name,mean,cov,lower,upper", CASES, ids=[c[0] for c in CASES])
def test_six_dimensional_matches_scipy_at_a_tight_tolerance(name, mean, cov, lower, upper):
    # Nearly singular covariances make the integrand sharp: a looser tight tolerance, more points.
    tight, abseps = (5e-5, 1e-5) if name.startswith("singular") else (2e-5, 2e-6)
    ref = scipy_ref(mean, cov, lower, upper, abseps=abseps)
    r = vsplan.mvn_box_probability(mean, cov, lower, upper, abs_tol=tight, seed=1, max_evaluations=20_000_000)
    assert r.error <= tight, name
    assert abs(r.value - ref) <= r.error + 2 * abseps, (name, r.value, ref, r.error)
    # The default tolerance, several seeds: within 1.5 times the tolerance (3 standard errors).
    for seed in range(4):
        d = vsplan.mvn_box_probability(mean, cov, lower, upper, abs_tol=1e-4, seed=seed)
        assert d.error <= 1e-4
        assert abs(d.value - ref) <= 1.5e-4, (name, seed, d.value, ref)


def test_reported_error_covers_the_true_error_over_many_seeds():
    # 3 standard errors from 8 shifts: |t_7| > 3 has probability 2 %; allow up to 6 % of the runs.
    picked = [CASES[0], CASES[3], CASES[6], CASES[7]]
    runs = misses = 0
    for name, mean, cov, lower, upper in picked:
        ref = scipy_ref(mean, cov, lower, upper, abseps=2e-6)
        for seed in range(100):
            r = vsplan.mvn_box_probability(mean, cov, lower, upper, abs_tol=1e-4, seed=seed)
            assert r.error <= 1e-4
            runs += 1
            misses += abs(r.value - ref) > r.error
    assert misses <= 0.06 * runs, (misses, runs)


def test_same_seed_same_number_in_six_dimensions():
    name, mean, cov, lower, upper = CASES[4]
    a = vsplan.mvn_box_probability(mean, cov, lower, upper, seed=17)
    b = vsplan.mvn_box_probability(mean, cov, lower, upper, seed=17)
    assert (a.value, a.error, a.evaluations) == (b.value, b.error, b.evaluations)
    c = vsplan.mvn_box_probability(mean, cov, lower, upper, seed=18)
    assert c.value != a.value and abs(c.value - a.value) < 2e-4
