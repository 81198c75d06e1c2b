"""``sim://`` - the simulated plant of ``firmware_sim`` behind the HAL, in-process.

Grammar::

    sim://MODEL[?OPTION=VALUE[&OPTION=VALUE...]]
      MODEL             tomei3 (the 3-joint arm of Tomei's case study)
      payload_kg        true payload, kg, >= 0 (default: [robot] payload_kg of the config)
      q_init            start at rest here: three comma-separated angles, rad
      initial_error_mm  or start at rest at q0 - delta (1, 1, 1), delta chosen for this
                        end-effector distance to the set point q0 of the config, mm
                        (default: start at rest at q0)
      step_s            longest RK4 step, s (default: [simulation] period_s / substeps)
      counts_per_rev    encoder counts per revolution, 0 = ideal (default 0)
      noise_rad         position noise standard deviation, rad (default 0)
      noise_rad_s       velocity noise standard deviation, rad/s (default 0)
      seed              integer seed of the noise (default 0)
      stale_at_s        fault injection: from this time after configure(), reads repeat
                        the last sample with fresh=false ...
      stale_cycles      ... for this many reads, 0 = for ever (default 0)
      fail_at_s         fault injection: reads raise HalConnectionError from this time

Example: ``sim://tomei3?payload_kg=0&initial_error_mm=412`` is the plant of scenario fig4.

Semantics (as ``control.simulate``): ``read()`` first integrates the plant up to the
clock's ``now()`` with the held torque, then samples; ``write()`` integrates to ``now()``
with the old torque, then holds the new one (ZOH). With the stepped clock the sample at t_k
and the torque held over [t_k, t_k + h) are exactly those of the in-process simulation.
While INACTIVE the brake holds the arm; ``deactivate()`` zeroes the torque and engages it.
"""

from __future__ import annotations

from dataclasses import dataclass

from rtloop.control.casestudy import initial_offset_rad
from rtloop.control.config import Config, load_config
from rtloop.firmware_sim.encoder import JointSensor
from rtloop.firmware_sim.plant import ArmPlant
from rtloop.hal.backend import Backend
from rtloop.hal.clock import Clock
from rtloop.hal.errors import HalConnectionError
from rtloop.hal.records import Command, Measurement, PlantShape
from rtloop.hal.url import Options, ParsedUrl

GRAMMAR = ("sim://tomei3[?payload_kg=KG][&q_init=RAD,RAD,RAD | &initial_error_mm=MM]"
           "[&step_s=S][&counts_per_rev=N][&noise_rad=STD][&noise_rad_s=STD][&seed=N]"
           "[&stale_at_s=S[&stale_cycles=N]][&fail_at_s=S]")
MODELS = ("tomei3",)


@dataclass(frozen=True)
class SimSettings:
    """Validated ``sim://`` options; None means "from the configuration"."""

    model: str
    payload_kg: float | None = None
    q_init_rad: tuple[float, ...] | None = None
    initial_error_mm: float | None = None
    step_s: float | None = None
    counts_per_rev: int = 0
    noise_rad: float = 0.0
    noise_rad_s: float = 0.0
    seed: int = 0
    stale_at_s: float | None = None
    stale_cycles: int = 0
    fail_at_s: float | None = None


