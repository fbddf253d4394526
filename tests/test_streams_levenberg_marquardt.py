"""The hand fits' solver on problems with known answers."""

from __future__ import annotations

import numpy as np

from app.streams.levenberg_marquardt import levenberg_marquardt


def _fit(x0, residual, jacobian, allowed=lambda x: True, max_iterations=100):  # type: ignore[no-untyped-def]
    def trial(x, step):  # type: ignore[no-untyped-def]
        new = x + step
        return (new, residual(new)) if allowed(new) else None

    return levenberg_marquardt(
        np.asarray(x0, dtype=float), residual(np.asarray(x0, dtype=float)), jacobian, trial,
        max_iterations=max_iterations, small_step=(len(x0), 1e-12),
    )  # fmt: skip


def test_a_linear_least_squares_problem_ends_at_the_normal_equations_solution() -> None:
    # To the stopping rule: a step that gains under 1e-4 of the cost ends the fit.
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(12, 4)), rng.normal(size=12)
    x, cost, _ = _fit(np.zeros(4), lambda x: a @ x - b, lambda x: a)
    best = np.linalg.lstsq(a, b, rcond=None)[0]
    np.testing.assert_allclose(x, best, atol=1e-4)
    least = float(np.sum((a @ best - b) ** 2))
    assert least <= cost <= least * (1 + 1e-4)


def test_rosenbrock_reaches_its_minimum() -> None:
    def residual(x):  # type: ignore[no-untyped-def]
        return np.array([10 * (x[1] - x[0] ** 2), 1 - x[0]])

    def jacobian(x):  # type: ignore[no-untyped-def]
        return np.array([[-20 * x[0], 10.0], [-1.0, 0.0]])

    x, cost, iterations = _fit([-1.2, 1.0], residual, jacobian)
    np.testing.assert_allclose(x, [1.0, 1.0], atol=1e-6)
    assert cost < 1e-12 and iterations < 100


def test_a_refused_region_is_never_entered_and_the_cost_never_rises() -> None:
    seen: list[float] = []

    def residual(x):  # type: ignore[no-untyped-def]
        r = np.array([x[0] - 2.0])
        seen.append(float(r @ r))
        return r

    x, cost, _ = _fit([0.0], residual, lambda x: np.eye(1), allowed=lambda x: x[0] <= 1.0)
    assert x[0] <= 1.0 and np.isclose(cost, (x[0] - 2.0) ** 2)
    assert cost <= seen[0]
