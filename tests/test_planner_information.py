"""One information model: the planner counts the FOA noise the estimator counts.

The planner's FOA rows and variances (window_kernel.foa_row, behind both the windowed CRLB and
the posterior cost) equal the estimator's measurement model (FoaMeasurementModel.predict, i.e.
compiled.foa_measurement: acoustic + USV velocity + USV position + sound speed, with the
travel-time delay) on random geometries and GPS covariances; planner_node takes the GPS
covariances the messages carry, and the estimator's defaults where they carry none, as
estimator_node does; and its defaults are the estimator's and usv_sim's."""

import math

import numpy as np
import pytest

from foa_model import measurement_model as mm
from foa_planner import prediction
from foa_planner import window_kernel as kernel
from foa_planner.cost import CostConfig, settings

SEEDS = range(25)


def _geometry(rng):
    p_u = rng.uniform(-400, 400, 3) * [1, 1, 0] + [0, 0, -rng.uniform(20, 250)]
    v_u = rng.normal(0, 1.5, 3) * [1, 1, 0.1]
    p_s = rng.uniform(-400, 400, 3) * [1, 1, 0] + [0, 0, rng.normal(0, 0.3)]
    v_s = rng.normal(0, 2.0, 3) * [1, 1, 0.05]
    return np.concatenate([p_u, v_u]), p_s, v_s


def _covariance(rng, scale):
    A = rng.normal(size=(3, 3)) * scale
    return A @ A.T + np.eye(3) * scale ** 2


def _planner_row(cfg, x_row, p_s, v_s, cov_p, cov_v):
    s = settings(cfg, 0.0)
    jac = np.empty(6)
    ok, R = kernel._row(s, x_row, p_s, v_s, cov_p, cov_v, np.empty(3), np.empty(3), jac, np.empty(3))
    assert ok
    return jac, R


@pytest.mark.parametrize("seed", SEEDS)
def test_planner_foa_variance_is_the_estimators(seed):
    rng = np.random.default_rng(seed)
    x, p_s, v_s = _geometry(rng)
    cov_p, cov_v = _covariance(rng, rng.uniform(0.3, 3.0)), _covariance(rng, rng.uniform(0.01, 0.2))
    f0 = float(rng.uniform(8000, 15000))
    cfg = CostConfig(carrier_frequency=f0, sound_speed=float(rng.uniform(1450, 1550)),
                     sound_speed_std=float(rng.uniform(0, 3)))
    estimator = mm.FoaMeasurementModel(sound_speed=cfg.sound_speed, sound_speed_std=cfg.sound_speed_std)
    _, h, R = estimator.predict(x, 0.0, p_s, v_s, f0, 0.0, cov_p, cov_v)
    jac, ours = _planner_row(cfg, x, p_s, v_s, cov_p, cov_v)
    assert ours == pytest.approx(R, rel=1e-14)
    np.testing.assert_allclose(jac, h, rtol=1e-12, atol=1e-15)
    # The nuisance terms are most of it: without them the variance is the acoustic one alone.
    _, acoustic = _planner_row(cfg, x, p_s, v_s, np.zeros((3, 3)), np.zeros((3, 3)))
    acoustic_only = CostConfig(carrier_frequency=f0, sound_speed=cfg.sound_speed, sound_speed_std=0.0)
    _, bare = _planner_row(acoustic_only, x, p_s, v_s, np.zeros((3, 3)), np.zeros((3, 3)))
    distance = np.linalg.norm(p_s - (x[:3] - np.linalg.norm(p_s - x[:3]) / cfg.sound_speed * x[3:]))
    assert bare == pytest.approx(float(mm.foa_noise_variance(distance, f0)), rel=1e-9)
    assert R > 100 * bare and acoustic >= bare


@pytest.mark.parametrize("seed", range(8))
def test_planner_rows_of_a_window_are_the_estimators_rows(seed):
    """A row taken tau seconds from the reference state (the windowed CRLB's past rows) is the
    estimator's foa_measurement(x, tau) row and variance (a straight AUV), and for a turning
    AUV the estimator's row at the turned state carried back through the turn."""
    rng = np.random.default_rng(100 + seed)
    x, p_s, v_s = _geometry(rng)
    cov_p, cov_v = np.diag([1.0, 1.0, 4.0]), np.eye(3) * 0.05 ** 2
    cfg = CostConfig()
    estimator = mm.FoaMeasurementModel()
    taus = np.array([-21.0, -6.0, 0.0, 9.0])
    for turn_rate in (0.0, 0.05):
        s = settings(cfg, turn_rate)
        rows, ok = kernel.past_information(s, x, taus, np.tile(p_s, (4, 1)), np.tile(v_s, (4, 1)), cov_p, cov_v)
        assert ok
        for tau, info in zip(taus, rows):
            x_row = prediction.predict_auv(x, turn_rate, [tau])[0]
            _, h, R = estimator.predict(x_row, 0.0, p_s, v_s, cfg.carrier_frequency, 0.0, cov_p, cov_v)
            h = h @ prediction.transition(tau, turn_rate)
            np.testing.assert_allclose(info, np.outer(h, h) / R, rtol=1e-9, atol=1e-15)
            if turn_rate == 0.0:
                _, h_cv, R_cv = estimator.predict(x, tau, p_s, v_s, cfg.carrier_frequency, 0.0, cov_p, cov_v)
                assert R == pytest.approx(R_cv, rel=1e-12)
                np.testing.assert_allclose(h, h_cv, rtol=1e-9, atol=1e-12)


