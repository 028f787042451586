"""`foa sweep`: the study as many fast-path runs, in parallel, resumable.

A plan is a list of runs, each (study, cell, seed) with the overrides that make it. Runs go to
local worker processes (`workers`) or to a Dask cluster (`scheduler`); every finished run adds
a row to OUT/runs.csv (rewritten sorted, atomically, so an interrupted sweep leaves a valid
file) and its error trace to OUT/traces/. Re-running with the same OUT skips the runs already
there. runs.csv holds only what (config, seed) determines; wall times go to OUT/timing.csv.
`finish` writes the aggregated tables (cells.csv, factors.csv, estimators.csv) and figures.
"""

from __future__ import annotations

import csv
import math
import os
import pathlib
import time
from dataclasses import dataclass

import numpy as np
import yaml

from foa_analysis import metrics
from foa_bringup import runconfig

ROW_FIELDS = ["study", "cell", "case", "mode", "method", "factor", "value", "seed", "estimates",
              "first_estimate_time", "rmse_position", "rmse_velocity", "final_position_error", "mean_nees6",
              "mean_nees3", "usv_mas", "usv_matr", "auv_mas", "auv_matr", "diverged", "divergence_reason",
              "sse_position", "sse_velocity"]


@dataclass(frozen=True)
class RunTask:
    study: str
    cell: str
    case: str
    mode: str
    method: str
    factor: str
    value: str
    seed: int
    overrides: tuple
    config_path: str

    @property
    def key(self):
        return (self.study, self.cell, self.seed)


def default_sweep_path() -> pathlib.Path:
    try:
        from ament_index_python.packages import get_package_share_directory

        return pathlib.Path(get_package_share_directory("foa_analysis")) / "config" / "sweep.yaml"
    except Exception:   # running from the source tree
        return pathlib.Path(__file__).resolve().parents[1] / "config" / "sweep.yaml"


# The keys each study's section of sweep.yaml may hold (a misspelt one, first-seed, is refused).
SECTION_KEYS = {"trajectories": {"runs", "first_seed", "cases", "modes"},
                "factors": {"runs", "first_seed", "mode", "cases", "sweeps"},
                "estimators": {"runs", "first_seed", "mode", "cases", "methods"},
                "planner_costs": {"runs", "first_seed", "mode", "cases", "costs"}}


def _check_spec(spec, source, studies, explicit, duration) -> list:
    """Refuse a sweep config that is not of sweep.yaml's form, naming what is wrong; returns the
    studies to plan (those of `studies` the file has)."""
    if not isinstance(spec, dict):
        raise ValueError(f"sweep config {source}: not a mapping of sweep.yaml's form (duration, trajectories, "
                         "factors, estimators, planner_costs)")
    if duration is None and (isinstance(spec.get("duration"), bool)
                             or not isinstance(spec.get("duration"), (int, float))):
        raise ValueError(f"sweep config {source}: duration {spec.get('duration')!r} must be a number of seconds "
                         "(or pass --duration)")
    unknown = sorted(set(spec) - {"duration", *SECTION_KEYS})
    if unknown:
        raise ValueError(f"sweep config {source}: unknown key(s) {', '.join(map(str, unknown))} "
                         f"(known: duration, {', '.join(SECTION_KEYS)})")
    kept = []
    for name in studies:
        if name not in spec:
            if explicit:
                raise ValueError(f"sweep config {source} has no {name} section")
            continue
        section = spec[name]
        if not isinstance(section, dict):
            raise ValueError(f"sweep config {source}: {name} must be a mapping (runs, cases, ...), not {section!r}")
        extra = sorted(set(section) - SECTION_KEYS[name])
        if extra:
            raise ValueError(f"sweep config {name}: unknown key(s) {', '.join(map(str, extra))} "
                             f"(known: {', '.join(sorted(SECTION_KEYS[name]))})")
        missing = sorted((SECTION_KEYS[name] - {"first_seed"}) - set(section))
        if missing:
            raise ValueError(f"sweep config {name}: missing {', '.join(missing)}")
        for key, low in (("runs", 1), ("first_seed", 0)):
            value = section.get(key, low)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"sweep config {name}.{key} {value!r}: must be an integer >= {low}")
        for key in ("cases", "modes", "methods", "costs"):
            if key in section and (not isinstance(section[key], list) or not section[key]):
                raise ValueError(f"sweep config {name}.{key} {section[key]!r}: must be a non-empty list")
        if name == "factors" and not isinstance(section["sweeps"], dict):
            raise ValueError(f"sweep config factors.sweeps {section['sweeps']!r}: must be a mapping of factors")
        kept.append(name)
    return kept


