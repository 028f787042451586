"""Bad input to `foa`, case by case (the cases of issue 12 and their neighbours): each ends with
exit 2 and one line on stderr naming the input and the reason, no traceback, and no run or
output folder left behind. Each command is its own process (tests/preloaded_cli.py: forked
from an interpreter that has imported the stack, so that 41 commands do not pay 41 imports)."""

import os
import pathlib

import pytest
import yaml

from preloaded_cli import PreloadedCli

READ_ONLY = "/proc/1/foa_out"          # cannot be created, even by root


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    base = tmp_path_factory.mktemp("bad_input")
    from foa_bringup.bags import BagWriter
    from foa_analysis.sweep import ROW_FIELDS

    # A bag whose FOA topic has another type (and a well-typed one beside it, unused).
    writer = BagWriter(base / "wrong_type_bag")
    store = writer.store
    writer.write("/usv/acoustic/foa", "std_msgs/msg/String", 1_000_000_000,
                 store.types["std_msgs/msg/String"](data="not an FOA"))
    writer.close()
    (base / "random.bin").write_bytes(os.urandom(4096))
    (base / "random.mcap").write_bytes(os.urandom(4096))
    (base / "invalid.yaml").write_text("run: [unclosed\n")
    (base / "not_params.yaml").write_text("foo: 1\n")
    (base / "bad_value_params.yaml").write_text("estimator:\n  ros__parameters:\n    window_size: abc\n")
    sweep = base / "sweep_6_of_820"
    sweep.mkdir()
    (sweep / "plan.yaml").write_text(yaml.safe_dump({"runs": 820, "cells": ["trajectories:case1/optimized"]}))
    row = {k: "0" for k in ROW_FIELDS}
    row.update(study="trajectories", cell="case1/optimized", case="case1", mode="optimized", diverged="False")
    lines = [",".join(ROW_FIELDS)] + [",".join(str({**row, "seed": s}[k]) for k in ROW_FIELDS) for s in range(6)]
    (sweep / "runs.csv").write_text("\n".join(lines) + "\n")
    return base


