"""Regenerate track.json: a 12 m loop (two 6 m segments) with a 3 m branch.

    python examples/agv_loop_with_branch/make_track.py

The loop is loop_east (cells 0-599) then loop_west (600-1199), whose end joins loop_east's
start again; the branch (1200-1499) leaves at the end of loop_east. Each segment uses its own
range of one m-sequence, so no window of n bits repeats anywhere, and no window straddling a
junction decodes to a position on another segment (checked by build_track).
"""

from pathlib import Path

from rtloop.agv.layout import build_track
from rtloop.agv.manifest import write_manifest

HERE = Path(__file__).resolve().parent

if __name__ == "__main__":
    track = build_track([6.0, 6.0, 3.0], 0.01, junctions=[(0, 1), (1, 0), (0, 2)],
                        names=["loop_east", "loop_west", "branch"])
    write_manifest(track, HERE / "track.json")
    print(f"n={track.n} cells={track.cells} segments={[s.name for s in track.segments]}"
          f" -> {HERE / 'track.json'}")
