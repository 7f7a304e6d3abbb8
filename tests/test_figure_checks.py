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
import numpy as np
import pytest
from nbclient import NotebookClient
from nbval_figures import changed_pixels, same_figure

TESTS = Path(__file__).resolve().parent


def _png(shift: float = 0.0, note: str = "leaves the plot at t = 14.9 s", **line) -> bytes:
    fig, ax = plt.subplots(figsize=(6, 4))
    t = np.linspace(0.0, 165.0, 6601)
    ax.plot(t, np.sin(t / 10.0) * (1.0 + shift), **line)
    ax.set_title(note, fontsize=9)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    return buffer.getvalue()


def test_the_same_figure_agrees():
    assert changed_pixels(_png(), _png()) == 0 and same_figure(_png(), _png()) == (True, "")
    # The last bits of the numbers drawn, as another CPU or BLAS kernel changes them.
    assert same_figure(_png(), _png(shift=1e-12))[0]


@pytest.mark.parametrize("change", [{"color": "C1"}, {"linewidth": 1.7}, {"shift": 0.01},
                                    {"note": "leaves the plot at t = 14.8 s"}])   # one digit
def test_a_changed_figure_does_not(change):
    same, why = same_figure(_png(), _png(**change))
    assert not same and why.endswith("pixels differ by more than 32/255 (at most 10 may)")


def test_a_figure_of_another_size_never_agrees():
    fig, ax = plt.subplots(figsize=(4, 2))
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=80)
    plt.close(fig)
    assert changed_pixels(_png(), buffer.getvalue()) is None
    assert same_figure(_png(), buffer.getvalue()) == (False, "the images differ in size")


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
