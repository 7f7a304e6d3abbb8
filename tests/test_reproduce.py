"""Tests of r50lib.reproduce, the paper's reproduction job (fast settings: dt = 0.025 s)."""

import io
import json
import os
import re
import signal
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from r50lib import _output, claims, metrics, reproduce
from r50lib.cases import METHODS, ROW_COLUMNS, load_cases, paper_method, run_case

# receding horizon (the slowest method, tested in test_bounded.py) is left out here
FAST_METHODS = ("optimal", "saturated", "lqr")
FAST_DT = 0.025   # 40 Hz: the sampled-data loops are still stable (they are not at 25 Hz)
OUTPUTS = [reproduce.MANIFEST, "README.md", "cases.csv", "claims.csv", "figures", "nonlinear.csv",
           "table2.csv"]
FIGURES = ([f"fig{n:02d}.png" for n in range(2, 14)] + ["table2.png"]
           + [f"nonlinear_case{n}.png" for n in range(1, 5)])


@pytest.fixture(scope="module")
def stepwise(tmp_path_factory):
    """The job step by step, as a notebook would call it."""
    out = tmp_path_factory.mktemp("results")
    planned = reproduce.plan(dt=FAST_DT, methods=FAST_METHODS)
    result = reproduce.run(planned)
    figures = reproduce.draw(result)
    written = reproduce.write(out, result, figures)
    return out, result, figures, written


@pytest.fixture(scope="module")
def coarsest(tmp_path_factory):
    """The largest allowed dt, 0.1 s: the sampled LQR loops of Cases 1-2 diverge."""
    out = tmp_path_factory.mktemp("coarse")
    stream = io.StringIO()
    rows = reproduce.reproduce(out, dt=reproduce.sample_period(0.1), progress=False,
                               stream=stream, methods=("optimal", "lqr"))
    return out, rows, stream.getvalue()


def test_plan_puts_the_paper_method_first():
    planned = reproduce.plan(dt=FAST_DT, methods=FAST_METHODS)
    assert planned.methods == {1: ("lqr",), 2: ("lqr",), 3: FAST_METHODS, 4: FAST_METHODS}
    assert planned.n_runs == 8 and planned.dt == FAST_DT and sorted(planned.cases) == [1, 2, 3, 4]
    assert reproduce.plan().methods[3] == ("optimal", "saturated", "mpc", "lqr")
    assert planned.figures == FIGURES
    assert planned.outputs == [*reproduce.FILES, *(f"figures/{f}" for f in FIGURES)]


def test_the_results_do_not_depend_on_the_processes_that_fly_them():
    planned = reproduce.plan(dt=reproduce.sample_period(0.1), methods=("optimal", "lqr"))
    here, forked = (reproduce.run(planned, workers=w) for w in (1, 2))
    for name in ("rows", "nonlinear", "table2", "claims"):
        pd.testing.assert_frame_equal(getattr(here, name), getattr(forked, name), check_exact=True)
    assert list(forked.runs) == list(planned.cases) and list(forked.truth) == list(planned.cases)
    assert {n: list(r) for n, r in forked.runs.items()} == {n: list(k) for n, k in
                                                          planned.methods.items()}
    np.testing.assert_array_equal(here.truth[3]["tracker"].states, forked.truth[3]["tracker"].states)


@pytest.mark.parametrize("workers", [0, 1.5, "2"])
def test_workers_must_be_a_positive_integer_before_any_work(tmp_path, workers):
    with pytest.raises((ValueError, TypeError), match="--workers must be an integer >= 1"):
        reproduce.reproduce(tmp_path / "out", workers=workers, progress=False)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("dt", [1e-9, 1e-300])
def test_plan_refuses_a_dt_whose_flights_cannot_fit_in_memory(dt):
    # estimated from the array sizes (cases.memory_estimate), never by allocating
    with pytest.raises(ValueError, match=rf"^dt = {dt:g} s is too small: its arrays would"):
        reproduce.plan(dt=dt)


