# usv_sim_node: USV truth, GPS, hydrophone (truth channel)
# Generated from the node's parameter table (scripts/gen_param_yaml.py); a test
# checks that this file and the node's declared defaults agree.
# Format per entry: value  # meaning [unit] (range)
usv_sim:
  ros__parameters:
    seed: 0  # seed of every random draw of this node (>= 0, <= 2147483647)
    step_period: 3.0  # simulation step = AUV ping interval T0 [s] (> 0, <= 600)
    start_time: 0.0  # sim time of tick 0 [s] (>= 0, <= 1000000000)
    datum: [36.8, -121.9, 0.0]  # geodetic origin of the enu frame [lat deg, lon deg, alt m]
    start_pose: [-60.0, -40.0, 0.0]  # USV start [x east m, y north m, course rad from east CCW]
    initial_speed: 2.0  # speed held until the first command [m/s] (>= 0, <= 20)
    initial_turn_rate: 0.0  # turn rate held until the first command [rad/s] (>= -2, <= 2)
    max_speed: 4.0  # speed limit; faster commands are clamped [m/s] (> 0, <= 20)
    min_speed: 0.0  # lowest commanded speed [m/s] (>= 0, <= 20)
    max_turn_rate: 0.3  # turn rate limit (both directions) [rad/s] (> 0, <= 5)
    command_timeout: 10.0  # sim time without a command after which the USV holds course at its speed [s] (> 0, <= 1000000)
    accel_noise_variance: 0.02  # USV acceleration noise variance sigma_s_a^2 (eq. 3; how it acts: disturbance_model) [m^2/s^4] (>= 0, <= 10)
    # basis: velocity is the form calibrated to the paper's MAS/MATR (section 5.1;
    # scripts/usv_disturbance_stats.py, docs/simulator.md), but with it the estimate diverges in
    # 2-4 of 4 runs of cases 2-5 (literal: 0-1 of 4 but case 4): literal stays the default until
    # the planner earns the geometry the literal heading noise gives for free (docs/simulator.md)
    disturbance_model: "literal"  # how sigma_s_a^2 disturbs the USV: velocity (a white-noise acceleration on the horizontal velocity within each step, the heading following the disturbed velocity, the commanded speed restored at the next step) or literal (eq. 3's diagonal added to [x, y, z, psi] at the step's end: dt^2 sigma_s_a^2 rad^2 of heading noise) (one of velocity, literal)
    heave_amplitude: 0.3  # wave heave amplitude on z [m] (>= 0, <= 20)
    heave_period: 8.0  # wave heave period [s] (> 0, <= 600)
    gps_rate: 1.0  # GPS fix and velocity rate [Hz] (> 0, <= 100)
    gps_horizontal_std: 1.0  # GPS horizontal position noise (per axis) [m] (>= 0, <= 100)
    gps_vertical_std: 2.0  # GPS vertical position noise [m] (>= 0, <= 100)
    gps_velocity_std: 0.05  # GPS velocity noise (per axis) [m/s] (>= 0, <= 10)
    carrier_frequency: 10000.0  # AUV ping carrier frequency f0 [Hz] (> 0, <= 1000000)
    sound_speed: 1500.0  # nominal sound speed c0 [m/s] (>= 1000, <= 2000)
    sound_speed_std: 1.0  # per-ping sound speed deviation sigma_c [m/s] (>= 0, <= 100)
    noise_k_e_db: -100.0  # noise level K_E (eq. 11) [dB] (>= -300, <= 100)
    noise_reference_distance: 1.0  # reference distance l0 (eq. 12) [m] (> 0, <= 10000)
    noise_path_loss_exponent: 2.0  # path loss exponent beta (eq. 12) (>= 0, <= 4)
    propagation_delay: true  # model the ping's travel time (false: reception at emission time)
    foa_noise: true  # add the acoustic FOA noise (false: noise-free FOA)
    ping_loss_probability: 0.0  # probability that a ping is not detected (absent FOA) (>= 0, <= 1)
    lockstep: true  # take part in the lockstep handshake with sim_clock
    command_upstream: ""  # lockstep participant that publishes cmd_vel ('' = none: use the latest command)
    auv_upstream: "auv_sim"  # lockstep participant that publishes the AUV truth
    cmd_vel_topic: "/usv/cmd_vel"  # command input topic
    auv_truth_topic: "/sim/auv/ground_truth"  # AUV truth input topic (ping emission states)
    foa_topic: "/usv/acoustic/foa"  # FOA output topic
    gps_fix_topic: "/usv/gps/fix"  # GPS fix output topic
    gps_vel_topic: "/usv/gps/vel"  # GPS velocity output topic
    ground_truth_topic: "/sim/usv/ground_truth"  # USV truth output topic
