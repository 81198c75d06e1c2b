"""The configuration error of ``control``, in a module of its own.

``control.config`` (the file reader) and ``control.fixed.settings`` (its ``[fixed]`` table)
both raise it; defined here, neither has to import the other for it, which keeps the import
graph free of the cycle ``control.config <-> control.fixed.settings``.
"""

from __future__ import annotations


class ConfigError(ValueError):
    """A configuration file is malformed or a value is out of range."""
