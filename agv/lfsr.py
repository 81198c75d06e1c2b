"""Maximal-length sequences from Fibonacci LFSRs, with forward and reverse stepping.

Convention (recorded in every track manifest as ``CONVENTION``):

* The sequence is ``s(0), s(1), ...``; the *window* at position ``p`` is the n-bit
  int ``W(p) = sum(s(p + i) << i for i in range(n))``: bit ``i`` holds cell ``p + i``,
  so the register is kept in physical order along the track (low bit = low cell).
* Tap notation ``taps = (n, a, b, ...)`` means the Fibonacci recurrence
  ``s(k + n) = s(k + n - n) ^ s(k + n - a) ^ s(k + n - b) ^ ...``; the tap ``n``
  (the oldest bit) must be present. Its characteristic polynomial is
  ``f(x) = x**n + sum(x**(n - t) for t in taps)``, so taps ``(10, 7)`` is
  ``x^10 + x^3 + 1``.
* The seed is the first window ``W(0)`` (nonzero); the default seed 1 starts the
  sequence with ``1`` followed by ``n - 1`` zeros.

Stepping forward, ``W(p + 1) = W(p) >> 1 | s(p + n) << (n - 1)``; stepping back, the
recurrence solved for its oldest bit (the reciprocal polynomial) gives ``s(p - 1)`` and
``W(p - 1) = (W(p) << 1 | s(p - 1)) & (2**n - 1)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt

from rtloop.agv.gf2 import (
    MAX_DEGREE,
    MIN_DEGREE,
    NotPrimitiveError,
    degree,
    format_poly,
    is_primitive,
)

CONVENTION = (
    "fibonacci; taps (n,a,b,...) mean s[k+n] = s[k] ^ s[k+n-a] ^ s[k+n-b] ^ ...; "
    "f(x) = x^n + sum x^(n-t); window W(p) = sum s[p+i] << i (bit i = cell p+i); "
    "seed = W(0)"
)

# Primitive polynomials in the tap notation above, n = 2..32 (Xilinx XAPP052 table;
# each is checked algebraically by the test suite).
PRIMITIVE_TAPS: dict[int, tuple[int, ...]] = {
    2: (2, 1), 3: (3, 2), 4: (4, 3), 5: (5, 3), 6: (6, 5), 7: (7, 6), 8: (8, 6, 5, 4),
    9: (9, 5), 10: (10, 7), 11: (11, 9), 12: (12, 6, 4, 1), 13: (13, 4, 3, 1),
    14: (14, 5, 3, 1), 15: (15, 14), 16: (16, 15, 13, 4), 17: (17, 14), 18: (18, 11),
    19: (19, 6, 2, 1), 20: (20, 17), 21: (21, 19), 22: (22, 21), 23: (23, 18),
    24: (24, 23, 22, 17), 25: (25, 22), 26: (26, 6, 2, 1), 27: (27, 5, 2, 1),
    28: (28, 25), 29: (29, 27), 30: (30, 6, 4, 1), 31: (31, 28), 32: (32, 22, 2, 1),
}

Bits = npt.NDArray[np.uint8]
# n-bit windows: uint32 words for n <= 32, uint64 above (see ``windows``)
Words = npt.NDArray[np.unsignedinteger[Any]]


def poly_from_taps(taps: Sequence[int]) -> int:
    """Characteristic polynomial (packed int) of a tap list; validates the notation."""
    if len(taps) < 2:
        raise ValueError(
            f"taps {tuple(taps)!r} must list the degree n and at least one more tap, "
            "e.g. (10, 7)"
        )
    n = max(taps)
    if not MIN_DEGREE <= n <= MAX_DEGREE:
        raise ValueError(f"taps {tuple(taps)!r}: degree {n} must be in {MIN_DEGREE}..{MAX_DEGREE}")
    if len(set(taps)) != len(taps) or min(taps) < 1:
        raise ValueError(
            f"taps {tuple(taps)!r} must be distinct integers in 1..n with n = {n} the largest"
        )
    f = 1 << n
    for t in taps:
        f |= 1 << (n - t)
    return f


def taps_from_poly(f: int) -> tuple[int, ...]:
    """Tap list (descending) of a packed characteristic polynomial."""
    n = degree(f)
    return tuple(sorted((n - e for e in range(n) if f >> e & 1), reverse=True))


def parse_taps(text: str) -> tuple[int, ...]:
    """Parse ``"20,17"`` into ``(20, 17)``; raises ValueError naming the text."""
    try:
        taps = tuple(int(part) for part in text.replace(" ", "").split(","))
    except ValueError:
        raise ValueError(
            f"taps {text!r} are not a comma-separated list of integers; write e.g. '20,17'"
        ) from None
    poly_from_taps(taps)
    return taps


@dataclass(frozen=True)
class Lfsr:
    """A maximal-length Fibonacci LFSR: primitive polynomial ``poly`` and seed ``W(0)``.

    Raises NotPrimitiveError (a ValueError) at construction when ``poly`` is not
    primitive, and ValueError for a seed outside ``1 .. 2**n - 1``.
    """

    poly: int
    seed: int = 1

    def __post_init__(self) -> None:
        if not is_primitive(self.poly):
            raise NotPrimitiveError(
                f"polynomial {format_poly(self.poly)} (taps {taps_from_poly(self.poly)}) is not "
                f"primitive: its sequence period is not 2^{self.n} - 1 = {self.period}; "
                f"choose one from PRIMITIVE_TAPS, e.g. taps {PRIMITIVE_TAPS[self.n]}"
            )
        if not 1 <= self.seed <= self.period:
            raise ValueError(
                f"seed {self.seed} must be a nonzero {self.n}-bit window in 1..{self.period}"
            )

    @classmethod
    def from_taps(cls, taps: Sequence[int], seed: int = 1) -> Lfsr:
        return cls(poly_from_taps(taps), seed)

    @classmethod
    def from_table(cls, n: int, seed: int = 1) -> Lfsr:
        if n not in PRIMITIVE_TAPS:
            raise ValueError(f"degree n={n} must be in {MIN_DEGREE}..{MAX_DEGREE}")
        return cls.from_taps(PRIMITIVE_TAPS[n], seed)

    @property
    def n(self) -> int:
        return degree(self.poly)

    @property
    def period(self) -> int:
        return (1 << self.n) - 1

    @property
    def taps(self) -> tuple[int, ...]:
        return taps_from_poly(self.poly)

    @property
    def mask(self) -> int:
        return (1 << self.n) - 1

    def step_forward(self, window: int) -> int:
        """``W(p) -> W(p + 1)``."""
        new = (window & self.poly & self.mask).bit_count() & 1
        return window >> 1 | new << (self.n - 1)

    def step_backward(self, window: int) -> int:
        """``W(p) -> W(p - 1)``, by the recurrence solved for its oldest bit."""
        n = self.n
        back_mask = 1 << (n - 1) | (self.poly & self.mask) >> 1
        old = (window & back_mask).bit_count() & 1
        return (window << 1 | old) & self.mask

    def sequence(self, length: int) -> Bits:
        """The first ``length`` bits ``s(0..length-1)`` as uint8, vectorised.

        Uses that ``f(x)**D = f(x**D)`` over GF(2) for D a power of two, so the sequence
        also obeys ``s(k + n*D) = XOR_e s(k + e*D)`` and whole blocks of bits are
        computed at once.
        """
        if length < 0:
            raise ValueError(f"length {length} must be >= 0")
        n = self.n
        exps = [e for e in range(n) if self.poly >> e & 1]
        gap = n - max(exps)
        s = np.empty(max(length, n), dtype=np.uint8)
        s[:n] = [(self.seed >> i) & 1 for i in range(n)]
        m, d = n, 1
        while m < length:
            while 2 * n * d <= m:
                d *= 2
            k = m - n * d
            b = min(gap * d, length - m)
            acc = s[k:k + b].copy()
            for e in exps[1:]:
                acc ^= s[k + e * d:k + e * d + b]
            s[m:m + b] = acc
            m += b
        return s[:length]

    def sequential_position(self, window: int) -> int | None:
        """Position ``p`` with ``W(p) == window``, by stepping (the test oracle).

        Sequential conversion: clock the register forward from ``window`` until it
        reaches the seed; ``p = (period - steps) % period``. O(2**n); None for 0.
        """
        if not 0 <= window <= self.mask:
            raise ValueError(f"window {window} must be an {self.n}-bit int in 0..{self.mask}")
        if window == 0:
            return None
        w, steps = window, 0
        while w != self.seed:
            w = self.step_forward(w)
            steps += 1
        return (self.period - steps) % self.period


_Word = TypeVar("_Word", np.uint32, np.uint64)


def windows(bits: npt.NDArray[np.integer], n: int) -> Words:
    """All n-bit windows ``W(p)`` of ``bits`` (physical order, bit i = cell p + i).

    Vectorised sliding accumulation by bytes: ``np.packbits`` at the 8 phases gives
    every 8-bit window, and ``ceil(n / 8)`` shifted ORs of those give the n-bit ones.
    Words are uint32 for n <= 32 (half the memory of the lookup build), uint64 above.
    """
    if n <= 32:
        return _windows(bits, n, np.uint32)
    return _windows(bits, n, np.uint64)


def _windows(bits: npt.NDArray[np.integer], n: int,
             dtype: type[_Word]) -> npt.NDArray[_Word]:
    """``windows`` with words of ``dtype``."""
    count = len(bits) - n + 1
    if count <= 0:
        return np.zeros(0, dtype=dtype)
    nbytes = (n + 7) // 8
    m = count + 8 * (nbytes - 1)  # byte-window positions needed
    padded = np.zeros(m + 16, dtype=np.uint8)
    padded[:len(bits)] = bits
    b8 = np.empty(m, dtype=np.uint8)
    for off in range(8):
        k = (m - off + 7) // 8
        b8[off::8] = np.packbits(padded[off:off + 8 * k], bitorder="little")[:k]
    w = b8[:count].astype(dtype)
    for j in range(1, nbytes):
        w |= b8[8 * j:8 * j + count].astype(dtype) << dtype(8 * j)
    if n % 8:
        w &= dtype((1 << n) - 1)
    return w
