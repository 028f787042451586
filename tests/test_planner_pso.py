"""LDIW-PSO: finds known minima, is deterministic for a seed, never leaves its bounds, and
never lets a particle with a non-finite cost win."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from foa_planner.pso import PsoConfig, minimise


def sphere(x, centre):
    return np.sum((x - centre) ** 2, axis=-1)


def rosenbrock(x):
    return np.sum(100.0 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (1 - x[:, :-1]) ** 2, axis=-1)


def test_finds_sphere_minimum():
    centre = np.array([0.3, -1.2, 2.0, 0.7])
    result = minimise(lambda x: sphere(x, centre), [-5] * 4, [5] * 4, PsoConfig(particles=40, iterations=100),
                      np.random.default_rng(1))
    np.testing.assert_allclose(result.best, centre, atol=1e-3)
    assert result.evaluations == 40 * 101


def test_finds_rosenbrock_minimum():
    result = minimise(rosenbrock, [-2, -2], [2, 2], PsoConfig(particles=60, iterations=300), np.random.default_rng(2))
    np.testing.assert_allclose(result.best, [1.0, 1.0], atol=0.05)


def test_deterministic_for_a_seed():
    f = lambda x: sphere(x, np.array([1.0, 2.0]))  # noqa: E731
    a = minimise(f, [-5, -5], [5, 5], PsoConfig(), np.random.default_rng(7))
    b = minimise(f, [-5, -5], [5, 5], PsoConfig(), np.random.default_rng(7))
    c = minimise(f, [-5, -5], [5, 5], PsoConfig(), np.random.default_rng(8))
    assert np.array_equal(a.best, b.best) and a.best_cost == b.best_cost
    assert not np.array_equal(a.best, c.best)


def test_non_finite_costs_never_win():
    def cost(x):
        c = sphere(x, np.zeros(2))
        c[x[:, 0] < 0.5] = np.nan          # the true minimum lies in the forbidden region
        return c

    result = minimise(cost, [-3, -3], [3, 3], PsoConfig(iterations=60), np.random.default_rng(3))
    assert np.isfinite(result.best_cost) and result.best[0] >= 0.5


def test_bad_bounds_refused():
    with pytest.raises(ValueError):
        minimise(lambda x: x[:, 0], [1.0], [0.0], PsoConfig(), np.random.default_rng(0))


@settings(max_examples=40, deadline=None)
@given(low=st.lists(st.floats(-10, 0), min_size=3, max_size=3),
       width=st.lists(st.floats(0, 5), min_size=3, max_size=3),
       seed=st.integers(0, 2 ** 31 - 1))
def test_every_evaluated_particle_stays_inside_the_bounds(low, width, seed):
    low = np.array(low)
    high = low + np.array(width)
    seen = []

    def cost(x):
        seen.append(x.copy())
        return np.sum(np.sin(3 * x) + x ** 2, axis=-1)

    result = minimise(cost, low, high, PsoConfig(particles=12, iterations=15), np.random.default_rng(seed),
                      initial=np.full((2, 3), 100.0))
    allx = np.concatenate(seen)
    assert np.all(allx >= low) and np.all(allx <= high)
    assert np.all(result.best >= low) and np.all(result.best <= high)


@pytest.mark.parametrize("kind", ["crlb", "posterior"])
def test_compiled_swarm_is_minimise_on_the_planner_cost(kind):
    """The planner's compiled LDIW-PSO (TrajectoryCost.solve) is pso.minimise: on the same
    seed (the same draws) both return the same plan and cost, warm start included."""
    from foa_planner.cost import CostConfig, TrajectoryCost

    x_hat = np.array([0.0, 0.0, -100.0, 2.0, 0.3, 0.0])
    past = np.stack([np.arange(-7, 0) * 5.0 - 60.0, np.sin(np.arange(7)) * 10 + 30.0, np.zeros(7)], axis=-1)
    vel = np.gradient(past, 3.0, axis=0)
    problem = TrajectoryCost(x_hat, [-60.0, 30.0, 0.0, 0.2], past, vel, CostConfig(kind=kind), turn_rate=0.03,
                             covariance=np.diag([16.0, 9.0, 1.0, 0.02, 0.02, 1e-3]))
    lower, upper = np.tile([2.0, -0.2], 6), np.tile([2.3, 0.2], 6)
    warm = np.tile([2.2, 0.05], 6)[None]
    for initial in (None, warm):
        ours = problem.solve(lower, upper, PsoConfig(), np.random.default_rng(11), initial=initial)
        ref = minimise(lambda x: problem(x.reshape(-1, 6, 2)).total, lower, upper, PsoConfig(),
                       np.random.default_rng(11), initial=initial)
        np.testing.assert_array_equal(ours.best, ref.best)
        assert ours.best_cost == ref.best_cost and ours.evaluations == ref.evaluations
