"""foa_planner: the receding-horizon USV trajectory planner (cost, LDIW-PSO, baselines)."""
