"""The run configuration of `foa run` and `foa sweep`: defaults from config/run.yaml, overrides
as `SECTION.NAME=VALUE` (or `SECTION.NAME:=VALUE`, the same), and the mapping of run-level
settings onto each node's parameters.

Every value is checked before anything starts: run settings here, node parameters against the
node's declared table (the `PARAMS` of its module; unknown names get the nearest known one, an
integer for a double is converted), so a resolved config holds only validated values.
No node is built here (the tables are plain data), so the sweep's workers and the tests resolve
configs without a ROS graph.
"""

from __future__ import annotations

import copy
import math
import pathlib
import re

import yaml

NODES = ("auv_sim", "usv_sim", "estimator", "planner")
PARTICIPANTS = ["auv_sim", "usv_sim", "estimator", "planner", "recorder"]
RUN_KEYS = ("case", "mode", "seed", "duration", "step_period", "window_size", "estimator_method",
            "divergence_error")


# Where each node's parameter table lives (importing the module is enough to read it).
PARAM_TABLES = {"sim_clock": "foa_common.clock_node", "auv_sim": "auv_sim.node", "usv_sim": "usv_sim.node",
                "estimator": "foa_estimator.node", "planner": "foa_planner.node"}
# Run settings that are one node's parameter, checked with that parameter's spec.
RUN_SPECS = {"case": ("auv_sim", "case"), "mode": ("planner", "mode"), "estimator_method": ("estimator", "method"),
             "window_size": ("estimator", "window_size"), "step_period": ("auv_sim", "ping_interval"),
             "seed": ("auv_sim", "seed")}
WIRING = ("lockstep", "lockstep_upstream", "command_upstream")
# The lockstep's timing, the same for every node (run.step_period sets the step of all of them;
# tick 0 is at sim time 0): one node's override of it stalled the run for 30 s, then failed.
TIMING = ("ping_interval", "step_period", "start_time")
_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*\.[A-Za-z_][A-Za-z0-9_]*$")


# The sections of a run folder's config.yaml (foa_bringup.runner), of which `config` is the run config.
RUN_FOLDER_SECTIONS = {"config", "node_parameters", "graph"}


class ConfigError(ValueError):
    pass


def param_table(node: str):
    """The Param specs that `node` declares."""
    import importlib

    return importlib.import_module(PARAM_TABLES[node]).PARAMS


def cross_check(node: str, values: dict) -> None:
    """The checks between a node's parameters (one entry per IMM model, ...) that its own
    start would make, made before anything starts: the node module's check_parameters, where
    it has one, on its defaults with `values` over them. Raises ParameterError."""
    import importlib

    module = importlib.import_module(PARAM_TABLES[node])
    check = getattr(module, "check_parameters", None)
    if check is not None:
        check(values)


def split_item(item: str, what: str = "-p"):
    """'NODE.NAME=VALUE' or 'NODE.NAME:=VALUE' -> (NODE, NAME, value text)."""
    eq = item.find("=")
    if eq > 0 and item[eq - 1] == ":":
        key, text = item[:eq - 1], item[eq + 1:]
    else:
        key, text = item[:eq], item[eq + 1:]
    if eq < 0 or not _KEY.match(key.strip()):
        raise ConfigError(f"{what} {item!r}: expected SECTION.NAME=VALUE (e.g. run.seed=3, auv_sim.start_depth=150)")
    section, name = key.strip().split(".", 1)
    return section, name, text


def default_config_path() -> pathlib.Path:
    try:
        from ament_index_python.packages import get_package_share_directory

        return pathlib.Path(get_package_share_directory("foa_bringup")) / "config" / "run.yaml"
    except Exception:   # running from the source tree
        return pathlib.Path(__file__).resolve().parents[1] / "config" / "run.yaml"


def load(path=None) -> dict:
    """The run config: foa_bringup/config/run.yaml, with the file at `path` (if any) laid over
    it: its run settings and node parameters replace run.yaml's, what it leaves out keeps
    run.yaml's (a file of the two settings a study changes is a whole config; a run folder's
    config.yaml, which lists everything, reproduces its run)."""
    base = _read(default_config_path(), "run.yaml")
    if path is None:
        cfg = base
    else:
        over = _read(pathlib.Path(path), f"--config {path}")
        cfg = {"run": {**base["run"], **over["run"]},
               "nodes": {n: {**base["nodes"][n], **over["nodes"][n]} for n in NODES}}
    try:
        validate(cfg)
    except ConfigError as exc:
        raise ConfigError(f"--config {path}: {exc}" if path is not None else f"run.yaml: {exc}") from None
    return cfg


