"""Overflow: proven impossible at construction, or detected, saturated and counted.

In the envelope nothing saturates (the bound tests assert a zero count). Outside it, any
int32 input and any state the law can produce gives int32 torques and a saturation count
that says something was clipped; configurations whose 64-bit sums cannot be bounded are
rejected when the law is built.
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rtloop.control.fixed import FixedConfig, FixedConfigError, make_fixed_regulator
from rtloop.control.fixed.controllers import Term, prove_sum
from rtloop.control.fixed.qformat import INT32_MAX, INT32_MIN, INT64_MAX
from tests.control.fixed.fixed_strategies import CONFIG

int32s = st.integers(INT32_MIN, INT32_MAX)
words = st.tuples(int32s, int32s, int32s)
LAWS = {name: make_fixed_regulator(name, CONFIG, 0.0).law for name in ("pd", "pid_g", "apd")}


@settings(max_examples=300, deadline=None)
@given(words, words, st.integers(-(1 << 62), 1 << 62), st.sampled_from(sorted(LAWS)))
def test_any_int32_input_gives_int32_outputs_and_bounded_states(q, v, seed, name):
    law = LAWS[name]
    state = law.initial_state()
    if name == "apd":
        state = state._replace(payload=max(-law.acc_max, min(law.acc_max, seed)))
    elif name == "pid_g":
        state = state._replace(integral=(seed % law.z_max,) * 3)
    for _ in range(3):
        u, flags, state = law.step(state, q, v)
        assert all(-INT32_MAX <= x <= INT32_MAX for x in u)
        assert all(f in (-1, 0, 1) for f in flags)
    if name == "apd":
        assert abs(state.payload) <= law.acc_max
    if name == "pid_g":
        assert all(abs(z) <= law.z_max for z in state.integral)


def test_an_input_far_outside_the_envelope_is_saturated_and_counted():
    law = LAWS["apd"]
    u, _, state = law.step(law.initial_state(), (INT32_MAX, INT32_MIN, INT32_MAX), (0, 0, 0))
    # saturated at the configured torque limit (4000 N m for the paper's arm; int32 if inf)
    assert state.saturations > 0 and tuple(map(abs, u)) == tuple(law.limits)


def test_the_count_accumulates_in_the_state_and_saturates_itself():
    law = LAWS["pd"]
    state = law.initial_state()
    for _ in range(3):
        _, _, state = law.step(state, (INT32_MAX, 0, 0), (0, 0, 0))
    assert state.saturations == 3 * law.step(law.initial_state(), (INT32_MAX, 0, 0),
                                              (0, 0, 0))[2].saturations
    full = state._replace(saturations=INT32_MAX)
    assert law.step(full, (INT32_MAX, 0, 0), (0, 0, 0))[2].saturations == INT32_MAX


def test_a_product_needing_a_left_shift_into_the_accumulator_is_rejected():
    with pytest.raises(FixedConfigError, match=r"kp\[0\]: its product would need a left shift "
                                               r"of 1 bit\(s\)"):
        make_fixed_regulator("pd", CONFIG, fixed=FixedConfig(accumulator_frac_bits=26))
    make_fixed_regulator("pd", CONFIG, fixed=FixedConfig(accumulator_frac_bits=25))


def test_an_unbounded_sum_is_rejected():
    big = Term.of("x", INT32_MAX, 0)
    assert big.bound == INT32_MAX << 31
    prove_sum("fits", [big.bound, big.bound])
    with pytest.raises(FixedConfigError, match=r"too: the sum of its terms is only bounded by "):
        prove_sum("too", [big.bound] * 3 + [INT64_MAX // 4])


class Probe(int):
    """An int that records the widest two's-complement width of every value computed from it."""

    widest = 0


def _record(value: int) -> Probe:
    bits = (value if value >= 0 else ~value).bit_length() + 1
    Probe.widest = max(Probe.widest, bits)
    return Probe(value)


def _probe_op(name: str):
    base = getattr(int, name)

    def op(self: Probe, *other: int) -> object:
        out = base(self, *other)
        return _record(out) if isinstance(out, int) and not isinstance(out, bool) else out
    return op


for _name in ("__add__", "__radd__", "__sub__", "__rsub__", "__mul__", "__rmul__", "__neg__",
              "__rshift__", "__lshift__", "__floordiv__", "__rfloordiv__", "__mod__", "__and__",
              "__rand__"):
    setattr(Probe, _name, _probe_op(_name))


def _probes(values: tuple[int, ...]) -> tuple[Probe, ...]:
    return tuple(Probe(x) for x in values)


@settings(max_examples=200, deadline=None)
@given(words, words, st.sampled_from(sorted(LAWS)),
       st.sampled_from([0, 1, -1]), st.integers(0, 2))
def test_no_intermediate_needs_more_than_64_bits(q, v, name, state_sign, extreme):
    # Every value computed from the inputs or the state is a Probe and has its width
    # recorded; inputs at the int32 extremes and states at their clamps are the worst case.
    if extreme:
        q = tuple(INT32_MAX if x > 0 else INT32_MIN for x in q)
        v = tuple(INT32_MAX if x > 0 else INT32_MIN for x in v)
    law = LAWS[name]
    state = law.initial_state()
    if name == "apd":
        state = state._replace(payload=Probe(state_sign * law.acc_max))
    elif name == "pid_g":
        state = state._replace(integral=_probes((state_sign * law.z_max,) * 3))
    Probe.widest = 0
    law.step(state, _probes(q), _probes(v))
    assert 32 <= Probe.widest <= 64


def test_the_probe_sees_a_wide_intermediate_even_when_the_result_is_narrow():
    Probe.widest = 0
    x = (Probe(1 << 40) * (1 << 30)) >> 60
    assert x == 1024 and Probe.widest == 72
