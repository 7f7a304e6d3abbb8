"""Where the repository's data files live.

r50lib is installed in editable mode from its repository (``make`` does this), so the
data directory is the ``data/`` folder beside the package. Set ``R50LIB_DATA`` to use
another copy.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["DATA_DIR"]

DATA_DIR = Path(os.environ.get("R50LIB_DATA", Path(__file__).resolve().parent.parent / "data"))
