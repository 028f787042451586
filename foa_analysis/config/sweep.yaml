# Defaults of `foa sweep` (the study of the paper's sections 5.1 and 5.2, plus our estimator
# comparison). Every run is the run config (foa_bringup/config/run.yaml) with the cell's
# settings on top; the runs of a cell use seeds first_seed .. first_seed + runs - 1 (a study's
# first_seed, 0 where unset), the same in every cell of the study, so a cell is reproducible,
# paired by seed with the others, and extendable. `foa sweep --sweep-config FILE` reads another
# file of this form.
duration: 300.0             # sim time per run [s] (the run config's 600 s halved to fit the study in ~an hour)
trajectories:               # section 5.1: cases x trajectories
  runs: 32                  # Monte Carlo runs per cell E (paired across trajectories by seed)
  first_seed: 1000          # seeds first_seed .. first_seed + runs - 1 (1000-1031): seeds no session ran while the models and the planner were chosen (those used 0-15, 100-123 and 300-320), as issue 11 asks (every study: 0 where unset)
  cases: [case1, case2, case3, case4, case5]
  modes: [optimized, straight, linear_follow, sin_follow_1, sin_follow_2, sin_follow_3]
factors:                    # section 5.2: one factor at a time, optimized trajectory, all cases
  runs: 4
  mode: optimized
  cases: [case1, case2, case3, case4, case5]
  sweeps:
    depth:        {key: auv_sim.start_depth,           values: [0.0, 50.0, 100.0, 150.0, 200.0], unit: m}
    window_size:  {key: run.window_size,               values: [6, 7, 8, 9, 10], unit: ""}
    loss:         {key: auv_sim.depth_loss_probability, values: [0.1, 0.15, 0.2, 0.25, 0.3], unit: ""}
    usv_accel:    {key: usv_sim.accel_noise_variance,  values: [0.01, 0.015, 0.02, 0.025, 0.03], unit: m^2/s^4}
    step_period:  {key: run.step_period,               values: [1.0, 2.0, 3.0, 4.0, 5.0], unit: s}
estimators:                 # the paper's rolling sequential EKF against the consistent iterated EKF
  runs: 8
  mode: optimized
  cases: [case1, case2, case3, case4, case5]
  methods: [iterated_ekf, rolling_sequential_ekf]
planner_costs:              # issue 11: the planner's F1, the paper's windowed CRLB against the posterior (docs/planner.md)
  runs: 8
  mode: optimized
  cases: [case1, case2, case3, case4, case5]
  costs: [crlb, posterior]
