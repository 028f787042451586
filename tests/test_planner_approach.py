"""The approach phase: farther than approach_range from the (predicted) AUV the optimized
planner closes at the approach speed straight at the meeting point instead of optimising
geometry, and hands back to the optimiser within approach_release_range (hysteresis); core
(Planner, noise-free loop) and node (planner_node's status and command)."""

import math

import numpy as np
import pytest

from foa_planner.cost import CostConfig, wrap
from foa_planner.planner import APPROACH, SAFE, Planner, PlannerConfig
from foa_planner.pso import PsoConfig

T0 = 3.0
RANGE, RELEASE = PlannerConfig().approach_range, PlannerConfig().approach_release_range


def _fly(steps, usv, auv=(0.0, 0.0, -100.0, 2.0, 0.0, 0.0), drift_speed=None, **cfg):
    """Close the loop on the planner alone (eq. 2 without noise). drift_speed: replace the
    optimised command by a slow straight drift (to open the gap on purpose)."""
    planner = Planner(PlannerConfig(cost=CostConfig(step_period=T0), pso=PsoConfig(particles=16, iterations=8),
                                    **cfg))
    x, s = np.array(auv, dtype=float), np.array(usv, dtype=float)
    past_p = [s[:3] - (7 - i) * T0 * np.array([math.cos(s[3]), math.sin(s[3]), 0]) * 2 for i in range(7)]
    past_v = [np.array([2 * math.cos(s[3]), 2 * math.sin(s[3]), 0.0])] * 7
    log = []
    for k in range(steps):
        plan = planner.step(x, s, np.array(past_p[-7:]), np.array(past_v[-7:]), k * T0)
        speed, turn = plan.speed, plan.turn_rate
        if drift_speed is not None and plan.mode != APPROACH:
            speed, turn = drift_speed, wrap(math.atan2(x[4], x[3]) - s[3]) / T0
        log.append((plan.mode, math.hypot(s[0] - x[0], s[1] - x[1]), plan))
        past_p.append(s[:3].copy())
        past_v.append(np.array([speed * math.cos(s[3]), speed * math.sin(s[3]), 0.0]))
        s = s + np.array([speed * math.cos(s[3]) * T0, speed * math.sin(s[3]) * T0, 0.0, turn * T0])
        x = x + np.concatenate([x[3:] * T0, np.zeros(3)])
    return log


def test_far_usv_approaches_at_the_approach_speed_then_optimises():
    log = _fly(200, usv=(-400.0, -150.0, 0.0, 2.0))     # 430 m away, heading away from the AUV
    modes = [m for m, _, _ in log]
    assert modes[0] == APPROACH
    first = log[0][2]
    assert first.speed == pytest.approx(3.0) and "approach" in first.reason
    assert np.all(np.isfinite(first.path)) and first.evaluations == 0
    released = modes.index("optimized")
    # It closed on the AUV, and handed over only once within the release range.
    assert log[released][1] < RELEASE + 3.0 * T0
    assert all(d > RELEASE for m, d, _ in log[:released - 1])
    assert log[released][1] < 0.4 * log[0][1]


def test_approach_heads_for_the_meeting_point_ahead_of_the_auv():
    planner = Planner(PlannerConfig())
    x_hat = np.array([0.0, 0.0, -100.0, 2.0, 0.0, 0.0])
    usv = np.array([0.0, -300.0, 0.0, math.pi / 2])      # abeam, heading at the AUV's position now
    plan = planner.step(x_hat, usv, np.tile(usv[:3], (7, 1)), np.zeros((7, 3)), 0.0)
    assert plan.mode == APPROACH
    assert plan.turn_rate < 0        # turns right (east): towards where the AUV will be


def test_hysteresis_releases_within_the_release_range_and_reengages_beyond_the_approach_range():
    # The USV drifts at 1.6 m/s whenever it is optimising: it falls back until the approach
    # engages beyond RANGE, closes to RELEASE, falls back again...
    log = _fly(400, usv=(-60.0, 0.0, 0.0, 0.0), drift_speed=1.6)
    modes = np.array([m == APPROACH for m, _, _ in log])
    dist = np.array([d for _, d, _ in log])
    starts = np.flatnonzero(modes[1:] & ~modes[:-1]) + 1
    ends = np.flatnonzero(~modes[1:] & modes[:-1]) + 1
    assert len(starts) >= 2 and len(ends) >= 2
    for i in starts:
        assert RANGE < dist[i] < RANGE + 2 * T0 * 0.5 + 1.0      # engaged right after crossing RANGE
    for i in ends:
        assert dist[i] <= RELEASE                                # released once within RELEASE
    # Between release and re-engagement it optimises at separations inside the band.
    between = dist[~modes]
    assert np.any((between > RELEASE) & (between < RANGE))


