"""modalctl._output: manifest, foreign files, atomic commit, lock (small fake files)."""

import errno
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

# internal: OutputDir (manifest, lock, atomic commit) is internal to the report
from modalctl.io import output as _output
# internal: OutputDir and its file names are not in the facade
from modalctl.io.output import (LOCK_NAME, MANIFEST_NAME, OutputConflictError, OutputDir,
                              OutputLockedError, sha256)


def snapshot(folder: Path) -> dict:
    """Every file under `folder` (hidden ones included) with its bytes."""
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file() or p.is_symlink()}


FIRST = {"figures/a-1.png": b"png a1", "figures/b-1.png": b"png b1",
         "report.md": b"# one\n", "report.html": b"<p>one</p>"}
SECOND = {"figures/a-2.png": b"png a2", "figures/b-1.png": b"png b1",
          "report.md": b"# two\n", "report.html": b"<p>two</p>"}


def write(folder: Path, files: dict, **kw) -> list:
    with OutputDir(folder, reserved=("report.md", "report.html"), **kw) as out:
        return out.commit(files)


def test_commit_writes_files_and_a_manifest_of_their_hashes(tmp_path):
    paths = write(tmp_path, FIRST)
    assert paths == [tmp_path / rel for rel in FIRST]
    snap = snapshot(tmp_path)
    assert set(snap) == set(FIRST) | {MANIFEST_NAME}      # no lock, no staging left
    manifest = json.loads(snap[MANIFEST_NAME])
    assert manifest["files"] == {rel: sha256(data) for rel, data in FIRST.items()}
    assert manifest["stale"] == {}


def test_rerun_removes_only_its_own_unchanged_files(tmp_path):
    write(tmp_path, FIRST)
    (tmp_path / "figures" / "mine.png").write_bytes(b"the user's own plot")
    (tmp_path / "notes.txt").write_text("user notes")
    write(tmp_path, SECOND)
    snap = snapshot(tmp_path)
    assert "figures/a-1.png" not in snap                   # this run's stale file
    assert snap["figures/mine.png"] == b"the user's own plot"
    assert snap["notes.txt"] == b"user notes"
    assert snap["report.md"] == b"# two\n"
    assert json.loads(snap[MANIFEST_NAME])["stale"] == {
        "figures/a-1.png": sha256(b"png a1")}


def test_a_file_changed_since_the_run_wrote_it_is_kept(tmp_path):
    write(tmp_path, FIRST)
    (tmp_path / "figures" / "a-1.png").write_bytes(b"edited by the user")
    write(tmp_path, SECOND)
    assert (tmp_path / "figures" / "a-1.png").read_bytes() == b"edited by the user"


def test_foreign_report_is_refused_with_its_name_and_kept(tmp_path):
    (tmp_path / "report.md").write_text("my own notes")
    with pytest.raises(OutputConflictError, match=r"report\.md exists and was not "
                       r"written by modalctl.*--force"):
        write(tmp_path, FIRST)
    # refused before anything was written; the lock is released
    assert snapshot(tmp_path) == {"report.md": b"my own notes"}


def test_edited_report_is_foreign_too(tmp_path):
    write(tmp_path, FIRST)
    (tmp_path / "report.html").write_bytes(b"<p>edited</p>")
    before = snapshot(tmp_path)
    with pytest.raises(OutputConflictError, match="report.html"):
        write(tmp_path, SECOND)
    assert snapshot(tmp_path) == before


def test_foreign_figure_at_one_of_the_new_paths_is_refused(tmp_path):
    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "a-2.png").write_bytes(b"not ours")
    with pytest.raises(OutputConflictError, match=r"figures/a-2\.png"):
        write(tmp_path, SECOND)
    assert snapshot(tmp_path) == {"figures/a-2.png": b"not ours"}


def test_identical_content_is_not_a_conflict(tmp_path):
    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "a-2.png").write_bytes(SECOND["figures/a-2.png"])
    write(tmp_path, SECOND)
    assert snapshot(tmp_path)["figures/a-2.png"] == b"png a2"


def test_force_overwrites_own_paths_only(tmp_path):
    (tmp_path / "report.md").write_text("my own notes")
    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "mine.png").write_bytes(b"mine")
    write(tmp_path, FIRST, force=True)
    snap = snapshot(tmp_path)
    assert snap["report.md"] == FIRST["report.md"]
    assert snap["figures/mine.png"] == b"mine"
    # the overwritten foreign file never enters the manifest as stale
    assert json.loads(snap[MANIFEST_NAME])["stale"] == {}


