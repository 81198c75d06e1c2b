"""Track layout, window uniqueness, lookup vs the sequential oracle, segments, manifest."""

from __future__ import annotations

import json
import math
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from agv_strategies import tracks
from hypothesis import given, settings
from hypothesis import strategies as st

from rtloop.agv.artwork import ArtworkStyle, all_tiles
from rtloop.agv.layout import build_track, cells_for_length
from rtloop.agv.lfsr import Lfsr, windows
from rtloop.agv.manifest import from_manifest, load_manifest, to_manifest, write_manifest
from rtloop.agv.track import NOT_ON_TRACK, Segment, Track


@pytest.mark.parametrize("n", range(2, 13))
def test_every_window_unique_and_lookup_equals_oracle_exhaustively(n: int) -> None:
    lfsr = Lfsr.from_table(n)
    track = Track(lfsr, 0.01, (Segment("A", 0, lfsr.period + n - 1, 0),))
    w = windows(track.code, n)
    assert len(np.unique(w)) == len(w) == lfsr.period
    for p in range(lfsr.period):
        assert track.decode_window(int(w[p])) == p
        if n <= 10:
            assert lfsr.sequential_position(int(w[p])) == p


@lru_cache(maxsize=None)
def full_track(n: int) -> Track:
    return build_track([((1 << n) + n - 2) * 0.001], 0.001)


@settings(max_examples=30, deadline=None)
@given(st.integers(13, 20), st.integers(0, 1 << 20))
def test_lookup_decodes_sampled_windows_for_large_n(n: int, p: int) -> None:
    track = full_track(n)
    assert track.n == n
    p %= track.cells - n + 1
    assert track.decode_window(track.window_at(p)) == p


@settings(max_examples=20, deadline=None)
@given(st.integers(13, 15), st.integers(0, 1 << 15))
def test_lookup_equals_sequential_oracle_sampled(n: int, p: int) -> None:
    track = full_track(n)
    p %= track.cells - n + 1
    assert track.lfsr.sequential_position(track.window_at(p)) == p


def test_design_picks_smallest_n_and_petriu_example() -> None:
    track = build_track([160.0], 0.01)
    assert track.n == 14 and track.cells == 16_000
    assert cells_for_length(1.0, 0.01) == 100 and cells_for_length(1.001, 0.01) == 101
    assert build_track([(15 + 3) * 0.01], 0.01).n == 4  # 15 windows in 18 cells
    assert build_track([(15 + 4) * 0.01], 0.01).n == 5


@settings(max_examples=40, deadline=None)
@given(tracks())
def test_windows_on_track_decode_to_their_cell(track: Track) -> None:
    table = track.lookup_table
    for i, seg in enumerate(track.segments):
        w = track.segment_windows(i)
        assert np.array_equal(table[w], seg.first_cell + np.arange(len(w)))
        if not track.closed:
            for j in range(0, len(w), max(1, len(w) // 20)):
                p = track.lfsr.sequential_position(int(w[j]))
                assert p is not None and track.cell_of_sequence_position(p) == seg.first_cell + j
    assert np.count_nonzero(table != NOT_ON_TRACK) == sum(
        len(track.segment_windows(i)) for i in range(len(track.segments)))


@settings(max_examples=40, deadline=None)
@given(tracks(kinds=("segments",)))
def test_no_junction_window_decodes_to_any_segment(track: Track) -> None:
    assert track.junctions
    for a, b in track.junctions:
        for w in track.junction_windows(a, b):
            assert track.decode_window(int(w)) is None


def test_segment_map_and_locate() -> None:
    track = build_track([1.0, 0.5], 0.01, names=["main", "spur"])
    loc = track.locate(120)
    assert (loc.segment, loc.name, loc.offset) == (1, "spur", 20)
    assert math.isclose(loc.metres, 0.205)
    seg = track.segments[1]
    assert track.cell_of_sequence_position(seg.seq_start + 5) == 105
    with pytest.raises(ValueError, match="valid cells are 0..149"):
        track.locate(150)


def test_levels_follow_the_sync_law() -> None:
    track = build_track([1.0], 0.01)
    for k in range(0, 98):
        before = track.levels_at((k + 0.5) * 0.01 - 1e-6)
        after = track.levels_at((k + 0.5) * 0.01 + 1e-6)
        assert before[0] != after[0]  # an edge at mid-cell
        assert after[1] == before[1] == track.code[k]  # clocking cell k's bit
        assert track.levels_at((k + 0.9) * 0.01)[0] == after[0]  # no edge at cell boundary


def test_closed_loop_needs_even_cells_and_wraps() -> None:
    with pytest.raises(ValueError, match="even count: use q_m="):
        build_track([1.01], 0.01, closed=True)
    loop = build_track([2.0], 0.01, closed=True)
    assert loop.cells == 200 and loop.decode_window(loop.window_at(198)) == 198


def test_manifest_round_trip_and_tamper_detection(tmp_path: Path) -> None:
    track = build_track([2.0, 1.0], 0.02, poly="best")
    path = tmp_path / "track.json"
    write_manifest(track, path)
    data = json.loads(path.read_text())
    for key in ("n", "taps", "convention", "q_m", "segments", "code"):
        assert key in data
    assert len(data["code"]) == track.cells and set(data["code"]) <= {"0", "1"}
    assert load_manifest(str(path)) == track
    data["code"] = ("1" if data["code"][7] == "0" else "0").join(
        (data["code"][:7], data["code"][8:]))
    with pytest.raises(ValueError, match="first difference at cell 7"):
        from_manifest(data)
    bad = to_manifest(track)
    del bad["taps"]
    with pytest.raises(ValueError, match="missing field 'taps'"):
        from_manifest(bad)


def test_artwork_tiles_are_1_to_1_and_labelled() -> None:
    track = build_track([2.1], 0.01)
    tiles = all_tiles(track, ArtworkStyle(tile_length_m=0.25))
    assert len(tiles) == 9
    name, svg = tiles[4]  # cells 100..124, the 1 m mark
    assert name == "tile_A_0005.svg"
    assert 'width="274.000mm"' in svg and 'viewBox="0 0 274.000' in svg  # 250 mm + margins
    assert ">1 m</text>" in svg and "tile 5/9" in svg
    ones = int(track.code[100:125].sum())
    widths = [float(part.split('"')[0]) for part in svg.split('y="36.000" width="')[1:]]
    assert math.isclose(sum(widths), ones * 10.0)
    with pytest.raises(ValueError, match="tile_length_m"):
        ArtworkStyle(tile_length_m=0)
