"""Tests of r50lib._store: chunk files, fingerprints, the scheduler and the scaffold, on toy chunks.

The rules of the output paths themselves are tested in test_output.py.
"""

import os
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pandas as pd
import pytest

from r50lib import _output, _store

DTYPES = {"x": float, "ok": bool, "note": str}


def _square(shared, chunk):
    return pd.DataFrame({"x": [shared * v for v in chunk], "ok": [v > 1 for v in chunk],
                         "note": ["" if v > 1 else "small" for v in chunk]})


def _store_at(out, fingerprint="abc", n_chunks=3):
    return _store.Store(out, fingerprint, n_chunks, dtypes=DTYPES, what="toy",
                        writer="test_store", inputs="the chunks")


@pytest.mark.parametrize("suffix", _store.FORMATS)
def test_chunks_round_trip_and_resume(tmp_path, suffix):
    out = tmp_path / f"toy{suffix}"
    chunks = [[1.0, float("nan")], [2.0], [3.0]]
    first = _store.run_chunks(_square, 2.0, chunks, store=_store_at(out))
    assert sorted(p.name for p in (tmp_path / f"toy{suffix}.parts").iterdir()) == [
        f"chunk-00000{i}-of-000003{suffix}" for i in range(3)] + ["manifest.json"]

    def fail(shared, chunk):
        raise AssertionError("a stored chunk was computed again")

    again = _store.run_chunks(fail, 2.0, chunks, store=_store_at(out))
    for a, b in zip(first, again, strict=True):  # NaN, bool and "" survive a CSV
        pd.testing.assert_frame_equal(a, b)
    assert again[1]["note"].tolist() == [""] and again[0]["x"].isna().tolist() == [False, True]


def test_a_file_of_another_kind_or_run_is_refused(tmp_path):
    mine = tmp_path / "mine.csv"
    mine.write_text("a\n1\n")
    with pytest.raises(ValueError, match="is not a toy written by test_store"):
        _store.run_chunks(_square, 1.0, [[1.0]], store=_store_at(mine))
    assert mine.read_text() == "a\n1\n" and not (tmp_path / "mine.csv.parts").exists()
    out = tmp_path / "toy.parquet"
    _store.run_chunks(_square, 1.0, [[1.0]], store=_store_at(out, n_chunks=1))
    with pytest.raises(ValueError, match=r"belongs to a different toy \(the chunks differ\)"):
        _store.run_chunks(_square, 1.0, [[1.0]], store=_store_at(out, "other", n_chunks=1))


def test_fingerprint_depends_on_meta_and_arrays():
    base = _store.fingerprint({"dt": 0.01}, [[1.0, 2.0]])
    assert base == _store.fingerprint({"dt": 0.01}, [[1.0, 2.0]])
    assert base != _store.fingerprint({"dt": 0.02}, [[1.0, 2.0]])
    assert base != _store.fingerprint({"dt": 0.01}, [[1.0, 2.5]])


@pytest.mark.parametrize("out, match", [("t.xlsx", "must end in"), ("no/t.csv", "directory")])
def test_check_table(tmp_path, monkeypatch, out, match):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match=f"^out.*{match}"):
        _store.check_table(out)


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")
def test_an_unwritable_folder_is_refused_before_any_work():
    # /proc takes no new files, not even from root (whom permission bits do not stop)
    with pytest.raises(ValueError, match=r"^out: cannot write in /proc"):
        _store.check_table("/proc/table.csv")


def test_executor_gets_a_bounded_number_of_chunks_at_a_time(monkeypatch):
    lock = threading.Lock()

    class Counting(ThreadPoolExecutor):
        outstanding = peak = 0

        def submit(self, fn, *args):
            with lock:
                Counting.outstanding += 1
                Counting.peak = max(Counting.peak, Counting.outstanding)

            def counted(*a):
                try:
                    return fn(*a)
                finally:  # before the future completes, so before the scheduler sees it
                    with lock:
                        Counting.outstanding -= 1

            return super().submit(counted, *args)

    monkeypatch.setattr(_store, "MAX_IN_FLIGHT", 2)
    chunks = [[float(i)] for i in range(7)]
    with Counting(max_workers=4) as pool:
        results = _store.run_chunks(_square, 3.0, chunks, executor=pool)
    assert Counting.peak == 2
    assert [float(r["x"].iloc[0]) for r in results] == [3.0 * i for i in range(7)]


# ----------------------------------------------------------- the table's paths, links


@pytest.mark.parametrize("folder", ["", "data", "data/trajectories", "r50lib", "notebooks",
                                    "tests", "requirements"])
def test_the_packages_own_folders_are_refused(folder):
    repository = Path(_store.__file__).resolve().parent.parent
    with pytest.raises(ValueError, match=r"^--out: .* belongs to r50lib .*choose a folder of "
                                         r"your own"):
        _store.check_table(repository / folder / "table.csv", "--out")


