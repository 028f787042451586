metrics:
  estimates: 194
  first_estimate_time: 21.087867131
  rmse_position: 2.7450996044166915
  rmse_velocity: 0.0981276174894128
  final_position_error: 0.6066209027348257
  mean_nees6: 2.649971963950648
  mean_nees3: 1.837111910035596
  nees6_bounds:
  - 5.522377990029227
  - 6.497148522520742
  nees3_bounds:
  - 2.6651805289772046
  - 3.354343566548107
  usv_mas: 2.4627050076351376
  usv_matr: 0.11048914997792107
  auv_mas: 1.9995357598460441
  auv_matr: 0.0004128581929846753
  diverged: false
  divergence_reason: ''
  sse_position: 1461.9009366047235
  sse_velocity: 1.8680316869448115
steps: 201
sim_time: 600.0
wall_time: 7.9978071100003945
real_time_factor: 75.02056398056472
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
