"""Plot a run log written by `rtloop run --log`: error, torque, payload estimate, lateness.

Draws four panels to a PNG (default: the log's name with .png): end-effector error (mm,
log scale), joint torques (N m), the payload estimate (kg) and the histogram of the loop's
wake-up lateness (us). Reads both log formats (MCAP and .npz, whatever the name); logs cut
short (Ctrl-C, kill -9, a run still going) plot what they hold. A file that is no run log
exits 2 with one line.

examples:
  rtloop plot out/run.mcap
  rtloop plot out/run.npz --out out/run_plot.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from rtloop.hal.log import load_log

HELP = "plot a run log (.mcap or .npz): error, torque, payload estimate, lateness histogram"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", type=Path, metavar="LOG", help="run log written by rtloop run --log")
    p.add_argument("--out", type=Path, metavar="PNG", help="output image (default LOG.png)")


def run(args: argparse.Namespace) -> int:
    out = args.out or args.log.with_suffix(".png")
    if not out.parent.is_dir():
        raise FileNotFoundError(f"--out {str(out)!r}: directory {str(out.parent)!r} does not "
                                "exist")
    arrays, meta = load_log(args.log)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = arrays["t_s"] if "t_s" in arrays else np.arange(len(arrays["cycle"]))
    fig, ax = plt.subplots(2, 2, figsize=(11, 7))
    title = f"{meta.get('controller', '?')} on {meta.get('url', '?')}: {meta.get('outcome', '?')}"
    fig.suptitle(title, fontsize=10)
    if "error_mm" in arrays and len(t):
        ax[0, 0].semilogy(t, np.maximum(arrays["error_mm"], 1e-6))
    ax[0, 0].set(xlabel="t (s)", ylabel="end-effector error (mm)", title="error")
    if "torque_nm" in arrays:
        for j in range(arrays["torque_nm"].shape[1]):
            ax[0, 1].plot(t, arrays["torque_nm"][:, j], label=f"u{j + 1}")
        ax[0, 1].legend(fontsize=8)
    ax[0, 1].set(xlabel="t (s)", ylabel="torque (N m)", title="command")
    if "payload_estimate_kg" in arrays:
        ax[1, 0].plot(t, arrays["payload_estimate_kg"])
    ax[1, 0].set(xlabel="t (s)", ylabel="payload estimate (kg)", title="adaptation")
    late_us = arrays["lateness_s"] * 1e6
    ax[1, 1].hist(late_us, bins=100, log=True)
    ax[1, 1].set(xlabel="wake-up lateness (us)", ylabel="cycles",
                 title="lateness (stepped: all zero)" if not np.any(late_us) else "lateness")
    for a in ax.flat:
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    print(f"written {out} ({len(t)} cycles)")
    return 0
