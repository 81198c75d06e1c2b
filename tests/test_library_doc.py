"""The code of docs/library.md runs as written: every ```python block, in order, in one
namespace (each block builds on the ones before), in a temporary directory."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[1] / "docs" / "library.md"


def _blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)


def test_the_page_has_the_three_examples():
    text = DOC.read_text()
    for heading in ("## A plant and a controller, stepped by hand", "## A model of your own",
                    "## A run through the HAL, and its log read back"):
        assert heading in text
    assert len(_blocks()) >= 5


def test_every_example_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                            capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": "library_doc"}
    for i, block in enumerate(_blocks()):
        try:
            exec(compile(block, f"{DOC.name}[block {i}]", "exec"), namespace)
        except Exception as exc:  # noqa: BLE001 - name the block that failed
            raise AssertionError(f"docs/library.md block {i} failed: {exc!r}\n{block}") from exc
    out = capsys.readouterr().out
    assert "position_rad has 2 entries: expected 3" in out  # the error the page shows
    assert (tmp_path / "run.npz").is_file()
