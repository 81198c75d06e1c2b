"""The fixed-point case study reaches the float case study's conclusions (Section VI).

Adaptive PD in the mismatch scenarios (fig3, fig4: nominal 5 kg, true 0 kg): end-effector
error below 0.01 mm and payload estimate within 0.05 kg of the truth by t = 20 s. PD with
the nominal payload: the steady-state error (eq. 15) within 1% of the float value.
At 2^20 counts/rev the error left by the position quantization is ~0.003 mm (half a count,
6e-6 rad, times ~1.1 m of lever arm at most), so the 0.01 mm target is met with margin.
"""

from __future__ import annotations

import pytest

from rtloop.control.casestudy import SCENARIOS, metrics, run_scenario
from rtloop.control.config import load_config
from rtloop.control.fixed import make_fixed_regulator

CONFIG = load_config()
FIG = {s.name: s for s in SCENARIOS}
DURATION_S = 20.0




@pytest.mark.slow
@pytest.mark.parametrize("fig", ["fig3", "fig4"])
def test_adaptive_pd_meets_the_targets_in_the_mismatch_scenarios(fig):
    result, err = run_scenario(CONFIG, FIG[fig], "apd", DURATION_S, factory=make_fixed_regulator)
    m = metrics(result, err)
    assert m["error_mm"]["20"] < 0.01
    assert err[-1000:].max() < 0.01            # and it stays there over the last second
    assert abs(m["payload_estimate_kg"] - FIG[fig].true_payload_kg) < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("fig", ["fig3", "fig4"])
def test_pd_steady_state_error_matches_the_float_value_within_one_percent(fig):
    fixed, err_fixed = run_scenario(CONFIG, FIG[fig], "pd", DURATION_S,
                                    factory=make_fixed_regulator)
    _, err_float = run_scenario(CONFIG, FIG[fig], "pd", DURATION_S)
    assert err_float[-1] > 1.0  # the wrong payload leaves a visible error (~3.1 mm)
    assert err_fixed[-1] == pytest.approx(err_float[-1], rel=0.01)


@pytest.mark.slow
def test_adaptive_pd_keeps_the_right_payload_when_it_starts_right():
    result, err = run_scenario(CONFIG, FIG["fig2"], "apd", DURATION_S,
                               factory=make_fixed_regulator)
    m = metrics(result, err)
    assert m["error_mm"]["20"] < 0.01 and abs(m["payload_estimate_kg"] - 5.0) < 0.05
    assert result.payload_estimate_kg[-1] == pytest.approx(5.0, abs=1e-3)


@pytest.mark.slow
def test_the_metrics_schema_is_the_float_one():
    fixed, err_fixed = run_scenario(CONFIG, FIG["fig1"], "pid_g", 2.0, factory=make_fixed_regulator)
    flt, err_float = run_scenario(CONFIG, FIG["fig1"], "pid_g", 2.0)
    a, b = metrics(fixed, err_fixed), metrics(flt, err_float)
    assert a.keys() == b.keys() and a["error_mm"].keys() == b["error_mm"].keys()
    assert a["peak_torque_nm"] == pytest.approx(b["peak_torque_nm"], abs=0.01)
