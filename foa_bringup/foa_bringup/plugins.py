"""What other packages add to the `foa` command, found through Python entry points, so that
foa_bringup (the runtime: graph, recorder, runner, replay, bags) never imports them.

  group           entry                          called as
  foa.commands    NAME = module:add_command      add_command(subparsers): adds subcommand NAME,
                                                 whose parser's `func` default runs it (args -> exit code)
  foa.post_run    NAME = module:hook             hook(FinishedRun) -> PostRun, after every `foa run`
                                                 whose graph ran, in NAME order

foa_analysis declares both (its setup.py): the subcommands metrics, plot, sweep and report, and
the hook that writes a run's metrics and figures. Without it installed, `foa run` still runs
and records; its metrics.yaml then holds the steps, times, recording check and node counters.
"""

from __future__ import annotations

import pathlib
import sys
from dataclasses import dataclass, field
from typing import Iterable

COMMANDS = "foa.commands"
POST_RUN = "foa.post_run"


@dataclass
class FinishedRun:
    """A finished `foa run`, as a post-run hook sees it (its bag is closed)."""
    cfg: dict                 # the resolved run config
    out_dir: pathlib.Path     # the run folder
    messages: Iterable        # (topic, log_time_ns, message) of every recorded message, in order
    #                           (re-iterable: each pass reads the closed bag again)
    figures: bool             # False with --no-figures


@dataclass
class PostRun:
    """What a post-run hook adds to the run's outputs."""
    metrics_yaml: dict = field(default_factory=dict)    # entries put first in metrics.yaml
    summary_rows: list = field(default_factory=list)    # (label, value) rows of the printed summary


def _entries(group: str) -> list:
    from importlib.metadata import entry_points

    return sorted(entry_points(group=group), key=lambda entry: entry.name)


def _load(entry):
    """The object an entry point names; None (and one line on stderr) if it cannot be loaded,
    so that a broken add-on does not take `foa run` down with it."""
    try:
        return entry.load()
    except Exception as exc:  # an add-on's import error, whatever it is
        print(f"foa: {entry.group} entry {entry.name!r} ({entry.value}) cannot be loaded, skipped: "
              f"{type(exc).__name__}: {exc}", file=sys.stderr)
        return None


def add_commands(subparsers, builtin) -> None:
    """Add every foa.commands subcommand whose name is not one of `builtin`."""
    for entry in _entries(COMMANDS):
        if entry.name in builtin:
            print(f"foa: {entry.group} entry {entry.name!r} ({entry.value}) would replace a built-in "
                  "subcommand, skipped", file=sys.stderr)
            continue
        add_command = _load(entry)
        if add_command is not None:
            add_command(subparsers)


def post_run_hooks() -> list:
    """The foa.post_run hooks, in name order."""
    return [hook for hook in map(_load, _entries(POST_RUN)) if hook is not None]
