"""NavigatorSettings: every threshold is validated, naming the field, the value and the range."""

from __future__ import annotations

import dataclasses
import math

import pytest

from rtloop.agv import navigator
from rtloop.agv.layout import build_track
from rtloop.agv.nav_settings import NavigatorSettings
from rtloop.agv.path import build_path
from rtloop.agv.vehicle import VehicleConfig

FLOATS = [f.name for f in dataclasses.fields(NavigatorSettings) if f.type in ("float", float)]
MAY_BE_ZERO = {"seek_margin_m", "seek_drift_per_m", "obstacle_clearance_m"}


def test_every_setting_carries_its_unit_or_is_a_count() -> None:
    units = ("_m", "_m_s", "_m_s2", "_rad", "_rad_s", "_s", "_1_s", "_per_m", "_cells")
    for f in dataclasses.fields(NavigatorSettings):
        assert f.name.endswith(units) or f.name in ("detour_side", "start_orientation",
                                                    "acquire_reads", "reapproach_retries"), f.name


def test_the_old_import_path_still_works() -> None:
    assert navigator.NavigatorSettings is NavigatorSettings


@pytest.mark.parametrize("name", FLOATS)
@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf])
def test_negative_or_non_finite_values_are_refused(name: str, bad: float) -> None:
    with pytest.raises(ValueError, match=rf"NavigatorSettings\.{name}={bad!r} must be a finite"
                                         r" number in [\[(]0, "):
        NavigatorSettings(**{name: bad})


@pytest.mark.parametrize("name", [n for n in FLOATS if n not in MAY_BE_ZERO])
def test_zero_is_refused_where_it_makes_no_sense(name: str) -> None:
    with pytest.raises(ValueError, match=rf"{name}=0\.0 must be a finite number in \(0, "):
        NavigatorSettings(**{name: 0.0})


@pytest.mark.parametrize("name", sorted(MAY_BE_ZERO))
def test_zero_is_allowed_where_it_means_none(name: str) -> None:
    assert getattr(NavigatorSettings(**{name: 0.0}), name) == 0.0


@pytest.mark.parametrize("kw,match", [
    ({"seek_drift_per_m": 1.0}, r"seek_drift_per_m=1\.0 must be a finite number in \[0, 1\)"),
    ({"stop_tolerance_cells": 0.5}, r"stop_tolerance_cells=0\.5 .* in \(0, 0\.5\)"),
    ({"reapproach_cells": 0.05}, r"reapproach_cells=0\.05 must exceed stop_tolerance_cells"),
    ({"acquire_reads": 0}, r"acquire_reads=0 must be an integer >= 1"),
    ({"acquire_reads": 2.5}, r"acquire_reads=2\.5 must be an integer >= 1"),
    ({"reapproach_retries": -1}, r"reapproach_retries=-1 must be an integer >= 0"),
    ({"detour_side": 0}, r"detour_side=0 must be \+1 or -1"),
    ({"start_orientation": 2}, r"start_orientation=2 must be \+1 or -1"),
    ({"cruise_m_s": "fast"}, r"cruise_m_s='fast' must be a finite number"),
])
def test_ranges_and_counts(kw: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        NavigatorSettings(**kw)  # type: ignore[arg-type]


def test_the_error_names_the_default() -> None:
    with pytest.raises(ValueError, match=r"the default is 0\.05"):
        NavigatorSettings(guide_lost_m=-0.05)


@pytest.mark.parametrize("kw,closed,match", [
    ({"align_window_m": 0.02}, False, r"align_window_m=0\.02 m must exceed the tape width plus"
                                      r" the spot \(0\.026 m\)"),
    ({"cruise_m_s": 0.7}, False, r"cruise_m_s=0\.7 m/s must be at most the wheel speed limit"),
    ({"overshoot_window_m": 3.0}, True, r"overshoot_window_m=3\.0 m must be below half the "
                                        r"loop \(2 m\)"),
])
def test_settings_that_do_not_fit_the_vehicle_are_refused_by_the_navigator(
        kw: dict[str, float], closed: bool, match: str) -> None:
    track = build_track([4.0], 0.01, closed=closed)
    path = build_path("stadium" if closed else "line", 4.0, closed, 0.5)
    with pytest.raises(ValueError, match=match):
        navigator.Navigator(track, path, VehicleConfig(), NavigatorSettings(**kw))


def test_docs_list_every_setting_with_its_default() -> None:
    from pathlib import Path

    doc = (Path(__file__).parents[2] / "docs" / "agv-vehicle.md").read_text()
    for f in dataclasses.fields(NavigatorSettings):
        row = next((ln for ln in doc.splitlines() if ln.startswith(f"| `{f.name}` |")), None)
        assert row is not None, f"docs/agv-vehicle.md lists no row for {f.name}"
        assert float(row.split("|")[2]) == f.default, row
