metrics:
  estimates: 190
  first_estimate_time: 33.094415938
  rmse_position: 4.803076439596579
  rmse_velocity: 0.14749200192293918
  final_position_error: 6.530876818301148
  mean_nees6: 1.9899867259941553
  mean_nees3: 0.9614279002533636
  nees6_bounds:
  - 5.517481418653767
  - 6.50245612644623
  nees3_bounds:
  - 2.661779919635913
  - 3.3581551055008254
  usv_mas: 2.210170601894416
  usv_matr: 0.16242942843050426
  auv_mas: 1.9993807726091426
  auv_matr: 0.00044344638844959027
  diverged: false
  divergence_reason: ''
  sse_position: 4383.213224075473
  sse_velocity: 4.133239219934896
steps: 201
sim_time: 600.0
wall_time: 4.220676863000335
real_time_factor: 142.15729359898936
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
    /auv/estimate: 190
    /auv/estimate/odometry: 190
    /auv/estimate/path: 19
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
