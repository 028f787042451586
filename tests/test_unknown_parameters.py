"""A parameter name a node does not declare is reported, not silently ignored: rclpy drops an
override it was never asked to declare, so a typo in a params file, a `-p` of `ros2 run` or a
parameters dict would leave the default in force unseen. The nodes log each unknown name with
the nearest known one (and list them in `node.unknown_parameters`); the fast replay API
(foa_bringup.direct_replay.replay_direct) refuses them, as `foa replay -p` does."""

import numpy as np
import pytest
from rclpy.parameter import Parameter

from foa_bringup.direct_replay import replay_direct
from foa_common.params import ParameterError, check_values
from foa_estimator import node as estimator_node
from foa_estimator.node import EstimatorNode
from foa_planner import node as planner_node
from foa_planner.node import PlannerNode


@pytest.mark.parametrize("module, node_class, typo, known", [
    (estimator_node, EstimatorNode, "window_sise", "window_size"),
    (planner_node, PlannerNode, "particlez", "particles")])
def test_a_node_lists_the_names_it_does_not_declare(ros_context, module, node_class, typo, known):
    node = node_class(context=ros_context, parameter_overrides=[Parameter(typo, value=10),
                                                                Parameter("use_sim_time", value=True)])
    try:
        assert node.unknown_parameters == [typo]
        default = next(spec.default for spec in module.PARAMS if spec.name == known)
        assert node.get_parameter(known).value == default != 10     # the typo did not reach it
    finally:
        node.destroy_node()


def test_a_node_given_only_its_own_names_lists_none(ros_context):
    node = EstimatorNode(context=ros_context, parameter_overrides=[Parameter("window_size", value=10)])
    try:
        assert node.unknown_parameters == []
        assert node.get_parameter("window_size").value == 10
    finally:
        node.destroy_node()


def test_replay_direct_refuses_an_unknown_name(ros_context, tmp_path):
    # Refused before the bag is opened: no bag is needed.
    with pytest.raises(ParameterError, match=r"unknown parameter 'gate_probabilty'.*gate_probability"):
        replay_direct(tmp_path / "no_bag", {"gate_probabilty": 0.999}, context=ros_context)
    with pytest.raises(ParameterError, match="window_size"):
        replay_direct(tmp_path / "no_bag", {"window_size": 3}, context=ros_context)
    # The lockstep wiring is the replay's: a value for it would be overwritten, so it is refused.
    with pytest.raises(ParameterError, match=r"\['step_period'\] are set by the replay"):
        replay_direct(tmp_path / "no_bag", {"step_period": 3.0}, context=ros_context)


def test_numpy_scalars_are_the_numbers_they_hold():
    # A study sweeping a parameter over np.arange / np.linspace hands numpy scalars.
    values = check_values(estimator_node.PARAMS, {"window_size": np.int64(10), "sound_speed": np.float64(1490.0),
                                                  "datum": np.array([59.9, 10.7, 0.0])})
    assert values == {"window_size": 10, "sound_speed": 1490.0, "datum": [59.9, 10.7, 0.0]}
    assert type(values["window_size"]) is int


def test_the_unknown_name_is_reported_even_when_a_known_one_is_refused(ros_context, capfd):
    with pytest.raises(ParameterError, match="window_size"):
        EstimatorNode(context=ros_context, parameter_overrides=[Parameter("windw_size", value=10),
                                                                Parameter("window_size", value=-1)])
    assert "parameter 'windw_size' is not one of this node's" in capfd.readouterr().err


def test_ros_own_parameters_are_named_as_such(tmp_path):
    # foa replay --params-file: a '/**:' section with ROS's own parameters (what such a section
    # usually holds, and what the nodes accept) is read for the estimator's names alone.
    import yaml

    from foa_bringup.cli import _params_file_values

    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump({
        "/**": {"ros__parameters": {"use_sim_time": True,
                                    "qos_overrides": {"/auv/estimate": {"publisher": {"depth": 5}}}}},
        "estimator": {"ros__parameters": {"window_size": 10}}}))
    assert _params_file_values(path) == {"window_size": 10}
    # On the command line, the refusal says what the name is instead of "unknown".
    with pytest.raises(ParameterError, match="'estimator.use_sim_time' is ROS's own"):
        check_values(estimator_node.PARAMS, {"use_sim_time": True}, "estimator.")