def test_writes_every_output(stepwise):
    out, _, figures, written = stepwise
    assert sorted(p.name for p in out.iterdir()) == OUTPUTS
    names = sorted(p.name for p in (out / "figures").iterdir())
    assert names == sorted(FIGURES) == sorted(figures)
    for name in names:
        assert (out / "figures" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(written) == sorted(p for p in out.rglob("*") if p.is_file())


BASELINE = Path(__file__).resolve().parent / "baseline" / "reproduce"


@pytest.mark.parametrize("name", FIGURES)
def test_each_figure_is_the_one_its_baseline_shows(stepwise, figure_baseline, name):
    out = stepwise[0]
    figure_baseline(BASELINE / name, (out / "figures" / name).read_bytes())


def test_figures_are_titled_by_case_and_method(stepwise):
    _, result, figures, _ = stepwise
    case1, case3 = result.plan.cases[1], result.plan.cases[3]
    assert figures["fig02.png"].get_suptitle() == case1.figure_title(
        "trajectory", "unbounded LQR (eq. 33)")
    assert figures["fig10.png"].get_suptitle() == case3.figure_title(
        "control", METHODS["optimal"].label)
    assert "Q = I17, R = I4" in figures["fig10.png"].get_suptitle()


def test_cases_csv_columns_row_order_and_four_digits(stepwise):
    out, result, _, _ = stepwise
    frame = pd.read_csv(out / "cases.csv")
    assert list(frame.columns) == list(ROW_COLUMNS)
    assert frame["case"].tolist() == [1, 2, 3, 3, 3, 4, 4, 4]
    assert frame["method"].tolist()[2:5] == ["bounded optimum (eqs. 49-56)",
                                             "saturated LQR (eq. 56 with p = Kx)",
                                             "unbounded LQR (eq. 33)"]
    # the saturated Case 3-4 law diverges: empty measure cells (no 1e57), stable False
    clipped = frame[frame["method"].str.startswith("saturated")]
    assert not clipped["stable"].any() and clipped[list(metrics.MSE_COLUMNS)].isna().all().all()
    assert (clipped["diverged_at"] > 0).all()
    optimum = frame[frame["method"].str.startswith("bounded")]
    assert optimum["stable"].all()
    for name, limit in {"lat": 5, "lon": 5, "ped": 22, "col": 10}.items():
        assert (optimum[f"max_abs_{name}_deg"] <= limit * (1 + 1e-9)).all()
    pd.testing.assert_frame_equal(frame, result.rows, check_dtype=False, rtol=5e-4)
    for path in ("cases.csv", "table2.csv"):
        numbers = re.findall(r"(?<![\w.])\d[\d.]*(?:e[+-]\d+)?", (out / path).read_text())
        assert max(len(re.sub(r"e.*|\.|^0+", "", n).lstrip("0")) for n in numbers) <= 4, path


def test_cases_csv_values_are_a_plain_simulation(stepwise):
    out, _, _, _ = stepwise
    frame = pd.read_csv(out / "cases.csv")
    sim = run_case(load_cases()[1], FAST_DT)["lqr"]
    ours = frame.loc[0, list(metrics.MSE_COLUMNS)]
    np.testing.assert_allclose(ours.to_numpy(float), sim.mse().to_numpy(), rtol=5e-4)


def test_table2_has_the_paper_and_ours_in_every_frame(stepwise):
    out, result, _, _ = stepwise
    t2 = pd.read_csv(out / "table2.csv")
    assert list(t2.columns) == list(claims.TABLE2_COLUMNS)
    def ours(n):
        return [(n, "r50lib", f) for f in ("body", "local", "inertial", "truth")]

    assert list(zip(t2["case"], t2["source"], t2["frame"], strict=True)) == [
        (1, "paper", "local"), *ours(1), *ours(2), (3, "paper", "local"), *ours(3), *ours(4)]
    paper1 = t2[(t2["case"] == 1) & (t2["source"] == "paper")].iloc[0]
    assert paper1["mse_e"] == 2043 and paper1["mse_a"] == 771
    # one source of truth: Case 3's row is its paper method, the bounded optimum
    ours3 = (t2["case"] == 3) & (t2["source"] == "r50lib")
    assert set(t2.loc[ours3 & (t2["frame"] != "truth"), "method"]) == {METHODS["optimal"].label}
    # on the truth model the bounded law is flown in its feedback form, the saturated LQR
    assert t2.loc[ours3 & (t2["frame"] == "truth"), "method"].tolist() == [
        "saturated LQR (eq. 56 with p = Kx), cruise design, on the quasi-nonlinear R-50"]
    body3 = t2[(t2["case"] == 3) & (t2["frame"] == "body")].iloc[0]
    np.testing.assert_allclose(body3[list(metrics.MSE_COLUMNS)].to_numpy(float),
                               result.runs[3]["optimal"].mse("body").to_numpy(), rtol=5e-4)


def test_claims_csv_and_the_printed_verdicts(stepwise):
    out, result, _, _ = stepwise
    table = pd.read_csv(out / "claims.csv", keep_default_na=False)
    assert table["claim"].tolist() == [c.key for c in claims.CLAIMS]
    assert list(table.columns) == ["claim", "statement", "measure", "paper", "body",
                                   "body_holds", "local", "local_holds", "inertial",
                                   "inertial_holds", "truth", "truth_holds", "verdict"]
    for row in result.claims.to_dict("records"):
        assert row["verdict"].startswith(claims.verdict({f: row[f"{f}_holds"]
                                                         for f in claims.FRAMES}))
    within = result.claims.set_index("claim").loc["cases3_4_within_limits"]
    # the bounded optimum respects eqs. (45)-(48); the saturated LQR on the truth model
    # meets them only because it clips its inputs, and the verdict says so
    assert within["verdict"] == ("holds (on the truth model, inertial frame: by construction, "
                                 "the saturated LQR clips every input to its limit)")
    assert within["truth"].endswith("(by construction: the saturated LQR clips every input to "
                                    "its limit)")
    text = reproduce.report(result)
    assert text.startswith("Table 2")
    verdicts = [line for line in text.splitlines() if re.match(r"\d\. ", line)]
    assert len(verdicts) == len(claims.CLAIMS)
    assert all(line.endswith(f": {v}")
               for line, v in zip(verdicts, result.claims["verdict"], strict=True))


def test_the_printed_table2_fits_the_report_width_one_format_per_column(stepwise):
    _, result, _, _ = stepwise
    lines = reproduce.report(result).split("\n\n")[0].splitlines()
    assert lines[0].startswith("Table 2") and len(lines) > len(result.table2) + 1
    assert max(len(line) for line in lines) <= reproduce.REPORT_WIDTH == 100
    header, *rows = lines[1:len(result.table2) + 2]
    assert header.split() == ["case", "method", "frame", *metrics.TABLE2_COLUMNS]
    for k in range(3, 3 + len(metrics.TABLE2_COLUMNS)):
        cells = [row.split()[k] for row in rows]
        assert len({"e" in c for c in cells if c != "-"}) == 1, cells   # all plain or all 1e+n


def test_nonlinear_csv_flies_every_case_on_the_truth_model(stepwise):
    out, result, _, _ = stepwise
    table = pd.read_csv(out / "nonlinear.csv")
    assert table["case"].tolist() == [1, 1, 1, 2, 2, 2, 3, 3, 3, 4, 4, 4]
    assert set(table["truth_model"]) == {"quasi-nonlinear R-50 (hover)"}
    assert set(table["frame"]) == {"inertial"}
    assert table["trajectory"].str.contains("feasible").all()
    tracker = table[table["method"].str.startswith("flight-worthy tracker")]
    assert len(tracker) == 4 and tracker["tracks"].all() and (tracker["rms_n"] < 0.25).all()
    # the paper's law as published (cruise design) loses the path in Cases 3-4 (saturated)
    # without ever diverging: stable and yet not tracking
    clipped = table[table["method"].str.contains("eq. 56") & table["method"].str.contains("cruise")]
    assert clipped["case"].tolist() == [3, 4]
    assert clipped["stable"].all() and not clipped["tracks"].any()
    assert (clipped["max_error"] > 1000).all()
    assert reproduce.report(result).count(": loses the path") >= 2


def test_the_truth_entry_is_the_paper_law_on_the_truth_model(stepwise):
    _, result, _, _ = stepwise
    case = result.plan.cases[1]
    seen = result.flights["truth"][1]
    sim = result.runs[1]["lqr"]
    again = claims.paper_law_on_truth(case, sim.reference, sim.dt)
    np.testing.assert_array_equal(seen.run.states, again.states)
    assert seen.frame == "inertial" and "quasi-nonlinear" in seen.method
    assert claims.truth_substeps(0.025) == 3 and claims.truth_substeps(0.01) == 1


def test_readme_explains_every_file_column_and_row(stepwise):
    out, result, figures, _ = stepwise
    text = (out / "README.md").read_text()
    for name in [*reproduce.FILES, *(f"figures/{f}" for f in figures)]:
        assert f"`{name}`" in text
    for path in ("cases.csv", "table2.csv", "claims.csv", "nonlinear.csv"):
        for column in pd.read_csv(out / path).columns:
            assert f"| `{column}` |" in text, (path, column)
    for frame in claims.FRAMES:
        assert f"| `{frame}` |" in text
    rows = re.findall(r"^\| (\d) \| (.+?) \| (yes|no) \| ([\d.]+) \| (True|False) \|$", text,
                      flags=re.M)
    assert [(int(c), m) for c, m, *_ in rows] == list(zip(result.rows["case"],
                                                          result.rows["method"], strict=True))
    assert "for a law that does not enforce the limits (unbounded LQR)" in text


def test_the_largest_dt_works_and_reports_the_diverged_loops(coarsest):
    # dt = 0.1 s used to fail inside matplotlib after a minute, leaving files behind
    out, rows, printed = coarsest
    assert sorted(p.name for p in out.iterdir()) == OUTPUTS
    lqr12 = rows[rows["case"] <= 2]
    assert not lqr12["stable"].any() and lqr12[list(metrics.MSE_COLUMNS)].isna().all().all()
    assert printed.startswith("Note: at dt = 0.1 s the sampled LQR loop of case(s) [1, 2] is "
                              "unstable")
    table = pd.read_csv(out / "claims.csv", keep_default_na=False).set_index("claim")
    assert table.loc["case3_vs_case1", "verdict"] == "cannot be judged"
    assert table.loc["case3_vs_case1", "body"].startswith("Case 1 diverged at t = ")
    assert table.loc["cases3_4_within_limits", "verdict"].startswith("holds")
    t2 = pd.read_csv(out / "table2.csv")
    assert t2.loc[(t2["case"] == 1) & (t2["source"] == "r50lib"), "mse_n"].isna().all()


def test_the_chained_job_prints_the_report_and_writes_the_same_rows(coarsest):
    out, rows, printed = coarsest
    pd.testing.assert_frame_equal(pd.read_csv(out / "cases.csv"), rows, check_dtype=False,
                                  rtol=5e-4)
    assert "\nTable 2: tracking error" in printed
    assert printed.rstrip().endswith("(README.md says what each is)")


def test_the_job_writes_the_same_files_in_one_process_as_in_two(coarsest, tmp_path):
    # in two, each figure is drawn and rendered by a worker while other flights still fly
    out = coarsest[0]
    reproduce.reproduce(tmp_path, dt=reproduce.sample_period(0.1), progress=False,
                        stream=io.StringIO(), methods=("optimal", "lqr"), workers=1)
    names = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert names == sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file())
    assert len(names) == len(reproduce.FILES) + len(FIGURES) + 1
    assert [n for n in names if (out / n).read_bytes() != (tmp_path / n).read_bytes()] == []


