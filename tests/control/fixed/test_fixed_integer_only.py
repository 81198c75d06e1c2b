"""The integer steps use ints only: no float literal, true division, float() or math call.

Checked twice: statically over the source of every function on the step's path, and
dynamically by the types of everything the steps return.
"""

from __future__ import annotations

import ast
import inspect
import textwrap

import pytest
from hypothesis import given, settings

from rtloop.control.fixed import controllers, make_fixed_regulator, qformat
from rtloop.control.fixed.trig import CosTable, PhaseConverter
from tests.control.fixed.fixed_strategies import CONFIG, positions, velocities

STEP_PATH = [controllers,  # the whole module: laws, gravity, limiter
             qformat.sat32, qformat.sat64, qformat.add64, qformat.mul64, qformat.rshift,
             qformat.mul_shift, qformat.div_round, CosTable.cos, CosTable.sin,
             PhaseConverter.phase]


def _float_uses(obj: object) -> list[str]:
    tree = ast.parse(textwrap.dedent(inspect.getsource(obj)))  # type: ignore[arg-type]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, float):
            found.append(f"float literal {node.value!r} at line {node.lineno}")
        elif isinstance(node, (ast.BinOp, ast.AugAssign)) and isinstance(node.op, ast.Div):
            found.append(f"true division at line {node.lineno}")
        elif isinstance(node, ast.Name) and node.id in ("float", "math", "round"):
            found.append(f"{node.id} at line {node.lineno}")
        elif isinstance(node, ast.Attribute) and node.attr in ("to_float", "lsb", "value",
                                                                "quantized", "error"):
            found.append(f".{node.attr} at line {node.lineno}")
    return found


@pytest.mark.parametrize("obj", STEP_PATH, ids=lambda o: getattr(o, "__qualname__", o.__name__))
def test_no_float_operation_on_the_step_path(obj):
    assert _float_uses(obj) == []


def test_the_checker_finds_float_operations():
    def bad(x: int) -> int:
        return int(x / 2 + 0.5)
    assert len(_float_uses(bad)) == 2


LAWS = {name: make_fixed_regulator(name, CONFIG, 0.0).law
        for name in ("pd", "pd_exact", "pd_setpoint", "pid", "pid_g", "apd")}


def _ints(value: object) -> bool:
    if isinstance(value, tuple):
        return all(_ints(v) for v in value)
    return type(value) is int


@settings(max_examples=50, deadline=None)
@given(positions, velocities)
def test_every_step_returns_ints_only(q, v):
    for law in LAWS.values():
        state = law.initial_state()
        for _ in range(2):
            u, flags, state = law.step(state, q, v)
            assert _ints(u) and _ints(flags) and _ints(tuple(state))
