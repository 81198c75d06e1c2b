"""The ``[robot]`` table of a URDF arm (``model = "urdf"``), read and checked at load.

Keys (SI units)::

    model = "urdf"
    urdf = "urdf/arm.urdf"           # relative to the TOML file (or to urdf_package)
    urdf_package = "example-robot-data"   # optional: a pip-installed robot description
    payload_link = "tool"            # the link carrying the point payload (and the end effector)
    payload_offset_m = [0, 0, 0]     # optional: the payload point in that link's frame, m
    payload_kg = 2.0                 # the true payload of the simulated plant, kg
    locked_joints = ["finger"]       # optional: movable joints held at 0
    gravity_m_s2 = 9.80665           # optional: |g|, along -z of the URDF's root frame
    armature_kg_m2 = [...]           # optional: reflected rotor inertia per joint, kg m^2
    friction_nm_s_per_rad = [...]    # optional: viscous friction per joint (default 0)
    torque_limit_nm = [...]          # per joint, N m

The model is checked before use (``control.model_checks``): physical link inertias, a
positive definite B(q) over sampled configurations, plausible units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from rtloop.control.errors import ConfigError
from rtloop.control.types import TorqueLimiter
from rtloop.control.urdf import STANDARD_GRAVITY_M_S2, UrdfArm, UrdfSpec, joint_names

#: where a pip package of robot descriptions keeps them, below its installed files
PACKAGE_ROOTS = {"example-robot-data": "cmeel.prefix/share/example-robot-data/robots"}


@dataclass(frozen=True)
class UrdfRobotConfig:
    """A URDF arm's ``[robot]`` table: the same role as ``config.RobotConfig`` for tomei3."""

    spec: UrdfSpec
    payload_kg: float
    torque_limit_nm: tuple[float, ...]
    model_name = "urdf"

    @property
    def n_joints(self) -> int:
        return len(joint_names(self.spec))

    @property
    def joint_names(self) -> tuple[str, ...]:
        return joint_names(self.spec)

    @property
    def friction_nm_s_per_rad(self) -> tuple[float, ...]:
        return self.spec.friction_nm_s_per_rad or (0.0,) * self.n_joints

    def plant(self, payload_kg: float | None = None) -> UrdfArm:
        """The arm's dynamics with its payload, or with ``payload_kg``."""
        return UrdfArm(self.spec, self.payload_kg if payload_kg is None else payload_kg)

    def limiter(self) -> TorqueLimiter:
        return TorqueLimiter(self.torque_limit_nm)

    def end_effector_distance_m(self, q: np.ndarray, q0: np.ndarray) -> np.ndarray:
        """Distance of the payload point at each row of ``q`` from where it is at ``q0`` (one
        configuration, or one per row: a trajectory), m; NaN where a row is not finite."""
        arm = self.plant(0.0)
        x = np.asarray(q, dtype=float)
        rows = x.reshape(-1, x.shape[-1])
        ref = np.broadcast_to(np.asarray(q0, dtype=float), x.shape).reshape(rows.shape)
        fixed = np.ndim(q0) == 1
        at = arm.end_effector_position(tuple(ref[0])) if fixed and len(ref) else None

        def one(r: np.ndarray, r0: np.ndarray) -> float:
            if not (np.isfinite(r).all() and np.isfinite(r0).all()):
                return math.nan
            p0 = at if at is not None else arm.end_effector_position(tuple(r0))
            return float(np.linalg.norm(arm.end_effector_position(tuple(r)) - p0))

        d = np.array([one(r, r0) for r, r0 in zip(rows, ref)], dtype=float)
        out: np.ndarray = d.reshape(x.shape[:-1])
        return out


def resolve_urdf(value: str, package: str | None, base_dir: Path | None, source: str) -> str:
    """The URDF file named by ``urdf`` (and ``urdf_package``), checked to exist."""
    if package is not None:
        if package not in PACKAGE_ROOTS:
            raise ConfigError(f"{source}: [robot] urdf_package = {package!r}: expected one of "
                              f"{sorted(PACKAGE_ROOTS)}, or omit it for a path relative to "
                              "the TOML file")
        try:
            root = Path(str(metadata.distribution(package).locate_file(PACKAGE_ROOTS[package])))
        except metadata.PackageNotFoundError:
            raise ConfigError(f"{source}: [robot] urdf_package = {package!r} is not installed: "
                              f"pip install {package} (or pip install 'rtloop[pin]')") from None
        path = root / value
    else:
        path = Path(value)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
    if not path.is_file():
        raise ConfigError(f"{source}: [robot] urdf = {value!r}: no such file {str(path)!r}; "
                          "give the URDF's path relative to the TOML file")
    return str(path.resolve())


def _strings(t: Any, key: str) -> tuple[str, ...]:
    t.used.add(key)
    value = t.data.get(key, [])
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ConfigError(f"{t.source}: [robot] {key} = {value!r}: expected a list of joint "
                          "names")
    return tuple(value)


def _string(t: Any, key: str, required: bool = True) -> str | None:
    t.used.add(key)
    value = t.data.get(key)
    if value is None and not required:
        return None
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{t.source}: [robot] {key} = {value!r}: expected a string")
    return value


def parse_urdf_robot(t: Any, base_dir: Path | None) -> UrdfRobotConfig:
    """Read ``[robot]`` of ``model = "urdf"``; ``t`` is the ``config._Table`` being read
    (typed Any: config imports this module)."""
    from rtloop.control.model_checks import check_urdf

    path = resolve_urdf(str(_string(t, "urdf")), _string(t, "urdf_package", required=False),
                        base_dir, t.source)
    offset = (t.vector("payload_offset_m", 3, -10.0, 10.0, "m")
              if "payload_offset_m" in t.data else (0.0, 0.0, 0.0))
    base = UrdfSpec(path, str(_string(t, "payload_link")), (offset[0], offset[1], offset[2]),
                    _strings(t, "locked_joints"),
                    t.number("gravity_m_s2", 0.0, 100.0, "m/s^2", default=STANDARD_GRAVITY_M_S2))
    try:
        n = len(joint_names(base))  # builds the model: URDF, joint and link errors
    except ConfigError as exc:
        raise ConfigError(f"{t.source}: {exc}") from None
    spec = UrdfSpec(base.path, base.payload_link, base.payload_offset_m, base.locked_joints,
                    base.gravity_m_s2,
                    t.vector("armature_kg_m2", n, 0.0, 1e4, "kg m^2")
                    if "armature_kg_m2" in t.data else (),
                    t.vector("friction_nm_s_per_rad", n, 0.0, 1e5, "N m s/rad")
                    if "friction_nm_s_per_rad" in t.data else ())
    t.used.update({"armature_kg_m2", "friction_nm_s_per_rad", "payload_offset_m"})
    robot = UrdfRobotConfig(spec, t.number("payload_kg", 0.0, 1e3, "kg"),
                            t.vector("torque_limit_nm", n, 0.0, math.inf, "N m", lo_open=True))
    check_urdf(robot, t.source)
    return robot
