"""The interacting multiple model (motion_model "imm", foa_estimator.imm): equal to the plain
filter with one model, valid probabilities under gated FOAs, switching to the coordinated-turn
model through a turn and back, the error inside 3 sigma through 90 and 180 deg turns at turn
rates the model was not set to, and the model probabilities and turn rate in the published
AuvStateEstimate and on /diagnostics.

Seeded, each test a few seconds. The turn truth: tests/scenario.py with auv_turn (a
coordinated turn, auv_sim TurnProfile: the simulator's own kinematics), an AUV at 2 m/s, the
USV orbiting it at 80 m, FOA/sound-speed/GPS noise as in the consistency test.
"""

import dataclasses
import math

import numpy as np
import pytest
from scipy.stats import chi2

from foa_estimator import EstimatorConfig, FoaTracker
from foa_estimator import imm
from foa_estimator.types import GaussianHypothesis
from foa_estimator.updaters import GATED, UpdateOutcome
from scenario import Scenario, feed

T0 = 3.0
PRE = 150.0          # straight before the turn [s] (the batch phase ends by ping ~25)
RATE = 0.03          # turn rate [rad/s]
SWITCH_PINGS = 6     # the turn and manoeuvre models take over (> 0.5) within this many pings of the turn's start
BACK_PINGS = 10      # ... and the steady model (> 0.5) within this many pings of its end


def _turn_case(degrees, seed=0, rate=RATE):
    duration = math.radians(degrees) / abs(rate)
    steps = int((PRE + duration + 90.0) / T0)
    scenario = Scenario(steps=steps, seed=seed, auv_turn=((PRE, 0.0), (duration, rate), (1e6, 0.0)), foa_noise=True,
                        sound_speed_std=1.0, gps_position_std=0.5, gps_velocity_std=0.02, auv_accel_variance=1e-6,
                        depth_loss=0.2, usv_pattern="orbit")
    foas, depths, truth = scenario.run()
    return foas, depths, truth, PRE / T0, (PRE + duration) / T0


def _run(config, foas, depths):
    tracker = FoaTracker(config)
    rows = []
    for k, foa in enumerate(foas):
        for d in depths:
            if foa.time - T0 < d.time <= foa.time and d.sequence == foa.sequence:
                tracker.add_depth(d)
        estimate = tracker.add_foa(foa)
        rows.append((estimate, tracker.model_probabilities(), tracker.state.batch, tracker.manoeuvre_probability(),
                     tracker.turn_rate()))
    return tracker, rows


@pytest.mark.parametrize("degrees, rate", [(90, RATE), (180, -0.02)])
def test_turn_switches_to_the_turn_model_and_back(degrees, rate):
    foas, depths, truth, start, end = _turn_case(degrees, rate=rate)
    _, rows = _run(EstimatorConfig(motion_model="imm", sound_speed_std=1.0), foas, depths)
    names = EstimatorConfig().imm_model_names
    turns = [names.index("turn_left"), names.index("turn_right")]
    manoeuvre = {k: row[3] for k, row in enumerate(rows) if row[0] is not None and not row[2]}
    assert all(abs(sum(rows[k][1][1]) - 1.0) < 1e-9 and rows[k][1][0] == names for k in manoeuvre)
    straight = [manoeuvre[k] for k in manoeuvre if k < start - 2]
    assert straight and np.median(straight) < 0.1, f"steady leg: manoeuvre probability {np.median(straight):.2f}"
    onset = [k for k in manoeuvre if start <= k <= start + SWITCH_PINGS and manoeuvre[k] > 0.5]
    assert onset, (f"no switch to the turn/manoeuvre models within {SWITCH_PINGS} pings of the turn at ping "
                   f"{start:.0f}: {[round(manoeuvre.get(k, -1), 2) for k in range(int(start), int(start) + SWITCH_PINGS + 1)]}")
    # Through the second half of the turn the coordinated-turn models dominate and the turn rate
    # is the truth's (sign and size).
    mid = [k for k in manoeuvre if (start + end) / 2 <= k <= end - 1]
    assert mid and np.median([sum(rows[k][1][1][j] for j in turns) for k in mid]) > 0.7
    assert np.median([rows[k][4] for k in mid]) == pytest.approx(rate, rel=0.3)
    back = [k for k in manoeuvre if end <= k <= end + BACK_PINGS and manoeuvre[k] < 0.5]
    assert back, f"no switch back to the steady model within {BACK_PINGS} pings of the turn's end at ping {end:.0f}"
    after = [rows[k][4] for k in manoeuvre if k >= end + BACK_PINGS]
    assert after and abs(np.median(after)) < 0.1 * abs(rate)