def test_approach_disabled_beyond_any_range_and_for_baselines():
    log = _fly(5, usv=(-400.0, 0.0, 0.0, 0.0), approach_range=1e6, approach_release_range=1e5)
    assert all(m == "optimized" for m, _, _ in log)
    # The paper's followers (follow_catch_up_range beyond any range) never approach; by default
    # they catch up from beyond 200 m (test_a_follower_far_behind_catches_up_then_follows).
    log = _fly(5, usv=(-400.0, 0.0, 0.0, 0.0), mode="linear_follow", follow_catch_up_range=1e7)
    assert all(m == "linear_follow" for m, _, _ in log)
    with pytest.raises(ValueError, match="approach_release_range"):
        PlannerConfig(approach_range=100.0, approach_release_range=120.0).validate()


def test_node_reports_the_approach(ros_context):
    """planner_node flies the approach far from the AUV and says so: the status keeps the
    interface's mode name (optimized, the approach is its phase) and its reason starts
    "approach:"; within the release range it optimises again."""
    import rclpy
    from rclpy.parameter import Parameter

    from foa_interfaces.msg import AuvStateEstimate
    from foa_planner.node import PlannerNode

    node = PlannerNode(context=ros_context, parameter_overrides=[Parameter("particles", value=8),
                                                                 Parameter("iterations", value=4)])
    try:
        published = []
        publish = node._publish

        def capture(plan):
            published.append(plan)
            publish(plan)

        node._publish = capture
        node._velocity = np.array([2.0, 0.0, 0.0])
        est = AuvStateEstimate()
        est.status = AuvStateEstimate.STATUS_TRACKING
        est.position.z = -100.0
        est.velocity.x = 2.0
        est.covariance = list(np.diag([4.0, 4.0, 1.0, 0.01, 0.01, 0.001]).ravel())
        for t, (x, y) in [(0.0, (-300.0, 0.0)), (3.0, (-20.0, 5.0))]:
            est.header.stamp.sec = int(t)
            node._fix = (t, np.array([x, y, 0.0]))
            node.estimate = est
            node.plan()
        far, near = published
        assert far.mode == APPROACH and far.speed == pytest.approx(3.0) and "approach" in far.reason
        assert near.mode == "optimized"
        # (the last status published is near's; check far's by planning it again)
        assert node.last_status.mode == "optimized" and not node.last_status.reason.startswith("approach")
        est.header.stamp.sec = 6
        node._fix = (6.0, np.array([-300.0, 0.0, 0.0]))
        node.plan()
        assert node.last_status.mode == "optimized" and node.last_status.reason.startswith("approach:")
        assert node.last_command.linear.x == pytest.approx(3.0)
    finally:
        node.destroy_node()


def test_commands_never_exceed_the_usv_speed_limit():
    # A (wrongly) fast estimate: eq. 22's v_bar = 1.15 x 5 m/s and the approach speed are capped
    # at max_speed, so the USV is never asked for more than it has.
    from foa_planner.planner import Planner, PlannerConfig

    cfg = PlannerConfig(max_speed=4.0)
    planner = Planner(cfg)
    assert planner.reference_speed(np.array([0.0, 0.0, -50.0, 5.0, 0.0, 0.0])) == pytest.approx(4.0)
    assert planner.reference_speed(np.array([0.0, 0.0, -50.0, 1.0, 0.0, 0.0])) == pytest.approx(1.15)
    with pytest.raises(ValueError):
        PlannerConfig(max_speed=0.5).validate()


def _uncertain_estimate(x, y, std, stamp):
    from foa_interfaces.msg import AuvStateEstimate

    est = AuvStateEstimate()
    est.status = AuvStateEstimate.STATUS_INITIALIZING
    est.header.stamp.sec = int(stamp)
    est.position.x, est.position.y, est.position.z = x, y, -100.0
    est.velocity.x = 2.0
    est.covariance = list(np.diag([std ** 2, std ** 2, 1.0, 0.25, 0.25, 0.01]).ravel())
    return est


