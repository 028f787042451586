"""`foa` commands run as their own processes, forked from one interpreter that has imported the
stack already: for tests that run the command many times where the answer comes before any
node starts (bad input), so that each does not pay the interpreter's start and the imports
(1-2 s each).

Each command is a fresh child of a server process that imports the modules once and never runs
a command itself: the child gets /dev/null on stdin, its own stdout and stderr files on fds 1
and 2, and runs the installed `foa` executable itself (the console script, under `__main__`,
exactly as `python $(which foa) ARGS` would), so the exit code is the command's and the output
is what its fds received, C-level output included. What a child does (folders it creates,
rclpy contexts it opens) ends with it.

  with PreloadedCli() as cli:
      done = cli.run(["run", "--steps", "3", ...], timeout_s=120)   # .returncode, .stdout, .stderr
"""

from __future__ import annotations

import json
import os
import pathlib
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass

# What `foa`'s subcommands import before they refuse an input (its own lazy imports): loaded in
# the server so that no child repeats them.
PRELOAD = (
    "rclpy", "rclpy.context", "yaml", "numpy",
    "foa_bringup.cli", "foa_bringup.runconfig", "foa_bringup.plugins", "foa_bringup.bags",
    "foa_bringup.replay", "foa_bringup.graph", "foa_bringup.runner", "foa_bringup.live_view",
    "foa_common.isolation", "foa_common.params", "foa_common.clock_node",
    "auv_sim.node", "usv_sim.node", "foa_estimator.node", "foa_planner.node",
    "foa_analysis.commands", "foa_analysis.sweep", "foa_analysis.report", "foa_analysis.post_run",
)


@dataclass
class Completed:
    args: list
    returncode: int
    stdout: str
    stderr: str


def _serve(script: str, modules) -> None:
    """The server: import `modules`, then for every request line (JSON: argv, out, err) fork a
    child that runs `script` with that argv; reply a line {"pid"} at once and {"rc"} at its end."""
    import importlib
    import runpy

    for name in modules:
        try:
            importlib.import_module(name)
        except Exception:  # noqa: BLE001 - a child that needs it imports it and says what is wrong
            pass
    replies = os.fdopen(os.dup(1), "w", buffering=1)
    devnull = os.open(os.devnull, os.O_RDWR)
    os.dup2(devnull, 1)              # nothing the server might print mixes with the replies
    for line in sys.stdin:
        request = json.loads(line)
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:
            os.dup2(devnull, 0)
            for fd, path in ((1, request["out"]), (2, request["err"])):
                target = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
                os.dup2(target, fd)
                os.close(target)
            replies.close()
            os.close(devnull)
            sys.stdin = open(os.devnull)  # noqa: SIM115 - the child's stdin, for its lifetime
            sys.argv = [script, *request["argv"]]
            runpy.run_path(script, run_name="__main__")   # ends with sys.exit(main())
            sys.exit(0)
        replies.write(json.dumps({"pid": pid}) + "\n")
        _, status = os.waitpid(pid, 0)
        replies.write(json.dumps({"rc": os.waitstatus_to_exitcode(status)}) + "\n")


class PreloadedCli:
    """A server process that forks one child per `foa` command (see the module docstring)."""

    def __init__(self, modules=PRELOAD):
        script = shutil.which("foa")
        if script is None:
            raise RuntimeError("`foa` is not on PATH: source ros2_ws/env.sh")
        self.script = script
        self._dir = tempfile.mkdtemp(prefix="foa_cli_")
        self._server = subprocess.Popen(
            [sys.executable, "-c", "import sys, json; sys.path.insert(0, sys.argv[1]); import preloaded_cli; "
             "preloaded_cli._serve(sys.argv[2], json.loads(sys.argv[3]))",
             str(pathlib.Path(__file__).parent), script, json.dumps(list(modules))],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, bufsize=0)
        self._count = 0
        self._pending = b""

    def _reply(self, timeout_s):
        """The server's next reply line (a dict), None if none came within timeout_s."""
        deadline = time.monotonic() + timeout_s
        while b"\n" not in self._pending:
            ready, _, _ = select.select([self._server.stdout], [], [], max(0.0, deadline - time.monotonic()))
            if not ready:
                return None
            chunk = os.read(self._server.stdout.fileno(), 4096)
            if not chunk:
                raise RuntimeError(f"the preloaded foa server ended (exit {self._server.wait()})")
            self._pending += chunk
        line, self._pending = self._pending.split(b"\n", 1)
        return json.loads(line)

    def run(self, argv, timeout_s=120.0) -> Completed:
        """`foa ARGV` in a forked child; subprocess.TimeoutExpired after timeout_s (child killed)."""
        self._count += 1
        out = os.path.join(self._dir, f"{self._count}.out")
        err = os.path.join(self._dir, f"{self._count}.err")
        self._server.stdin.write((json.dumps({"argv": list(argv), "out": out, "err": err}) + "\n").encode())
        started = self._reply(60.0)
        if started is None:
            raise RuntimeError("the preloaded foa server did not start the command in 60 s")
        done = self._reply(timeout_s)
        if done is None:
            os.kill(started["pid"], signal.SIGKILL)
            self._reply(30.0)
            raise subprocess.TimeoutExpired(["foa", *argv], timeout_s)
        with open(out) as fo, open(err) as fe:
            return Completed(["foa", *argv], done["rc"], fo.read(), fe.read())

    def close(self):
        if self._server.poll() is None:
            self._server.stdin.close()
            try:
                self._server.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self._server.kill()
                self._server.wait()
        self._server.stdout.close()
        shutil.rmtree(self._dir, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
