# auv_sim_node: AUV truth, pinger, depth sensor, modem
# Generated from the node's parameter table (scripts/gen_param_yaml.py); a test
# checks that this file and the node's declared defaults agree.
# Format per entry: value  # meaning [unit] (range)
auv_sim:
  ros__parameters:
    seed: 0  # seed of every random draw of this node (>= 0, <= 2147483647)
    case: "case1"  # scenario case (turning profile) from cases_file (one of case1, case2, case3, case4, case5)
    cases_file: ""  # YAML file of scenario cases ('' = this package's config/cases.yaml)
    ping_interval: 3.0  # ping and simulation step interval T0 [s] (> 0, <= 600)
    start_time: 0.0  # sim time of the first ping (tick 0) [s] (>= 0, <= 1000000000)
    start_position: [0.0, 0.0]  # AUV start position [x east, y north] in enu [m]
    start_depth: 100.0  # AUV start depth, positive down [m] (>= 0, <= 11000)
    speed: -1.0  # horizontal speed override (< 0: the case's speed) [m/s] (>= -1, <= 20)
    accel_noise_variance: 0.0001  # AUV white acceleration noise variance sigma_u_a^2 (eq. 6) [m^2/s^4] (>= 0, <= 10)
    autopilot_time_constant: 30.0  # time constant of the AUV autopilot holding the case's speed, course and depth against the noise (0: none, eqs. 4-6 alone: the velocity is a random walk and in 2 h at 1e-6 m^2/s^4 the depth spreads by ~600 m; auv_sim.kinematics) [s] (>= 0, <= 1000000)
    depth_noise_std: 0.1  # pressure depth sensor noise sigma_z [m] (> 0, <= 100)
    depth_loss_probability: 0.2  # modem packet loss probability P_l (>= 0, <= 1)
    modem_loss_model: "bernoulli"  # packet loss model (one of bernoulli, gilbert_elliott)
    modem_mean_burst_length: 3.0  # mean run of lost packets (gilbert_elliott only) [packets] (>= 1, <= 1000000)
    lockstep: true  # take part in the lockstep handshake with sim_clock
    ground_truth_topic: "/sim/auv/ground_truth"  # AUV truth output topic
    depth_topic: "/usv/acoustic/depth"  # depth report output topic
