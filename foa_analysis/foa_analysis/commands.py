"""The analysis subcommands of `foa` (metrics, plot, sweep, report), added to the command
through the `foa.commands` entry points of foa_analysis/setup.py (foa_bringup.plugins): each
add_NAME(subparsers) adds subcommand NAME, whose `func` runs it and returns its exit code.
Bad input raises foa_bringup.cli.BadInput (one line on stderr, exit 2), as the built-in
subcommands do."""

from __future__ import annotations

import os
import sys
from dataclasses import replace

from foa_bringup.cli import BadInput, add_domain_option, domain_lease


def add_metrics(sub) -> None:
    """`foa metrics BAG`."""
    met = sub.add_parser("metrics", help="metrics of a bag with ground truth (AE, RMSE, NEES, MAS/MATR, divergence)")
    met.add_argument("bag", help="rosbag2 bag folder, .mcap file, a foa run folder (its bag/) or a foa replay "
                     "output folder (its estimates/)")
    met.add_argument("--truth", metavar="BAG",
                     help="score the estimates of `bag` against the ground truth (and the USV's commands) of this "
                          "bag instead, e.g. `foa metrics REPLAY_OUT --truth RUN`: a replay of a run's bag, with "
                          "other estimator parameters, against the run's truth (both in the run's enu frame: keep "
                          "the datum the bag carries). Refused where the seeds or run configs differ (a replay records "
                          "those of the bag it replayed) or an estimate lies outside the truth's time span")
    met.add_argument("--final-error-limit", type=float, default=None,
                     help="divergence limit on the final error [m] (default: the run config's divergence_error, "
                          "as in its metrics.yaml; 50 for a bag without one)")
    met.add_argument("--json", action="store_true", help="print JSON")
    met.set_defaults(func=cmd_metrics)


def add_plot(sub) -> None:
    """`foa plot FOLDER`."""
    plot = sub.add_parser("plot", help="redraw the figures of a run folder or a sweep folder")
    plot.add_argument("folder")
    plot.set_defaults(func=cmd_plot)


def add_sweep(sub) -> None:
    """`foa sweep --out DIR`."""
    swp = sub.add_parser("sweep", help="the paper's study (sections 5.1, 5.2) on the fast path",
                         description="Monte Carlo runs (E seeds per cell from the study's first_seed, sweep.yaml) on the fast path, in parallel, "
                                     "resumable: per-run rows in OUT/runs.csv, aggregated tables, figures.")
    swp.add_argument("--out", required=True, help="sweep folder (re-run with the same folder to resume)")
    swp.add_argument("--study", choices=("all", "trajectories", "factors", "estimators", "planner_costs"), default="all",
                     help="cases x trajectories (5.1), factor sweeps (5.2), the estimator comparison, the planner "
                          "cost comparison, or all of them (those the sweep config has)")
    swp.add_argument("--runs", type=int, default=None, help="Monte Carlo runs per cell E (default from sweep.yaml)")
    swp.add_argument("--cases", nargs="+", help="subset of cases")
    swp.add_argument("--modes", nargs="+", help="subset of trajectories")
    swp.add_argument("--factors", nargs="+", help="subset of factors (the sweep config's factors.sweeps; the default's: depth, window_size, "
                          "loss, usv_accel, step_period)")
    swp.add_argument("--duration", type=float, help="sim time per run [s]")
    swp.add_argument("-p", "--set", action="append", metavar="SECTION.NAME=VALUE", help="override for every run")
    swp.add_argument("--config", help="run config YAML laid over foa_bringup/config/run.yaml (as foa run --config); "
                                      "each run's duration, seed, case, mode and method are the sweep's (sweep.yaml, "
                                      "--duration, seeds), whatever the file says")
    swp.add_argument("--sweep-config", help="sweep settings YAML instead of foa_analysis/config/sweep.yaml (its "
                                            "form: studies, runs, first_seed, cases, modes, factor sweeps)")
    swp.add_argument("--workers", type=int, default=1, help="local worker processes")
    swp.add_argument("--scheduler", help="Dask scheduler address (tcp://HOST:PORT) instead of local workers")
    swp.add_argument("--limit", type=int, help="stop after this many new runs (then resume later)")
    swp.add_argument("--no-progress", action="store_true")
    swp.add_argument("--no-figures", action="store_true")
    add_domain_option(swp)
    swp.set_defaults(func=cmd_sweep)


