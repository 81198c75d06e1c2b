"""Dependency direction: control/ never imports the HAL; only hal.can_* import python-can."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def test_control_is_pure() -> None:
    for path in (ROOT / "control").rglob("*.py"):
        bad = _imports(path) & {"hal", "tools", "firmware_sim", "can", "serial"}
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_only_the_can_backend_imports_can() -> None:
    for path in (ROOT / "hal").rglob("*.py"):
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith(("hal/can_", "hal/wire/")):
            continue
        bad = _imports(path) & {"can", "serial", "cantools"}
        assert not bad, f"{rel} imports {bad}"


def test_the_loop_core_does_not_import_tools() -> None:
    for path in list((ROOT / "hal").glob("*.py")) + list((ROOT / "firmware_sim").glob("*.py")):
        assert "tools" not in _imports(path), path.name
