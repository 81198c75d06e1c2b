"""Sweep a float controller over a grid (and seeded random samples) of scenarios.

Each axis is a scenario parameter: gamma, beta, kp_scale, kd_scale (x the configured gains),
payload_kg (true), nominal_payload_kg, initial_error_mm (from the set point, at rest, along
(1, 1, 1) or a seeded random direction per scenario with --random-directions) and duration_s.
``--grid NAME=V1,V2,...`` or ``--grid NAME=LO:HI:N[:log]`` adds a grid axis (the first
varies slowest); ``--random NAME=LO:HI[:log]`` draws --samples values per grid point from
--seed. A parameter on no axis takes its option (--gamma, --payload-kg, ...) or the config's.

Writes OUT/sweep.csv and OUT/sweep.json (one row per scenario: a column per axis, then
settle_1mm_s, settle_0.1mm_s, settle_0.01mm_s (empty when never), final_error_mm,
peak_torque_nm, final_estimate_kg, converged (stayed within 0.1 mm to the end),
lyapunov_rise_fraction (samples where V of Theorem 4 rose; apd and apd_params), diverged_at_s) and
OUT/sweep.png (settling time over the first two axes, with the bound of eq. (21)), and
prints a summary table.

The scenarios run in chunks on every local core (a process pool; --processes N), or on a
Dask cluster with --executor tcp://HOST:PORT (pip install 'rtloop[cluster]'); the results
are the same either way.

examples:
  rtloop sweep --controller apd --grid gamma=0.001:10:9:log \\
      --grid initial_error_mm=1:1000:7:log --payload-kg 0 --duration 20 --out out/sweep
  rtloop sweep --controller pd --grid kp_scale=0.01:1:5:log --random payload_kg=0:20 \\
      --samples 20 --seed 1 --out out/pd
  rtloop sweep --controller apd --grid gamma=0.01,0.1,1 --executor tcp://10.0.0.5:8786 ...
"""

from __future__ import annotations

import argparse
import concurrent.futures
import concurrent.futures.process
import ctypes
import logging
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Generator
from pathlib import Path
from typing import Any

from rtloop.control.batch import BATCH_REGULATORS
from rtloop.control.config import Config
from rtloop.control.sweep import (AXES, GRAMMAR, RANDOM_GRAMMAR, SweepSpec, chunks,
                                  parse_axis, parse_random_axis, run_chunk, scenarios)
from rtloop.tools.config_args import add_set_argument, load_with_overrides
from rtloop.tools.numbers import Number, integer
from rtloop.tools.progress import Progress
from rtloop.tools.sweep_output import summary, write_outputs

HELP = "sweep a controller over a grid of gains, payloads, initial errors (local cores or Dask)"
#: scenarios per chunk: large enough for the batch engine, small enough to spread
CHUNK = 250


