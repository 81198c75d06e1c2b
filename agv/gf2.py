"""Polynomials over GF(2) packed into Python ints, and the primitivity test.

Convention: bit ``i`` of the int is the coefficient of ``x**i`` (so ``0b1011`` is
``x**3 + x + 1``). A polynomial ``f`` of degree ``n`` is *primitive* when ``x`` has
multiplicative order exactly ``2**n - 1`` modulo ``f``:

    x**(2**n - 1) == 1 (mod f)   and   x**((2**n - 1) // r) != 1 (mod f)

for every prime factor ``r`` of ``2**n - 1``. The order test alone suffices: if ``f``
were reducible, the unit group of GF(2)[x]/(f) would have fewer than ``2**n - 1``
elements, so no element could have that order.
"""

from __future__ import annotations

from functools import lru_cache

MIN_DEGREE = 2
MAX_DEGREE = 32


class NotPrimitiveError(ValueError):
    """A feedback polynomial that does not generate a maximal-length sequence."""


def degree(f: int) -> int:
    """Degree of ``f`` (``-1`` for the zero polynomial)."""
    return f.bit_length() - 1


def mulmod(a: int, b: int, f: int) -> int:
    """``a * b mod f`` over GF(2); ``a`` and ``b`` must already be reduced mod ``f``."""
    n = degree(f)
    top = 1 << n
    result = 0
    while b:
        if b & 1:
            result ^= a
        b >>= 1
        a <<= 1
        if a & top:
            a ^= f
    return result


def x_power_mod(e: int, f: int) -> int:
    """``x**e mod f`` over GF(2) by square-and-multiply."""
    result = 1
    base = 2  # x, already reduced since degree(f) >= 2
    while e:
        if e & 1:
            result = mulmod(result, base, f)
        base = mulmod(base, base, f)
        e >>= 1
    return result


@lru_cache(maxsize=64)
def prime_factors(m: int) -> tuple[int, ...]:
    """Distinct prime factors of ``m >= 1`` by trial division (fine for m < 2**33)."""
    factors: list[int] = []
    d = 2
    while d * d <= m:
        if m % d == 0:
            factors.append(d)
            while m % d == 0:
                m //= d
        d += 1 if d == 2 else 2
    if m > 1:
        factors.append(m)
    return tuple(factors)


def is_primitive(f: int) -> bool:
    """True when ``f`` (degree 2..32) is a primitive polynomial over GF(2)."""
    n = degree(f)
    if not MIN_DEGREE <= n <= MAX_DEGREE:
        raise ValueError(
            f"polynomial {f:#x} has degree {n}; the degree must be in "
            f"{MIN_DEGREE}..{MAX_DEGREE}"
        )
    if not f & 1:
        return False  # divisible by x: x is not a unit
    period = (1 << n) - 1
    if x_power_mod(period, f) != 1:
        return False
    return all(x_power_mod(period // r, f) != 1 for r in prime_factors(period))


def reciprocal(f: int) -> int:
    """The reciprocal polynomial ``x**n * f(1/x)`` (generates the time-reversed sequence)."""
    n = degree(f)
    return int(format(f, f"0{n + 1}b")[::-1], 2)


def format_poly(f: int) -> str:
    """Human-readable form, highest power first: ``x^10 + x^3 + 1``."""
    terms = []
    for i in range(degree(f), -1, -1):
        if f >> i & 1:
            terms.append("1" if i == 0 else "x" if i == 1 else f"x^{i}")
    return " + ".join(terms) if terms else "0"
