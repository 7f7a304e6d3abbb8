"""Tests of r50lib.cli: parsing and the one place where errors become one line and a status."""

import subprocess
import sys

import pytest

from r50lib import _output, cli, sweep_job
from r50lib import reproduce as reproduce_job

FAST_DT = "0.025"


def test_refuses_a_non_empty_folder_without_force(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("R50LIB_MAKE_COMMAND", raising=False)
    (tmp_path / "keep.txt").write_text("mine")
    assert cli.main(["reproduce", "--out", str(tmp_path), "--dt", FAST_DT]) == 2
    assert "is not empty; use --force to write into it" in capsys.readouterr().err
    assert [p.name for p in tmp_path.iterdir()] == ["keep.txt"]


def test_run_by_make_the_force_hint_is_the_make_command(tmp_path, capsys, monkeypatch):
    # the Makefile sets R50LIB_MAKE_COMMAND, so the hint is what the user must type
    monkeypatch.setenv("R50LIB_MAKE_COMMAND", "make reproduce")
    (tmp_path / "keep.txt").write_text("mine")
    assert cli.main(["reproduce", "--out", str(tmp_path)]) == 2
    assert "use make reproduce ARGS=--force to write into it" in capsys.readouterr().err


def test_options_reach_the_job(monkeypatch):
    seen = {}
    monkeypatch.setattr(reproduce_job, "reproduce", lambda out, **kwargs: seen.update(out=out,
                                                                                     **kwargs))
    monkeypatch.delenv("R50LIB_MAKE_COMMAND", raising=False)
    assert cli.main(["reproduce", "--out", "elsewhere", "--dt", "0.1", "--force",
                     "--no-progress", "--methods", "lqr", "optimal", "--workers", "1"]) == 0
    assert seen == {"out": "elsewhere", "force": True, "dt": 0.1, "progress": False,
                    "methods": ["lqr", "optimal"], "force_option": "--force", "workers": 1}
    assert cli.main(["reproduce", "--no-progress"]) == 0
    assert seen["out"] == "results" and seen["workers"] is None


@pytest.mark.parametrize("dt", ["0", "-0.01", "0.5", "nan"])
def test_rejects_dt_before_writing(tmp_path, capsys, dt):
    out = tmp_path / "new"
    assert cli.main(["reproduce", "--out", str(out), "--dt", dt]) == 2
    assert "dt" in capsys.readouterr().err
    assert not out.exists()


def test_rejects_a_file_as_out(tmp_path, capsys):
    target = tmp_path / "file.txt"
    target.write_text("x")
    assert cli.main(["reproduce", "--out", str(target)]) == 2
    assert "not a folder" in capsys.readouterr().err


@pytest.mark.slow
def test_module_entry_point():
    done = subprocess.run([sys.executable, "-m", "r50lib", "reproduce", "--help"],
                          capture_output=True, text=True, check=True)
    assert "--force" in done.stdout and "--dt" in done.stdout


@pytest.mark.slow
def test_help_says_what_the_program_does_in_plain_sentences():
    done = subprocess.run([sys.executable, "-m", "r50lib", "--help"], capture_output=True,
                          text=True, check=True)
    assert "``" not in done.stdout and ":func:" not in done.stdout
    description = " ".join(done.stdout.split("\n\n")[1].split())
    assert description == ("Reproduce Budiyono & Wibowo's optimal tracking controller for the "
                           "R-50 helicopter (Cases 1-4: verdicts on the paper's claims, Table 2, "
                           "Figs. 2-13), or sweep its weights.")
    assert "python -m r50lib COMMAND --help" in " ".join(done.stdout.split())


@pytest.mark.parametrize("error, status, message", [
    (ValueError("dt must be\n  in (0, 0.1]"), 2, "error: dt must be in (0, 0.1]"),
    (TypeError("progress must be True or False"), 2, "error: progress must be True or False"),
    (OSError(28, "No space left on device"), 1, "error: [Errno 28] No space left on device"),
    (KeyboardInterrupt(), 130, "interrupted: nothing was written"),
    (_output.Interrupted("3 of 12 chunks are kept in s.csv.parts"), 130,
     "interrupted: 3 of 12 chunks are kept in s.csv.parts; run the same command again to "
     "resume"),
])
@pytest.mark.parametrize("command, module, name", [
    (["reproduce"], reproduce_job, "reproduce"),
    (["sweep", "--out", "s.csv"], sweep_job, "weight_sweep"),
])
def test_errors_become_one_line_and_an_exit_status(monkeypatch, capsys, command, module, name,
                                                    error, status, message):
    def fail(*args, **kwargs):
        raise error

    monkeypatch.setattr(module, name, fail)
    assert cli.main(command) == status
    err = capsys.readouterr().err
    assert err.startswith(message) and err.count("\n") == 1


def test_unknown_options_are_refused_by_argparse(capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["reproduce", "--fast"])
    assert exit_info.value.code == 2
    assert "--fast" in capsys.readouterr().err
