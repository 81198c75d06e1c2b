"""E2E profile 2: CRC against cantools, and the receiver catches corrupt, repeated,
out-of-sequence, missing and misrouted frames."""

from __future__ import annotations

import pytest
from cantools.autosar import compute_profile2_crc
from hypothesis import given
from hypothesis import strategies as st

from rtloop.hal.wire.codec import CODECS
from rtloop.hal.wire.e2e import FRESH, E2EReceiver, E2EStatus, crc_ok, e2e_crc, next_counter
from rtloop.hal.wire.layout import FRAMES, frame_spec

NAMES = sorted(FRAMES)


def sample(name: str, counter: int) -> bytes:
    """A valid frame: all-zero signals except the counter (the CRC does not depend on it)."""
    spec = FRAMES[name]
    raw = [0] * len(spec.signals)
    raw[1] = counter
    return CODECS[name].pack(raw)


@given(payload=st.binary(min_size=2, max_size=8), data_id=st.integers(0, 255))
def test_crc_equals_cantools_profile2(payload: bytes, data_id: int) -> None:
    assert e2e_crc(payload, data_id) == compute_profile2_crc(payload, data_id)


@pytest.mark.parametrize("name", NAMES)
def test_every_single_bit_flip_is_an_error(name: str) -> None:
    spec = FRAMES[name]
    for counter in range(16):
        good = sample(name, counter)
        assert crc_ok(spec, good)
        for bit in range(8 * spec.length):
            bad = bytearray(good)
            bad[bit // 8] ^= 1 << (bit % 8)
            rx = E2EReceiver.for_frame(name, max_delta_counter=3)
            assert rx.check(bytes(bad)) is E2EStatus.ERROR, (counter, bit)


@pytest.mark.parametrize("sent_as", NAMES)
def test_misrouted_frame_is_an_error_under_every_other_id(sent_as: str) -> None:
    for received_as in NAMES:
        if received_as == sent_as:
            continue
        for counter in range(16):
            rx = E2EReceiver.for_frame(received_as, max_delta_counter=14)
            assert rx.check(sample(sent_as, counter)) is E2EStatus.ERROR, (received_as, counter)


def test_sequence_classification_and_counts() -> None:
    rx = E2EReceiver.for_frame("TORQUE_CMD", max_delta_counter=3)
    frames = [sample("TORQUE_CMD", c) for c in range(16)]
    got = [rx.check(frames[0]), rx.check(frames[1]), rx.check(frames[1]), rx.check(None),
           rx.check(frames[4]), rx.check(frames[9]), rx.check(frames[10]),
           rx.check(frames[10][:-1])]
    assert got == [E2EStatus.INITIAL, E2EStatus.OK, E2EStatus.REPEATED, E2EStatus.NO_NEW_DATA,
                   E2EStatus.OK_SOME_LOST, E2EStatus.WRONG_SEQUENCE, E2EStatus.OK,
                   E2EStatus.ERROR]
    c = rx.counts
    assert (c.initial, c.ok, c.repeated, c.no_new_data, c.ok_some_lost, c.wrong_sequence,
            c.error, c.lost_frames) == (1, 2, 1, 1, 1, 1, 1, 2)
    assert rx.last_counter == 10


def test_counter_wraps_from_15_to_0() -> None:
    rx = E2EReceiver.for_frame(frame_spec(0x111), max_delta_counter=1)
    counter = 13
    rx.check(sample("JOINT1_STATE", counter))
    for _ in range(5):
        counter = next_counter(counter)
        assert rx.check(sample("JOINT1_STATE", counter)) is E2EStatus.OK
    assert counter == 2


def test_a_stuck_sender_is_repeated_not_fresh() -> None:
    rx = E2EReceiver.for_frame("READING_HEADS", max_delta_counter=2)
    frame = sample("READING_HEADS", 6)
    statuses = [rx.check(frame) for _ in range(4)]
    assert statuses[0] in FRESH
    assert statuses[1:] == [E2EStatus.REPEATED] * 3
    assert not FRESH & set(statuses[1:])


def test_reset_makes_the_next_frame_initial() -> None:
    rx = E2EReceiver.for_frame("WHEEL_CMD", max_delta_counter=1)
    rx.check(sample("WHEEL_CMD", 0))
    rx.reset()
    assert rx.check(sample("WHEEL_CMD", 0)) is E2EStatus.INITIAL


@pytest.mark.parametrize(("args", "match"), [
    ((list(range(15)), 1, 8), "data_id_list must be 16"),
    ((list(range(16)), 0, 8), "max_delta_counter = 0"),
    ((list(range(16)), 15, 8), "max_delta_counter = 15"),
    ((list(range(16)), 1, 1), "length = 1"),
    (([256] + list(range(15)), 1, 8), "0..255"),
])
def test_receiver_rejects_bad_configuration(args: tuple[list[int], int, int],
                                            match: str) -> None:
    with pytest.raises(ValueError, match=match):
        E2EReceiver(*args)
