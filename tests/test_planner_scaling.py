"""A cost balanced at the operating range (normalise, a departure from the paper): at the
100-400 m the closed loop flew, each scaled term sits where the paper's weights expect it
(per step: alpha1 F1' in 0-1, alpha2 F2' 0.25-2.2, alpha3 F3 in 0-pi), while the
raw terms do not (F2 of 100-800 m swamps the rest); and the normalised cost ranks a known-good
geometry (the USV weaving ahead of the AUV, close) above a known-bad one (a symmetric weave
right over the AUV, whose window alone cannot place the AUV along its track), with the
distance scale set for an operating range of 100 m and of 400 m.

The geometries are whole encounters, the measured past and the plan alike: the USV moves with
the AUV (2 m/s east, 100 m deep) plus a sideways weave of 30 m amplitude and 60 s period."""

import math

import numpy as np
import pytest

from foa_planner.cost import CostConfig, TrajectoryCost

T0, N = 3.0, 8
X_HAT = np.array([0.0, 0.0, -100.0, 2.0, 0.0, 0.0])
PRIOR = np.diag([9.0, 9.0, 0.25, 0.0025, 0.0025, 1e-4])


def encounter(centre, amplitude=30.0, period=60.0, K=6):
    """(usv_state, past positions, past velocities, inputs (1, K, 2)) of a USV weaving about
    a line parallel to the AUV's track through `centre` (relative to the AUV)."""
    w = 2 * math.pi / period
    t = np.arange(-(N - 1), K + 1) * T0
    x = centre[0] + 2.0 * t
    y = centre[1] + amplitude * np.sin(w * t)
    vx, vy = np.full_like(t, 2.0), amplitude * w * np.cos(w * t)
    psi = np.unwrap(np.arctan2(vy, vx))
    pos = np.stack([x, y, np.zeros_like(x)], -1)
    vel = np.stack([vx, vy, np.zeros_like(x)], -1)
    inputs = np.stack([np.hypot(vx, vy)[N - 1:N - 1 + K], np.diff(psi)[N - 1:N - 1 + K] / T0], -1)
    return np.array([x[N - 1], y[N - 1], 0.0, psi[N - 1]]), pos[:N - 1], vel[:N - 1], inputs[None]


def cost(geometry, config):
    state, past_p, past_v, inputs = geometry
    return TrajectoryCost(X_HAT, state, past_p, past_v, config, covariance=PRIOR)(inputs)


GOOD = encounter((50.0, 30.0))          # weaving ahead of the AUV and to one side, close
BAD = encounter((0.0, 0.0))             # a symmetric weave right over the AUV


@pytest.mark.parametrize("kind", ["crlb", "posterior"])
@pytest.mark.parametrize("separation", [100.0, 200.0, 400.0])
@pytest.mark.parametrize("where", ["behind", "abeam", "ahead"])
def test_scaled_terms_sit_in_the_papers_ranges_at_the_operating_range(kind, separation, where):
    centre = {"behind": (-separation, 0.0), "abeam": (0.0, separation), "ahead": (separation, 0.0)}[where]
    geometry = encounter(centre)
    weights = np.array(CostConfig().weights)
    scaled = cost(geometry, CostConfig(kind=kind)).scaled[0] * weights
    raw = cost(geometry, CostConfig(kind=kind, normalise=False)).per_step[0]
    K = scaled.shape[0]
    assert np.all((scaled[:, 0] >= 0) & (scaled[:, 0] <= 1.0))
    assert np.all((scaled[:, 1] >= 0.1 * 2.4) & (scaled[:, 1] <= 0.1 * (2.0 * separation + 100.0) / 40.0))
    assert np.all((scaled[:, 2] >= 0) & (scaled[:, 2] <= math.pi))
    # The raw distance term is far outside the paper's 1-10 m: alpha2 F2 alone outweighs
    # anything F3 can contribute at its paper weight, at every step.
    assert np.all(0.1 * raw[:, 1] > 9.0) and np.sum(0.1 * raw[:, 1]) > K * math.pi
    # The raw windowed CRLB (with the estimator's noise) is 1e2-1e4 m a window, not 0-1.
    if kind == "crlb":
        assert np.all(raw[:, 0] > 20.0)


@pytest.mark.parametrize("operating_range", [100.0, 400.0])
@pytest.mark.parametrize("kind", ["crlb"])
def test_normalised_cost_ranks_weaving_ahead_above_a_symmetric_overhead_weave(kind, operating_range):
    # The distance scale for an operating range d maps d behind the AUV to the paper's 2.5
    # (40 m for 100 m, the default; 160 m for 400 m).
    config = CostConfig(kind=kind, distance_scale=operating_range / 2.5)
    good, bad = cost(GOOD, config), cost(BAD, config)
    assert good.total[0] < bad.total[0]
    # It is the information term that decides: the overhead weave is closer (smaller F2) and
    # turns as much (the same F3), but its windows cannot place the AUV along its track.
    assert good.f2[0] > bad.f2[0] and good.f3[0] == pytest.approx(bad.f3[0], rel=1e-6)
    assert np.sum(good.scaled[0, :, 0]) < np.sum(bad.scaled[0, :, 0])


def test_at_400_m_no_window_is_observable_and_the_approach_takes_over():
    """Why the planner does not rely on the cost there: 400 m from the AUV every window's CRLB
    is unobservable (F1' = 1 whatever the plan), so the cost ranks by distance and heading
    alone; beyond approach_range the planner closes instead (tests/test_planner_approach.py)."""
    from foa_planner.planner import APPROACH, Planner

    for centre in [(-400.0, 0.0), (400.0, 0.0), (0.0, 400.0), (280.0, 280.0)]:
        terms = cost(encounter(centre), CostConfig())
        np.testing.assert_array_equal(terms.scaled[0, :, 0], 1.0)
    state, past_p, past_v, _ = encounter((-400.0, 0.0))
    plan = Planner().step(X_HAT, state, past_p, past_v, 0.0, covariance=PRIOR)
    assert plan.mode == APPROACH
