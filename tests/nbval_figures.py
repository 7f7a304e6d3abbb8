"""A pytest plugin: figures are checked like numbers, a stored figure the code no longer draws fails.

nbval compares every text output of a notebook but skips ``image/png``, so a chapter's
stored figure could drift from the code unnoticed. Here, under strict nbval, each stored
PNG output is also compared with the one the cell draws now, and the figures that
``reproduce`` writes are compared with the baselines in ``tests/baseline/`` (fixture
``figure_baseline``). The repository's root ``conftest.py`` loads this plugin for the
whole suite.

Two images show the same figure when at most :data:`MAX_CHANGED_PIXELS` of their pixels
differ by more than :data:`PIXEL_THRESHOLD` (of 255) in any colour channel. The rule is
meant for the locked environment (``requirements/lock.txt``), where the fonts
(matplotlib's bundled DejaVu Sans) and the rasterizer are fixed, and what is left is the
last bits of the numbers drawn: they move a curve by a small fraction of a pixel, which
changes the anti-aliasing of its edge pixels by less than the threshold. Measured here
for the figures of a flight on another BLAS kernel (Sandybridge and Nehalem against
Haswell, one thread against two): at most 4 pixels above the threshold, while one digit
changed in a figure's note makes 35 and a line 0.2 pt wider thousands. (The root mean
square of the differences does not separate the two: 0.69 for the first, 0.71 for a
changed digit.) ``pytest --update-figures`` rewrites the reproduce baselines from the
current code.
"""

from __future__ import annotations

import base64
import io
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from PIL import Image

#: A pixel has changed when a colour channel differs by more than this (of 255).
PIXEL_THRESHOLD = 32
#: Most changed pixels of two images that show the same figure.
MAX_CHANGED_PIXELS = 10


def changed_pixels(expected: bytes, actual: bytes) -> int | None:
    """Pixels of two PNG images that differ by more than :data:`PIXEL_THRESHOLD` in a
    colour channel (RGB); None when the images differ in size."""
    a, b = (np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)
            for png in (expected, actual))
    if a.shape != b.shape:
        return None
    return int(np.count_nonzero(np.abs(a - b).max(axis=2) > PIXEL_THRESHOLD))


def same_figure(expected: bytes, actual: bytes) -> tuple[bool, str]:
    """Whether two PNG images show the same figure, and if not, why."""
    changed = changed_pixels(expected, actual)
    if changed is None:
        return False, "the images differ in size"
    if changed > MAX_CHANGED_PIXELS:
        return False, (f"{changed} pixels differ by more than {PIXEL_THRESHOLD}/255 "
                       f"(at most {MAX_CHANGED_PIXELS} may)")
    return True, ""


def _locked_version(package: str) -> str:
    """The version of ``package`` in ``requirements/lock.txt``."""
    lock = Path(__file__).resolve().parent.parent / "requirements" / "lock.txt"
    for line in lock.read_text().splitlines():
        if line.lower().startswith(f"{package}=="):
            return line.split("==", 1)[1].strip()
    raise LookupError(f"{package} is not in {lock}")


def pytest_addoption(parser):
    parser.addoption("--update-figures", action="store_true",
                     help="rewrite the figure baselines of tests/baseline/ instead of comparing with them")


@pytest.fixture
def figure_baseline(request):
    """``check(path, png_bytes)``: compare a figure with its baseline (or rewrite it)."""
    update = request.config.getoption("--update-figures")
    locked = _locked_version("matplotlib")
    if not update and matplotlib.__version__ != locked:
        pytest.skip(f"the baselines are drawn by matplotlib {locked} (requirements/lock.txt); "
                    f"this is {matplotlib.__version__}, whose figures differ in their pixels")

    def check(path, png: bytes) -> None:
        if update or not path.exists():
            if not update:
                pytest.fail(f"no baseline {path}: run pytest --update-figures and commit it")
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(png)
            return
        same, why = same_figure(path.read_bytes(), png)
        assert same, (f"{path.name} differs from its baseline ({why}): if the change is meant, "
                      "run pytest --update-figures and commit the new baseline")

    return check


def _compare_figures_too(compare_outputs):
    """nbval's output comparison, extended to the ``image/png`` outputs."""

    def compare(self, test, ref, skip_compare=None):
        if not compare_outputs(self, test, ref, skip_compare):
            return False
        pngs = [[o["data"]["image/png"] for o in outputs if "image/png" in o.get("data", {})]
                for outputs in (ref, test)]
        if len(pngs[0]) != len(pngs[1]):
            self.comparison_traceback.append(
                f"the cell drew {len(pngs[1])} figure(s), the stored outputs have {len(pngs[0])}")
            return False
        for k, (stored, drawn) in enumerate(zip(*pngs, strict=True)):
            same, why = same_figure(base64.b64decode(stored), base64.b64decode(drawn))
            if not same:
                self.comparison_traceback.append(
                    f"figure {k + 1} of the cell differs from the stored one ({why}): re-execute "
                    "the notebook and commit its outputs")
                return False
        return True

    return compare


def pytest_configure(config):
    try:
        from nbval.plugin import IPyNbCell
    except ImportError:
        return
    if not getattr(IPyNbCell.compare_outputs, "_compares_figures", False):
        IPyNbCell.compare_outputs = _compare_figures_too(IPyNbCell.compare_outputs)
        IPyNbCell.compare_outputs._compares_figures = True