def build_plan(study="all", runs=None, cases=None, modes=None, factors=None, overrides=None, duration=None,
               config=None, sweep_config=None):
    """The runs of a study: 'trajectories' (5.1), 'factors' (5.2), 'estimators', 'planner_costs'
    or 'all'."""
    from foa_common.params import nearest

    if runs is not None and runs < 1:
        raise ValueError(f"--runs {runs}: must be >= 1 (Monte Carlo runs per cell)")
    for option, given, (node, name) in (("--cases", cases, ("auv_sim", "case")), ("--modes", modes, ("planner", "mode"))):
        known = next(p for p in runconfig.param_table(node) if p.name == name).choices
        for value in given or ():
            if value not in known:
                raise ValueError(f"{option}: unknown {name} {value!r}{nearest(value, known)} (known: {', '.join(known)})")
    source = sweep_config or default_sweep_path()
    try:
        spec = yaml.safe_load(pathlib.Path(source).read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"sweep config {source}: not valid YAML ({exc})".replace("\n", " ")) from None
    studies = ["trajectories", "factors", "estimators", "planner_costs"] if study == "all" else [study]
    # (with 'all', a study the file leaves out is not run; one asked for by name must be there)
    studies = _check_spec(spec, source, studies, explicit=study != "all", duration=duration)
    base = list(overrides or []) + [f"run.duration={spec['duration'] if duration is None else duration}"]
    config_path = str(config or runconfig.default_config_path())
    runconfig.apply_overrides(runconfig.load(config_path), base)    # refuse bad overrides now
    tasks = []

    def add(study_name, cell, case, mode, method, factor, value, extra, n):
        # Seeds first_seed .. first_seed + n - 1 (sweep.yaml, per study; 0 where unset; checked
        # by _check_spec): the same seeds in every cell of a study, so its cells are paired by seed.
        first = spec[study_name].get("first_seed", 0)
        for seed in range(first, first + n):
            tasks.append(RunTask(study_name, cell, case, mode, method, factor, str(value), seed,
                                 tuple(base + [f"run.case={case}", f"run.mode={mode}",
                                               f"run.estimator_method={method}", f"run.seed={seed}"] + extra),
                                 config_path))

    if "trajectories" in studies:
        s = spec["trajectories"]
        for case in cases or s["cases"]:
            for mode in modes or s["modes"]:
                add("trajectories", f"{case}/{mode}", case, mode, "iterated_ekf", "", "", [], runs or s["runs"])
    if "factors" in studies:
        s = spec["factors"]
        for name, sweep in s["sweeps"].items():
            if factors and name not in factors:
                continue
            for case in cases or s["cases"]:
                for value in sweep["values"]:
                    add("factors", f"{name}={value}/{case}", case, s["mode"], "iterated_ekf", name, value,
                        [f"{sweep['key']}={value}"], runs or s["runs"])
    if "estimators" in studies:
        s = spec["estimators"]
        for case in cases or s["cases"]:
            for method in s["methods"]:
                add("estimators", f"{case}/{method}", case, s["mode"], method, "", "", [], runs or s["runs"])
    if "planner_costs" in studies:
        s = spec["planner_costs"]
        for case in cases or s["cases"]:
            for cost in s["costs"]:
                add("planner_costs", f"{case}/cost={cost}", case, s["mode"], "iterated_ekf", "cost", cost,
                    [f"planner.cost={cost}"], runs or s["runs"])
    if factors:
        if "factors" not in spec:
            raise ValueError("--factors: the sweep config has no factors section")
        unknown = set(factors) - set(spec["factors"]["sweeps"])
        if unknown:
            raise ValueError(f"unknown factors {sorted(unknown)} (known: {sorted(spec['factors']['sweeps'])})")
    # Each run's config must resolve (e.g. a value out of range is refused before any run starts).
    for task in tasks[:: max(1, len(tasks) // 50)]:
        runconfig.apply_overrides(runconfig.load(config_path), list(task.overrides))
    return tasks


def run_one(task: RunTask, domain_id=None):
    """One fast-path run: (row, trace arrays, wall time). Runs in a worker process, in a DDS
    domain of its own (or domain_id)."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from foa_analysis import tables
    from foa_bringup.graph import run_direct

    cfg = runconfig.apply_overrides(runconfig.load(task.config_path), list(task.overrides))
    outcome = run_direct(cfg, domain_id=domain_id)
    if outcome.interrupted:     # never record a cut-short run as a result
        raise RuntimeError(f"run {task.cell} seed {task.seed} was interrupted after {outcome.steps_done} steps")
    run_tables = tables.from_messages(outcome.messages)
    result = metrics.run_metrics(run_tables, cfg["run"]["divergence_error"]).as_dict()
    row = {"study": task.study, "cell": task.cell, "case": task.case, "mode": task.mode, "method": task.method,
           "factor": task.factor, "value": task.value, "seed": task.seed}
    row.update({k: result[k] for k in ROW_FIELDS if k in result})
    t, ae_p, ae_v = metrics.errors_over_time(run_tables)
    return row, {"t": t, "ae_position": ae_p, "ae_velocity": ae_v}, outcome.wall_time


def _format(value):
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    return str(value)


def read_rows(path) -> list:
    path = pathlib.Path(path)
    if not path.exists():
        return []
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _write_rows(path, rows):
    path = pathlib.Path(path)
    rows = sorted(rows, key=lambda r: (r["study"], r["cell"], int(r["seed"])))
    tmp = path.with_suffix(".tmp")
    with open(tmp, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=ROW_FIELDS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _format(row[k]) for k in ROW_FIELDS})
    os.replace(tmp, path)


def _trace_name(task_or_row):
    get = (lambda k: getattr(task_or_row, k)) if isinstance(task_or_row, RunTask) else task_or_row.get
    return f"{get('study')}__{get('cell').replace('/', '__').replace('=', '-')}__seed{get('seed')}.npz"


@dataclass
class SweepResult:
    done: int
    skipped: int
    failed: int
    wall_time: float
    complete: bool


def completeness(out) -> tuple:
    """(runs in OUT/runs.csv that the plan holds, runs the plan holds) of a sweep folder; the
    plan is OUT/plan.yaml, written when the sweep started ((n, None) without one)."""
    out = pathlib.Path(out)
    rows = read_rows(out / "runs.csv")
    plan_path = out / "plan.yaml"
    if not plan_path.exists():
        return len(rows), None
    plan = yaml.safe_load(plan_path.read_text()) or {}
    seeds = plan.get("seeds") or {}
    if seeds:
        # Every cell the folder was swept with, now or before (a resume of fewer cells does not
        # make an unfinished one look done), at the seeds it was last swept with.
        planned = {(cell, int(seed)) for cell, values in seeds.items() for seed in values}
        done = sum(1 for r in rows if (f"{r['study']}:{r['cell']}", int(r["seed"])) in planned)
        return done, len(planned)
    cells = set(plan.get("cells") or [])
    done = sum(1 for r in rows if f"{r['study']}:{r['cell']}" in cells) if cells else len(rows)
    return done, int(plan.get("runs", 0))


def _read_plan(out) -> dict:
    """OUT/plan.yaml ({} without one)."""
    plan_path = pathlib.Path(out) / "plan.yaml"
    return (yaml.safe_load(plan_path.read_text()) or {}) if plan_path.exists() else {}


def unpaired_studies(out) -> list:
    """The studies of a sweep folder whose cells were last swept with different seeds (their
    paired comparisons use only the seeds the cells share)."""
    plan = _read_plan(out)
    by_study = {}
    for cell, values in (plan.get("seeds") or {}).items():
        by_study.setdefault(cell.split(":", 1)[0], set()).add(tuple(sorted(int(v) for v in values)))
    return sorted(study for study, sets in by_study.items() if len(sets) > 1)


def unplanned_runs(out) -> int:
    """Runs in OUT/runs.csv whose seed is not one their cell was last swept with (left out of
    the tables and the report)."""
    plan = _read_plan(out)
    return sum(not _planned(plan, r) for r in read_rows(pathlib.Path(out) / "runs.csv"))


def _planned(plan: dict, row) -> bool:
    """Whether a runs.csv row's seed is one its cell was last swept with (plan.yaml's seeds; a
    cell without an entry, a folder swept before they were recorded: every seed)."""
    seeds = (plan.get("seeds") or {}).get(f"{row['study']}:{row['cell']}")
    return seeds is None or int(row["seed"]) in set(seeds)


class SweepConflict(ValueError):
    """A sweep folder holds runs of a cell made with other settings than the plan's."""


def _cell_digest(base: dict, overrides) -> str:
    """runconfig.digest of a cell's resolved run config without its seed (base: run.yaml with
    the --config file laid over it, runconfig.load; then the cell's overrides): what its runs
    are made from, whatever the file is called, wherever it lies and in whatever order it lists
    them."""
    cfg = runconfig.apply_overrides(base, [o for o in overrides if not o.startswith("run.seed=")])
    cfg["run"].pop("seed", None)
    return runconfig.digest(cfg)


def _cell_settings(tasks) -> dict:
    """{"study:cell": [the cell's overrides..., "config=sha256:DIGEST"]}: what a cell's runs are a
    function of besides their seed (the duration, T0, N and node settings are among the
    overrides; DIGEST, _cell_digest, is of the whole resolved config: an edited --config file
    is another config, the same contents under another path the same one)."""
    settings, bases = {}, {}
    for t in tasks:
        key = f"{t.study}:{t.cell}"
        if key not in settings:
            if t.config_path not in bases:      # (each config file read once, not once per cell)
                bases[t.config_path] = runconfig.load(t.config_path)
            overrides = [str(o) for o in t.overrides if not str(o).startswith("run.seed=")]
            settings[key] = [*overrides, f"config=sha256:{_cell_digest(bases[t.config_path], overrides)}"]
    return settings


def _current(entry, bases: dict):
    """An earlier plan.yaml's settings entry in the current form: a folder swept before the
    digest recorded its config as config=PATH; that reads as PATH's config now (as it was
    compared then), so a study folder of an earlier version still resumes. bases: the configs
    read so far, by path."""
    if not entry or not str(entry[-1]).startswith("config=") or str(entry[-1]).startswith("config=sha256:"):
        return entry
    path = str(entry[-1])[len("config="):]
    if not pathlib.Path(path).exists():
        return entry
    try:
        if path not in bases:
            bases[path] = runconfig.load(path)
        return [*entry[:-1], f"config=sha256:{_cell_digest(bases[path], [str(o) for o in entry[:-1]])}"]
    except runconfig.ConfigError:
        return entry


def run_sweep(tasks, out, workers=1, scheduler=None, progress=True, limit=None, domain_id=None) -> SweepResult:
    out = pathlib.Path(out)
    settings = _cell_settings(tasks)
    plan_path = out / "plan.yaml"
    kept, kept_seeds = {}, {}
    if plan_path.exists():
        # A resumed sweep takes the runs already there: only if they were made as it would make them
        # (a resume with another --duration or -p once reported the old runs as the new ones).
        earlier_plan = yaml.safe_load(plan_path.read_text()) or {}
        kept = earlier_plan.get("settings") or {}
        kept_seeds = earlier_plan.get("seeds") or {}
        bases = {}
        earlier = {cell: _current(entry, bases) for cell, entry in kept.items() if cell in settings}
        clash = sorted(cell for cell in settings if cell in earlier and earlier[cell] != settings[cell])
        if clash:
            cell = clash[0]
            raise SweepConflict(f"{out} holds runs of {len(clash)} of these cells made with other settings "
                                f"({cell}: {earlier[cell]} there, {settings[cell]} now): choose another --out, "
                                "or remove the folder to start again")
    (out / "traces").mkdir(parents=True, exist_ok=True)
    seeds = {}
    for t in tasks:
        seeds.setdefault(f"{t.study}:{t.cell}", []).append(int(t.seed))
    plan_path.write_text(yaml.safe_dump(
        # (the settings of cells swept before and not now are kept: a later resume of them is checked too)
        # seeds: the seeds each cell was last swept with; runs of other seeds (a sweep.yaml whose
        # first_seed has changed since) stay in runs.csv but are neither counted nor reported.
        {"runs": len(tasks), "cells": sorted({f"{t.study}:{t.cell}" for t in tasks}), "settings": {**kept, **settings},
         "seeds": {**kept_seeds, **{cell: sorted(v) for cell, v in seeds.items()}}},
        sort_keys=False))
    rows = {(r["study"], r["cell"], int(r["seed"])): r for r in read_rows(out / "runs.csv")}
    todo = [t for t in tasks if t.key not in rows]
    skipped = len(tasks) - len(todo)
    if limit is not None:
        todo = todo[:limit]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(tasks), initial=skipped, unit="run", desc="foa sweep")
    start = time.monotonic()
    done = failed = 0
    timing = out / "timing.csv"

    def finished(task, result):
        nonlocal done
        row, trace, wall = result
        np.savez(out / "traces" / _trace_name(task), **trace)
        rows[task.key] = row
        _write_rows(out / "runs.csv", rows.values())
        new = not timing.exists()
        with open(timing, "a") as fh:
            if new:
                fh.write("study,cell,seed,wall_time_s\n")
            fh.write(f"{task.study},{task.cell},{task.seed},{wall:.3f}\n")
        done += 1
        if bar is not None:
            bar.update(1)

    def failure(task, exc):
        nonlocal failed
        failed += 1
        with open(out / "failures.log", "a") as fh:
            fh.write(f"{task.study} {task.cell} seed {task.seed}: {type(exc).__name__}: {exc}\n")

    try:
        if scheduler:
            from distributed import Client, as_completed

            with Client(scheduler) as client:
                futures = {client.submit(run_one, t, domain_id, pure=False): t for t in todo}
                for future in as_completed(futures):
                    try:
                        finished(futures[future], future.result())
                    except Exception as exc:
                        failure(futures[future], exc)
        elif workers <= 1:
            for task in todo:
                try:
                    finished(task, run_one(task, domain_id))
                except Exception as exc:
                    failure(task, exc)
        else:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor, as_completed as done_first

            with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
                futures = {pool.submit(run_one, t, domain_id): t for t in todo}
                try:
                    for future in done_first(futures):
                        try:
                            finished(futures[future], future.result())
                        except Exception as exc:
                            failure(futures[future], exc)
                except KeyboardInterrupt:
                    # Ctrl-C reaches the workers too (their runs end unrecorded): drop the queue.
                    pool.shutdown(wait=True, cancel_futures=True)
                    raise
    finally:
        if bar is not None:
            bar.close()
    complete = all(t.key in rows for t in tasks)
    return SweepResult(done, skipped, failed, time.monotonic() - start, complete)


