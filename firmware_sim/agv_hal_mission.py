"""An AGV mission through the HAL: the navigator as a loop controller against a backend.

``AgvAdapter`` converts a HAL ``Measurement`` (wheel angles and speeds as the two joints,
the four ``HeadSample``s) into ``agv.navigator.AgvInput`` and the navigator's wheel speeds
into ``Command.wheel_velocity_rad_s``; ``Measurement.range_m`` is the forward range (None,
no reading, is passed on as no obstacle seen: a plant without a range sensor cannot avoid).
The loop stops (StopFlag, COMPLETED) once the navigator is done or aborted.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rtloop.agv.navigator import AgvInput, Navigator, NavState, WheelSpeeds
from rtloop.agv.path import GuidePath
from rtloop.agv.vehicle import HeadSample
from rtloop.firmware_sim.agv_mission import MissionResult, MissionSpec
from rtloop.firmware_sim.agv_plant import AgvPlant
from rtloop.hal.backend import Backend
from rtloop.hal.clock import Clock, PacedClock, SteppedClock
from rtloop.hal.loop import ControlLoop, LoopSettings, Outcome, StopFlag
from rtloop.hal.records import Command, Measurement


class AgvAdapter:
    extras: tuple[str, ...] = ()

    def __init__(self, backend: Backend) -> None:
        self.backend = backend

    def to_controller(self, m: Measurement) -> AgvInput:
        heads = tuple(HeadSample(*h.as_tuple()) for h in m.heads)
        rng = math.inf if m.range_m is None else m.range_m
        return AgvInput(m.stamp_s, (m.position_rad[0], m.position_rad[1]),
                        (m.velocity_rad_s[0], m.velocity_rad_s[1]), heads, rng)

    def to_command(self, out: WheelSpeeds) -> Command:
        return Command((0.0, 0.0), (out.left_rad_s, out.right_rad_s))  # wheels are the joints

    def extra_values(self, controller: Any, state: Any) -> tuple[float, ...]:
        return ()

    def derive(self, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {}

    def summary(self, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
        return {}


class NavigatorController:
    """The loop's controller protocol around a Navigator (its state lives in the object)."""

    def __init__(self, nav: Navigator, stop: StopFlag) -> None:
        self.nav, self.stop = nav, stop

    def initial_state(self, x: AgvInput) -> Navigator:
        return self.nav

    def step(self, state: Navigator, x: AgvInput, dt: float) -> tuple[WheelSpeeds, Navigator]:
        out = state.step(x)
        if state.done or state.state is NavState.ABORT:
            self.stop.outcome, self.stop.message = Outcome.COMPLETED, "mission finished"
        return out, state


def run_through_hal(url: str, spec: MissionSpec, destination_m: float | None,
                    truth: AgvPlant | None = None, paced: bool = False
                    ) -> tuple[MissionResult, GuidePath]:
    """Open ``url``, run the mission through the fixed-rate loop and score it.

    The loop's clock is stepped (as fast as the backend answers: sim://, a lockstep device)
    or, with ``paced``, the wall clock (a device running in real time).

    Scoring (true position, wrong-lock events, collision) needs the plant's truth: that of
    ``sim://agv``, or ``truth`` (a plant in this process behind another backend, e.g. the
    firmware node of a virtual:// bus); without either the true position is NaN and no
    wrong lock can be counted. Raises RuntimeError naming the loop's fault.
    """
    from rtloop.agv.manifest import load_manifest
    from rtloop.hal.url import open_backend

    clock: Clock = PacedClock() if paced else SteppedClock()
    backend = open_backend(url, clock, device="agv", command="rtloop agv drive")
    with backend:
        sim = getattr(backend, "mission", None)
        plant = sim.plant if sim is not None else truth
        track = sim.spec.track if sim is not None else spec.track
        path = sim.world.path if sim is not None else spec.path()
        nav = Navigator(track if track is not None else load_manifest(url), path,
                        spec.vehicle, spec.settings)
        if destination_m is not None:
            nav.set_destination(destination_m)
        stop = StopFlag()
        ctrl = NavigatorController(nav, stop)
        wrong = [0]
        if plant is not None:
            from rtloop.firmware_sim.agv_mission import wrong_lock

            inner = ctrl.step
            scored_plant = plant

            def scored(state: Navigator, x: AgvInput, dt: float
                       ) -> tuple[WheelSpeeds, Navigator]:
                out = inner(state, x, dt)
                wrong[0] += wrong_lock(state, scored_plant)
                return out

            ctrl.step = scored  # type: ignore[method-assign]
        loop = ControlLoop(backend, ctrl, AgvAdapter(backend), clock,
                           LoopSettings(spec.period_s, spec.max_time_s), stop=stop)
        result = loop.run()
        if result.error is not None:
            raise RuntimeError(f"HAL loop: {result.message}") from result.error
        true_s = plant.true_s_m() if plant is not None else math.nan
        states = [{"t_s": round(e.stamp_s, 3), "state": e.state,
                   "position_m": None if e.position_m is None else round(e.position_m, 4),
                   "note": e.note} for e in nav.events]
        obstacles = ([(o.x_m, o.y_m, o.radius_m) for o in plant.world.obstacles]
                     if plant is not None else [])
        res = MissionResult(nav.last_destination_m, true_s, nav.position_m(),
                            nav.done and nav.state is NavState.STOP, states,
                            wrong[0] if plant is not None else None,
                            bool(plant.collided) if plant is not None else False,
                            nav.message, nav._t, [], [], [], obstacles)
    return res, path
