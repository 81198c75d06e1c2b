"""Sweeps: a grid (and seeded random samples) of scenarios, run in chunks by the batch engine.

An axis is a scenario parameter (``AXES``) and its values: ``NAME=V1,V2,...`` or
``NAME=LO:HI:N[:log]`` (N values from LO to HI, evenly or geometrically spaced) on the grid,
``NAME=LO:HI[:log]`` for a random axis (uniform, or log-uniform, seeded). The scenarios are
the grid points in order (the first axis varies slowest), each repeated for ``samples``
random draws. A parameter on no axis keeps its fixed value (the configuration's unless set).

The initial state is at rest at q0 - delta d: d = (1, 1, 1) as in the paper, or a seeded
random unit direction per scenario; delta gives the initial end-effector error.

Everything here is pure and deterministic: a chunk (a list of scenario rows) gives the same
result rows on any process or machine, so the executor (``tools.sweep``: a local process
pool or a Dask cluster) and the chunking cannot change a result.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from rtloop.control.batch import (BATCH_REGULATORS, BatchScenarios, initial_offsets_rad,
                                  simulate_batch)
from rtloop.control.config import Config, tomei3_robot
from rtloop.control.errors import closest_hint

#: axis name -> (unit, lowest, highest, lowest excluded)
AXES: dict[str, tuple[str, float, float, bool]] = {
    "gamma": ("s", 0.0, 1e3, True),
    "beta": ("adaptation gain", 0.0, 1e6, True),
    "kp_scale": ("x the configured Kp", 0.0, 1e3, True),
    "kd_scale": ("x the configured Kd", 0.0, 1e3, True),
    "payload_kg": ("kg, true payload", 0.0, 1e3, False),
    "nominal_payload_kg": ("kg", 0.0, 1e3, False),
    "initial_error_mm": ("mm", 0.0, 1500.0, True),
    "duration_s": ("s", 0.0, 3600.0, True),
}
METRICS = ("settle_1mm_s", "settle_0.1mm_s", "settle_0.01mm_s", "final_error_mm",
           "peak_torque_nm", "final_estimate_kg", "converged", "lyapunov_rise_fraction",
           "diverged_at_s")
#: ``converged``: within this distance of the set point from some time to the end
CONVERGED_MM = 0.1
GRAMMAR = "NAME=V1,V2,... or NAME=LO:HI:N[:log]"
RANDOM_GRAMMAR = "NAME=LO:HI[:log]"

#: what a URDF configuration is told: the batch engine is the paper's arm in closed form
SWEPT = "rtloop sweep (the batch engine of the paper's 3-joint arm)"


@dataclass(frozen=True)
class Axis:
    """A grid axis: its name and values."""

    name: str
    values: tuple[float, ...]
    log: bool = False


@dataclass(frozen=True)
class RandomAxis:
    """A sampled axis: uniform on [lo, hi], or log-uniform with ``log``."""

    name: str
    lo: float
    hi: float
    log: bool = False


def _name_and_body(text: str, grammar: str) -> tuple[str, str]:
    name, eq, body = text.partition("=")
    name = name.strip()
    if not eq or not name or not body:
        raise ValueError(f"{text!r}: expected {grammar}")
    if name not in AXES:
        raise ValueError(f"{text!r}: unknown axis {name!r}{closest_hint([name], list(AXES))}; "
                         f"choose one of {sorted(AXES)}")
    return name, body


def _number(text: str, whole: str, name: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ValueError(f"{whole!r}: {text.strip()!r} is not a number") from None
    unit, lo, hi, open_lo = AXES[name]
    if not (math.isfinite(v) and (v > lo if open_lo else v >= lo) and v <= hi):
        op = "<" if open_lo else "<="
        raise ValueError(f"{whole!r}: {name} = {text.strip()} is out of range: expected "
                         f"{lo:g} {op} {name} <= {hi:g} ({unit})")
    return v


def parse_axis(text: str) -> Axis:
    """``NAME=V1,V2,...`` or ``NAME=LO:HI:N[:log]``; ValueError names what is wrong."""
    name, body = _name_and_body(text, GRAMMAR)
    if ":" not in body:
        return Axis(name, tuple(_number(v, text, name) for v in body.split(",")))
    parts = body.split(":")
    if len(parts) not in (3, 4) or (len(parts) == 4 and parts[3] != "log"):
        raise ValueError(f"{text!r}: expected {GRAMMAR}")
    lo, hi = _number(parts[0], text, name), _number(parts[1], text, name)
    try:
        n = int(parts[2])
    except ValueError:
        raise ValueError(f"{text!r}: N = {parts[2]!r} is not an integer: expected "
                         f"{GRAMMAR}") from None
    if not 1 <= n <= 10_000:
        raise ValueError(f"{text!r}: N = {n} is out of range: expected 1 <= N <= 10000")
    log = len(parts) == 4
    values = np.geomspace(lo, hi, n) if log else np.linspace(lo, hi, n)
    return Axis(name, tuple(float(v) for v in values), log)


def parse_random_axis(text: str) -> RandomAxis:
    """``NAME=LO:HI[:log]``; ValueError names what is wrong."""
    name, body = _name_and_body(text, RANDOM_GRAMMAR)
    parts = body.split(":")
    if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] != "log"):
        raise ValueError(f"{text!r}: expected {RANDOM_GRAMMAR}")
    lo, hi = _number(parts[0], text, name), _number(parts[1], text, name)
    if not lo < hi:
        raise ValueError(f"{text!r}: expected LO < HI")
    if len(parts) == 3 and lo <= 0.0:
        raise ValueError(f"{text!r}: a log axis needs LO > 0")
    return RandomAxis(name, lo, hi, len(parts) == 3)


@dataclass(frozen=True)
class SweepSpec:
    """What to sweep: the controller, the axes, the fixed values and the seeds."""

    controller: str
    grid: tuple[Axis, ...] = ()
    random: tuple[RandomAxis, ...] = ()
    samples: int = 1
    seed: int = 0
    random_directions: bool = False
    fixed: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.controller not in BATCH_REGULATORS:
            raise ValueError(f"controller {self.controller!r} has no batch form: choose one of "
                             f"{list(BATCH_REGULATORS)}")
        names = [a.name for a in self.grid] + [a.name for a in self.random]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(f"axis {twice[0]!r} is given twice: one --grid or --random each")
        unknown = sorted(set(self.fixed) - set(AXES))
        if unknown:
            raise ValueError(f"unknown fixed parameter(s) {unknown}: choose from {sorted(AXES)}")

    @property
    def axis_names(self) -> list[str]:
        return [a.name for a in self.grid] + [a.name for a in self.random]


def defaults(config: Config) -> dict[str, float]:
    """The value of every axis when it is neither swept nor given: the configuration's."""
    c = config.controller
    return {"gamma": c.gamma, "beta": c.beta, "kp_scale": 1.0, "kd_scale": 1.0,
            "payload_kg": config.robot.payload_kg, "nominal_payload_kg": c.nominal_payload_kg,
            "initial_error_mm": 412.0, "duration_s": 20.0}


