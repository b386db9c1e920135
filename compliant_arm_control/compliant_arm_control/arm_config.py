"""Geometry and limb constants of the compliant planar parallel arm, loaded from one parameter file.

Limb i joins ground pivot i (in `arm_base`) to moving pivot i (in the end-effector frame: origin at the
reference point, x along the moving link).  Limbs share a pivot when they list equal coordinates, so the
paper's arm (Sugar & Kumar 2002, Fig 4), Fig 5's candidates and Fig 6's general mechanism with three
distinct moving pivots are all described the same way.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

# Side of the square arm that reproduces the paper's nominal stiffness table (20 in).
SQUARE_SIDE = 0.508

PARAMETER_NAMES = (
    "ground_pivots",
    "moving_pivots",
    "home_pose",
    "spring_stiffness",
    "free_length",
    "stroke",
    "max_speed",
    "end_mass",
    "bearing_damping",
    "servo_mass",
    "servo_damping",
    "servo_stiffness",
    "effector_mass",
    "effector_inertia",
    "encoder_resolution",
)


class ArmConfigError(ValueError):
    """An arm parameter is missing its expected shape or lies outside its physical range."""


def _frozen_array(value: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    """Return value as a read-only float array of the given shape, or raise naming the parameter."""
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ArmConfigError(f"{name} must be numbers, got {value!r}") from exc
    count = math.prod(shape)
    if array.size != count:
        raise ArmConfigError(f"{name} needs {count} values {shape}, got {array.size}: {value!r}")
    array = array.reshape(shape)
    if not np.all(np.isfinite(array)):
        raise ArmConfigError(f"{name} must be finite, got {array.ravel().tolist()}")
    array.setflags(write=False)
    return array


def _scalar(value: Any, name: str, *, positive: bool = True) -> float:
    """Return value as a float, checking it is finite and positive (or non-negative)."""
    try:
        number = float(value)
    except (TypeError, ValueError) as exc:
        raise ArmConfigError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(number):
        raise ArmConfigError(f"{name} must be finite, got {number}")
    if positive and number <= 0.0:
        raise ArmConfigError(f"{name} must be > 0, got {number}")
    if not positive and number < 0.0:
        raise ArmConfigError(f"{name} must be >= 0, got {number}")
    return number


@dataclass(frozen=True, eq=False)
class ArmGeometry:
    """Pivot coordinates of the three limbs and the home pose X = (x, y, theta) [m, m, rad]."""

    ground_pivots: np.ndarray
    moving_pivots: np.ndarray
    home_pose: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "ground_pivots", _frozen_array(self.ground_pivots, (3, 2), "ground_pivots"))
        object.__setattr__(self, "moving_pivots", _frozen_array(self.moving_pivots, (3, 2), "moving_pivots"))
        object.__setattr__(self, "home_pose", _frozen_array(self.home_pose, (3,), "home_pose"))
        for i in range(3):
            for j in range(i + 1, 3):
                if np.allclose(self.ground_pivots[i], self.ground_pivots[j], atol=1e-9) and np.allclose(
                    self.moving_pivots[i], self.moving_pivots[j], atol=1e-9
                ):
                    raise ArmConfigError(
                        f"limbs {i + 1} and {j + 1} join the same two pivots; three distinct limbs are needed"
                    )
        if all(np.allclose(self.moving_pivots[0], p, atol=1e-9) for p in self.moving_pivots[1:]):
            raise ArmConfigError("all three limbs meet at one moving pivot; the end effector could spin freely")

    @classmethod
    def square(cls, side: float = SQUARE_SIDE) -> ArmGeometry:
        """The built arm: limbs 1 and 3 vertical, limb 2 the diagonal (Sugar & Kumar 2002, Fig 4)."""
        a = _scalar(side, "side")
        return cls(
            ground_pivots=[[a, 0.0], [a, 0.0], [0.0, 0.0]],
            moving_pivots=[[a / 2, 0.0], [-a / 2, 0.0], [-a / 2, 0.0]],
            home_pose=[a / 2, a, 0.0],
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ArmGeometry):
            return NotImplemented
        return all(
            np.array_equal(getattr(self, f), getattr(other, f))
            for f in ("ground_pivots", "moving_pivots", "home_pose")
        )

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, eq=False)
class LimbParameters:
    """Series-elastic limb constants (Sugar & Kumar 2002, sec 3.1 table), SI."""

    spring_stiffness: np.ndarray  # K_act per limb [N/m]
    free_length: np.ndarray  # d per limb [m]: l = r + d at zero spring force
    stroke_min: float  # actuator position r lower limit [m]
    stroke_max: float  # actuator position r upper limit [m]
    max_speed: float  # actuator speed limit [m/s]
    end_mass: float  # m1 [kg]
    bearing_damping: float  # b1 [N s/m]
    servo_mass: float  # m2 [kg]
    servo_damping: float  # b2 [N s/m]
    servo_stiffness: float  # K2 [N/m]
    encoder_resolution: float  # spring-deflection encoder step [m]

    def __post_init__(self) -> None:
        stiffness = _frozen_array(self.spring_stiffness, (3,), "spring_stiffness")
        if np.any(stiffness <= 0.0):
            raise ArmConfigError(f"spring_stiffness must be > 0 for every limb, got {stiffness.tolist()}")
        free_length = _frozen_array(self.free_length, (3,), "free_length")
        if np.any(free_length <= 0.0):
            raise ArmConfigError(f"free_length must be > 0 for every limb, got {free_length.tolist()}")
        object.__setattr__(self, "spring_stiffness", stiffness)
        object.__setattr__(self, "free_length", free_length)
        try:
            lo, hi = float(self.stroke_min), float(self.stroke_max)
        except (TypeError, ValueError) as exc:
            raise ArmConfigError(f"stroke must be two numbers, got [{self.stroke_min}, {self.stroke_max}]") from exc
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ArmConfigError(f"stroke must be [min, max] with min < max, got [{self.stroke_min}, {self.stroke_max}]")
        object.__setattr__(self, "stroke_min", lo)
        object.__setattr__(self, "stroke_max", hi)
        for name in ("max_speed", "end_mass", "servo_mass", "servo_stiffness", "encoder_resolution"):
            object.__setattr__(self, name, _scalar(getattr(self, name), name))
        for name in ("bearing_damping", "servo_damping"):
            object.__setattr__(self, name, _scalar(getattr(self, name), name, positive=False))

    @classmethod
    def paper(cls, free_length: Any) -> LimbParameters:
        """The paper's limb constants converted to SI (Sugar & Kumar 2002, sec 3.1 table)."""
        return cls(
            spring_stiffness=[1751.0, 1751.0, 1751.0],
            free_length=free_length,
            stroke_min=-0.05,
            stroke_max=0.05,
            max_speed=0.25,
            end_mass=0.63,
            bearing_damping=9.33,
            servo_mass=1.81,
            servo_damping=298.0,
            servo_stiffness=41223.0,
            encoder_resolution=0.0254 / 5000.0,
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, LimbParameters):
            return NotImplemented
        return np.array_equal(self.spring_stiffness, other.spring_stiffness) and np.array_equal(
            self.free_length, other.free_length
        ) and all(
            getattr(self, f) == getattr(other, f)
            for f in (
                "stroke_min", "stroke_max", "max_speed", "end_mass", "bearing_damping", "servo_mass",
                "servo_damping", "servo_stiffness", "encoder_resolution",
            )
        )

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, eq=False)
class ArmConfig:
    """Everything the nodes need to know about the arm: geometry, limbs and the rigid end effector."""

    geometry: ArmGeometry
    limbs: LimbParameters
    effector_mass: float = 0.5  # not in the paper; an assumption [kg]
    effector_inertia: float = 0.01  # about the reference point; an assumption [kg m^2]

    def __post_init__(self) -> None:
        object.__setattr__(self, "effector_mass", _scalar(self.effector_mass, "effector_mass"))
        object.__setattr__(self, "effector_inertia", _scalar(self.effector_inertia, "effector_inertia"))

    @classmethod
    def default(cls) -> ArmConfig:
        """The square arm (a = 0.508 m) with the paper's limb constants; r = 0 at home at zero force."""
        geometry = ArmGeometry.square(SQUARE_SIDE)
        a = SQUARE_SIDE
        return cls(geometry=geometry, limbs=LimbParameters.paper([a, a * math.sqrt(2.0), a]))

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> ArmConfig:
        """Build from flat parameter names (an `arm.` prefix is tolerated); missing keys take defaults."""
        values = cls.default().to_parameters()
        for key, value in params.items():
            name = key[len("arm."):] if key.startswith("arm.") else key
            if name not in values:
                raise ArmConfigError(f"unknown arm parameter {key!r}; known: {', '.join(PARAMETER_NAMES)}")
            values[name] = value
        stroke = _frozen_array(values["stroke"], (2,), "stroke")
        geometry = ArmGeometry(values["ground_pivots"], values["moving_pivots"], values["home_pose"])
        limbs = LimbParameters(
            spring_stiffness=values["spring_stiffness"],
            free_length=values["free_length"],
            stroke_min=float(stroke[0]),
            stroke_max=float(stroke[1]),
            max_speed=values["max_speed"],
            end_mass=values["end_mass"],
            bearing_damping=values["bearing_damping"],
            servo_mass=values["servo_mass"],
            servo_damping=values["servo_damping"],
            servo_stiffness=values["servo_stiffness"],
            encoder_resolution=values["encoder_resolution"],
        )
        return cls(geometry, limbs, values["effector_mass"], values["effector_inertia"])

    def to_parameters(self) -> dict[str, Any]:
        """Flat parameter dict (names as in config/arm.yaml without the `arm.` prefix), plain floats."""
        g, lp = self.geometry, self.limbs
        return {
            "ground_pivots": g.ground_pivots.ravel().tolist(),
            "moving_pivots": g.moving_pivots.ravel().tolist(),
            "home_pose": g.home_pose.tolist(),
            "spring_stiffness": lp.spring_stiffness.tolist(),
            "free_length": lp.free_length.tolist(),
            "stroke": [lp.stroke_min, lp.stroke_max],
            "max_speed": lp.max_speed,
            "end_mass": lp.end_mass,
            "bearing_damping": lp.bearing_damping,
            "servo_mass": lp.servo_mass,
            "servo_damping": lp.servo_damping,
            "servo_stiffness": lp.servo_stiffness,
            "effector_mass": self.effector_mass,
            "effector_inertia": self.effector_inertia,
            "encoder_resolution": lp.encoder_resolution,
        }

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ArmConfig):
            return NotImplemented
        return (
            self.geometry == other.geometry
            and self.limbs == other.limbs
            and self.effector_mass == other.effector_mass
            and self.effector_inertia == other.effector_inertia
        )

    __hash__ = None  # type: ignore[assignment]