SLOW_TURN = pytest.mark.xfail(strict=True, reason="issue 13 open: a long slow turn (0.015 rad/s for 210 s) seen from "
                              "an orbiting USV: the turn model's rate is weakly observable from FOA alone and lags, "
                              "position NEES reaches ~27 for a few pings (3-sigma: 14.2)")


@pytest.mark.parametrize("degrees, rate, seed", [(90, RATE, 0), (180, RATE, 0), (90, 0.02, 1), (90, -0.05, 2),
                                                 pytest.param(180, 0.015, 3, marks=SLOW_TURN), (180, 0.04, 4)])
def test_turn_error_inside_3_sigma_throughout(degrees, rate, seed):
    # Turn rates from 0.015 to 0.05 rad/s either way: the turn model estimates its rate, none
    # of these is a rate it was set to.
    foas, depths, truth, start, end = _turn_case(degrees, seed=seed, rate=rate)
    _, rows = _run(EstimatorConfig(motion_model="imm", sound_speed_std=1.0), foas, depths)
    limit = chi2.ppf(0.9973, 3)
    worst = 0.0
    for k, (e, _, batch, _, _) in enumerate(rows):
        if e is None or e.x is None or batch:
            continue
        err = e.x[:3] - truth[k][:3]
        worst = max(worst, float(err @ np.linalg.solve(e.P[:3, :3], err)))
    assert worst <= limit, f"position NEES reached {worst:.1f} (3-sigma: {limit:.1f})"


def test_imm_with_one_model_is_the_plain_filter_exactly():
    foas, depths, _ = Scenario(steps=70, seed=3, foa_noise=True, sound_speed_std=1.0, gps_position_std=0.5,
                               gps_velocity_std=0.02, auv_accel_variance=1e-6, depth_loss=0.2,
                               usv_pattern="zigzag").run()
    for method in ("iterated_ekf", "ekf", "rolling_sequential_ekf"):
        plain = FoaTracker(EstimatorConfig(method=method, accel_noise_variance=2e-5, sound_speed_std=1.0,
                                           motion_model="cv"))
        single = FoaTracker(EstimatorConfig(method=method, accel_noise_variance=2e-5, sound_speed_std=1.0,
                                            motion_model="imm", imm_accel_noise_variances=(2e-5,),
                                            imm_mean_sojourn=(100.0,), imm_model_names=("cv",),
                                            imm_along_accel_noise_variances=(),
                                            imm_turn_rate_noises=(0.0,), imm_turn_rate_prior_means=(0.0,)))
        a, b = feed(plain, foas, depths), feed(single, foas, depths)
        assert sum(e is not None for e in a) > 50
        for ea, eb in zip(a, b):
            assert (ea is None) == (eb is None)
            if ea is None:
                continue
            assert (ea.status, ea.reason, ea.accepted, ea.hypotheses) == (eb.status, eb.reason, eb.accepted, eb.hypotheses)
            # Equal to rounding (the IMM's moment matching adds zero spread terms in another order).
            np.testing.assert_allclose(ea.x, eb.x, rtol=1e-12, atol=1e-9, err_msg=method)
            np.testing.assert_allclose(ea.P, eb.P, rtol=1e-9, atol=1e-12, err_msg=method)
            assert ea.nis == pytest.approx(eb.nis, rel=1e-9) or (math.isnan(ea.nis) and math.isnan(eb.nis))
        np.testing.assert_allclose([h.log_weight for h in plain.state.hypotheses],
                                   [h.log_weight for h in single.state.hypotheses], rtol=1e-9)
        assert single.model_probabilities() == (("cv",), (1.0,))


def test_probabilities_valid_and_nan_free_under_gated_foas():
    foas, depths, _ = Scenario(steps=90, seed=1, foa_noise=True, sound_speed_std=1.0, gps_position_std=0.5,
                               gps_velocity_std=0.02, depth_loss=0.2, usv_pattern="zigzag").run()
    # Every 7th FOA from ping 40 on is 30 Hz off (tens of sigma for every model): gated.
    bad = [f if k < 40 or k % 7 else dataclasses.replace(f, frequency=f.frequency + 30.0)
           for k, f in enumerate(foas)]
    tracker, rows = _run(EstimatorConfig(motion_model="imm", sound_speed_std=1.0), bad, depths)
    assert tracker.counters["foa_gated_outlier"] >= 5
    seen = 0
    for e, (names, probs), _, _, turn_rate in rows:
        if e is None or e.x is None:
            continue
        seen += 1
        assert np.all(np.isfinite(e.x)) and np.all(np.isfinite(e.P)) and math.isfinite(turn_rate)
        assert names == ("cv_steady", "turn_left", "turn_right", "cv_manoeuvre", "cv_heading") and len(probs) == 5
        assert all(0.0 <= p <= 1.0 for p in probs) and abs(sum(probs) - 1.0) < 1e-9
    assert seen > 60
    for h in tracker.state.hypotheses:
        assert np.all(np.isfinite(h.model_means)) and np.all(np.isfinite(h.model_covariances))


