"""Tests of r50lib.sweep_job, the weight sweep job, through ``python -m r50lib sweep``."""

import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import matplotlib
import pandas as pd
import pytest

from r50lib import _store, cli, model, sweep, sweep_job, tradeoff, trajectories

matplotlib.use("Agg")
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def reference_csv(tmp_path_factory):
    """A 4 s reference (20 ft north, 1 s hover) as a trajectory CSV file."""
    ref = trajectories.from_waypoints([[20.0, 0.0, 2.0]], speed=10.0, dt=0.1, hold=2.0)
    return trajectories.to_csv(ref, tmp_path_factory.mktemp("ref") / "short.csv")


def _argv(out, reference_csv, *extra):
    return ["sweep", "--out", str(out), "--trajectory", str(reference_csv), "--eta", "0.5",
            "5", "--q", "1", "--r", "0.1", "1", "--no-progress", *extra]


@pytest.mark.slow
def test_sweep_command_writes_table_and_figure(tmp_path, reference_csv, capsys):
    out = tmp_path / "grid.parquet"
    # one loop per chunk: four chunks, so that two worker processes fly them
    assert cli.main(_argv(out, reference_csv, "--workers", "2", "--chunk-size", "1")) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("4 designs, 4 stable; Pareto front")
    table = pd.read_parquet(out)
    assert list(table.columns) == list(sweep.COLUMNS) and len(table) == 4
    expected = sweep.run(model.r50("cruise"), trajectories.from_csv(reference_csv),
                         [0.5, 5.0], [1.0], [0.1, 1.0], progress=False)
    pd.testing.assert_frame_equal(table, expected)
    figure = tmp_path / "grid.pareto.png"
    assert figure.read_bytes()[:8] == PNG
    # every front row is printed, with its weights
    for _, row in tradeoff.pareto_front(expected).iterrows():
        assert f"{row['energy']:.4g}" in printed

    # the same command again finds the sweep done and leaves the table as it was
    before = out.read_bytes()
    assert cli.main(_argv(out, reference_csv, "--chunk-size", "1")) == 0
    assert out.read_bytes() == before


@pytest.mark.parametrize("extra, message", [
    (["--eta", "0"], "eta must be > 0"),
    (["--figure", "pareto.txt"], "--figure must end in"),
    (["--dt", "0.5"], "dt must be in"),
    (["--workers", "0"], "--workers must be an integer"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "--workers and --scheduler"),
    (["--eta", "0", "--scheduler", "tcp://127.0.0.1:1"], "eta must be > 0"),
    (["--trajectory", "no-such-file.csv"], "--trajectory must be one of"),
    (["--out", "nodir/s.csv"], "--out: directory nodir does not exist"),
    (["--out", "s.txt"], "--out must end in .parquet or .csv"),
    (["--figure", "nodir/p.png"], "--figure must end in .png, .pdf, .svg in an existing folder"),
    (["--dt", "1e-12"], "dt = 1e-12 s is too small: its arrays would need about"),
    (["--q", "1e300"], "design failed"),
])
def test_sweep_command_rejects_bad_arguments(tmp_path, reference_csv, capsys, monkeypatch,
                                             extra, message):
    monkeypatch.chdir(tmp_path)
    status = cli.main(_argv(tmp_path / "s.csv", reference_csv, *extra))
    err = capsys.readouterr().err
    if message == "design failed":     # refused weights are a row of the table, not an error
        errors = pd.read_csv(tmp_path / "s.csv")["error"]
        assert status == 0 and errors.str.startswith("design failed: Q must have its largest "
                                                     "entry in [1e-08, 1e+08]").all()
        return
    assert status == 2 and message in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("make, option, message", [
    (lambda d: (d / "s.csv").mkdir(), "--out", "s.csv' is a folder where this sweep writes a file"),
    (lambda d: (d / "s.csv.parts").write_text("x"), "--out", "s.csv.parts' is a file where this "
                                                             "sweep puts its s.csv.parts folder"),
    (lambda d: (d / "s.pareto.png").mkdir(), "--figure", "--figure: "),
])
def test_sweep_command_checks_its_output_paths_first(tmp_path, reference_csv, capsys, make,
                                                     option, message):
    make(tmp_path)
    before = sorted(tmp_path.rglob("*"))
    assert cli.main(_argv(tmp_path / "s.csv", reference_csv)) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {option}") and message in err
    assert sorted(tmp_path.rglob("*")) == before


def test_sweep_command_names_the_scheduler_option_for_a_bad_address(tmp_path, reference_csv,
                                                                      capsys):
    pytest.importorskip("distributed")
    assert cli.main(_argv(tmp_path / "s.csv", reference_csv, "--scheduler", "not a url")) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --scheduler: cannot connect to 'not a url'")
    assert "give the address of a dask scheduler" in err


def test_sweep_command_keeps_a_users_figure(tmp_path, reference_csv, capsys):
    mine = tmp_path / "s.pareto.png"
    mine.write_text("my own figure")
    assert cli.main(_argv(tmp_path / "s.csv", reference_csv)) == 2
    assert "--figure" in capsys.readouterr().err
    assert mine.read_text() == "my own figure"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.pareto.png"]


def test_a_rerun_keeps_a_figure_the_sweep_did_not_write(tmp_path, reference_csv, capsys):
    out = tmp_path / "s.csv"
    assert cli.main(_argv(out, reference_csv)) == 0
    mine = tmp_path / "mine.png"
    mine.write_text("my own figure")
    assert cli.main(_argv(out, reference_csv, "--figure", str(mine))) == 2
    assert "mine.png' exists and was not written by this sweep" in capsys.readouterr().err
    assert mine.read_text() == "my own figure"
    figure = tmp_path / "s.pareto.png"
    figure.unlink()
    figure.symlink_to(mine)                      # a link where its own figure was
    assert cli.main(_argv(out, reference_csv)) == 0
    assert mine.read_text() == "my own figure" and figure.read_bytes()[:8] == PNG


