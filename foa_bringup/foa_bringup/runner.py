"""`foa run`: one closed-loop run into a run folder.

RUN_DIR/
  bag/            MCAP rosbag2 bag (bag.mcap + metadata.yaml): every topic, the config and seed
                  in its custom data and in an MCAP metadata record
  config.yaml     the resolved run config and every node's parameters
  metrics.yaml    foa_bringup.metrics.RunMetrics, the recording check, wall time, real-time factor
  figures/        plan_view.png, errors.png, planner_costs.png
"""

from __future__ import annotations

import pathlib
from dataclasses import dataclass, field

import yaml

from foa_bringup import metrics, runconfig, tables


@dataclass
class RunSummary:
    out_dir: pathlib.Path
    metrics: metrics.RunMetrics
    steps: int
    wall_time: float
    real_time_factor: float
    interrupted: bool
    lost: dict
    recorded: dict
    status_counts: dict = field(default_factory=dict)


def execute(cfg: dict, out_dir, processes=False, progress=True, figures=True, domain_id=None,
            chunk_size: int = 256 * 1024, live=None) -> RunSummary:
    """live: a foa_bringup.live_view.LiveView shown every recorded message (it only observes:
    the bag is the same with or without it)."""
    from foa_bringup.bags import BagWriter
    from foa_bringup.graph import run_graph

    out_dir = pathlib.Path(out_dir)
    if (out_dir / "bag").exists():
        raise FileExistsError(f"{out_dir}/bag exists already: choose another --out folder")
    out_dir.mkdir(parents=True, exist_ok=True)
    config_text = runconfig.to_yaml(cfg)
    # Written before tick 0, so that a killed run leaves its config, seed and settings behind
    # (the bag's MCAP metadata record, written first in the file, carries them too).
    (out_dir / "config.yaml").write_text(yaml.safe_dump(
        {"config": cfg, "node_parameters": runconfig.node_parameters(cfg),
         "graph": "processes" if processes else "in-process"}, sort_keys=False))
    writer = BagWriter(out_dir / "bag", chunk_size=chunk_size,
                       custom_data={"foa_run_config": config_text, "seed": cfg["run"]["seed"]})
    try:
        outcome = run_graph(cfg, writer=live.tee(writer) if live is not None else writer, processes=processes,
                            progress=progress, domain_id=domain_id)
    finally:
        writer.close()
    run_tables = tables.from_messages(outcome.messages)
    result = metrics.run_metrics(run_tables, cfg["run"]["divergence_error"])
    rtf = outcome.sim_time / outcome.wall_time if outcome.wall_time > 0 else float("inf")
    (out_dir / "metrics.yaml").write_text(yaml.safe_dump({
        "metrics": result.as_dict(), "steps": outcome.steps_done, "sim_time": outcome.sim_time,
        "wall_time": outcome.wall_time, "real_time_factor": rtf, "interrupted": outcome.interrupted,
        "recording": {"recorded": dict(writer.counts), "lost": outcome.lost},
        "node_counters": outcome.counters}, sort_keys=False))
    if figures:
        from foa_bringup.plots import run_figures

        run_figures(run_tables, out_dir / "figures",
                    title=f"({cfg['run']['case']}, {cfg['run']['mode']}, seed {cfg['run']['seed']})")
    from foa_bringup.replay import status_counts

    estimates = [obj for topic, _, obj in outcome.messages if topic == "/auv/estimate"]
    return RunSummary(out_dir, result, outcome.steps_done, outcome.wall_time, rtf, outcome.interrupted,
                      outcome.lost, dict(writer.counts), status_counts(estimates))


def summary_table(summary: RunSummary, cfg: dict) -> str:
    m = summary.metrics
    rows = [
        ("case / trajectory / seed", f"{cfg['run']['case']} / {cfg['run']['mode']} / {cfg['run']['seed']}"),
        ("position RMSE", f"{m.rmse_position:.2f} m"),
        ("velocity RMSE", f"{m.rmse_velocity:.3f} m/s"),
        ("USV MAS / MATR", f"{m.usv_mas:.2f} m/s / {m.usv_matr:.4f} rad/s"),
        ("AUV MAS / MATR", f"{m.auv_mas:.2f} m/s / {m.auv_matr:.4f} rad/s"),
        ("mean NEES 6-dof", f"{m.mean_nees6:.2f} (95% bounds {m.nees6_bounds[0]:.2f}..{m.nees6_bounds[1]:.2f})"),
        ("estimates / first at", f"{m.estimates} / {m.first_estimate_time:.0f} s"),
        ("diverged", "yes: " + m.divergence_reason if m.diverged else "no"),
        ("steps", f"{summary.steps}" + (" (interrupted)" if summary.interrupted else "")),
        ("wall time / real-time factor", f"{summary.wall_time:.1f} s / {summary.real_time_factor:.0f}x"),
        ("messages recorded / lost", f"{sum(summary.recorded.values())} / "
                                     f"{sum(summary.lost.values()) if summary.lost else 0}"),
    ]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k.ljust(width)}  {v}" for k, v in rows)
