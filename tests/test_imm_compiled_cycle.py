"""The IMM's compiled cycle (foa_estimator.imm.step_compiled, the tracker's path for the iterated
and the plain EKF) gives the numbers of its generic cycle (imm.step: per model, the updater's
own depth and FOA updates): a whole seeded track through a turn, estimate by estimate, and one
mode through an FOA that is gated, or undefined at one model's prior. Seeded, a few seconds."""

import dataclasses
import math

import numpy as np
import pytest

from foa_estimator import EstimatorConfig, FoaTracker, imm
from foa_estimator.types import FoaObservation, GaussianHypothesis
from foa_estimator.updaters import ExtendedKalmanUpdater, IteratedKalmanUpdater, RollingSequentialUpdater
from scenario import Scenario, feed


class _GenericIterated(IteratedKalmanUpdater):
    """The iterated EKF without kernel_args: the tracker runs the IMM's generic cycle."""

    @property
    def kernel_args(self):
        return None


class _GenericEkf(ExtendedKalmanUpdater):
    @property
    def kernel_args(self):
        return None


GENERIC = {"iterated_ekf": _GenericIterated, "ekf": _GenericEkf}


def _turning_track():
    # A 90 deg turn at 0.03 rad/s after a straight leg, depth reports with losses, every 15th
    # of them 30 m off (an outlier the depth gate rejects): the models take turns in the lead
    # and the depth reports are applied and gated.
    foas, depths, truth = Scenario(steps=130, seed=4, auv_turn=((150.0, 0.0), (52.0, 0.03), (1e6, 0.0)),
                                   foa_noise=True, sound_speed_std=1.0, gps_position_std=0.5, gps_velocity_std=0.02,
                                   auv_accel_variance=1e-6, depth_loss=0.2, usv_pattern="orbit").run()
    depths = [dataclasses.replace(d, depth=d.depth + 30.0) if k % 15 == 7 else d for k, d in enumerate(depths)]
    return foas, depths, truth


def _feed(tracker, foas, depths):
    """tests/scenario.feed, one FOA at a time: (estimates, the track's turn rate after each)."""
    estimates, rates = [], []
    for k in range(len(foas)):
        estimates += feed(tracker, foas[k:k + 1], depths)
        rates.append(tracker.turn_rate())
    return estimates, rates


@pytest.mark.parametrize("method", ["iterated_ekf", "ekf"])
def test_compiled_cycle_equals_the_generic_one_over_a_turning_track(method, monkeypatch):
    foas, depths, _ = _turning_track()
    cfg = EstimatorConfig(method=method, motion_model="imm")
    fast = FoaTracker(cfg)
    generic = FoaTracker(cfg)
    generic.updater = GENERIC[method](generic.updater.model, cfg)
    assert fast.updater.kernel_args is not None and generic.updater.kernel_args is None
    calls = {"compiled": 0, "generic": 0}
    for name, key in (("step_compiled", "compiled"), ("step", "generic")):
        original = getattr(imm, name)

        def counted(*args, _original=original, _key=key):
            calls[_key] += 1
            return _original(*args)

        monkeypatch.setattr(imm, name, counted)
    a, rates = _feed(fast, foas, depths)
    n_fast = calls["compiled"]
    assert calls["generic"] == 0 and n_fast > 50          # the fast track took the compiled cycle only
    b, _ = _feed(generic, foas, depths)
    assert calls["compiled"] == n_fast and calls["generic"] == n_fast
    compared = 0
    for ea, eb in zip(a, b):
        assert (ea is None) == (eb is None)
        if ea is None or ea.x is None:
            continue
        compared += 1
        assert (ea.status, ea.reason, ea.accepted, ea.hypotheses, ea.num_depth) == \
            (eb.status, eb.reason, eb.accepted, eb.hypotheses, eb.num_depth)
        np.testing.assert_allclose(ea.x, eb.x, rtol=0, atol=1e-9)
        np.testing.assert_allclose(ea.P, eb.P, rtol=1e-9, atol=1e-12)
        assert ea.nis == pytest.approx(eb.nis, rel=1e-9) or (math.isnan(ea.nis) and math.isnan(eb.nis))
    assert compared > 50
    for ha, hb in zip(fast.state.hypotheses, generic.state.hypotheses, strict=True):
        np.testing.assert_allclose(ha.model_probabilities, hb.model_probabilities, rtol=0, atol=1e-12)
        np.testing.assert_allclose(ha.model_means, hb.model_means, rtol=0, atol=1e-9)
        assert ha.log_weight == pytest.approx(hb.log_weight, rel=1e-12)
    assert fast.counters_all == generic.counters_all
    assert fast.counters["depth_gated_outlier"] > 0         # the depth gate was exercised
    # The track went through the turn on its turn model: the cycle's turn branch was exercised.
    assert max(np.abs(rates)) > 0.015


class _Depth:
    def __init__(self, time, depth, variance):
        self.time, self.depth, self.variance = time, depth, variance


