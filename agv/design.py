"""Track design helpers: register length from the track size, and polynomial ranking.

Windows of length ``w >= n`` of an m-sequence, together with the zero word, form a
linear code (the sum of two shifts of an m-sequence is another shift), so the
minimum Hamming distance between any two such windows equals the minimum weight of
a window. A window of length ``n + k`` with distance ``d`` detects ``d - 1`` bit
errors; sparse polynomials from public tables are often the weakest here.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

import numpy as np

from rtloop.agv.gf2 import MAX_DEGREE, is_primitive
from rtloop.agv.lfsr import PRIMITIVE_TAPS, Lfsr, poly_from_taps

MAX_TABLE_DEGREE = 24  # flat lookup table of 2**24 int32 = 64 MiB


def smallest_degree(windows_needed: int) -> int:
    """Smallest n >= 2 whose period ``2**n - 1`` holds ``windows_needed`` distinct windows.

    Raises ValueError when that needs more than MAX_TABLE_DEGREE bits.
    """
    if windows_needed < 1:
        raise ValueError(f"windows_needed={windows_needed} must be >= 1")
    n = 2
    while (1 << n) - 1 < windows_needed:
        n += 1
    if n > MAX_TABLE_DEGREE:
        raise ValueError(
            f"{windows_needed} distinct windows need n = {n} > {MAX_TABLE_DEGREE} bits, "
            f"beyond the flat lookup table; use a larger q_m or a shorter track"
        )
    return n


def open_track_degree(cells: int) -> int:
    """Smallest n for an open track of ``cells`` cells (``cells - n + 1`` windows)."""
    n = 2
    while cells - n + 1 > (1 << n) - 1:
        n += 1
    if n > MAX_TABLE_DEGREE:
        raise ValueError(
            f"an open track of {cells} cells needs n = {n} > {MAX_TABLE_DEGREE}; "
            "use a larger q_m or a shorter track"
        )
    return n


def min_distance(lfsr: Lfsr, window_bits: int) -> int:
    """Minimum Hamming distance between distinct windows of ``window_bits`` bits.

    Equals the minimum weight of a cyclic window of that length (see module doc);
    0 when ``window_bits < n`` (windows are then not all distinct).
    """
    if window_bits < lfsr.n:
        return 0
    s = lfsr.sequence(lfsr.period + window_bits - 1).astype(np.int32)
    c = np.concatenate(([0], np.cumsum(s, dtype=np.int32)))
    return int((c[window_bits:] - c[:-window_bits]).min())


@dataclass(frozen=True)
class RankedPolynomial:
    """A primitive polynomial and its window distance at ``window_bits`` bits."""

    taps: tuple[int, ...]
    window_bits: int
    distance: int


def candidate_polynomials(n: int, count: int, rng_seed: int = 0) -> list[int]:
    """The table polynomial of degree n plus up to ``count - 1`` others, primitive.

    Others are drawn reproducibly at random (``rng_seed``) among polynomials with a
    constant term; for small n all primitive polynomials are returned if fewer.
    """
    if not 2 <= n <= MAX_DEGREE:
        raise ValueError(f"degree n={n} must be in 2..{MAX_DEGREE}")
    if count < 1:
        raise ValueError(f"count={count} must be >= 1")
    found = [poly_from_taps(PRIMITIVE_TAPS[n])]
    seen = set(found)
    if n <= 12:
        pool = [(1 << n) | m << 1 | 1 for m in range(1 << (n - 1))]
        random.Random(rng_seed).shuffle(pool)
    else:
        rng = random.Random(rng_seed)
        pool = [(1 << n) | rng.getrandbits(n - 1) << 1 | 1 for _ in range(60 * count)]
    for f in pool:
        if len(found) >= count:
            break
        if f not in seen and is_primitive(f):
            found.append(f)
            seen.add(f)
    return found


def rank_polynomials(n: int, k: int, count: int = 24, rng_seed: int = 0) -> list[RankedPolynomial]:
    """Rank primitive polynomials of degree n by window distance at ``n + k`` bits.

    Best first: larger distance, then fewer taps (cheaper hardware), then smaller int.
    """
    if k < 0:
        raise ValueError(f"look-ahead k={k} must be >= 0")
    ranked = []
    for f in candidate_polynomials(n, count, rng_seed):
        lfsr = Lfsr(f)
        ranked.append((-min_distance(lfsr, n + k), len(lfsr.taps), f, lfsr.taps))
    ranked.sort()
    return [RankedPolynomial(taps, n + k, -negd) for negd, _, _, taps in ranked]
