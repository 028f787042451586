"""Particle swarm optimisation with linearly decreasing inertia weight (LDIW-PSO).

Pure numpy, no rclpy. Minimises a cost over a box: every particle is clipped into the bounds
after every move, a particle whose cost is not finite never becomes a personal or global best,
and the swarm is seeded (a run is a function of its seed). `initial` lets a caller warm-start
some particles (the previous plan shifted by one step).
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


def minimise(cost: Callable[[np.ndarray], np.ndarray], lower, upper, config: PsoConfig,
             rng: np.random.Generator, initial: Optional[np.ndarray] = None) -> PsoResult:
    """cost: (P, D) -> (P,) evaluated for the whole swarm at once."""
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    if lower.shape != upper.shape or np.any(upper < lower) or not np.all(np.isfinite([lower, upper])):
        raise ValueError("PSO bounds must be finite with lower <= upper")
    n, dim = config.particles, lower.size
    span = upper - lower
    x = lower + rng.random((n, dim)) * span
    if initial is not None:
        initial = np.clip(np.atleast_2d(np.asarray(initial, dtype=float)), lower, upper)[:n]
        x[: len(initial)] = initial
    vmax = config.max_velocity_fraction * span
    v = (rng.random((n, dim)) * 2 - 1) * vmax
    f = _safe(cost(x))
    pbest, pcost = x.copy(), f.copy()
    g = int(np.argmin(pcost))
    evaluations = n
    for it in range(config.iterations):
        w = config.inertia_start + (config.inertia_end - config.inertia_start) * it / max(config.iterations - 1, 1)
        r1, r2 = rng.random((n, dim)), rng.random((n, dim))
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
