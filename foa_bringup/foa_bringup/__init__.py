"""foa_bringup: the `foa` command line (bag replay; closed-loop runs and sweeps to come)."""
