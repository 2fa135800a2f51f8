"""A result set is one unit: written apart, sealed with a run id and checksums, swapped into place.

A command that writes results (``run``, ``reproduce``) does so through :func:`staged`:

* it takes the lock ``<out>.lock`` beside the output folder (``fcntl.flock``); a second writer
  aimed at the same folder is refused at once with :class:`~.errors.OutputBusyError`. The lock
  file exists only while a writer holds it: the writer removes it before releasing the lock (a
  killed writer leaves it, and the next writer into the folder removes it);
* it writes every file into a fresh staging folder ``.<name>.staging-<run id>`` beside ``<out>``
  (same file system), then :meth:`Stage.seal` records the run id and the SHA-256 of every other
  file of the set in the set's manifest (``summary.json`` of a run);
* it swaps the staging folder into place: an atomic exchange of the two folders where the file
  system offers one (Linux ``renameat2(RENAME_EXCHANGE)``), else two renames; the earlier set is
  removed only once the new one is in place.

So ``<out>`` always holds exactly one run's files: the earlier set, or the new one. A writer that
stops on an exception leaves the earlier set untouched and removes its staging folder; one that is
killed leaves a staging folder, which the next writer into the same folder removes (under the
lock, so no live writer owns it). :func:`check` tells whether a folder holds one consistent set.
"""

import ctypes
import errno
import glob
import hashlib
import json
import os
import secrets
import shutil
import time
from contextlib import contextmanager, suppress
from pathlib import Path

from ..common.errors import OutputBusyError, OutputError, shown_name
from .files import write_json

#: The key of a manifest that names the run and the one that lists the other files' checksums.
RUN_ID, FILES = "run_id", "files"
_STAGING, _OLD = ".staging-", ".old-"


def new_run_id():
    """A run id: UTC time and 8 random hex digits, e.g. ``20260101T120000Z-1a2b3c4d``."""
    return time.strftime("%Y%m%dT%H%M%SZ", time.gmtime()) + "-" + secrets.token_hex(4)