def add_report(sub) -> None:
    """`foa report SWEEP`."""
    rpt = sub.add_parser("report", help="docs/results.md from a finished sweep: the paper's claims, checked")
    rpt.add_argument("sweep", help="sweep folder")
    rpt.add_argument("--out", default=None, help="markdown file (figures go to its folder's figures/; default: "
                     "SWEEP/results.md; make study writes docs/results.md)")
    rpt.set_defaults(func=cmd_report)


def run_divergence_limit(custom_data: dict, default: float = 50.0) -> float:
    """The final-error limit of model.md's divergence test for a bag: its run config's
    run.divergence_error (what its metrics.yaml used), else `default`."""
    import yaml

    try:
        limit = float(yaml.safe_load(custom_data["foa_run_config"])["run"]["divergence_error"])
    except (KeyError, TypeError, ValueError, AttributeError, yaml.YAMLError):
        return default
    return limit if limit > 0 and limit < float("inf") else default


def cmd_metrics(args) -> int:
    import json

    import numpy as np
    import yaml

    from foa_analysis import metrics, tables
    from foa_bringup.bags import BagReadError, bag_custom_data, locate_bag, run_config_digest

    limit = args.final_error_limit
    if limit is not None and not (limit > 0 and limit < float("inf")):
        raise BadInput(f"--final-error-limit {limit}: must be a positive finite distance [m]")
    try:
        bag = locate_bag(args.bag)
        truth_bag = locate_bag(args.truth) if args.truth else bag
    except BagReadError as exc:
        print(f"foa metrics: {exc}", file=sys.stderr)
        return 2
    try:
        run_tables = tables.from_bag(bag)
        truth_tables = tables.from_bag(truth_bag) if args.truth else run_tables
    except BagReadError as exc:
        print(f"foa metrics: {exc} (foa repair makes a readable copy of what is intact)", file=sys.stderr)
        return 2
    custom = bag_custom_data(bag)
    truth_custom = bag_custom_data(truth_bag) if args.truth else custom
    if not len(truth_tables.auv_truth.t):
        hint = "" if args.truth else " (a replay's output: give the bag it replayed with --truth)"
        print(f"foa metrics: {truth_bag} has no ground truth (/sim/auv/ground_truth): nothing to compare with{hint}",
              file=sys.stderr)
        return 2
    if args.truth:
        est, truth = run_tables.estimates, truth_tables.auv_truth
        if not len(est.t):
            print(f"foa metrics: {bag} has no estimates (/auv/estimate) to score", file=sys.stderr)
            return 2
        replayed_seed, truth_seed = custom.get("replayed_seed", custom.get("seed")), truth_custom.get("seed")
        if replayed_seed is not None and truth_seed is not None and str(replayed_seed) != str(truth_seed):
            print(f"foa metrics: the estimates of {bag} come from a run of seed {replayed_seed}, the ground truth of "
                  f"{truth_bag} from seed {truth_seed}: not the truth of these estimates", file=sys.stderr)
            return 2
        source_config, truth_config = custom.get("replayed_config") or run_config_digest(custom), \
            run_config_digest(truth_custom)
        if source_config and truth_config and source_config != truth_config:
            print(f"foa metrics: the estimates of {bag} come from a run of another config than {truth_bag}'s (case, "
                  "mode or settings; run config digests "
                  f"{source_config} and {truth_config}): not the truth of these estimates", file=sys.stderr)
            return 2
        # Every estimate within the truth's span (one truth interval of slack at the ends): past
        # the last truth sample the truth would be extrapolated, not known.
        slack = float(np.max(np.diff(truth.t))) if len(truth.t) > 1 else 0.0
        outside = int(np.sum((est.t < truth.t[0] - slack) | (est.t > truth.t[-1] + slack)))
        if outside:
            print(f"foa metrics: {outside} of the {len(est.t)} estimates of {bag} (stamps {est.t[0]:.1f}-"
                  f"{est.t[-1]:.1f} s) lie outside the ground truth of {truth_bag} ({truth.t[0]:.1f}-"
                  f"{truth.t[-1]:.1f} s): not (all of) the run they replay", file=sys.stderr)
            return 2
        run_tables = replace(run_tables, auv_truth=truth, usv_truth=truth_tables.usv_truth,
                             commands=truth_tables.commands)
    if limit is None:
        limit = run_divergence_limit(truth_custom)
    result = metrics.run_metrics(run_tables, limit)
    # The metrics of a run's metrics.yaml `metrics:` entry, without the per-run sums of squares
    # that the sweep pools (--json: with them), and with the run's seed.
    shown = result.as_dict() if args.json else {k: v for k, v in result.as_dict().items() if not k.startswith("sse_")}
    seed = truth_custom.get("seed")
    if seed is not None:
        shown["seed"] = int(seed) if str(seed).isdigit() else seed
    if args.json:
        print(json.dumps(shown, indent=2))
    else:
        print(yaml.safe_dump(shown, sort_keys=False, default_flow_style=None), end="")
    return 0


