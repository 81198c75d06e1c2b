"""Packaging: the source folders install under ``rtloop.*`` and collide with nothing.

Issue 11 measured that ``pip install -e . control`` (python-control, whose top-level package is
also called ``control``) broke every rtloop command. The folders stay at the top of the
repository but install as ``rtloop.control``, ``rtloop.hal``, ...; these tests install a copy of
the project beside python-control in a fresh venv and use both.
"""

from __future__ import annotations

import subprocess
import tomllib
from pathlib import Path

import pytest

from tests.fresh_install import ROOT, FreshInstall

FOLDERS = ("control", "hal", "agv", "firmware_sim", "tools")


def test_every_source_package_is_listed_in_pyproject() -> None:
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
                 ["packages"])
    found = {"rtloop"}
    for folder in FOLDERS:
        for init in (ROOT / folder).rglob("__init__.py"):
            found.add("rtloop." + ".".join(init.parent.relative_to(ROOT).parts))
    assert listed == found


@pytest.mark.slow
def test_rtloop_runs_beside_python_control(fresh_install: FreshInstall, tmp_path: Path) -> None:
    env = fresh_install.env
    probe = ("import control, rtloop.control.config as c\n"
             "assert not control.__file__.startswith(c.__file__.rsplit('/', 2)[0]), "
             "control.__file__\n"
             "assert hasattr(control, 'tf'), 'not python-control'\n"
             "print(control.__version__)\n")
    done = subprocess.run([fresh_install.python, "-c", probe], cwd=tmp_path, env=env,
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    run = subprocess.run(["rtloop", "run", "--hal", "sim://tomei3?initial_error_mm=24",
                          "--controller", "apd", "--duration", "0.2", "--quiet"],
                         cwd=tmp_path, env=env, capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stderr
    assert "completed" in run.stdout
    typed = subprocess.run([fresh_install.python, "-c", "import pathlib, rtloop; print(pathlib."
                            "Path(rtloop.__file__).with_name('py.typed').is_file())"],
                           cwd=tmp_path, env=env, capture_output=True, text=True, check=False)
    assert typed.stdout.strip() == "True", typed.stderr  # PEP 561: the hints are for users
