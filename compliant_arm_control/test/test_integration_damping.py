"""stiffness_controller as a separate process: cartesian_damping and damping_ratio through the standard
parameter services, refused with the reason and the scale that would pass, never both at once."""
from __future__ import annotations

import math

import numpy as np

from suite_processes import node_config_files

K_EXP1 = [175.0, 0.0, 0.0, 0.0, 350.0, 0.0, 0.0, 0.0, 22.6]  # Table 1 experiment 1, SI
D_OK = [10.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 1.0]
D_TOO_MUCH = [30.0, 0.0, 0.0, 0.0, 60.0, 0.0, 0.0, 0.0, 2.0]


class Parameters:
    def __init__(self, ros_node):
        from rclpy.parameter_client import AsyncParameterClient
        from rclpy.qos import qos_profile_parameters

        self.ros = ros_node
        self.client = AsyncParameterClient(ros_node.node, "stiffness_controller", qos_profile=qos_profile_parameters)
        assert self.client.wait_for_services(timeout_sec=30.0), "stiffness_controller's parameter services"

    def set(self, **values):
        from rclpy.parameter import Parameter

        future = self.client.set_parameters_atomically([Parameter(n, value=v) for n, v in values.items()])
        assert self.ros.wait_for(future.done, 10.0), "no answer from the parameter service"
        result = future.result().result
        return result.successful, result.reason

    def get(self, name: str) -> list[float]:
        future = self.client.get_parameters([name])
        assert self.ros.wait_for(future.done, 10.0), "no answer from the parameter service"
        return list(future.result().values[0].double_array_value)


def test_damping_parameters_are_validated_whole_and_refusals_change_nothing(launch, ros_node):
    launch("limb_driver", param_files=node_config_files("limb_driver"))
    controller = launch("stiffness_controller", param_files=node_config_files("stiffness_controller"))
    params = Parameters(ros_node)
    assert params.get("cartesian_damping") == [0.0] * 9 and params.get("damping_ratio") == [-1.0] * 3
    assert params.set(cartesian_stiffness=K_EXP1) == (True, "")

    ok, reason = params.set(cartesian_damping=D_TOO_MUCH)
    assert not ok and "limb 2 would need joint damping" in reason and "scale D by at most" in reason, reason
    assert params.get("cartesian_damping") == [0.0] * 9

    assert params.set(cartesian_damping=D_OK) == (True, "")
    assert params.get("cartesian_damping") == D_OK
    ok, reason = params.set(damping_ratio=[0.1, 0.1, 0.1])
    assert not ok and "both set" in reason, reason
    assert params.get("damping_ratio") == [-1.0] * 3 and params.get("cartesian_damping") == D_OK

    hostile = [("cartesian_damping", [math.nan] * 9), ("cartesian_damping", [math.inf] + [0.0] * 8),
               ("cartesian_damping", [1e308] * 9), ("cartesian_damping", [1.0] * 8),
               ("cartesian_damping", [-5.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]),
               ("damping_ratio", [math.nan, 0.1, 0.1]), ("damping_ratio", [11.0, 11.0, 11.0]),
               ("damping_ratio", [0.1, 0.1])]
    for name, value in hostile:
        ok, reason = params.set(**{name: value})
        assert not ok and reason, (name, value)
    assert params.get("cartesian_damping") == D_OK and params.get("damping_ratio") == [-1.0] * 3

    # switching in one atomic update: zeros for D, a ratio
    assert params.set(cartesian_damping=[0.0] * 9, damping_ratio=[0.1, 0.1, 0.1]) == (True, "")
    assert np.allclose(params.get("damping_ratio"), [0.1] * 3)
    assert controller.alive()
