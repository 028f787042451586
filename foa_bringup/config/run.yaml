# Defaults of `foa run` and of every run of `foa sweep`.
# `run` holds the run-level settings; foa_bringup/runconfig.py maps them onto the nodes'
# parameters (step_period -> every node's T0, window_size -> estimator and planner N, seed ->
# both simulators and the planner). `nodes` holds per-node overrides of the nodes' own
# parameters (their documented defaults live in each package's config/). On the command line:
#   foa run -p run.seed=3 -p auv_sim.start_depth=150 -p planner.particles=40
# (`NODE.PARAM:=VALUE` means the same; every name and value is checked against the node's table)
run:
  case: case1          # AUV case (auv_sim/config/cases.yaml): case1 .. case5
  mode: optimized      # USV trajectory: optimized, straight, linear_follow, sin_follow_1/2/3
  seed: 0              # seed of every random draw (simulators and planner); >= 0
  duration: 600.0      # sim time [s] after tick 0; steps = round(duration / step_period)
  step_period: 3.0     # T0, ping interval and step [s], (0, 600]
  window_size: 8       # N, FOA window of the estimator and the planner's CRLB, >= 6
  estimator_method: iterated_ekf   # iterated_ekf (consistent) or rolling_sequential_ekf (the paper's)
  divergence_error: 50.0           # final position error [m] above which a run counts as diverged
nodes:
  auv_sim:
    # The paper's AUV keeps a constant velocity between scripted turns. With the node default
    # sigma_u_a^2 = 1e-4 m^2/s^4 its velocity wanders ~0.06 m/s over a 12-ping window, more
    # than the constant-velocity initial fit accepts, and the tracker does not initialise.
    accel_noise_variance: 1.0e-6     # m^2/s^4
  usv_sim: {}
  estimator:
    # The estimator's default motion model, the IMM (steady and manoeuvre constant-velocity
    # models, a left and a right coordinated turn), is used in the loop too
    # (benchmarks/bench_manoeuvre.py compares it with `-p estimator.motion_model=cv` per case).
    # accel_noise_variance then serves the initial batch phase and `motion_model: cv`.
    # The filter's process noise must cover the AUV's manoeuvres, not only its noise: the
    # tightest scripted turn (case4: 2 m/s at 0.05 rad/s) is a 0.1 m/s^2 lateral acceleration,
    # so sigma_u_a^2 = (0.1 m/s^2)^2. With the paper-like 1e-6 the filter is over-confident in
    # every turning case (NEES in the hundreds); see docs/results.md.
    accel_noise_variance: 1.0e-2     # m^2/s^4
    # The initial constant-velocity fit over ~12 pings assumes the steady AUV above: with the
    # filter's 1e-2 its velocity could wander 1 m/s over the fit and nothing would initialise.
    init_accel_noise_variance: 1.0e-6   # m^2/s^4
  planner: {}
