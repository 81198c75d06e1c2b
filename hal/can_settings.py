"""Settings of the CAN backend: the URL grammar of ``socketcan://``, ``virtual://``, ``slcan://``.

Grammar::

    socketcan://CHANNEL[?OPTIONS]      Linux SocketCAN interface (can0, vcan0); the bitrate
                                       is the interface's (``ip link set can0 type can
                                       bitrate 1000000``), not an option
    virtual://NAME[?OPTIONS]           python-can's in-process virtual bus called NAME
    slcan://PORT[?bitrate=BPS&OPTIONS] serial-line CAN adapter or pty (slcan:///dev/ttyACM0)

    OPTIONS (each at most once; & between them):
      cycle_deadline_ms   how long read() waits for the three joint states after it starts,
                          ms, 0.01..5000 (default 0.3 with a paced clock, 500 with a stepped
                          one: lockstep devices answer each command in wall-clock time)
      counts_per_rev      encoder counts per revolution of the drive, 1..8388608 (default
                          1048576 = 2^20, the wire protocol's)
      max_delta_counter   largest alive-counter step accepted as fresh (frames lost in
                          between are counted), 1..14 (default 3)
      heartbeat_ms        configure() waits this long for the drive's heartbeat and fails
                          without one, ms, 0 = do not wait (default 0)
      log                 record every frame sent and received to this candump .log file
      receive_own         0|1: also receive our own frames (python-can
                          receive_own_messages; they are logged, not interpreted) (default 0)
      bitrate             slcan only: CAN bitrate, bit/s, one of 10000 20000 50000 83300
                          100000 125000 250000 500000 750000 1000000 (default 1000000)
      tty_baudrate        slcan only: serial baud rate of a UART adapter; 0 = the port is not a
                          UART (a USB CDC adapter, a pty: they ignore the rate) (default
                          115200, fine for ptys and /dev/ttyACM*; a UART must carry the loop:
                          check_slcan_line_rate)
      open_delay_s        slcan only: wait after opening the port, s, 0..10 (default 0;
                          boards that reset when the port opens need about 2)

Example: ``slcan:///dev/pts/4?bitrate=1000000&log=out/run.log``.

Parsing does no I/O (not even ``import can``); errors name the option, its value, what is
expected, and restate this grammar.

Serial line rate: a UART adapter (``/dev/ttyUSB*``, ``/dev/ttyS*``, ``/dev/ttyAMA*``) moves
each frame as an SLCAN line, ``t`` + 3 id + 1 dlc + 2 x dlc hex digits + ``\r``, 10 bits per
character. At 1 kHz the arm's TORQUE_CMD alone is 220 kbit/s to the adapter and its three
JOINTn_STATE 600 kbit/s back, so 115200 baud cannot carry the loop:
:func:`check_slcan_line_rate` refuses such a port before any I/O, naming the rate it needs.
Ptys (``/dev/pts/*``) and USB CDC adapters (``/dev/ttyACM*``) ignore the baud rate and are
never refused; for any other port that is not a UART, say so with ``tty_baudrate=0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from rtloop.hal.url_options import Options, ParsedUrl
from rtloop.hal.wire import ENCODER_COUNTS_PER_REV

GRAMMAR = ("socketcan://CHANNEL | virtual://NAME | slcan://PORT, then ?OPTION=VALUE&...: "
           "cycle_deadline_ms=MS (0.01..5000), counts_per_rev=N (1..8388608), "
           "max_delta_counter=N (1..14), heartbeat_ms=MS (0 = no wait), log=PATH.log, "
           "receive_own=0|1; slcan only: bitrate=BPS, tty_baudrate=BAUD, open_delay_s=S "
           "(e.g. slcan:///dev/ttyACM0?bitrate=1000000&log=out/run.log)")
SCHEMES = ("socketcan", "virtual", "slcan")
SLCAN_BITRATES = (10000, 20000, 50000, 83300, 100000, 125000, 250000, 500000, 750000, 1000000)
DEFAULT_BITRATE = 1_000_000
PACED_DEADLINE_S = 0.3e-3
STEPPED_DEADLINE_S = 0.5


@dataclass(frozen=True)
class CanSettings:
    """Validated CAN backend options; ``cycle_deadline_s`` None means "by the clock"."""

    scheme: str
    channel: str
    cycle_deadline_s: float | None = None
    counts_per_rev: int = ENCODER_COUNTS_PER_REV
    max_delta_counter: int = 3
    heartbeat_s: float = 0.0
    log_path: Path | None = None
    receive_own: bool = False
    bitrate: int = DEFAULT_BITRATE
    tty_baudrate: int = 115200
    open_delay_s: float = 0.0

    @property
    def description(self) -> str:
        return f"{self.scheme}://{self.channel}"

    def deadline_s(self, paced: bool) -> float:
        """The per-cycle receive deadline for a paced or a stepped clock."""
        if self.cycle_deadline_s is not None:
            return self.cycle_deadline_s
        return PACED_DEADLINE_S if paced else STEPPED_DEADLINE_S


def parse_can_url(parsed: ParsedUrl) -> CanSettings:
    """CanSettings from a split URL; HalConfigError (a ValueError) on any bad option."""
    o = Options(parsed, GRAMMAR)
    if parsed.scheme not in SCHEMES:
        raise o.error(f"scheme {parsed.scheme!r} is not a CAN scheme ({', '.join(SCHEMES)})")
    channel = parsed.target
    if not channel:
        what = {"socketcan": "an interface name (vcan0)", "virtual": "a bus name",
                "slcan": "a serial port (slcan:///dev/ttyACM0)"}[parsed.scheme]
        raise o.error(f"no channel: {parsed.scheme}:// needs {what}")
    profile = o.text("profile")
    if profile not in (None, "rtloop"):  # cia402 has its own entry in the registry
        raise o.error(f"profile={profile!r}: this is the rtloop profile's grammar (profile=rtloop,"
                      " the default; profile=cia402 selects the CiA 402 backend)")
    deadline_ms = o.number("cycle_deadline_ms", None, 0.01, 5000.0, "ms")
    heartbeat_ms = o.number("heartbeat_ms", 0.0, 0.0, 60_000.0, "ms, 0 = do not wait") or 0.0
    log = o.text("log")
    log_path = None
    if log is not None:
        if not log.endswith(".log") or log == ".log":
            raise o.error(f"log={log!r}: expected a file name ending in .log (candump format)")
        log_path = Path(log)
    slcan = parsed.scheme == "slcan"
    for key in ("bitrate", "tty_baudrate", "open_delay_s"):
        if o.has(key) and not slcan:
            hint = (" (set a SocketCAN bitrate with ip link)" if parsed.scheme == "socketcan"
                    and key == "bitrate" else "")
            raise o.error(f"{key} is an slcan:// option, not a {parsed.scheme}:// one{hint}")
    bitrate = o.integer("bitrate", DEFAULT_BITRATE, 1, 10**7, "bit/s")
    if bitrate not in SLCAN_BITRATES:
        raise o.error(f"bitrate={bitrate}: an SLCAN adapter supports "
                      f"{', '.join(map(str, SLCAN_BITRATES))} bit/s")
    s = CanSettings(
        scheme=parsed.scheme,
        channel=channel,
        cycle_deadline_s=None if deadline_ms is None else deadline_ms * 1e-3,
        counts_per_rev=o.integer("counts_per_rev", ENCODER_COUNTS_PER_REV, 1, 1 << 23,
                                 "encoder counts per revolution"),
        max_delta_counter=o.integer("max_delta_counter", 3, 1, 14,
                                    "alive-counter step accepted as fresh"),
        heartbeat_s=heartbeat_ms * 1e-3,
        log_path=log_path,
        receive_own=bool(o.integer("receive_own", 0, 0, 1, "0 or 1")),
        bitrate=bitrate,
        tty_baudrate=_tty_baudrate(o),
        open_delay_s=o.number("open_delay_s", 0.0, 0.0, 10.0, "s") or 0.0,
    )
    o.finish()
    return s


def _tty_baudrate(o: Options) -> int:
    baud = o.integer("tty_baudrate", 115200, 0, 10**8, "baud, 0 = not a UART")
    if 0 < baud < 50:
        raise o.error(f"tty_baudrate={baud}: expected 0 (not a UART: USB CDC, pty) or a UART "
                      "rate of 50 baud or more")
    return baud


#: serial ports that ignore the baud rate: pseudo-terminals and USB CDC ACM adapters
#: (CANable-class slcan firmware); a USB-to-UART bridge (/dev/ttyUSB*) is a real UART
BAUD_IGNORED_PREFIXES = ("/dev/pts/", "/dev/ttyACM", "/dev/tty.usbmodem", "/dev/cu.usbmodem")
#: UART rates offered in the error (the usual termios ones)
UART_RATES = (230400, 460800, 500000, 576000, 921600, 1000000, 1500000, 2000000, 3000000)
#: bits on a UART per SLCAN character: start + 8 data + stop
BITS_PER_CHAR = 10
#: characters an adapter answers per transmitted frame ("z" + CR on success)
ACK_CHARS = 2


def slcan_line_chars(dlc: int) -> int:
    """Characters of one SLCAN data-frame line: t + 3 id + 1 dlc + 2 per byte + CR."""
    return 1 + 3 + 1 + 2 * dlc + 1


def slcan_line_bps(device: str, period_s: float) -> tuple[float, float]:
    """(host -> adapter, adapter -> host) serial bit/s of the DBC's schedule for ``device``
    (ARM_DRIVE, AGV_DRIVE), its per-cycle frames at ``period_s`` and the others at their own
    period (event frames at their minimum gap: the worst case)."""
    from rtloop.hal.wire import FRAMES
    from rtloop.hal.wire.busload import bus_config

    config = bus_config(device)
    out = back = 0.0
    for f in config.frames:
        per_s = 1.0 / period_s if f.period_ms == config.slot_ms and not f.event \
            else 1000.0 / f.period_ms
        chars = slcan_line_chars(f.length) * per_s
        if FRAMES[f.name].sender == "HOST":
            out += chars
            back += ACK_CHARS * per_s
        else:
            back += chars
    return out * BITS_PER_CHAR, back * BITS_PER_CHAR


def baud_ignored(port: str) -> bool:
    """True if ``port`` (or what its symlink points to) ignores the baud rate."""
    import os
    return any(p.startswith(BAUD_IGNORED_PREFIXES) for p in (port, os.path.realpath(port)))


def check_slcan_line_rate(settings: CanSettings, device: str, period_s: float) -> None:
    """Refuse an slcan:// UART whose ``tty_baudrate`` cannot carry ``device``'s frames at
    ``period_s`` (HalConfigError naming the rate it needs); other ports pass.

    Resolves the port's symlink (``/dev/serial/by-id/...``) to tell a UART from a pty or a
    USB CDC adapter; nothing is opened.
    """
    if settings.scheme != "slcan" or settings.tty_baudrate == 0 or baud_ignored(settings.channel):
        return
    out, back = slcan_line_bps(device, period_s)
    need = max(out, back)
    if settings.tty_baudrate >= need:
        return
    from rtloop.hal.errors import HalConfigError
    rate = next((r for r in UART_RATES if r >= need), None)
    hint = f"tty_baudrate={rate}" if rate is not None else "a longer period"
    raise HalConfigError(
        f"{settings.description}: tty_baudrate={settings.tty_baudrate} cannot carry a "
        f"{period_s * 1e3:g} ms loop over this UART: it needs {math.ceil(need)} baud "
        f"({out / 1e3:.0f} kbit/s of SLCAN lines to the adapter, {back / 1e3:.0f} kbit/s "
        f"back); use {hint} (the adapter must be set to it too), or tty_baudrate=0 if "
        "the port is not a UART (USB CDC, pty)")
