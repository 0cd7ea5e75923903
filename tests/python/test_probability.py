"""Success probability (docs/method.md s.6): the tolerance box, sequential truncation against a
plain NumPy implementation and against sampling, the exact box probability against SciPy and
Monte Carlo, and bad input."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from scipy.stats import multivariate_normal, norm

import vsplan

# The paper's final covariance (docs/method.md s.6), mm^2 -> m^2, in a +-2.5 mm box.
PAPER_COV = np.array([[0.9198, 0.0921, 0.5957], [0.0921, 1.2549, 0.1591], [0.5957, 0.1591, 2.7584]]) * 1e-6
HALF = 0.0025


def reference_truncation(mean, cov, lower, upper):
    """docs/method.md s.6 written out with SciPy's normal: planes x<=, x>=, y<=, y>=, z<=, z>=."""
    mu = np.array(mean, dtype=float)
    P = np.array(cov, dtype=float)
    out = []
    for axis in range(3):
        for side in (+1, -1):
            a = np.zeros(3)
            a[axis] = side
            b = upper[axis] if side > 0 else -lower[axis]
            s = np.sqrt(a @ P @ a)
            alpha = (b - a @ mu) / s
            lam = norm.pdf(alpha) / norm.cdf(alpha)
            Pa = P @ a
            mu = mu - Pa * lam / s
            P = P - np.outer(Pa, Pa) * (alpha * lam + lam**2) / s**2
            out.append((axis, side, norm.cdf(alpha), mu.copy(), P.copy()))
    return out


def random_cov(rng, n, scale=1.0):
    A = rng.normal(size=(n, n))
    return scale * (A @ A.T + 0.2 * np.eye(n))


def test_tolerance_box_attributes_contains_and_pickle():
    box = vsplan.ToleranceBox([0.5, -0.25, 0.125], [0.25, 0.5, 0.125])
    np.testing.assert_array_equal(box.center, [0.5, -0.25, 0.125])
    np.testing.assert_array_equal(box.half_width, [0.25, 0.5, 0.125])
    np.testing.assert_array_equal(box.lower, [0.25, -0.75, 0.0])
    np.testing.assert_array_equal(box.upper, [0.75, 0.25, 0.25])
    assert box.contains([0.75, -0.75, 0.0])
    assert not box.contains([0.7501, 0.0, 0.1])
    same = pickle.loads(pickle.dumps(box))
    np.testing.assert_array_equal(same.upper, box.upper)
    cube = vsplan.ToleranceBox(np.zeros(3), HALF)  # one number for all axes
    np.testing.assert_array_equal(cube.half_width, [HALF] * 3)


def test_truncation_matches_numpy_reference():
    rng = np.random.default_rng(42)
    for _ in range(25):
        cov = random_cov(rng, 3, scale=1e-6)
        center = rng.normal(size=3) * 0.01
        half = rng.uniform(0.5e-3, 4e-3, size=3)
        mean = center + rng.normal(size=3) * 1e-3
        box = vsplan.ToleranceBox(center, half)
        ref = reference_truncation(mean, cov, box.lower, box.upper)
        steps = vsplan.truncation_steps(mean, cov, box)
        assert len(steps) == 6
        prod = 1.0
        for st, (axis, side, p, mu, P) in zip(steps, ref):
            assert (st.axis, st.side) == (axis, side)
            assert st.probability == pytest.approx(p, rel=1e-9, abs=1e-12)
            np.testing.assert_allclose(st.mean, mu, rtol=1e-9, atol=1e-9 * HALF)
            np.testing.assert_allclose(st.cov, P, rtol=1e-9, atol=1e-9 * np.abs(cov).max())
            prod *= p
        assert vsplan.success_probability(mean, cov, box, method="truncation") == pytest.approx(prod, rel=1e-9)
        # Steps unpack as (probability, mean, cov).
        p0, mu0, P0 = steps[0]
        assert p0 == steps[0].probability and mu0.shape == (3,) and P0.shape == (3, 3)


def test_paper_worked_check():
    box = vsplan.ToleranceBox(np.zeros(3), [HALF] * 3)
    trunc = vsplan.success_probability(np.zeros(3), PAPER_COV, box, method="truncation")
    exact = vsplan.success_probability(np.zeros(3), PAPER_COV, box, method="exact")
    assert trunc == pytest.approx(0.851, abs=1e-3)
    assert exact == pytest.approx(0.840, abs=1e-3)
    scipy_value = multivariate_normal.cdf(box.upper, np.zeros(3), PAPER_COV, lower_limit=box.lower)
    assert exact == pytest.approx(scipy_value, abs=5e-4)
    # The truncation's bias is real: it differs from the exact value by far more than either error.
    assert trunc - exact > 0.005


