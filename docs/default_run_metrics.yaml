metrics:
  estimates: 194
  first_estimate_time: 21.087867131
  rmse_position: 2.7399555978261954
  rmse_velocity: 0.09984532742855234
  final_position_error: 0.7953410553802579
  mean_nees6: 2.4741952540540444
  mean_nees3: 1.6980148027569073
  nees6_bounds:
  - 5.522377990029227
  - 6.497148522520742
  nees3_bounds:
  - 2.6651805289772046
  - 3.354343566548107
  usv_mas: 2.4252129867520833
  usv_matr: 0.10930603587988598
  auv_mas: 1.9995357598460441
  auv_matr: 0.0004128581929846753
  diverged: false
  divergence_reason: ''
  sse_position: 1456.427195543466
  sse_velocity: 1.9340033454070766
steps: 201
sim_time: 600.0
wall_time: 10.485360053997283
real_time_factor: 57.22264156024522
interrupted: false
recording:
  recorded:
    /clock: 201
    /planner/path: 201
    /planner/status: 201
    /sim/auv/ground_truth: 201
    /sim/usv/ground_truth: 201
    /usv/acoustic/depth: 156
    /usv/acoustic/foa: 201
    /usv/cmd_vel: 201
    /usv/gps/fix: 603
    /usv/gps/vel: 603
    /auv/estimate: 194
    /auv/estimate/odometry: 194
    /auv/estimate/path: 20
  lost: {}
node_counters:
  usv_sim:
    command_timeouts: 0
    commands_clamped: 0
    commands_rejected_nonfinite: 0
    pings_lost: 0
    pings_without_auv_truth: 0
  estimator:
    batch_check: 6
    batch_check_skipped_manoeuvre: 10
    depth_gated_outlier: 0
    init_batch_done: 1
    init_batch_not_gaussian: 2
    init_fit_refused: 3
    init_trimmed_foa: 0
    initialised: 1
  planner:
    estimate_nonfinite: 0
    estimate_turn_rate_nonfinite: 0
    gps_covariance_defaulted: 0
    gps_fix_far_from_datum: 0
    gps_rejected: 0
