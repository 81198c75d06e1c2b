"""A fresh copy of the project installed (not editable) in a new venv, as a new user has it.

Shared by the README tour and the packaging tests (session scope: one pip install per test
run). The venv also holds python-control (the PyPI distribution ``control``), whose top-level
package has the name of our ``control/`` folder: rtloop must work beside it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class FreshInstall:
    project: Path   # the copy of the tracked files
    venv: Path

    @property
    def env(self) -> dict[str, str]:
        env = {**os.environ, "PATH": f"{self.venv / 'bin'}{os.pathsep}{os.environ['PATH']}"}
        env.pop("PYTHONPATH", None)  # the installed package, not this checkout
        env.pop("VIRTUAL_ENV", None)
        return env

    @property
    def python(self) -> str:
        return str(self.venv / "bin" / "python")


def copy_project(dest: Path) -> None:
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True
                           ).stdout.decode().split("\0")
    for name in filter(None, files):
        src = ROOT / name
        if src.is_file():  # a file deleted in the work tree but not yet in git is skipped
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)


def make_fresh_install(base: Path) -> FreshInstall:
    project, venv = base / "rtloop", base / "venv"
    copy_project(project)
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    subprocess.run([str(venv / "bin" / "pip"), "install", "--quiet", str(project), "control"],
                   check=True, timeout=900)
    return FreshInstall(project, venv)