def test_one_plane_against_sampling():
    # The first plane, x <= upper_x, from samples: probability, truncated mean and covariance
    # within 5 standard errors of the sample statistics.
    rng = np.random.default_rng(7)
    mean = np.array([0.0012, -0.0005, 0.0003])
    box = vsplan.ToleranceBox(np.zeros(3), [HALF] * 3)
    step = vsplan.truncation_steps(mean, PAPER_COV, box)[0]
    n = 400_000
    y = rng.multivariate_normal(mean, PAPER_COV, size=n)
    kept = y[y[:, 0] <= box.upper[0]]
    frac = len(kept) / n
    assert abs(frac - step.probability) < 5 * np.sqrt(frac * (1 - frac) / n)
    m = kept.mean(axis=0)
    se_mean = kept.std(axis=0) / np.sqrt(len(kept))
    assert np.all(np.abs(m - step.mean) < 5 * se_mean)
    d = kept - m
    for i in range(3):
        for j in range(3):
            prod = d[:, i] * d[:, j]
            se = prod.std() / np.sqrt(len(kept))
            assert abs(prod.mean() - step.cov[i, j]) < 5 * se, (i, j)
    # The planes do matter: the x mean moved down by a visible amount.
    assert mean[0] - step.mean[0] > 10 * se_mean[0]


def test_exact_matches_scipy_on_random_boxes():
    rng = np.random.default_rng(123)
    for trial in range(20):
        cov = random_cov(rng, 3)
        mean = rng.normal(size=3) * 0.5
        lower = rng.uniform(-2.5, 0.5, size=3)
        upper = lower + rng.uniform(0.3, 3.0, size=3)
        r = vsplan.mvn_box_probability(mean, cov, lower, upper, abs_tol=1e-4, seed=trial)
        ref = multivariate_normal.cdf(upper, mean, cov, lower_limit=lower)
        assert r.error <= 1e-4
        assert r.value == pytest.approx(ref, abs=2e-3), trial
        assert abs(r.value - ref) < 1e-3  # in fact far closer than the required 2e-3


@pytest.mark.parametrize("n", [2, 5, 8])
def test_exact_matches_scipy_in_other_dimensions(n):
    rng = np.random.default_rng(1000 + n)
    for trial in range(4):
        cov = random_cov(rng, n)
        mean = rng.normal(size=n) * 0.3
        lower = rng.uniform(-2.5, -0.2, size=n)
        upper = lower + rng.uniform(1.5, 4.0, size=n)
        r = vsplan.mvn_box_probability(mean, cov, lower, upper, abs_tol=1e-4, seed=trial)
        ref = multivariate_normal.cdf(upper, mean, cov, lower_limit=lower)
        assert r.error <= 1e-4
        assert r.value == pytest.approx(ref, abs=2e-3), (n, trial)


def test_exact_against_monte_carlo_and_infinite_bounds():
    rng = np.random.default_rng(5)
    cov = random_cov(rng, 4)
    mean = np.array([0.2, -0.1, 0.0, 0.3])
    lower = np.array([-np.inf, -1.0, -0.5, -np.inf])
    upper = np.array([1.0, np.inf, 1.5, 2.0])
    r = vsplan.mvn_box_probability(mean, cov, lower, upper, seed=1)
    draws = 400_000
    mc = vsplan.mvn_box_probability_mc(mean, cov, lower, upper, samples=draws, seed=2)
    assert abs(r.value - mc) < 4.5 * np.sqrt(mc * (1 - mc) / draws) + r.error
    ref = multivariate_normal.cdf(upper, mean, cov, lower_limit=lower)
    assert r.value == pytest.approx(ref, abs=2e-3)
    # NumPy's own sampler, an independent Monte Carlo.
    y = rng.multivariate_normal(mean, cov, size=draws)
    frac = np.mean(np.all((y >= lower) & (y <= upper), axis=1))
    assert abs(r.value - frac) < 4.5 * np.sqrt(frac * (1 - frac) / draws) + r.error
    # The whole space.
    whole = vsplan.mvn_box_probability(mean, cov, np.full(4, -np.inf), np.full(4, np.inf))
    assert whole.value == pytest.approx(1.0, abs=1e-12)


