"""Dependency rules: hal.wire never imports python-can, and only the generator imports cantools,
so importing the hot path loads neither."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import hal.wire

PACKAGE = Path(hal.wire.__file__).parent


def _imported_roots(path: Path) -> set[str]:
    roots = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            roots.add(node.module.split(".")[0])
    return roots


def test_no_module_imports_python_can_and_only_the_generator_imports_cantools() -> None:
    modules = sorted(PACKAGE.glob("*.py"))
    assert len(modules) >= 8
    for path in modules:
        roots = _imported_roots(path)
        assert "can" not in roots, path.name
        if path.name != "generate.py":
            assert "cantools" not in roots, path.name


def test_importing_the_codec_loads_neither_cantools_nor_can() -> None:
    code = ("import sys, hal.wire, hal.wire.busload; "
            "hal.wire.encode_torque_command((1.0, 2.0, 3.0), 0); "
            "print(sorted(m for m in ('can', 'cantools') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"