def test_a_link_in_place_of_the_parts_folder_is_refused(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (tmp_path / "t.csv.parts").symlink_to(elsewhere, target_is_directory=True)
    with pytest.raises(ValueError, match=r"t.csv.parts' is a link where this toy puts its "
                                         r"t.csv.parts folder, and not one it made"):
        _store.check_table(tmp_path / "t.csv", what="this toy")


def test_a_link_in_place_of_the_table_is_refused_unless_the_job_wrote_it(tmp_path):
    (tmp_path / "t.csv").symlink_to(tmp_path / "nowhere.csv")
    with pytest.raises(ValueError, match="is not a toy written by test_store"):
        _store.run_chunks(_square, 1.0, [[1.0]], store=_store_at(tmp_path / "t.csv", n_chunks=1))
    assert not (tmp_path / "nowhere.csv").exists()


def test_a_failed_start_leaves_nothing_that_blocks_the_fix(tmp_path):
    out = tmp_path / "t.csv"

    def fails(shared, chunk):
        raise ValueError("a bad argument found by the first chunk")

    with pytest.raises(ValueError, match="first chunk"):
        _store.run_chunks(fails, 1.0, [[1.0], [2.0]], store=_store_at(out, n_chunks=2))
    assert list(tmp_path.iterdir()) == []      # no .parts/manifest.json to refuse the fix
    _store.run_chunks(_square, 1.0, [[1.0], [2.0]], store=_store_at(out, "fixed", n_chunks=2))


def test_an_interruption_says_exactly_what_is_kept(tmp_path):
    out = tmp_path / "t.csv"

    def interrupted(shared, chunk):
        if chunk == [2.0]:
            raise KeyboardInterrupt
        return _square(shared, chunk)

    with pytest.raises(_output.Interrupted, match=r"^no chunk had finished: nothing is kept$") as nothing:
        _store.run_chunks(interrupted, 1.0, [[2.0]], store=_store_at(out, n_chunks=1))
    assert list(tmp_path.iterdir()) == [] and nothing.value.then.endswith("to start over")
    with pytest.raises(_output.Interrupted, match=rf"^1 of 2 chunks are kept in {out}.parts$"):
        _store.run_chunks(interrupted, 1.0, [[1.0], [2.0]], store=_store_at(out, n_chunks=2))


def test_a_table_is_the_jobs_only_beside_its_chunk_manifest(tmp_path):
    out = tmp_path / "t.csv"
    out.write_text("mine")
    with pytest.raises(ValueError, match=r"^out: .*t.csv' exists and was not written by this toy"):
        _store.check_table(out, what="this toy")
    out.unlink()
    _store.run_chunks(_square, 1.0, [[1.0]], store=_store_at(out, n_chunks=1))
    _store_at(out, n_chunks=1).finish(pd.DataFrame({"x": [1.0]}))
    assert _store.check_table(out, what="this toy") == out


def test_run_table_resumes_and_assembles(tmp_path):
    out = tmp_path / "t.csv"
    calls = []

    def counted(shared, chunk):
        calls.append(chunk)
        return _square(shared, chunk)

    def run(fn):
        return _store.run_table(fn, 2.0, [[1.0], [2.0]], lambda: "abc", out=out, dtypes=DTYPES,
                                what="toy", writer="test_store", inputs="the chunks",
                                assemble=lambda t: t.rename_axis("row"), progress=False)

    first = run(counted)
    assert calls == [[1.0], [2.0]] and first.index.name == "row"
    assert first["x"].tolist() == pytest.approx([2.0, 4.0], rel=1e-12)
    pd.testing.assert_frame_equal(run(counted), first)
    assert len(calls) == 2                       # every chunk was stored: none flown again
    with pytest.raises(TypeError, match="^progress must be"):
        _store.run_table(counted, 2.0, [[1.0]], lambda: "abc", dtypes=DTYPES, what="toy",
                         writer="test_store", inputs="the chunks", progress="yes")
    with pytest.raises(ValueError, match="^out must end in"):
        _store.run_table(counted, 2.0, [[1.0]], lambda: "abc", out=tmp_path / "t.txt",
                         dtypes=DTYPES, what="toy", writer="test_store", inputs="the chunks")


def _dies(shared, chunk):
    os.kill(os.getpid(), signal.SIGKILL)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="kills a worker process")
def test_a_lost_worker_is_one_line_saying_how_to_resume(tmp_path):
    out = tmp_path / "t.csv"
    with pytest.raises(_store.WorkerLost) as lost, _store.process_pool(2) as pool:
        _store.run_chunks(_dies, 1.0, [[1.0], [2.0]], store=_store_at(out, n_chunks=2),
                          executor=pool)
    message = str(lost.value)
    assert "\n" not in message and message.startswith("a worker process died")
    assert message.endswith("nothing is kept; run the same command again to resume "
                            "(with fewer --workers if memory ran out)")


_SET_IN_PARENT: list[str] = []


def _seen_by_worker() -> list[str]:
    return list(_SET_IN_PARENT)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork is Linux's start method")
def test_pool_workers_are_forked_on_linux_whatever_the_default():
    # A forked worker inherits what the parent set at run time; a spawned or forkserver one
    # (Python 3.14's default on Linux) imports this module again and sees an empty list.
    assert _store.fork_context().get_start_method() == "fork"
    _SET_IN_PARENT.append("parent")
    try:
        with _store.process_pool(1) as pool:
            assert pool.submit(_seen_by_worker).result(timeout=60) == ["parent"]
    finally:
        _SET_IN_PARENT.clear()


SLOW = """
import sys, time
sys.path.insert(0, {root!r})
from r50lib import _store

def slow(shared, chunk):
    time.sleep(60)

if __name__ == "__main__":
    with _store.process_pool(2) as pool:
        print("started", flush=True)
        _store.run_chunks(slow, None, [1, 2, 3, 4], executor=pool)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="signals a process group")
def test_ctrl_c_stops_busy_workers_at_once(tmp_path):
    script = tmp_path / "slow.py"
    script.write_text(SLOW.format(root=str(Path(__file__).resolve().parent.parent)))
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        assert proc.stdout.readline().strip() == "started"
        time.sleep(1.0)                          # both workers are in a 60 s chunk
        os.killpg(proc.pid, signal.SIGINT)
        start = time.monotonic()
        proc.wait(timeout=30)
        assert time.monotonic() - start < 5.0
    finally:
        proc.kill()
        proc.communicate()
