"""A custom message between two executables: `stiffness_controller` publishes compliant_arm_msgs/
ControllerStatus, `recorder` (another process) records it, and the bag holds what the controller said."""
from __future__ import annotations

import signal
import time

import numpy as np

from compliant_arm_analysis.bag_reader import read_bag
from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.stiffness import passive_stiffness
from compliant_arm_control.transmission import force_transmission_matrix


def test_controller_status_travels_from_the_controller_to_the_recorder(launch, tmp_path):
    bag = tmp_path / "status_bag"
    launch("stiffness_controller")
    recorder = launch("recorder", "-o", str(bag), "controller_status", ros_args=False)
    time.sleep(6.0)  # discovery, then about 3 s of 50 Hz status
    recorder.popen.send_signal(signal.SIGINT)
    assert recorder.popen.wait(15.0) == 0, recorder.output()

    status = read_bag(bag, {"controller_status": "compliant_arm_msgs/msg/ControllerStatus"})["controller_status"]
    fields = status.fields
    assert len(status.log_time) >= 20, recorder.output()
    # Default K: the springs' passive stiffness K_act B B^T at home (Sugar & Kumar 2002, eq 34).
    config = ArmConfig.default()
    B = force_transmission_matrix(config.geometry, config.geometry.home_pose)
    expected = passive_stiffness(B, config.limbs.spring_stiffness).ravel()
    np.testing.assert_allclose(fields["target_stiffness"], np.tile(expected, (len(status.log_time), 1)), rtol=1e-9)
    # No limb_states reach it: the controller says its input is stale rather than pretending.
    assert np.all(fields["input_stale"][-5:])
    assert all(text for text in fields["fault"][-5:])