def sha256(path):
    """SHA-256 of a file's bytes, as hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _files(folder):
    """Relative POSIX paths of every file under ``folder``, sorted."""
    folder = Path(folder)
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())


class Stage:
    """The staging folder of one result set: write files into :attr:`path`, then :meth:`seal`."""

    def __init__(self, out_dir, run_id):
        self.out_dir = out_dir
        self.run_id = run_id
        self.path = out_dir.parent / f".{out_dir.name}{_STAGING}{run_id}"
        self.path.mkdir()
        self.manifest = None

    def seal(self, manifest, data=None, folder=None):
        """Write ``manifest`` (a JSON file) with ``data``, the run id and the SHA-256 of every other file.

        ``folder`` (default: the whole set) is the sub-folder the manifest covers, so a set may hold
        sealed sub-sets (reproduce's ``figure2/``). Returns what was written.
        """
        folder = self.path if folder is None else Path(folder)
        files = {name: sha256(folder / name) for name in _files(folder) if name != manifest}
        sealed = {**(data or {}), RUN_ID: self.run_id, FILES: files}
        write_json(folder / manifest, sealed)
        if folder == self.path:
            self.manifest = manifest
        return sealed


def lock_path(out_dir):
    """The lock file of the output folder ``out_dir``: ``<out>.lock`` beside it."""
    out_dir = Path(out_dir)
    return out_dir.parent / f"{out_dir.name}.lock"


def _lock(out_dir, writer="run"):
    """Hold an exclusive lock on ``<out>.lock``; raise :class:`OutputBusyError` if another writer holds it.

    The holder removes the file before it releases the lock (:func:`_unlock`), so a process that
    opened the file before that may lock a file that is no longer there: the lock counts only
    when the file locked is still the one at the path (same device and inode), else it is tried
    again on the file now there. So at most one process holds the lock of a folder at a time.
    Returns the open descriptor.
    """
    path = lock_path(out_dir)
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            _try_lock(fd)
            if _is_at(fd, path):
                break
        except BlockingIOError:
            owner = os.pread(fd, 32, 0).decode(errors="replace").strip()
            os.close(fd)
            raise OutputBusyError(
                f"the output folder {shown_name(out_dir, 120)} is in use by another {writer}"
                + (f" (process {owner})" if owner.isdigit() else "")
                + f"; it holds the lock {shown_name(path.name, 60)} beside the folder") from None
        except BaseException:
            os.close(fd)
            raise
        os.close(fd)  # the holder before us removed it after we opened it: lock the file now there
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    return fd


def _is_at(fd, path):
    """Whether the open file ``fd`` is the file at ``path`` (not one removed or replaced since)."""
    try:
        here = os.stat(path)
    except FileNotFoundError:
        return False
    mine = os.fstat(fd)
    return (mine.st_dev, mine.st_ino) == (here.st_dev, here.st_ino)


def _try_lock(fd):
    """``flock`` without waiting (BlockingIOError if held); where there is no ``fcntl`` (Windows), no lock."""
    try:
        import fcntl
    except ImportError:
        return
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)


def _unlock(fd, path):
    """Remove the lock file, then release the lock (closing the last descriptor releases it)."""
    if _is_at(fd, path):  # still ours (not removed by hand and made again by another writer)
        try:
            os.unlink(path)
        except OSError:  # where an open file cannot be removed (Windows, which has no lock): after closing
            os.close(fd)
            with suppress(OSError):
                os.unlink(path)
            return
    os.close(fd)


def lock_owner(out_dir):
    """The process id written in the lock file of ``out_dir`` if that process is alive, else None.

    A writer holds the lock while the file names it; a file naming a dead process is the
    leftover of a killed writer. Reads only: taking the lock to look would refuse a writer
    starting at that moment.
    """
    try:
        text = lock_path(out_dir).read_text(errors="replace").strip()
    except OSError:
        return None
    if not text.isdigit():
        return None
    try:
        os.kill(int(text), 0)
    except ProcessLookupError:
        return None
    except PermissionError:  # alive, another user's
        pass
    return int(text)


def check_target(out_dir, names):
    """Refuse an output folder that is a file, or a folder holding files the command does not write.

    ``names`` are the top-level entries a set of this command may hold. A folder with anything else
    (``--out .``, ``--out ~``) is never replaced, since replacing a set removes the earlier one.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError(f"the output folder (--out) {shown_name(out_dir, 120)} is a file; give a folder to hold the "
                          f"results (it is created if missing)")
    if out_dir.is_dir():
        other = sorted(p.name for p in out_dir.iterdir() if p.name not in names)
        if other:
            raise OutputError(f"the output folder (--out) {shown_name(out_dir, 120)} holds files that are not results of "
                              f"this command ({shown_name(', '.join(other))}); give a new or empty folder, or one "
                              f"that holds only earlier results")


def _clean_leftovers(out_dir):
    """Remove staging and old folders of earlier writers into ``out_dir`` (killed before they finished).

    Where the swap is two renames, a writer killed between them leaves no ``out_dir`` but the
    earlier set under its old name: that set is put back first.
    """
    olds = sorted(out_dir.parent.glob(f".{glob.escape(out_dir.name)}{_OLD}*"))
    if olds and not out_dir.exists():
        os.rename(olds.pop(), out_dir)
    for path in olds + sorted(out_dir.parent.glob(f".{glob.escape(out_dir.name)}{_STAGING}*")):
        shutil.rmtree(path, ignore_errors=True)


def _exchange(a, b):
    """Atomically exchange two paths (Linux ``renameat2(RENAME_EXCHANGE)``); False where not offered."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    AT_FDCWD, RENAME_EXCHANGE = -100, 2
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if renameat2(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(code, os.strerror(code), str(b))


def _swap(stage):
    """Put the staging folder in place of ``out``; remove the earlier set once the new one is there."""
    out, new = stage.out_dir, stage.path
    if not out.exists():
        os.rename(new, out)
        return
    if _exchange(new, out):
        shutil.rmtree(new)  # it now holds the earlier set
        return
    old = out.parent / f".{out.name}{_OLD}{stage.run_id}"
    os.rename(out, old)
    os.rename(new, out)
    shutil.rmtree(old)


@contextmanager
def staged(out_dir, names):
    """Write one result set into ``out_dir`` as a unit (module docstring).

    Yields a :class:`Stage`; the body writes into ``stage.path`` and calls :meth:`Stage.seal`.
    The set is swapped into place when the body returns; on an exception the staging folder is
    removed and the earlier set kept.

    Parameters
    ----------
    out_dir : path
        The output folder; its parent is created if missing.
    names : iterable of str
        Top-level names a set of this command holds (:func:`check_target`).
    """
    out_dir = Path(os.path.abspath(out_dir))
    check_target(out_dir, names)
    with locked(out_dir):
        stage = None
        try:
            _clean_leftovers(out_dir)
            check_target(out_dir, names)  # another writer may have changed it before we held the lock
            stage = Stage(out_dir, new_run_id())
            yield stage
            if stage.manifest is None:
                raise OutputError(f"{stage.path}: the result set was not sealed")
            _swap(stage)
        except BaseException:
            if stage is not None:
                shutil.rmtree(stage.path, ignore_errors=True)
            raise


@contextmanager
def locked(out_dir, writer="run"):
    """Hold the lock ``<out>.lock`` beside the output folder ``out_dir`` for the body (its parent is created).

    Raises :class:`OutputBusyError` at once if another process holds it (the message names the
    other ``writer``: "run", "sweep"), :class:`OutputError` if the lock cannot be made there.
    """
    out_dir = Path(os.path.abspath(out_dir))
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
        fd = _lock(out_dir, writer)
    except OSError as exc:  # a parent that is a file, a folder that cannot be written
        why = "a part of its path is a file" if isinstance(exc, (FileExistsError, NotADirectoryError)) else \
            exc.strerror or str(exc)
        raise OutputError(f"cannot write the output folder (--out) {shown_name(out_dir, 120)}: {why}") from None
    try:
        yield out_dir
    finally:
        _unlock(fd, lock_path(out_dir))


#: The manifest of a set: ``manifest.json`` where a command writes one (reproduce), else ``summary.json`` (run).
MANIFESTS = ("manifest.json", "summary.json")


def check(folder, manifest=None):
    """Problems with the result set in ``folder`` (an empty list: one consistent set).

    The manifest must name a run id and list every other file of the set with its SHA-256;
    each file must match, and no other file may be present. A sealed sub-folder (any other file
    named ``manifest`` below ``folder``) must carry the same run id.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return [f"{folder} is not a folder"]
    if manifest is None:
        manifest = next((m for m in MANIFESTS if (folder / m).is_file()), MANIFESTS[-1])
    path = folder / manifest
    if not path.is_file():
        return [f"{folder} holds no result set: no {' or '.join(MANIFESTS)}"]
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:  # unreadable, not UTF-8, not JSON
        why = getattr(exc, "strerror", None) or exc
        return [f"{path}: no run id and checksums (it cannot be read as JSON: {why})"]
    files = data.get(FILES) if isinstance(data, dict) else None
    if not isinstance(data, dict) or not isinstance(data.get(RUN_ID), str):
        return [f"{path}: no run id and checksums (no \"{RUN_ID}\")"]
    if not isinstance(files, dict) or not all(isinstance(d, str) for d in files.values()):
        return [f"{path}: no run id and checksums (no \"{FILES}\": a SHA-256 by file name)"]
    run_id = data[RUN_ID]
    problems = []
    present = set(_files(folder)) - {manifest}
    for name in sorted(present - set(files)):
        problems.append(f"{name} is not listed in {manifest} (another run's file?)")
    for name, digest in sorted(files.items()):
        if name not in present:
            problems.append(f"{name} is listed in {manifest} but missing")
        elif sha256(folder / name) != digest:
            problems.append(f"{name} does not match its checksum in {manifest}")
        elif Path(name).name == manifest:
            nested = _run_id_of(folder / name)
            if nested != run_id:
                problems.append(f"{name} names run {nested}, the set is run {run_id}")
    return problems


def _run_id_of(path):
    """The run id a manifest names (None if it names none)."""
    try:
        data = json.loads(Path(path).read_text())
    except ValueError:
        return None
    return data.get(RUN_ID) if isinstance(data, dict) else None