class SimBackend(Backend):
    """The simulated arm as a HAL backend (see the module docstring)."""

    GRAMMAR = GRAMMAR

    @classmethod
    def parse_url(cls, parsed: ParsedUrl) -> SimSettings:
        if parsed.target == "agv":  # the AGV model lives in hal.sim_agv
            from rtloop.hal.sim_agv import parse_agv_url

            return parse_agv_url(parsed)  # type: ignore[return-value]
        o = Options(parsed, cls.GRAMMAR)
        if parsed.target not in MODELS:
            raise o.error(f"unknown model {parsed.target!r}: expected one of {list(MODELS)}")
        s = SimSettings(
            model=parsed.target,
            payload_kg=o.number("payload_kg", None, 0.0, 1e3, "kg"),
            q_init_rad=o.vector("q_init", 3, "rad"),
            initial_error_mm=o.number("initial_error_mm", None, 0.0, 999.0, "mm"),
            step_s=o.number("step_s", None, 1e-7, 0.1, "s"),
            counts_per_rev=o.integer("counts_per_rev", 0, 0, 2**32, "counts per revolution"),
            noise_rad=o.number("noise_rad", 0.0, 0.0, 1.0, "rad") or 0.0,
            noise_rad_s=o.number("noise_rad_s", 0.0, 0.0, 100.0, "rad/s") or 0.0,
            seed=o.integer("seed", 0, 0, 2**63 - 1, "noise seed"),
            stale_at_s=o.number("stale_at_s", None, 0.0, 1e9, "s"),
            stale_cycles=o.integer("stale_cycles", 0, 0, 2**31, "reads, 0 = for ever"),
            fail_at_s=o.number("fail_at_s", None, 0.0, 1e9, "s"),
        )
        if s.q_init_rad is not None and s.initial_error_mm is not None:
            raise o.error("give q_init or initial_error_mm, not both")
        if o.has("stale_cycles") and s.stale_at_s is None:
            raise o.error("stale_cycles needs stale_at_s")
        o.finish()
        return s

    def __new__(cls, settings: SimSettings, clock: Clock, config: Config | None = None
                ) -> SimBackend:
        if not isinstance(settings, SimSettings):  # sim://agv: see hal.sim_agv
            from rtloop.hal.sim_agv import AgvSimBackend

            return AgvSimBackend(settings, clock, config)  # type: ignore[return-value]
        return super().__new__(cls)

    def __init__(self, settings: SimSettings, clock: Clock, config: Config | None = None) -> None:
        super().__init__(PlantShape(n_joints=3), f"sim://{settings.model}")
        self.settings = settings
        self.clock = clock
        self.config = config if config is not None else load_config()
        self.plant: ArmPlant | None = None
        self._sensor: JointSensor | None = None
        self._last: Measurement | None = None
        self._t_configure = 0.0
        self._stale_reads = 0
        self._sequence = 0
        self.writes = 0
        self.last_command: Command | None = None

    def initial_position_rad(self) -> tuple[float, ...]:
        s, c = self.settings, self.config
        q0 = c.controller.setpoint_rad
        if s.q_init_rad is not None:
            return s.q_init_rad
        if s.initial_error_mm:
            delta = initial_offset_rad(q0, s.initial_error_mm, c.robot.params.link_lengths_m)
            return tuple(x - delta for x in q0)
        return q0

    def _on_configure(self) -> None:
        s, c = self.settings, self.config
        payload = c.robot.payload_kg if s.payload_kg is None else s.payload_kg
        step = s.step_s or c.simulation.period_s / c.simulation.substeps
        self._t_configure = self.clock.now()
        self.plant = ArmPlant(c.robot.plant(payload), self.initial_position_rad(), step,
                              self._t_configure)
        self._sensor = JointSensor(3, s.counts_per_rev, s.noise_rad, s.noise_rad_s, s.seed)
        self._last = None
        self._stale_reads = 0
        self._sequence = 0

    def _on_activate(self) -> None:
        assert self.plant is not None
        self.plant.advance_to(self.clock.now())
        self.plant.release_brake()

    def _on_deactivate(self) -> None:
        if self.plant is not None:
            self.plant.advance_to(self.clock.now())
            self.plant.engage_brake()

    def _on_close(self) -> None:
        self.plant = None

    def _read(self) -> Measurement:
        plant, sensor = self.plant, self._sensor
        assert plant is not None and sensor is not None
        now = self.clock.now()
        plant.advance_to(now)
        since = now - self._t_configure
        s = self.settings
        if s.fail_at_s is not None and since >= s.fail_at_s:
            raise HalConnectionError(f"sim://{s.model}: injected link loss at "
                                     f"t = {since:.6f} s (fail_at_s={s.fail_at_s:g})")
        if self._last is not None and s.stale_at_s is not None and since >= s.stale_at_s:
            if s.stale_cycles == 0 or self._stale_reads < s.stale_cycles:
                self._stale_reads += 1
                return self._last.stale_copy()
        q, qd = sensor.measure(plant.q, plant.qd)
        self._sequence += 1
        self._last = Measurement(now, q, qd, (), True, self._sequence)
        return self._last

    def _write(self, command: Command) -> None:
        plant = self.plant
        assert plant is not None
        plant.advance_to(self.clock.now())
        plant.hold(command.torque_nm)
        self.writes += 1
        self.last_command = command


    def truth(self) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
        """The plant's true (q, qd) now: between ``read()`` and ``write()`` (where the loop asks,
        see ``hal.log_truth``), the state at the last sample, beside its measurement. None when
        the sensor is ideal (no quantisation, no noise: the measurement is the truth); NaN
        before ``configure()``."""
        s = self.settings
        if not (s.counts_per_rev or s.noise_rad or s.noise_rad_s):
            return None
        if self.plant is None:
            nan = (float("nan"),) * self.shape.n_joints
            return nan, nan
        return tuple(self.plant.q), tuple(self.plant.qd)
