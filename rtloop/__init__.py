"""rtloop: the embedded-style real-time controller (Tomei 1991) and the encoded AGV guide-path
(Petriu 1991).

The source folders ``control/``, ``hal/``, ``agv/``, ``firmware_sim/`` and ``tools/`` sit at the
top of the repository and install as ``rtloop.control``, ``rtloop.hal``, ... (the package
directory mapping in ``pyproject.toml``), so they never collide with other distributions (the
python-control package is also called ``control``).

Run from a source tree without installing (``python -m rtloop.tools.cli`` in a clone), this
package's own folder holds no subpackages: the repository root is added to its search path so
that ``rtloop.control`` is ``./control``.
"""

from __future__ import annotations

import os

__version__ = "0.2.0"

SUBPACKAGES = ("control", "hal", "agv", "firmware_sim", "tools")

_here = os.path.dirname(os.path.abspath(__file__))
_root = os.path.dirname(_here)
if not os.path.isdir(os.path.join(_here, "control")) and os.path.isfile(
        os.path.join(_root, "pyproject.toml")) and all(
        os.path.isfile(os.path.join(_root, name, "__init__.py")) for name in SUBPACKAGES):
    __path__.append(_root)  # a source tree: rtloop.control is <root>/control
