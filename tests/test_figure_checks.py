"""Stored figures are checked: a figure the code no longer draws fails the suite.

The checks are the plugin ``tests/nbval_figures.py``: strict nbval compares each
stored PNG output of a notebook with the one the cell draws now, and the ``reproduce``
figures are compared with ``tests/baseline/``. These tests show that a changed figure
fails and an unchanged one passes.
"""

import io
import subprocess
import sys
from pathlib import Path

import matplotlib.pyplot as plt
import nbformat
import pytest
from nbclient import NotebookClient
from nbval_figures import IMAGE_TOLERANCE, png_rms

TESTS = Path(__file__).resolve().parent


def _png(shift: float = 0.0, **line) -> bytes:
    fig, ax = plt.subplots(figsize=(4, 3))
    ax.plot([0, 1, 2], [0 + shift, 1 - shift, 0], **line)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=80)
    plt.close(fig)
    return buffer.getvalue()


def test_the_same_figure_agrees_and_a_changed_one_does_not():
    assert png_rms(_png(), _png()) == 0.0
    assert png_rms(_png(), _png(color="red")) > IMAGE_TOLERANCE
    assert png_rms(_png(), _png(linewidth=2.0)) > IMAGE_TOLERANCE
    # The last bits of the numbers drawn, as another CPU or BLAS kernel changes them.
    assert png_rms(_png(), _png(shift=1e-12)) <= IMAGE_TOLERANCE


def test_a_figure_of_another_size_never_agrees():
    fig, ax = plt.subplots(figsize=(4, 2))
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=80)
    plt.close(fig)
    assert png_rms(_png(), buffer.getvalue()) == float("inf")


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    """A one-figure notebook executed with its outputs stored."""
    folder = tmp_path_factory.mktemp("figure_notebook")
    nb = nbformat.v4.new_notebook(metadata={"kernelspec": {"name": "python3", "display_name": "Python 3",
                                                           "language": "python"}})
    nb.cells = [nbformat.v4.new_code_cell("%matplotlib inline\nimport matplotlib.pyplot as plt"),
                nbformat.v4.new_code_cell("_ = plt.plot([0, 1, 2], [0, 1, 0], color='C0')")]
    NotebookClient(nb, kernel_name="python3", resources={"metadata": {"path": str(folder)}}).execute()
    return folder, nb


def _nbval(folder: Path, nb) -> subprocess.CompletedProcess:
    nbformat.write(nb, folder / "figure.ipynb")
    return subprocess.run([sys.executable, "-m", "pytest", "--nbval", "--nbval-current-env", "-q",
                           "-p", "no:cacheprovider", "-p", "nbval_figures", "figure.ipynb"],
                          cwd=folder, capture_output=True, text=True,
                          env={"MPLBACKEND": "Agg", "PATH": "/usr/bin:/bin", "PYTHONPATH": str(TESTS)})


def test_strict_nbval_passes_a_notebook_whose_figure_is_unchanged(executed):
    folder, nb = executed
    run = _nbval(folder, nb)
    assert run.returncode == 0, run.stdout


def test_strict_nbval_fails_a_notebook_whose_figure_function_changed(executed):
    folder, nb = executed
    changed = nbformat.from_dict(nb)
    changed.cells[1].source = "_ = plt.plot([0, 1, 2], [0, 1, 0], color='C1')"   # the stored figure is C0
    run = _nbval(folder, changed)
    assert run.returncode == 1, run.stdout
    assert "differs from the stored one" in run.stdout
