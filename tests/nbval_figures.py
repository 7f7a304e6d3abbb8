"""A pytest plugin: figures are checked like numbers, a stored figure the code no longer draws fails.

nbval compares every text output of a notebook but skips ``image/png``, so a chapter's
stored figure could drift from the code unnoticed. Here, under strict nbval, each stored
PNG output is also compared with the one the cell draws now, and the figures that
``reproduce`` writes are compared with the baselines in ``tests/baseline/`` (fixture
``figure_baseline``). The repository's root ``conftest.py`` loads this plugin for the
whole suite. Two images agree when the root mean square of their pixel
differences (0-255 scale, RGB, as :func:`matplotlib.testing.compare.calculate_rms`) is at
most :data:`IMAGE_TOLERANCE`.

The tolerance is meant for the locked environment (``requirements/lock.txt``): there the
fonts (matplotlib's bundled DejaVu Sans) and the rasterizer are fixed, and what is left is
the last bits of the numbers drawn, which move a curve by far less than a pixel. A changed
curve, label, legend or note moves whole lines of pixels and fails. ``pytest
--update-figures`` rewrites the reproduce baselines from the current code.
"""

from __future__ import annotations

import base64
import io

import numpy as np
import pytest
from PIL import Image

#: Largest RMS pixel difference (0-255) of two images that show the same figure.
IMAGE_TOLERANCE = 1.0


def png_rms(expected: bytes, actual: bytes) -> float:
    """RMS pixel difference of two PNG images (inf when their sizes differ)."""
    a, b = (np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float) for png in (expected, actual))
    if a.shape != b.shape:
        return float("inf")
    return float(np.sqrt(np.mean((a - b) ** 2)))


def pytest_addoption(parser):
    parser.addoption("--update-figures", action="store_true",
                     help="rewrite the figure baselines of tests/baseline/ instead of comparing with them")


@pytest.fixture
def figure_baseline(request):
    """``check(path, png_bytes)``: compare a figure with its baseline (or rewrite it)."""
    update = request.config.getoption("--update-figures")

    def check(path, png: bytes) -> None:
        if update or not path.exists():
            if not update:
                pytest.fail(f"no baseline {path}: run pytest --update-figures and commit it")
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(png)
            return
        rms = png_rms(path.read_bytes(), png)
        assert rms <= IMAGE_TOLERANCE, (
            f"{path.name} differs from its baseline (RMS {rms:.3g} > {IMAGE_TOLERANCE}): if the change "
            "is meant, run pytest --update-figures and commit the new baseline")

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
            rms = png_rms(base64.b64decode(stored), base64.b64decode(drawn))
            if rms > IMAGE_TOLERANCE:
                self.comparison_traceback.append(
                    f"figure {k + 1} of the cell differs from the stored one (RMS {rms:.3g} > "
                    f"{IMAGE_TOLERANCE}): re-execute the notebook and commit its outputs")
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