def _arm_section(document: Any, path: Path) -> Mapping[str, Any]:
    """Find the `arm` parameters in a ROS parameter file (nested `arm:` or dotted `arm.x` keys)."""
    if not isinstance(document, Mapping):
        raise ArmConfigError(f"{path}: expected a ROS parameter file (a mapping), got {type(document).__name__}")
    for node in document.values():
        if not isinstance(node, Mapping) or not isinstance(node.get("ros__parameters"), Mapping):
            continue
        params = node["ros__parameters"]
        if isinstance(params.get("arm"), Mapping):
            return params["arm"]
        dotted = {k: v for k, v in params.items() if isinstance(k, str) and k.startswith("arm.")}
        if dotted:
            return dotted
    raise ArmConfigError(f"{path}: no '<node>: ros__parameters: arm:' section found")


def load_arm_config(path: str | Path) -> ArmConfig:
    """Read an ArmConfig from a ROS parameter YAML file like config/arm.yaml."""
    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ArmConfigError(f"cannot read arm parameter file {path}: {exc}") from exc
    except yaml.YAMLError as exc:
        raise ArmConfigError(f"{path} is not valid YAML: {exc}") from exc
    return ArmConfig.from_parameters(_arm_section(document, path))


def save_arm_config(config: ArmConfig, path: str | Path, node: str = "/**") -> None:
    """Write config as a ROS parameter file that load_arm_config and every node read back."""
    document = {node: {"ros__parameters": {"arm": config.to_parameters()}}}
    Path(path).write_text(yaml.safe_dump(document, sort_keys=False, default_flow_style=None))


def default_arm_config_path() -> Path:
    """config/arm.yaml of this package: the source tree first, else the installed share directory."""
    source = Path(__file__).resolve().parent.parent / "config" / "arm.yaml"
    if source.is_file():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory

        installed = Path(get_package_share_directory("compliant_arm_control")) / "config" / "arm.yaml"
    except (ImportError, LookupError, ValueError):
        installed = None
    if installed is not None and installed.is_file():
        return installed
    raise FileNotFoundError(
        f"arm.yaml not found beside the sources ({source}) nor in the compliant_arm_control share directory"
    )
