"""The post-run hook of `foa run` (the `foa.post_run` entry point of foa_analysis/setup.py;
foa_bringup.plugins): the run's metrics (the `metrics` entry of metrics.yaml and the summary's
rows) and, unless --no-figures, its figures in RUN_DIR/figures/."""

from __future__ import annotations

from foa_analysis import metrics, tables
from foa_bringup.plugins import FinishedRun, PostRun


def analyse_run(run: FinishedRun) -> PostRun:
    run_tables = tables.from_messages(run.messages)
    result = metrics.run_metrics(run_tables, run.cfg["run"]["divergence_error"])
    if run.figures:
        from foa_analysis.plots import run_figures

        cfg = run.cfg["run"]
        run_figures(run_tables, run.out_dir / "figures", title=f"({cfg['case']}, {cfg['mode']}, seed {cfg['seed']})")
    return PostRun(metrics_yaml={"metrics": result.as_dict()}, summary_rows=summary_rows(result))


def summary_rows(m: metrics.RunMetrics) -> list:
    """(label, value) rows of the printed summary of a run."""
    return [
        ("position RMSE", f"{m.rmse_position:.2f} m"),
        ("velocity RMSE", f"{m.rmse_velocity:.3f} m/s"),
        ("USV MAS / MATR", f"{m.usv_mas:.2f} m/s / {m.usv_matr:.4f} rad/s"),
        ("AUV MAS / MATR", f"{m.auv_mas:.2f} m/s / {m.auv_matr:.4f} rad/s"),
        ("mean NEES 6-dof", f"{m.mean_nees6:.2f} (95% bounds {m.nees6_bounds[0]:.2f}..{m.nees6_bounds[1]:.2f})"),
        ("estimates / first at", f"{m.estimates} / {m.first_estimate_time:.0f} s"),
        ("diverged", "yes: " + m.divergence_reason if m.diverged else "no"),
    ]
