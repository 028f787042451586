"""Particle swarm optimisation with linearly decreasing inertia weight (LDIW-PSO).

Pure numpy, no rclpy. Minimises a cost over a box: every particle is clipped into the bounds
after every move, a particle whose cost is not finite never becomes a personal or global best,
and the swarm is seeded (a run is a function of its seed). `initial` lets a caller warm-start
some particles (the previous plan shifted by one step).

The planner's own cost runs this same algorithm compiled (window_kernel.ldiw_pso, through
cost.TrajectoryCost.solve) on the same random draws (`swarm_draws`), so both give the same
plan; this module stays the reference and the solver for any other cost.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np


@dataclass(frozen=True)
class PsoConfig:
    particles: int = 30
    iterations: int = 20
    inertia_start: float = 0.9
    inertia_end: float = 0.4
    cognitive: float = 1.5
    social: float = 1.5
    max_velocity_fraction: float = 0.5   # of each dimension's range


@dataclass(frozen=True)
class PsoResult:
    best: np.ndarray
    best_cost: float
    iterations: int
    evaluations: int


def swarm_draws(config: PsoConfig, rng: np.random.Generator, dim: int):
    """Every random number one minimisation uses, in the order minimise draws them: the
    initial positions (n, D), the initial velocities (n, D), then r1 and r2 of every iteration
    (iterations, 2, n, D)."""
    n = config.particles
    draws = rng.random((2 + 2 * config.iterations) * n * dim)      # one call: the same stream
    x = draws[:n * dim].reshape(n, dim)
    v = draws[n * dim:2 * n * dim].reshape(n, dim)
    r = draws[2 * n * dim:].reshape(config.iterations, 2, n, dim)
    return x, v, r


def minimise(cost: Callable[[np.ndarray], np.ndarray], lower, upper, config: PsoConfig,
             rng: np.random.Generator, initial: Optional[np.ndarray] = None) -> PsoResult:
    """cost: (P, D) -> (P,) evaluated for the whole swarm at once."""
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    if lower.shape != upper.shape or np.any(upper < lower) or not np.all(np.isfinite([lower, upper])):
        raise ValueError("PSO bounds must be finite with lower <= upper")
    n, dim = config.particles, lower.size
    span = upper - lower
    x_draws, v_draws, r_draws = swarm_draws(config, rng, dim)
    x = lower + x_draws * span
    if initial is not None:
        initial = np.clip(np.atleast_2d(np.asarray(initial, dtype=float)), lower, upper)[:n]
        x[: len(initial)] = initial
    vmax = config.max_velocity_fraction * span
    v = (v_draws * 2 - 1) * vmax
    f = _safe(cost(x))
    pbest, pcost = x.copy(), f.copy()
    g = int(np.argmin(pcost))
    evaluations = n
    for it in range(config.iterations):
        w = config.inertia_start + (config.inertia_end - config.inertia_start) * it / max(config.iterations - 1, 1)
        r1, r2 = r_draws[it, 0], r_draws[it, 1]
        v = w * v + config.cognitive * r1 * (pbest - x) + config.social * r2 * (pbest[g] - x)
        v = np.clip(v, -vmax, vmax)
        x = np.clip(x + v, lower, upper)
        f = _safe(cost(x))
        evaluations += n
        better = f < pcost
        pbest[better], pcost[better] = x[better], f[better]
        g = int(np.argmin(pcost))
    return PsoResult(pbest[g].copy(), float(pcost[g]), config.iterations, evaluations)


def _safe(costs):
    costs = np.asarray(costs, dtype=float)
    return np.where(np.isfinite(costs), costs, np.inf)
