"""Integer cosine for the gravity regressor: encoder counts -> binary angle -> table.

Angles are 32-bit binary angles (BAM): phase phi in [0, 2^32) stands for
theta = 2 pi phi / 2^32, so angle sums wrap for free in ``uint32_t``.

Counts to phase (:class:`PhaseConverter`), with N = counts_per_rev:

    r = q mod N            (C: r = q % N; if (r < 0) r += N;)
    phi = rshift(r M, s),  M = round(2^(32+s) / N)

For N = 2^n this is the exact phi = r 2^(32-n) (M = 2^(32-n), s = 0). Otherwise s is
the largest shift with M in int32 and |phi - r 2^32/N| <= N / 2^(s+1) + 1/2 BAM.

Cosine (:class:`CosTable`): T[k] = round(2^f cos(2 pi k / 2^b)), k = 0 .. 2^b (the
last entry repeats T[0] so the interpolation never wraps), and

    i = phi >> (32 - b),  l = phi & (2^(32-b) - 1)
    cos(phi) ~ T[i] + rshift((T[i+1] - T[i]) l, 32 - b)                 (Q f)

Error bound, in units of cos (``CosTable.error_bound``):

    |c - cos theta| <= h^2 / 8 + 2^-(f+1) + 2^-(f+1),   h = 2 pi / 2^b

the three terms being the linear interpolation of a function with |cos''| <= 1 on a
grid of step h, the rounded table entries (a convex combination of errors of at most
half an LSB) and the rounding of the interpolation product. A phase error of
eps rad adds at most eps (|d cos / d theta| <= 1): ``PhaseConverter.error_bound_rad``.
For b = 12, f = 30 the bound is 2.95e-7 (the table is 4097 int32, 16 KiB of flash).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from rtloop.control.fixed.qformat import INT32_MAX, Saturations, mul_shift

BAM_BITS = 32


@dataclass(frozen=True)
class PhaseConverter:
    """Encoder counts (int32) to a 32-bit binary angle."""

    counts_per_rev: int
    mult: int = field(init=False)
    shift: int = field(init=False)

    def __post_init__(self) -> None:
        n = self.counts_per_rev
        if not 2 <= n <= 1 << 30:
            raise ValueError(f"counts_per_rev = {n!r}: expected 2 <= counts_per_rev <= 2^30")
        if n & (n - 1) == 0:
            mult, shift = 1 << (BAM_BITS - n.bit_length() + 1), 0
        else:
            shift = 0
            while math.floor(math.ldexp(1.0, BAM_BITS + shift + 1) / n + 0.5) <= INT32_MAX:
                shift += 1
            mult = math.floor(math.ldexp(1.0, BAM_BITS + shift) / n + 0.5)
        object.__setattr__(self, "mult", mult)
        object.__setattr__(self, "shift", shift)

    @property
    def exact(self) -> bool:
        return self.shift == 0

    def phase(self, q_counts: int, sat: Saturations) -> int:
        r = q_counts % self.counts_per_rev  # Python's % is already non-negative here
        return mul_shift(r, self.mult, self.shift, sat) & 0xFFFFFFFF

    @property
    def error_bound_rad(self) -> float:
        """Bound on |theta(phi) - 2 pi q / N|, rad (0 for a power-of-two N)."""
        if self.exact:
            return 0.0
        bam = self.counts_per_rev / 2.0 ** (self.shift + 1) + 0.5
        return bam * 2.0 * math.pi / 2.0**BAM_BITS


@dataclass(frozen=True)
class CosTable:
    """cos of a binary angle, Q(frac_bits), from a table of 2^table_bits + 1 entries."""

    table_bits: int = 12
    frac_bits: int = 30
    values: tuple[int, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not 4 <= self.table_bits <= 16:
            raise ValueError(f"table_bits = {self.table_bits!r}: expected 4 <= table_bits <= 16")
        if not 8 <= self.frac_bits <= 30:
            raise ValueError(f"frac_bits = {self.frac_bits!r}: expected 8 <= frac_bits <= 30 "
                             "(cos = 1 must fit an int32)")
        size = 1 << self.table_bits
        vals = tuple(math.floor(math.ldexp(math.cos(2.0 * math.pi * k / size), self.frac_bits)
                                + 0.5) for k in range(size))
        object.__setattr__(self, "values", vals + (vals[0],))

    @property
    def low_bits(self) -> int:
        """Bits of the phase below the table index: 32 - table_bits."""
        return BAM_BITS - self.table_bits

    def cos(self, phase: int, sat: Saturations) -> int:
        lo = self.low_bits
        i = phase >> lo
        a = self.values[i]
        return a + mul_shift(self.values[i + 1] - a, phase & ((1 << lo) - 1), lo, sat)

    def sin(self, phase: int, sat: Saturations) -> int:
        """sin theta = cos(theta - pi/2)."""
        return self.cos((phase - (1 << (BAM_BITS - 2))) & ((1 << BAM_BITS) - 1), sat)

    def error_bound(self) -> float:
        """Bound on |cos(phi) 2^-f - cos theta| for an exact phase (see the module docstring)."""
        h = 2.0 * math.pi / (1 << self.table_bits)
        return h * h / 8.0 + math.ldexp(1.0, -self.frac_bits)
