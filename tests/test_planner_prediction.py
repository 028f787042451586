"""The AUV over the planning horizon: a coordinated turn at the estimate's turn rate
(foa_planner.prediction), straight at rate 0; the planner predicts with it from the estimate's
own time to now and over the horizon; planner_node passes AuvStateEstimate.turn_rate."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from foa_model import measurement_model as mm
from foa_planner import prediction
from foa_planner.cost import CostConfig, TrajectoryCost
from foa_planner.planner import Planner, PlannerConfig
from foa_planner.pso import PsoConfig

X = np.array([10.0, -20.0, -80.0, 1.6, 1.2, 0.05])


@pytest.mark.parametrize("turn_rate", [0.05, -0.03, 1e-9, 0.3])
@pytest.mark.parametrize("dt", [3.0, -21.0, 60.0])
def test_turn_is_the_integrated_constant_rate_turn(turn_rate, dt):
    def f(t, s):
        return [s[3], s[4], s[5], -turn_rate * s[4], turn_rate * s[3], 0.0]

    truth = solve_ivp(f, (0.0, dt), X, rtol=1e-12, atol=1e-12).y[:, -1]
    np.testing.assert_allclose(prediction.predict_auv(X, turn_rate, [dt])[0], truth, rtol=1e-8, atol=1e-7)
    np.testing.assert_allclose(prediction.transition(dt, turn_rate) @ X, truth, rtol=1e-8, atol=1e-7)
    # Speed kept, course turned by w dt.
    out = prediction.predict_auv(X, turn_rate, [dt])[0]
    assert math.hypot(*out[3:5]) == pytest.approx(math.hypot(*X[3:5]), rel=1e-12)


def test_zero_rate_is_the_constant_velocity_model_and_transitions_compose():
    for dt in (-9.0, 0.0, 3.0, 45.0):
        np.testing.assert_array_equal(prediction.transition(dt, 0.0), mm.transition(dt))
    for w in (0.0, 0.07):
        np.testing.assert_allclose(prediction.transition(5.0, w) @ prediction.transition(-2.0, w),
                                   prediction.transition(3.0, w), rtol=1e-12, atol=1e-12)
        h = np.random.default_rng(1).normal(size=6)
        out = np.empty(6)
        prediction.row_to_earlier_state(h, 4.0, w, out)
        np.testing.assert_allclose(out, h @ prediction.transition(4.0, w), rtol=1e-12)


def test_cost_predicts_the_auv_on_the_arc():
    cfg = CostConfig()
    past = np.zeros((7, 3)) + [50.0, 0.0, 0.0]
    past[:, 1] = np.arange(7) * 5.0
    problem = TrajectoryCost(X, [50.0, 40.0, 0.0, 1.0], past, np.tile([0.0, 2.0, 0.0], (7, 1)), cfg, turn_rate=0.05)
    expected = prediction.predict_auv(X, 0.05, np.arange(cfg.horizon + 1) * cfg.step_period)
    np.testing.assert_allclose(problem.x_k, expected)
    straight = TrajectoryCost(X, [50.0, 40.0, 0.0, 1.0], past, np.tile([0.0, 2.0, 0.0], (7, 1)), cfg)
    np.testing.assert_allclose(straight.x_k, [mm.transition(k * 3.0) @ X for k in range(cfg.horizon + 1)])
    # F3 (the course difference) follows the AUV's turning velocity: a USV turning with it
    # at the same rate keeps theta_v constant.
    u = np.tile([2.0, 0.05], (1, cfg.horizon + 1, 1))
    psi0 = math.atan2(X[4], X[3]) + 0.3
    terms = TrajectoryCost(X, [50.0, 40.0, 0.0, psi0], past, np.tile([0.0, 2.0, 0.0], (7, 1)), cfg,
                           turn_rate=0.05)(u)
    np.testing.assert_allclose(terms.per_step[0, :, 2], 0.3, rtol=1e-9)


def test_planner_predicts_the_estimate_to_now_with_the_turn():
    """Planner.step moves an estimate stamped earlier to the planning time on the turn: the
    same plan as planning from the estimate predicted by hand."""
    cfg = PlannerConfig(mode="linear_follow")
    past = np.tile([-50.0, -50.0, 0.0], (7, 1))
    vel = np.tile([2.0, 0.0, 0.0], (7, 1))
    by_hand = prediction.predict_auv(X, 0.04, [2.5])[0]
    a = Planner(cfg).step(X, [-50.0, -50.0, 0.0, 0.0], past, vel, 10.0, turn_rate=0.04, estimate_time=7.5)
    b = Planner(cfg).step(by_hand, [-50.0, -50.0, 0.0, 0.0], past, vel, 10.0)
    assert a.turn_rate == pytest.approx(b.turn_rate, rel=1e-12)
    c = Planner(cfg).step(X, [-50.0, -50.0, 0.0, 0.0], past, vel, 10.0, estimate_time=7.5)
    assert c.turn_rate != pytest.approx(a.turn_rate)


def test_node_passes_the_estimates_turn_rate(ros_context):
    from foa_interfaces.msg import AuvStateEstimate
    from foa_planner.node import PlannerNode

    node = PlannerNode(context=ros_context, parameter_overrides=[])
    try:
        seen = {}

        def step(*args, **kwargs):
            seen.update(kwargs)
            return node.planner.safe(args[1], "captured")

        node.planner.step = step
        node._fix = (12.0, np.array([-40.0, -30.0, 0.0]))
        node._velocity = np.array([2.0, 0.0, 0.0])
        est = AuvStateEstimate()
        est.status = AuvStateEstimate.STATUS_TRACKING
        est.header.stamp.sec = 10
        est.position.z = -100.0
        est.velocity.x = 2.0
        est.turn_rate = -0.031
        est.covariance = list(np.diag([4.0, 4.0, 1.0, 0.01, 0.01, 0.001]).ravel())
        node.estimate = est
        node.plan()
        assert seen["turn_rate"] == pytest.approx(-0.031)
        assert seen["estimate_time"] == pytest.approx(10.0)
        np.testing.assert_allclose(seen["covariance"], np.diag([4.0, 4.0, 1.0, 0.01, 0.01, 0.001]))
    finally:
        node.destroy_node()


def test_a_turning_auv_is_followed_round_the_turn():
    """Closed loop on the planner alone (noise-free USV, AUV on a 0.03 rad/s turn): with the
    turn rate the optimised USV stays nearer the AUV than when it predicts straight."""
    def fly(rate_known):
        planner = Planner(PlannerConfig(cost=CostConfig(), pso=PsoConfig(particles=20, iterations=10),
                                        approach_range=1e6, approach_release_range=1e5))
        x = np.array([0.0, 0.0, -100.0, 2.0, 0.0, 0.0])
        s = np.array([-60.0, 20.0, 0.0, 0.0])
        past_p = [s[:3] - (7 - i) * 6.0 * np.array([1.0, 0.0, 0.0]) for i in range(7)]
        past_v = [np.array([2.0, 0.0, 0.0])] * 7
        dist = []
        for k in range(100):
            plan = planner.step(x, s, np.array(past_p[-7:]), np.array(past_v[-7:]), 3.0 * k,
                                turn_rate=0.03 if rate_known else 0.0)
            past_p.append(s[:3].copy())
            past_v.append(np.array([plan.speed * math.cos(s[3]), plan.speed * math.sin(s[3]), 0.0]))
            s = s + np.array([plan.speed * math.cos(s[3]) * 3.0, plan.speed * math.sin(s[3]) * 3.0, 0.0,
                              plan.turn_rate * 3.0])
            x = prediction.predict_auv(x, 0.03, [3.0])[0]
            dist.append(math.hypot(s[0] - x[0], s[1] - x[1]))
        return np.mean(dist[30:])

    assert fly(True) < fly(False)
