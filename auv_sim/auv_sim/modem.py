"""The acoustic modem's packet loss: Bernoulli (independent) or Gilbert-Elliott (bursts).

Pure numpy. Both keep the long-run loss rate at P_l; the burst model loses packets in runs of
mean length `mean_burst_length` (a two-state Markov chain: good state delivers, bad state
loses), which is closer to a real acoustic link.
"""

from __future__ import annotations

import numpy as np


class BernoulliLoss:
    def __init__(self, loss_probability: float, rng: np.random.Generator):
        if not 0.0 <= loss_probability <= 1.0:
            raise ValueError(f"loss probability must be in [0, 1], got {loss_probability}")
        self.loss_probability = float(loss_probability)
        self._rng = rng

    def delivered(self) -> bool:
        return bool(self._rng.random() >= self.loss_probability)


class GilbertElliottLoss:
    def __init__(self, loss_probability: float, mean_burst_length: float, rng: np.random.Generator):
        if not 0.0 <= loss_probability <= 1.0:
            raise ValueError(f"loss probability must be in [0, 1], got {loss_probability}")
        if mean_burst_length < 1.0:
            raise ValueError(f"mean burst length must be >= 1 packet, got {mean_burst_length}")
        self.loss_probability = float(loss_probability)
        self._rng = rng
        self.p_bad_to_good = 1.0 / mean_burst_length
        if loss_probability >= 1.0:  # a dead link: never leaves the bad state
            self.p_good_to_bad, self.p_bad_to_good = 1.0, 0.0
        else:
            # stationary P(bad) = p_gb / (p_gb + p_bg) = P_l
            self.p_good_to_bad = min(1.0, loss_probability / (1.0 - loss_probability) * self.p_bad_to_good)
        self.bad = bool(rng.random() < loss_probability)

    def delivered(self) -> bool:
        if self.bad:
            self.bad = self._rng.random() >= self.p_bad_to_good
        else:
            self.bad = self._rng.random() < self.p_good_to_bad
        return not self.bad


def make_loss_model(kind: str, loss_probability: float, mean_burst_length: float, rng):
    if kind == "bernoulli":
        return BernoulliLoss(loss_probability, rng)
    if kind == "gilbert_elliott":
        return GilbertElliottLoss(loss_probability, mean_burst_length, rng)
    raise ValueError(f"unknown modem loss model '{kind}' (bernoulli or gilbert_elliott)")
