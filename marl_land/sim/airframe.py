"""Physical parameters of an airframe, read from its URDF in ``worlds/models/``.

PyBullet reads the URDF's links, inertia and collision shapes; the rotor and limit parameters it does not
know about sit in an ``<airframe .../>`` element of the same file (PyBullet ignores unknown elements), so
one file documents and defines a drone. Each value's source or derivation is in the URDF's comment.

Rotor layout (body frame FLU, X configuration, ``d = arm / sqrt(2)``)::

    rotor 0 front-left  (+d, +d)  spins CCW seen from above
    rotor 1 rear-left   (-d, +d)  spins CW
    rotor 2 rear-right  (-d, -d)  spins CCW
    rotor 3 front-right (+d, -d)  spins CW

A CCW rotor's drag torque turns the body CW (``-km w^2`` about z).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from marl_land import assets

ROTOR_XY_SIGNS: tuple[tuple[int, int], ...] = ((1, 1), (-1, 1), (-1, -1), (1, -1))
ROTOR_SPIN: tuple[int, ...] = (1, -1, 1, -1)
"""+1 = counter-clockwise seen from above."""


@dataclass(frozen=True)
class Airframe:
    """One quadrotor's parameters (SI units: kg, m, s, rad, rad/s)."""

    name: str
    urdf_path: Path
    mass: float
    inertia: tuple[float, float, float]
    """Principal moments Ixx, Iyy, Izz about the centre of mass, kg m^2."""
    kf: float
    """Thrust coefficient, N / (rad/s)^2."""
    km: float
    """Rotor drag-torque coefficient, N m / (rad/s)^2."""
    arm: float
    rotor_height: float
    """Height of the rotor plane above the centre of mass, m."""
    rotor_radius: float
    max_rotor_speed: float
    min_rotor_speed: float
    motor_tau: float
    """Motor first-order time constant, s."""
    rotor_drag_kappa: float
    cd_area_xy: float
    cd_area_z: float
    max_tilt: float
    max_speed_xy: float
    """Horizontal speed at ``rc = 1``, m/s."""
    max_speed_z: float
    max_yaw_rate: float
    """Yaw rate at ``rc = 1``, rad/s."""
    crash_speed: float
    """Impact speed above which a contact is a crash, m/s."""
    bottom: float
    """Distance from the centre of mass down to the lowest collision point, m."""

    @classmethod
    def from_urdf(cls, name_or_path: str | Path) -> Airframe:
        """Load ``worlds/models/<name>.urdf`` (or a path). Errors name the file and the missing field."""
        path = Path(name_or_path)
        if not path.is_file():
            path = assets.model_path(f"{name_or_path}.urdf")
        try:
            root = ET.parse(path).getroot()
        except ET.ParseError as exc:
            raise ValueError(f"{path}: invalid URDF XML: {exc}") from None
        spec = root.find("airframe")
        inertial = root.find("link/inertial")
        if spec is None or inertial is None:
            raise ValueError(f"{path}: needs an <airframe> element and a base link <inertial>")

        def get(key: str) -> float:
            try:
                value = float(spec.attrib[key])
            except KeyError:
                raise ValueError(f"{path}: airframe.{key}: missing") from None
            except ValueError:
                raise ValueError(f"{path}: airframe.{key}: not a number: {spec.attrib[key]!r}") from None
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"{path}: airframe.{key}: must be finite and >= 0, got {value}")
            return value

        inertia = inertial.find("inertia")
        mass = inertial.find("mass")
        assert inertia is not None and mass is not None, f"{path}: <inertial> needs <mass> and <inertia>"
        return cls(
            name=root.attrib.get("name", path.stem),
            urdf_path=path,
            mass=float(mass.attrib["value"]),
            inertia=tuple(float(inertia.attrib[k]) for k in ("ixx", "iyy", "izz")),  # type: ignore[arg-type]
            kf=get("kf"),
            km=get("km"),
            arm=get("arm"),
            rotor_height=get("rotor_height"),
            rotor_radius=get("rotor_radius"),
            max_rotor_speed=get("max_rotor_speed"),
            min_rotor_speed=get("min_rotor_speed"),
            motor_tau=get("motor_tau"),
            rotor_drag_kappa=get("rotor_drag_kappa"),
            cd_area_xy=get("cd_area_xy"),
            cd_area_z=get("cd_area_z"),
            max_tilt=math.radians(get("max_tilt_deg")),
            max_speed_xy=get("max_speed_xy"),
            max_speed_z=get("max_speed_z"),
            max_yaw_rate=math.radians(get("max_yaw_rate_deg")),
            crash_speed=get("crash_speed"),
            bottom=_lowest_collision_point(root),
        )

    @cached_property
    def rotor_positions(self) -> np.ndarray:
        """Rotor hub positions in the body frame, m, shape (4, 3), in the documented order."""
        d = self.arm / math.sqrt(2.0)
        return np.array([(sx * d, sy * d, self.rotor_height) for sx, sy in ROTOR_XY_SIGNS])

    @cached_property
    def disc_area(self) -> float:
        """Total rotor disc area, m^2."""
        return 4.0 * math.pi * self.rotor_radius**2

    def hover_rotor_speed(self, gravity: float = 9.81) -> float:
        """Rotor speed that holds the weight out of ground effect, rad/s."""
        return math.sqrt(self.mass * gravity / (4.0 * self.kf))

    def thrust_to_weight(self, gravity: float = 9.81) -> float:
        """Maximum total thrust over weight."""
        return 4.0 * self.kf * self.max_rotor_speed**2 / (self.mass * gravity)

    def mixer_matrix(self) -> np.ndarray:
        """Matrix ``M`` with ``[T, tau_x, tau_y, tau_z] = M @ rotor_thrusts`` (N, N m)."""
        pos = self.rotor_positions
        ratio = self.km / self.kf
        return np.array(
            [
                [1.0, 1.0, 1.0, 1.0],
                pos[:, 1],  # tau_x = y F
                -pos[:, 0],  # tau_y = -x F
                [-s * ratio for s in ROTOR_SPIN],
            ]
        )


def _lowest_collision_point(root: ET.Element) -> float:
    """Depth below the origin of the lowest box or cylinder collider of the base link, m."""
    lowest = 0.0
    for col in root.iterfind("link/collision"):
        origin = col.find("origin")
        z = float(origin.attrib.get("xyz", "0 0 0").split()[2]) if origin is not None else 0.0
        geom = col.find("geometry")
        half = 0.0
        if geom is not None and (box := geom.find("box")) is not None:
            half = float(box.attrib["size"].split()[2]) / 2
        elif geom is not None and (cyl := geom.find("cylinder")) is not None:
            half = float(cyl.attrib["length"]) / 2
        lowest = max(lowest, -(z - half))
    return lowest


def load_airframe(name_or_path: str | Path) -> Airframe:
    """Shorthand for :meth:`Airframe.from_urdf`."""
    return Airframe.from_urdf(name_or_path)
