"""Synthetic estimator inputs from the simulators' own cores (truth, channel, GPS), without
ROS: a moving USV around a moving AUV, with every noise source switchable."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from auv_sim.kinematics import AuvTruth, TurnProfile
from foa_estimator import DepthObservation, FoaObservation
from usv_sim.acoustic_channel import AcousticChannel
from usv_sim.kinematics import Heave, UsvTruth


@dataclass
class Scenario:
    steps: int = 80
    t0: float = 3.0
    seed: int = 0
    auv_start: tuple = (40.0, 80.0, -100.0, 1.6, 1.2, 0.0)
    auv_turn: tuple = ()
    auv_accel_variance: float = 0.0
    usv_start: tuple = (-60.0, -40.0, 0.3)
    usv_speed: float = 2.3
    usv_turn_rate: float = 0.06
    usv_pattern: str = "circle"          # circle | straight | zigzag | straight_then_zigzag | orbit
    orbit_radius: float = 80.0           # orbit: circle around the moving AUV [m]
    orbit_rate: float = 0.03             # orbit: angular rate around it [rad/s]
    straight_steps: int = 12             # for straight_then_zigzag
    usv_accel_variance: float = 0.0
    heave_amplitude: float = 0.0
    foa_noise: bool = False
    sound_speed_std: float = 0.0
    delay: bool = True
    gps_position_std: float = 0.0
    gps_velocity_std: float = 0.0
    depth_std: float = 0.1
    depth_loss: float = 0.0
    f0: float = 10000.0

    def _orbit_command(self, t, auv_state, usv):
        """Speed and turn rate that steer the USV onto a circle around the moving AUV."""
        ang = self.orbit_rate * t
        target = auv_state[:2] + self.orbit_radius * np.array([np.cos(ang), np.sin(ang)])
        v_des = auv_state[3:5] + self.orbit_radius * self.orbit_rate * np.array([-np.sin(ang), np.cos(ang)])
        v_des = v_des + 0.05 * (target - np.array([usv.x, usv.y]))
        heading_error = np.angle(np.exp(1j * (np.arctan2(v_des[1], v_des[0]) - usv.psi)))
        return float(min(np.linalg.norm(v_des), 4.0)), float(np.clip(heading_error / self.t0, -0.3, 0.3))

    def run(self):
        """Returns (list of FoaObservation, list of DepthObservation, truth (K, 6) at FOA times)."""
        rng = np.random.default_rng(self.seed)
        auv = AuvTruth(np.array(self.auv_start), TurnProfile(self.auv_turn), self.auv_accel_variance, rng)
        usv = UsvTruth(*self.usv_start, Heave(self.heave_amplitude, 8.0, 0.0), self.usv_accel_variance, rng)
        channel = AcousticChannel(self.f0, 1500.0, self.sound_speed_std, rng, propagation_delay=self.delay,
                                  noise=self.foa_noise)
        pos_cov = np.eye(3) * max(self.gps_position_std, 0.0) ** 2
        vel_cov = np.eye(3) * max(self.gps_velocity_std, 0.0) ** 2
        foas, depths, truth = [], [], []
        self.gps_samples = []   # (t, measured position, measured velocity) at 1 Hz
        gps_rng = np.random.default_rng([self.seed, 1])   # own stream: the rest stays as it was
        for k in range(self.steps):
            t = k * self.t0
            if k:
                auv.step(t)
                usv.step(t)
            if self.usv_pattern == "orbit":
                usv.apply(*self._orbit_command(t, auv.state, usv))
            elif self.usv_pattern == "circle":
                usv.apply(self.usv_speed, self.usv_turn_rate)
            elif self.usv_pattern == "straight" or (self.usv_pattern == "straight_then_zigzag"
                                                    and k < self.straight_steps):
                usv.apply(self.usv_speed, 0.0)
            else:
                usv.apply(self.usv_speed, self.usv_turn_rate if (k // 10) % 2 == 0 else -self.usv_turn_rate)
            for sub in range(int(round(self.t0))):
                ts = t + sub
                self.gps_samples.append((ts, usv.position(ts) + gps_rng.normal(0, 1, 3) * self.gps_position_std,
                                         usv.velocity(ts) + gps_rng.normal(0, 1, 3) * self.gps_velocity_std))
            rec = channel.receive(t, auv.state[:3], auv.state[3:], usv.position, usv.velocity)
            p_meas = usv.position(rec.time) + rng.normal(0, 1, 3) * self.gps_position_std
            v_meas = usv.velocity(rec.time) + rng.normal(0, 1, 3) * self.gps_velocity_std
            foas.append(FoaObservation(rec.time, rec.frequency, self.f0, rec.variance, p_meas, v_meas,
                                       pos_cov, vel_cov, sequence=k))
            x_at_reception = auv.state.copy()
            x_at_reception[:3] += x_at_reception[3:] * (rec.time - t)
            truth.append(x_at_reception)
            if rng.random() >= self.depth_loss:
                depths.append(DepthObservation(t, float(-auv.state[2] + rng.normal(0, self.depth_std)),
                                               self.depth_std ** 2, sequence=k))
        return foas, depths, np.array(truth)


def feed(tracker, foas, depths):
    """Feed observations in time order (depth before the FOA of the same step)."""
    estimates = []
    for k, foa in enumerate(foas):
        for d in depths:
            if foa.time - 3.0 < d.time <= foa.time and d.sequence == foa.sequence:
                tracker.add_depth(d)
        estimates.append(tracker.add_foa(foa))
    return estimates
