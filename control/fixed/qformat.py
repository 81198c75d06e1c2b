"""Fixed-point toolkit: Q-format descriptor, saturating 32/64-bit integer arithmetic.

Model: the firmware runs on a 32-bit MCU (Cortex-M class). Words are ``int32_t``;
products and sums are formed in ``int64_t`` accumulators and nothing needs more.
Python ints never overflow, so every operation here checks the result against
its C word and, if it would overflow, saturates it to the nearest bound and
counts the event in a :class:`Saturations` counter: a count of zero proves that
no intermediate left its word.

Rounding rule (the only one used, everywhere): **round half up**,

    rshift(x, s) = (x + 2^(s-1)) >> s          (s >= 1, arithmetic shift)

i.e. floor(x / 2^s + 1/2). Python's ``>>`` on a negative int is the arithmetic
shift of its two's-complement representation, so this is bit-exact with the C
``(int64_t)((x + (1LL << (s - 1))) >> s)`` that GCC and Clang emit as ASR on ARM
(right shift of a negative signed value is implementation-defined before C23, and
arithmetic on every MCU compiler in use; C23 defines it). The error of one
rounding (rounded minus exact) is in (-1/2, +1/2] LSB. Shifts with s <= 0 are exact left
shifts, saturated. The only division (:func:`div_round`) takes a non-negative
numerator and a positive denominator, where C's truncating ``/`` equals floor.

Conversions at configuration time (:meth:`QFormat.from_float`) use the same rule:
floor(x 2^f + 1/2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

INT32_MIN = -(1 << 31)
INT32_MAX = (1 << 31) - 1
INT64_MIN = -(1 << 63)
INT64_MAX = (1 << 63) - 1
UINT32_MASK = (1 << 32) - 1


class Saturations:
    """Counter of would-be overflows; one per step, its total is kept in the controller state."""

    __slots__ = ("count",)

    def __init__(self) -> None:
        self.count = 0


# Checked arithmetic: each function checks its own result against its C word. The cos
# table and the QFormat methods use them; the integer steps inline the products whose
# overflow the formats make impossible (proven at construction, see controllers.py).

def sat32(x: int, sat: Saturations) -> int:
    """x saturated to int32_t."""
    if x > INT32_MAX:
        sat.count += 1
        return INT32_MAX
    if x < INT32_MIN:
        sat.count += 1
        return INT32_MIN
    return x


def sat64(x: int, sat: Saturations) -> int:
    """x saturated to int64_t."""
    if x > INT64_MAX:
        sat.count += 1
        return INT64_MAX
    if x < INT64_MIN:
        sat.count += 1
        return INT64_MIN
    return x


def add64(a: int, b: int, sat: Saturations) -> int:
    """a + b in int64_t, saturating."""
    return sat64(a + b, sat)


def mul64(a: int, b: int, sat: Saturations) -> int:
    """a * b in int64_t, saturating (int32 x int32 never saturates)."""
    return sat64(a * b, sat)


def rshift(x: int, s: int, sat: Saturations) -> int:
    """Round half up: (x + 2^(s-1)) >> s for s >= 1; an exact, saturated x << -s for s <= 0.

    x must be an int64_t value; the rounding add is checked against int64_t.
    """
    if s > 0:
        x += 1 << (s - 1)
        if x > INT64_MAX:
            sat.count += 1
            x = INT64_MAX
        return x >> s
    if s < 0:
        return sat64(x << -s, sat)
    return x


def mul_shift(a: int, b: int, s: int, sat: Saturations) -> int:
    """rshift(a * b, s): the product in int64_t (saturating), then rounded half up."""
    x = a * b
    if INT64_MIN <= x <= INT64_MAX:  # the common cases, inlined
        if s > 0:
            x += 1 << (s - 1)
            if x > INT64_MAX:
                sat.count += 1
                x = INT64_MAX
            return x >> s
        if s == 0:
            return x
    return rshift(sat64(x, sat), s, sat)


def mul_shift32(a: int, b: int, s: int, sat: Saturations) -> int:
    """sat32(mul_shift(a, b, s)): a product rounded into an int32_t word."""
    return sat32(mul_shift(a, b, s, sat), sat)


def div_round(num: int, den: int, sat: Saturations) -> int:
    """floor(num / den + 1/2) for num >= 0, den > 0: C's ``(num + den / 2) / den``."""
    if num < 0 or den <= 0:
        raise ValueError(f"div_round({num}, {den}): needs num >= 0 and den > 0")
    return sat64(num + (den >> 1), sat) // den