# ---- aggregation ----------------------------------------------------------------------------
AGG_FIELDS = ["runs", "rmse_position", "rmse_velocity", "usv_mas", "usv_matr", "auv_matr", "mean_nees6",
              "mean_nees3", "diverged_fraction", "estimates_mean"]


def aggregate(rows):
    """Pooled RMSE (all runs' and steps' squared errors), mean MAS/MATR/NEES, divergence rate."""
    def f(r, k):
        return float(r[k])

    n_est = np.array([f(r, "estimates") for r in rows])
    nees6 = [f(r, "mean_nees6") for r in rows if math.isfinite(f(r, "mean_nees6"))]
    nees3 = [f(r, "mean_nees3") for r in rows if math.isfinite(f(r, "mean_nees3"))]
    return {
        "runs": len(rows),
        "rmse_position": metrics.pooled_rmse([f(r, "sse_position") for r in rows], n_est),
        "rmse_velocity": metrics.pooled_rmse([f(r, "sse_velocity") for r in rows], n_est),
        "usv_mas": float(np.mean([f(r, "usv_mas") for r in rows])),
        "usv_matr": float(np.mean([f(r, "usv_matr") for r in rows])),
        "auv_matr": float(np.mean([f(r, "auv_matr") for r in rows])),
        "mean_nees6": float(np.mean(nees6)) if nees6 else float("nan"),
        "mean_nees3": float(np.mean(nees3)) if nees3 else float("nan"),
        "diverged_fraction": float(np.mean([r["diverged"] == "True" for r in rows])),
        "estimates_mean": float(np.mean(n_est)),
    }


