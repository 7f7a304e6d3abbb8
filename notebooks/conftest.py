"""pytest configuration for the notebooks (run with ``pytest --nbval notebooks``).

nbval executes each notebook in a fresh kernel started in ``notebooks/``. The kernels
import r50lib; ``make install`` installs it in editable mode, but a bare environment
(e.g. a development venv with the dependencies only) does not. Putting the checkout
on the kernels' ``PYTHONPATH`` makes both cases import the r50lib of this checkout.
"""

import os
from pathlib import Path

_ROOT = str(Path(__file__).resolve().parent.parent)
_paths = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
if _ROOT not in _paths:
    os.environ["PYTHONPATH"] = os.pathsep.join([_ROOT, *_paths])
