"""The depth modem's packet loss: rates within binomial bounds, bursts for Gilbert-Elliott."""

import numpy as np
import pytest
from scipy.stats import binom

from auv_sim.modem import BernoulliLoss, GilbertElliottLoss, make_loss_model

N_PACKETS = 10_000


@pytest.mark.parametrize("p_loss", [0.0, 0.2, 1.0])
def test_bernoulli_loss_within_binomial_interval(p_loss):
    modem = BernoulliLoss(p_loss, np.random.default_rng(42))
    lost = sum(not modem.delivered() for _ in range(N_PACKETS))
    low, high = binom.interval(0.999, N_PACKETS, p_loss)
    assert low <= lost <= high


@pytest.mark.parametrize("p_loss", [0.0, 0.2, 1.0])
def test_gilbert_elliott_keeps_the_long_run_rate(p_loss):
    modem = GilbertElliottLoss(p_loss, 4.0, np.random.default_rng(7))
    losses = np.array([not modem.delivered() for _ in range(50 * N_PACKETS)])
    assert losses.mean() == pytest.approx(p_loss, abs=0.01)


def test_gilbert_elliott_loses_in_bursts():
    modem = GilbertElliottLoss(0.2, 4.0, np.random.default_rng(3))
    losses = np.array([not modem.delivered() for _ in range(100_000)])
    starts = np.flatnonzero(np.diff(np.concatenate([[0], losses.astype(int)])) == 1)
    ends = np.flatnonzero(np.diff(np.concatenate([losses.astype(int), [0]])) == -1)
    assert np.mean(ends - starts + 1) == pytest.approx(4.0, rel=0.05)
    # Independent losses at 0.2 would give runs of mean 1 / 0.8 = 1.25.


@pytest.mark.parametrize("p_loss", [-0.1, 1.5])
def test_bad_probability_refused(p_loss):
    with pytest.raises(ValueError):
        BernoulliLoss(p_loss, np.random.default_rng(0))
    with pytest.raises(ValueError):
        GilbertElliottLoss(p_loss, 3.0, np.random.default_rng(0))


def test_unknown_model_refused():
    with pytest.raises(ValueError, match="unknown modem loss model"):
        make_loss_model("smoke_signals", 0.2, 3.0, np.random.default_rng(0))
