"""The joint sensors of the simulated drives: encoder quantization and seeded noise.

Position: the true angle plus Gaussian noise (std ``noise_rad``), then quantized to the
centre of the encoder count it falls in (``counts_per_rev`` per revolution; 0 = ideal).
Velocity: the drive's estimate, modelled as the true velocity plus Gaussian noise (std
``noise_rad_s``). With both noises zero no random numbers are drawn, so an ideal sensor is
exact and the run does not depend on the seed.
"""

from __future__ import annotations

import math

import numpy as np

from rtloop.control.robot import Vector


class JointSensor:
    """Measure (q, qd) as an encoder and the drive's velocity estimator would."""

    def __init__(self, n: int, counts_per_rev: int = 0, noise_rad: float = 0.0,
                 noise_rad_s: float = 0.0, seed: int = 0) -> None:
        if counts_per_rev < 0:
            raise ValueError(f"counts_per_rev = {counts_per_rev!r}: must be >= 0 (0 = ideal)")
        for name, v in (("noise_rad", noise_rad), ("noise_rad_s", noise_rad_s)):
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} = {v!r}: a noise standard deviation must be >= 0")
        self.n = n
        self.resolution_rad = 2.0 * math.pi / counts_per_rev if counts_per_rev else 0.0
        self.noise_rad = noise_rad
        self.noise_rad_s = noise_rad_s
        self._rng = np.random.default_rng(seed)

    def measure(self, q: Vector, qd: Vector) -> tuple[Vector, Vector]:
        if self.noise_rad:
            q = tuple(x + self.noise_rad * e for x, e in
                      zip(q, self._rng.standard_normal(self.n).tolist()))
        if self.noise_rad_s:
            qd = tuple(x + self.noise_rad_s * e for x, e in
                       zip(qd, self._rng.standard_normal(self.n).tolist()))
        res = self.resolution_rad
        if res:
            q = tuple(round(x / res) * res for x in q)
        return q, qd
