"""pybullet, imported once without its 'build time' banner on stderr, so a command's
one-line error stays one line."""

from __future__ import annotations

import os
import sys


def import_pybullet():
    if "pybullet" not in sys.modules:
        sys.stderr.flush()
        saved, null = os.dup(2), os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, 2)
            import pybullet  # noqa: F401
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            os.close(null)
    return sys.modules["pybullet"]