def _axis_type(parse: Callable[[str], Any], grammar: str) -> Callable[[str], Any]:
    def convert(text: str) -> Any:
        try:
            return parse(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    convert.__name__ = grammar
    return convert


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--controller", required=True, choices=BATCH_REGULATORS, metavar="NAME",
                   help=f"float regulator: {', '.join(BATCH_REGULATORS)}")
    p.add_argument("--grid", action="append", default=[], metavar=GRAMMAR,
                   type=_axis_type(parse_axis, "grid axis"),
                   help=f"a grid axis, NAME one of {', '.join(AXES)} (repeatable)")
    p.add_argument("--random", action="append", default=[], metavar=RANDOM_GRAMMAR,
                   type=_axis_type(parse_random_axis, "random axis"),
                   help="a seeded random axis, --samples draws per grid point (repeatable)")
    p.add_argument("--samples", type=integer("N", "draws per grid point", 1, 10**6), default=1,
                   metavar="N", help="random draws per grid point (default 1)")
    p.add_argument("--seed", type=integer("N", "seed", 0, 2**63 - 1), default=0, metavar="N",
                   help="seed of the random axes and directions (default 0)")
    p.add_argument("--random-directions", action="store_true",
                   help="start each scenario along a seeded random joint direction, not (1,1,1)")
    for name, (unit, lo, hi, open_lo) in AXES.items():
        flag = "--" + name.replace("_", "-").removesuffix("-s")
        p.add_argument(flag, dest=f"fixed_{name}", metavar="X",
                       type=Number("X", unit, lo, hi, exclude_min=open_lo),
                       help=f"{name} when not an axis ({unit}; default: the config's"
                            + (", 412 mm)" if name == "initial_error_mm" else
                               ", 20 s)" if name == "duration_s" else ")"))
    p.add_argument("--config", help="TOML configuration (default: the paper's arm)")
    add_set_argument(p)
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output directory")
    p.add_argument("--executor", default="local", metavar="local|tcp://HOST:PORT",
                   help="where the chunks run: local processes (default) or a Dask scheduler")
    p.add_argument("--processes", type=integer("N", "processes", 1, 1024), metavar="N",
                   help="local processes (default: every core)")
    p.add_argument("--chunk", type=integer("N", "scenarios per chunk", 1, 100_000),
                   metavar="N", help=f"scenarios per chunk (default: about four chunks per "
                                     f"process, at most {CHUNK})")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def spec_from_args(args: argparse.Namespace) -> SweepSpec:
    fixed = {name: getattr(args, f"fixed_{name}") for name in AXES
             if getattr(args, f"fixed_{name}") is not None}
    return SweepSpec(args.controller, tuple(args.grid), tuple(args.random), args.samples,
                     args.seed, args.random_directions, fixed)


#: the result rows of each chunk as it completes (closing it stops the executor's work)
Chunks = Generator[list[dict[str, Any]], None, None]


class Terminated(Exception):
    """SIGTERM during a sweep, raised in the main process so that it unwinds as Ctrl-C does
    (the workers stopped, one line, exit code 143)."""


#: prctl(2) option: the signal a process gets when its parent dies (Linux)
PR_SET_PDEATHSIG = 1


