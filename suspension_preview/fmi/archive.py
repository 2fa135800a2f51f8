"""Reading zip archives from outside (FMUs, SSP files) without trusting them.

An archive is checked as a whole, from its central directory, before any member is read; then
every member read is checked again while it streams, since the sizes an archive declares may lie
(Python's zipfile also stops a member at its declared size, and then its CRC-32 fails).
What is refused (:class:`~suspension_preview.common.errors.ArchiveError`, one line naming the archive and
the member):

* a member name that is empty, absolute (``/x``), with a drive letter or a colon (``C:x``), a
  backslash, a control character, a ``.`` or ``..`` part or an empty part (``a//b``),
  a part longer than :data:`MAX_NAME_PART_BYTES`, the same name twice, or a file that another
  member uses as a folder;
* a member that is a symbolic link (its Unix mode bits), any other special file (made on Unix), or
  encrypted;
* more than :data:`MAX_MEMBERS` members;
* a member over :data:`MAX_MEMBER_BYTES` uncompressed, or members over :data:`MAX_TOTAL_BYTES`
  together (every read counts: a member read twice counts twice);
* a member over :data:`RATIO_FROM_BYTES` that unpacks to more than :data:`MAX_RATIO` times its
  compressed size (a zip bomb);
* a member that is not a valid zip stream (a bad CRC, a truncated or unsupported compression);
* XML (the SSD, an ``.ssv``, ``modelDescription.xml``) with a document type declaration
  (``<!DOCTYPE``, hence entity declarations: no external entity is resolved and no entity
  expanded), or that is not well-formed: :func:`check_xml`.

:func:`extract` unpacks a whole archive into a new folder: every path is made from the checked
name inside that folder and created exclusively (never over an existing file or through a link);
the folder is removed again if anything fails (an interrupt included). A disk that fills up is an
``OSError`` that names the file being written.
"""

import os
import shutil
import stat
import tempfile
import zipfile
import zlib
from pathlib import Path
from xml.parsers import expat

from ..common.errors import ArchiveError, naming, shown_name

#: Members in one archive (a pythonfmu FMU has about 66).
MAX_MEMBERS = 10_000
#: Uncompressed size of one member, bytes (512 MiB; a pythonfmu FMU's largest member is about 0.35 MB).
MAX_MEMBER_BYTES = 512 * 2 ** 20
#: Uncompressed size of all members read from one archive together, bytes (1 GiB; a pythonfmu FMU holds
#: about 1.1 MB). The FMUs of one SSP system are held to it together too.
MAX_TOTAL_BYTES = 2 ** 30
#: Uncompressed size over compressed size that a member may reach (deflate gets text to about 10).
MAX_RATIO = 100
#: Members up to this uncompressed size (bytes, 1 MiB) are not held to :data:`MAX_RATIO`.
RATIO_FROM_BYTES = 2 ** 20
#: One part of a member name (between slashes), bytes of UTF-8: what file systems take.
MAX_NAME_PART_BYTES = 255

_CHUNK = 2 ** 16
_ALLOWED_MODES = (0, stat.S_IFREG, stat.S_IFDIR)  # 0: no Unix mode recorded
_UNIX = 3  # a ZipInfo's create_system whose external attributes hold a Unix mode


def _mib(size):
    return f"{size / 2 ** 20:.4g} MiB"


