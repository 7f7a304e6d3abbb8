"""The notebook series is a book: numbered chapters, each opening with what it shows and
closing with a summary, executed top to bottom with its outputs stored (so that a reader
sees every result without running anything, and nbval can compare them)."""

import re
from pathlib import Path

import nbformat
import pytest

from r50lib import exercises

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
CHAPTERS = ("00_overview", "00b_first_example", "01_model_r50", "02_derivation_hjb_riccati",
            "03_riccati_solution", "04_tracking_formulation", "05_four_cases", "06_bounded_control",
            "07_weight_sweep", "08_flying_the_path", "09_robustness", "10_output_feedback",
            "10b_margins", "11_design_criteria", "11b_weights_from_poles")


EXERCISES = NOTEBOOKS / "exercises"
#: One exercise notebook per chapter that has exercises (r50lib.exercises.CHAPTERS).
EXERCISE_NOTEBOOKS = ("02_derivation", "03_riccati", "04_tracking", "06_bounded")


def test_every_chapter_exists_and_nothing_else():
    assert sorted(p.stem for p in NOTEBOOKS.glob("*.ipynb")) == list(CHAPTERS)


def _code_of_a_chapter(path, title: str) -> list:
    """The code cells of the notebook ``path``, after checking what every chapter obeys: the
    ``python3`` kernel, a first cell titled ``title``, a last cell with the summary, and the
    code executed top to bottom in one session, with no error and no cell longer than a screen."""
    nb = nbformat.read(path, as_version=4)
    assert nb.metadata["kernelspec"]["name"] == "python3"
    first, last = nb.cells[0], nb.cells[-1]
    assert first.cell_type == "markdown" and first.source.startswith(title)
    assert last.cell_type == "markdown" and "## Summary" in last.source
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert [c.execution_count for c in code] == list(range(1, len(code) + 1))
    for c in code:
        assert not any(o.output_type == "error" for o in c.outputs), c.source[:60]
        # A cell longer than a screen means a function is missing from the package.
        assert len(c.source.splitlines()) <= 40, c.source[:60]
    return code


@pytest.mark.parametrize("name", CHAPTERS)
def test_chapter_structure(name):
    code = _code_of_a_chapter(NOTEBOOKS / f"{name}.ipynb", f"# {name.split('_')[0]} ·")
    assert any(c.outputs for c in code)


def test_every_exercise_notebook_exists_and_nothing_else():
    assert sorted(p.stem for p in EXERCISES.glob("*.ipynb")) == list(EXERCISE_NOTEBOOKS)
    assert [name[:2] for name in EXERCISE_NOTEBOOKS] == list(exercises.CHAPTERS)


@pytest.mark.parametrize("name", EXERCISE_NOTEBOOKS)
def test_exercise_notebook_structure(name):
    """Like a chapter (title, summary, executed in order, short cells), and per exercise of its
    chapter, in order: a template cell, a check cell and a solution cell the book collapses."""
    code = _code_of_a_chapter(EXERCISES / f"{name}.ipynb", f"# Exercises {name[:2]} ·")
    asked = [n for n in exercises.names() if exercises.chapter(n) == name[:2]]
    checks = [c for c in code if "exercises.check(" in c.source]
    checked = [re.search(r'check\("(\w+)"', c.source).group(1) for c in checks]
    assert checked == [n for n in asked for _ in ("template", "solution")]
    for k, exercise in enumerate(asked):
        check, solved = checks[2 * k], checks[2 * k + 1]
        template = code[code.index(check) - 1]
        assert "# your answer here" in template.source
        assert "hide-cell" not in template.metadata.get("tags", [])
        assert "".join(o.get("text", "") for o in check.outputs).startswith(
            f"{exercise}: not passed ({exercises.NOT_ANSWERED})\nhint: ")
        assert "hide-cell" in solved.metadata.get("tags", [])
        assert f"{exercise}: passed (correct)" in "".join(o.get("text", "") for o in solved.outputs)


def test_the_exercise_readme_maps_every_exercise_notebook():
    text = (EXERCISES / "README.md").read_text()
    assert all(f"({name}.ipynb)" in text for name in EXERCISE_NOTEBOOKS)
    assert "(exercises/README.md)" in (NOTEBOOKS / "README.md").read_text()


def test_readme_maps_every_chapter():
    text = (NOTEBOOKS / "README.md").read_text()
    for name in CHAPTERS:
        assert f"({name}.ipynb)" in text


#: The number policy of :mod:`r50lib.digits`: derived numbers are shown to 4 significant
#: digits. Data shown as given (g = 32.174 ft/s^2) may have one more; a sixth digit is
#: one that another CPU, BLAS kernel or patch release can change.
MAX_SIGNIFICANT = 5
_NUMBER = re.compile(r"(?<![\w.])\d[\d,]*(?:\.\d+)?")


def _significant_digits(token: str) -> int:
    return len(token.replace(",", "").replace(".", "").strip("0"))


def test_significant_digits_are_counted_as_a_reader_reads_them():
    counted = {t: _significant_digits(t) for t in ("36224.075", "36,220", "0.000233", "32.1740", "1000")}
    assert counted == {"36224.075": 8, "36,220": 4, "0.000233": 3, "32.1740": 5, "1000": 1}


@pytest.mark.parametrize("name", CHAPTERS + tuple(f"exercises/{n}" for n in EXERCISE_NOTEBOOKS))
def test_stored_outputs_show_only_digits_that_survive_another_machine(name):
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    long = []
    for cell in nb.cells:
        # Timings, the one output that is inherently variable, are not compared by nbval.
        if cell.cell_type != "code" or "NBVAL_IGNORE_OUTPUT" in cell.source:
            continue
        for output in cell.outputs:
            data = output.get("data", {})
            text = "".join([output.get("text", "")] + [data.get(k, "") for k in ("text/plain", "text/html")])
            long += [t for t in _NUMBER.findall(text) if _significant_digits(t) > MAX_SIGNIFICANT]
    assert not long, f"numbers with more than {MAX_SIGNIFICANT} significant digits: {long[:8]}"