def _savefig(fig):
    buffer = io.BytesIO()
    fig.savefig(buffer, dpi=reproduce._DPI, format="png")
    return buffer.getvalue()


def test_a_figure_is_rendered_to_the_bytes_savefig_writes(stepwise):
    _, result, _, _ = stepwise
    case = result.plan.cases[3]
    sim = result.runs[3][paper_method(case)]
    frames = tuple(result.flights)
    for make, args in [(reproduce._case_figures, (case, sim)),          # 3-D, shared axes
                       (reproduce._table2_figure, (result.table2, frames)),  # log scale, bars
                       (reproduce._truth_figure, (case, result.truth[3]))]:  # symlog, log
        ours, theirs = make(*args), make(*args)
        for name, fig in ours.items():
            engine, dpi, canvas = fig.get_layout_engine(), fig.dpi, fig.canvas
            for _ in range(2):      # savefig of a 3-D figure is not the same twice: neither is this
                assert reproduce._png(fig) == _savefig(theirs[name]), name
            assert (fig.get_layout_engine(), fig.dpi, fig.canvas) == (engine, dpi, canvas)


def test_rejects_methods_that_leave_out_the_paper_method(tmp_path):
    out = tmp_path / "new"
    with pytest.raises(ValueError, match=r"leave out the paper's method of case\(s\) \[3, 4\]; "
                                         r"include \['optimal'\]"):
        reproduce.reproduce(out, methods=("lqr", "mpc"), progress=False)
    with pytest.raises(ValueError, match="methods"):
        reproduce.reproduce(out, methods=("lqr", "simplex"), progress=False)
    with pytest.raises(ValueError, match=r"^methods must be a sequence of names like \['lqr', "
                                         r"'optimal'\], got the string 'lqr optimal'$"):
        reproduce.reproduce(out, methods="lqr optimal", progress=False)
    assert not out.exists()


