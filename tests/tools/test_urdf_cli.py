"""URDF arms from the command line: Tomei's arm as a URDF reproduces the closed form's case
study and bounds, and the adaptive PD regulates the Franka Panda on sim://arm."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rtloop.tools.cli import main

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
TOMEI_URDF = str(EXAMPLES / "tomei3_urdf.toml")
PAPER = str(EXAMPLES / "paper_arm.toml")
PANDA = str(EXAMPLES / "panda.toml")


def _numbers(tree, path=""):
    """(path, value) of every number or None in a JSON tree."""
    if isinstance(tree, dict):
        for key, sub in tree.items():
            yield from _numbers(sub, f"{path}.{key}")
    elif tree is None or (isinstance(tree, (int, float)) and not isinstance(tree, bool)):
        yield path, tree


def test_casestudy_through_the_urdf_gives_the_closed_form_metrics_within_1_percent(tmp_path):
    # 10 s: every metric stays above rounding noise (the PD's error is 2e-11 mm at 10 s)
    for name, config in (("urdf", TOMEI_URDF), ("closed", PAPER)):
        assert main(["casestudy", "--config", config, "--out", str(tmp_path / name),
                     "--duration", "10"]) == 0
    urdf = json.loads((tmp_path / "urdf" / "metrics.json").read_text())["scenarios"]
    closed = json.loads((tmp_path / "closed" / "metrics.json").read_text())["scenarios"]
    pairs = list(zip(_numbers(urdf), _numbers(closed)))
    assert len(pairs) > 100
    for (path, got), (path_c, want) in pairs:
        assert path == path_c
        if want is None or got is None:
            assert got == want, path  # "never settles" in both
        else:
            assert got == pytest.approx(want, rel=0.01), path


def test_gains_through_the_urdf_gives_the_closed_form_bounds_within_1_percent(capsys):
    reports = {}
    for name, config in (("urdf", TOMEI_URDF), ("closed", PAPER)):
        assert main(["gains", "--config", config, "--json"]) == 0
        reports[name] = json.loads(capsys.readouterr().out)
    for key, want in reports["closed"]["bounds"].items():
        assert reports["urdf"]["bounds"][key] == pytest.approx(want, rel=0.01), key
    for got, want in zip(reports["urdf"]["conditions"], reports["closed"]["conditions"]):
        assert got["holds"] == want["holds"]
        assert got["bound"] == pytest.approx(want["bound"], rel=0.01)
    assert "sampled configurations" in reports["urdf"]["bounds_method"]
    assert "grid" in reports["closed"]["bounds_method"]


def test_gains_of_the_panda_are_numerical_and_say_so(capsys):
    assert main(["gains", "--config", PANDA]) == 0
    out = capsys.readouterr().out
    assert "bounds: numerical: 400 sampled configurations in the joint limits, then local " \
           "maximisation" in out
    # the documented rule (docs/urdf.md) makes Theorems 2, 3 and eq. (21) hold
    for name in ("theorem2", "theorem3", "eq21"):
        assert any(line.strip().startswith(f"HOLDS  {name}") for line in out.splitlines())


def _final(log: Path) -> tuple[float, float]:
    d = np.load(log)
    return float(d["error_mm"][-1]), float(d["payload_estimate_kg"][-1])


def test_adaptive_pd_regulates_the_panda_with_an_unknown_payload(tmp_path, capsys):
    runs = {}
    for controller in ("apd", "pd"):
        log = tmp_path / f"{controller}.npz"
        assert main(["run", "--config", PANDA, "--hal", "sim://arm?payload_kg=2",
                     "--controller", controller, "--duration", "10", "--quiet",
                     "--log", str(log)]) == 0
        runs[controller] = _final(log)
    capsys.readouterr()
    error, estimate = runs["apd"]
    assert error < 0.1 and estimate == pytest.approx(2.0, rel=0.02)
    # the PD with the nominal (payload-free) gravity keeps the sag the payload causes
    assert runs["pd"][0] > 50 * error and math.isnan(runs["pd"][1])


def test_sim_arm_of_tomei3_urdf_is_sim_tomei3_of_the_paper(tmp_path, capsys):
    finals = []
    for config, url in ((TOMEI_URDF, "sim://arm"), (PAPER, "sim://tomei3")):
        log = tmp_path / f"{url[6:]}.npz"
        assert main(["run", "--config", config, "--hal",
                     f"{url}?payload_kg=0&initial_error_mm=412", "--controller", "apd",
                     "--duration", "3", "--quiet", "--log", str(log)]) == 0
        finals.append(_final(log))
    capsys.readouterr()
    assert finals[0][0] == pytest.approx(finals[1][0], rel=1e-3)
    assert finals[0][1] == pytest.approx(finals[1][1], abs=1e-3)


@pytest.mark.parametrize("config, url, controller, message", [
    (TOMEI_URDF, "sim://tomei3", "apd",
     "sim://tomei3 is the paper's 3-joint arm; tomei3_urdf.toml's robot is [robot] model = "
     "'urdf' with 3 joints: use sim://arm"),
    (PANDA, "sim://arm?q_init=0,0,0", "apd", "sim://arm: q_init has 3 angles: the robot has 7"),
    (TOMEI_URDF, "sim://arm", "apd_fixed",
     "controller 'apd_fixed' (the fixed-point laws): available for [robot] model = 'tomei3' only"),
])
def test_mismatched_robot_and_backend_is_one_clear_error(config, url, controller, message,
                                                         capsys):
    assert main(["run", "--config", config, "--hal", url, "--controller", controller,
                 "--duration", "1", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_setpoint_takes_one_angle_per_joint_of_the_configured_robot(capsys):
    assert main(["run", "--config", PANDA, "--hal", "sim://arm", "--controller", "pd",
                 "--setpoint", "0,0.5,-1", "--quiet"]) == 2
    assert ("--setpoint 0,0.5,-1: 3 angles, but the robot of panda.toml has 7 joints"
            in capsys.readouterr().err)
    assert main(["run", "--config", PANDA, "--hal", "sim://arm", "--controller", "pd",
                 "--setpoint", "0,-0.5,0,-2,0,1.5,0.7", "--duration", "0.05", "--quiet"]) == 0


def test_a_tracking_law_follows_a_quintic_on_the_panda(tmp_path, capsys):
    # the tracking law's regressor and theta^(0) come from Pinocchio; the summary's tracking
    # error is measured with the Panda's own forward kinematics
    log = tmp_path / "track.npz"
    code = main(["run", "--config", PANDA, "--hal", "sim://arm?payload_kg=0", "--controller",
                 "tracking", "--trajectory", "quintic:T=1,to=0.1,0.2,0.1,-1.5,0.1,1.8,0.7",
                 "--duration", "1.5", "--quiet", "--log", str(log)])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "tracking error" in out and "summary failed" not in out
    from rtloop.hal.log import load
    err = load(log)["tracking_error_mm"]
    assert np.isfinite(err).all() and err.max() < 50.0
