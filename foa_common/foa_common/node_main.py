"""The one `main` of every node: init, build, spin, shut down cleanly (Jazzy idiom)."""

from __future__ import annotations

import os
import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from foa_common.params import ParameterError, table_text


def _wants_help(argv) -> bool:
    """-h/--help among the arguments before --ros-args (ROS arguments are never ours)."""
    own = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    return any(a in ("-h", "--help") for a in own)


def help_text(factory, executable: str) -> str:
    """The node's usage and its parameter table (the PARAMS of the module defining it)."""
    module = sys.modules.get(getattr(factory, "__module__", ""), None)
    specs = getattr(module, "PARAMS", ())
    doc = (getattr(factory, "__doc__", "") or "").strip().splitlines()
    lines = [f"usage: {executable} [--ros-args [-p NAME:=VALUE] [--params-file FILE] [-r FROM:=TO] ...]", ""]
    if doc:
        lines += [doc[0], ""]
    lines += ["A ROS 2 node: parameters, remappings and params files as with any node (--ros-args).",
              "Bad parameter values are refused at start with the reason (exit code 2).", ""]
    lines.append(table_text(specs) if specs else "(no parameters)")
    return "\n".join(lines)


# A folder where each node run by run_node leaves its counters when it ends (NAME.yaml):
# `foa run --processes` sets it for its node processes, to put their counts in metrics.yaml.
COUNTERS_DIR_ENV = "FOA_NODE_COUNTERS_DIR"


def node_counters(node):
    """{name: int} of a node's whole count (all_counters() where it keeps more than its own
    dict, as the estimator's GPS association and tracker), or None for a node without counters."""
    counters = node.all_counters() if hasattr(node, "all_counters") else getattr(node, "counters", None)
    return {k: int(v) for k, v in sorted(counters.items())} if isinstance(counters, dict) else None


def _leave_counters(node) -> None:
    folder = os.environ.get(COUNTERS_DIR_ENV)
    counters = node_counters(node) if folder else None
    if counters is None:
        return
    import yaml

    path = os.path.join(folder, f"{node.get_name()}.yaml")
    try:
        with open(path + ".part", "w") as fh:
            yaml.safe_dump(counters, fh)
        os.replace(path + ".part", path)
    except OSError as exc:   # (the counts are a by-product: never the reason a node fails)
        print(f"{node.get_name()}: counters not written to {path}: {exc}", file=sys.stderr)


def run_node(factory: Callable[[], object], args=None, done: Callable[[object], bool] | None = None) -> int:
    """Run the node built by `factory` until Ctrl-C, shutdown, or done(node) is true.

    `--help` (before any --ros-args) prints the node's parameter table and exits 0 without
    starting ROS. A refused parameter ends the process with exit code 2 and the reason on stderr.
    """
    argv = list(sys.argv if args is None else args)
    if _wants_help(argv):
        print(help_text(factory, (argv[0] if argv else "node").rsplit("/", 1)[-1]))
        return 0
    rclpy.init(args=args)
    node = None
    executor = SingleThreadedExecutor()
    try:
        node = factory()
        executor.add_node(node)
        while rclpy.ok() and not (done and done(node)):
            executor.spin_once(timeout_sec=0.1)
        return int(getattr(node, "exit_code", 0) or 0)
    except ParameterError as exc:
        print(f"{sys.argv[0].rsplit('/', 1)[-1]}: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        executor.shutdown()
        if node is not None:
            _leave_counters(node)
            node.destroy_node()
        rclpy.try_shutdown()
