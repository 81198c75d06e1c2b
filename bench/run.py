"""Benchmark harness: `python -m bench.run [--out FILE] [NAME ...]`.

Runs every ``bench/bench_*.py`` module (or the named ones), each exposing
``run() -> dict`` of measured figures (``run(soak_s=...)`` for those with a soak, given by
``--soak-s``), prints them as a table and writes all of
them as one JSON object keyed by module name (``out/bench.json`` by default).
Speed targets live here, never in tests.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import json
import pkgutil
import platform
import sys
import time
from pathlib import Path
from typing import Any

import bench


def discover() -> list[str]:
    return sorted(
        m.name[len("bench_"):]
        for m in pkgutil.iter_modules(bench.__path__)
        if m.name.startswith("bench_")
    )


def _flatten(prefix: str, value: Any, rows: list[tuple[str, str]]) -> None:
    if isinstance(value, dict):
        for key, sub in value.items():
            _flatten(f"{prefix}.{key}" if prefix else str(key), sub, rows)
    elif isinstance(value, float):
        rows.append((prefix, f"{value:.4g}"))
    else:
        rows.append((prefix, str(value)))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.run", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("names", nargs="*", help=f"benchmarks to run (default all: {discover()})")
    parser.add_argument("--out", type=Path, default=Path("out/bench.json"))
    parser.add_argument("--soak-s", type=float, metavar="S",
                        help="length of the soak runs of the benchmarks that have one "
                             "(bench_log: default 600 s)")
    args = parser.parse_args(argv)
    if args.soak_s is not None and not (0 < args.soak_s < float("inf")):
        parser.error(f"--soak-s {args.soak_s!r}: must be a finite number of seconds > 0")
    names = args.names or discover()
    unknown = sorted(set(names) - set(discover()))
    if unknown:
        parser.error(f"unknown benchmark(s) {unknown}; available: {discover()}")
    results: dict[str, Any] = {}
    if args.out.exists() and args.names:
        results = json.loads(args.out.read_text())  # keep other benchmarks' figures
    for name in names:
        print(f"running bench_{name} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        module_run = importlib.import_module(f"bench.bench_{name}").run
        kwargs = ({"soak_s": args.soak_s} if args.soak_s is not None
                  and "soak_s" in inspect.signature(module_run).parameters else {})
        results[name] = module_run(**kwargs)
        results[name]["_wall_s"] = round(time.perf_counter() - t0, 2)
    results["_machine"] = {"python": platform.python_version(), "machine": platform.machine(),
                           "time": time.strftime("%Y-%m-%dT%H:%M:%S")}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    rows: list[tuple[str, str]] = []
    for name in names:
        _flatten(name, results[name], rows)
    width = max(len(k) for k, _ in rows)
    for key, val in rows:
        print(f"{key:<{width}}  {val}")
    print(f"written {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
