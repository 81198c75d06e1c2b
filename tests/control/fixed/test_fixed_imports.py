"""Dependency direction: control.fixed is pure, imports only the stdlib and control, no I/O."""

from __future__ import annotations

import ast
from pathlib import Path

import control.fixed

PACKAGE = Path(control.fixed.__file__).parent
ALLOWED = {"__future__", "control", "dataclasses", "json", "math", "re", "typing"}


def _imported_roots(path: Path) -> set[str]:
    roots = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            roots.add(node.module.split(".")[0])
    return roots


def test_control_fixed_imports_only_the_stdlib_and_control():
    modules = sorted(PACKAGE.glob("*.py"))
    assert len(modules) >= 8
    for path in modules:
        assert _imported_roots(path) <= ALLOWED, (path.name, _imported_roots(path) - ALLOWED)


def test_no_module_does_io():
    for path in PACKAGE.glob("*.py"):
        names = {n.id for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.Name)}
        assert not names & {"open", "print", "input"}, path.name
