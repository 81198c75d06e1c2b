"""Dependency direction: in firmware_sim only the python-can port imports `can`."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import firmware_sim

PACKAGE = Path(firmware_sim.__file__).parent
CAN_ALLOWED = {"bus.py"}
NODE_MODULES = {"device.py", "drive.py", "arm_device.py", "node.py", "faults.py",
                "slcan_pty.py", "bus.py", "app.py"}


def roots(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), str(path))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module.split(".")[0])
    return out


def test_only_the_bus_port_imports_python_can() -> None:
    files = sorted(PACKAGE.glob("*.py"))
    assert {p.name for p in files} >= NODE_MODULES
    for path in files:
        r = roots(path)
        if path.name in NODE_MODULES:      # the pty adapter is raw os I/O, not pyserial
            assert "serial" not in r, path.name
        if path.name not in CAN_ALLOWED:
            assert "can" not in r, path.name


def test_node_slcan_and_cli_do_not_load_python_can_at_run_time() -> None:
    code = ("import sys, firmware_sim.node, firmware_sim.slcan_pty, firmware_sim.app, "
            "tools.firmware\n"
            "bad = sorted(m for m in sys.modules if m == 'can' or m.startswith('can.'))\n"
            "assert not bad, bad\n")
    subprocess.run([sys.executable, "-c", code], check=True)
