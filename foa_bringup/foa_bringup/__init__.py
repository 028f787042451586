"""foa_bringup: the runtime of the `foa` command: closed-loop runs (graph, processes, fast
path) with the recorder, bag replay, repair and info, and the live view. The analysis
(metrics, figures, sweeps, the report) is foa_analysis, found through entry points."""