class Archive:
    """A zip archive opened for reading, every member checked (module docstring) before any is read.

    ``label`` names the archive in messages (default: its path). ``files`` lists the file members
    (not folders) by name, in the archive's order. Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, path, label=None):
        self.path = Path(path)
        self.label = label or shown_name(self.path, 120)
        self.read_bytes = 0  # uncompressed bytes read so far, every read counted
        try:
            self._zip = zipfile.ZipFile(self.path)
        except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, ValueError) as exc:
            raise ArchiveError(f"{self.label}: not a readable zip archive ({exc})") from None
        try:
            self._infos, self.folders = _checked(self.label, self._zip.infolist(), self.path.stat().st_size)
        except BaseException:
            self._zip.close()
            raise
        self.files = list(self._infos)

    @property
    def declared_bytes(self):
        """The uncompressed size of every file member together, as the archive declares it (bytes)."""
        return sum(info.file_size for info in self._infos.values())

    def chunks(self, name):
        """The bytes of file member ``name`` in chunks, held to the limits as they stream."""
        info = self._infos.get(name)
        if info is None:
            raise ArchiveError(f"{self.label}: no member {shown_name(name)!r}")
        where = f"{self.label}: member {shown_name(name)!r}"
        size = 0
        try:
            with self._zip.open(info) as stream:
                while True:
                    chunk = stream.read(_CHUNK)
                    if not chunk:
                        break
                    size += len(chunk)
                    self.read_bytes += len(chunk)
                    if size > MAX_MEMBER_BYTES:
                        raise ArchiveError(f"{where} unpacks to more than {_mib(MAX_MEMBER_BYTES)} "
                                           f"(MAX_MEMBER_BYTES)")
                    if size > RATIO_FROM_BYTES and size > MAX_RATIO * info.compress_size:
                        raise ArchiveError(f"{where} unpacks to more than {MAX_RATIO} times its compressed size "
                                           f"of {info.compress_size} bytes (MAX_RATIO; a zip bomb?)")
                    if self.read_bytes > MAX_TOTAL_BYTES:
                        raise ArchiveError(f"{where}: the archive unpacks to more than {_mib(MAX_TOTAL_BYTES)} "
                                           f"(MAX_TOTAL_BYTES)")
                    yield chunk
        except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError, ValueError) as exc:
            raise ArchiveError(f"{where} cannot be read: {' '.join(str(exc).split())}") from None

    def read(self, name):
        """The bytes of file member ``name`` (see :meth:`chunks`)."""
        return b"".join(self.chunks(name))

    def copy(self, name, target):
        """Write file member ``name`` to the new file ``target`` (created exclusively: never over an
        existing file or through a link); removed again if anything fails."""
        target = Path(target)
        try:
            with naming(target), open(target, "xb") as out:
                for chunk in self.chunks(name):
                    out.write(chunk)
        except BaseException:
            target.unlink(missing_ok=True)
            raise
        return target

    def extract(self, directory):
        """Write every member into the empty folder ``directory`` (made if missing); returns it.

        The caller removes ``directory`` if this raises (:func:`extract` does)."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        free = shutil.disk_usage(directory).free
        if self.declared_bytes > free:
            raise ArchiveError(f"{self.label}: unpacks to {_mib(self.declared_bytes)}, more than the "
                               f"{_mib(free)} free in {shown_name(directory, 120)}")
        root = os.path.realpath(directory)
        for name in self.folders:
            _inside(self.label, name, root, directory).mkdir(parents=True, exist_ok=True)
        for name in self._infos:
            target = _inside(self.label, name, root, directory)
            target.parent.mkdir(parents=True, exist_ok=True)
            self.copy(name, target)
        return directory

    def close(self):
        self._zip.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def extract(path, label=None, prefix="suspension_preview_"):
    """Unpack the archive at ``path`` into a new temporary folder and return its path.

    Raises :class:`~suspension_preview.common.errors.ArchiveError` (module docstring) before anything is
    written for a refused member; on any failure the folder is removed.
    """
    with Archive(path, label) as archive:
        directory = tempfile.mkdtemp(prefix=prefix)
        try:
            return archive.extract(directory)
        except BaseException:
            shutil.rmtree(directory, ignore_errors=True)
            raise


def check_xml(data, label):
    """Refuse the XML document ``data`` (bytes) if it has a document type declaration or is not
    well-formed (:class:`~suspension_preview.common.errors.ArchiveError` naming ``label``); else return it.

    Checked with expat before any other parser sees the document: a ``<!DOCTYPE`` stops the check
    where it starts, before an entity is declared, loaded or expanded.
    """
    parser = expat.ParserCreate()

    def refuse(*_):
        raise ArchiveError(f"{label}: has a document type declaration (<!DOCTYPE ...>); XML from an archive "
                           f"may not declare entities or a DTD")

    parser.StartDoctypeDeclHandler = refuse
    parser.EntityDeclHandler = refuse
    parser.ExternalEntityRefHandler = refuse
    try:
        parser.Parse(data, True)
    except expat.ExpatError as exc:
        raise XmlError(f"{label}: not well-formed XML ({exc})", str(exc)) from None
    return data


