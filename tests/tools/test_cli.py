"""The command line as a user meets it: help with examples, one-line errors, --verbose."""

from __future__ import annotations

import subprocess
import sys

import pytest

from rtloop.tools.cli import SUBCOMMANDS, main

AGV_ACTIONS = ("track", "decode", "drive")
COMMANDS = [[c] for c in SUBCOMMANDS] + [["agv", a] for a in AGV_ACTIONS]


@pytest.mark.parametrize("argv", COMMANDS, ids=" ".join)
def test_every_command_has_help_with_examples(argv, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([*argv, "--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    assert "examples:" in out and "rtloop " in out.split("examples:")[1]


def test_errors_are_one_line_and_verbose_shows_the_traceback(tmp_path):
    bad = tmp_path / "arm.toml"
    bad.write_text("[robot]\nmodel = 'tomei3'\n")
    cmd = [sys.executable, "-m", "rtloop.tools.cli"]
    plain = subprocess.run([*cmd, "gains", "--config", str(bad)], capture_output=True, text=True)
    assert plain.returncode == 2
    lines = plain.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rtloop gains: error: arm.toml:")
    for argv in (["--verbose", "gains"], ["gains", "--verbose"]):
        loud = subprocess.run([*cmd, *argv, "--config", str(bad)], capture_output=True, text=True)
        assert loud.returncode == 2 and "Traceback" in loud.stderr, argv


def test_missing_file_error_says_what_to_do(capsys):
    assert main(["gains", "--config", "/no/such/arm.toml"]) == 2
    err = capsys.readouterr().err
    assert "No such file" in err and "give the path of a TOML file" in err


def test_file_errors_name_the_file_and_the_command_with_its_action(capsys, tmp_path):
    missing = tmp_path / "none.mcap"
    assert main(["export", str(missing), "--npz", str(tmp_path / "x.npz")]) == 2
    assert capsys.readouterr().err == f"rtloop export: error: {missing}: No such file or " \
                                      "directory\n"
    assert main(["agv", "drive", "--track", str(tmp_path / "t.json"), "--destination-m", "3",
                 "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rtloop agv drive: error: ") and "Errno" not in err