def scenarios(spec: SweepSpec, config: Config) -> list[dict[str, Any]]:
    """Every scenario of the sweep as a row: each axis value, and ``direction`` (3 floats)."""
    base = {**defaults(config), **spec.fixed}
    grid = list(itertools.product(*(a.values for a in spec.grid)))
    samples = spec.samples if spec.random else 1
    n = len(grid) * samples
    rng = np.random.default_rng(spec.seed)
    drawn = {}
    for a in spec.random:
        u = rng.random(n)
        drawn[a.name] = (np.exp(np.log(a.lo) + u * (np.log(a.hi) - np.log(a.lo))) if a.log
                         else a.lo + u * (a.hi - a.lo))
    if spec.random_directions:
        d = rng.standard_normal((n, 3))
        directions = d / np.linalg.norm(d, axis=1, keepdims=True)
    else:
        directions = np.ones((n, 3))
    rows = []
    for i in range(n):
        row: dict[str, Any] = dict(base)
        row.update(zip((a.name for a in spec.grid), grid[i // samples]))
        row.update({name: float(v[i]) for name, v in drawn.items()})
        row["direction"] = tuple(float(x) for x in directions[i])
        rows.append(row)
    return rows


def chunks(rows: list[dict[str, Any]], size: int) -> list[list[dict[str, Any]]]:
    """The scenarios cut into chunks of at most ``size``, each of one duration, in order."""
    out: list[list[dict[str, Any]]] = []
    by_duration: dict[float, list[dict[str, Any]]] = {}
    for i, row in enumerate(rows):
        by_duration.setdefault(row["duration_s"], []).append({**row, "index": i})
    for group in by_duration.values():
        out.extend(group[k:k + size] for k in range(0, len(group), size))
    return out


def run_chunk(config: Config, controller: str, chunk: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The result rows of one chunk: its scenarios' ``index`` and the ``METRICS``."""
    col = {name: np.array([r[name] for r in chunk], dtype=float) for name in AXES}
    q0 = np.array(config.controller.setpoint_rad, dtype=float)
    direction = np.array([r["direction"] for r in chunk], dtype=float)   # (M, 3)
    setpoint = np.tile(q0[:, None], (1, len(chunk)))
    delta = initial_offsets_rad(setpoint, direction.T, col["initial_error_mm"],
                                tomei3_robot(config, SWEPT).params.link_lengths_m)
    q_init = q0[None, :] - delta[:, None] * direction
    sc = BatchScenarios.from_config(config, q_init, col["payload_kg"], col["nominal_payload_kg"],
                                    col["kp_scale"], col["kd_scale"], col["gamma"], col["beta"])
    r = simulate_batch(controller, sc, float(chunk[0]["duration_s"]),
                       config.simulation.period_s, lyapunov=controller in ("apd", "apd_params"),
                       substeps=config.simulation.substeps)

    def opt(x: float) -> float | None:
        return None if math.isnan(x) else float(x)

    out = []
    for j, row in enumerate(chunk):
        settle = {k: opt(r.settling_s[k][j]) for k in ("1mm", "0.1mm", "0.01mm")}
        out.append({
            "index": row["index"],
            "settle_1mm_s": settle["1mm"], "settle_0.1mm_s": settle["0.1mm"],
            "settle_0.01mm_s": settle["0.01mm"],
            "final_error_mm": opt(r.final_error_mm[j]),
            "peak_torque_nm": float(r.peak_torque_nm[j]),
            "final_estimate_kg": opt(r.final_estimate_kg[j]),
            "converged": settle["0.1mm"] is not None,
            "lyapunov_rise_fraction": opt(r.lyapunov_rise_fraction[j]),
            "diverged_at_s": opt(r.diverged_at_s[j]),
        })
    return out


#: compute_bounds by (arm, true payload, nominal payload): seconds each, the same every call
_BOUNDS: dict[tuple[Any, float, float], Any] = {}


def gamma_bound(config: Config, rows: list[dict[str, Any]]) -> list[float]:
    """The smallest gamma of (21) for each row's gains and payloads (``control.stability``).

    The bounds of B, C and e depend on the payloads only: they are computed once per pair.
    """
    from rtloop.control.stability import check_conditions, compute_bounds

    out = []
    for row in rows:
        key = (tomei3_robot(config, SWEPT).params, row["payload_kg"], row["nominal_payload_kg"])
        c = config.controller
        cfg = replace(config, robot=replace(config.robot, payload_kg=key[1]),
                      controller=replace(c, nominal_payload_kg=key[2],
                                         kp=tuple(k * row["kp_scale"] for k in c.kp),
                                         kd=tuple(k * row["kd_scale"] for k in c.kd)))
        if key not in _BOUNDS:
            _BOUNDS[key] = compute_bounds(cfg)
        eq21 = next(x for x in check_conditions(cfg, _BOUNDS[key])["conditions"]
                    if x["name"] == "eq21")
        out.append(float(eq21["bound"]))
    return out
