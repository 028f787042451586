"""`foa run --config FILE` (and `foa sweep --config`) lays FILE over foa_bringup/config/run.yaml:
the settings and node parameters FILE gives replace run.yaml's, the rest keep run.yaml's, and
the result is validated as a whole (a bad value in FILE is refused with FILE's name)."""

import pytest
import yaml

from foa_bringup import runconfig


def _write(tmp_path, data, name="partial.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_partial_config_keeps_run_yaml_for_what_it_leaves_out(tmp_path):
    base = runconfig.load()
    cfg = runconfig.load(_write(tmp_path, {"run": {"case": "case2", "duration": 30.0},
                                           "nodes": {"estimator": {"gate_probability": 0.999}}}))
    assert cfg["run"]["case"] == "case2" and cfg["run"]["duration"] == 30.0
    assert {k: v for k, v in cfg["run"].items() if k not in ("case", "duration")} == \
        {k: v for k, v in base["run"].items() if k not in ("case", "duration")}
    assert cfg["nodes"]["estimator"]["gate_probability"] == 0.999
    for node in runconfig.NODES:
        for name, value in base["nodes"][node].items():
            if (node, name) != ("estimator", "gate_probability"):
                assert cfg["nodes"][node][name] == value, (node, name)
    assert base["run"]["case"] != "case2" or base["run"]["duration"] != 30.0   # the file did change something


def test_a_full_config_is_itself(tmp_path):
    """A config that lists everything, laid over run.yaml, is unchanged."""
    full = runconfig.apply_overrides(runconfig.load(), ["run.seed=7", "auv_sim.start_depth=150"])
    assert runconfig.load(_write(tmp_path, full, "full.yaml")) == full


def test_a_run_folders_config_yaml_reproduces_its_config(tmp_path):
    """A run folder's config.yaml (the resolved config under `config:`, beside the node
    parameters and the graph derived from it), as foa run writes it."""
    from foa_bringup.runner import write_run_config

    full = runconfig.apply_overrides(runconfig.load(), ["run.seed=7", "run.case=case2", "estimator.motion_model=cv"])
    path = write_run_config(tmp_path, full, processes=False)
    assert runconfig.load(path) == full


def test_an_empty_file_is_run_yaml(tmp_path):
    path = tmp_path / "empty.yaml"
    path.write_text("# nothing changed\n")
    assert runconfig.load(path) == runconfig.load()


@pytest.mark.parametrize("data, message", [
    ({"run": {"seed": -1}}, "run.seed must be an integer >= 0"),
    ({"run": {"csae": "case2"}}, "unknown run setting 'run.csae'"),
    ({"nodes": {"estimator": {"gate_probability": 2.0}}}, "gate_probability"),
])
def test_a_bad_value_in_the_file_is_refused_with_its_name(tmp_path, data, message):
    path = _write(tmp_path, data)
    with pytest.raises(runconfig.ConfigError, match=message) as err:
        runconfig.load(path)
    assert str(path) in str(err.value)
