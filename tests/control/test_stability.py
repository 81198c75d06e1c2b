"""The bounds of Theorems 2-5 against closed-form values for the arm of eq. (36)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rtloop.control.config import load_config
from rtloop.control.stability import check_conditions, compute_bounds
from rtloop.tools.cli import main

CONFIG = load_config()


@pytest.fixture(scope="module")
def report():
    return check_conditions(CONFIG)


def test_bounds_match_closed_forms(report):
    b = report["bounds"]
    b1, b2 = CONFIG.robot.params.at_payload(5.0)[8:]
    # ||de/dq|| is largest where sin q2 = sin(q2 + q3) = 1
    assert math.isclose(b["m1"], np.linalg.norm([[b1 + b2, b2], [b2, b2]], 2), rel_tol=1e-6)
    # B11 >= a1 (the quadratic form in (c2, c23) is positive definite), reached at c2 = c23 = 0
    assert math.isclose(b["lambda_min_b"], 23.380, rel_tol=1e-9)
    a = CONFIG.robot.params.at_payload(5.0)
    block = np.array([[a[4] + a[3], a[5] + a[6]], [a[5] + a[6], a[7]]])  # q3 = 0
    assert math.isclose(b["lambda_max_b"], np.linalg.eigvalsh(block)[-1], rel_tol=1e-6)
    assert 10.0 < b["k_c"] < 20.0


def test_paper_gains_satisfy_theorems_2_3_but_not_eq_21(report):
    cond = {c["name"]: c for c in report["conditions"]}
    assert cond["theorem2"]["holds"] and cond["theorem3"]["holds"]
    b = report["bounds"]
    first = 2 * b["lambda_max_b"] / math.sqrt(b["lambda_min_b"] * 1e4)
    assert math.isclose(cond["eq21"]["bound"], first, rel_tol=1e-12)  # the first term dominates
    assert 0.38 < cond["eq21"]["bound"] < 0.40
    assert not cond["eq21"]["holds"]  # the paper's gamma = 0.1 is a quarter of the bound


def test_a_large_enough_gamma_satisfies_eq_21():
    from dataclasses import replace
    cfg = replace(CONFIG, controller=replace(CONFIG.controller, gamma=0.5))
    cond = {c["name"]: c for c in check_conditions(cfg, compute_bounds(CONFIG))["conditions"]}
    assert cond["eq21"]["holds"]


def test_gains_command_prints_a_report_and_json(capsys):
    assert main(["gains", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert {c["name"] for c in data["conditions"]} == {"theorem2", "theorem3", "eq21", "eq30"}
    assert main(["gains"]) == 0
    out = capsys.readouterr().out
    assert "HOLDS  theorem2" in out and "FAILS  eq21" in out and "short by" in out
