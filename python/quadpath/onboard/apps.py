"""Where quadpath's executables are: installed next to the Python interpreter's scripts by `pip install .`."""
from __future__ import annotations

import os
import shutil
import sys
import sysconfig

from ..errors import ExecutableNotFound  # noqa: F401 (raised here, named here too)

EXECUTABLES = ("quadpath-node", "quadpath-mavlink", "quadpath-sim-vehicle")


def find_executable(name: str) -> str:
    """Absolute path of `name` (e.g. "quadpath-node"): the environment's scripts directory first, then PATH."""
    candidates = [os.path.join(sysconfig.get_path("scripts"), name),
                  os.path.join(os.path.dirname(sys.executable), name)]
    for c in candidates:
        if os.path.isfile(c) and os.access(c, os.X_OK):
            return c
    found = shutil.which(name)
    if found:
        return found
    raise ExecutableNotFound(
        f"{name} is not installed: `pip install .` builds it when liblcm-dev and liblcm-bin are present")
