"""Numbers on the command line: argparse types that refuse what is not a number in range.

``float("nan")`` and ``float("inf")`` are floats, so ``type=float`` lets them through: issue 12
found ``--duration nan`` running for ever and ``--period 0`` meaning 1 ms. Every numeric option
of every command uses one of these instead (``tests/tools/test_numeric_options.py`` checks that
none is left with a bare ``float`` or ``int`` and fuzzes them all). A refused value is argparse's
usage error: exit code 2 and one line, ``rtloop run: error: argument --period: 'nan' is not a
number: expected S > 0 (s)``.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NoReturn


@dataclass(frozen=True)
class Number:
    """A float (or int) option: finite, in [min_value, max_value], ends exclusive on request.

    ``metavar`` and ``unit`` only shape the message: "expected S > 0 (s)".
    """

    metavar: str
    unit: str
    min_value: float | None = None
    max_value: float | None = None
    exclude_min: bool = False
    integer: bool = False

    def __call__(self, text: str) -> float:
        try:
            value: float = int(text, 0) if self.integer else float(text)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"{text!r} is not {self._kind()}: expected "
                                             f"{self.expected()}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not a finite number: expected "
                                             f"{self.expected()}")
        if not self._in_range(value):
            raise argparse.ArgumentTypeError(f"{text!r} is out of range: expected "
                                             f"{self.expected()}")
        return value

    def _kind(self) -> str:
        return "an integer" if self.integer else "a number"

    def _in_range(self, value: float) -> bool:
        lo, hi = self.min_value, self.max_value
        if lo is not None and (value < lo or (self.exclude_min and value == lo)):
            return False
        return hi is None or value <= hi

    def expected(self) -> str:
        """The range as text, e.g. ``0 < S <= 1 (s)``."""
        m, lo, hi = self.metavar, self.min_value, self.max_value
        op = "<" if self.exclude_min else "<="
        if lo is not None and hi is not None:
            text = f"{lo:g} {op} {m} <= {hi:g}"
        elif lo is not None:
            text = f"{m} {'>' if self.exclude_min else '>='} {lo:g}"
        elif hi is not None:
            text = f"{m} <= {hi:g}"
        else:
            text = f"a finite {m}"
        kind = "an integer, " if self.integer else ""
        return f"{kind}{text} ({self.unit})" if self.unit else f"{kind}{text}"


def positive(metavar: str, unit: str, max_value: float | None = None) -> Number:
    """A finite number > 0 (a period, a length, a rate)."""
    return Number(metavar, unit, 0.0, max_value, exclude_min=True)


def non_negative(metavar: str, unit: str, max_value: float | None = None) -> Number:
    """A finite number >= 0 (a duration where 0 means "no limit", a seed, a delay)."""
    return Number(metavar, unit, 0.0, max_value)


def integer(metavar: str, what: str, min_value: int = 0, max_value: int | None = None
            ) -> Number:
    """An integer in [min_value, max_value] (decimal, or 0x.. hex)."""
    return Number(metavar, what, min_value, max_value, integer=True)


def vector(length: int, element: Number) -> Callable[[str], tuple[float, ...]]:
    """``length`` comma-separated numbers, each checked by ``element``."""

    def parse(text: str) -> tuple[float, ...]:
        parts = text.split(",")
        if len(parts) != length:
            raise argparse.ArgumentTypeError(
                f"{text!r}: expected {length} comma-separated numbers, each "
                f"{element.expected()}")
        values = []
        for i, part in enumerate(parts):
            try:
                values.append(element(part.strip()))
            except argparse.ArgumentTypeError as exc:
                raise argparse.ArgumentTypeError(f"{text!r}: element {i}: {exc}") from None
        return tuple(values)

    parse.__name__ = f"vector{length}"
    return parse


def numbers(element: Number) -> Callable[[str], tuple[float, ...]]:
    """One or more comma-separated numbers, each checked by ``element``."""

    def parse(text: str) -> tuple[float, ...]:
        parts = [p.strip() for p in text.split(",")]
        if not text.strip() or "" in parts:
            raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated numbers, "
                                             f"each {element.expected()}")
        out = []
        for i, part in enumerate(parts):
            try:
                out.append(element(part))
            except argparse.ArgumentTypeError as exc:
                raise argparse.ArgumentTypeError(f"{text!r}: element {i}: {exc}") from None
        return tuple(out)

    parse.__name__ = "numbers"
    return parse


class OneLineParser(argparse.ArgumentParser):
    """An argparse parser whose usage errors are one line on stderr, then exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")
