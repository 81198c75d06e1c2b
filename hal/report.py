"""The end-of-run summary table of ``rtloop run``."""

from __future__ import annotations

from typing import Any

from rtloop.hal.session import SessionResult


def _fmt(v: Any, unit: str = "") -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}{unit}"
    return f"{v}{unit}"


def summary_rows(r: SessionResult) -> list[tuple[str, str]]:
    t, s = r.timing, r.summary
    rows = [("outcome", r.loop.headline()),
            ("cycles", f"{t['cycles']} (stale {t['stale_cycles']})")]
    if "final_error_mm" in s:
        rows.append(("final error", _fmt(s["final_error_mm"], " mm")))
        for k, v in s["settling_s"].items():
            rows.append((f"settling < {k}", _fmt(v, " s")))
        rows.append(("peak torque", _fmt(s["peak_torque_nm"], " N m")))
        rows.append(("payload estimate", _fmt(s["final_payload_estimate_kg"], " kg")))
    if "tracking_error_mm" in s:
        e = s["tracking_error_mm"]
        rows.append(("tracking error", f"rms {_fmt(e['rms'])}, max {_fmt(e['max'])}, final "
                     f"{_fmt(e['final'])} mm"))
    link = s.get("link")
    if link and "state_ok" in link:  # the rtloop profile: E2E-protected state frames
        rows.append(("link frames", f"sent {link['frames_sent']}, received "
                     f"{link['frames_received']}; states ok {link['state_ok']}, crc "
                     f"{link['state_crc_error']}, repeated {link['state_repeated']}, wrong seq "
                     f"{link['state_wrong_sequence']}, missing {link['missing']}"))
    elif link:  # another device profile (CiA 402): its own counters, by name
        rows.append(("link frames", ", ".join(f"{k.replace('_', ' ')} {v}"
                                              for k, v in link.items())))
    if link and "torque_saturated" in link:
        rows.append(("torque limit", f"{link['torque_saturated']} commands clipped to the "
                     f"wire range" if link["torque_saturated"] else "not reached"))
    lat = t["lateness_us"]
    rows.append(("lateness p50/p99/p99.9/max",
                 " / ".join(_fmt(lat[k]) for k in ("p50", "p99", "p99.9", "max")) + " us"))
    for phase in ("read", "update", "write"):
        p = t[f"{phase}_us"]
        rows.append((f"{phase} mean/p99/max",
                     " / ".join(_fmt(p[k]) for k in ("mean", "p99", "max")) + " us"))
    age = t.get("sample_age_us")
    if age and age.get("p50") is not None:
        old = t.get("old_samples", 0)
        rows.append(("sample age p50/p99/max",
                     " / ".join(_fmt(age[k]) for k in ("p50", "p99", "max")) + " us"
                     + (f" ({old} older than --max-age-ms, taken as stale)" if old else "")))
    rows.append(("late (> threshold)", f"{t['late_cycles']} (> {t['late_threshold_us']:g} us)"))
    rows.append(("overruns / skipped", f"{t['overruns']} / {t['skipped_deadlines']}"))
    rows.append(("miss rate", f"{t['miss_rate'] * 100:.3f} %"))
    rows.append(("last command", _last_command(r)))
    for what in r.notes:
        rows.append(("note", what))
    return rows


def _last_command(r: SessionResult) -> str:
    """The zero the run ended with (and how, when the loop could not write it), or the
    last command and why no zero followed it."""
    loop = r.loop
    text = "zero torque" if loop.zero_written else _fmt(loop.last_command)
    return f"{text} ({loop.zero_note})" if loop.zero_note else text


def format_summary(r: SessionResult) -> str:
    rows = summary_rows(r)
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)
