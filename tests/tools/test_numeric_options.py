"""Every numeric option of every command refuses what is not a number in its range.

Issue 12 found ``--duration nan`` running for ever, ``--period 0`` meaning 1 ms and
``--setpoint nan,0,0`` reported as a fault. The rule: an option that reads a number uses one of
the validated types of ``rtloop.tools.numbers``; any string is either refused with exit code 2
and one line naming the option, or parsed to finite numbers in the option's range.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterator

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rtloop.tools.cli import build_parser, main
from rtloop.tools.numbers import Number

NUMERIC_TYPES = {"vector3", "vector2", "numbers"}


def _commands(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()
              ) -> Iterator[tuple[tuple[str, ...], argparse.ArgumentParser]]:
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield path, parser
    for sub in subs:
        for name, child in sub.choices.items():
            yield from _commands(child, (*path, name))


def _options() -> list[tuple[tuple[str, ...], argparse.Action]]:
    found = []
    for path, parser in _commands(build_parser()):
        for action in parser._actions:
            if action.option_strings and action.type is not None:
                found.append((path, action))
    return found


OPTIONS = _options()
PARSERS = dict(_commands(build_parser()))
NUMERIC = [(path, a) for path, a in OPTIONS
           if isinstance(a.type, Number) or getattr(a.type, "__name__", "") in NUMERIC_TYPES]


def _ids(item: tuple[tuple[str, ...], argparse.Action]) -> str:
    return " ".join(item[0]) + " " + item[1].option_strings[-1]


@pytest.mark.parametrize("item", OPTIONS, ids=_ids)
def test_no_option_reads_a_bare_float_or_int(item: tuple[tuple[str, ...], argparse.Action]
                                             ) -> None:
    path, action = item
    assert action.type not in (float, int), (
        f"rtloop {' '.join(path)} {action.option_strings[-1]} uses type={action.type.__name__}: "
        "use rtloop.tools.numbers (it refuses nan, inf and out-of-range values)")


def test_the_commands_are_all_seen() -> None:
    paths = {" ".join(p) for p, _ in OPTIONS}
    assert {"run", "firmware", "agv drive", "agv track", "casestudy", "gains"} <= paths
    assert len(NUMERIC) >= 20


def _parse_one(parser: argparse.ArgumentParser, action: argparse.Action, text: str
               ) -> tuple[int | None, object]:
    """Run the option's own conversion as argparse does: (exit code or None, value)."""
    try:
        value = parser._get_value(action, text)  # what parse_args calls for this option
    except argparse.ArgumentError as exc:
        return 2, str(exc)
    return None, value


def _finite(value: object) -> bool:
    values = value if isinstance(value, tuple) else (value,)
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)


TEXTS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats().map(lambda x: f"{x},{x}"),
    st.sampled_from(["nan", "inf", "-inf", "NaN", "0", "-0", "-1", "1e309", "", " ", "0x10",
                     "1,2,3", "nan,0,0", "1,,2", "1e-400", "+5", "1_000", "\u0661"]),
    st.text(max_size=12),
)


@settings(max_examples=400, deadline=None)
@given(st.sampled_from(NUMERIC), TEXTS)
def test_any_text_is_refused_in_one_line_or_parsed_to_finite_numbers(
        item: tuple[tuple[str, ...], argparse.Action], text: str) -> None:
    path, action = item
    parser = PARSERS[path]
    code, value = _parse_one(parser, action, text)
    if code is None:
        assert _finite(value), (path, action.option_strings, text, value)
        number = action.type if isinstance(action.type, Number) else None
        if number is not None:
            assert number._in_range(float(value))  # type: ignore[arg-type]
    else:
        assert "\n" not in str(value) and action.option_strings[-1] in str(value)


@pytest.mark.parametrize("argv, option", [
    (["run", "--hal", "sim://tomei3", "--controller", "apd", "--duration", "nan"], "--duration"),
    (["run", "--hal", "sim://tomei3", "--controller", "apd", "--period", "0"], "--period"),
    (["run", "--hal", "sim://tomei3", "--controller", "apd", "--setpoint", "nan,0,0"],
     "--setpoint"),
    (["run", "--hal", "sim://tomei3", "--controller", "apd", "--flush-s", "inf"], "--flush-s"),
    (["casestudy", "--out", "/tmp/never", "--duration", "-1"], "--duration"),
    (["agv", "track", "--length-m", "inf", "--q-m", "0.01", "--out", "/tmp/never"],
     "--length-m"),
    (["firmware", "--slcan-pty", "--watchdog-ms", "nan"], "--watchdog-ms"),
])
def test_the_commands_refuse_bad_numbers_before_any_work(argv: list[str], option: str,
                                                         capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and option in err and err.startswith("rtloop ")
    assert out == ""
