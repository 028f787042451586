"""`foa run`: one closed-loop run into a run folder.

RUN_DIR/
  bag/            MCAP rosbag2 bag (bag.mcap + metadata.yaml): every topic, the config and seed
                  in its custom data and in an MCAP metadata record
  config.yaml     the resolved run config and every node's parameters
  metrics.yaml    steps, sim and wall time, real-time factor, the recording check, the nodes'
                  counters; the post-run hooks' entries first (foa_analysis: `metrics`, the
                  foa_analysis.metrics.RunMetrics of the run)
  figures/        written by a post-run hook (foa_analysis: plan_view.png, errors.png,
                  planner_costs.png)

The post-run hooks are found through the `foa.post_run` entry points (foa_bringup.plugins).
"""

from __future__ import annotations

import math
import pathlib
from dataclasses import dataclass, field

import yaml

from foa_bringup import plugins, runconfig


@dataclass
class RunSummary:
    out_dir: pathlib.Path
    estimates: int
    first_estimate_time: float      # stamp of the first estimate [s]; nan without one
    steps: int                      # steps after tick 0 (the lockstep's ticks less tick 0)
    wall_time: float
    real_time_factor: float
    interrupted: bool
    lost: dict
    recorded: dict
    status_counts: dict = field(default_factory=dict)
    analysis_rows: list = field(default_factory=list)   # the post-run hooks' summary rows


class _PlainDumper(yaml.SafeDumper):
    """safe_dump without anchors and aliases: a value shared by two nodes (the datum) is
    written out at each, as a reader expects."""

    def ignore_aliases(self, data):
        return True


def write_run_config(out_dir, cfg: dict, processes: bool) -> pathlib.Path:
    """out_dir/config.yaml: the resolved run config (under `config:`; `foa run --config` takes
    the file as it is), every node's parameters and the graph."""
    path = pathlib.Path(out_dir) / "config.yaml"
    path.write_text(yaml.dump({"config": cfg, "node_parameters": runconfig.node_parameters(cfg),
                               "graph": "processes" if processes else "in-process"},
                              Dumper=_PlainDumper, sort_keys=False))
    return path


def execute(cfg: dict, out_dir, processes=False, progress=True, figures=True, domain_id=None,
            chunk_size: int = 256 * 1024, live=None) -> RunSummary:
    """live: a foa_bringup.live_view.LiveView shown every recorded message (it only observes:
    the bag is the same with or without it)."""
    from foa_bringup.bags import BagWriter, RecordedMessages
    from foa_bringup.graph import run_graph
    from foa_bringup.replay import status_counts

    out_dir = pathlib.Path(out_dir)
    if (out_dir / "bag").exists():
        raise FileExistsError(f"{out_dir}/bag exists already: choose another --out folder")
    out_dir.mkdir(parents=True, exist_ok=True)
    config_text = runconfig.to_yaml(cfg)
    # Written before tick 0, so that a killed run leaves its config, seed and settings behind
    # (the bag's MCAP metadata record, written first in the file, carries them too).
    write_run_config(out_dir, cfg, processes)
    writer = BagWriter(out_dir / "bag", chunk_size=chunk_size,
                       custom_data={"foa_run_config": config_text, "seed": cfg["run"]["seed"]})
    try:
        # (keep=False: the recorded messages are read back from the bag below, not held in
        # memory for the whole run)
        outcome = run_graph(cfg, writer=live.tee(writer) if live is not None else writer, processes=processes,
                            progress=progress, domain_id=domain_id, keep=False)
    finally:
        writer.close()
    recorded = RecordedMessages(out_dir / "bag")
    finished = plugins.FinishedRun(cfg, out_dir, recorded, figures)
    analysis = [hook(finished) for hook in plugins.post_run_hooks()]
    rtf = outcome.sim_time / outcome.wall_time if outcome.wall_time > 0 else float("inf")
    entries = {}
    for part in analysis:
        entries.update(part.metrics_yaml)
    # "steps" counts the lockstep's ticks, tick 0 included (= the /clock messages).
    (out_dir / "metrics.yaml").write_text(yaml.safe_dump({
        **entries, "steps": outcome.steps_done, "sim_time": outcome.sim_time,
        "wall_time": outcome.wall_time, "real_time_factor": rtf, "interrupted": outcome.interrupted,
        "recording": {"recorded": dict(writer.counts), "lost": outcome.lost},
        "node_counters": outcome.counters}, sort_keys=False))
    estimates = [obj for _, _, obj in RecordedMessages(out_dir / "bag", ["/auv/estimate"])]
    first = estimates[0].header.stamp if estimates else None
    return RunSummary(out_dir, len(estimates), first.sec + first.nanosec * 1e-9 if first else math.nan,
                      max(outcome.steps_done - 1, 0), outcome.wall_time, rtf, outcome.interrupted,
                      outcome.lost, dict(writer.counts), status_counts(estimates),
                      [row for part in analysis for row in part.summary_rows])


def summary_table(summary: RunSummary, cfg: dict) -> str:
    """The printed summary: the run, the post-run hooks' rows (without any, the estimate
    count), then steps, times and the recording check."""
    rows = [("case / trajectory / seed", f"{cfg['run']['case']} / {cfg['run']['mode']} / {cfg['run']['seed']}")]
    rows += summary.analysis_rows or [
        ("estimates / first at", f"{summary.estimates} / {summary.first_estimate_time:.0f} s")]
    rows += [
        ("steps", f"{summary.steps}" + (" (interrupted)" if summary.interrupted else "")),
        ("wall time / real-time factor", f"{summary.wall_time:.1f} s / {summary.real_time_factor:.0f}x"),
        ("messages recorded / lost", f"{sum(summary.recorded.values())} / "
                                     f"{sum(summary.lost.values()) if summary.lost else 0}"),
    ]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k.ljust(width)}  {v}" for k, v in rows)