def test_methods_agree_and_are_seeded():
    box = vsplan.ToleranceBox([0.1, 0.2, 0.3], [HALF] * 3)
    mean = np.array([0.1005, 0.1995, 0.3])
    exact = vsplan.success_probability(mean, PAPER_COV, box, method="exact", seed=3)
    mc = vsplan.success_probability(mean, PAPER_COV, box, method="montecarlo", seed=3)
    assert abs(exact - mc) < 4.5 * np.sqrt(mc * (1 - mc) / 1_000_000) + 1e-4
    assert vsplan.success_probability(mean, PAPER_COV, box, method="exact", seed=3) == exact
    assert vsplan.success_probability(mean, PAPER_COV, box, method="montecarlo", seed=3) == mc
    r = vsplan.mvn_box_probability(mean, PAPER_COV, box.lower, box.upper, seed=9)
    assert (r.value, r.error, r.evaluations) == tuple(
        getattr(vsplan.mvn_box_probability(mean, PAPER_COV, box.lower, box.upper, seed=9), k)
        for k in ("value", "error", "evaluations"))
    assert float(r) == r.value and r.evaluations > 0


def test_far_outside_box_is_zero_not_nan():
    box = vsplan.ToleranceBox(np.zeros(3), [HALF] * 3)
    for off in (0.05, 10.0):
        mean = np.array([off, 0.0, 0.0])
        for method in ("truncation", "exact", "montecarlo"):
            assert vsplan.success_probability(mean, PAPER_COV, box, method=method) == 0.0
        for st in vsplan.truncation_steps(mean, PAPER_COV, box):
            assert np.all(np.isfinite(st.mean)) and np.all(np.isfinite(st.cov))


def test_bad_input_names_the_argument():
    box = vsplan.ToleranceBox(np.zeros(3), [HALF] * 3)
    with pytest.raises(ValueError, match="half_width"):
        vsplan.ToleranceBox(np.zeros(3), [HALF, 0.0, HALF])
    with pytest.raises(ValueError, match="half_width"):
        vsplan.ToleranceBox(np.zeros(3), -1.0)
    with pytest.raises(ValueError, match="center"):
        vsplan.ToleranceBox([0.0, np.nan, 0.0], [HALF] * 3)
    with pytest.raises(ValueError, match="center"):
        vsplan.ToleranceBox(np.zeros(2), [HALF] * 3)
    with pytest.raises(ValueError, match="truncation.*exact.*montecarlo"):
        vsplan.success_probability(np.zeros(3), PAPER_COV, box, method="sampling")
    with pytest.raises(ValueError, match="mean"):
        vsplan.success_probability(np.zeros(4), PAPER_COV, box)
    with pytest.raises(ValueError, match="cov"):
        vsplan.success_probability(np.zeros(3), PAPER_COV[:2], box)
    asym = PAPER_COV.copy()
    asym[0, 1] += 1e-7
    with pytest.raises(ValueError, match="cov.*symmetric"):
        vsplan.truncation_steps(np.zeros(3), asym, box)
    indefinite = PAPER_COV.copy()
    indefinite[0, 2] = indefinite[2, 0] = 3e-6
    with pytest.raises(ValueError, match="cov.*semi-definite"):
        vsplan.success_probability(np.zeros(3), indefinite, box, method="exact")
    with pytest.raises(ValueError, match="cov"):
        vsplan.truncation_steps(np.zeros(3), np.full((3, 3), np.nan), box)
    I2, z2 = np.eye(2), np.zeros(2)
    with pytest.raises(ValueError, match="lower"):
        vsplan.mvn_box_probability(z2, I2, np.zeros(3), np.ones(2))
    with pytest.raises(ValueError, match="upper"):
        vsplan.mvn_box_probability(z2, I2, -np.ones(2), [1.0, np.nan])
    with pytest.raises(ValueError, match="upper"):
        vsplan.mvn_box_probability(z2, I2, np.ones(2), -np.ones(2))
    with pytest.raises(ValueError, match="abs_tol"):
        vsplan.mvn_box_probability(z2, I2, -np.ones(2), np.ones(2), abs_tol=0.0)
    with pytest.raises(ValueError, match="cov"):
        vsplan.mvn_box_probability(z2, np.eye(3), -np.ones(2), np.ones(2))
    with pytest.raises(ValueError, match="samples"):
        vsplan.mvn_box_probability_mc(z2, I2, -np.ones(2), np.ones(2), samples=0)
    with pytest.raises(ValueError, match="mean"):
        vsplan.mvn_box_probability(np.zeros(0), np.zeros((0, 0)), np.zeros(0), np.zeros(0))