def test_force_does_not_remove_a_folder(tmp_path):
    (tmp_path / "report.html").mkdir()
    with pytest.raises(OutputConflictError, match="is a folder"):
        write(tmp_path, FIRST, force=True)
    (tmp_path / "report.html").rmdir()
    (tmp_path / "figures").write_text("a file where the report needs a folder")
    with pytest.raises(OutputConflictError, match="figures is a file"):
        write(tmp_path, FIRST, force=True)
    assert (tmp_path / "figures").read_text().startswith("a file")


def test_force_replaces_a_symlink_not_its_target(tmp_path):
    target = tmp_path / "elsewhere.md"
    target.write_text("precious")
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.md").symlink_to(target)
    with pytest.raises(OutputConflictError, match="report.md"):
        write(out, FIRST)
    write(out, FIRST, force=True)
    assert target.read_text() == "precious"
    assert not (out / "report.md").is_symlink()


def test_manifest_entries_outside_the_folder_are_never_deleted(tmp_path):
    out = tmp_path / "out"
    write(out, FIRST)
    victim = tmp_path / "victim.txt"
    victim.write_bytes(b"outside")
    link_target = tmp_path / "linked"
    link_target.mkdir()
    (link_target / "x.png").write_bytes(b"via link")
    (out / "sub").symlink_to(link_target)
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    manifest["files"].update({"../victim.txt": sha256(b"outside"),
                              str(victim): sha256(b"outside"),
                              "sub/x.png": sha256(b"via link")})
    (out / MANIFEST_NAME).write_text(json.dumps(manifest))
    write(out, SECOND)
    assert victim.read_bytes() == b"outside"
    assert (link_target / "x.png").read_bytes() == b"via link"


def test_a_corrupt_manifest_vouches_for_nothing(tmp_path):
    write(tmp_path, FIRST)
    (tmp_path / MANIFEST_NAME).write_text("{not json")
    with pytest.raises(OutputConflictError, match="report.md"):
        write(tmp_path, SECOND)
    write(tmp_path, SECOND, force=True)
    # nothing was deleted: without a manifest the old figures are not ours
    assert (tmp_path / "figures" / "a-1.png").read_bytes() == b"png a1"


def test_adopt_vouches_for_files_when_there_is_no_manifest(tmp_path):
    (tmp_path / "report.md").write_bytes(b"old report")
    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "old.png").write_bytes(b"old figure")
    calls = []

    def adopt(folder):
        calls.append(folder)
        return {"report.md": sha256(b"old report"),
                "figures/old.png": sha256(b"old figure")}
    write(tmp_path, FIRST, adopt=adopt)
    assert calls == [tmp_path]
    assert set(snapshot(tmp_path)) == set(FIRST) | {MANIFEST_NAME}
    # with a manifest in place, adopt is not asked again
    write(tmp_path, SECOND, adopt=adopt)
    assert calls == [tmp_path]


# -- atomicity: faults injected at every write and every replace --------------

def _count_calls(monkeypatch, name):
    calls = []
    real = getattr(_output, name)

    def counting(*args):
        calls.append(args)
        return real(*args)
    monkeypatch.setattr(_output, name, counting)
    return calls


def _n_calls(tmp_path, monkeypatch, name) -> int:
    probe = tmp_path / "probe"
    write(probe, FIRST)
    with monkeypatch.context() as m:
        calls = _count_calls(m, name)
        write(probe, SECOND)
    return len(calls)


@pytest.mark.parametrize("fault", [OSError(errno.ENOSPC, "No space left on device"),
                                   KeyboardInterrupt()], ids=["ENOSPC", "Ctrl-C"])
@pytest.mark.parametrize("name", ["_write_file", "_replace"])
def test_a_fault_at_any_point_leaves_the_previous_report_intact(
        tmp_path, monkeypatch, name, fault):
    n = _n_calls(tmp_path, monkeypatch, name)
    assert n == len(SECOND) + 1              # every file and the manifest
    for k in range(n):
        out = tmp_path / f"out{k}"
        write(out, FIRST)
        (out / "figures" / "mine.png").write_bytes(b"user")
        before = snapshot(out)
        real = getattr(_output, name)
        calls = []

        def failing(*args, k=k, real=real, calls=calls):
            calls.append(args)
            if len(calls) == k + 1:
                raise fault
            return real(*args)
        with monkeypatch.context() as m:
            m.setattr(_output, name, failing)
            with pytest.raises(type(fault)):
                write(out, SECOND)
        assert snapshot(out) == before, f"fault at {name} call {k}"
        assert not list(out.glob(".modalctl-tmp-*"))
        # and the next run works
        write(out, SECOND)
        assert snapshot(out)["report.md"] == b"# two\n"


def test_a_fault_into_a_new_folder_leaves_no_files(tmp_path, monkeypatch):
    def failing(src, dst):
        if Path(dst).name == "report.html":
            raise OSError(errno.ENOSPC, "No space left on device")
        os.replace(src, dst)
    monkeypatch.setattr(_output, "_replace", failing)
    with pytest.raises(OSError, match="No space"):
        write(tmp_path, FIRST)
    assert snapshot(tmp_path) == {}