class XmlError(ArchiveError):
    """XML that is not well-formed (``detail``: the parser's message)."""

    def __init__(self, message, detail):
        super().__init__(message)
        self.detail = detail


def member_name_problem(name):
    """Why ``name`` may not name a member inside its folder (module docstring), or None if it may."""
    if not name:
        return "is empty"
    if "\\" in name:
        return "has a backslash (zip member names use forward slashes)"
    if ":" in name:
        return "has a colon (a drive letter or a device)"
    if name.startswith("/"):
        return "is absolute"
    if any(ord(c) < 32 or ord(c) == 127 for c in name):
        return "has a control character"
    parts = name.rstrip("/").split("/")
    if any(p in (".", "..") for p in parts):
        return "has a '.' or '..' part (it would leave its folder)"
    if any(not p for p in parts):
        return "has an empty part ('//')"
    if any(len(p.encode("utf-8", "surrogateescape")) > MAX_NAME_PART_BYTES for p in parts):
        return f"has a part longer than {MAX_NAME_PART_BYTES} bytes"
    return None


def _checked(label, infos, archive_bytes):
    """File members (name -> ZipInfo) and folder names of ``infos`` (of an archive of ``archive_bytes``
    bytes), refused as the module docstring says."""
    if len(infos) > MAX_MEMBERS:
        raise ArchiveError(f"{label}: {len(infos)} members, more than {MAX_MEMBERS} (MAX_MEMBERS)")
    files, folders, seen, total = {}, [], set(), 0
    for info in infos:
        name = info.filename
        where = f"{label}: member {shown_name(name)!r}"
        problem = member_name_problem(name)
        if problem:
            raise ArchiveError(f"{where} {problem}")
        key = name.rstrip("/")
        if key in seen:
            raise ArchiveError(f"{where} is in the archive twice")
        seen.add(key)
        mode = stat.S_IFMT(info.external_attr >> 16)
        if mode == stat.S_IFLNK:
            raise ArchiveError(f"{where} is a symbolic link (links are not unpacked)")
        if info.create_system == _UNIX and mode not in _ALLOWED_MODES:
            raise ArchiveError(f"{where} is a special file (mode {oct(mode)}), not a file or a folder")
        if info.flag_bits & 0x1:
            raise ArchiveError(f"{where} is encrypted")
        if info.is_dir():
            folders.append(key)
            continue
        if info.compress_size > archive_bytes:
            raise ArchiveError(f"{where} declares {info.compress_size} bytes compressed, more than the whole "
                               f"archive's {archive_bytes}")
        if info.file_size > MAX_MEMBER_BYTES:
            raise ArchiveError(f"{where} declares {_mib(info.file_size)} uncompressed, more than "
                               f"{_mib(MAX_MEMBER_BYTES)} (MAX_MEMBER_BYTES)")
        if info.file_size > RATIO_FROM_BYTES and info.file_size > MAX_RATIO * info.compress_size:
            raise ArchiveError(f"{where} declares more than {MAX_RATIO} times its compressed size of "
                               f"{info.compress_size} bytes (MAX_RATIO; a zip bomb?)")
        total += info.file_size
        if total > MAX_TOTAL_BYTES:
            raise ArchiveError(f"{where}: the archive declares more than {_mib(MAX_TOTAL_BYTES)} uncompressed "
                               f"(MAX_TOTAL_BYTES)")
        files[name] = info
    for name in list(files) + folders:  # a file may not be another member's folder
        parts = name.split("/")
        for i in range(1, len(parts)):
            if "/".join(parts[:i]) in files:
                raise ArchiveError(f"{label}: member {shown_name(name)!r} lies in {'/'.join(parts[:i])!r}, "
                                   f"which is a file member")
    return files, folders


def _inside(label, name, root, directory):
    """The path of member ``name`` in ``directory`` (real path ``root``), refused unless it stays inside."""
    target = directory.joinpath(*name.rstrip("/").split("/"))
    real = os.path.realpath(target)
    if os.path.commonpath([root, real]) != root or real == root:
        raise ArchiveError(f"{label}: member {shown_name(name)!r} would be written outside its folder")
    return target
