# estimator_node: the FOA tracker
# Generated from the node's parameter table (scripts/gen_param_yaml.py); a test
# checks that this file and the node's declared defaults agree.
# Format per entry: value  # meaning [unit] (range)
estimator:
  ros__parameters:
    # basis: the consistent method (each FOA used once); the paper's rolling_sequential_ekf reuses
    # each FOA N times and is over-confident (NEES), ekf is the iterated update without iterations
    method: "iterated_ekf"  # estimator (one of iterated_ekf, rolling_sequential_ekf, ekf)
    # basis: the paper's middle value (N in 6..10); 6 unknowns need >= 6 FOAs; the batch fit and
    # the CRLB field use it, the filter itself does not depend on it
    window_size: 8  # FOA measurements per window N (>= 6, <= 100)
    # basis: nominal sea-water sound speed; the physical range 1450-1550 m/s is covered by
    # sound_speed_std
    sound_speed: 1500.0  # nominal sound speed c0 [m/s] (>= 1000, <= 2000)
    # basis: per-ping and seasonal variation of c around c0; its FOA term is ~100x below the GPS-
    # velocity term, so the value matters little
    sound_speed_std: 1.0  # sound speed uncertainty sigma_c [m/s] (>= 0, <= 100)
    # basis: an AUV on a leg under speed and heading control wanders ~0.01 m/s per ping interval;
    # a turn is a manoeuvre (motion_model imm) not noise; measured on foreign bags
    # (benchmarks/bench_estimator.py)
    accel_noise_variance: 0.0001  # AUV acceleration noise variance the filter assumes [m^2/s^4] (> 0, <= 10)
    init_accel_noise_variance: 0.0  # AUV acceleration noise variance the initial constant-velocity fit allows for (0: accel_noise_variance) [m^2/s^4] (>= 0, <= 10)
    # basis: a weak prior: survey AUVs turn at up to ~0.05-0.1 rad/s; a straight fit of a turning
    # AUV lags its velocity and starts the track off (tests/test_estimator_turn_fit.py)
    init_turn_rate_std: 0.1  # prior std of the turn rate in the initial coordinated-turn fit of a batch the AUV turned through (0: constant-velocity fits only) [rad/s] (>= 0, <= 1)
    # basis: a 3.9-sigma gate: rejects outliers, lets through 1 in 10^4 good FOAs
    gate_probability: 0.9999  # NIS gate probability (chi-square, 1 dof) (>= 0.5, <= 0.999999)
    # basis: the acoustic range of a modem-class link at 10-15 kHz; the AUV must be within it to
    # be heard
    search_radius: 600.0  # initial search radius around the USV [m] (>= 10, <= 10000)
    # basis: finer than the basin of attraction of the local fit at the ranges the search covers
    search_grid_step: 10.0  # initial search grid step [m] (>= 0.5, <= 500)
    # basis: survey AUVs run at 1-2.5 m/s; twice that is no AUV but a track running away (a wrong
    # turn sense, a diverged velocity); raise it for a faster vehicle
    search_max_speed: 4.0  # AUV horizontal speed bound: the initial search's velocities are clipped to it, and a track whose estimated speed exceeds it is declared LOST and re-initialised [m/s] (> 0.1, <= 50)
    # basis: TRACKING means metre-level: a 10 m horizontal std, about the spread of a good
    # window's CRLB at 100-300 m
    tracking_max_position_std: 10.0  # horizontal position std above which the status stays INITIALIZING [m] (>= 0.1, <= 10000)
    # basis: beyond the search radius the estimate says nothing the search region did not
    max_position_std: 1000.0  # an estimate less certain than this (horizontal std) is not published as a position: status LOST [m] (>= 1, <= 1000000)
    # basis: no AUV moves a kilometre beyond its speed between two FOAs; such a jump is a broken
    # filter
    max_jump: 1000.0  # a jump beyond this plus the search speed x time is not published: status LOST, re-initialise [m] (>= 1, <= 1000000)
    # basis: the left/right and fore/aft mirrors of a symmetric geometry, and their combination
    max_hypotheses: 4  # modes (mirror solutions) carried at once (>= 1, <= 16)
    prior_mean: [0.0]  # optional prior [x y z vx vy vz] in enu ([0.0] = none) [m, m/s]
    prior_covariance: [0.0]  # diagonal of the prior's covariance ([0.0] = none) [m^2, m^2/s^2]
    # basis: the enu origin is the user's choice; without one, the first fix makes a frame near
    # the data (never a datum of our simulator's)
    datum: [0.0]  # geodetic origin of the enu frame [lat deg, lon deg, alt m]; [0.0]: the first usable GPS fix, logged (with usv_height gps_altitude its altitude is taken as the sea surface's) [deg, deg, m]
    # basis: NavSatFix altitude is above the WGS 84 ellipsoid: it misses the sea surface by the
    # geoid undulation (-106..+85 m) and the tide, which the AUV's z = -depth does not see
    # (foa_common.conversions)
    usv_height: "sea_surface"  # the USV hydrophone's z: sea_surface (z = -hydrophone_depth; the fix's altitude unused, NaN allowed) or gps_altitude (the fix's altitude against the datum's, which must then be the sea surface's) (one of sea_surface, gps_altitude)
    # basis: the simulators' and the contract's USV: the hydrophone at the surface; set your
    # vehicle's
    hydrophone_depth: 0.0  # usv_height sea_surface: the hydrophone's depth below the sea surface [m] (>= 0, <= 1000)
    # basis: the vertical std the estimator was validated with (the simulated GNSS's 2 m): a sea's
    # heave alone (0.25 m) shrinks the FOA noise budget, and the initial fit's chi-square test
    # then refused a manoeuvring AUV's batches for 700 s
    # (tests/test_closed_loop_stays_with_auv.py)
    usv_heave_std: 2.0  # usv_height sea_surface: std of the hydrophone's z about it (heave, draft, a pole-mounted hydrophone's swing) [m] (> 0, <= 100)
    # basis: usv_height sea_surface: the tilt of the local vertical, d/R, shifts a 100 m deep AUV
    # by 1.6 m at 100 km
    max_datum_distance: 100000.0  # GPS fixes farther than this (horizontally) from the datum are refused (a wrong datum; with usv_height sea_surface the local vertical tilts by d/R from the enu z: 0.9 deg at 100 km; with gps_altitude the enu plane leaves the sea by d^2/2R: 31 m at 20 km, so lower it) [m] (>= 1, <= 10000000)
    # basis: measured, not assumed: 3 GPS intervals lets one sample drop out at any rate
    gps_max_gap: 0.0  # GPS samples further apart than this do not bracket an FOA (0: 3 x the measured GPS interval) [s] (>= 0, <= 60)
    # basis: measured: 1.5 GPS intervals, the wait for the next sample that never came
    gps_max_extrapolation: 0.0  # extrapolate the USV state at most this far past the last GPS sample (0: 1.5 x the measured GPS interval) [s] (>= 0, <= 60)
    # basis: no driver delays a GPS sample by 10 s; an FOA that far ahead has a wrong clock
    gps_max_lead: 10.0  # an FOA stamped more than this after the newest GPS sample is a clock error: rejected [s] (> 0, <= 3600)
    # basis: a consumer GNSS receiver's horizontal error when the fix carries no covariance
    default_gps_position_std: 2.0  # USV position std when a fix has no covariance [m] (> 0, <= 1000)
    # basis: a consumer GNSS receiver's velocity error when the message carries no covariance
    default_gps_velocity_std: 0.1  # USV velocity std when a velocity has no covariance [m/s] (> 0, <= 100)
    path_length: 1000  # poses kept in the published estimate path (>= 1, <= 1000000)
    path_publish_every: 10  # publish the (growing) path every this many estimates; it is for display (>= 1, <= 1000000)
    lockstep: false  # take part in the simulation's lockstep handshake
    lockstep_upstream: ["auv_sim", "usv_sim"]  # lockstep participants whose outputs this node reads
    # basis: a replay (or a live vehicle) ticks at any time; only a lockstep simulation sets it,
    # and the estimator measures the ping interval from the stamps whatever it is
    step_period: 0.0  # lockstep step period of a simulation (0: ticks at any time, as in a replay; the estimator itself measures the ping interval from the stamps) [s] (>= 0, <= 600)
    diagnostics_period: 1.0  # period of /diagnostics, in every state [s] (>= 0.01, <= 3600)
    foa_topic: "/usv/acoustic/foa"  # FOA input
    depth_topic: "/usv/acoustic/depth"  # depth report input
    gps_fix_topic: "/usv/gps/fix"  # GPS fix input
    gps_vel_topic: "/usv/gps/vel"  # GPS velocity input
    estimate_topic: "/auv/estimate"  # AuvStateEstimate output
    odometry_topic: "/auv/estimate/odometry"  # estimate as nav_msgs/Odometry
    path_topic: "/auv/estimate/path"  # estimate history as nav_msgs/Path
    # basis: measured on foreign bags (benchmarks/compare_motion_models.py, 15 straight-leg bags):
    # imm's second-half RMSE is 0.6-1.4 x the posterior CRLB, cv's (1e-4) 1.0-8.4 x; a real AUV's
    # noise is unknown, the steady/manoeuvre pair covers both
    motion_model: "imm"  # motion model of the filter: cv (one constant-velocity model, accel_noise_variance) or imm (interacting multiple model: steady constant velocity, a left and a right coordinated turn estimating their turn rate, a manoeuvre, a heading change) (one of cv, imm)
    imm_accel_noise_variances: [1e-05, 0.0001, 0.0001, 0.01, 0.01]  # imm: acceleration noise variance of each model (a steady leg, a left and a right coordinated turn, a manoeuvre, a heading change); across the course where imm_along_accel_noise_variances differs [m^2/s^4] (> 0, <= 10)
    imm_mean_sojourn: [100.0, 40.0, 40.0, 40.0, 40.0]  # imm: mean time the AUV stays in each model (stay probability exp(-dt/sojourn) over an elapsed dt) [s] (> 0, <= 1000000)
    # basis: an AUV turns at constant speed; from a USV trailing it the FOA sees its speed, not
    # its heading (README, known limits: benchmarks/bench_manoeuvre.py --variants
    # imm,imm_isotropic)
    imm_along_accel_noise_variances: [0.0, 0.0, 0.0, 0.0, 1e-05]  # imm: acceleration noise variance of each model along its horizontal course and vertically, <= its imm_accel_noise_variances entry, which then acts across the course alone (0: that model isotropic); cv_heading changes its heading at constant speed [m^2/s^4] (>= 0, <= 10)
    imm_model_names: ["cv_steady", "turn_left", "turn_right", "cv_manoeuvre", "cv_heading"]  # imm: name of each model (AuvStateEstimate.model_names, /diagnostics)
    imm_turn_rate_noises: [0.0, 5e-06, 5e-06, 0.0, 0.0]  # imm: turn-rate random-walk variance of each model (0: a constant-velocity model; > 0: a coordinated-turn model that estimates the AUV's turn rate) [rad^2/s^3] (>= 0, <= 1)
    imm_turn_rate_prior_means: [0.0, 0.03, -0.03, 0.0, 0.0]  # imm: turn rate each turn model starts a turn from (ignored for constant-velocity models; counter-clockwise positive) [rad/s] (>= -1, <= 1)
    # basis: survey AUVs turn at up to ~0.05 rad/s
    imm_turn_rate_prior_std: 0.02  # imm: std of the turn rate when the AUV enters a turn (a constant-velocity model hands the turn model 0 +- this) [rad/s] (> 0, <= 1)
