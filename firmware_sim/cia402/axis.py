"""One emulated CiA 402 servo drive: a ``canopen.LocalNode`` with the project's EDS, plus what
the library leaves to the device (its power state machine, PDOs, watchdogs and EMCY).

From python-canopen: the object dictionary (``import_od`` of the EDS), the SDO server, the NMT
slave (heartbeat producer from 0x1017) and the EMCY producer. Here:

- **NMT**: a reset (node or communication) restores the EDS defaults (of the communication
  objects 0x1000..0x1FFF only, for a communication reset), resets the power state machine
  and sends the boot-up message, then enters PRE-OPERATIONAL; PDOs only in OPERATIONAL.
- **PDOs** (CiA 301 sec. 7.2.2): the mapping is read from the object dictionary (0x1400.. /
  0x1600.. / 0x1800.. / 0x1A00..), so a host that remaps them by SDO is obeyed. An RPDO of a
  synchronous transmission type (0..240) is latched and written into the dictionary at the
  next SYNC (the controlword and target torque act at SYNC, as in cyclic synchronous
  torque mode); an event-driven one (254, 255) at once. Synchronous TPDOs (1..240: every n-th
  SYNC) are built from the dictionary when the device asks (after the SYNC's plant period);
  event-driven TPDOs go out when their data change, or at their event timer (sub 5, ms).
  A mapping that does not fit 64 bits or maps an object that is not mappable is refused
  with SDO abort 0x06040042 / 0x06040041.
- **Watchdogs**, armed only in OPERATION ENABLED (from the moment it is entered): no SYNC for
  ``max(sync_loss_periods x 0x1006, floor_s)`` (0x1006 = 0: off) -> EMCY 0x8100; no heartbeat
  from the node in 0x1016 sub 1 for its time (0 = off) -> EMCY 0x8130. The reaction is the
  abort connection option 0x6007: 1 fault (latched), 2 disable voltage, 3 quick stop, 0
  none (the EMCY is still sent for 1..3). Leaving NMT OPERATIONAL while enabled is handled
  the same way (the host stopped the node under a running axis).
- **Faults**: FAULT REACTION ACTIVE, then FAULT (latched until a fault reset); 0x603F and
  0x1001 hold the code and the error register; EMCY (code, register, 5 vendor bytes) on the
  fault, EMCY "error reset" (0x0000) when a fault reset succeeds.

Time (``now_s``) is the firmware node's monotonic time; nothing here sleeps or sends: frames
go to the :class:`~firmware_sim.cia402.network.LoopNetwork`'s outbox.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import canopen
from canopen.sdo.exceptions import SdoAbortedError

from rtloop.firmware_sim.cia402.network import LoopNetwork
from rtloop.firmware_sim.cia402.power import PowerStateMachine
from rtloop.firmware_sim.device import Frame
from rtloop.hal.wire import cia402 as w

_NMT_RESET_NODE, _NMT_RESET_COMM = 0x81, 0x82
_ABORT_NOT_MAPPABLE = 0x06040041
_ABORT_PDO_LENGTH = 0x06040042
_ABORT_VALUE_RANGE = 0x06090030
_ABORT_DEVICE_STATE = 0x08000022
_RANGES = {w.ABORT_CONNECTION: (0, 3), w.QUICK_STOP_OPTION: (0, 8),
           w.FAULT_REACTION_OPTION: (0, 2), w.MODES_OF_OPERATION: (0, w.MODE_CST)}


@dataclass(frozen=True)
class AxisSettings:
    """Watchdog settings of a drive that are not objects of its dictionary.

    sync_loss_periods: SYNC watchdog in communication cycle periods (0x1006).
    floor_s: the shortest SYNC watchdog, s (lockstep hosts on slow machines are late).
    """

    sync_loss_periods: int = 10
    floor_s: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.sync_loss_periods, bool) or not isinstance(
                self.sync_loss_periods, int) or self.sync_loss_periods < 1:
            raise ValueError(f"sync_loss_periods = {self.sync_loss_periods!r}: expected an "
                             "int >= 1 (communication cycle periods)")
        if not 0.0 <= self.floor_s <= 60.0:
            raise ValueError(f"floor_s = {self.floor_s!r}: expected 0..60 s")


@dataclass
class _Pdo:
    cob_id: int
    transmission: int
    entries: tuple[tuple[int, int, int], ...]     # (index, subindex, bytes)
    event_ms: int = 0


class Axis:
    """One drive on ``network`` with node ID ``node_id`` (see the module docstring)."""

    def __init__(self, network: LoopNetwork, node_id: int, eds: str | Path,
                 settings: AxisSettings = AxisSettings(), now_s: float = 0.0) -> None:
        self.id = w.check_node_id(node_id)
        self.settings = settings
        self.node = canopen.LocalNode(node_id, canopen.import_od(str(eds), node_id))
        self.network = network
        network.add_node(self.node)
        network.subscribe(w.NMT_ID, self._on_nmt)
        self.node.add_read_callback(self._on_read)  # type: ignore[no-untyped-call]  # canopen
        self.node.add_write_callback(self._on_write)  # type: ignore[no-untyped-call]
        self.power = PowerStateMachine()
        self.position_inc = 0
        self.velocity_inc_s = 0
        self.torque_permille = 0
        self.error_code = 0
        self.error_register = 0
        self.counts = {"syncs": 0, "rpdos": 0, "tpdos": 0, "emcy": 0, "sync_losses": 0,
                       "heartbeat_losses": 0, "bad_pdos": 0}
        self.events: list[tuple[float, str]] = []
        self._pending: dict[int, bytes] = {}        # synchronous RPDOs awaiting SYNC
        self._rpdos: dict[int, _Pdo] | None = None
        self.config_version = 0                     # advances with every PDO/SYNC change
        self._tpdos: list[_Pdo] | None = None
        self._sync_count = 0
        self._event_sent: dict[int, tuple[bytes, float]] = {}
        self._armed = False
        self._last_sync_s = self._last_heartbeat_s = now_s
        self._was_operational = False
        self.now_s = now_s
        self.boot(now_s)

    # --- NMT -------------------------------------------------------------------------------
    def boot(self, now_s: float, communication_only: bool = False) -> None:
        """Reset (power-on, NMT reset node / communication): boot-up, PRE-OPERATIONAL."""
        store = self.node.data_store
        for index in [i for i in store if i < 0x2000 or not communication_only]:
            del store[index]
        self._invalidate()
        self._pending.clear()
        if not communication_only or self.power.torque_enabled:
            self.power.reset()
        self.power.quick_stop_option = self._value(w.QUICK_STOP_OPTION)
        self.error_code = self.error_register = 0
        self._was_operational = False
        self.node.nmt.send_command(_NMT_RESET_NODE)      # state INITIALISING: boot-up frame
        self.node.nmt.send_command(0x80)                 # PRE-OPERATIONAL, heartbeat 0x1017
        self._event(now_s, "boot-up")

    def _on_nmt(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if len(data) < 2 or data[1] not in (0, self.id):
            return
        if data[0] in (_NMT_RESET_NODE, _NMT_RESET_COMM):
            self.boot(self.now_s, communication_only=data[0] == _NMT_RESET_COMM)

    @property
    def operational(self) -> bool:
        return bool(self.node.nmt.state == "OPERATIONAL")

    # --- object access ----------------------------------------------------------------------
    def cycle_period_us(self) -> int:
        """The communication cycle period 0x1006 the host wrote, us (0: not set)."""
        return self._value(w.CYCLE_PERIOD)

    def _value(self, index: int, subindex: int = 0) -> int:
        obj = self.node.object_dictionary[index]
        if not isinstance(obj, canopen.objectdictionary.ODVariable):
            obj = obj[subindex]
        value = obj.decode_raw(self.node.get_data(index, subindex))
        if not isinstance(value, int):
            raise TypeError(f"object 0x{index:04X}:{subindex} is {type(value).__name__}, "
                            "expected an integer object in the EDS")
        return value

    def _on_read(self, index: int, subindex: int, od: object) -> int | None:
        live = {w.STATUSWORD: self.power.statusword(), w.POSITION_ACTUAL: self.position_inc,
                w.VELOCITY_ACTUAL: self.velocity_inc_s, w.TORQUE_ACTUAL: self.torque_permille,
                w.ERROR_CODE: self.error_code, w.ERROR_REGISTER: self.error_register}
        if subindex == 0 and index in live:
            return live[index]
        if index == w.MODES_DISPLAY:
            return self._value(w.MODES_OF_OPERATION)
        return None

    def _on_write(self, index: int, subindex: int, od: object, data: bytes) -> None:
        if index in _RANGES:
            lo, hi = _RANGES[index]
            value = int.from_bytes(data, "little", signed=True)
            if not lo <= value <= hi or (index == w.MODES_OF_OPERATION
                                         and value not in (0, w.MODE_CST)):
                raise SdoAbortedError(_ABORT_VALUE_RANGE)
            if index == w.QUICK_STOP_OPTION:
                self.power.quick_stop_option = value
        elif index == w.CONTROLWORD:
            self._controlword(int.from_bytes(data, "little"))
        elif w.RPDO_COMM <= index < 0x1C00 or index in (w.COB_ID_SYNC, w.CONSUMER_HEARTBEAT):
            if index >= w.RPDO_MAP and (index & 0x1FF) < 4 and index & 0x200 and subindex == 0:
                self._check_mapping(index, data[0])
            self._invalidate()

    def _controlword(self, cw: int) -> None:
        before = self.power.state
        self.power.controlword(cw)
        after = self.power.state
        if before is w.State.FAULT and after is not w.State.FAULT:
            self.error_code = self.error_register = 0
            self.node.emcy.reset()
            self.counts["emcy"] += 1
            self._event(self.now_s, "fault reset")
        if after is not before:
            self._event(self.now_s, f"{before.name} -> {after.name}")

    def _check_mapping(self, map_index: int, count: int) -> None:
        comm = self._value(map_index - 0x200, 1)
        if count and not comm & w.PDO_INVALID:
            raise SdoAbortedError(_ABORT_DEVICE_STATE)   # CiA 301: disable the PDO first
        bits = 0
        for sub in range(1, count + 1):
            if sub > 8:
                raise SdoAbortedError(_ABORT_PDO_LENGTH)
            entry = self._value(map_index, sub)
            index, subindex, length = entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
            try:
                obj = self.node.object_dictionary[index]
                if not isinstance(obj, canopen.objectdictionary.ODVariable):
                    obj = obj[subindex]
            except KeyError:
                raise SdoAbortedError(_ABORT_NOT_MAPPABLE) from None
            if not obj.pdo_mappable or length != len(obj):
                raise SdoAbortedError(_ABORT_NOT_MAPPABLE)
            bits += length
        if bits > 64:
            raise SdoAbortedError(_ABORT_PDO_LENGTH)

    # --- PDO configuration --------------------------------------------------------------------
    def _invalidate(self) -> None:
        self.config_version += 1
        self._rpdos = None
        self._tpdos = None

    def _read_pdo(self, comm: int, mapping: int) -> _Pdo | None:
        cob = self._value(comm, 1)
        if cob & w.PDO_INVALID:
            return None
        entries = []
        for sub in range(1, self._value(mapping, 0) + 1):
            e = self._value(mapping, sub)
            entries.append((e >> 16, (e >> 8) & 0xFF, (e & 0xFF) // 8))
        event_ms = 0
        record = self.node.object_dictionary[comm]
        if isinstance(record, canopen.objectdictionary.ODRecord) and 5 in record:
            event_ms = self._value(comm, 5)
        return _Pdo(cob & 0x7FF, self._value(comm, 2), tuple(entries), event_ms)

    def rpdos(self) -> dict[int, _Pdo]:
        if self._rpdos is None:
            found = (self._read_pdo(w.RPDO_COMM + n, w.RPDO_MAP + n) for n in range(4))
            self._rpdos = {p.cob_id: p for p in found if p is not None}
        return self._rpdos

    def tpdos(self) -> list[_Pdo]:
        if self._tpdos is None:
            found = (self._read_pdo(w.TPDO_COMM + n, w.TPDO_MAP + n) for n in range(4))
            self._tpdos = [p for p in found if p is not None]
        return self._tpdos

    def sync_cob_id(self) -> int:
        return self._value(w.COB_ID_SYNC) & 0x7FF

    def rx_ids(self) -> set[int]:
        """The COB-IDs this drive takes: its SDO requests, RPDOs, and the consumed heartbeat."""
        ids = {w.SDO_RX_BASE + self.id, *self.rpdos()}
        host = (self._value(w.CONSUMER_HEARTBEAT, 1) >> 16) & 0x7F
        if host:
            ids.add(w.HEARTBEAT_BASE + host)
        return ids

    # --- frames in ----------------------------------------------------------------------------
    def take_pdo(self, can_id: int, data: bytes, now_s: float) -> bool:
        """An RPDO of this drive: latched (synchronous) or written at once; False if not ours."""
        pdo = self.rpdos().get(can_id)
        if pdo is None:
            return False
        self.now_s = now_s
        if not self.operational:
            return True
        size = sum(n for _, _, n in pdo.entries)
        if len(data) < size:                     # CiA 301: not processed due to length error
            self.counts["bad_pdos"] += 1
            return True
        self.counts["rpdos"] += 1
        if pdo.transmission <= 240:
            self._pending[can_id] = bytes(data)
        else:
            self._write_pdo(pdo, bytes(data))
        return True

    def heard_heartbeat(self, node_id: int, now_s: float) -> None:
        """A heartbeat from ``node_id`` (the consumer watches the one in 0x1016 sub 1)."""
        if node_id == (self._value(w.CONSUMER_HEARTBEAT, 1) >> 16) & 0x7F:
            self._last_heartbeat_s = now_s

    def _write_pdo(self, pdo: _Pdo, data: bytes) -> None:
        offset = 0
        for index, subindex, size in pdo.entries:
            self.node.set_data(index, subindex, data[offset:offset + size])
            offset += size

    def on_sync(self, now_s: float) -> None:
        """SYNC: actuate the latched synchronous RPDOs; the watchdog sees a SYNC."""
        self.now_s = now_s
        self._last_sync_s = now_s
        if not self.operational:
            return
        self.counts["syncs"] += 1
        self._sync_count += 1
        pending, self._pending = self._pending, {}
        rpdos = self.rpdos()
        for cob_id, data in pending.items():
            if cob_id in rpdos:
                self._write_pdo(rpdos[cob_id], data)

    # --- frames out ---------------------------------------------------------------------------
    def _pack(self, pdo: _Pdo) -> bytes:
        return b"".join(self.node.get_data(i, s) for i, s, _ in pdo.entries)

    def sync_tpdos(self) -> list[Frame]:
        """The synchronous TPDOs due at the last SYNC (call after the SYNC's plant period)."""
        if not self.operational:
            return []
        out = [(p.cob_id, self._pack(p)) for p in self.tpdos()
               if 1 <= p.transmission <= 240 and self._sync_count % p.transmission == 0
               or p.transmission == 0]
        self.counts["tpdos"] += len(out)
        return out

    def event_tpdos(self, now_s: float) -> list[Frame]:
        """Event-driven TPDOs (254/255) whose data changed or whose event timer ran out."""
        out: list[Frame] = []
        if not self.operational:
            self._event_sent.clear()
            return out
        for p in self.tpdos():
            if p.transmission < 254:
                continue
            data = self._pack(p)
            last = self._event_sent.get(p.cob_id)
            if last is None or last[0] != data or (
                    p.event_ms and now_s - last[1] >= p.event_ms * 1e-3):
                self._event_sent[p.cob_id] = (data, now_s)
                out.append((p.cob_id, data))
        self.counts["tpdos"] += len(out)
        return out

    # --- timers and faults --------------------------------------------------------------------
    def housekeeping(self, now_s: float) -> None:
        """Watchdogs (armed in OPERATION ENABLED only) and the NMT-state check."""
        self.now_s = now_s
        operational = self.operational
        if self._was_operational and not operational and self.power.torque_enabled:
            self.connection_lost(w.EMCY_COMMUNICATION, b"NMT", now_s)
        self._was_operational = operational
        if not self.power.torque_enabled:
            self._armed = False
            return
        if not self._armed:
            self._armed = True
            self._last_sync_s = self._last_heartbeat_s = now_s
            return
        period_us = self.cycle_period_us()
        if period_us:
            limit = max(self.settings.sync_loss_periods * period_us * 1e-6,
                        self.settings.floor_s)
            if now_s - self._last_sync_s > limit:
                self.counts["sync_losses"] += 1
                self.connection_lost(w.EMCY_COMMUNICATION, b"SYNC", now_s)
                return
        consumer = self._value(w.CONSUMER_HEARTBEAT, 1)
        host, time_ms = (consumer >> 16) & 0x7F, consumer & 0xFFFF
        if host and time_ms and now_s - self._last_heartbeat_s > time_ms * 1e-3:
            self.counts["heartbeat_losses"] += 1
            self.connection_lost(w.EMCY_HEARTBEAT, bytes([host]), now_s)

    def connection_lost(self, code: int, detail: bytes, now_s: float) -> None:
        """The host is gone (SYNC, heartbeat, NMT): the reaction of 0x6007."""
        option = self._value(w.ABORT_CONNECTION)
        self._event(now_s, f"connection lost ({w.describe_emcy(code)}), 0x6007 = {option}")
        if option == w.ABORT_FAULT:
            self.fault(code, detail, now_s)
            return
        if option != w.ABORT_NO_ACTION:
            self._emcy(code, detail)
        if option == w.ABORT_DISABLE_VOLTAGE:
            self._controlword(int(w.Command.DISABLE_VOLTAGE))
        elif option == w.ABORT_QUICK_STOP:
            self._controlword(int(w.Command.QUICK_STOP))

    def fault(self, code: int, detail: bytes, now_s: float) -> None:
        """Latch a fault with EMCY ``code`` (the drive stops producing torque at once)."""
        self.now_s = now_s
        if self.power.state in (w.State.FAULT, w.State.FAULT_REACTION_ACTIVE):
            return
        self.power.fault()
        self.error_code = code
        self.error_register = w.error_register_of(code)
        self._emcy(code, detail)
        self._event(now_s, f"FAULT 0x{code:04X} {w.describe_emcy(code)}")

    def _emcy(self, code: int, detail: bytes) -> None:
        self.node.emcy.send(code, w.error_register_of(code), detail[:5].ljust(5, b"\0"))
        self.counts["emcy"] += 1

    def _event(self, now_s: float, what: str) -> None:
        self.events.append((now_s, f"node {self.id}: {what}"))

    # --- values for the TPDOs -------------------------------------------------------------------
    def rated_torque_mnm(self) -> int:
        return self._value(w.RATED_TORQUE)

    def target_torque_nm(self) -> float:
        """The torque the drive produces now: the target within 0x6072, 0 unless enabled."""
        if not self.power.torque_enabled or self._value(w.MODES_OF_OPERATION) != w.MODE_CST:
            self.power.torque_limited = False
            self.torque_permille = 0
            return 0.0
        target = self._value(w.TARGET_TORQUE)
        limit = self._value(w.MAX_TORQUE)
        permille = max(-limit, min(limit, target))
        self.power.torque_limited = permille != target
        self.torque_permille = permille
        return w.permille_to_torque(permille, self.rated_torque_mnm())

    def rad_per_increment(self) -> float:
        return w.rad_per_increment(self._value(w.ENCODER_RESOLUTION, 1),
                                   self._value(w.ENCODER_RESOLUTION, 2))

    def sample(self, position_rad: float, velocity_rad_s: float) -> None:
        """Set the actual values the next TPDO or SDO read reports."""
        step = self.rad_per_increment()
        self.position_inc = w.to_increments(position_rad, step)
        self.velocity_inc_s = w.to_increments(velocity_rad_s, step)


def decode_emcy(data: bytes) -> tuple[int, int, bytes]:
    """(error code, error register, vendor bytes) of an EMCY frame's data."""
    code, register = struct.unpack_from("<HB", data.ljust(3, b"\0"))
    return code, register, bytes(data[3:8])