def _worker_signals(main_pid: int) -> None:
    """A worker leaves Ctrl-C to the main process, which stops every worker at once
    (``_stop_workers``: SIGTERM, at its default, ends a worker even inside a compiled
    chunk). A main process killed outright (kill -9) cannot: on Linux the kernel sends the
    worker SIGTERM then (``PR_SET_PDEATHSIG``; no thread of the worker could, since a
    compiled chunk holds the interpreter), instead of leaving it to run its chunk out."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != main_pid:  # it died before the call
            os.kill(os.getpid(), signal.SIGTERM)


def _stop_workers(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """Drop the queued chunks and end the running ones now. ``shutdown()`` alone lets the
    running chunks finish, and concurrent.futures has no public call for the rest before
    Python 3.14 (``terminate_workers``): the workers are taken from ``_processes``."""
    workers = list((pool._processes or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in workers:
        p.terminate()
    for p in workers:
        p.join()


def _local(config: Config, controller: str, parts: list[list[dict[str, Any]]],
           processes: int | None) -> Chunks:
    # in worker processes even when there is one: a compiled chunk does not see a signal
    # until it returns, and the main process must be free to act on it
    pool = concurrent.futures.ProcessPoolExecutor(processes or os.cpu_count() or 1,
                                                  initializer=_worker_signals,
                                                  initargs=(os.getpid(),))
    try:
        futures = [pool.submit(run_chunk, config, controller, part) for part in parts]
        for f in concurrent.futures.as_completed(futures):
            yield f.result()
    except concurrent.futures.process.BrokenProcessPool as exc:
        _stop_workers(pool)
        raise RuntimeError("a worker process of the sweep ended abruptly (killed, or out of "
                           f"memory?): {exc}") from None
    except BaseException:  # an error, Ctrl-C, SIGTERM, or the generator closed early
        _stop_workers(pool)
        raise
    pool.shutdown()


def _dask(address: str, config: Config, controller: str,
          parts: list[list[dict[str, Any]]]) -> Chunks:
    try:
        from distributed import Client, as_completed
        from distributed.comm.core import CommClosedError
    except ImportError:
        raise ValueError(f"--executor {address}: the Dask client is not installed: "
                         "pip install 'rtloop[cluster]'") from None
    try:
        client = Client(address, timeout="5s")  # type: ignore[no-untyped-call]
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"--executor {address}: no Dask scheduler answers there ({exc}); "
                         "start one with `dask scheduler`") from None
    # a lost scheduler is reported below in one line: not also as the client's reconnect
    # tracebacks on stderr
    client_log = logging.getLogger("distributed.client")
    level = client_log.level
    client_log.setLevel(logging.CRITICAL)
    try:
        with client:
            futures = client.map(run_chunk, [config] * len(parts), [controller] * len(parts),
                                 parts, pure=False)
            for f in as_completed(futures):  # type: ignore[no-untyped-call]
                yield f.result()
    except (CommClosedError, concurrent.futures.CancelledError) as exc:
        # the client notices a dead scheduler on a read (CommClosedError) or while it
        # waits, as futures cancelled for "scheduler-connection-lost"
        why = (str(exc).splitlines() or [type(exc).__name__])[0]
        lost = isinstance(exc, CommClosedError) or "scheduler-connection-lost" in why
        what = ("the connection to the Dask scheduler was lost during the sweep" if lost
                else "a chunk of the sweep was cancelled on the cluster")
        raise RuntimeError(f"--executor {address}: {what} ({why})") from None
    finally:
        client_log.setLevel(level)


def execute(spec: SweepSpec, config: Config, executor: str = "local",
            processes: int | None = None, chunk: int | None = None,
            progress: Callable[[float], None] | None = None) -> list[dict[str, Any]]:
    """Every scenario of ``spec`` with its axis values and metrics, in scenario order.

    ``chunk``: scenarios per chunk; None: at most ``CHUNK``, and small enough that every
    local process (or, on a cluster, 16 workers) gets about four chunks.
    """
    rows = scenarios(spec, config)
    if chunk is None:
        spread = 4 * ((processes or os.cpu_count() or 1) if executor == "local" else 16)
        chunk = max(1, min(CHUNK, math.ceil(len(rows) / spread)))
    parts = chunks(rows, chunk)
    if executor == "local":
        results = _local(config, spec.controller, parts, processes)
    elif executor.startswith("tcp://"):
        results = _dask(executor, config, spec.controller, parts)
    else:
        raise ValueError(f"--executor {executor!r}: expected local or tcp://HOST:PORT "
                         "(a Dask scheduler)")
    done = 0
    try:
        for part in results:
            for r in part:
                rows[r.pop("index")].update(r)
            done += len(part)
            if progress is not None:
                progress(done / len(rows))
    finally:
        results.close()  # the pool or the Dask client, now, whatever the way out
    return rows


def _raise_terminated(signum: int, frame: object) -> None:
    raise Terminated


def run(args: argparse.Namespace) -> int:
    config = load_with_overrides(args)
    spec = spec_from_args(args)
    if args.executor != "local" and not args.executor.startswith("tcp://"):
        raise ValueError(f"--executor {args.executor!r}: expected local or tcp://HOST:PORT "
                         "(a Dask scheduler)")
    if not args.out.parent.exists():
        raise FileNotFoundError(f"--out {str(args.out)!r}: directory {str(args.out.parent)!r} "
                                "does not exist")
    args.out.mkdir(exist_ok=True)
    n = len(scenarios(spec, config))
    bar = None if args.quiet else Progress(f"sweep {spec.controller} ({n} runs)")
    t0 = time.perf_counter()
    main_thread = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGTERM, _raise_terminated) if main_thread else None
    try:
        rows = execute(spec, config, args.executor, args.processes, args.chunk, bar)
    except (KeyboardInterrupt, Terminated) as exc:
        if bar is not None and bar.tty:
            sys.stderr.write("\n")  # below the bar
        if isinstance(exc, KeyboardInterrupt):
            raise
        print("rtloop: terminated", file=sys.stderr)
        return 143
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, old)
    wall = time.perf_counter() - t0
    if bar is not None:
        bar.done()
    paths = write_outputs(args.out, spec, config, rows, wall, args.executor)
    print(summary(spec, config, rows, wall))
    for path in paths:
        print(f"written {path}")
    return 0
