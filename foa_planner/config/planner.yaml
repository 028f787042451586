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
    weights: [1.0, 0.1, 1.0]  # cost weights alpha1 (F1), alpha2 (F2), alpha3 (F3)
    particles: 30  # PSO swarm size (>= 2, <= 10000)
    iterations: 20  # PSO iterations (>= 1, <= 10000)
    max_turn_rate: 0.2  # turn rate bound |omega| (eq. 22) [rad/s] (> 0, <= 5)
    min_reference_speed: 1.0  # floor of v_bar = 1.15 |v_u_xy| [m/s] (> 0, <= 20)
    safe_speed: 1.5  # safe pattern speed [m/s] (>= 0, <= 20)
    safe_turn_rate: 0.05  # safe pattern turn rate (a slow circle) [rad/s] (>= -2, <= 2)
    command_latency_steps: 1  # steps before a command takes effect: 1 in the lockstep simulation (usv_sim applies step k-1's command in step k), 0 on a vehicle that acts at once (>= 0, <= 1)
    stale_timeout: 10.0  # an estimate older than this (vs. the newest GPS fix) is stale [s] (> 0, <= 1000000)
    carrier_frequency: 10000.0  # ping carrier f0 in the FIM [Hz] (> 0, <= 1000000)
    usv_velocity_std: 0.0  # GPS velocity noise in the FIM (0: acoustic noise only, as the paper) [m/s] (>= 0, <= 10)
    datum: [36.8, -121.9, 0.0]  # geodetic origin of the enu frame [lat deg, lon deg, alt m]
    lockstep: false  # take part in the simulation's lockstep handshake
    lockstep_upstream: ["estimator", "usv_sim"]  # lockstep participants whose outputs this node reads
    estimate_topic: "/auv/estimate"  # AUV estimate input
    gps_fix_topic: "/usv/gps/fix"  # GPS fix input
    gps_vel_topic: "/usv/gps/vel"  # GPS velocity input
    cmd_vel_topic: "/usv/cmd_vel"  # command output
    status_topic: "/planner/status"  # PlannerStatus output
    path_topic: "/planner/path"  # planned USV path output