@pytest.mark.parametrize("mode", ["optimized", "linear_follow", "sin_follow_2"])
def test_safe_pattern_homes_on_an_uncertain_estimate_far_away_and_circles_near_it(mode):
    # An estimate too uncertain to plan from (50 m std > steer_max_position_std) 800 m away
    # still says where the AUV is: the safe pattern closes on it, at the approach speed,
    # straight at the meeting point, until within the release range, and circles there.
    planner = Planner(PlannerConfig(mode=mode))
    x_hat = np.array([800.0, 0.0, -100.0, 2.0, 0.0, 0.0])
    usv = np.array([0.0, 0.0, 0.0, math.pi / 2])           # heading north, the AUV east
    far = planner.safe(usv, "estimate not tracking", home_on=x_hat, now=0.0, estimate_time=0.0)
    assert far.mode == "safe_pattern" and far.reason.startswith("homing:") and planner.homing
    assert far.speed == pytest.approx(3.0)
    assert far.turn_rate < 0                                # turning right, towards the east
    # Close to it (inside the release range): the slow circle, homing released.
    near = planner.safe(np.array([790.0, 10.0, 0.0, 0.0]), "estimate not tracking", home_on=x_hat, now=0.0,
                        estimate_time=0.0)
    assert not planner.homing and not near.reason.startswith("homing")
    assert (near.speed, near.turn_rate) == (PlannerConfig().safe_speed, PlannerConfig().safe_turn_rate)
    # Between release and approach range after a release: still circling (hysteresis).
    mid = planner.safe(np.array([800.0 - 45.0, 0.0, 0.0, 0.0]), "x", home_on=x_hat, now=0.0, estimate_time=0.0)
    assert not mid.reason.startswith("homing")
    # No estimate: the circle.
    none = Planner(PlannerConfig(mode=mode)).safe(usv, "no estimate yet")
    assert none.speed == PlannerConfig().safe_speed and not none.reason.startswith("homing")


def test_straight_mode_never_homes():
    planner = Planner(PlannerConfig(mode="straight"))
    plan = planner.safe(np.zeros(4), "estimate not tracking", home_on=np.array([800.0, 0, -100, 2, 0, 0]))
    assert not plan.reason.startswith("homing") and plan.speed == PlannerConfig().safe_speed


def test_homing_keeps_the_usv_with_an_auv_whose_estimate_stays_uncertain():
    # Closed on the planner alone (eq. 2 without noise): the AUV at 2 m/s, its estimate always
    # 'initialising' with 50 m std (never steerable). Without homing the circling USV falls
    # ~2 m/s behind; with it the separation stays within a bounded band.
    def fly(homing):
        planner = Planner(PlannerConfig(mode="optimized"))
        x, s = np.array([300.0, 0.0, -100.0, 2.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.0, 0.0])
        seps = []
        for k in range(400):
            plan = planner.safe(s, "estimate not tracking", home_on=x if homing else None, now=k * T0,
                                estimate_time=k * T0)
            s = s + np.array([plan.speed * math.cos(s[3]) * T0, plan.speed * math.sin(s[3]) * T0, 0.0,
                              plan.turn_rate * T0])
            x = x + np.concatenate([x[3:] * T0, np.zeros(3)])
            seps.append(math.hypot(s[0] - x[0], s[1] - x[1]))
        return np.array(seps)

    with_homing, without = fly(True), fly(False)
    assert with_homing[-200:].max() < RANGE + 3.0 * T0 * 3.0, with_homing[-200:].max()
    assert without[-1] > 1500.0, without[-1]


