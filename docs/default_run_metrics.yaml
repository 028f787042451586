metrics:
  estimates: 194
  first_estimate_time: 21.087887787
  rmse_position: 2.589173446978993
  rmse_velocity: 0.09863586788542858
  final_position_error: 1.568067458018232
  mean_nees6: 2.5847764899012344
  mean_nees3: 1.7523234330535282
  nees6_bounds:
  - 5.522377990029227
  - 6.497148522520742
  nees3_bounds:
  - 2.6651805289772046
  - 3.354343566548107
  usv_mas: 2.4935383532874034
  usv_matr: 0.11019617382678752
  auv_mas: 1.9993807726091426
  auv_matr: 0.00044344638844959027
  diverged: false
  divergence_reason: ''
  sse_position: 1300.5409128769695
  sse_velocity: 1.8874326801012742
steps: 201
sim_time: 600.0
wall_time: 10.813373780001712
real_time_factor: 55.486845475520504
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
    commands_rejected_nonfinite: 0
    commands_clamped: 0
    command_timeouts: 0
    pings_lost: 0
    pings_without_auv_truth: 0
  estimator: {}
  planner:
    gps_rejected: 0
    estimate_nonfinite: 0
    gps_covariance_defaulted: 0
    estimate_turn_rate_nonfinite: 0