def test_defaults_are_the_estimators_and_the_gps_reports():
    from foa_estimator.node import PARAMS as EST
    from foa_planner.node import PARAMS as PLAN
    from usv_sim.node import PARAMS as USV

    est = {p.name: p.default for p in EST}
    plan = {p.name: p.default for p in PLAN}
    usv = {p.name: p.default for p in USV}
    for name in ("sound_speed", "sound_speed_std", "default_gps_position_std", "default_gps_velocity_std"):
        assert plan[name] == est[name], name
    cfg = CostConfig()
    assert cfg.sound_speed_std == est["sound_speed_std"] and cfg.min_variance == 1e-12
    # The core's fallback covariances are what usv_sim's GPS reports (and the estimator uses).
    h, v = usv["gps_horizontal_std"] ** 2, usv["gps_vertical_std"] ** 2
    assert cfg.usv_position_variance == pytest.approx((h, h, v))
    assert cfg.usv_velocity_variance == pytest.approx((usv["gps_velocity_std"] ** 2,) * 3)
    assert plan["acoustic_only"] is False


def test_node_takes_the_gps_covariances_as_the_estimator_does(ros_context):
    from geometry_msgs.msg import TwistWithCovarianceStamped
    from sensor_msgs.msg import NavSatFix, NavSatStatus

    from foa_planner.node import PlannerNode
    from usv_sim.gps import Gps

    node = PlannerNode(context=ros_context)
    try:
        gps = Gps(node.params["datum"], 1.5, 3.0, 0.07, np.random.default_rng(0))
        fix = NavSatFix()
        fix.status.status = NavSatStatus.STATUS_FIX
        fix.latitude, fix.longitude, fix.altitude = (float(v) for v in gps.to_geodetic([10.0, 20.0, 0.0]))
        fix.position_covariance = gps.position_covariance()
        fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
        vel = TwistWithCovarianceStamped()
        vel.twist.twist.linear.x = 2.0
        vel.twist.covariance = gps.velocity_covariance()
        node._on_fix(fix)
        node._on_vel(vel)
        # (usv_height sea_surface, the default: the vertical is usv_heave_std's 2 m, not the GNSS's 3 m)
        np.testing.assert_allclose(node._position_cov, np.diag([1.5 ** 2, 1.5 ** 2, 2.0 ** 2]))
        np.testing.assert_allclose(node._velocity_cov, np.eye(3) * 0.07 ** 2)
        # Without covariances: the estimator's defaults (2 m, 0.1 m/s), counted.
        fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_UNKNOWN
        vel.twist.covariance = [0.0] * 36
        node._on_fix(fix)
        node._on_vel(vel)
        np.testing.assert_allclose(node._position_cov, np.diag([4.0, 4.0, 2.0 ** 2]))
        np.testing.assert_allclose(node._velocity_cov, np.eye(3) * 0.01)
        assert node.counters["gps_covariance_defaulted"] == 2
    finally:
        node.destroy_node()


def test_effective_noise_changes_the_ranking_scale():
    """With the estimator's noise a window's CRLB is ~300x the acoustic-only one (the factor
    the issue measured in sigma): the paper's F1 ranks geometries for a sensor we do not have."""
    from foa_planner.cost import TrajectoryCost

    x_hat = np.array([0.0, 0.0, -100.0, 2.0, 0.0, 0.0])
    t = np.arange(-7, 0) * 3.0
    past = np.stack([2.0 * t - 40.0, 30.0 * np.sin(2 * math.pi * t / 60.0), np.zeros(7)], axis=-1)
    vel = np.gradient(past, 3.0, axis=0)
    u = np.tile([2.1, 0.1], (1, 6, 1))
    effective = TrajectoryCost(x_hat, [-40.0, 0.0, 0.0, 0.5], past, vel, CostConfig(normalise=False))(u)
    bare_cfg = CostConfig(normalise=False, sound_speed_std=0.0, model_delay=False)
    zero = np.zeros((3, 3))
    bare = TrajectoryCost(x_hat, [-40.0, 0.0, 0.0, 0.5], past, vel, bare_cfg, usv_position_cov=zero,
                          usv_velocity_cov=zero)(u)
    ratio = effective.per_step[0, :, 0] / bare.per_step[0, :, 0]
    assert np.all(ratio > 50), ratio
