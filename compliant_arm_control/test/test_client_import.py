"""The ArmClient's public import, its module in the ROS layer, and the first release's path still working."""

import pytest


def test_the_public_import_is_the_ros_layer_client():
    from compliant_arm_control import ArmClient, ArmState
    from compliant_arm_control.ros import client

    assert (ArmClient, ArmState) == (client.ArmClient, client.ArmState)


def test_the_first_releases_import_still_works_and_says_what_to_use():
    from compliant_arm_control import ArmClient

    with pytest.warns(DeprecationWarning, match="use `from compliant_arm_control import ArmClient`"):
        from compliant_arm_control.client import ArmClient as old
    assert old is ArmClient


def test_other_names_are_not_invented():
    import compliant_arm_control

    with pytest.raises(AttributeError, match="ArmClnt"):
        compliant_arm_control.ArmClnt  # noqa: B018