def test_planner_node_homes_on_an_uncertain_estimate(ros_context):
    from foa_planner.node import PlannerNode

    node = PlannerNode(context=ros_context)
    try:
        node._velocity = np.array([2.0, 0.0, 0.0])
        node._fix = (10.0, np.array([0.0, 0.0, 0.0]))
        node.estimate = _uncertain_estimate(600.0, 0.0, 50.0, 9.0)
        node.plan()
        assert node.last_status.mode == "safe_pattern" and node.last_status.reason.startswith("homing:")
        assert node.last_command.linear.x == pytest.approx(3.0)
        # Beyond homing_max_position_std (1000 m by default): the circle.
        node.estimate = _uncertain_estimate(600.0, 0.0, 2000.0, 9.0)
        node.plan()
        assert not node.last_status.reason.startswith("homing")
        # Stale: homed on with the std its age adds (the last good estimate of a LOST track) ...
        node.estimate = _uncertain_estimate(600.0, 0.0, 50.0, -20.0)
        node.plan()
        assert node.last_status.reason.startswith("homing:")
        # ... until that predicted std (0.5 m/s velocity std x 3000 s) passes the bound.
        node.estimate = _uncertain_estimate(600.0, 0.0, 50.0, -3000.0)
        node.plan()
        assert not node.last_status.reason.startswith("homing")
        # Nearer than 3 std (50 m std, 120 m away): the bearing is not known well enough; circle.
        node.estimate = _uncertain_estimate(120.0, 0.0, 50.0, 9.0)
        node.plan()
        assert not node.last_status.reason.startswith("homing")
        # ... unless it is a LOST track's last estimate: no FOA moves it any more, so the USV
        # homes on it, dead-reckoned, whatever its std.
        from foa_interfaces.msg import AuvStateEstimate
        lost = _uncertain_estimate(120.0, 0.0, 50.0, 9.0)
        lost.status = AuvStateEstimate.STATUS_LOST
        node.estimate = lost
        node.plan()
        assert node.last_status.reason.startswith("homing: USV 122 m from the dead-reckoned"), node.last_status.reason  # 1 s on at 2 m/s
        # A LOST message carries the last good state under the stamp of the FOA that lost it:
        # the USV dead-reckons from the last live estimate's own time instead (here 100 s
        # before: 200 m further on at 2 m/s).
        live = _uncertain_estimate(120.0, 0.0, 5.0, -90.0)
        node._on_estimate(live)
        lost = _uncertain_estimate(120.0, 0.0, 5.0, 9.0)
        lost.status = AuvStateEstimate.STATUS_LOST
        node._on_estimate(lost)
        node.plan()
        assert node.last_status.reason.startswith("homing: USV 320 m from the dead-reckoned"), node.last_status.reason
    finally:
        node.destroy_node()


def test_a_dead_reckoned_estimate_is_homed_on_whatever_its_std():
    # A lost track's last estimate predicted 10 min on: 200 m std, 300 m away. A live estimate
    # that uncertain is not chased (within 3 std its bearing says little and chasing it runs
    # after its error); the dead-reckoned one is, or the AUV leaves at its full speed.
    x_hat = np.array([300.0, 0.0, -100.0, 2.0, 0.0, 0.0])
    usv = np.array([0.0, 0.0, 0.0, 0.0])
    live = Planner(PlannerConfig()).safe(usv, "x", home_on=x_hat, now=0.0, estimate_time=0.0, home_std=200.0)
    lost = Planner(PlannerConfig()).safe(usv, "x", home_on=x_hat, now=0.0, estimate_time=0.0, home_std=200.0,
                                         dead_reckoned=True)
    assert not live.reason.startswith("homing")
    assert lost.reason.startswith("homing") and lost.speed == pytest.approx(3.0)


@pytest.mark.parametrize("now,estimate_time", [(math.inf, 0.0), (10.0, math.nan), (-math.inf, 0.0)])
def test_a_non_finite_age_leaves_nothing_to_home_on(now, estimate_time):
    """The safe pattern circles, with finite commands, when the estimate cannot be predicted
    to now (review: now = inf gave a NaN turn rate)."""
    x_hat = np.array([300.0, 0.0, -100.0, 2.0, 0.0, 0.0])
    planner = Planner(PlannerConfig())
    plan = planner.safe(np.zeros(4), "x", home_on=x_hat, now=now, estimate_time=estimate_time, dead_reckoned=True)
    assert not plan.reason.startswith("homing") and not planner.homing
    assert math.isfinite(plan.speed) and math.isfinite(plan.turn_rate)
    assert (plan.speed, plan.turn_rate) == (PlannerConfig().safe_speed, PlannerConfig().safe_turn_rate)


@pytest.mark.parametrize("home_on", [np.zeros(3), np.zeros((2, 6))])
def test_home_on_of_the_wrong_shape_is_refused_with_a_message(home_on):
    with pytest.raises(ValueError, match="home_on must be an estimate"):
        Planner(PlannerConfig()).safe(np.zeros(4), "x", home_on=home_on)