def cmd_plot(args) -> int:
    import pathlib

    from foa_bringup.bags import BagReadError

    folder = pathlib.Path(args.folder)
    if (folder / "bag").exists():
        from foa_analysis import tables
        from foa_analysis.plots import run_figures

        try:
            run_tables = tables.from_bag(folder / "bag")
        except BagReadError as exc:
            print(f"foa plot: {exc} (foa repair makes a readable copy)", file=sys.stderr)
            return 2
        paths = run_figures(run_tables, folder / "figures", title=f"({folder.name})")
    elif (folder / "runs.csv").exists():
        from foa_analysis.sweep import draw_figures

        paths = draw_figures(folder)
    else:
        print(f"foa plot: {folder} is neither a run folder (bag/) nor a sweep folder (runs.csv)", file=sys.stderr)
        return 2
    for path in paths:
        print(path)
    return 0


def cmd_sweep(args) -> int:
    import yaml

    from foa_analysis import sweep

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if args.workers < 1:
        raise BadInput(f"--workers {args.workers}: must be >= 1")
    if args.limit is not None and args.limit < 1:
        raise BadInput(f"--limit {args.limit}: must be >= 1")
    try:
        plan = sweep.build_plan(args.study, runs=args.runs, cases=args.cases, modes=args.modes,
                                factors=args.factors, overrides=args.set, duration=args.duration,
                                config=args.config, sweep_config=args.sweep_config)
    except (ValueError, KeyError, OSError, yaml.YAMLError) as exc:
        print(f"foa sweep: {exc}", file=sys.stderr)
        return 2
    from foa_common.isolation import IsolationError

    lease = None
    try:
        if args.domain_id is not None:       # else every run leases a domain of its own
            lease = domain_lease(args, "sweep")
        result = sweep.run_sweep(plan, args.out, workers=args.workers, scheduler=args.scheduler,
                                 progress=not args.no_progress, limit=args.limit, domain_id=args.domain_id)
    except (IsolationError, sweep.SweepConflict) as exc:
        print(f"foa sweep: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"foa sweep: interrupted; {args.out}/runs.csv holds every finished run: run the same command "
              "again to resume", file=sys.stderr)
        return 130
    finally:
        if lease is not None:
            lease.release()
    print(f"{result.done} runs done ({result.skipped} already there), {result.failed} failed; "
          f"wall {result.wall_time:.1f} s -> {args.out}")
    if result.complete:
        for path in sweep.finish(args.out, figures=not args.no_figures):
            print(path)
    return 0 if result.failed == 0 else 1


def cmd_report(args) -> int:
    import pathlib

    from foa_analysis import report
    from foa_analysis.sweep import completeness, unpaired_studies, unplanned_runs

    if not (pathlib.Path(args.sweep) / "runs.csv").exists():
        raise BadInput(f"{args.sweep} has no runs.csv (run foa sweep first)")
    done, planned = completeness(args.sweep)
    if planned is None:
        raise BadInput(f"{args.sweep} has no plan.yaml: cannot tell whether the sweep is complete, so no "
                       "conclusions are written")
    if done < planned:
        raise BadInput(f"{args.sweep} is incomplete: {done} of {planned} planned runs are done; no conclusions "
                       "are written (run the same foa sweep command again to finish it)")
    out = args.out if args.out is not None else str(pathlib.Path(args.sweep) / "results.md")
    report.build(args.sweep, out)
    left = unplanned_runs(args.sweep)
    if left:
        print(f"foa report: {left} runs in {args.sweep}/runs.csv are of seeds their cells were not last swept with "
              "(a first_seed or --runs changed since): left out", file=sys.stderr)
    for study in unpaired_studies(args.sweep):
        print(f"foa report: the {study} cells of {args.sweep} were last swept with different seeds: their paired "
              "comparisons use only the seeds they share (sweep them again with one --runs and first_seed)",
              file=sys.stderr)
    print(f"wrote {out}")
    return 0
