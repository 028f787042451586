"""The truth acoustic channel from the AUV's pinger to the USV's hydrophone.

This is the simulator's truth, written separately from the estimator's model
(foa_model.measurement_model) on purpose, so that a bug in one cannot hide behind the
other (../shared/design/model.md). Differences from the estimator's model, by design:
- the ping leaves the AUV at t_e from p_u(t_e) with v_u(t_e), and reaches the USV at
  t_r = t_e + |p_s(t_r) - p_u(t_e)| / c, where the USV has moved on (solved by fixed point);
- each ping sees its own sound speed c = c0 + xi_c, xi_c ~ N(0, sigma_c^2);
- the FOA is f0 (c - v_s(t_r).e) / (c - v_u(t_e).e), e the unit vector along the ray, plus
  Gaussian noise of variance sigma^2(l) (eqs. 11-12, Thorp absorption).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def thorp_db_per_km(frequency_hz: float) -> float:
    """Thorp's absorption [dB/km] at frequency_hz."""
    khz2 = (frequency_hz * 1e-3) ** 2
    return 0.11 * khz2 / (1 + khz2) + 44 * khz2 / (4100 + khz2) + 2.75e-4 * khz2 + 0.003


def acoustic_noise_variance(distance: float, f0: float, k_e_db: float = -100.0, l0: float = 1.0,
                            beta: float = 2.0) -> float:
    """sigma^2(l) = K_E (l/l0)^beta L(f0)^(l - l0) in Hz^2, evaluated in dB (eqs. 11-12)."""
    db = k_e_db + beta * 10 * math.log10(distance / l0) + thorp_db_per_km(f0) * (distance - l0) / 1000
    return 10 ** (db / 10)


@dataclass(frozen=True)
class Reception:
    time: float            # t_r [s]
    frequency: float       # measured FOA [Hz]
    variance: float        # acoustic noise variance sigma^2(l) [Hz^2]
    noise_free: float      # the FOA before noise [Hz]
    distance: float        # ray length [m]
    sound_speed: float     # this ping's c [m/s]


class AcousticChannel:
    def __init__(self, carrier_frequency, sound_speed, sound_speed_std, rng, *, k_e_db=-100.0,
                 reference_distance=1.0, path_loss_exponent=2.0, propagation_delay=True, noise=True):
        self.f0 = float(carrier_frequency)
        self.c0 = float(sound_speed)
        self.sound_speed_std = float(sound_speed_std)
        self.k_e_db, self.l0, self.beta = float(k_e_db), float(reference_distance), float(path_loss_exponent)
        self.propagation_delay = bool(propagation_delay)
        self.noise = bool(noise)
        self._rng = rng

    def receive(self, t_emit, p_auv, v_auv, usv_position, usv_velocity) -> Reception:
        """The reception at the USV of the ping emitted at t_emit.

        usv_position(t), usv_velocity(t): the USV's motion after t_emit.
        """
        # Both draws happen for every ping, so the random sequence never depends on geometry.
        c = self.c0 + self._rng.normal(0.0, self.sound_speed_std) if self.sound_speed_std > 0 else self.c0
        unit_noise = self._rng.standard_normal()
        p_auv = np.asarray(p_auv, dtype=float)
        t_r = t_emit
        if self.propagation_delay:
            for _ in range(50):
                t_new = t_emit + float(np.linalg.norm(usv_position(t_r) - p_auv)) / c
                if abs(t_new - t_r) < 1e-13:
                    t_r = t_new
                    break
                t_r = t_new
        ray = usv_position(t_r) - p_auv
        distance = float(np.linalg.norm(ray))
        if distance <= 0:
            raise ValueError("AUV and USV coincide: no propagation direction")
        e = ray / distance
        g = self.f0 * (c - float(np.dot(usv_velocity(t_r), e))) / (c - float(np.dot(v_auv, e)))
        variance = acoustic_noise_variance(max(distance, self.l0), self.f0, self.k_e_db, self.l0, self.beta)
        f = g + math.sqrt(variance) * unit_noise if self.noise else g
        return Reception(t_r, f, variance, g, distance, c)
