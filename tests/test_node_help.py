"""Every node executable answers --help with its parameter table (from its PARAMS) and exits 0
without starting ROS; ROS arguments after --ros-args are never taken for --help."""

import importlib
import subprocess
import time

import pytest

EXECUTABLES = {"sim_clock_node": "foa_common.clock_node", "auv_sim_node": "auv_sim.node",
               "usv_sim_node": "usv_sim.node", "estimator_node": "foa_estimator.node",
               "planner_node": "foa_planner.node"}


@pytest.mark.parametrize("executable, module", EXECUTABLES.items())
def test_help_prints_the_parameter_table_and_exits(executable, module):
    start = time.monotonic()
    proc = subprocess.run([executable, "--help"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert time.monotonic() - start < 30
    assert proc.stdout.startswith(f"usage: {executable}")
    assert "[INFO]" not in proc.stdout + proc.stderr          # no node was started
    lines = proc.stdout.splitlines()
    for spec in importlib.import_module(module).PARAMS:
        assert any(line.split()[:1] == [spec.name] for line in lines), spec.name


def test_help_after_ros_args_is_not_ours():
    from foa_common.node_main import _wants_help

    assert _wants_help(["x", "--help"]) and _wants_help(["x", "-h", "--ros-args", "-p", "a:=1"])
    assert not _wants_help(["x", "--ros-args", "-p", "name:=--help"])