def test_steps_check_their_arguments(tmp_path, stepwise):
    _, result, figures, _ = stepwise
    with pytest.raises(TypeError, match="^planned must be a Plan"):
        reproduce.run({1: ("lqr",)})
    with pytest.raises(TypeError, match="^result must be a Reproduction"):
        reproduce.draw(result.rows)
    (tmp_path / "keep.txt").write_text("mine")
    with pytest.raises(ValueError, match="not empty"):
        reproduce.write(tmp_path, result, figures)
    with pytest.raises(TypeError, match="^progress"):
        reproduce.reproduce(tmp_path / "new", progress="no")
    assert [p.name for p in tmp_path.iterdir()] == ["keep.txt"]


# ------------------------------------------------------------- output paths, up front


def _tree(folder):
    return sorted((str(p.relative_to(folder)), p.is_symlink()) for p in folder.rglob("*"))


def _two(figures):
    """Two of the figures: what the write tests need, at a fraction of the drawing time."""
    return {name: figures[name] for name in ("fig02.png", "table2.png")}


@pytest.mark.parametrize("make, force, match", [
    (lambda d: (d / "file.txt").write_text("x") and d / "file.txt", False,
     "exists and is not a folder"),
    (lambda d: (d / "file.txt").write_text("x") and d / "file.txt" / "sub", False,
     "lies under .*file.txt', which is a file"),
    (lambda d: (d / "figures").write_text("x") and d, True, r"figures' is a file where reproduce "
                                                            r"puts its figures folder"),
    (lambda d: (d / "table2.csv").mkdir() or d, True, r"table2.csv' is a folder where reproduce "
                                                      r"writes a file"),
    (lambda d: (d / "link").symlink_to(d / "nowhere") or d / "link", False, "is a broken link"),
    (lambda d: (d / "link").symlink_to(d / "nowhere") or d / "link" / "sub", False,
     "lies under .*link', which is a broken link"),
    (lambda d: (d / "keep.txt").write_text("x") and d, False, "is not empty; use --force"),
])
def test_output_paths_are_refused_before_any_work(tmp_path, monkeypatch, make, force, match):
    out = make(tmp_path)
    before = _tree(tmp_path)

    def never(*args, **kwargs):
        raise AssertionError("computed before the output paths were checked")

    monkeypatch.setattr(reproduce, "run", never)
    with pytest.raises(ValueError, match=f"^--out: .*{match}"):
        reproduce.reproduce(out, force=force, progress=False)
    assert _tree(tmp_path) == before


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")
@pytest.mark.parametrize("out", ["/proc", "/proc/r50lib_test"])
def test_a_folder_that_is_not_writable_is_refused_by_writing_in_it(out, monkeypatch):
    # permission bits let root write anywhere: the folder is tried with a temporary file,
    # the one rule of every job (/proc takes no new file, not even from root)
    def never(*args, **kwargs):
        raise AssertionError("computed before the output folder was tried")

    monkeypatch.setattr(reproduce, "run", never)
    with pytest.raises(ValueError, match=r"^--out: cannot write in /proc"):
        reproduce.reproduce(out, force=True, progress=False, methods=("lqr", "optimal"))


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_folder_is_refused(tmp_path):
    readonly = tmp_path / "ro"
    readonly.mkdir()
    readonly.chmod(0o555)
    try:
        with pytest.raises(ValueError, match="^--out: cannot write in .*ro"):
            reproduce.check_out(readonly, ["cases.csv"])
    finally:
        readonly.chmod(0o755)


