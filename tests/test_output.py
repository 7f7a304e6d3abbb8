"""Tests of r50lib._output: the rules of every job's output paths, manifests, and writing."""

import os
import threading
from pathlib import Path

import pytest

from r50lib import _output

REPOSITORY = Path(_output.__file__).resolve().parent.parent


def _manifest(tmp_path):
    """The manifest of a toy table ``t.csv`` (kept in its parts folder, as a chunk store's)."""
    (tmp_path / "t.csv.parts").mkdir(exist_ok=True)
    return _output.Manifest(tmp_path / "t.csv.parts" / "manifest.json")


def test_two_writers_of_one_file_use_different_temporary_names(tmp_path):
    # two identical sweeps into one --out write the same chunk at the same time
    target = tmp_path / "chunk.csv"
    both_written = threading.Barrier(2, timeout=10)
    errors = []

    def writer(text):
        def write(tmp):
            tmp.write_text(text)
            both_written.wait()      # both temporary files exist before either is renamed

        try:
            _output.atomic_write(target, write)
        except Exception as exc:     # a shared temporary name: one rename finds nothing
            errors.append(exc)

    threads = [threading.Thread(target=writer, args=(t,)) for t in ("a", "b")]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == [] and target.read_text() in ("a", "b")
    assert [p.name for p in tmp_path.iterdir()] == ["chunk.csv"]


def test_a_temporary_name_carries_the_process_id():
    name = _output.temporary_name(Path("/x"), "table.csv")
    assert name.parent == Path("/x") and name.name.startswith(f".table.csv.{os.getpid()}-")
    assert name != _output.temporary_name(Path("/x"), "table.csv")


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")
def test_an_unwritable_folder_is_refused():
    # /proc takes no new files, not even from root (whom permission bits do not stop)
    with pytest.raises(ValueError, match=r"^--figure: cannot write in /proc"):
        _output.check_figure("/proc/figure.png", _output.Manifest("/proc/m.json"), "this toy")


@pytest.mark.parametrize("folder", ["", "data", "data/trajectories", "r50lib", "notebooks",
                                    "tests", "requirements"])
def test_the_packages_own_folders_are_refused(folder):
    with pytest.raises(ValueError, match=r"^--figure: .* belongs to r50lib .*choose a folder "
                                         r"of your own"):
        _output.check_figure(REPOSITORY / folder / "f.png", _output.Manifest("/tmp/m.json"),
                             "this toy")


def test_a_subfolder_of_the_repository_root_is_the_users(tmp_path):
    assert _output.own_folder(REPOSITORY / "sweeps") is None
    assert _output.own_folder(REPOSITORY) is not None
    assert _output.own_folder(tmp_path) is None


def test_a_figure_is_replaced_only_when_its_job_wrote_it(tmp_path):
    manifest = _manifest(tmp_path)
    figure = tmp_path / "t.png"
    figure.write_text("mine")
    with pytest.raises(ValueError, match=r"^--figure: .*t.png' exists and was not written by "
                                         r"this toy"):
        _output.check_figure(figure, manifest, "this toy")
    _output.install(tmp_path, {"t.png": lambda tmp: tmp.write_text("drawn")}, manifest,
                    what="this toy")
    assert manifest.read()["files"] == ["../t.png"]
    assert _output.check_figure(figure, manifest, "this toy") == figure
    link = tmp_path / "link.png"
    link.symlink_to(figure)
    with pytest.raises(ValueError, match="link.png' exists and was not written"):
        _output.check_figure(link, manifest, "this toy")


def test_a_figure_link_is_replaced_never_written_through(tmp_path):
    manifest = _manifest(tmp_path)
    precious = tmp_path / "precious.png"
    precious.write_text("do not touch")
    figure = tmp_path / "t.png"
    _output.install(tmp_path, {"t.png": lambda tmp: tmp.write_text("drawn")}, manifest,
                    what="this toy")
    figure.unlink()
    figure.symlink_to(precious)                 # someone put a link where the figure was
    _output.check_figure(figure, manifest, "this toy")
    _output.install(tmp_path, {"t.png": lambda tmp: tmp.write_text("again")}, manifest,
                    what="this toy")
    assert precious.read_text() == "do not touch" and not figure.is_symlink()
    assert figure.read_text() == "again"


def test_a_manifest_keeps_the_keys_of_others_and_refuses_another_job(tmp_path):
    manifest = _manifest(tmp_path)
    manifest.write({"fingerprint": "abc", "files": []})
    manifest.record([tmp_path / "t.png"])
    assert manifest.read() == {"fingerprint": "abc", "files": ["../t.png"]}
    assert manifest.files() == {tmp_path / "t.png"}
    other = _output.Manifest(tmp_path / "m.json", "reproduce")
    other.path.write_text('{"job": "sweep", "files": []}')
    with pytest.raises(ValueError, match=r"^--out: .*m.json' is not a manifest of reproduce"):
        other.files()


@pytest.mark.parametrize("make, match", [
    (lambda d: (d / "link").symlink_to(d / "nowhere") or d / "link", "is a broken link"),
    (lambda d: (d / "f").write_text("x") and d / "f" / "sub", "lies under .*f', which is a file"),
    (lambda d: d / "missing", "directory .*missing does not exist"),
])
def test_a_folder_that_cannot_hold_the_files_is_refused(tmp_path, make, match):
    out = make(tmp_path)
    create = not str(out).endswith("missing")
    with pytest.raises(ValueError, match=f"^--out: .*{match}"):
        _output.check_out(out, ["a.csv"], _output.Manifest(tmp_path / "m.json"), what="this toy",
                          create=create)
