"""One `-p` grammar for every subcommand: NODE.PARAM=VALUE, with `:=` meaning the same, every
name and value checked against the node's declared table before anything starts; an integer
for a double is converted, so config.yaml holds only validated, typed values."""

import subprocess

import pytest
import yaml

from foa_bringup import runconfig


def test_colon_equals_means_equals():
    cfg = runconfig.load()
    a = runconfig.apply_overrides(cfg, ["estimator.window_size:=10", "run.seed:=3", "planner.particles:=40"])
    b = runconfig.apply_overrides(cfg, ["estimator.window_size=10", "run.seed=3", "planner.particles=40"])
    assert a == b
    assert a["nodes"]["estimator"]["window_size"] == 10 and a["run"]["seed"] == 3
    assert "window_size:" not in a["nodes"]["estimator"]


def test_integer_literal_for_a_double_is_converted():
    cfg = runconfig.apply_overrides(runconfig.load(), ["auv_sim.start_depth=150", "run.step_period=2"])
    assert cfg["nodes"]["auv_sim"]["start_depth"] == 150.0 and isinstance(cfg["nodes"]["auv_sim"]["start_depth"], float)
    assert isinstance(cfg["run"]["step_period"], float)
    assert isinstance(runconfig.node_parameters(cfg)["sim_clock"]["step_period"], float)


def test_exponent_literals_are_numbers_in_lists_too():
    # YAML 1.1 reads 1e-5 as a string; on the command line it is a number, alone or in a list.
    cfg = runconfig.apply_overrides(runconfig.load(), ["estimator.imm_accel_noise_variances=[1e-5,2e-4,1e-4,1e-2,2e-2]",
                                                       "estimator.imm_model_names=[a,b,c,d,e]"])
    assert cfg["nodes"]["estimator"]["imm_accel_noise_variances"] == [1e-5, 2e-4, 1e-4, 1e-2, 2e-2]
    assert cfg["nodes"]["estimator"]["imm_model_names"] == ["a", "b", "c", "d", "e"]


@pytest.mark.parametrize("item, suggestion", [
    ("planner.particlez=40", "planner.particles"),
    ("estimator.windw_size=10", "estimator.window_size"),
    ("auv_sim.start_dept=1", "auv_sim.start_depth"),
    ("run.sed=1", "run.seed"),
])
def test_unknown_names_suggest_the_nearest(item, suggestion):
    with pytest.raises(runconfig.ConfigError, match=f"did you mean '{suggestion}'"):
        runconfig.apply_overrides(runconfig.load(), [item])


def test_every_node_value_is_checked_against_its_table():
    for node in runconfig.NODES:
        for spec in runconfig.param_table(node):
            if spec.name in runconfig.WIRING:
                continue
            bad = "not-a-number" if not isinstance(spec.default, str) else 1.5
            with pytest.raises(runconfig.ConfigError, match=f"{node}.{spec.name}"):
                runconfig.apply_overrides(runconfig.load(), [f"{node}.{spec.name}={bad}"])


def test_readme_example_runs_and_config_yaml_holds_typed_values(tmp_path):
    """The README's `foa run -p auv_sim.start_depth=150 ...` (it failed: integer for a double),
    with `:=` too; a run this short makes no estimate: the verdict says so and the exit code is 3."""
    out = tmp_path / "run"
    proc = subprocess.run(["foa", "run", "--steps", "2", "--out", str(out), "--no-progress", "--no-figures",
                           "-p", "auv_sim.start_depth=150", "-p", "estimator.window_size:=10",
                           "-p", "run.step_period=2"], capture_output=True, text=True, timeout=240)
    assert proc.returncode == 3, proc.stdout + proc.stderr
    assert "verdict: 0 estimates" in proc.stdout and "NO ESTIMATE" in proc.stdout
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert saved["config"]["nodes"]["auv_sim"]["start_depth"] == 150.0
    assert saved["node_parameters"]["estimator"]["window_size"] == 10
    assert saved["node_parameters"]["sim_clock"]["step_period"] == 2.0


def test_malformed_list_is_a_one_line_refusal():
    with pytest.raises(runconfig.ConfigError, match="not valid YAML"):
        runconfig.apply_overrides(runconfig.load(), ["estimator.imm_accel_noise_variances=[1e-5,1e-4"])


def test_exponent_literals_from_yaml_files_are_numbers():
    # PyYAML (YAML 1.1) reads 1e-05 as a string: a --config or --params-file value like the
    # shipped estimator.yaml's is a number all the same.
    from foa_common.params import coerce
    from foa_estimator.node import PARAMS

    spec = {p.name: p for p in PARAMS}
    assert coerce(spec["imm_accel_noise_variances"], ["1e-05", 0.0001, "1e-4", 0.01]) == [1e-5, 1e-4, 1e-4, 1e-2]
    assert coerce(spec["accel_noise_variance"], "1e-05") == 1e-5
    cfg = runconfig.load()
    cfg["nodes"]["estimator"]["imm_accel_noise_variances"] = ["1e-05", "1e-4", "1e-4", "1e-2", "1e-2"]
    runconfig.validate(cfg)
    assert cfg["nodes"]["estimator"]["imm_accel_noise_variances"] == [1e-5, 1e-4, 1e-4, 1e-2, 1e-2]
