"""Simulator and clock parameters: bad values refused at start with the parameter and the
reason; the documented params files equal the declared defaults and load as params files."""

import pathlib
import subprocess
import sys

import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter

from auv_sim.node import AuvSimNode
from conftest import TEST_DOMAIN_ID
from foa_common.clock_node import SimClockNode
from foa_common.params import ParameterError
from usv_sim.node import UsvSimNode

REPO = pathlib.Path(__file__).resolve().parents[1]

BAD = [
    (AuvSimNode, "ping_interval", 0.0, "must be > 0"),
    (AuvSimNode, "ping_interval", -3.0, "ping_interval"),
    (AuvSimNode, "depth_loss_probability", 1.5, "depth_loss_probability"),
    (AuvSimNode, "depth_loss_probability", -0.1, "depth_loss_probability"),
    (AuvSimNode, "accel_noise_variance", float("nan"), "accel_noise_variance"),
    (AuvSimNode, "start_position", [1.0, 2.0, 3.0], "exactly 2 entries"),
    (AuvSimNode, "case", "case9", "must be one of"),
    (AuvSimNode, "modem_loss_model", "pigeons", "must be one of"),
    (AuvSimNode, "depth_noise_std", 0.0, "must be > 0"),
    (UsvSimNode, "step_period", 0.0, "must be > 0"),
    (UsvSimNode, "datum", [36.0, -121.0], "exactly 3 entries"),
    (UsvSimNode, "sound_speed", 340.0, "sound_speed"),
    (UsvSimNode, "gps_rate", 0.0, "must be > 0"),
    (UsvSimNode, "max_turn_rate", -0.1, "max_turn_rate"),
    (SimClockNode, "step_period", 0.0, "must be > 0"),
    (SimClockNode, "num_steps", -5, "num_steps"),
]


@pytest.mark.parametrize("node_class,name,value,reason", BAD, ids=lambda x: str(x)[:30])
def test_bad_parameter_refused_with_reason(ros_context, node_class, name, value, reason):
    with pytest.raises(ParameterError) as info:
        node_class(context=ros_context, parameter_overrides=[Parameter(name, value=value)])
    assert name in str(info.value)
    assert reason in str(info.value)


def test_min_speed_above_max_refused(ros_context):
    with pytest.raises(ParameterError, match="min_speed"):
        UsvSimNode(context=ros_context, parameter_overrides=[Parameter("min_speed", value=5.0),
                                                              Parameter("max_speed", value=3.0)])


def test_executable_exits_with_message_on_bad_parameter():
    result = subprocess.run(["auv_sim_node", "--ros-args", "-p", "depth_loss_probability:=1.5"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert "depth_loss_probability" in result.stderr


def test_params_files_are_current():
    result = subprocess.run([sys.executable, str(REPO / "scripts" / "gen_param_yaml.py"), "--check"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.mark.parametrize("node_class,package,filename", [
    (AuvSimNode, "auv_sim", "auv_sim.yaml"), (UsvSimNode, "usv_sim", "usv_sim.yaml"),
    (SimClockNode, "foa_common", "sim_clock.yaml")])
def test_installed_params_file_loads_with_declared_defaults(node_class, package, filename):
    from ament_index_python.packages import get_package_share_directory

    path = pathlib.Path(get_package_share_directory(package)) / "config" / filename
    context = Context()
    rclpy.init(context=context, domain_id=TEST_DOMAIN_ID, args=["--ros-args", "--params-file", str(path)])
    try:
        node = node_class(context=context)
        module = sys.modules[node_class.__module__]
        for spec in module.PARAMS:
            assert node.params[spec.name] == spec.default, spec.name
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        context.destroy()
