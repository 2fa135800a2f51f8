"""The lock of an output folder, ``<out>.lock`` beside it, exists only while a writer holds it.

The holder removes the file before releasing it; a process that opened the file before that, and
locks it after, holds a lock on a file no longer at the path, and must not count it. These tests
pin that down, and that no lock file outlives a command.
"""

import multiprocessing
import os
import time

import pytest

from suspension_preview.common.errors import OutputBusyError
from suspension_preview.reports import result_set as resultset
from suspension_preview.reports.result_set import lock_owner, lock_path, locked, staged

fcntl = pytest.importorskip("fcntl")


def test_no_lock_file_is_left_after_a_writer(tmp_path):
    out = tmp_path / "out"
    with staged(out, ("summary.json",)) as stage:
        assert (tmp_path / "out.lock").read_text() == f"{os.getpid()}\n"  # there while held, naming the holder
        stage.seal("summary.json")
    with locked(tmp_path / "sweep", "sweep"):
        pass
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_writer_stopped_by_an_exception_leaves_no_lock_file(tmp_path):
    with pytest.raises(RuntimeError):
        with staged(tmp_path / "out", ("summary.json",)):
            raise RuntimeError("stopped")
    assert list(tmp_path.iterdir()) == []


def test_a_killed_writers_lock_file_is_taken_and_removed_by_the_next(tmp_path):
    out = tmp_path / "out"
    child = os.fork()
    if child == 0:  # a writer that is killed while it holds the lock: the file stays, naming it
        fd = resultset._lock(out)
        os.kill(os.getpid(), 9)
    _, status = os.waitpid(child, 0)
    assert os.WIFSIGNALED(status)
    assert lock_path(out).read_text() == f"{child}\n" and lock_owner(out) is None  # a dead process holds nothing
    with staged(out, ("summary.json",)) as stage:
        assert lock_owner(out) == os.getpid()
        stage.seal("summary.json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_lock_taken_on_a_file_the_holder_removed_does_not_count(tmp_path, monkeypatch):
    """B opens the lock file while A holds it; A removes it and releases; C makes a new one and locks it; B's
    flock on the old file then succeeds, but B must see that it is not the file at the path, try the new one,
    and be refused (C holds it)."""
    out = tmp_path / "out"
    with locked(out):
        stale = os.open(lock_path(out), os.O_RDWR)  # B, before A releases
    with locked(out):  # C
        real_open, opened = os.open, []

        def open_stale_first(path, flags, mode=0o777):
            if not opened:
                opened.append(path)
                return stale
            return real_open(path, flags, mode)

        monkeypatch.setattr(resultset.os, "open", open_stale_first)
        with pytest.raises(OutputBusyError, match=rf"in use by another run \(process {os.getpid()}\)"):
            with locked(out):  # B
                pass
        monkeypatch.undo()
        assert opened == [lock_path(out)]
        assert lock_path(out).read_text() == f"{os.getpid()}\n"  # C's file, untouched by B
    assert not lock_path(out).exists()


def _hammer(out, marker, seconds, results):
    """Take the lock again and again for ``seconds``; inside it, create ``marker`` exclusively (proof that
    no one else is inside), hold it a moment, remove it. Puts (times inside, times refused, overlaps)."""
    inside = refused = overlaps = 0
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            with locked(out):
                try:
                    fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
                except FileExistsError:
                    overlaps += 1
                    continue
                inside += 1
                time.sleep(0.0005)
                os.close(fd)
                os.unlink(marker)
        except OutputBusyError:
            refused += 1
    results.put((inside, refused, overlaps))


def test_removing_the_lock_file_keeps_writers_mutually_exclusive(tmp_path):
    """Three processes take and release one folder's lock as fast as they can for 3 s: never two inside at once.
    Together they get in at least 100 times and are refused at least 30 times, so the moments of removal are
    crossed often (with the lock counted on whatever file was locked, this finds about 20 overlaps per process)."""
    ctx = multiprocessing.get_context("fork")
    results = ctx.Queue()
    procs = [ctx.Process(target=_hammer, args=(tmp_path / "out", tmp_path / "inside", 3.0, results))
             for _ in range(3)]
    for p in procs:
        p.start()
    counts = [results.get(timeout=60) for _ in procs]
    for p in procs:
        p.join(60)
    assert all(p.exitcode == 0 for p in procs)
    assert sum(c[2] for c in counts) == 0, counts
    assert sum(c[0] for c in counts) >= 100 and sum(c[1] for c in counts) >= 30, counts
    assert not lock_path(tmp_path / "out").exists()