@pytest.mark.parametrize("mode", ["linear_follow", "sin_follow_1"])
def test_a_follower_far_behind_catches_up_then_follows(mode):
    # 430 m from the AUV, heading away: beyond follow_catch_up_range the follower closes at the
    # approach speed, and follows again (its own rule) once within approach_range.
    log = _fly(200, usv=(-400.0, -150.0, 0.0, 2.0), mode=mode)
    modes = [m for m, _, _ in log]
    assert modes[0] == APPROACH and log[0][2].reason.startswith("catch-up")
    assert log[0][2].speed == pytest.approx(3.0)
    released = modes.index(mode)
    assert log[released][1] < RANGE + 3.0 * T0 * 3.0
    assert all(m == mode for m in modes[released:]), "caught up again without falling behind"
    # Between approach_range and follow_catch_up_range a follower follows by its own rule.
    near = _fly(1, usv=(-150.0, 0.0, 0.0, 0.0), mode=mode)
    assert near[0][0] == mode


def test_the_catch_up_range_must_be_positive():
    with pytest.raises(ValueError, match="follow_catch_up_range"):
        PlannerConfig(follow_catch_up_range=0.0).validate()


@pytest.mark.parametrize("catch_up", [RELEASE - 10.0, RANGE - 10.0, RANGE])
def test_a_catch_up_range_within_the_approach_range_keeps_a_hysteresis(catch_up):
    """A catch-up range not beyond approach_range releases within approach_release_range and
    half the catch-up range, so a separation jittering around it does not flip the mode every
    step (review: engage = release flipped 14-35 times in 30-60 steps)."""
    planner = Planner(PlannerConfig(mode="linear_follow", follow_catch_up_range=catch_up))
    x_hat = np.array([0.0, 0.0, -100.0, 1.0, 0.0, 0.0])
    rng = np.random.default_rng(3)
    modes = []
    for k in range(60):
        separation = catch_up + 5.0 if k < 5 else catch_up + rng.uniform(-1.0, 1.0)
        usv = np.array([-separation, 0.0, 0.0, 0.0])
        past_p = np.array([usv[:3] - (7 - i) * np.array([3.0, 0.0, 0.0]) for i in range(7)])
        modes.append(planner.step(x_hat, usv, past_p, np.tile([1.0, 0.0, 0.0], (7, 1)), 3.0 * k).mode)
    flips = sum(a != b for a, b in zip(modes, modes[1:]))
    assert modes[0] == APPROACH and flips <= 1, f"{flips} mode changes"


@pytest.mark.parametrize("mode", ["optimized", "linear_follow", "sin_follow_2"])
@pytest.mark.parametrize("now,estimate_time", [(math.inf, 0.0), (0.0, math.inf), (0.0, -math.inf), (0.0, math.nan)])
def test_step_with_a_non_finite_estimate_age_circles_with_finite_commands(mode, now, estimate_time):
    """(review: the estimate predicted over an infinite age gave a NaN turn rate)"""
    x_hat = np.array([300.0, 0.0, -100.0, 2.0, 0.0, 0.0])
    usv = np.zeros(4)
    past_p = np.array([usv[:3] - (7 - i) * np.array([6.0, 0.0, 0.0]) for i in range(7)])
    plan = Planner(PlannerConfig(mode=mode)).step(x_hat, usv, past_p, np.tile([2.0, 0.0, 0.0], (7, 1)), now,
                                                  estimate_time=estimate_time)
    assert math.isfinite(plan.speed) and math.isfinite(plan.turn_rate) and np.all(np.isfinite(plan.path))
    assert plan.mode == SAFE, plan.reason


def test_wrong_shapes_are_refused_with_a_message():
    planner = Planner(PlannerConfig())
    past_p, past_v = np.zeros((7, 3)), np.tile([2.0, 0.0, 0.0], (7, 1))
    with pytest.raises(ValueError, match="usv_state"):
        planner.safe(np.zeros(3), "x")
    with pytest.raises(ValueError, match="usv_state"):
        planner.step(np.zeros(6), np.zeros(3), past_p, past_v, 0.0)
    with pytest.raises(ValueError, match="x_hat"):
        planner.step(np.zeros(3), np.zeros(4), past_p, past_v, 0.0)
    # A turn rate of None (no estimate's rate) is 0.
    assert math.isfinite(planner.safe(np.zeros(4), "x", turn_rate=None).turn_rate)