@dataclass(frozen=True)
class QFormat:
    """A fixed-point format: ``word_bits``-bit integer i representing i / 2^frac_bits.

    ``QFormat(32, 24)`` is the signed Q7.24 of an int32_t: 7 integer bits, 24 fraction bits.
    """

    word_bits: int = 32
    frac_bits: int = 0
    signed: bool = True

    def __post_init__(self) -> None:
        if self.word_bits not in (8, 16, 32, 64):
            raise ValueError(f"word_bits = {self.word_bits!r}: expected 8, 16, 32 or 64")
        if not -64 <= self.frac_bits <= 126:
            raise ValueError(f"frac_bits = {self.frac_bits!r}: expected -64 <= frac_bits <= 126")

    @property
    def min_int(self) -> int:
        return -(1 << (self.word_bits - 1)) if self.signed else 0

    @property
    def max_int(self) -> int:
        return (1 << (self.word_bits - 1)) - 1 if self.signed else (1 << self.word_bits) - 1

    @property
    def lsb(self) -> float:
        """The value of one LSB, 2^-frac_bits."""
        return math.ldexp(1.0, -self.frac_bits)

    @property
    def name(self) -> str:
        """``Q7.24 (int32)`` style name; ``Q.34 (int32)`` when all bits are below the point."""
        int_bits = self.word_bits - self.frac_bits - (1 if self.signed else 0)
        prefix = "Q" if self.signed else "UQ"
        word = f"int{self.word_bits}" if self.signed else f"uint{self.word_bits}"
        whole = str(int_bits) if int_bits >= 0 else ""
        return f"{prefix}{whole}.{self.frac_bits} ({word})"

    def fits(self, i: int) -> bool:
        return self.min_int <= i <= self.max_int

    def saturate(self, i: int, sat: Saturations) -> int:
        """i clamped to the word, counting a saturation if it was outside."""
        if i > self.max_int:
            sat.count += 1
            return self.max_int
        if i < self.min_int:
            sat.count += 1
            return self.min_int
        return i

    def from_float(self, x: float, sat: Saturations | None = None) -> int:
        """floor(x 2^f + 1/2), saturated; raises on NaN or without a counter on overflow."""
        if math.isnan(x):
            raise ValueError("cannot convert NaN to a fixed-point value")
        if math.isinf(x):
            i = self.max_int + 1 if x > 0 else self.min_int - 1
        else:
            i = math.floor(math.ldexp(x, self.frac_bits) + 0.5)
        if not self.fits(i) and sat is None:
            lo, hi = self.to_float(self.min_int), self.to_float(self.max_int)
            raise OverflowError(f"{x!r} does not fit {self.name}: range [{lo!r}, {hi!r}]")
        return self.saturate(i, sat) if sat is not None else i

    def to_float(self, i: int) -> float:
        return math.ldexp(float(i), -self.frac_bits)

    def add(self, a: int, b: int, sat: Saturations) -> int:
        """a + b of this format, saturating."""
        return self.saturate(a + b, sat)

    def mul(self, a: int, fa: QFormat, b: int, fb: QFormat, sat: Saturations) -> int:
        """(a in fa) * (b in fb) in this format: 64-bit product, rounded half up, saturated."""
        shift = fa.frac_bits + fb.frac_bits - self.frac_bits
        return self.saturate(mul_shift(a, b, shift, sat), sat)

    def rescale(self, i: int, src: QFormat, sat: Saturations) -> int:
        """i of format ``src`` converted to this format (rounded half up, saturated)."""
        return self.saturate(rshift(i, src.frac_bits - self.frac_bits, sat), sat)


def frac_bits_for(max_abs: float, word_bits: int = 32, max_frac: int = 62) -> int:
    """The largest f <= max_frac with round(max_abs 2^f) within a signed ``word_bits`` word.

    Raises ValueError when not even f = 0 fits (the value needs a wider word).
    """
    if not (math.isfinite(max_abs) and max_abs >= 0.0):
        raise ValueError(f"max_abs = {max_abs!r}: must be finite and >= 0")
    limit = (1 << (word_bits - 1)) - 1
    if max_abs == 0.0:
        return max_frac
    f = max_frac
    while f >= 0:
        if math.floor(math.ldexp(max_abs, f) + 0.5) <= limit:
            return f
        f -= 1
    raise ValueError(f"{max_abs!r} does not fit a signed {word_bits}-bit word even with "
                     "0 fraction bits")