def _read(path: pathlib.Path, label: str) -> dict:
    """A run config file's sections, shape-checked (not yet validated)."""
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ConfigError(f"{label}: cannot read it ({exc.strerror or exc})") from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{label}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if data is None:            # an empty file (or comments only): nothing laid over run.yaml
        data = {}
    if isinstance(data, dict) and isinstance(data.get("config"), dict) and set(data) <= RUN_FOLDER_SECTIONS:
        # A run folder's config.yaml: the resolved config under `config:`, beside what was
        # derived from it (each node's parameters, the graph), which the run derives again.
        data = data["config"]
    if not isinstance(data, dict) or not isinstance(data.get("run") or {}, dict) \
            or not isinstance(data.get("nodes") or {}, dict):
        raise ConfigError(f"{label}: expected a mapping with 'run' and/or 'nodes' sections (or a run folder's "
                          "config.yaml)")
    unknown = set(data) - {"run", "nodes"}
    if unknown:
        raise ConfigError(f"{label}: unknown sections {sorted(unknown)} (run, nodes)")
    nodes = data.get("nodes") or {}
    stray = set(nodes) - set(NODES)
    if stray:
        raise ConfigError(f"{label}: unknown nodes {sorted(stray)} (known: {', '.join(NODES)})")
    if not all(isinstance(v or {}, dict) for v in nodes.values()):
        raise ConfigError(f"{label}: each node section must be a mapping of parameters")
    return {"run": dict(data.get("run") or {}), "nodes": {n: dict(nodes.get(n) or {}) for n in NODES}}


def digest(cfg: dict) -> str:
    """sha256 (16 hex digits) of a run config's contents, keys sorted: the same for the same
    settings in any order, any file or any formatting (foa sweep's cells, a replay's source)."""
    import hashlib

    return hashlib.sha256(yaml.safe_dump(cfg, sort_keys=True).encode()).hexdigest()[:16]