def test_force_replaces_links_and_never_writes_through_them(tmp_path, stepwise):
    _, result, figures, _ = stepwise
    figures = _two(figures)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "precious.csv").write_text("do not touch")
    (elsewhere / "fig02.png").write_text("mine too")
    out = tmp_path / "out"
    reproduce.write(out, result, figures)          # reproduce's own files, then links to others
    (out / "cases.csv").unlink()
    (out / "cases.csv").symlink_to(elsewhere / "precious.csv")
    for name in figures:
        (out / "figures" / name).unlink()
    (out / "figures").rmdir()
    (out / "figures").symlink_to(elsewhere, target_is_directory=True)
    reproduce.write(out, result, figures, force=True)
    assert (elsewhere / "precious.csv").read_text() == "do not touch"
    assert (elsewhere / "fig02.png").read_text() == "mine too"
    assert sorted(p.name for p in elsewhere.iterdir()) == ["fig02.png", "precious.csv"]
    assert not (out / "cases.csv").is_symlink() and not (out / "figures").is_symlink()
    assert pd.read_csv(out / "cases.csv").shape == result.rows.shape
    assert sorted(p.name for p in (out / "figures").iterdir()) == sorted(figures)


def test_force_keeps_other_files_and_replaces_its_own(tmp_path, stepwise):
    _, result, figures, _ = stepwise
    figures = _two(figures)
    (tmp_path / "notes.txt").write_text("mine")
    reproduce.write(tmp_path, result, figures, force=True)
    (tmp_path / "cases.csv").write_text("old")
    reproduce.write(tmp_path, result, figures, force=True)
    assert (tmp_path / "notes.txt").read_text() == "mine"
    assert (tmp_path / "cases.csv").read_text() != "old"
    assert not any(p.name.startswith(".reproduce") for p in tmp_path.iterdir())


