"""Resumable chunked work: an on-disk store of finished chunks and the scheduler that fills it.

The module holds one concept: a table computed chunk by chunk: its chunk files, the
processes or the cluster that compute them, and the scaffold every resumable job runs,
:func:`run_table`.

A long computation split into independent chunks (the designs of a weight sweep,
:mod:`r50lib.sweep`; the aircraft of a Monte-Carlo study, :mod:`r50lib.robustness`)
runs chunk by chunk in this process or in any ``concurrent.futures.Executor`` (a
process pool, a dask cluster), and each finished chunk (a DataFrame) is written to disk
at once, so that an interruption loses at most the chunks in flight and running the
same computation again only computes the rest.

On disk, beside the result file ``out`` (``.parquet`` or ``.csv``)::

    <out>.parts/manifest.json                 fingerprint, number of chunks, format,
                                              and the other files the job wrote
    <out>.parts/chunk-000000-of-000012.<fmt>  one file per finished chunk

Every file is written by :func:`r50lib._output.atomic_write` (a temporary name unique
to the writing process, renamed into place), so a chunk file exists only once complete,
two runs writing the same file never collide, and a link in the file's place is
replaced, never written through. The paths are checked by the rules of every job's
output (:func:`check_table`, :func:`r50lib._output.check_out`). The fingerprint is a
hash of everything that decides the results (:func:`fingerprint`); ``out`` and its parts
are only ever replaced when they carry the same fingerprint, so an unrelated file is
never overwritten. The parts folder and its manifest are created with the first
finished chunk: a computation that fails before leaves nothing behind.

Ctrl-C during :func:`run_chunks` raises :class:`r50lib.Interrupted`, whose
message says how many chunks are kept and where; a worker process that dies raises
:class:`WorkerLost`, saying the same. :func:`process_pool` is the process pool to run
chunks in: its workers leave Ctrl-C to the parent, are stopped at once when the parent
is interrupted, and exit when the parent dies (even by SIGKILL), so that they never
outlive it. And the executor of the ``--workers`` / ``--scheduler`` options
(:func:`check_workers`, :func:`pool_size`, :func:`executor`).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import multiprocessing
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import BrokenExecutor, Executor, ProcessPoolExecutor
from contextlib import ExitStack, contextmanager
from pathlib import Path
from queue import SimpleQueue

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from ._output import Interrupted, Manifest, atomic_write, check_out
from ._validation import as_instance

#: Keywords of ``pandas.read_csv`` that read back to the same bits the shortest float
#: reprs ``to_csv`` writes: pandas 3 parses every float exactly (and deprecates
#: ``float_precision``); before it the default parser can be an ulp off, and the
#: round-trip one is exact.
EXACT_FLOATS = {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 else {}

__all__ = ["FORMATS", "VERSION", "MAX_IN_FLIGHT", "ORPHAN_POLL", "SCHEDULER_TIMEOUT",
           "check_table", "parts_manifest", "check_workers", "pool_size", "executor",
           "fingerprint", "NoStore", "Store", "WorkerLost", "fork_context", "process_pool",
           "run_chunks", "chunk_progress", "run_table"]

#: Suffixes of the result files a store writes.
FORMATS = (".parquet", ".csv")
#: How long a job waits for a dask.distributed scheduler (``--scheduler``) before giving up.
SCHEDULER_TIMEOUT = "10s"
#: Version of the on-disk layout (part of every fingerprint).
VERSION = 1
#: Chunks submitted to an executor at a time: each carries the shared data, so a run
#: of many chunks on a cluster should not send them all at once.
MAX_IN_FLIGHT = 256
#: How often (s) a worker of :func:`process_pool` checks that its parent is alive.
ORPHAN_POLL = 0.5


def parts_manifest(out) -> Manifest:
    """The manifest of the table ``out``: ``<out>.parts/manifest.json``, the chunk store's,
    which also records the other files the job wrote (its figure)."""
    out = Path(out)
    return Manifest(out.with_name(out.name + ".parts") / "manifest.json")


def check_table(out, name: str = "out", what: str = "this job") -> Path:
    """``out`` as the path of a table file that a job may write, or ValueError naming ``name``.

    It ends in one of :data:`FORMATS`, and the table and its parts folder obey the rules
    of every job's output paths (:func:`r50lib._output.check_out`): in an existing folder
    of the user's that can be written, not a folder, the parts folder not a file or a
    link; an existing table is this job's only beside a chunk manifest (whether it is
    the same computation, the fingerprint says: :meth:`Store.done`). ``what`` names the
    job in the messages (``"this sweep"``).
    """
    path = Path(out)
    if path.suffix.lower() not in FORMATS:
        raise ValueError(f"{name} must end in {' or '.join(FORMATS)}, got {str(out)!r}")
    manifest = parts_manifest(path)
    check_out(path.parent, [path.name, manifest.path.relative_to(path.parent)], manifest,
              what=what, name=name, create=False,
              owned=[path] if manifest.path.is_file() else [])
    return path


def check_workers(workers, scheduler) -> None:
    """Check the ``--workers`` count (an int >= 1) and that it excludes ``--scheduler``."""
    as_instance(workers, "--workers", int, "an integer >= 1")
    if workers < 1:
        raise ValueError(f"--workers must be an integer >= 1, got {workers!r}")
    if scheduler is not None and workers != 1:
        raise ValueError("--workers and --scheduler exclude each other: the cluster "
                         "decides how many workers run")


def cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def pool_size(workers: int, chunks: int, stream=None) -> int:
    """``workers`` capped by the work (``chunks``) and by the cores of this machine.

    A worker beyond either would only wait (or compete for a core); when the cap applies,
    a line on ``stream`` (default stderr) says so, e.g. ``--workers 32: 1 process (the
    work is 1 chunk; 2 cores)``.
    """
    check_workers(workers, None)
    size = max(1, min(workers, chunks, cores()))
    if size < workers:
        print(f"--workers {workers}: {size} process{'es' if size > 1 else ''} (the work is "
              f"{chunks} chunk{'s' if chunks != 1 else ''}; this machine has {cores()} "
              f"core{'s' if cores() != 1 else ''})",
              file=sys.stderr if stream is None else stream)
    return size


def executor(stack: ExitStack, workers: int, scheduler: str | None) -> Executor | None:
    """The executor of a job's ``--workers`` / ``--scheduler`` (closed with ``stack``):
    a process pool of ``workers`` processes, the executor of a dask.distributed client
    connected to ``scheduler``, or None (this process) for one worker and no scheduler.
    The arguments are checked by :func:`check_workers` first; cap ``workers`` by the work
    with :func:`pool_size`."""
    check_workers(workers, scheduler)
    if scheduler is not None:
        try:
            import distributed
        except ImportError:
            raise ValueError("--scheduler needs dask.distributed: pip install "
                             "'r50lib[dask]'") from None
        try:
            client = distributed.Client(scheduler, timeout=SCHEDULER_TIMEOUT)
        except (OSError, ValueError, TypeError) as exc:   # unreachable, or not an address
            raise ValueError(f"--scheduler: cannot connect to {scheduler!r} ({exc}); give "
                             f"the address of a dask scheduler, e.g. tcp://host:8786") from None
        return stack.enter_context(client).get_executor()
    if workers > 1:
        return stack.enter_context(process_pool(workers))
    return None


def fingerprint(meta: Mapping, arrays: Iterable) -> str:
    """A SHA-256 hash of ``meta`` (JSON-serializable, with :data:`VERSION` added) and of
    the float bytes of ``arrays``, in order."""
    h = hashlib.sha256()
    h.update(json.dumps({"version": VERSION, **meta}).encode())
    for a in arrays:
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return h.hexdigest()


class NoStore:
    """Stands in for :class:`Store` when nothing is written."""

    parts = None

    def done(self) -> set[int]:
        return set()

    def read(self, index: int) -> pd.DataFrame:
        raise KeyError(index)

    def write(self, index: int, frame: pd.DataFrame) -> None:
        pass

    def finish(self, frame: pd.DataFrame) -> None:
        pass


class Store:
    """The chunk files of one computation beside ``out`` (see the module docstring).

    Parameters
    ----------
    out : path-like
        The result file, checked by :func:`check_table`.
    fingerprint : str
        :func:`fingerprint` of the computation.
    n_chunks : int
    dtypes : mapping of column name to float, bool or str
        The column types, restored when a CSV chunk is read back (the empty string of
        a str column stays a string; a float column's "" or "nan" is NaN).
    what, writer, inputs : str
        For the error messages: what the computation is (``"sweep"``), the function
        that writes it and the inputs that decide it.
    """

    def __init__(self, out, fingerprint: str, n_chunks: int, *, dtypes: Mapping[str, type],
                 what: str, writer: str, inputs: str):
        self.out = Path(out)
        self.format = self.out.suffix.lower().lstrip(".")
        self.parts = self.out.with_name(self.out.name + ".parts")
        self.fingerprint = fingerprint
        self.n_chunks = n_chunks
        self.dtypes = dict(dtypes)
        self.what, self.writer, self.inputs = what, writer, inputs

    def _chunk_path(self, index: int) -> Path:
        return self.parts / f"chunk-{index:06d}-of-{self.n_chunks:06d}.{self.format}"

    def _manifest(self) -> dict | None:
        return parts_manifest(self.out).read()

    def done(self) -> set[int]:
        """Indices of finished chunks; raise ValueError if ``out`` is not ours."""
        if self.out.exists() and not self.out.is_file():
            raise ValueError(f"out must be a file path, {self.out} is a directory")
        manifest = self._manifest()
        if manifest is None:
            if os.path.lexists(self.out):
                raise ValueError(f"out: {self.out} exists and is not a {self.what} written by "
                                 f"{self.writer}; remove it or choose another path")
            if self.parts.exists():
                raise ValueError(f"out: {self.parts} exists but holds no {self.what} manifest; "
                                 f"remove it or choose another path")
            return set()
        if manifest.get("fingerprint") != self.fingerprint:
            raise ValueError(f"out: {self.out} belongs to a different {self.what} ({self.inputs} "
                             f"differ); remove it and {self.parts} or choose another path")
        return {i for i in range(self.n_chunks) if self._chunk_path(i).is_file()}

    def write(self, index: int, frame: pd.DataFrame) -> None:
        """Store a finished chunk; the first creates the parts folder and its manifest."""
        self.parts.mkdir(exist_ok=True)
        if self._manifest() is None:
            parts_manifest(self.out).write({"fingerprint": self.fingerprint,
                                            "n_chunks": self.n_chunks, "format": self.format,
                                            "version": VERSION, "files": []})
        atomic_write(self._chunk_path(index), lambda p: self._write_frame(frame, p, index=False))

    def read(self, index: int) -> pd.DataFrame:
        path = self._chunk_path(index)
        if self.format == "parquet":
            frame = pd.read_parquet(path)
        else:
            floats = [c for c, t in self.dtypes.items() if t is float]
            frame = pd.read_csv(path, keep_default_na=False, **EXACT_FLOATS,
                                dtype={c: str for c, t in self.dtypes.items() if t is str},
                                na_values={c: ["", "nan", "NaN"] for c in floats})
        return frame.astype({c: t for c, t in self.dtypes.items() if t is not str})

    def finish(self, frame: pd.DataFrame) -> None:
        """Write the whole result to ``out``, index included."""
        atomic_write(self.out, lambda p: self._write_frame(frame, p, index=True))

    def _write_frame(self, frame: pd.DataFrame, path: Path, *, index: bool) -> None:
        if self.format == "parquet":
            frame.to_parquet(path, index=index)
        else:
            frame.to_csv(path, index=index)


class WorkerLost(RuntimeError):
    """A worker process of :func:`run_chunks` died (killed, or out of memory); the message
    says which chunks are kept and how to resume.

    Public as ``r50lib.WorkerLost`` (its ``__module__``).
    """

    __module__ = "r50lib"


def _exit_with_parent(parent: int) -> None:
    """Pool worker start-up: leave Ctrl-C to the parent (which reports it once, instead
    of a traceback per worker), and exit as soon as the parent is gone. A worker blocked
    on the pool's queue would otherwise wait forever after a SIGKILL of the parent: the
    other workers hold the queue's pipe open."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while os.getppid() == parent:
            threading.Event().wait(ORPHAN_POLL)
        os._exit(1)

    threading.Thread(target=watch, name="r50lib-orphan-watch", daemon=True).start()


def fork_context():
    """How this package starts its worker processes: by fork on Linux, else None (the
    platform's default, spawn on macOS and Windows, where fork is unsafe or missing).

    A forked worker inherits the imported package, numba's loaded kernels and any data
    the parent holds, at no cost; a spawned or forkserver one (Python 3.14's default on
    Linux) imports the package again first, seconds per worker.
    """
    return multiprocessing.get_context("fork") if sys.platform == "linux" else None


class _Pool(ProcessPoolExecutor):
    """The pool of :func:`process_pool`: it cancels its own pending chunks when stopped
    (:func:`_run_in` leaves them to it)."""


@contextmanager
def process_pool(workers: int) -> Iterator[ProcessPoolExecutor]:
    """A pool of ``workers`` processes for :func:`run_chunks` that never outlive this one,
    started as :func:`fork_context` says.

    Its workers ignore Ctrl-C (this process handles it) and exit within
    :data:`ORPHAN_POLL` s of this process's death, however it dies. Leaving the block
    by an exception (Ctrl-C included) cancels the chunks not yet started and stops the
    workers at once, without waiting for the chunks they are flying: their results would
    be thrown away, and a finished chunk is stored by this process, never by a worker.
    """
    pool = _Pool(max_workers=workers, mp_context=fork_context(), initializer=_exit_with_parent,
                 initargs=(os.getpid(),))
    try:
        yield pool
    except BaseException:
        # ProcessPoolExecutor has no public way to stop busy workers before Python 3.14,
        # and its shutdown forgets them: they are looked up first, stopped after
        busy = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in busy:
            process.terminate()
        raise
    pool.shutdown(wait=True)


def run_chunks(fn: Callable, shared, chunks: Sequence, *, store=None, executor: Executor | None = None,
               progress: bool = False, desc: str = "chunks", unit: str = "chunk",
               sizes: Sequence[int] | None = None) -> list[pd.DataFrame]:
    """``fn(shared, chunk)`` for every chunk not yet in ``store``, each result stored at once.

    Parameters
    ----------
    fn : callable
        ``fn(shared, chunk) -> pandas.DataFrame``; picklable (a module-level function)
        when ``executor`` runs it in other processes.
    shared
        The data every chunk needs, passed with each (picklable for an executor).
    chunks : sequence
    store : Store or NoStore, optional
        Where finished chunks are kept; default :class:`NoStore`. Its ``done()`` is
        checked first (a ValueError for a file that is not this computation, before
        any work); the chunks it holds are read, not computed.
    executor : concurrent.futures.Executor, optional
        Runs the chunks, at most :data:`MAX_IN_FLIGHT` at a time, each stored as it
        completes. None: one after the other in this process.
    progress : bool
        Show a progress bar over chunks (label ``desc``).
    unit : str
        What the bar counts: chunks, or with ``sizes`` the units of work in them.
    sizes : sequence of int, optional
        The units of work of each chunk (e.g. its aircraft): the bar counts those, and
        a chunk run in this process may say how far it is with :func:`chunk_progress`,
        so that the bar moves within a long chunk (a small run is often one chunk).

    Returns
    -------
    list of pandas.DataFrame
        One per chunk, in the order of ``chunks``.

    Raises
    ------
    r50lib.Interrupted
        On Ctrl-C: ``"3 of 12 chunks are kept in s.csv.parts"`` (or that nothing is
        kept: no chunk had finished, or there is no store).
    WorkerLost
        When a worker process of ``executor`` dies, in one line saying what is kept and
        how to resume.
    """
    store = NoStore() if store is None else store
    done = store.done()
    results = {i: store.read(i) for i in sorted(done)}
    pending = [i for i in range(len(chunks)) if i not in done]
    size = [1] * len(chunks) if sizes is None else [int(n) for n in sizes]
    moved = dict.fromkeys(range(len(chunks)), 0.0)   # how far the bar went within a chunk

    def advance(i: int, share: float) -> None:
        step = size[i] * min(max(share, 0.0), 1.0) - moved[i]
        if step > 0:
            moved[i] += step
            bar.update(step)

    def finished(i, frame) -> None:
        results[i] = frame
        store.write(i, frame)
        advance(i, 1.0)

    # a bar over units moves by fractions of them
    units = None if sizes is None else "{l_bar}{bar}| {n:.1f}/{total_fmt} " + unit + \
        " [{elapsed}<{remaining}]"
    try:
        with tqdm(total=sum(size), initial=sum(size[i] for i in done), disable=not progress,
                  desc=desc, unit=unit, bar_format=units) as bar:
            if executor is None:
                for i in pending:
                    _CURRENT.advance = None if sizes is None else (
                        lambda share, i=i: advance(i, share))
                    try:
                        frame = fn(shared, chunks[i])
                    finally:
                        _CURRENT.advance = None
                    finished(i, frame)
            else:
                _run_in(executor, fn, shared, chunks, pending, finished)
    except KeyboardInterrupt:
        raise Interrupted(_kept(store, results, len(chunks)), then=(
            "run the same command again to resume" if results else
            "run the same command again to start over")) from None
    except BrokenExecutor:
        raise WorkerLost(f"a worker process died (killed, or out of memory); "
                         f"{_kept(store, results, len(chunks))}; run the same command again "
                         f"to resume (with fewer --workers if memory ran out)") from None
    return [results[i] for i in range(len(chunks))]


#: The bar of the chunk :func:`run_chunks` runs in this thread (see :func:`chunk_progress`).
_CURRENT = threading.local()


def chunk_progress(share: float) -> None:
    """Say how far the chunk being run is (``share`` from 0 to 1), for the progress bar of
    :func:`run_chunks` given ``sizes``; a no-op anywhere else (in a worker process, in
    another thread, without ``sizes``)."""
    advance = getattr(_CURRENT, "advance", None)
    if advance is not None:
        advance(share)


def _kept(store, results: Mapping, n_chunks: int) -> str:
    """What an interrupted :func:`run_chunks` keeps, in words."""
    if store.parts is None:
        return "nothing is kept (no out file)"
    if not results:
        return "no chunk had finished: nothing is kept"
    return f"{len(results)} of {n_chunks} chunks are kept in {store.parts}"


def _run_in(executor: Executor, fn: Callable, shared, chunks: Sequence, pending: list[int],
            finished: Callable) -> None:
    """The chunks ``pending`` on ``executor``, at most :data:`MAX_IN_FLIGHT` at a time.

    Finished futures arrive through a queue filled by their done callbacks, not by
    ``concurrent.futures.wait``: a Ctrl-C inside ``wait`` can leave the futures' locks
    held, and the pool's own thread then hangs on them for ever.
    """
    queue = iter(pending)
    futures = {}
    completed = SimpleQueue()

    def submit(i: int) -> None:
        future = executor.submit(fn, shared, chunks[i])
        futures[future] = i
        future.add_done_callback(completed.put)

    try:
        for i in itertools.islice(queue, MAX_IN_FLIGHT):
            submit(i)
        while futures:
            future = completed.get()
            finished(futures.pop(future), future.result())
            for i in itertools.islice(queue, 1):
                submit(i)
    finally:
        # a pool of process_pool cancels them itself as it stops its workers: cancelling
        # them here too would make ProcessPoolExecutor fail on them (an exception set on a
        # cancelled future, Python 3.11) and hang the exit on its feeder thread
        if not isinstance(executor, _Pool):
            for future in futures:
                future.cancel()


def run_table(fn: Callable, problem, chunks: Sequence, fingerprint: Callable[[], str], *,
              out=None, dtypes: Mapping[str, type], what: str, writer: str, inputs: str,
              assemble: Callable[[pd.DataFrame], pd.DataFrame] = lambda table: table,
              executor: Executor | None = None, progress: bool = True, desc: str = "chunks",
              unit: str = "chunk", sizes: Sequence[int] | None = None) -> pd.DataFrame:
    """A table computed chunk by chunk, resumable through ``out``: the scaffold of every job.

    Checks ``executor``, ``progress`` and ``out`` (:func:`check_table`), opens the store
    of ``out`` (:class:`Store`, or :class:`NoStore` without ``out``), runs ``fn(problem,
    chunk)`` for every chunk not yet stored (:func:`run_chunks`), and writes the chunks'
    rows, in order and passed through ``assemble``, to ``out``.

    Parameters
    ----------
    fn : callable
        ``fn(problem, chunk) -> pandas.DataFrame``, a module-level function (an executor
        pickles it).
    problem
        The data every chunk needs.
    chunks : sequence
    fingerprint : callable
        ``fingerprint() -> str``: :func:`fingerprint` of everything that decides the rows;
        called only with ``out``.
    out : str or path-like, optional
        ``.parquet`` or ``.csv`` file of the table (and its parts, see the module
        docstring).
    dtypes, what, writer, inputs
        As for :class:`Store`.
    assemble : callable, optional
        ``assemble(table) -> table``: the concatenated rows of the chunks (a fresh index)
        made the job's table (its index, columns of its own).
    executor, progress, desc, unit, sizes
        As for :func:`run_chunks`.

    Returns
    -------
    pandas.DataFrame

    Raises
    ------
    TypeError, ValueError
        For ``executor``, ``progress`` or ``out``, before any chunk; ValueError also when
        ``out`` exists and is not this computation.
    r50lib.Interrupted, WorkerLost
        See :func:`run_chunks`.
    """
    if executor is not None:
        as_instance(executor, "executor", Executor, "a concurrent.futures.Executor or None")
    as_instance(progress, "progress", bool, "True or False")
    store = NoStore() if out is None else Store(
        check_table(out, what=f"this {what}"), fingerprint(), len(chunks), dtypes=dtypes,
        what=what, writer=writer, inputs=inputs)
    results = run_chunks(fn, problem, chunks, store=store, executor=executor,
                         progress=progress, desc=desc, unit=unit, sizes=sizes)
    table = assemble(pd.concat(results, ignore_index=True))
    store.finish(table)
    return table