def parse_value(text: str):
    """A command-line value as YAML would read it (numbers, booleans, lists, strings); plain
    numbers like 1e-6, which YAML 1.1 leaves a string, are numbers."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"value {text!r} is not valid YAML ({problem})") from None
    if isinstance(value, list):
        # The same for list entries: [1e-5, 1e-2] is two numbers.
        value = [parse_value(v) if isinstance(v, str) else v for v in value]
    return value


def _parsed(item, value):
    try:
        return parse_value(value)
    except ConfigError as exc:
        raise ConfigError(f"-p {item!r}: {exc}") from None


def apply_overrides(cfg: dict, overrides) -> dict:
    """Overrides 'run.KEY=VALUE' or 'NODE.PARAM=VALUE' (NODE in auv_sim, usv_sim, estimator,
    planner); returns a new config."""
    from foa_common.params import nearest

    cfg = copy.deepcopy(cfg)
    for item in overrides or ():
        section, name, value = split_item(item)
        if section == "run":
            if name not in RUN_KEYS:
                raise ConfigError(f"-p {item!r}: unknown run setting 'run.{name}'{nearest(name, RUN_KEYS, 'run.')}")
            cfg["run"][name] = _parsed(item, value)
        elif section in NODES:
            cfg["nodes"][section][name] = _parsed(item, value)
        else:
            raise ConfigError(f"-p {item!r}: unknown section {section!r}{nearest(section, ('run',) + NODES)} "
                              f"(run, {', '.join(NODES)})")
    validate(cfg)
    return cfg


def validate(cfg: dict) -> None:
    """Check (and convert in place: integers for doubles) every run setting and node parameter."""
    from foa_common.params import ParameterError, check_values, coerce, nearest

    run = cfg["run"]
    unknown = [k for k in run if k not in RUN_KEYS]
    if unknown:
        raise ConfigError(f"unknown run setting 'run.{unknown[0]}'{nearest(unknown[0], RUN_KEYS, 'run.')}")
    missing = [k for k in RUN_KEYS if k not in run]
    if missing:
        raise ConfigError(f"run settings missing: {missing}")
    if isinstance(run["seed"], bool) or not isinstance(run["seed"], int) or run["seed"] < 0:
        raise ConfigError(f"run.seed must be an integer >= 0, got {run['seed']!r}")
    for key in ("duration", "step_period", "divergence_error"):
        value = run[key]
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) \
                or not value > 0:
            raise ConfigError(f"run.{key} must be a positive finite number, got {value!r}")
        run[key] = float(value)
    if isinstance(run["window_size"], bool) or not isinstance(run["window_size"], int) or run["window_size"] < 6:
        raise ConfigError(f"run.window_size must be an integer >= 6, got {run['window_size']!r}")
    if steps(cfg) < 1:
        raise ConfigError(f"run.duration {run['duration']} s is shorter than one step of {run['step_period']} s")
    try:
        for key, (node, name) in RUN_SPECS.items():
            spec = next(p for p in param_table(node) if p.name == name)
            run[key] = coerce(spec, run[key], f"run.{key}")
        for node in NODES:
            clash = set(cfg["nodes"][node]) & set(WIRING)
            if clash:
                raise ConfigError(f"{node}: {sorted(clash)} are set by foa run (the lockstep wiring)")
            cfg["nodes"][node] = check_values(param_table(node), cfg["nodes"][node], f"{node}.")
        for node, values in node_parameters(cfg).items():
            check_values(param_table(node), values, f"{node}.")
            if node in PARAM_TABLES:
                cross_check(node, values)
    except ParameterError as exc:
        raise ConfigError(str(exc)) from None


# Node parameters that foa run sets from the run settings it labels its outputs with.
RUN_LABELS = {("auv_sim", "case"): "case", ("planner", "mode"): "mode", ("auv_sim", "seed"): "seed",
              ("usv_sim", "seed"): "seed", ("planner", "seed"): "seed"}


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
        clash = set(cfg["nodes"][node]) & set(WIRING)
        if clash:
            raise ConfigError(f"{node}: {sorted(clash)} are set by foa run (the lockstep wiring)")
        label = next((name for name in sorted(cfg["nodes"][node]) if (node, name) in RUN_LABELS), None)
        if label is not None:
            # (set per node they would run, while the folder, summary and config said otherwise)
            name, key = label, RUN_LABELS[node, label]
            raise ConfigError(f"{node}.{name} is a run setting: set run.{key} (the run folder, summary and "
                              "sweep cells are labelled with it)")
        timing = set(cfg["nodes"][node]) & set(TIMING)
        if timing:
            names = ", ".join(f"{node}.{name}" for name in sorted(timing))
            raise ConfigError(f"{names}: the lockstep's timing, the same for every node, is not set per node: "
                              "set run.step_period (the ping interval and step of all of them); tick 0 is at 0 s")
        params[node].update(cfg["nodes"][node])
    # One enu frame for the whole run: the estimator and the planner take the simulated GPS's
    # datum unless told otherwise (the estimator's own default is its first GPS fix).
    from usv_sim.node import PARAMS as USV_PARAMS

    datum = params["usv_sim"].get("datum", next(p.default for p in USV_PARAMS if p.name == "datum"))
    _check_datum("usv_sim", datum)
    for node in ("estimator", "planner"):
        params[node].setdefault("datum", list(datum))
        _check_datum(node, params[node]["datum"])
        if [float(v) for v in params[node]["datum"][:2]] != [float(v) for v in datum[:2]]:
            # The metrics compare the estimates with the simulators' truth in their enu frame.
            raise ConfigError(f"{node}.datum {list(params[node]['datum'])}: another enu frame than the simulators' "
                              f"(usv_sim.datum {list(datum)}); set usv_sim.datum, which the estimator and the planner "
                              "take (only the altitude may differ: a GNSS altitude reference off the sea surface)")
    # The planner never asks the simulated USV for more speed than it has.
    params["planner"].setdefault("max_speed", float(params["usv_sim"].get(
        "max_speed", next(p.default for p in USV_PARAMS if p.name == "max_speed"))))
    return params


def _check_datum(node, datum) -> None:
    """A datum [lat deg, lon deg, alt m] with |lat| <= 90 and |lon| <= 180, all finite (refused
    here, before anything starts, rather than by the node once the graph runs)."""
    ok = isinstance(datum, (list, tuple)) and len(datum) == 3 and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in datum)
    if not ok or abs(datum[0]) > 90.0 or abs(datum[1]) > 180.0:
        raise ConfigError(f"{node}.datum {datum!r}: must be [latitude deg (-90..90), longitude deg (-180..180), "
                          "altitude m]")


def to_yaml(cfg: dict) -> str:
    return yaml.safe_dump(cfg, sort_keys=False)