def test_figures_rendered_in_worker_processes_are_those_rendered_here(stepwise):
    _, _, figures, _ = stepwise
    two = _two(figures)
    forked = reproduce._render(two, workers=2)
    here = reproduce._render(two, workers=1)
    assert list(forked) == list(two) and forked == here
    assert all(data.startswith(b"\x89PNG") for data in here.values())


def test_a_failure_while_writing_leaves_the_folder_as_it_was(tmp_path, stepwise, monkeypatch):
    _, result, figures, _ = stepwise

    class Full(Figure):
        def draw(self, renderer):
            raise OSError(28, "No space left on device")

    broken = {**_two(figures), "fig13.png": Full()}
    (tmp_path / "cases.csv").write_text("old")
    (tmp_path / reproduce.MANIFEST).write_text(json.dumps({"job": "reproduce",
                                                           "files": ["cases.csv"]}))
    with pytest.raises(OSError, match="No space"):
        reproduce.write(tmp_path, result, broken, force=True)
    assert _tree(tmp_path) == [(reproduce.MANIFEST, False), ("cases.csv", False)]
    assert (tmp_path / "cases.csv").read_text() == "old"
    with pytest.raises(OSError, match="No space"):
        reproduce.write(tmp_path / "new", result, broken)
    assert not (tmp_path / "new").exists()


