"""foa_analysis: what a run's and a study's numbers mean: metrics, the recorded messages as
tables, figures, `foa sweep` and `foa report`. Depends on foa_bringup (the sweep runs runs);
foa_bringup finds this package only through its entry points (foa_bringup.plugins)."""
