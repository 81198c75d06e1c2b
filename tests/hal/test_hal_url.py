"""Backend URLs: parsed before any I/O, errors restate the grammar."""

from __future__ import annotations

import subprocess
import sys

import pytest

from rtloop.hal import url as url_module
from rtloop.hal.errors import HalConfigError
from rtloop.hal.sim import SimBackend, SimSettings
from rtloop.hal.url import REGISTRY, Registration, parse_url, split_url


def test_split_url() -> None:
    p = split_url("sim://tomei3?payload_kg=0&seed=1")
    assert (p.scheme, p.target, p.options) == ("sim", "tomei3", (("payload_kg", "0"),
                                                                 ("seed", "1")))
    assert split_url("slcan:///dev/ttyACM0?bitrate=1000000").target == "/dev/ttyACM0"
    assert split_url("socketcan://vcan0").target == "vcan0"
    assert split_url("virtual://bench").target == "bench"


def test_sim_settings_from_url() -> None:
    cls, s = parse_url("sim://tomei3?payload_kg=0&initial_error_mm=412&seed=3&noise_rad=1e-5"
                       "&counts_per_rev=4096&stale_at_s=1&stale_cycles=4&step_s=0.0005")
    assert cls is SimBackend
    assert s == SimSettings("tomei3", payload_kg=0.0, initial_error_mm=412.0, seed=3,
                            noise_rad=1e-5, counts_per_rev=4096, stale_at_s=1.0,
                            stale_cycles=4, step_s=0.0005)
    _, q = parse_url("sim://tomei3?q_init=0,0.5,-1")
    assert q.q_init_rad == (0.0, 0.5, -1.0) and q.payload_kg is None


@pytest.mark.parametrize("url, match", [
    ("tomei3", "malformed"),
    ("ftp://x", "unknown scheme 'ftp'"),
    ("sim://tomei3?payload_kg=0&payload_kg=1", "given twice"),
    ("sim://tomei3?payload=0", r"unknown option\(s\) \['payload'\]"),
    ("sim://puma560", "unknown model 'puma560'"),
    ("sim://tomei3?payload_kg=-1", "payload_kg='-1' is out of range"),
    ("sim://tomei3?payload_kg=heavy", "is not a number"),
    ("sim://tomei3?seed=1.5", "is not an integer"),
    ("sim://tomei3?q_init=1,2", "expected 3"),
    ("sim://tomei3?q_init=0,0,0&initial_error_mm=24", "not both"),
    ("sim://tomei3?stale_cycles=3", "needs stale_at_s"),
    ("sim://tomei3?flag", "bad option list"),
])
def test_bad_urls_are_rejected_with_the_grammar(url: str, match: str) -> None:
    with pytest.raises(HalConfigError, match=match) as info:
        parse_url(url)
    assert isinstance(info.value, ValueError)
    text = str(info.value)
    assert "\n" not in text
    assert "sim://" in text and ("grammar" in text or "SCHEME://" in text)


def test_registered_but_absent_backend_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    absent = Registration("socketcan", "arm", "rtloop.hal.not_built_here:CanBackend",
                          "socketcan://CH")
    monkeypatch.setattr(url_module, "REGISTRY", (absent, *REGISTRY))
    with pytest.raises(HalConfigError, match="socketcan:// is registered but its backend "
                                             "rtloop.hal.not_built_here is not installed"):
        parse_url("socketcan://vcan0")


def test_sim_does_not_import_python_can() -> None:
    code = ("import sys\nfrom rtloop.hal.clock import SteppedClock\nfrom rtloop.hal.url import open_backend\n"
            "from rtloop.hal.session import run_session\nimport rtloop.tools.run\n"
            "with open_backend('sim://tomei3', SteppedClock()) as b:\n    b.read()\n"
            "bad = sorted(m for m in sys.modules if m == 'can' or m.startswith('can.')"
            " or m == 'serial')\nassert not bad, bad\n")
    subprocess.run([sys.executable, "-c", code], check=True)