BAG = "{base}/wrong_type_bag"
CASES = [
    # foa run: parameters
    ("run -p estimator.no_such_param=1", "unknown parameter 'estimator.no_such_param'"),
    ("run -p planner.particlez=40", "did you mean 'planner.particles'"),
    ("run -p estimator.window_size:=abc", "'estimator.window_size' = 'abc' refused: must be an integer"),
    ("run -p auv_sim.start_depth=-5", "start_depth"),
    ("run -p run.step_period=0", "step_period"),
    ("run -p nonsense", "SECTION.NAME=VALUE"),
    ("run -p run.sed=3", "did you mean 'run.seed'"),
    ("run -p auv_sim.lockstep=false", "lockstep wiring"),
    ("run -p auv_sim.case=case4", "auv_sim.case is a run setting: set run.case"),   # (review: labelled case1)
    ("run -p planner.mode=straight", "planner.mode is a run setting: set run.mode"),
    ("run -p usv_sim.seed=9", "usv_sim.seed is a run setting: set run.seed"),
    ("run -p estimator.datum=[36.81,-121.9,0.0]", "another enu frame than the simulators'"),  # (review: 1108 m)
    ("run -p estimator.datum=[1,2]", "estimator.datum [1.0, 2.0]: must be [latitude"),   # (review: after the start)
    ("run -p usv_sim.datum=[95,0,0]", "usv_sim.datum [95.0, 0.0, 0.0]: must be [latitude"),
    ("run --steps 3 --duration 30", "--steps 3 and --duration 30: give one of them"),
    ("run -p auv_sim.ping_interval=0.5", "set run.step_period"),    # (review: stalled 30 s, then failed)
    ("run -p usv_sim.start_time=1000", "the lockstep's timing"),
    ("run --mode zigzag", "run.mode"),
    ("run --duration inf", "run.duration must be a positive finite number"),
    ("run --steps 0", "--steps 0"),
    ("run --domain-id 999", "--domain-id 999"),
    ("run --config /nonexistent/run.yaml", "--config /nonexistent/run.yaml: cannot read it"),
    ("run --config {base}/invalid.yaml", "not valid YAML"),
    ("run --config {base}/not_params.yaml", "unknown sections"),
    # foa replay: parameters, remaps, files, the bag
    (f"replay {BAG} -p window_size:=abc", "expected estimator.NAME=VALUE"),
    (f"replay {BAG} -p method=rolling_sequential_ekf", "expected estimator.NAME=VALUE"),
    (f"replay {BAG} -p estimator.window_size:=abc", "must be an integer"),
    (f"replay {BAG} -p estimator.methd=iterated_ekf", "did you mean 'estimator.method'"),
    (f"replay {BAG} -p planner.particles=3", "runs the estimator only"),
    (f"replay {BAG} -p estimator.lockstep=false", "set by foa replay"),
    (f"replay {BAG} -r garbage", "-r 'garbage': expected FROM:=TO"),
    (f"replay {BAG} -r /usv/acoustic/foa:=not//valid", "not a valid remapping rule"),
    (f"replay {BAG} --params-file /nonexistent.yaml", "--params-file /nonexistent.yaml: cannot read it"),
    (f"replay {BAG} --params-file {{base}}/invalid.yaml", "not valid YAML"),
    (f"replay {BAG} --params-file {{base}}/not_params.yaml", "no section for the estimator"),
    (f"replay {BAG} --params-file {{base}}/bad_value_params.yaml", "'estimator.window_size' = 'abc'"),
    (f"replay {BAG}", "/usv/acoustic/foa has type std_msgs/msg/String"),
    ("replay {base}/no_such_bag", "no such file"),
    (f"replay {BAG} --rate 0", "--rate 0.0"),
    (f"replay {BAG} --rate 1e-300", "--rate 1e-300: must be a number in"),
    ("replay {base}/random.bin --rate 5", "cannot open bag"),
    (f"replay {BAG} --rate 5", "has no foa_interfaces/msg/FoaMeasurement topic"),
    (f"replay {BAG} --rate 5 --out {{base}}/rate_out -p estimator.window_size=12", "--out, -p would not apply"),
    (f"replay {BAG} --rate 5 --domain-id 999", "--domain-id 999"),
    # read-only --out
    ("run --out " + READ_ONLY, "cannot write there"),
    (f"replay {BAG} --out {READ_ONLY}", "cannot write there"),
    (f"repair {BAG} --out {READ_ONLY}/fixed", "cannot write there"),
    ("metrics {base}/wrong_type_bag --final-error-limit nan", "--final-error-limit nan"),
    ("metrics {base}/wrong_type_bag --final-error-limit -1", "--final-error-limit -1.0"),
    # foa repair
    ("repair {base}/random.bin", "is not an MCAP file"),
    ("repair {base}/random.mcap", "is not an MCAP file"),
    # foa sweep and report
    ("sweep --cases case9", "unknown case 'case9'"),
    ("sweep --modes bogus", "unknown mode 'bogus'"),
    ("sweep --runs 0", "--runs 0: must be >= 1"),
    ("sweep --workers 0", "--workers 0"),
    ("sweep -p run.seed=-1", "seed"),
    ("report {base}/sweep_6_of_820", "incomplete: 6 of 820"),
]


def _command(template, base, out):
    words = template.format(base=base).split()
    sub = words[0]
    if sub in ("run", "replay", "repair", "sweep") and "--out" not in words and "--rate" not in words:
        words += ["--out", str(out)]
    if sub == "report":
        words += ["--out", str(out / "results.md")]
    if sub in ("run", "replay", "sweep"):
        words += ["--no-progress"]
    if sub == "run":
        words += ["--steps", "3"] if "--steps" not in words and "--duration" not in words else []
    return words


@pytest.fixture(scope="module")
def foa():
    with PreloadedCli() as cli:
        yield cli


@pytest.mark.parametrize("template, reason", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_refused_in_one_line(foa, inputs, tmp_path, template, reason):
    out = tmp_path / "out"
    cmd = _command(template, inputs, out)
    proc = foa.run(cmd, timeout_s=120)
    err = proc.stderr.strip()
    assert proc.returncode == 2, f"{cmd}: rc {proc.returncode}\n{proc.stdout}\n{err}"
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    assert reason in err, err
    assert err.startswith(f"foa {template.split()[0]}"), err
    assert not out.exists(), f"{out} was left behind: {sorted(p.name for p in out.iterdir())}"
    assert not pathlib.Path(READ_ONLY).exists()
