"""Shared helpers of the CAN backend tests: a peer drive on a virtual bus or a pty, runs."""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from control.config import load_config
from control.factory import make_regulator
from hal.adapter import ArmAdapter
from hal.can_backend import CanBackend
from hal.clock import PacedClock, SteppedClock
from hal.loop import ControlLoop, LoopResult, LoopSettings
from hal.session import RunSpec, SessionResult, run_session
from hal.url import open_backend
from tests.hal.can_peer import Inject, PeerArm, SlcanPty, VirtualPort

_names = itertools.count()


@contextmanager
def virtual_peer(inject: Inject | None = None, **kwargs: Any) -> Iterator[tuple[str, PeerArm]]:
    """A lockstep peer drive on a fresh virtual bus; yields (backend URL base, peer)."""
    name = f"rtloop-test-{next(_names)}"
    port = VirtualPort(name)
    peer = PeerArm(port, inject=inject, **kwargs).start()
    try:
        yield f"virtual://{name}", peer
    finally:
        peer.stop()
        port.close()


@contextmanager
def slcan_peer(inject: Inject | None = None, **kwargs: Any) -> Iterator[tuple[str, PeerArm]]:
    """A lockstep peer drive behind an SLCAN pty; yields (backend URL base, peer)."""
    port = SlcanPty()
    peer = PeerArm(port, inject=inject, **kwargs).start()
    try:
        yield f"slcan://{port.path}", peer
    finally:
        peer.stop()
        port.close()


def run_apd(url: str, duration_s: float, stepped: bool = True, max_stale: int = 10,
            log_path: Any = None) -> SessionResult:
    """The adaptive PD of the case study over ``url`` for ``duration_s``."""
    config = load_config()
    controller = make_regulator("apd", config, true_payload_kg=0.0)
    adapter = ArmAdapter(config.controller.setpoint_rad, config.robot.params.link_lengths_m)
    spec = RunSpec(url, LoopSettings(config.simulation.period_s, duration_s, max_stale),
                   stepped=stepped, log_path=log_path)
    return run_session(spec, controller, adapter, config)


def loop_apd(url: str, duration_s: float, stepped: bool = True,
             max_stale: int = 10) -> tuple[LoopResult, CanBackend, dict[str, Any]]:
    """Like run_apd, but with the backend in hand: (loop result, closed backend, arrays)."""
    config = load_config()
    clock = SteppedClock() if stepped else PacedClock()
    backend = open_backend(url, clock, config)
    assert isinstance(backend, CanBackend)
    adapter = ArmAdapter(config.controller.setpoint_rad, config.robot.params.link_lengths_m)
    loop = ControlLoop(backend, make_regulator("apd", config, true_payload_kg=0.0), adapter,
                       clock, LoopSettings(config.simulation.period_s, duration_s, max_stale))
    try:
        backend.configure()
        result = loop.run()
    finally:
        backend.close()
    arrays = loop.recorder.arrays()
    return result, backend, arrays | adapter.derive(arrays)
