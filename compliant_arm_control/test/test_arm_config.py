"""Loading and validating the shared arm parameter file."""

import math

import numpy as np
import pytest

from compliant_arm_control.arm_config import (
    ArmConfig,
    ArmConfigError,
    ArmGeometry,
    default_arm_config_path,
    load_arm_config,
    save_arm_config,
)


def test_default_is_square_arm_with_paper_constants_in_si():
    config = ArmConfig.default()
    a = 0.508
    np.testing.assert_array_equal(config.geometry.ground_pivots, [[a, 0], [a, 0], [0, 0]])
    np.testing.assert_array_equal(config.geometry.moving_pivots, [[a / 2, 0], [-a / 2, 0], [-a / 2, 0]])
    np.testing.assert_array_equal(config.geometry.home_pose, [a / 2, a, 0])
    limbs = config.limbs
    np.testing.assert_array_equal(limbs.spring_stiffness, [1751.0] * 3)  # 17.51 N/cm
    assert limbs.free_length[1] == pytest.approx(a * math.sqrt(2.0), abs=1e-15)
    assert (limbs.end_mass, limbs.bearing_damping) == (0.63, 9.33)  # 0.0063 kg m/cm, 0.0933 N s/cm
    assert (limbs.servo_mass, limbs.servo_damping, limbs.servo_stiffness) == (1.81, 298.0, 41223.0)
    assert limbs.encoder_resolution == pytest.approx(5.08e-6, rel=1e-12)  # 5000 counts per inch
    assert (limbs.stroke_min, limbs.stroke_max) == (-0.05, 0.05)


def test_shipped_yaml_equals_default():
    assert load_arm_config(default_arm_config_path()) == ArmConfig.default()


def test_from_parameters_missing_keys_take_defaults_and_prefix_is_tolerated():
    config = ArmConfig.from_parameters({"arm.max_speed": 0.1, "spring_stiffness": [1000.0, 1100.0, 1200.0]})
    assert config.limbs.max_speed == 0.1
    np.testing.assert_array_equal(config.limbs.spring_stiffness, [1000.0, 1100.0, 1200.0])
    assert config.geometry == ArmConfig.default().geometry


@pytest.mark.parametrize(
    ("params", "key"),
    [
        ({"ground_pivots": [0.0] * 5}, "ground_pivots"),
        ({"moving_pivots": [[0, 0], [1, 0]]}, "moving_pivots"),
        ({"home_pose": [0.0, 0.5]}, "home_pose"),
        ({"spring_stiffness": [1751.0, -1.0, 1751.0]}, "spring_stiffness"),
        ({"free_length": [0.5, "x", 0.5]}, "free_length"),
        ({"stroke": [0.05, -0.05]}, "stroke"),
        ({"stroke": [0.05]}, "stroke"),
        ({"max_speed": 0.0}, "max_speed"),
        ({"servo_damping": -1.0}, "servo_damping"),
        ({"effector_mass": float("nan")}, "effector_mass"),
        ({"arm.sprng_stiffness": [1.0, 1.0, 1.0]}, "sprng_stiffness"),
    ],
)
def test_bad_parameter_names_the_key(params, key):
    with pytest.raises(ArmConfigError, match=key):
        ArmConfig.from_parameters(params)


def test_degenerate_geometries_are_refused():
    with pytest.raises(ArmConfigError, match="limbs 1 and 2"):
        ArmGeometry([[0, 0], [0, 0], [1, 0]], [[0, 0], [0, 0], [1, 0]], [0, 1, 0])
    with pytest.raises(ArmConfigError, match="one moving pivot"):
        ArmGeometry([[0, 0], [1, 0], [2, 0]], [[0, 0], [0, 0], [0, 0]], [0, 1, 0])


def test_general_geometry_round_trips_through_a_file(tmp_path):
    # Fig 6: three distinct moving pivots on a triangular platform
    params = {
        "ground_pivots": [0.0, 0.0, 0.6, 0.0, 0.3, 0.7],
        "moving_pivots": [0.1, -0.05, -0.1, -0.05, 0.0, 0.1],
        "home_pose": [0.3, 0.25, 0.1],
        "free_length": [0.3, 0.3, 0.3],
    }
    config = ArmConfig.from_parameters(params)
    path = tmp_path / "arm.yaml"
    save_arm_config(config, path)
    assert load_arm_config(path) == config
    assert ArmConfig.from_parameters(config.to_parameters()) == config


def test_load_reports_missing_section(tmp_path):
    path = tmp_path / "other.yaml"
    path.write_text("/**:\n  ros__parameters:\n    rate: 1.0\n")
    with pytest.raises(ArmConfigError, match="arm"):
        load_arm_config(path)


def test_arrays_are_read_only():
    geometry = ArmConfig.default().geometry
    with pytest.raises(ValueError):
        geometry.ground_pivots[0, 0] = 1.0
