"""The one `main` of every node: init, build, spin, shut down cleanly (Jazzy idiom)."""

from __future__ import annotations

import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from foa_common.params import ParameterError


def run_node(factory: Callable[[], object], args=None, done: Callable[[object], bool] | None = None) -> int:
    """Run the node built by `factory` until Ctrl-C, shutdown, or done(node) is true.

    A refused parameter ends the process with exit code 2 and the reason on stderr.
    """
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
            node.destroy_node()
        rclpy.try_shutdown()
