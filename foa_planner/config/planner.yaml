# planner_node: the USV trajectory planner
# Generated from the node's parameter table (scripts/gen_param_yaml.py); a test
# checks that this file and the node's declared defaults agree.
# Format per entry: value  # meaning [unit] (range)
planner:
  ros__parameters:
    mode: "optimized"  # trajectory: optimized or a baseline (one of optimized, straight, linear_follow, sin_follow_1, sin_follow_2, sin_follow_3)
    seed: 0  # seed of the swarm's random draws (>= 0, <= 2147483647)
    horizon: 5  # planning horizon M (steps beyond the current one) (>= 0, <= 50)
    window_size: 8  # FOA window N of the CRLB (>= 6, <= 100)
    step_period: 3.0  # planning step = ping interval T0 [s] (> 0, <= 600)
    weights: [1.0, 0.1, 1.0]  # cost weights alpha1 (F1), alpha2 (F2), alpha3 (F3) of the scaled terms (the paper's values; with normalise they mean what the paper says at our ranges)
    # basis: the paper's; in the closed loop (case1 and case3, 600 s x 3 seeds and 3600 s,
    # docs/planner.md) the posterior is no better
    cost: "crlb"  # information term F1: crlb (the paper's windowed CRLB, eq. 17) or posterior (the estimate's covariance propagated plus the planned FOAs' information; needs the estimate covariance, falls back to crlb for a step without one) (one of crlb, posterior)
    # basis: at 100-400 m the raw F2 (d1 + d2) is 100-800 m per step and swamps F1 and F3 at the
    # paper's weights; docs/planner.md
    normalise: true  # scale F1, F2, F3 to the paper's ranges at the operating range (false: the paper's raw sum)
    # basis: with the estimator's FOA noise a window's F1 is ~90-330 m within ~100 m of the AUV
    # and capped (1e4 m) from ~200 m: the log spreads that over 0.3-1
    crlb_floor: 10.0  # crlb, normalise: F1' = log(F1 / floor) / log(unobservable_f1 / floor) per window, clipped to [0, 1] [m] (> 0, <= 1000000)
    # basis: the paper's F2 of 1-10 m per step maps to 2.5-10 (alpha2 F2' 0.25-1) at 100-400 m
    # behind the AUV
    distance_scale: 40.0  # normalise: F2' = F2 / distance_scale [m] (> 0, <= 1000000)
    particles: 30  # PSO swarm size (>= 2, <= 10000)
    iterations: 20  # PSO iterations (>= 1, <= 10000)
    max_turn_rate: 0.2  # turn rate bound |omega| (eq. 22) [rad/s] (> 0, <= 5)
    min_reference_speed: 1.0  # floor of v_bar = 1.15 |v_u_xy| [m/s] (> 0, <= 20)
    # basis: usv_sim's max_speed; set it to the real vehicle's
    max_speed: 4.0  # the USV's speed limit: v_bar (eq. 22) and the approach speed are capped at it [m/s] (> 0, <= 20)
    safe_speed: 1.5  # safe pattern speed [m/s] (>= 0, <= 20)
    safe_turn_rate: 0.05  # safe pattern turn rate (a slow circle) [rad/s] (>= -2, <= 2)
    command_latency_steps: 1  # steps before a command takes effect: 1 in the lockstep simulation (usv_sim applies step k-1's command in step k), 0 on a vehicle that acts at once (>= 0, <= 1)
    # basis: the estimator's TRACKING bound is 10 m; an estimate of 10-25 m std is 5-15 m off
    # (measured), close enough to stay with the AUV, while the safe circle at 1.5 m/s loses 0.5
    # m/s to a 2 m/s AUV
    steer_max_position_std: 25.0  # an estimate that is not tracking (initialising or degraded) is still steered by when its horizontal position std is below this (0: tracking estimates only) [m] (>= 0, <= 1000000)
    # basis: an estimate of hundreds of m std still gives the direction to an AUV kilometres away;
    # the circling USV instead fell 1.5 km behind a case-4 AUV in 25 min
    # (benchmarks/bench_long_run.py)
    homing_max_position_std: 1000.0  # the safe pattern homes on an estimate too uncertain to plan from (initialising, degraded, stale, or lost carrying its last good estimate) whose horizontal position std, predicted to now, is below this, while the USV is farther than approach_range and 3 such std from it (a lost or stale estimate, dead-reckoned: beyond approach_range alone) (0: never; every mode but straight) [m] (>= 0, <= 10000000)
    stale_timeout: 10.0  # an estimate older than this (vs. the newest GPS fix) is stale [s] (> 0, <= 1000000)
    carrier_frequency: 10000.0  # ping carrier f0 in the FIM [Hz] (> 0, <= 1000000)
    # basis: the estimator's sound_speed
    sound_speed: 1500.0  # nominal sound speed c0 in the FOA model [m/s] (>= 1000, <= 2000)
    # basis: the estimator's sound_speed_std
    sound_speed_std: 1.0  # sound speed uncertainty sigma_c in the FOA variance [m/s] (>= 0, <= 100)
    usv_height: "sea_surface"  # the USV hydrophone's z: sea_surface (z = -hydrophone_depth; the fix's altitude unused) or gps_altitude (the fix's altitude against the datum's); as the estimator's (one of sea_surface, gps_altitude)
    hydrophone_depth: 0.0  # usv_height sea_surface: the hydrophone's depth below the sea surface [m] (>= 0, <= 1000)
    usv_heave_std: 2.0  # usv_height sea_surface: std of the hydrophone's z about it (heave, draft, a pole-mounted hydrophone's swing); as the estimator's [m] (> 0, <= 100)
    # basis: the estimator's default_gps_position_std
    default_gps_position_std: 2.0  # USV position std when a fix has no covariance [m] (> 0, <= 1000)
    # basis: the estimator's default_gps_velocity_std
    default_gps_velocity_std: 0.1  # USV velocity std when a velocity has no covariance [m/s] (> 0, <= 100)
    # basis: the GPS-velocity term is ~300x the acoustic one in sigma: without it F1 ranks
    # geometries for a sensor we do not have
    acoustic_only: false  # count the acoustic FOA noise only (eqs. 11-12), as the paper's planner; the estimator does not
    # basis: the estimator's accel_noise_variance default
    process_noise_variance: 0.0001  # posterior: AUV acceleration noise variance of the prediction over the horizon [m^2/s^4] (>= 0, <= 10)
    # basis: case1, 600 s, seeds 0-2, second-half position RMSE: bands 150/100 m 3.0-4.9 m, 100/60
    # 1.8-3.2, 80/40 2.0-3.3, 60/30 2.1-2.2, 40/20 2.5-3.5 (docs/planner.md); beyond ~150 m no
    # window's CRLB is observable
    approach_range: 60.0  # optimized: farther than this (horizontally) from the AUV, close straight at it instead of optimising [m] (> 0, <= 10000000)
    # basis: with approach_range: the band the optimised geometry is flown in (docs/planner.md)
    approach_release_range: 30.0  # the approach ends within this (hysteresis; below approach_range) [m] (>= 0, <= 10000000)
    # basis: 1.5x the AUV's 2 m/s: closes ~0.7-1 m/s, within usv_sim's 4 m/s limit; eq. 22's 2.3
    # m/s closes 0.1-0.3 m/s
    approach_speed: 3.0  # approach speed (eq. 22's v_bar where that is faster) [m/s] (>= 0, <= 20)
    # basis: a straight leg's minute; a turning AUV's prediction is not worth more
    approach_max_lead: 60.0  # the approach aims where the AUV will be when the USV gets there, at most this far ahead [s] (>= 0, <= 100000)
    # basis: eq. 22's 1.15 x the AUV's speed leaves a follower ~0.1 m/s after the USV heading
    # noise; without it LinearFollow ended 664 m behind over 2 h of case 1
    # (benchmarks/bench_long_run.py)
    follow_catch_up_range: 200.0  # linear_follow, sin_follow_*: farther than this from the AUV, close at the approach speed (as the optimized approach) until within approach_range (where this is not beyond approach_range: within approach_release_range and half this) (1e7: never, the paper's followers) [m] (> 0, <= 10000000)
    datum: [36.8, -121.9, 0.0]  # geodetic origin of the enu frame [lat deg, lon deg, alt m]; must be the estimator's (the estimates are in its enu frame)
    # basis: the estimator's max_datum_distance: a fix that far from the datum means a wrong datum
    max_datum_distance: 100000.0  # GPS fixes farther than this (horizontally) from the datum are refused, logged and counted (gps_fix_far_from_datum), and nothing is planned from them: a datum left at its default (the simulation's, off Monterey) or unlike the estimator's [m] (>= 1, <= 10000000)
    lockstep: false  # take part in the simulation's lockstep handshake
    lockstep_upstream: ["estimator", "usv_sim"]  # lockstep participants whose outputs this node reads
    estimate_topic: "/auv/estimate"  # AUV estimate input
    gps_fix_topic: "/usv/gps/fix"  # GPS fix input
    gps_vel_topic: "/usv/gps/vel"  # GPS velocity input
    cmd_vel_topic: "/usv/cmd_vel"  # command output
    status_topic: "/planner/status"  # PlannerStatus output
    path_topic: "/planner/path"  # planned USV path output