def test_a_move_that_fails_part_way_leaves_files_a_rerun_may_replace(tmp_path, stepwise, monkeypatch):
    # The manifest is moved first: the files moved before the failure are recorded.
    _, result, figures, _ = stepwise
    real, moved = os.replace, []

    def replace(src, dst):
        if len(moved) == 3:
            raise OSError(5, "Input/output error")
        moved.append(Path(dst).name)
        real(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(OSError, match="Input/output error"):
        reproduce.write(tmp_path, result, _two(figures))
    assert moved[0] == reproduce.MANIFEST
    monkeypatch.setattr(os, "replace", real)
    written = reproduce.write(tmp_path, result, _two(figures), force=True)
    assert sorted(p.name for p in written) == sorted(p.name for p in tmp_path.rglob("*") if p.is_file())


REPOSITORY = Path(reproduce.__file__).resolve().parent.parent


@pytest.mark.parametrize("out", [REPOSITORY, REPOSITORY / "data", REPOSITORY / "data" / "trajectories",
                                 REPOSITORY / "data" / "new", REPOSITORY / "notebooks",
                                 REPOSITORY / "r50lib"])
def test_the_packages_own_folders_are_refused_before_any_work(out, monkeypatch):
    # --out data --force used to replace data/cases.csv, the job's own input; --out . the
    # project's README.md
    def never(*args, **kwargs):
        raise AssertionError("computed before the output folder was checked")

    monkeypatch.setattr(reproduce, "run", never)
    with pytest.raises(ValueError, match=r"^--out: .* belongs to r50lib .*choose a folder of "
                                         r"your own"):
        reproduce.reproduce(out, force=True, progress=False, methods=("lqr", "optimal"))
    assert not (REPOSITORY / "data" / "new").exists()


def test_a_new_folder_in_the_repository_root_is_the_users():
    assert reproduce.check_out(REPOSITORY / "results-new-for-test", reproduce.FILES) == (
        REPOSITORY / "results-new-for-test")


@pytest.mark.parametrize("name", ["cases.csv", "README.md", "figures/fig02.png"])
def test_force_replaces_only_the_files_reproduce_wrote_there(tmp_path, monkeypatch, name):
    (tmp_path / name).parent.mkdir(exist_ok=True)
    (tmp_path / name).write_text("mine")
    monkeypatch.setattr(reproduce, "run", lambda *a, **k: pytest.fail("work started"))
    with pytest.raises(ValueError, match=rf"^--out: .*{name}' exists and was not written by "
                                         rf"reproduce; --force replaces only"):
        reproduce.reproduce(tmp_path, force=True, progress=False, methods=("lqr", "optimal"))
    assert (tmp_path / name).read_text() == "mine"


def test_force_replaces_a_file_reproduce_wrote_there(tmp_path, stepwise):
    _, result, figures, _ = stepwise
    figures = _two(figures)
    written = reproduce.write(tmp_path, result, figures)
    manifest = json.loads((tmp_path / reproduce.MANIFEST).read_text())
    assert manifest["job"] == "reproduce"
    assert sorted(manifest["files"]) == sorted(str(p.relative_to(tmp_path)) for p in written
                                               if p.name != reproduce.MANIFEST)
    (tmp_path / "cases.csv").write_text("edited")
    reproduce.write(tmp_path, result, figures, force=True)
    assert (tmp_path / "cases.csv").read_text() != "edited"


def test_a_manifest_of_another_job_is_refused(tmp_path, monkeypatch):
    (tmp_path / reproduce.MANIFEST).write_text("not json")
    monkeypatch.setattr(reproduce, "run", lambda *a, **k: pytest.fail("work started"))
    with pytest.raises(ValueError, match="is not a manifest of reproduce"):
        reproduce.reproduce(tmp_path, force=True, progress=False, methods=("lqr", "optimal"))


def test_ctrl_c_after_the_files_are_written_says_they_are(tmp_path, monkeypatch):
    monkeypatch.setattr(reproduce, "run", lambda planned, progress, workers: "result")
    monkeypatch.setattr(reproduce, "draw", lambda result, progress: {})
    monkeypatch.setattr(reproduce, "write", lambda out, *a, **k: [out / "cases.csv"])

    def interrupted(result):
        raise KeyboardInterrupt

    monkeypatch.setattr(reproduce, "report", interrupted)
    with pytest.raises(_output.Interrupted, match=r"^reproduce had written its 1 "
                                                  r"files to .*report is missing$"):
        reproduce.reproduce(tmp_path / "new", progress=False, methods=("lqr", "optimal"))


def test_ctrl_c_while_the_files_are_moved_into_place_waits_for_all(tmp_path, stepwise,
                                                                   monkeypatch):
    _, result, figures, _ = stepwise
    figures = _two(figures)
    real = os.replace
    calls = []

    def replace_after_ctrl_c(src, dst):
        if not calls:
            os.kill(os.getpid(), signal.SIGINT)      # Ctrl-C as the first file moves
        calls.append(dst)
        real(src, dst)

    monkeypatch.setattr(os, "replace", replace_after_ctrl_c)
    with pytest.raises(_output.Interrupted, match=r"^the 8 files of reproduce were "
                                                  r"written to .* before the "
                                                  r"interruption took effect"):
        reproduce.write(tmp_path / "out", result, figures)
    monkeypatch.undo()
    assert len(calls) == 8
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == OUTPUTS
