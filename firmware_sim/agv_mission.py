"""A stepped AGV mission: world -> heads -> navigator -> wheel commands -> world.

No HAL and no clock: the plant is advanced ``substeps`` times per control period, then
the navigator runs once on what the drive reports. Scoring uses the plant's truth:
a *wrong-lock event* is a control step where the decoder is LOCKED and its cell is
neither of the last two mid-cell edges the sync head's spot truly crossed (the second allows
for the hysteresis delay of the sync level).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from rtloop.agv.decoder import DecoderState
from rtloop.agv.navigator import AgvInput, Navigator, NavigatorSettings, NavState
from rtloop.agv.path import GuidePath, build_path
from rtloop.agv.track import Track
from rtloop.agv.vehicle import VehicleConfig
from rtloop.firmware_sim.agv_plant import AgvPlant, PlantSample
from rtloop.firmware_sim.agv_vehicle import OdometryErrors
from rtloop.firmware_sim.agv_world import Obstacle, World


@dataclass(frozen=True)
class MissionSpec:
    track: Track
    destination_m: float | None
    obstacles_at_m: tuple[float, ...] = ()
    obstacle_radius_m: float = 0.15
    shape: str | None = None  # default: line (open) or stadium (loop)
    radius_m: float = 1.0
    start_s_m: float = 0.3
    errors: OdometryErrors = field(default_factory=OdometryErrors)
    head_noise_std: float = 0.02
    seed: int = 0
    period_s: float = 0.01
    substeps: int = 4
    max_time_s: float = 300.0
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    settings: NavigatorSettings = field(default_factory=NavigatorSettings)

    def path(self) -> GuidePath:
        shape = self.shape or ("stadium" if self.track.closed else "line")
        return build_path(shape, self.track.length_m, self.track.closed, self.radius_m)


@dataclass
class MissionResult:
    destination_m: float | None
    final_true_position_m: float
    final_reported_position_m: float | None
    stopped: bool
    states: list[dict[str, Any]]
    wrong_lock_events: int | None  # None: not scored (the plant's truth is in another process)
    collided: bool
    message: str
    duration_s: float
    true_xy: list[tuple[float, float]]
    odo_xy: list[tuple[float, float]]
    recoveries_xy: list[tuple[float, float]]
    obstacles: list[tuple[float, float, float]]

    def to_json(self) -> dict[str, Any]:
        return {"destination_m": self.destination_m,
                "final_true_position_m": (None if math.isnan(self.final_true_position_m)
                                          else round(self.final_true_position_m, 6)),
                "final_reported_position_m": (None if self.final_reported_position_m is None
                                              else round(self.final_reported_position_m, 6)),
                "stopped": self.stopped, "states": self.states,
                "wrong_lock_events": self.wrong_lock_events, "collided": self.collided,
                "message": self.message, "duration_s": round(self.duration_s, 3)}


def wrong_lock(nav: Navigator, plant: AgvPlant) -> bool:
    st = nav.pos.status
    truth = plant.true_edge_cells[nav.pos.sync_head]
    return st.state is DecoderState.LOCKED and st.position not in truth


class Mission:
    """Build world, plant and navigator from a spec; ``run()`` steps to the end."""

    def __init__(self, spec: MissionSpec) -> None:
        self.spec = spec
        path = spec.path()
        obstacles = tuple(Obstacle(*path.pose_at(s)[:2], spec.obstacle_radius_m)
                          for s in spec.obstacles_at_m)
        self.world = World(path, spec.track, spec.vehicle.tape, obstacles)
        self.plant = AgvPlant(self.world, spec.vehicle, spec.start_s_m, spec.errors,
                              spec.head_noise_std, spec.seed, spec.settings.start_orientation)
        self.nav = Navigator(spec.track, path, spec.vehicle, spec.settings)
        if spec.destination_m is not None:
            self.nav.set_destination(spec.destination_m)
        self.wrong_locks = 0
        self._x0 = self.plant.base.pose

    def step(self) -> PlantSample:
        s = self.spec
        sample = self.plant.sense()
        out = self.nav.step(AgvInput(sample.stamp_s, sample.wheel_rad, sample.wheel_rad_s,
                                     sample.heads, sample.range_m))
        self.plant.base.set_shaft_speeds(out.left_rad_s, out.right_rad_s)
        if wrong_lock(self.nav, self.plant):
            self.wrong_locks += 1
        self.plant.advance(s.period_s, s.substeps)
        return sample

    def odo_world_xy(self) -> tuple[float, float]:
        p0, o = self._x0, self.nav.odo
        c, s = math.cos(p0.heading_rad), math.sin(p0.heading_rad)
        return p0.x_m + c * o.x - s * o.y, p0.y_m + s * o.x + c * o.y

    def finished(self) -> bool:
        return self.nav.done or self.nav.state is NavState.ABORT

    def run(self, on_step: Callable[[Mission], None] | None = None,
            log_every: int = 5) -> MissionResult:
        s = self.spec
        true_xy: list[tuple[float, float]] = []
        odo_xy: list[tuple[float, float]] = []
        rec_xy: list[tuple[float, float]] = []
        n_rec = 0
        for k in range(int(s.max_time_s / s.period_s)):
            self.step()
            if on_step is not None:
                on_step(self)
            if k % log_every == 0:
                b = self.plant.base
                true_xy.append((b.x, b.y))
                odo_xy.append(self.odo_world_xy())
            if len(self.nav.recoveries) > n_rec:
                n_rec = len(self.nav.recoveries)
                rec_xy.append((self.plant.base.x, self.plant.base.y))
            if self.finished():
                break
        return self.result(true_xy, odo_xy, rec_xy)

    def result(self, true_xy: list[tuple[float, float]], odo_xy: list[tuple[float, float]],
               rec_xy: list[tuple[float, float]]) -> MissionResult:
        nav = self.nav
        states = [{"t_s": round(e.stamp_s, 3), "state": e.state,
                   "position_m": None if e.position_m is None else round(e.position_m, 4),
                   "note": e.note} for e in nav.events]
        return MissionResult(
            nav.last_destination_m, self.plant.true_s_m(), nav.position_m(),
            nav.done and nav.state is NavState.STOP, states, self.wrong_locks,
            self.plant.collided, nav.message, self.plant.t_s, true_xy, odo_xy, rec_xy,
            [(o.x_m, o.y_m, o.radius_m) for o in self.world.obstacles])
