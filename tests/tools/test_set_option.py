"""``--set section.key=value`` on every command that reads the TOML (``--config``)."""

from __future__ import annotations

import json

import pytest

from rtloop.tools.cli import build_parser, main


def _commands_with_config() -> list[str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return sorted(name for name, p in sub.choices.items()  # type: ignore[union-attr]
                  if any("--config" in a.option_strings for a in p._actions))


def test_every_command_that_reads_the_toml_takes_set():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    names = _commands_with_config()
    assert {"run", "casestudy", "gains", "fixedpoint", "firmware"} <= set(names)
    for name in names:
        p = sub.choices[name]  # type: ignore[index]
        assert any("--set" in a.option_strings for a in p._actions), name


def test_set_changes_what_gains_checks(capsys):
    assert main(["gains", "--json", "--set", "controller.gamma=0.5"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["gains"]["gamma"] == 0.5
    eq21 = next(c for c in report["conditions"] if c["name"] == "eq21")
    assert eq21["value"] == 0.5 and eq21["holds"]


@pytest.mark.parametrize("argv", [
    ["gains", "--set", "controller.gama=0.5"],
    ["run", "--hal", "sim://tomei3", "--controller", "apd", "--set", "controller.gamma=x"],
    ["casestudy", "--out", "/tmp/never", "--set", "nosuch.key=1"],
])
def test_a_bad_set_is_one_line_and_exit_2(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--set" in err


def test_run_logs_the_overrides_and_uses_them(tmp_path, capsys):
    from rtloop.hal.log import load_log

    log = tmp_path / "run.npz"
    assert main(["run", "--hal", "sim://tomei3?payload_kg=0&initial_error_mm=24",
                 "--controller", "apd", "--duration", "1", "--log", str(log), "--quiet",
                 "--set", "controller.beta=1000"]) == 0
    _, meta = load_log(log)
    assert meta["set"] == ["controller.beta=1000"]
    fast = meta["summary"]["final_payload_estimate_kg"]
    assert main(["run", "--hal", "sim://tomei3?payload_kg=0&initial_error_mm=24",
                 "--controller", "apd", "--duration", "1", "--log", str(log), "--quiet"]) == 0
    _, meta = load_log(log)
    slow = meta["summary"]["final_payload_estimate_kg"]
    assert abs(fast) < abs(slow)  # beta x 10 learns the true 0 kg payload faster
