"""What a job may write where: its output paths, its manifest, and how its files are written.

One concept: the rules of every job's output paths, and the writing that keeps them.

Every job (``reproduce``, ``sweep``, ``robustness``) checks all the paths it will write
with :func:`check_out`, before any work, by one set of rules:

- the folder a file goes in is not one of r50lib's own (:func:`own_folder`: the
  package, its data, and in its repository the root and its :data:`REPOSITORY_FOLDERS`),
  and a file can actually be created in it (:func:`check_folder`: permission bits say
  nothing to root or on a read-only file system);
- the folder is not a broken link, and one still to be made lies under a folder, not
  under a file or a broken link;
  a job that writes into an existing folder only (a table's) says so, and a missing one
  is refused;
- a folder (not a link) where a file goes, or a file where a folder goes, is refused;
- an existing file (or link) is replaced only if the job's :class:`Manifest` records
  it; a link where the job makes a folder only if the manifest records a file in it;
  a manifest that is not the job's is refused;
- a job that writes a folder of its own (``reproduce``) refuses a non-empty one unless
  told to (``force``).

Writing (:func:`install`) then never leaves a file half written or written through a
link: each file is written under a temporary name unique to the process
(:func:`temporary_name`) and renamed into place (:func:`atomic_write`, ``os.replace``:
a link at the target is replaced, not followed), the manifest naming the files first,
so that files moved before a failure are the job's on the next run; a Ctrl-C while
they are moved is held until all are (:func:`held_interrupts`) and reported as
:class:`Interrupted`, which says what was kept.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

from ._paths import DATA_DIR

__all__ = ["FIGURE_SUFFIXES", "REPOSITORY_FOLDERS", "MANIFEST_VERSION", "own_folder",
           "temporary_name", "atomic_write", "check_folder", "Manifest", "check_out",
           "check_figure", "install", "held_interrupts", "Interrupted"]

#: Figure formats the jobs draw beside their result files.
FIGURE_SUFFIXES = (".png", ".pdf", ".svg")
#: The folders of r50lib's repository that belong to the package, refused as output
#: folders with everything inside them (:func:`own_folder`); the repository root itself is
#: refused too, but not the folders a user makes in it (``results/``, ``sweeps/``).
REPOSITORY_FOLDERS = ("r50lib", "data", "notebooks", "tests", "docs", "benchmarks", "requirements",
                      ".ci", ".git")
#: The ``version`` of a manifest that :meth:`Manifest.record` creates.
MANIFEST_VERSION = 1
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


def atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    """Write ``path`` through a temporary file in the same directory and rename it into
    place: a reader never sees a partial file, a link at ``path`` is replaced, not
    written through, and two processes (or threads) writing ``path`` at once never share
    a temporary name (:func:`temporary_name`). ``write(tmp)`` writes the temporary file;
    if it fails, the temporary file is removed."""
    path = Path(path)
    tmp = temporary_name(path.parent, path.name)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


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


def _absolute(path) -> Path:
    """``path`` made absolute without following links (a link is judged as itself)."""
    return Path(os.path.abspath(path))


class Manifest:
    """A job's record of the files it wrote: a JSON object whose ``files`` lists them.

    The names are relative to the manifest's folder (``figures/fig02.png``, or
    ``../s.pareto.png`` beside a table whose manifest is in ``<out>.parts``); links are
    not followed, so a link elsewhere is never taken for a file the job wrote. Other
    keys (a chunk store's fingerprint) are kept as they are.

    Parameters
    ----------
    path : path-like
        The JSON file.
    job : str, optional
        The ``job`` key it must carry when it has one (``"reproduce"``), and the one a
        new manifest gets; None: any.
    """

    def __init__(self, path, job: str | None = None):
        self.path = Path(path)
        self.job = job

    def read(self) -> dict | None:
        """The manifest's contents, or None when it is absent or is not a JSON object."""
        try:
            data = json.loads(self.path.read_text())
        except (OSError, ValueError):
            return None
        return data if isinstance(data, dict) else None

    def write(self, data: Mapping) -> None:
        """Replace the manifest by ``data`` (:func:`atomic_write`)."""
        atomic_write(self.path, lambda p: p.write_text(json.dumps(dict(data), indent=1)))

    def files(self, name: str = "--out") -> set[Path]:
        """The files it records, as absolute paths (none when there is no manifest).

        Raises
        ------
        ValueError
            Naming ``name``: the file is there but is not a manifest of this job.
        """
        if not os.path.lexists(self.path):
            return set()
        data = self.read()
        files = None if data is None or data.get("job", self.job) != self.job else \
            data.get("files", [])
        if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
            raise ValueError(f"{name}: {str(self.path)!r} is not a manifest of "
                             f"{self.job or 'this job'} (the list of the files it wrote "
                             f"there); remove it or choose another {name}")
        return {_absolute(self.path.parent / f) for f in files}

    def record(self, paths: Iterable) -> None:
        """Add ``paths`` to the files it records (created if absent, other keys kept)."""
        data = self.read() or {"job": self.job, "version": MANIFEST_VERSION}
        if self.job is None:
            data.pop("job", None)
        folder = _absolute(self.path.parent)
        names = {*data.get("files", []),
                 *(os.path.relpath(_absolute(p), folder) for p in paths)}
        self.write({**data, "files": sorted(names)})


def _missing_folder(out: Path, name: str) -> None:
    """Refuse a folder still to be made unless it can be made by the user's rules."""
    ancestor = next(p for p in out.parents if p.exists())
    broken = next((p for p in out.parents if p.is_symlink() and not p.exists()), None)
    if broken is not None:
        raise ValueError(f"{name}: {str(out)!r} lies under {str(broken)!r}, which is a broken "
                         f"link")
    if not ancestor.is_dir():
        raise ValueError(f"{name}: {str(out)!r} lies under {str(ancestor)!r}, which is a file, "
                         f"not a folder")
    check_folder(ancestor, name, writes=out)


def check_out(out, names: Iterable, manifest: Manifest, *, what: str, name: str = "--out",
              create: bool = True, force: bool = True, force_option: str | None = None,
              owned: Iterable = ()) -> Path:
    """Check that a job may write the files ``names`` into the folder ``out``; create nothing.

    The rules of the module docstring, the one set every job's output paths obey.

    Parameters
    ----------
    out : str or path-like
        The folder the job writes into.
    names : iterable of str or path-like
        The files the job writes, relative to ``out`` (their folders are made by the job).
    manifest : Manifest
        The job's record: only the files it lists are replaced.
    what : str
        The job in the messages: ``"reproduce"``, ``"this sweep"``.
    name : str, optional
        The option ``out`` comes from, e.g. ``"--out"``.
    create : bool, optional
        Whether the job makes ``out`` when it is missing (a folder of results) or needs it
        to exist (the folder of a table file).
    force : bool, optional
        Allow an ``out`` that holds files: the job writes a folder of its own unless
        ``force``; a table's folder is shared with other files (``force`` always).
    force_option : str, optional
        How the caller spells ``force``, e.g. ``"--force"`` (the command line run by
        ``make`` says ``make reproduce ARGS=--force``); None: the job has no such option,
        its own files are always replaced.
    owned : iterable of path-like, optional
        Files that are the job's without the manifest listing them (a table whose chunk
        manifest is there: whose computation it is, the chunk store says).

    Returns
    -------
    pathlib.Path
        ``out``.

    Raises
    ------
    ValueError
        Naming ``name`` and the path, for a path that breaks a rule.
    """
    out = Path(out)
    if out.is_symlink() and not out.exists():
        raise ValueError(f"{name}: {str(out)!r} is a broken link")
    if not out.exists():
        if not create:
            raise ValueError(f"{name}: directory {out} does not exist")
        _missing_folder(out, name)
        return out
    if not out.is_dir():
        raise ValueError(f"{name}: {str(out)!r} exists and is not a folder")
    check_folder(out, name)
    if not force and any(out.iterdir()):
        raise ValueError(f"{name}: folder {str(out)!r} is not empty; use {force_option or '--force'} "
                         f"to write into it (it replaces only the files an earlier {what} "
                         f"wrote there) or choose another folder")
    names = [Path(n) for n in names]
    recorded = manifest.files(name) | {_absolute(p) for p in owned} | {_absolute(manifest.path)}
    linked = set()
    for folder in sorted({n.parent for n in names if n.parent != Path(".")}):
        path = out / folder
        if path.is_symlink():
            if not any(_absolute(path) in f.parents for f in recorded - {_absolute(manifest.path)}):
                raise ValueError(f"{name}: {str(path)!r} is a link where {what} puts its "
                                 f"{folder} folder, and not one it made; remove it or choose "
                                 f"another {name}")
            linked.add(folder)            # replaced by a folder of the job's own
        elif path.exists() and not path.is_dir():
            raise ValueError(f"{name}: {str(path)!r} is a file where {what} puts its "
                             f"{folder} folder; remove it or choose another {name}")
        elif path.is_dir():
            check_folder(path, name)
    for n in names:
        path = out / n
        if n.parent not in linked and path.is_dir() and not path.is_symlink():
            raise ValueError(f"{name}: {str(path)!r} is a folder where {what} writes a file; "
                             f"remove it or choose another {name}")
    for n in names:
        path = out / n
        if n.parent not in linked and os.path.lexists(path) and _absolute(path) not in recorded:
            raise ValueError(f"{name}: {str(path)!r} exists and was not written by {what}; "
                             f"{force_option or 'a rerun'} replaces only the files {what} "
                             f"wrote ({manifest.path.name} lists them): move it away or "
                             f"choose another {name}")
    return out


def check_figure(figure, manifest: Manifest, what: str, name: str = "--figure") -> Path:
    """The path of a job's figure, checked by :func:`check_out` in its folder, or ValueError.

    It must end in one of :data:`FIGURE_SUFFIXES`, in an existing folder; an existing
    file (or link) there is replaced only when ``manifest`` records it, otherwise
    refused, naming ``name`` and ``what`` the job is (``"this sweep"``).
    """
    path = Path(figure)
    if path.suffix.lower() not in FIGURE_SUFFIXES or not path.parent.is_dir():
        raise ValueError(f"{name} must end in {', '.join(FIGURE_SUFFIXES)} in an existing "
                         f"folder, got {str(figure)!r}")
    check_out(path.parent, [path.name], manifest, what=what, name=name, create=False)
    return path


class Interrupted(KeyboardInterrupt):
    """Ctrl-C in a job; the message says exactly what is kept, and where.

    Parameters
    ----------
    message : str
        What is kept, e.g. ``"3 of 12 chunks are kept in s.csv.parts"``.
    then : str, optional
        What the user can do next; default: run the same command again to resume.

    Public as ``r50lib.Interrupted`` (its ``__module__``).
    """

    __module__ = "r50lib"

    def __init__(self, message: str, then: str = "run the same command again to resume"):
        super().__init__(message)
        self.then = then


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


def install(out, files: Mapping[str, Callable[[Path], None]], manifest: Manifest, *,
            what: str, note: str = "") -> list[Path]:
    """Write a job's ``files`` into the folder ``out``, checked by :func:`check_out`.

    Each writer (``files``: relative name to ``write(path)``) writes into a staging folder
    inside ``out`` (named by :func:`temporary_name`); then the manifest records them
    all, and each is moved into place (``os.replace``: a link at the target is
    replaced, not followed; a link where a folder goes is replaced by a folder). A
    failure while writing moves nothing, and a folder ``out`` created here is removed
    again; should a move fail part way (an I/O error), the manifest already lists every
    file, so that the job replaces the ones that were moved when run again. A Ctrl-C
    while the files are moved is held until all are, then reported as
    :class:`Interrupted` saying that they are written (``what`` the job is, ``note``
    after it).

    Returns
    -------
    list of pathlib.Path
        The manifest, then the files written.
    """
    out = Path(out)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    staging = temporary_name(out, "r50lib-staging")
    staging.mkdir()
    try:
        for name, writer in files.items():
            (staging / name).parent.mkdir(parents=True, exist_ok=True)
            writer(staging / name)
        with held_interrupts() as interrupted:
            manifest.record(out / name for name in files)
            for folder in sorted({Path(n).parent for n in files if Path(n).parent != Path(".")}):
                if (out / folder).is_symlink():
                    (out / folder).unlink()
                (out / folder).mkdir(parents=True, exist_ok=True)
            for name in files:
                os.replace(staging / name, out / name)
    except BaseException:
        if created:
            shutil.rmtree(out, ignore_errors=True)
        raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    written = [manifest.path, *(out / name for name in files)]
    if interrupted:
        raise Interrupted(f"the {len(written)} files of {what} were written to {out} before "
                          f"the interruption took effect{note}", then="")
    return written
