# sim_clock_node: the lockstep simulation clock
# Generated from the node's parameter table (scripts/gen_param_yaml.py); a test
# checks that this file and the node's declared defaults agree.
# Format per entry: value  # meaning [unit] (range)
sim_clock:
  ros__parameters:
    step_period: 3.0  # sim time between ticks (the ping interval T0) [s] (> 0, <= 3600)
    start_time: 0.0  # sim time of tick 0 [s] (>= 0, <= 1000000000)
    num_steps: 100  # ticks to publish after tick 0 (0: run until stopped) (>= 0, <= 10000000)
    participants: ["auv_sim", "usv_sim"]  # participants that must acknowledge each tick (empty: free-run)
    real_time_factor: 0.0  # pace sim time at this multiple of wall time (0: as fast as possible) (>= 0, <= 1000000)
    ack_timeout: 30.0  # wall time to wait for all acknowledgements of a tick before giving up [s] (> 0, <= 1000000)
    ready_settle: 0.0  # extra wall time to wait once every participant and writer is matched, before tick 0 [s] (>= 0, <= 60)
