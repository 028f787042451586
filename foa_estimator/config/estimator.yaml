# estimator_node: the FOA tracker
# Generated from the node's parameter table (scripts/gen_param_yaml.py); a test
# checks that this file and the node's declared defaults agree.
# Format per entry: value  # meaning [unit] (range)
estimator:
  ros__parameters:
    method: "iterated_ekf"  # estimator (one of rolling_sequential_ekf, iterated_ekf)
    window_size: 8  # FOA measurements per window N (>= 6, <= 100)
    sound_speed: 1500.0  # nominal sound speed c0 [m/s] (>= 1000, <= 2000)
    sound_speed_std: 1.0  # sound speed uncertainty sigma_c [m/s] (>= 0, <= 100)
    accel_noise_variance: 0.001  # AUV acceleration noise variance the filter assumes [m^2/s^4] (> 0, <= 10)
    init_accel_noise_variance: 0.0  # AUV acceleration noise variance the initial constant-velocity fit allows for (0: accel_noise_variance) [m^2/s^4] (>= 0, <= 10)
    gate_probability: 0.9999  # NIS gate probability (chi-square, 1 dof) (>= 0.5, <= 0.999999)
    search_radius: 600.0  # initial search radius around the USV [m] (>= 10, <= 10000)
    search_grid_step: 10.0  # initial search grid step [m] (>= 0.5, <= 500)
    init_max_position_std: 10.0  # accept an initial solution this precise (horizontal std) [m] (>= 0.1, <= 10000)
    prior_mean: [0.0]  # optional prior [x y z vx vy vz] in enu ([0.0] = none) [m, m/s]
    prior_covariance: [0.0]  # diagonal of the prior's covariance ([0.0] = none) [m^2, m^2/s^2]
    datum: [36.8, -121.9, 0.0]  # geodetic origin of the enu frame [lat deg, lon deg, alt m]
    gps_max_gap: 2.5  # GPS samples further apart than this do not bracket an FOA [s] (> 0, <= 60)
    gps_max_extrapolation: 1.0  # extrapolate the USV state at most this far past the last GPS sample [s] (>= 0, <= 60)
    default_gps_position_std: 2.0  # USV position std when a fix has no covariance [m] (> 0, <= 1000)
    default_gps_velocity_std: 0.1  # USV velocity std when a velocity has no covariance [m/s] (> 0, <= 100)
    path_length: 1000  # poses kept in the published estimate path (>= 1, <= 1000000)
    path_publish_every: 10  # publish the (growing) path every this many estimates; it is for display (>= 1, <= 1000000)
    lockstep: false  # take part in the simulation's lockstep handshake
    lockstep_upstream: ["auv_sim", "usv_sim"]  # lockstep participants whose outputs this node reads
    step_period: 3.0  # lockstep step period, the ping interval T0 (0: ticks at any time, as in a replay) [s] (>= 0, <= 600)
    foa_topic: "/usv/acoustic/foa"  # FOA input
    depth_topic: "/usv/acoustic/depth"  # depth report input
    gps_fix_topic: "/usv/gps/fix"  # GPS fix input
    gps_vel_topic: "/usv/gps/vel"  # GPS velocity input
    estimate_topic: "/auv/estimate"  # AuvStateEstimate output
    odometry_topic: "/auv/estimate/odometry"  # estimate as nav_msgs/Odometry
    path_topic: "/auv/estimate/path"  # estimate history as nav_msgs/Path
