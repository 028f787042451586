"""The heading-change motion model (foa_model.compiled.cv_predict_heading, the IMM's
cv_heading): its acceleration noise acts across the AUV's course alone, so it predicts the
speed as tightly as the steady model and the heading as loosely as the manoeuvre model; the
estimator refuses an along-course noise list that does not fit its models."""

import math

import numpy as np
import pytest

from foa_estimator import EstimatorConfig
from foa_estimator import imm
from foa_model import compiled


def _state(course):
    x = np.array([10.0, -5.0, -80.0, 2.0 * math.cos(course), 2.0 * math.sin(course), 0.0])
    rng = np.random.default_rng(3)
    a = rng.normal(size=(6, 6))
    return x, a @ a.T * 0.1 + np.eye(6)


@pytest.mark.parametrize("course", [0.0, 0.7, 2.5, -1.9])
def test_noise_across_the_course_only(course):
    x, P = _state(course)
    dt, across, along = 3.0, 1e-2, 1e-5
    _, P_heading = compiled.cv_predict_heading(x, P, dt, across, along)
    _, P_along = compiled.cv_predict(x, P, dt, along)
    Q = P_heading - P_along
    t = np.array([math.cos(course), math.sin(course)])
    n = np.array([-t[1], t[0]])
    # velocity block: the extra noise is across * dt^2 on the across-course axis, nothing along
    V = Q[3:5, 3:5]
    assert n @ V @ n == pytest.approx(across * dt * dt - along * dt * dt, rel=1e-12)
    assert t @ V @ t == pytest.approx(0.0, abs=1e-15)
    P_iso = compiled.cv_predict(x, P, dt, across)[1]
    # across the course it equals the isotropic model at `across`, along it the one at `along`
    assert n @ P_heading[3:5, 3:5] @ n == pytest.approx(n @ P_iso[3:5, 3:5] @ n, rel=1e-12)
    assert t @ P_heading[3:5, 3:5] @ t == pytest.approx(t @ P_along[3:5, 3:5] @ t, rel=1e-12)
    assert np.all(np.linalg.eigvalsh(0.5 * (P_heading + P_heading.T)) > 0)
    # vertical: the along value
    assert P_heading[5, 5] == pytest.approx(P_along[5, 5], rel=1e-12)


def test_equal_noises_are_the_isotropic_prediction():
    x, P = _state(0.4)
    a = compiled.cv_predict_heading(x, P, 2.0, 1e-3, 1e-3)
    b = compiled.cv_predict(x, P, 2.0, 1e-3)
    np.testing.assert_allclose(a[0], b[0])
    np.testing.assert_allclose(a[1], b[1], rtol=1e-13, atol=1e-15)


def test_an_almost_still_auv_gets_the_across_noise_on_both_horizontal_axes():
    x, P = _state(0.0)
    x[3:5] = [0.01, 0.02]
    P_h = compiled.cv_predict_heading(x, P, 3.0, 1e-2, 1e-5)[1]
    P_iso = compiled.cv_predict(x, P, 3.0, 1e-2)[1]
    np.testing.assert_allclose(P_h[:2, :2], P_iso[:2, :2])
    np.testing.assert_allclose(P_h[3:5, 3:5], P_iso[3:5, 3:5])


def test_turn_model_split_keeps_the_turn_rate_block():
    x, P = _state(1.1)
    x7, P7 = np.append(x, 0.03), np.pad(P, (0, 1))
    P7[6, 6] = 4e-4
    a = compiled.ct_predict_heading(x7, P7, 3.0, 1e-4, 1e-5, 5e-6)
    b = compiled.ct_predict(x7, P7, 3.0, 1e-5, 5e-6)
    np.testing.assert_allclose(a[0], b[0])
    assert a[1][6, 6] == pytest.approx(b[1][6, 6])
    assert np.all(np.linalg.eigvalsh(0.5 * (a[1] + a[1].T)) > 0)


def test_the_default_imm_has_a_heading_model_and_it_predicts_with_the_split():
    cfg = EstimatorConfig()
    mot = imm.motion(cfg)
    j = mot.names.index("cv_heading")
    assert mot.along_variances[j] < mot.accel_variances[j]
    x, P = _state(0.3)
    means = np.zeros((mot.size, 7))
    covs = np.zeros((mot.size, 7, 7))
    means[:, :6], covs[:, :6, :6] = x, P
    covs[:, 6, 6] = 4e-4
    mu = np.full(mot.size, 1.0 / mot.size)
    # every model kept (no switching: a sojourn of 1e9 s), so model j predicts from (x, P)
    _, xs, Ps = imm.mix_predict(means, covs, mu, np.full(mot.size, 1e9), 3.0, mot.accel_variances,
                                mot.turn_rate_noises, 4e-4, 1e-12, mot.turn_rate_prior_means, mot.along_variances)
    expected = compiled.cv_predict_heading(x, P, 3.0, mot.accel_variances[j], mot.along_variances[j])[1]
    np.testing.assert_allclose(Ps[j][:6, :6], compiled.make_pd(expected, 1e-12), rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("along, message", [
    ((1e-5, 1e-4), "one entry per model"),
    ((1e-5, 1e-4, 1e-4, 1e-2, 2e-2), "<= its imm_accel_noise_variances entry"),
    ((1e-5, 1e-4, 1e-4, 1e-2, -1e-5), ">= 0"),
    ((1e-5, 1e-4, 1e-4, 1e-2, math.nan), ">= 0"),
])
def test_bad_along_course_noises_are_refused(along, message):
    with pytest.raises(ValueError, match=message):
        EstimatorConfig(imm_along_accel_noise_variances=along).validate()


@pytest.mark.parametrize("along", [(), (0.0, 0.0, 0.0, 0.0, 0.0)])
def test_no_along_course_noises_means_every_model_isotropic(along):
    cfg = EstimatorConfig(imm_along_accel_noise_variances=along)
    cfg.validate()
    mot = imm.motion(cfg)
    np.testing.assert_array_equal(mot.along_variances, mot.accel_variances)


def test_a_zero_entry_follows_its_model_s_accel_noise():
    # lowering the manoeuvre model's noise needs no change of the along list (its entry is 0)
    cfg = EstimatorConfig(imm_accel_noise_variances=(1e-5, 1e-4, 1e-4, 5e-3, 1e-2))
    cfg.validate()
    mot = imm.motion(cfg)
    assert mot.along_variances[3] == 5e-3 and mot.along_variances[4] == 1e-5


def test_the_batch_hand_over_seeds_the_heading_model_on_every_axis():
    """At the end of the batch phase each model starts from the fit plus the process noise the
    batch's span adds at its imm_accel_noise_variances entry (FoaTracker._seed_models), on
    every axis for cv_heading too (its split is for its predictions; seeded split, a diving
    foreign AUV was never covered: FoaTracker._model_batch_noises says so)."""
    from foa_estimator import FoaTracker
    from foa_model.motion import accumulated_process_noise

    cfg = EstimatorConfig(init_accel_noise_variance=1e-6)
    tracker = FoaTracker(cfg)
    mot = imm.motion(cfg)
    times = np.arange(0.0, 36.0, 3.0)
    noises = dict(tracker._model_batch_noises(times))
    heading = mot.names.index("cv_heading")
    np.testing.assert_allclose(noises[heading], accumulated_process_noise(times, mot.accel_variances[heading] - 1e-6),
                               rtol=1e-12, atol=1e-15)