def test_gated_foa_predicts_the_models_and_keeps_the_predicted_probabilities():
    cfg = EstimatorConfig(motion_model="imm")
    mot = imm.motion(cfg)
    rng = np.random.default_rng(0)
    A = rng.normal(size=(6, 6))
    h = GaussianHypothesis(np.array([10.0, 20.0, -50.0, 1.0, 0.5, 0.0]), A @ A.T + np.eye(6), -3.0)
    # (a gated FOA: the depth and FOA callbacks change nothing)
    first, _, _ = imm.step(mot, h, 2.0, lambda x, P, count: (x, P, 0),
                           lambda x, P: UpdateOutcome(x, P, 99.0, -12.0, GATED), 20, 1e-12)
    means, covs, _ = imm._models_of(h, mot)
    c, xs, Ps = imm.mix_predict(means, covs, mot.initial, mot.sojourn, 2.0, mot.accel_variances,
                                mot.turn_rate_noises, mot.turn_rate_prior_std ** 2, 1e-12, mot.turn_rate_prior_means,
                                mot.along_variances)
    assert np.allclose(first.model_probabilities, c) and np.allclose(first.model_means, xs)
    assert np.allclose(first.model_covariances, Ps)
    assert first.nis == () and first.log_weight == pytest.approx(-15.0)    # log sum_j c_j L_j, L_j = e^-12
    # The transition is per second of elapsed time: two 1 s steps = one 2 s step (no FOA between).
    assert np.allclose(imm.transition(1.0, mot.sojourn) @ imm.transition(1.0, mot.sojourn),
                       imm.transition(2.0, mot.sojourn), atol=2e-3)
    assert np.allclose(imm.transition(3.0, mot.sojourn).sum(axis=1), 1.0)


def test_published_estimate_and_diagnostics_carry_the_model_probabilities(ros_context, tmp_path):
    import foreign_bags as fb
    from foa_bringup.direct_replay import replay_direct

    scenario = fb.ForeignScenario(geometry="weave", seed=0, n_pings=120)
    data = fb.generate(scenario)
    fb.write_bag(tmp_path / "bag", data)
    result = replay_direct(tmp_path / "bag", {"datum": list(scenario.datum), "motion_model": "imm"},
                           context=ros_context)
    good = [m for m in result.estimates if m.status != m.STATUS_LOST]
    assert len(good) > 50
    for msg in good:
        assert list(msg.model_names) == ["cv_steady", "turn_left", "turn_right", "cv_manoeuvre", "cv_heading"]
        assert len(msg.model_probabilities) == 5 and abs(sum(msg.model_probabilities) - 1.0) < 1e-9
        assert math.isfinite(msg.turn_rate) and abs(msg.turn_rate) < 0.2
    assert any(abs(m.model_probabilities[0] - good[0].model_probabilities[0]) > 1e-3 for m in good)
    plain = replay_direct(tmp_path / "bag", {"datum": list(scenario.datum), "motion_model": "cv"}, context=ros_context)
    assert all(list(m.model_names) == ["cv"] and list(m.model_probabilities) == [1.0] and m.turn_rate == 0.0
               for m in plain.estimates if m.status != m.STATUS_LOST)

    from foa_common.lockstep import DirectBus
    from foa_estimator.node import EstimatorNode
    from rclpy.parameter import Parameter

    node = EstimatorNode(bus=DirectBus(), context=ros_context,
                         parameter_overrides=[Parameter("motion_model", value="imm")])
    try:
        foas, depths, _ = Scenario(steps=40, seed=0).run()
        feed(node.tracker, foas, depths)
        sent = []
        node._diag_pub = type("Capture", (), {"publish": lambda self, msg: sent.append(msg)})()
        node.publish_diagnostics()
        values = {kv.key: kv.value for kv in sent[0].status[0].values}
        probs = [float(values[f"model_probability.{name}"])
                 for name in ("cv_steady", "turn_left", "turn_right", "cv_manoeuvre", "cv_heading")]
        assert abs(sum(probs) - 1.0) < 1e-3
        assert math.isfinite(float(values["turn_rate_rad_s"]))
    finally:
        node.destroy_node()


@pytest.mark.parametrize("names, message", [
    (("cv_steady", "turn_left", "turn_left", "cv_manoeuvre", "cv_heading"), "distinct"),
    (("cv_steady", "", "turn_right", "cv_manoeuvre", "cv_heading"), "non-empty"),
    (("cv_steady", "turn_left", "turn_right"), "one entry per model"),
])
def test_bad_model_name_lists_are_refused_with_a_clear_error(names, message):
    with pytest.raises(ValueError, match=message):
        EstimatorConfig(imm_model_names=names).validate()