def _mode_and_predictions(cfg):
    mot = imm.motion(cfg)
    A = np.random.default_rng(2).normal(size=(6, 6))
    h = GaussianHypothesis(np.array([10.0, 20.0, -50.0, 1.0, 0.5, 0.0]), A @ A.T + np.eye(6), -3.0)
    means, covs, mu = imm._models_of(h, mot)
    _, xs, _ = imm.mix_predict(means, covs, mu, mot.sojourn, 2.0, mot.accel_variances, mot.turn_rate_noises,
                               mot.turn_rate_prior_std ** 2, cfg.min_variance, mot.turn_rate_prior_means,
                               mot.along_variances)
    return mot, h, xs


def _foa(p_s, frequency):
    return FoaObservation(time=100.0, frequency=frequency, carrier_frequency=10000.0, variance=0.0,
                          usv_position=np.asarray(p_s, dtype=float), usv_velocity=np.array([1.0, 0.5, 0.0]),
                          usv_position_cov=np.eye(3) * 0.25, usv_velocity_cov=np.eye(3) * 4e-4)


def _both(cfg, mot, h, obs, depth_reports):
    """(compiled, generic) results of mode h through obs after depth_reports [(time, depth, variance)]."""
    updater = FoaTracker(cfg).updater
    rows = np.array([(t - obs.time, -d, v) for t, d, v in depth_reports], dtype=float).reshape(-1, 3)
    compiled = imm.step_compiled(mot, h, 2.0, rows, updater.depth_gate, cfg.min_variance, obs.packed,
                                 updater.kernel_args, cfg.consistency_window, cfg.min_variance)

    def depth(x, P, count):
        used = 0
        for t, d, v in depth_reports:
            x, P, ok = updater.depth_update(x, P, _Depth(t, d, v), obs.time)
            used += ok
        return x, P, used

    generic = imm.step(mot, h, 2.0, depth, lambda x, P: updater.update(x, P, obs, [obs], obs.time),
                       cfg.consistency_window, cfg.min_variance)
    return compiled, generic


@pytest.mark.parametrize("kind", ["accepted", "gated", "undefined"])
def test_compiled_cycle_equals_the_generic_one_for_one_mode(kind):
    cfg = EstimatorConfig(motion_model="imm")
    mot, h, xs = _mode_and_predictions(cfg)
    # undefined: the USV exactly at the steady model's predicted position (no depth report
    # moves it), where the FOA model is undefined; defined at the other models' predictions.
    p_s = xs[0, :3].copy() if kind == "undefined" else np.array([90.0, -40.0, 0.0])
    reports = [] if kind == "undefined" else [(99.5, 50.3, 0.01), (99.9, 80.0, 0.01)]   # the second one gated
    # accepted: near the FOA the steady model predicts; gated: 1 kHz off it.
    frequency = 10000.0 if kind == "undefined" else \
        updater_prediction(cfg, xs[0, :6], _foa(p_s, 0.0)) + (0.05 if kind == "accepted" else 1000.0)
    compiled, generic = _both(cfg, mot, h, _foa(p_s, frequency), reports)
    (new_a, out_a, used_a, gated_a), (new_b, out_b, used_b) = compiled, generic
    assert out_a.outcome == out_b.outcome == kind
    assert used_a == used_b == (0 if kind == "undefined" else 1)
    assert gated_a == (0 if kind == "undefined" else 1)
    np.testing.assert_allclose(new_a.x, new_b.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(new_a.P, new_b.P, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(new_a.model_means, new_b.model_means, rtol=0, atol=1e-9)
    np.testing.assert_allclose(new_a.model_covariances, new_b.model_covariances, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(new_a.model_probabilities, new_b.model_probabilities, rtol=0, atol=1e-12)
    assert new_a.log_weight == pytest.approx(new_b.log_weight, rel=1e-12)
    np.testing.assert_allclose(new_a.nis, new_b.nis, rtol=1e-12)
    assert out_a.nis == pytest.approx(out_b.nis, rel=1e-12) or (math.isnan(out_a.nis) and math.isnan(out_b.nis))
    if kind == "undefined":
        # (undefined at the CV models' common prediction only: the turn models' is elsewhere)
        updater, obs = FoaTracker(cfg).updater, _foa(p_s, frequency)
        assert [updater.update(xs[j, :6].copy(), np.eye(6), obs, [obs], obs.time).outcome for j in range(4)] == \
            ["undefined", "accepted", "accepted", "undefined"]
        # No information from the FOA: the probabilities are the predicted ones, the weight unchanged.
        assert new_a.log_weight == h.log_weight and math.isnan(out_a.nis)
    else:
        assert not np.allclose(new_a.model_means[:, :6], xs[:, :6])     # the depth report moved every model


def updater_prediction(cfg, x, obs):
    """The FOA the updater's model predicts at x for obs (the FOA's own time)."""
    updater = FoaTracker(cfg).updater
    g, _, _ = updater.model.predict(x, 0.0, obs.usv_position, obs.usv_velocity, obs.carrier_frequency, obs.variance,
                                    obs.usv_position_cov, obs.usv_velocity_cov)
    return float(g)


def test_the_rolling_sequential_ekf_keeps_the_generic_cycle():
    # Its update is not the compiled kernel: no kernel_args, the tracker runs imm.step.
    cfg = EstimatorConfig(method="rolling_sequential_ekf", motion_model="imm")
    assert isinstance(FoaTracker(cfg).updater, RollingSequentialUpdater)
    assert FoaTracker(cfg).updater.kernel_args is None