# -- the lock ----------------------------------------------------------------

def test_a_second_run_into_the_folder_is_refused_naming_the_holder(tmp_path):
    with OutputDir(tmp_path):
        info = json.loads((tmp_path / LOCK_NAME).read_text())
        assert info["pid"] == os.getpid() and info["host"] == socket.gethostname()
        with pytest.raises(OutputLockedError,
                           match=rf"in use by another modalctl run \(pid {os.getpid()} "
                                 rf"on {socket.gethostname()} since"):
            with OutputDir(tmp_path):
                pass
        assert (tmp_path / LOCK_NAME).exists()   # the refused run left it alone
    assert not (tmp_path / LOCK_NAME).exists()


def dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_a_stale_lock_of_this_host_is_replaced(tmp_path):
    (tmp_path / LOCK_NAME).write_text(json.dumps(
        {"pid": dead_pid(), "host": socket.gethostname(), "time": "earlier"}))
    write(tmp_path, FIRST)
    assert not (tmp_path / LOCK_NAME).exists()


@pytest.mark.parametrize("content", [
    json.dumps({"pid": 1, "host": "another-host.example", "time": "t"}),
    "", "garbage"], ids=["other host", "empty", "garbage"])
def test_other_locks_are_never_broken(tmp_path, content):
    if content.startswith("{"):
        content = json.dumps({"pid": dead_pid(), "host": "another-host.example",
                              "time": "t"})
    (tmp_path / LOCK_NAME).write_text(content)
    with pytest.raises(OutputLockedError, match=LOCK_NAME):
        write(tmp_path, FIRST)
    assert (tmp_path / LOCK_NAME).read_text() == content
    assert set(snapshot(tmp_path)) == {LOCK_NAME}


def test_commit_needs_the_lock(tmp_path):
    with pytest.raises(RuntimeError, match="needs the lock"):
        OutputDir(tmp_path).commit(FIRST)


def test_out_must_be_a_folder(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputConflictError, match="not a folder"):
        write(tmp_path / "file", FIRST)


@pytest.mark.parametrize("rel", ["../x", "/abs", "", ".modalctl-tmp-1/x", MANIFEST_NAME])
def test_output_paths_must_be_inside_the_folder(tmp_path, rel):
    with OutputDir(tmp_path) as out:
        with pytest.raises(ValueError, match="relative path inside the folder"):
            out.commit({rel: b"x"})


def test_a_run_in_another_process_holds_the_lock(tmp_path):
    """A real second process: refused while it runs, free once it exits."""
    code = ("import sys\nfrom modalctl.io.output import OutputDir\n"
            "with OutputDir(sys.argv[1]):\n    print('locked', flush=True)\n"
            "    sys.stdin.read()\n")
    env = {**os.environ, "PYTHONPATH": str(Path(_output.__file__).parents[1])}
    proc = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], env=env,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline() == "locked\n"
        with pytest.raises(OutputLockedError, match=rf"\(pid {proc.pid} on "):
            write(tmp_path, FIRST)
        assert not (tmp_path / "report.md").exists()
    finally:
        proc.communicate("", timeout=60)
    assert proc.returncode == 0
    write(tmp_path, FIRST)
    assert (tmp_path / "report.md").read_bytes() == FIRST["report.md"]


def test_a_symlinked_figures_folder_is_refused(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = tmp_path / "out"
    out.mkdir()
    (out / "figures").symlink_to(elsewhere)
    with pytest.raises(OutputConflictError, match="symbolic link"):
        write(out, FIRST, force=True)
    assert list(elsewhere.iterdir()) == []


def test_threads_writing_one_folder_take_turns(tmp_path):
    """Of runs started together in threads, each either writes a complete
    report or is refused by the lock; the folder ends up one run's report."""
    import threading
    barrier = threading.Barrier(4)
    results = []

    def run(k):
        files = {"report.md": f"# {k}\n".encode(), "report.html": f"<p>{k}</p>".encode()}
        barrier.wait()
        try:
            write(tmp_path, files)
            results.append(k)
        except OutputLockedError:
            results.append(None)
    threads = [threading.Thread(target=run, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    winners = [k for k in results if k is not None]
    assert winners and len(results) == 4
    snap = snapshot(tmp_path)
    last = json.loads(snap[MANIFEST_NAME])["files"]
    assert last == {"report.md": sha256(snap["report.md"]),
                    "report.html": sha256(snap["report.html"])}
    k = int(snap["report.md"][2:-1])
    assert snap["report.html"] == f"<p>{k}</p>".encode() and k in winners
