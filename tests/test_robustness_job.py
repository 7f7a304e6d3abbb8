"""Tests of r50lib.robustness_job, the Monte-Carlo job, through ``python -m r50lib robustness``.

The job flies the feasible paper trajectories (165 s and more); here they are replaced by a
short hop so that the tests take seconds.
"""

from pathlib import Path

import matplotlib
import pandas as pd
import pytest

from r50lib import _output, _store, cli, robustness, robustness_job, tracker
from r50lib import trajectories as tr
from r50lib.nonlinear import R50

matplotlib.use("Agg")
PNG = b"\x89PNG\r\n\x1a\n"
HOP = tr.from_waypoints([(6.0, 3.0, 1.0)], 2.0, robustness_job.DT, hold=0.5, max_accel=1.0)


@pytest.fixture(autouse=True)
def short_path(monkeypatch):
    monkeypatch.setattr(robustness_job.trajectories, "feasible_trajectory", lambda name, dt: HOP)


def _argv(out, *extra):
    return ["robustness", "--out", str(out), "--samples", "3", "--chunk-size", "2",
            "--no-progress", *extra]


@pytest.mark.slow
def test_robustness_command_writes_table_and_figure_and_resumes(tmp_path, capsys):
    out = tmp_path / "mc.parquet"
    assert cli.main(_argv(out, "--gusts", "light", "--workers", "2")) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("flight-worthy tracker") and "3 samples: 100.0 % stable" in printed
    assert "parameters that matter most" in printed
    table = pd.read_parquet(out)
    heli = R50()
    expected = robustness.monte_carlo(heli, tracker.tracker(heli, HOP), HOP, 3, wind="light",
                                      chunk_size=2, progress=False)
    pd.testing.assert_frame_equal(table, expected)
    assert (tmp_path / "mc.robustness.png").read_bytes()[:8] == PNG
    before = out.read_bytes()
    assert cli.main(_argv(out, "--gusts", "light")) == 0      # done: nothing flown again
    assert out.read_bytes() == before


def test_the_paper_law_of_a_case(tmp_path, capsys):
    out = tmp_path / "paper.csv"
    assert cli.main(_argv(out, "--controller", "paper", "--case", "1", "--design-model",
                          "cruise", "--figure", str(tmp_path / "f.svg"))) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("paper's law, Case 1 weights (eta = 0.01") and "R-50 cruise" in printed
    assert len(pd.read_csv(out, index_col=0)) == 3 and (tmp_path / "f.svg").is_file()


@pytest.mark.parametrize("extra, message", [
    (["--sigma", "-0.1"], "sigma must be >= 0"),
    (["--sigma", "nan"], "sigma must be finite"),
    (["--samples", "0"], "samples must be an integer >= 1"),
    (["--case", "7"], "--case must be one of 1, 2, 3, 4"),
    (["--figure", "f.txt"], "--figure must end in"),
    (["--workers", "0"], "--workers must be an integer"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "--workers and --scheduler"),
    (["--sigma", "1e6"], f"--sigma must be at most {robustness.MAX_SIGMA:g}"),
    (["--samples", "1000000000"], "--samples = 1000000000 would need about"),
    (["--chunk-size", "0"], "--chunk-size must be an integer >= 1"),
    (["--case", "1"], "--case and --design-model choose the paper's law"),
    (["--design-model", "cruise"], "--case and --design-model choose the paper's law"),
])
def test_robustness_command_rejects_bad_arguments(tmp_path, capsys, monkeypatch, extra, message):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(robustness_job, "_controller", lambda *a: pytest.fail("work started"))
    assert cli.main(_argv(tmp_path / "mc.csv", *extra)) == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("out, message", [("/proc/mc.csv", "--out: cannot write in /proc"),
                                          ("mc.xlsx", "--out must end in"),
                                          ("no/mc.csv", "--out: directory")])
def test_unwritable_or_wrong_outputs_are_refused_first(tmp_path, capsys, monkeypatch, out, message):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(robustness_job, "_controller", lambda *a: pytest.fail("work started"))
    assert cli.main(_argv(out)) == 2
    assert capsys.readouterr().err.startswith(f"error: {message}")
    assert list(tmp_path.iterdir()) == []


def test_files_of_others_are_never_overwritten(tmp_path, capsys):
    mine = tmp_path / "mc.png"
    mine.write_text("my figure")
    assert cli.main(_argv(tmp_path / "mc.csv", "--figure", str(mine))) == 2
    assert "--figure: " in capsys.readouterr().err and mine.read_text() == "my figure"
    table = tmp_path / "other.csv"
    table.write_text("a,b\n1,2\n")
    assert cli.main(_argv(table)) == 2
    assert "exists and was not written by this study" in capsys.readouterr().err
    assert table.read_text() == "a,b\n1,2\n"


