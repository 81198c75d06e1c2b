"""``--set section.key=value``: the options of every command that reads the TOML.

Each override is applied to the file's tables before validation
(``control.config.load_config``), its value read as a TOML value, so it is typed and
checked as the file's own value would be (an unknown key is reported with the closest one).
"""

from __future__ import annotations

import argparse

from rtloop.control.config import Config, load_config


def add_set_argument(p: argparse.ArgumentParser) -> None:
    """Add ``--set`` (repeatable) beside a command's ``--config``."""
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="SECTION.KEY=VALUE",
                   help="override one value of the configuration, typed as in TOML, e.g. "
                        "--set controller.gamma=0.01 --set controller.kp=[2e4,2e4,2e4] "
                        "(repeatable)")


def load_with_overrides(args: argparse.Namespace) -> Config:
    """The configuration of ``--config`` with the ``--set`` overrides applied."""
    return load_config(args.config, args.overrides)