def _write_table(path, keys, groups):
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(list(keys) + AGG_FIELDS)
        for key, rows in groups:
            agg = aggregate(rows)
            writer.writerow(list(key) + [_format(agg[k]) for k in AGG_FIELDS])


def tables_of(out):
    """{study: [(group key, rows)]} of a sweep folder's runs.csv: the runs of the seeds each cell
    was last swept with (plan.yaml's seeds; _planned)."""
    rows = read_rows(pathlib.Path(out) / "runs.csv")
    plan = _read_plan(out)
    grouped = {}
    for r in rows:
        if not _planned(plan, r):
            continue
        if r["study"] == "trajectories":
            key = (r["case"], r["mode"])
        elif r["study"] == "factors":
            key = (r["factor"], r["value"], r["case"])
        elif r["study"] == "planner_costs":
            key = (r["case"], r["value"])
        else:
            key = (r["case"], r["method"])
        grouped.setdefault(r["study"], {}).setdefault(key, []).append(r)
    return {study: sorted(groups.items()) for study, groups in grouped.items()}


def finish(out, figures=True) -> list:
    out = pathlib.Path(out)
    tabs = tables_of(out)
    paths = []
    heads = {"trajectories": ("case", "mode"), "factors": ("factor", "value", "case"), "estimators": ("case", "method"),
             "planner_costs": ("case", "cost")}
    names = {"trajectories": "cells.csv", "factors": "factors.csv", "estimators": "estimators.csv",
             "planner_costs": "planner_costs.csv"}
    for study, groups in tabs.items():
        _write_table(out / names[study], heads[study], groups)
        paths.append(out / names[study])
    if figures:
        paths += draw_figures(out, tabs)
    return paths


def draw_figures(out, tabs=None) -> list:
    """The sweep's figures; tabs: tables_of(out), if the caller has read them already."""
    from foa_analysis.plots import sweep_figures

    out = pathlib.Path(out)
    tabs = tables_of(out) if tabs is None else tabs
    cells, traces, factor_cells = [], {}, {}
    for (case, mode), rows in tabs.get("trajectories", []):
        cells.append({"case": case, "mode": mode, **aggregate(rows)})
        series = []
        for r in rows:
            path = out / "traces" / _trace_name(r)
            if path.exists():
                with np.load(path) as data:
                    series.append((data["t"], data["ae_position"]))
        if series:
            grid = np.unique(np.concatenate([s[0] for s in series]))
            stacked = np.array([np.interp(grid, t, ae, left=np.nan, right=np.nan) for t, ae in series if len(t)])
            if len(stacked):
                with np.errstate(all="ignore"):
                    traces[(case, mode)] = (grid, np.nanmean(stacked, axis=0))
    for (factor, value, case), rows in tabs.get("factors", []):
        factor_cells.setdefault(factor, []).append({"value": float(value), "case": case, **aggregate(rows)})
    return sweep_figures(cells, traces, factor_cells, out / "figures")