def test_sweep_command_reports_an_unreachable_scheduler(tmp_path, reference_csv, capsys,
                                                        monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(_store, "SCHEDULER_TIMEOUT", "1s")
    assert cli.main(_argv(tmp_path / "s.csv", reference_csv, "--scheduler",
                          "tcp://127.0.0.1:9")) == 2
    assert "--scheduler: cannot connect" in capsys.readouterr().err


def test_sweep_on_a_dask_scheduler(tmp_path, reference_csv):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        table = sweep_job.weight_sweep(tmp_path / "s.csv", trajectory=str(reference_csv),
                                 eta=[1.0], q=[1.0], r=[0.1, 1.0], progress=False,
                                 scheduler=cluster.scheduler_address, stream=io.StringIO())
    assert table["stable"].all() and len(table) == 2
    assert (tmp_path / "s.pareto.png").read_bytes()[:8] == PNG


def test_the_summary_says_why_designs_are_not_stable(tmp_path, reference_csv):
    stream = io.StringIO()
    sweep_job.weight_sweep(tmp_path / "s.csv", trajectory=str(reference_csv), eta=[1.0],
                           q=[0.1, 10.0], r=[0.01, 1.0], progress=False, stream=stream)
    first = stream.getvalue().splitlines()[0]
    assert first.startswith(f"4 designs, 3 stable (not stable: 1 sampled-data loop unstable "
                            f"at dt = 0.01 s; the error column of {tmp_path / 's.csv'} says "
                            f"more); Pareto front")


def test_the_sweeps_own_input_is_never_its_output(tmp_path, reference_csv, capsys):
    mine = tmp_path / "ref.csv"
    mine.write_bytes(reference_csv.read_bytes())
    argv = _argv(mine, reference_csv)
    argv[argv.index("--trajectory") + 1] = str(mine)
    assert cli.main(argv) == 2
    assert "is the --trajectory the sweep reads" in capsys.readouterr().err
    assert mine.read_bytes() == reference_csv.read_bytes()


def test_sweep_workers_are_capped_by_the_work(tmp_path, reference_csv, capsys):
    assert cli.main(_argv(tmp_path / "s.csv", reference_csv, "--workers", "32",
                          "--chunk-size", "4")) == 0
    assert "--workers 32: 1 process (the work is 1 chunk;" in capsys.readouterr().err


def test_sweep_command_without_stable_design_writes_no_figure(tmp_path, reference_csv):
    # q / r = 1000 at dt = 0.01 s: every sampled loop is unstable
    stream = io.StringIO()
    table = sweep_job.weight_sweep(tmp_path / "s.csv", trajectory=str(reference_csv), eta=[1.0],
                             q=[10.0], r=[0.01], progress=False, stream=stream)
    assert not table["stable"].any()
    assert "none stable" in stream.getvalue()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.csv", "s.csv.parts"]


# ----------------------------------------------------- worker processes and signals

ROOT = Path(__file__).resolve().parent.parent


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (from /proc)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def _alive(pid: int) -> bool:
    """Running (an exited child of a reaping-less init stays a zombie: not alive)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _start_sweep(tmp_path, reference_csv):
    """A sweep with two workers that runs for a while: many one-loop chunks."""
    etas = [str(0.1 + 0.01 * k) for k in range(60)]
    argv = [sys.executable, "-m", "r50lib", "sweep", "--out", str(tmp_path / "s.csv"),
            "--trajectory", str(reference_csv), "--eta", *etas, "--q", "1", "--r", "1",
            "--workers", "2", "--chunk-size", "1", "--no-progress"]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    # As in a terminal, Ctrl-C has its default action: a shell that runs the tests in the
    # background (`make test &`) starts them with SIGINT ignored, which Python inherits.
    proc = subprocess.Popen(argv, cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while len(_children(proc.pid)) < 2 and proc.poll() is None:
        assert time.monotonic() < deadline, "the sweep started no workers"
        time.sleep(0.05)
    assert proc.poll() is None, "the sweep finished before it could be interrupted"
    return proc, _children(proc.pid)


def _gone_within(pids, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while any(_alive(p) for p in pids):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_exit_when_the_sweep_is_killed(tmp_path, reference_csv):
    # SIGKILL leaves no chance to clean up: the workers must notice their parent is gone
    proc, workers = _start_sweep(tmp_path, reference_csv)
    try:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        assert _gone_within(workers, 5.0), [p for p in workers if _alive(p)]
    finally:
        for pid in workers:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_ctrl_c_prints_one_line_saying_what_is_kept(tmp_path, reference_csv):
    # Ctrl-C in a terminal signals the whole process group: the sweep and its workers
    proc, workers = _start_sweep(tmp_path, reference_csv)
    deadline = time.monotonic() + 60   # the parts folder is made with the first finished chunk
    while not (tmp_path / "s.csv.parts" / "manifest.json").is_file() and proc.poll() is None:
        assert time.monotonic() < deadline, "no chunk finished"
        time.sleep(0.05)
    try:
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("interrupted: ")
    assert lines[0].endswith(f"chunks are kept in {tmp_path / 's.csv.parts'}; run the same "
                             f"command again to resume")
    assert _gone_within(workers, 5.0)
    assert (tmp_path / "s.csv.parts" / "manifest.json").is_file() and not (tmp_path / "s.csv").exists()
