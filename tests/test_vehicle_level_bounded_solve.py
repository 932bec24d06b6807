"""The shared terms of the vehicle-level fit at their bounds (:func:`bounded_quadratic_min`).

Independent expected value: the minimiser of ``x' A x - 2 x' b`` over a box is found by trying
every assignment of each coordinate to its lower bound, its upper bound or free (the free ones
solved from the stationarity equations) and keeping the feasible assignment of least value; the
optimum of a convex problem over a box is one of them.  Tolerance 1e-6: the solver's convergence.
"""

import itertools

import numpy as np

from fastsim_panel.diagnosis.fitting import bounded_quadratic_min


def _enumerated(a, b, lower, upper):
    n = len(b)
    best, best_val = None, np.inf
    for states in itertools.product((0, 1, 2), repeat=n):  # 0 lower, 1 upper, 2 free
        x = np.where(np.array(states) == 0, lower, upper).astype(float)
        free = [j for j in range(n) if states[j] == 2]
        held = [j for j in range(n) if states[j] != 2]
        if free:
            sub = a[np.ix_(free, free)]
            if abs(np.linalg.det(sub)) < 1e-12:
                continue
            x[free] = np.linalg.solve(sub, b[free] - a[np.ix_(free, held)] @ x[held])
        if np.any(x < lower - 1e-12) or np.any(x > upper + 1e-12):
            continue
        val = float(x @ a @ x - 2 * x @ b)
        if val < best_val:
            best, best_val = x, val
    return best


def test_correlated_terms_at_a_bound_match_the_enumerated_optimum():
    rng = np.random.default_rng(3)
    for _ in range(50):
        m = rng.normal(size=(6, 3))
        m[:, 1] = m[:, 0] + 0.3 * m[:, 1]  # two strongly correlated columns, as road load and drag
        a = m.T @ m
        b = m.T @ rng.normal(0.0, 3.0, 6)
        lower, upper = -np.ones(3), np.ones(3)
        x = bounded_quadratic_min(a, b, lower, upper)
        assert np.allclose(x, _enumerated(a, b, lower, upper), atol=1e-6)


def test_clipping_the_free_optimum_is_not_the_bounded_one():
    # x0 and x1 nearly the same column: the free optimum puts x0 far beyond its bound; the bounded
    # one moves the rest onto x1, which clipping would leave where the free optimum put it
    a = np.array([[1.0, 0.9], [0.9, 1.0]])
    b = np.array([3.0, 2.0])
    lower, upper = np.array([-1.0, -1.0]), np.array([1.0, 5.0])
    x = bounded_quadratic_min(a, b, lower, upper)
    expected = _enumerated(a, b, lower, upper)
    assert np.allclose(x, expected, atol=1e-6)
    clipped = np.clip(np.linalg.solve(a, b), lower, upper)
    assert not np.allclose(clipped, expected, atol=1e-3)


def test_held_term_stays_at_its_value():
    a = np.array([[2.0, 0.5], [0.5, 1.0]])
    b = np.array([1.0, 1.0])
    x = bounded_quadratic_min(a, b, np.array([0.3, -5.0]), np.array([0.3, 5.0]))
    assert x[0] == 0.3
    assert abs(x[1] - (1.0 - 0.5 * 0.3) / 1.0) < 1e-6


def test_the_active_set_solve_agrees_with_scipys_bvls_and_the_many_term_path():
    # a second, independent algorithm (Stark & Parker's BVLS in scipy) on the problems the small
    # path solves by active sets, and the scipy path (more than six terms) against the enumeration;
    # 1e-6: BVLS's convergence
    from scipy.optimize import lsq_linear

    rng = np.random.default_rng(11)
    for n in (2, 4, 5, 8):
        for _ in range(10):
            m = rng.normal(size=(n + 4, n))
            m[:, 1] = m[:, 0] + 0.2 * m[:, 1]
            y = rng.normal(0.0, 3.0, n + 4)
            lower, upper = -rng.random(n), rng.random(n)
            x = bounded_quadratic_min(m.T @ m, m.T @ y, lower, upper)
            assert np.allclose(x, lsq_linear(m, y, bounds=(lower, upper), method="bvls").x, atol=1e-6)
            if n == 8:
                assert np.allclose(x, _enumerated(m.T @ m, m.T @ y, lower, upper), atol=1e-6)
