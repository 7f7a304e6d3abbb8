"""Resumable chunked work: an on-disk store of finished chunks and the scheduler that fills it.

One concept (the files a job writes: its chunks, their manifest, its figure, and the rules
of its output paths; and the scheduler that fills them), hence one module over 500 lines.

A long computation split into independent chunks (the designs of a weight sweep,
:mod:`r50lib.sweep`) runs chunk by chunk in this process or in any
``concurrent.futures.Executor`` (a process pool, a dask cluster), and each finished
chunk (a DataFrame) is written to disk at once, so that an interruption loses at most
the chunks in flight and running the same computation again only computes the rest.

On disk, beside the result file ``out`` (``.parquet`` or ``.csv``)::

    <out>.parts/manifest.json                 fingerprint, number of chunks, format
    <out>.parts/chunk-000000-of-000012.<fmt>  one file per finished chunk

Every file is written to a temporary name unique to the writing process (its pid and a
random part, :func:`temporary_name`) and renamed into place (:func:`atomic_write`), so
a chunk file exists only once complete, two runs writing the same file never collide,
and a link in the file's place is replaced, never written through. The fingerprint is a
hash of everything that decides the results (:func:`fingerprint`); ``out`` and its parts
are only ever replaced when they carry the same fingerprint, so an unrelated file is
never overwritten. The parts folder and its manifest are created with the first
finished chunk: a computation that fails before leaves nothing behind.

Ctrl-C during :func:`run_chunks` raises :class:`Interrupted`, whose message says how
many chunks are kept and where; a worker process that dies raises :class:`WorkerLost`,
saying the same. :func:`process_pool` is the process pool to run chunks in: its workers
leave Ctrl-C to the parent, are stopped at once when the parent is interrupted, and
exit when the parent dies (even by SIGKILL), so that they never outlive it.

The rules of every job's output paths (``reproduce``, ``sweep``, ``robustness``), checked
before any work: a folder is written only if a file can actually be created in it
(:func:`check_folder`: permission bits say nothing to root or on a read-only file
system) and if it is not one of r50lib's own (:func:`own_folder`: the repository root,
its ``data/``, ``r50lib/``, ``notebooks/``, ``tests/``, ...); a file is replaced only if
the same job wrote it there, as its manifest records (:func:`check_out`,
:func:`check_figure`, :func:`write_figure`). And the executor of the ``--workers`` /
``--scheduler`` options (:func:`check_workers`, :func:`pool_size`, :func:`executor`).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import secrets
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

from ._paths import DATA_DIR
from ._validation import as_instance

__all__ = ["FORMATS", "FIGURE_SUFFIXES", "VERSION", "MAX_IN_FLIGHT", "ORPHAN_POLL",
           "SCHEDULER_TIMEOUT", "REPOSITORY_FOLDERS", "own_folder", "check_folder",
           "temporary_name", "check_out", "check_figure", "write_figure", "check_workers",
           "pool_size", "executor", "fingerprint", "NoStore", "Store", "Interrupted",
           "WorkerLost", "atomic_write", "held_interrupts", "process_pool", "run_chunks",
           "chunk_progress"]

#: Suffixes of the result files a store writes.
FORMATS = (".parquet", ".csv")
#: Figure formats the jobs draw beside their result files.
FIGURE_SUFFIXES = (".png", ".pdf", ".svg")
#: How long a job waits for a dask.distributed scheduler (``--scheduler``) before giving up.
SCHEDULER_TIMEOUT = "10s"
#: Version of the on-disk layout (part of every fingerprint).
VERSION = 1
#: Chunks submitted to an executor at a time: each carries the shared data, so a run
#: of many chunks on a cluster should not send them all at once.
MAX_IN_FLIGHT = 256
#: How often (s) a worker of :func:`process_pool` checks that its parent is alive.
ORPHAN_POLL = 0.5
#: The folders of r50lib's repository that belong to the package, refused as output
#: folders with everything inside them (:func:`own_folder`); the repository root itself is
#: refused too, but not the folders a user makes in it (``results/``, ``sweeps/``).
REPOSITORY_FOLDERS = ("r50lib", "data", "notebooks", "tests", "docs", "benchmarks", "requirements",
                      ".ci", ".git")
_PACKAGE = Path(__file__).resolve().parent


def own_folder(folder) -> str | None:
    """What ``folder`` is if it belongs to r50lib (None if it is the user's).

    r50lib's own folders are the package and the data folder
    (:data:`r50lib._paths.DATA_DIR`) and, when the package lives in its repository (an
    editable install), its :data:`REPOSITORY_FOLDERS`, each with everything inside it,
    and the repository root itself (not the folders a user makes in it, such as
    ``results/``). Links are followed: a link to ``data/`` is ``data/``.

    Examples
    --------
    >>> own_folder(_PACKAGE / "figures")
    "r50lib's package folder r50lib/"
    """
    path = Path(folder).resolve()
    owned = {_PACKAGE: f"r50lib's package folder {_PACKAGE.name}/",
             Path(DATA_DIR).resolve(): "r50lib's data folder"}
    root = _PACKAGE.parent
    if (root / "pyproject.toml").is_file():
        if path == root:
            return "the r50lib repository itself"
        owned.update({root / f: f"r50lib's {f}/ folder" for f in REPOSITORY_FOLDERS
                      if root / f not in owned})
    for own, what in owned.items():
        if path == own or own in path.parents:
            return what
    return None


def temporary_name(folder: Path, name: str) -> Path:
    """A hidden name for a temporary ``name`` in ``folder``, unique to this process and
    this call: ``.<name>.<pid>-<random>.tmp``."""
    return Path(folder) / f".{name}.{os.getpid()}-{secrets.token_hex(4)}.tmp"


def check_folder(folder, name: str, *, writes=None) -> None:
    """Refuse an output folder of a job unless it is the user's and can be written.

    Parameters
    ----------
    folder : path-like
        An existing folder.
    name : str
        The option the folder comes from, e.g. ``"--out"``.
    writes : path-like, optional
        The folder the job writes, when it is still to be made inside ``folder``
        (default ``folder`` itself): the one that must not be r50lib's own.

    Raises
    ------
    ValueError
        Naming ``name``: ``folder`` is one of r50lib's own (:func:`own_folder`), or a file
        cannot be created in it. Tried by writing a temporary file (:func:`temporary_name`)
        and removing it: permission bits say nothing to root or on a read-only file system.
    """
    target = folder if writes is None else writes
    own = own_folder(target)
    if own is not None:
        raise ValueError(f"{name}: {str(target)!r} belongs to r50lib ({own}), which no job "
                         f"writes into; choose a folder of your own, e.g. results/ or sweeps/ "
                         f"(both ignored by git)")
    probe = temporary_name(Path(folder), "writable")
    try:
        with open(probe, "xb") as file:
            file.write(b"r50lib")
    except OSError as exc:
        raise ValueError(f"{name}: cannot write in {folder} ({exc.strerror or exc})") from None
    finally:
        try:
            probe.unlink()
        except OSError:
            pass


def check_out(out, name: str = "out") -> Path:
    """``out`` as a path ending in one of :data:`FORMATS` in an existing folder of the user's
    that can be written (:func:`check_folder`), not itself a folder, and whose parts folder
    is not a file or a link; or ValueError naming ``name``."""
    path = Path(out)
    if path.suffix.lower() not in FORMATS:
        raise ValueError(f"{name} must end in {' or '.join(FORMATS)}, got {str(out)!r}")
    if not path.parent.is_dir():
        raise ValueError(f"{name}: directory {path.parent} does not exist")
    check_folder(path.parent, name)
    if path.is_dir():
        raise ValueError(f"{name} must be a file path, {path} is a directory")
    parts = path.with_name(path.name + ".parts")
    if parts.is_symlink():
        raise ValueError(f"{name}: {parts} (where the finished chunks go) is a link; remove it "
                         f"or choose another path")
    if parts.exists() and not parts.is_dir():
        raise ValueError(f"{name}: {parts} (where the finished chunks go) is a file")
    return path


def _manifest_path(out) -> Path:
    out = Path(out)
    return out.with_name(out.name + ".parts") / "manifest.json"


def _read_json(path: Path):
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _key(path) -> str:
    """How a manifest names a file: its folder resolved, its own name kept (a link at the
    file is not followed)."""
    path = Path(path)
    return str(path.parent.resolve() / path.name)


def check_figure(figure, out, what: str, name: str = "--figure") -> Path:
    """The path of a job's figure drawn beside its result file ``out``, or ValueError.

    It must end in one of :data:`FIGURE_SUFFIXES`, in an existing folder of the user's
    that can be written (:func:`check_folder`); an existing file (or link) there is
    replaced only when the manifest of ``out`` records that this job wrote it
    (:func:`write_figure`), otherwise refused, naming ``name`` and ``what`` the job is.
    """
    path = Path(figure)
    if path.suffix.lower() not in FIGURE_SUFFIXES or not path.parent.is_dir():
        raise ValueError(f"{name} must end in {', '.join(FIGURE_SUFFIXES)} in an existing "
                         f"folder, got {str(figure)!r}")
    check_folder(path.parent, name)
    if path.is_dir() and not path.is_symlink():
        raise ValueError(f"{name}: {str(figure)!r} is a folder")
    manifest = _read_json(_manifest_path(out)) or {}
    if os.path.lexists(path) and _key(path) not in manifest.get("figures", []):
        raise ValueError(f"{name}: {str(figure)!r} exists and was not written by this {what}; "
                         f"remove it or choose another path")
    return path


def write_figure(figure: Path, out, write: Callable[[Path], None]) -> None:
    """Write a job's figure (checked by :func:`check_figure`) with :func:`atomic_write`
    and record it in the manifest of ``out``, so that the same job run again replaces it."""
    atomic_write(Path(figure), write)
    path = _manifest_path(out)
    manifest = _read_json(path)
    if manifest is not None and _key(figure) not in manifest.setdefault("figures", []):
        manifest["figures"].append(_key(figure))
        atomic_write(path, lambda p: p.write_text(json.dumps(manifest, indent=1)))


def check_workers(workers, scheduler) -> None:
    """Check the ``--workers`` count (an int >= 1) and that it excludes ``--scheduler``."""
    as_instance(workers, "--workers", int, "an integer >= 1")
    if workers < 1:
        raise ValueError(f"--workers must be an integer >= 1, got {workers!r}")
    if scheduler is not None and workers != 1:
        raise ValueError("--workers and --scheduler exclude each other: the cluster "
                         "decides how many workers run")


def _cores() -> int:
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
    size = max(1, min(workers, chunks, _cores()))
    if size < workers:
        print(f"--workers {workers}: {size} process{'es' if size > 1 else ''} (the work is "
              f"{chunks} chunk{'s' if chunks != 1 else ''}; this machine has {_cores()} "
              f"core{'s' if _cores() != 1 else ''})",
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
        The result file, checked by :func:`check_out`.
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

    def _manifest(self):
        return _read_json(self.parts / "manifest.json")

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
            manifest = {"fingerprint": self.fingerprint, "n_chunks": self.n_chunks,
                        "format": self.format, "version": VERSION, "figures": []}
            atomic_write(self.parts / "manifest.json",
                         lambda p: p.write_text(json.dumps(manifest, indent=1)))
        atomic_write(self._chunk_path(index), lambda p: self._write_frame(frame, p, index=False))

    def read(self, index: int) -> pd.DataFrame:
        path = self._chunk_path(index)
        if self.format == "parquet":
            frame = pd.read_parquet(path)
        else:
            floats = [c for c, t in self.dtypes.items() if t is float]
            # round_trip: the shortest repr that to_csv writes reads back to the same bits
            # (pandas' default parser can be one ulp off before pandas 3).
            frame = pd.read_csv(path, keep_default_na=False, float_precision="round_trip",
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


def atomic_write(path: Path, write) -> None:
    """Write ``path`` through a temporary file in the same directory and rename it into
    place: a reader never sees a partial file, a link at ``path`` is replaced, not
    written through, and two processes (or threads) writing ``path`` at once never share
    a temporary name (:func:`temporary_name`). ``write(tmp)`` writes the temporary file;
    if it fails, the temporary file is removed."""
    tmp = temporary_name(path.parent, path.name)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


class Interrupted(KeyboardInterrupt):
    """Ctrl-C in a job; the message says exactly what is kept, and where.

    Parameters
    ----------
    message : str
        What is kept, e.g. ``"3 of 12 chunks are kept in s.csv.parts"``.
    then : str, optional
        What the user can do next; default: run the same command again to resume.
    """

    def __init__(self, message: str, then: str = "run the same command again to resume"):
        super().__init__(message)
        self.then = then


class WorkerLost(RuntimeError):
    """A worker process of :func:`run_chunks` died (killed, or out of memory); the message
    says which chunks are kept and how to resume."""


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


class _Pool(ProcessPoolExecutor):
    """The pool of :func:`process_pool`: it cancels its own pending chunks when stopped
    (:func:`_run_in` leaves them to it)."""


@contextmanager
def process_pool(workers: int) -> Iterator[ProcessPoolExecutor]:
    """A pool of ``workers`` processes for :func:`run_chunks` that never outlive this one.

    Its workers ignore Ctrl-C (this process handles it) and exit within
    :data:`ORPHAN_POLL` s of this process's death, however it dies. Leaving the block
    by an exception (Ctrl-C included) cancels the chunks not yet started and stops the
    workers at once, without waiting for the chunks they are flying: their results would
    be thrown away, and a finished chunk is stored by this process, never by a worker.
    """
    pool = _Pool(max_workers=workers, initializer=_exit_with_parent, initargs=(os.getpid(),))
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
    Interrupted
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


@contextmanager
def held_interrupts() -> Iterator[list]:
    """Hold Ctrl-C while a step that must not stop halfway runs (moving a job's files into
    place): the list it yields records each Ctrl-C, for the caller to act on after the
    step. Only the main thread receives Ctrl-C; elsewhere nothing is held."""
    came: list[bool] = []
    if threading.current_thread() is not threading.main_thread():
        yield came
        return
    previous = signal.signal(signal.SIGINT, lambda signum, frame: came.append(True))
    try:
        yield came
    finally:
        signal.signal(signal.SIGINT, previous)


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
