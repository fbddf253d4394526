"""Levenberg-Marquardt with Marquardt's diagonal scaling and Nielsen's damping update,
the solver of both hand fits (world landmarks: ``keypoints``; image and world:
``keypoint_image``). The parameters live in the caller's own state (a rotation is not a
vector); the caller linearises its residual at a state and tries a step from it."""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import numpy as np

State = TypeVar("State")


def levenberg_marquardt(
    state: State,
    residual: np.ndarray,
    jacobian: Callable[[State], np.ndarray],
    trial: Callable[[State, np.ndarray], tuple[State, np.ndarray] | None],
    *,
    max_iterations: int,
    small_step: tuple[int, float],
) -> tuple[State, float, int]:
    """Minimise ``|residual|²`` from ``state``: the state reached, its cost and the
    iterations taken. ``trial(state, step)`` is the state a step leads to and its
    residual, or None where the step is not allowed (it is then damped harder). It stops
    when no step decreases the cost, the decrease is under 1e-4 of the cost, or the
    first ``small_step[0]`` entries of the step are all below ``small_step[1]``."""
    cost = float(residual @ residual)
    mu, nu, iterations = 1e-3, 2.0, 0
    n_checked, tiny = small_step
    while iterations < max_iterations:
        iterations += 1
        jac = jacobian(state)
        jtj, g = jac.T @ jac, jac.T @ residual
        scaling = np.diag(jtj) + 1e-12
        accepted = False
        decrease = 0.0
        while not accepted and mu < 1e10:
            step = -np.linalg.solve(jtj + mu * np.diag(scaling), g)
            tried = trial(state, step)
            if tried is None:
                mu, nu = mu * nu, nu * 2
                continue
            new_state, new_residual = tried
            new_cost = float(new_residual @ new_residual)
            predicted = float(step @ (mu * scaling * step - g))
            rho = (cost - new_cost) / predicted if predicted > 0 else -1.0
            if rho > 0:
                accepted = True
                decrease = cost - new_cost
                state, residual, cost = new_state, new_residual, new_cost
                mu *= max(1 / 3, 1 - (2 * rho - 1) ** 3)
                nu = 2.0
            else:
                mu, nu = mu * nu, nu * 2
        # Converged: nothing left to gain, or a step too small to change the fit.
        if not accepted or decrease <= 1e-4 * cost or float(np.abs(step[:n_checked]).max()) < tiny:
            break
    return state, cost, iterations