def test_choices_are_refused_by_argparse(capsys):
    for extra in (["--gusts", "gale"], ["--controller", "mpc"], ["--design-model", "forward"]):
        with pytest.raises(SystemExit) as exit_info:
            cli.main(_argv("mc.csv", *extra))
        assert exit_info.value.code == 2
        assert extra[1] in capsys.readouterr().err


@pytest.mark.parametrize("error, status", [(ValueError("bad"), 2), (OSError(28, "full"), 1),
                                           (KeyboardInterrupt(), 130)])
def test_errors_become_one_line_and_an_exit_status(monkeypatch, capsys, error, status):
    def fail(*args, **kwargs):
        raise error

    monkeypatch.setattr(robustness_job, "robustness_study", fail)
    assert cli.main(["robustness", "--out", "s.csv"]) == status
    assert capsys.readouterr().err.count("\n") == 1


def test_a_figure_link_is_replaced_never_written_through(tmp_path, capsys):
    # a link to an existing file and a dangling one (its target outside the folder)
    out = tmp_path / "mc.csv"
    assert cli.main(_argv(out)) == 0
    precious, outside = tmp_path / "precious.png", tmp_path / "elsewhere" / "new.png"
    precious.write_text("do not touch")
    outside.parent.mkdir()
    for target in (precious, outside):
        (tmp_path / "mc.robustness.png").unlink()
        (tmp_path / "mc.robustness.png").symlink_to(target)
        assert cli.main(_argv(out)) == 0
        figure = tmp_path / "mc.robustness.png"
        assert not figure.is_symlink() and figure.read_bytes()[:8] == PNG
    assert precious.read_text() == "do not touch" and not outside.exists()


def test_a_rerun_keeps_a_figure_the_study_did_not_write(tmp_path, capsys):
    # the table exists (the same study run again), but --figure names a user's file
    out = tmp_path / "mc.csv"
    assert cli.main(_argv(out)) == 0
    mine = tmp_path / "mine.png"
    mine.write_text("my figure")
    assert cli.main(_argv(out, "--figure", str(mine))) == 2
    assert "mine.png' exists and was not written by this study" in capsys.readouterr().err
    assert mine.read_text() == "my figure"
    assert cli.main(_argv(out)) == 0            # its own figure is replaced


def test_ctrl_c_after_the_table_is_written_says_so(tmp_path, capsys, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(robustness, "nominal", interrupted)   # drawing the figure
    out = tmp_path / "mc.csv"
    assert cli.main(_argv(out)) == 130
    assert capsys.readouterr().err == (
        f"interrupted: the table {out} is written, the figure {tmp_path / 'mc.robustness.png'} "
        f"and the summary are not; run the same command again to resume\n")
    assert out.is_file()


@pytest.mark.parametrize("error, status, message", [
    (_store.WorkerLost("a worker process died (killed, or out of memory); 1 of 2 chunks are "
                       "kept in mc.csv.parts; run the same command again to resume"), 1,
     "error: a worker process died"),
    (_output.Interrupted("done", then=""), 130, "interrupted: done\n"),
])
def test_a_lost_worker_and_a_kept_result_are_one_line(monkeypatch, capsys, error, status,
                                                     message):
    def fail(*args, **kwargs):
        raise error

    monkeypatch.setattr(robustness_job, "robustness_study", fail)
    assert cli.main(["robustness", "--out", "s.csv"]) == status
    err = capsys.readouterr().err
    assert err.startswith(message) and err.count("\n") == 1


def test_the_paper_law_says_which_model_it_is_designed_on(tmp_path, capsys):
    assert cli.main(_argv(tmp_path / "paper.csv", "--controller", "paper")) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("paper's law, Case 3 weights")
    assert lines[1] == ("designed on the hover model (the flight's nominal model); the paper "
                        "designs on cruise: --design-model cruise flies the law as published")


def test_a_ranking_from_few_samples_is_flagged(tmp_path, capsys):
    assert cli.main(_argv(tmp_path / "mc.csv")) == 0
    printed = capsys.readouterr().out
    need = robustness.ranking_samples(len(robustness.drawn_parameters()))
    assert need == 180
    assert (f"warning: 3 samples are too few to rank 17 parameters: trust the ranking from "
            f"about {need} samples on") in printed


def test_workers_are_capped_by_the_work_and_the_cores(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(robustness_job._store, "cores", lambda: 1)
    assert cli.main(_argv(tmp_path / "mc.csv", "--workers", "32")) == 0
    assert ("--workers 32: 1 process (the work is 2 chunks; this machine has 1 core)"
            in capsys.readouterr().err)


def test_a_small_study_shows_its_progress_by_aircraft(tmp_path, capsys):
    assert cli.main(["robustness", "--out", str(tmp_path / "mc.csv"), "--samples", "2"]) == 0
    err = capsys.readouterr().err
    assert "2.0/2 aircraft" in err


def test_the_readme_example_writes_into_an_ignored_folder():
    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    assert "python -m r50lib robustness --out sweeps/mc.parquet" in readme
    assert "--out mc.parquet" not in readme
