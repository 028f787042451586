"""The run configuration of `foa run` and `foa sweep`: defaults from config/run.yaml, overrides
as `SECTION.NAME=VALUE`, and the mapping of run-level settings onto each node's parameters.

Pure Python (no rclpy): the sweep's workers and the tests resolve configs without ROS.
"""

from __future__ import annotations

import copy
import pathlib

import yaml

NODES = ("auv_sim", "usv_sim", "estimator", "planner")
PARTICIPANTS = ["auv_sim", "usv_sim", "estimator", "planner", "recorder"]
RUN_KEYS = ("case", "mode", "seed", "duration", "step_period", "window_size", "estimator_method",
            "divergence_error")


class ConfigError(ValueError):
    pass


def default_config_path() -> pathlib.Path:
    try:
        from ament_index_python.packages import get_package_share_directory

        return pathlib.Path(get_package_share_directory("foa_bringup")) / "config" / "run.yaml"
    except Exception:   # running from the source tree
        return pathlib.Path(__file__).resolve().parents[1] / "config" / "run.yaml"


def load(path=None) -> dict:
    data = yaml.safe_load(pathlib.Path(path or default_config_path()).read_text())
    cfg = {"run": dict(data.get("run") or {}), "nodes": {n: dict((data.get("nodes") or {}).get(n) or {}) for n in NODES}}
    validate(cfg)
    return cfg


def parse_value(text: str):
    """A command-line value as YAML would read it (numbers, booleans, lists, strings); plain
    numbers like 1e-6, which YAML 1.1 leaves a string, are numbers."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return yaml.safe_load(text)


def apply_overrides(cfg: dict, overrides) -> dict:
    """Overrides 'run.KEY=VALUE' or 'NODE.PARAM=VALUE' (NODE in auv_sim, usv_sim, estimator,
    planner); returns a new config."""
    cfg = copy.deepcopy(cfg)
    for item in overrides or ():
        if "=" not in item or "." not in item.split("=", 1)[0]:
            raise ConfigError(f"override {item!r}: expected SECTION.NAME=VALUE (e.g. run.seed=3, auv_sim.start_depth=150)")
        key, value = item.split("=", 1)
        section, name = key.split(".", 1)
        if section == "run":
            if name not in RUN_KEYS:
                raise ConfigError(f"override {item!r}: unknown run setting {name!r} (known: {', '.join(RUN_KEYS)})")
            cfg["run"][name] = parse_value(value)
        elif section in NODES:
            cfg["nodes"][section][name] = parse_value(value)
        else:
            raise ConfigError(f"override {item!r}: unknown section {section!r} (run, {', '.join(NODES)})")
    validate(cfg)
    return cfg


def validate(cfg: dict) -> None:
    run = cfg["run"]
    missing = [k for k in RUN_KEYS if k not in run]
    if missing:
        raise ConfigError(f"run settings missing: {missing}")
    if not isinstance(run["seed"], int) or run["seed"] < 0:
        raise ConfigError(f"run.seed must be an integer >= 0, got {run['seed']!r}")
    for key in ("duration", "step_period", "divergence_error"):
        if not isinstance(run[key], (int, float)) or isinstance(run[key], bool) or not run[key] > 0:
            raise ConfigError(f"run.{key} must be a positive number, got {run[key]!r}")
    if not isinstance(run["window_size"], int) or run["window_size"] < 6:
        raise ConfigError(f"run.window_size must be an integer >= 6, got {run['window_size']!r}")
    if steps(cfg) < 1:
        raise ConfigError(f"run.duration {run['duration']} s is shorter than one step of {run['step_period']} s")


def steps(cfg: dict) -> int:
    return int(round(cfg["run"]["duration"] / cfg["run"]["step_period"]))


def node_parameters(cfg: dict) -> dict:
    """{node: {parameter: value}} for the clock, the four nodes (lockstep on) and the recorder."""
    run = cfg["run"]
    T0, N, seed = float(run["step_period"]), int(run["window_size"]), int(run["seed"])
    params = {
        "sim_clock": {"step_period": T0, "num_steps": steps(cfg), "participants": list(PARTICIPANTS)},
        "auv_sim": {"seed": seed, "case": run["case"], "ping_interval": T0, "lockstep": True},
        "usv_sim": {"seed": seed, "step_period": T0, "command_upstream": "planner", "lockstep": True},
        "estimator": {"lockstep": True, "step_period": T0, "window_size": N, "method": run["estimator_method"],
                      "lockstep_upstream": ["auv_sim", "usv_sim"]},
        "planner": {"lockstep": True, "step_period": T0, "window_size": N, "mode": run["mode"], "seed": seed,
                    "lockstep_upstream": ["estimator", "usv_sim"]},
    }
    for node in NODES:
        clash = set(cfg["nodes"][node]) & {"lockstep", "lockstep_upstream", "command_upstream"}
        if clash:
            raise ConfigError(f"{node}: {sorted(clash)} are set by foa run (the lockstep wiring)")
        params[node].update(cfg["nodes"][node])
    return params


def to_yaml(cfg: dict) -> str:
    return yaml.safe_dump(cfg, sort_keys=False)
