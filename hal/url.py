"""Backend URLs: ``SCHEME://TARGET[?KEY=VALUE[&KEY=VALUE...]]``, parsed before any I/O.

Registered schemes (each backend module states its own grammar in its header):

    sim://MODEL?...                 hal.sim        the simulated plant, in-process
    socketcan://CHANNEL?...         hal.can_backend  Linux SocketCAN (vcan0, can0)
    virtual://NAME?...              hal.can_backend  python-can's in-process virtual bus
    slcan://PORT?bitrate=...        hal.can_backend  serial-line CAN adapter (slcan:///dev/ttyACM0)

Backends are registered as lazily imported ``"module:Class"`` strings, so a hardware library
(python-can) is imported only when its scheme is chosen. A backend class provides
``parse_url(ParsedUrl) -> settings`` (a frozen dataclass, validated, no I/O) and a constructor
``cls(settings, clock, config)``; ``open_backend`` does both and returns the backend
UNCONFIGURED.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass
from typing import Any
from urllib.parse import parse_qsl, urlsplit

from rtloop.hal.backend import Backend
from rtloop.hal.clock import Clock, PacedClock
from rtloop.hal.errors import HalConfigError

BACKENDS: dict[str, str] = {
    "sim": "rtloop.hal.sim:SimBackend",
    "socketcan": "rtloop.hal.can_backend:CanBackend",
    "virtual": "rtloop.hal.can_backend:CanBackend",
    "slcan": "rtloop.hal.can_backend:CanBackend",
}

GENERIC_GRAMMAR = ("SCHEME://TARGET[?KEY=VALUE[&KEY=VALUE...]] with SCHEME one of "
                   + ", ".join(sorted(BACKENDS))
                   + " (e.g. sim://tomei3?payload_kg=0&seed=1, socketcan://vcan0)")


@dataclass(frozen=True)
class ParsedUrl:
    """A URL split into scheme, target (host part and path) and options (in order)."""

    raw: str
    scheme: str
    target: str
    options: tuple[tuple[str, str], ...]


def split_url(url: str) -> ParsedUrl:
    """Split ``url``; raise HalConfigError if it does not follow the generic grammar."""
    if not isinstance(url, str) or "://" not in url:
        raise HalConfigError(f"backend URL {url!r} is malformed: expected {GENERIC_GRAMMAR}")
    parts = urlsplit(url)
    scheme = parts.scheme.lower()
    if scheme not in BACKENDS:
        raise HalConfigError(f"backend URL {url!r}: unknown scheme {scheme!r}; expected "
                             f"{GENERIC_GRAMMAR}")
    if parts.fragment:
        raise HalConfigError(f"backend URL {url!r}: '#' is not allowed; expected "
                             f"{GENERIC_GRAMMAR}")
    try:
        pairs = parse_qsl(parts.query, keep_blank_values=True, strict_parsing=bool(parts.query))
    except ValueError as exc:
        raise HalConfigError(f"backend URL {url!r}: bad option list {parts.query!r} ({exc}); "
                             f"expected {GENERIC_GRAMMAR}") from exc
    seen: set[str] = set()
    for key, _ in pairs:
        if key in seen:
            raise HalConfigError(f"backend URL {url!r}: option {key!r} is given twice; "
                                 f"expected {GENERIC_GRAMMAR}")
        seen.add(key)
    return ParsedUrl(url, scheme, parts.netloc + parts.path, tuple(pairs))


class Options:
    """Typed access to a URL's options; ``finish()`` rejects the ones never asked for."""

    def __init__(self, parsed: ParsedUrl, grammar: str) -> None:
        self.parsed = parsed
        self.grammar = grammar
        self._values = dict(parsed.options)
        self._used: set[str] = set()

    def error(self, message: str) -> HalConfigError:
        return HalConfigError(f"backend URL {self.parsed.raw!r}: {message}; grammar: "
                              f"{self.grammar}")

    def _get(self, key: str) -> str | None:
        self._used.add(key)
        return self._values.get(key)

    def has(self, key: str) -> bool:
        return key in self._values

    def number(self, key: str, default: float | None, lo: float, hi: float,
               unit: str) -> float | None:
        text = self._get(key)
        if text is None:
            return default
        try:
            value = float(text)
        except ValueError:
            raise self.error(f"{key}={text!r} is not a number ({unit})") from None
        if not (math.isfinite(value) and lo <= value <= hi):
            raise self.error(f"{key}={text!r} is out of range: expected {lo:g} <= {key} <= "
                             f"{hi:g} ({unit})")
        return value

    def integer(self, key: str, default: int, lo: int, hi: int, what: str) -> int:
        text = self._get(key)
        if text is None:
            return default
        try:
            value = int(text)
        except ValueError:
            raise self.error(f"{key}={text!r} is not an integer ({what})") from None
        if not lo <= value <= hi:
            raise self.error(f"{key}={text!r} is out of range: expected {lo} <= {key} <= "
                             f"{hi} ({what})")
        return value

    def vector(self, key: str, length: int, unit: str) -> tuple[float, ...] | None:
        text = self._get(key)
        if text is None:
            return None
        try:
            values = tuple(float(x) for x in text.split(","))
        except ValueError:
            raise self.error(f"{key}={text!r}: expected {length} comma-separated numbers "
                             f"({unit})") from None
        if len(values) != length or not all(math.isfinite(v) for v in values):
            raise self.error(f"{key}={text!r}: expected {length} finite comma-separated "
                             f"numbers ({unit})")
        return values

    def finish(self) -> None:
        unknown = [k for k in self._values if k not in self._used]
        if unknown:
            raise self.error(f"unknown option(s) {unknown}; valid options: "
                             f"{sorted(self._used)}")


def backend_class(scheme: str) -> type[Backend]:
    """Import the backend registered for ``scheme``."""
    module_name, _, class_name = BACKENDS[scheme].partition(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name != module_name:
            raise
        raise HalConfigError(f"scheme {scheme}:// is registered but its backend "
                             f"{module_name} is not installed in this build") from exc
    cls: type[Backend] = getattr(module, class_name)
    return cls


def parse_url(url: str) -> tuple[type[Backend], Any]:
    """The backend class and its validated settings for ``url``; does no I/O."""
    parsed = split_url(url)
    cls = backend_class(parsed.scheme)
    return cls, cls.parse_url(parsed)  # type: ignore[attr-defined]


def open_backend(url: str, clock: Clock | None = None, config: Any = None) -> Backend:
    """Build the backend for ``url`` (UNCONFIGURED; call ``configure()`` or use ``with``).

    clock: the time base for stamps (and, for ``sim://``, for the plant); default paced.
    config: the project's ``control.config.Config`` for backends that need robot data.
    """
    cls, settings = parse_url(url)
    return cls(settings, clock or PacedClock(), config)  # type: ignore[call-arg]
