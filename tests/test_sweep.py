"""`foa sweep` on a tiny grid: two local workers, killed mid-sweep and resumed, give the same
runs.csv as an uninterrupted sweep on a Dask LocalCluster (loopback); the aggregated tables
and figures are written; a bad factor is refused (a bad override, as every refusal of the
command: tests/test_bad_input.py)."""

import os
import pathlib
import signal
import subprocess
import time

import pytest

from foa_analysis import sweep

GRID = ["--study", "trajectories", "--cases", "case1", "--modes", "linear_follow", "straight", "--runs", "4",
        "--duration", "60"]


def _sweep(out, *extra, timeout=300):
    return subprocess.run(["foa", "sweep", "--out", str(out), *GRID, "--no-progress", *extra],
                          capture_output=True, text=True, timeout=timeout)


def test_sweep_killed_and_resumed_equals_uninterrupted_dask_sweep(tmp_path):
    from distributed import LocalCluster

    # The uninterrupted sweep on a Dask LocalCluster goes beside the local one that is killed
    # and resumed (the runs are the fast path: no DDS).
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        dask = subprocess.Popen(["foa", "sweep", "--out", str(tmp_path / "dask"), *GRID, "--no-progress",
                                 "--scheduler", cluster.scheduler_address, "--no-figures"],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            out = _killed_and_resumed(tmp_path / "resumed")
            dask_out = dask.communicate(timeout=300)[0]
        finally:
            if dask.poll() is None:
                dask.kill()
                dask.communicate()
    assert dask.returncode == 0, dask_out
    a = (out / "runs.csv").read_text()
    b = (tmp_path / "dask" / "runs.csv").read_text()
    assert a == b
    assert len(sweep.read_rows(out / "runs.csv")) == 8
    assert (out / "cells.csv").exists()
    for fig in ("fig6_ae_over_time.png", "fig7_mas_matr.png", "fig8_rmse.png"):
        assert (out / "figures" / fig).stat().st_size > 10_000

    # `foa report SWEEP` writes SWEEP/results.md beside SWEEP/figures (was: SameFileError), and a
    # claim about a trajectory the sweep did not run is "not testable", not "does not hold".
    report = subprocess.run(["foa", "report", str(out)], capture_output=True, text=True, timeout=120)
    assert report.returncode == 0, report.stdout + report.stderr
    text = (out / "results.md").read_text()
    claim = next(line for line in text.splitlines() if "Optimized has the lowest position and velocity RMSE" in line)
    assert "not testable" in claim and "does not hold" not in claim, claim
    assert (out / "figures" / "fig8_rmse.png").stat().st_size > 10_000

    # The report states the Monte Carlo size and judges the claims from these rows.
    page = tmp_path / "docs" / "results.md"
    report = subprocess.run(["foa", "report", str(out), "--out", str(page)], capture_output=True, text=True,
                            timeout=120)
    assert report.returncode == 0, report.stderr
    text = page.read_text()
    assert "Monte Carlo size: E = 4 runs per cell, 2 cells, seeds 1000-1003." in text
    assert "| case1 |" in text and "LinearFollow" in text and "Straight" in text
    assert (page.parent / "figures" / "fig8_rmse.png").exists()


def _killed_and_resumed(out):
    """A local sweep with two workers into `out`, SIGKILLed once one run is written, then
    resumed to the end; returns out."""
    proc = subprocess.Popen(["foa", "sweep", "--out", str(out), *GRID, "--workers", "2", "--no-progress",
                             "--no-figures"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.monotonic() + 120
    while len(sweep.read_rows(out / "runs.csv")) < 1:
        assert proc.poll() is None, "the sweep ended before it was interrupted"
        assert time.monotonic() < deadline, "no run finished in 120 s"
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    partial = sweep.read_rows(out / "runs.csv")
    assert 1 <= len(partial) < 8, "the kill came too late to test resuming"
    resumed = _sweep(out, "--workers", "2")
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert f"({len(partial)} already there)" in resumed.stdout
    return out


def test_factor_plan_and_refusals():
    tasks = sweep.build_plan("factors", runs=2, cases=["case2"], factors=["step_period"], duration=30)
    assert len(tasks) == 5 * 2
    assert {t.value for t in tasks} == {"1.0", "2.0", "3.0", "4.0", "5.0"}
    assert all("run.step_period=" + t.value in t.overrides for t in tasks)
    with pytest.raises(ValueError, match="unknown factors"):
        sweep.build_plan("factors", factors=["salinity"])
    # (`foa sweep -p run.seed=-1` and the other refusals of the command: tests/test_bad_input.py)


def test_a_study_runs_from_its_first_seed_paired_across_cells(tmp_path):
    """sweep.yaml's first_seed moves a study's seeds (the trajectories study runs on seeds no
    session tuned on); every cell of the study gets the same seeds; the other studies keep 0."""
    import yaml
    spec = yaml.safe_load(sweep.default_sweep_path().read_text())
    spec["trajectories"]["first_seed"] = 7
    spec["estimators"].pop("first_seed", None)
    cfg = tmp_path / "sweep.yaml"
    cfg.write_text(yaml.safe_dump(spec))
    tasks = sweep.build_plan("trajectories", runs=3, cases=["case1", "case4"], modes=["optimized", "straight"],
                             duration=9, sweep_config=str(cfg))
    by_cell = {}
    for t in tasks:
        by_cell.setdefault(t.cell, []).append(t.seed)
        assert f"run.seed={t.seed}" in t.overrides
    assert len(by_cell) == 4 and all(seeds == [7, 8, 9] for seeds in by_cell.values()), by_cell
    assert [t.seed for t in sweep.build_plan("estimators", runs=2, cases=["case1"], duration=9,
                                             sweep_config=str(cfg))] == [0, 1, 0, 1]
    for bad in (-1, 2.5, True, None, "7", "abc"):
        spec["trajectories"]["first_seed"] = bad
        cfg.write_text(yaml.safe_dump(spec))
        with pytest.raises(ValueError, match="first_seed"):
            sweep.build_plan("trajectories", runs=1, cases=["case1"], modes=["straight"], duration=9,
                             sweep_config=str(cfg))
    spec["trajectories"]["first_seed"] = 0
    spec["trajectories"]["first-seed"] = 5      # misspelt: refused, not ignored
    cfg.write_text(yaml.safe_dump(spec))
    with pytest.raises(ValueError, match="unknown key.*first-seed"):
        sweep.build_plan("trajectories", runs=1, cases=["case1"], modes=["straight"], duration=9,
                         sweep_config=str(cfg))


def test_a_sweep_config_not_of_sweep_yamls_form_is_refused_by_name(tmp_path):
    """Badly shaped sweep configs (the second review's tracebacks): a clear ValueError each."""
    import yaml
    good = yaml.safe_load(sweep.default_sweep_path().read_text())
    cfg = tmp_path / "sweep.yaml"
    cases = {"broken yaml": ("trajectories: [runs: 1", "sweep.yaml: not valid YAML"), "empty": ("", "not a mapping"), "list": ("[1, 2]", "not a mapping"), "text": ("hello", "not a mapping"),
             "section int": (dict(good, trajectories=5), "must be a mapping"),
             "section null": (dict(good, trajectories=None), "must be a mapping"),
             "runs text": (dict(good, trajectories=dict(good["trajectories"], runs="abc")), "runs 'abc'"),
             "runs 0": (dict(good, trajectories=dict(good["trajectories"], runs=0)), "runs 0"),
             "no duration": ({k: v for k, v in good.items() if k != "duration"}, "duration None"),
             "no section": ({k: v for k, v in good.items() if k != "trajectories"}, "no trajectories section"),
             "misspelt section": (dict({k: v for k, v in good.items() if k != "trajectories"},
                                       trajectorie=good["trajectories"]), "unknown key.*trajectorie"),
             "no cases": (dict(good, trajectories={k: v for k, v in good["trajectories"].items() if k != "cases"}),
                          "missing cases")}
    for name, (content, message) in cases.items():
        cfg.write_text(content if isinstance(content, str) else yaml.safe_dump(content))
        with pytest.raises(ValueError, match=message):
            sweep.build_plan("trajectories", runs=1, cases=["case1"], modes=["straight"], sweep_config=str(cfg))
    # With every study asked for, one the file leaves out is not run (no error).
    cfg.write_text(yaml.safe_dump({k: v for k, v in good.items() if k != "planner_costs"}))
    assert {t.study for t in sweep.build_plan("all", runs=1, cases=["case1"], duration=9,
                                              sweep_config=str(cfg))} == {"trajectories", "factors", "estimators"}


def test_a_resume_of_fewer_cells_keeps_the_others_planned(tmp_path):
    """Two cells swept (one unfinished), then a resume of one cell only: the folder is still
    incomplete (the second review: the report took it as done)."""
    out = tmp_path / "fewer"
    grid = ["--study", "trajectories", "--cases", "case1", "--runs", "2", "--duration", "30", "--no-progress",
            "--no-figures"]
    first = subprocess.run(["foa", "sweep", "--out", str(out), *grid, "--modes", "optimized", "straight", "--limit",
                            "3"], capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stdout + first.stderr
    again = subprocess.run(["foa", "sweep", "--out", str(out), *grid, "--modes", "optimized"], capture_output=True,
                           text=True, timeout=300)
    assert again.returncode == 0, again.stdout + again.stderr
    assert sweep.completeness(out) == (3, 4)
    refused = subprocess.run(["foa", "report", str(out), "--out", str(tmp_path / "r.md")], capture_output=True,
                             text=True, timeout=120)
    assert refused.returncode != 0 and "3 of 4 planned runs" in refused.stderr, refused.stdout + refused.stderr


def test_moved_seeds_are_neither_counted_nor_reported(tmp_path):
    """A folder swept on seeds 5-6, then resumed after first_seed moved to 1000: the old runs
    do not make the new sweep look complete (the review's `foa report` wrote conclusions from 1
    of 4 planned runs, cells unpaired), and the report pools the new seeds only."""
    import yaml
    spec = yaml.safe_load(sweep.default_sweep_path().read_text())
    out, page, cfg = tmp_path / "moved", tmp_path / "results.md", tmp_path / "sweep.yaml"
    grid = ["--study", "trajectories", "--cases", "case1", "--modes", "straight", "linear_follow", "--runs", "2",
            "--duration", "30", "--no-progress", "--no-figures", "--sweep-config", str(cfg)]

    def sweep_with(first, *extra):
        spec["trajectories"]["first_seed"] = first
        cfg.write_text(yaml.safe_dump(spec))
        return subprocess.run(["foa", "sweep", "--out", str(out), *grid, *extra], capture_output=True, text=True,
                              timeout=300)

    def report():
        return subprocess.run(["foa", "report", str(out), "--out", str(page)], capture_output=True, text=True,
                              timeout=120)

    first = sweep_with(5)
    assert first.returncode == 0, first.stdout + first.stderr
    assert sorted({int(r["seed"]) for r in sweep.read_rows(out / "runs.csv")}) == [5, 6]
    partial = sweep_with(1000, "--limit", "1")
    assert partial.returncode == 0, partial.stdout + partial.stderr
    refused = report()
    assert refused.returncode != 0 and "1 of 4 planned runs" in refused.stderr, refused.stdout + refused.stderr
    done = sweep_with(1000)
    assert done.returncode == 0 and "(1 already there)" in done.stdout, done.stdout + done.stderr
    written = report()
    assert written.returncode == 0, written.stderr
    assert "4 runs in" in written.stderr and "left out" in written.stderr, written.stderr
    assert "E = 2 runs per cell, 2 cells, seeds 1000-1001." in page.read_text()
    assert all(int(r["seed"]) >= 1000 for _, rows in sweep.tables_of(out)["trajectories"] for r in rows)


def test_planner_cost_comparison_is_planned_swept_and_reported(tmp_path):
    tasks = sweep.build_plan("planner_costs", runs=2, cases=["case1"], duration=30)
    assert sorted((t.value, t.seed) for t in tasks) == [("crlb", 0), ("crlb", 1), ("posterior", 0), ("posterior", 1)]
    assert all(f"planner.cost={t.value}" in t.overrides for t in tasks)
    out = tmp_path / "costs"
    run = subprocess.run(["foa", "sweep", "--out", str(out), "--study", "planner_costs", "--cases", "case1", "--runs",
                          "2", "--duration", "60", "--no-progress", "--no-figures", "--workers", "2"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert (out / "planner_costs.csv").exists()
    page = tmp_path / "results.md"
    report = subprocess.run(["foa", "report", str(out), "--out", str(page)], capture_output=True, text=True,
                            timeout=120)
    assert report.returncode == 0, report.stderr
    text = page.read_text()
    assert "the paper's windowed CRLB against the posterior" in text
    row = next(line for line in text.splitlines() if line.startswith("| case1 |"))
    assert row.count("|") == 6 and "/2 |" in row, row


def test_resuming_with_other_settings_is_refused(tmp_path):
    """A sweep folder resumed with another --duration or -p: refused before anything runs (the
    review's resume with --duration 60 in a 120-s folder reported the 120-s runs as its own);
    the same settings, or new cells, resume."""
    out = tmp_path / "S"
    one = sweep.build_plan("trajectories", runs=1, cases=["case1"], modes=["straight"], duration=9)
    first = sweep.run_sweep(one, out, progress=False)
    assert first.done == 1 and first.failed == 0
    again = sweep.run_sweep(one, out, progress=False)
    assert again.done == 0 and again.skipped == 1
    for other in (sweep.build_plan("trajectories", runs=1, cases=["case1"], modes=["straight"], duration=12),
                  sweep.build_plan("trajectories", runs=1, cases=["case1"], modes=["straight"], duration=9,
                                   overrides=["estimator.window_size=10"])):
        with pytest.raises(sweep.SweepConflict, match="made with other settings"):
            sweep.run_sweep(other, out, progress=False)
    more = sweep.build_plan("trajectories", runs=1, cases=["case1"], modes=["straight", "linear_follow"], duration=9)
    assert sweep.run_sweep(more, out, progress=False).skipped == 1


def test_resuming_with_an_edited_config_file_is_refused(tmp_path):
    """The config file counts by its resolved contents, not its path: edited, it is another
    config (refused); the same contents under another path resume."""
    out = tmp_path / "S"
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text("nodes:\n  estimator:\n    motion_model: cv\n")
    plan = sweep.build_plan("trajectories", runs=1, cases=["case1"], modes=["straight"], duration=9, config=str(cfg))
    assert sweep.run_sweep(plan, out, progress=False).done == 1
    copy = tmp_path / "elsewhere.yaml"
    copy.write_text(cfg.read_text())
    same = sweep.build_plan("trajectories", runs=1, cases=["case1"], modes=["straight"], duration=9, config=str(copy))
    assert sweep.run_sweep(same, out, progress=False).skipped == 1
    reordered = tmp_path / "reordered.yaml"
    reordered.write_text("nodes:\n  planner:\n    iterations: 10\n    particles: 20\n")
    cfg.write_text("nodes:\n  planner:\n    particles: 20\n    iterations: 10\n")
    two = sweep.build_plan("trajectories", runs=1, cases=["case2"], modes=["straight"], duration=9, config=str(cfg))
    assert sweep.run_sweep(two, out, progress=False).done == 1
    again = sweep.build_plan("trajectories", runs=1, cases=["case2"], modes=["straight"], duration=9,
                             config=str(reordered))
    assert sweep.run_sweep(again, out, progress=False).skipped == 1      # the same config, other key order
    # A folder swept before the digest (config=PATH in plan.yaml) resumes when PATH still
    # resolves to the same config.
    plan = out / "plan.yaml"
    import yaml
    data = yaml.safe_load(plan.read_text())
    data["settings"] = {cell: [*entry[:-1], f"config={cfg}"] if "case2" in cell else entry
                        for cell, entry in data["settings"].items()}
    assert any("case1" in cell for cell in data["settings"])     # the earlier cell's settings kept
    plan.write_text(yaml.safe_dump(data, sort_keys=False))
    assert sweep.run_sweep(two, out, progress=False).skipped == 1
    cfg.write_text("nodes:\n  estimator:\n    motion_model: imm\n")
    edited = sweep.build_plan("trajectories", runs=1, cases=["case1"], modes=["straight"], duration=9, config=str(cfg))
    with pytest.raises(sweep.SweepConflict, match="made with other settings"):
        sweep.run_sweep(edited, out, progress=False)
