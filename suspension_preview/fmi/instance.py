"""One FMU instance under fmpy (:class:`FmuInstance`), and the FMU files unpacked once per process.

An instance loads its FMU from the folder :func:`unpack` made of it (:class:`Unpacked`: the
archive read by :mod:`.archive`, the model description read and the binary checked), shared by
the instances made from the same file; :func:`discard` removes a folder whose FMU file is about
to be removed. The FMU's log is captured in the instance's ``messages``.
"""

import atexit
import os
import shutil
import sys
import threading
from ctypes import c_void_p

import fmpy
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                       fmi2CallbackLoggerTYPE)

from ..common.errors import CosimError, FmuLoadError, shown_name
from . import archive, exit_guard

STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")


class FmuInstance:
    """One FMU instance: value references by name, FMU log captured in ``messages``."""

    def __init__(self, path, name, logging_on=True):
        exit_guard.install()
        self.name = name
        self.path = str(path)
        self._unpacked = unpack(self.path)
        self.md, self.unzip_dir = self._unpacked.model_description, self._unpacked.directory
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.messages = []
        self._callbacks = fmi2CallbackFunctions()  # referenced for as long as the instance lives
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        self._freed = True  # until instantiated
        try:
            self.slave = _load(self._unpacked, name)
        except BaseException:
            self._unpacked.release()
            raise
        try:
            self.slave.instantiate(callbacks=self._callbacks, loggingOn=logging_on)
        except Exception as exc:  # fmpy raises a bare Exception here
            self._unpacked.release()
            raise CosimError(f"{name}: fmi2Instantiate failed: {exc}{self.log_text()}", instance=name,
                             phase="fmi2Instantiate", log=self.log_lines()) from None
        self._freed = False

    def _log(self, env: c_void_p, instance, status, category, message):
        label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
        self.messages.append((label, (category or b"").decode(), message.decode(errors="replace")))

    def log_lines(self, since=0):
        """The FMU's own non-OK messages (from index ``since``): a list of (instance, status, message)."""
        return [(self.name, s, m) for s, _, m in self.messages[since:] if s != "OK"]

    def log_text(self, since=0):
        """The FMU's own non-OK messages (from index ``since``), as an indented block."""
        return format_log(self.log_lines(since))

    def vr(self, name):
        try:
            return self.variables[name].valueReference
        except KeyError:
            raise CosimError(f"{self.name} has no variable {name!r}", instance=self.name) from None

    def set(self, values):
        """Set variables by name; the type follows the model description (an Enumeration is an Integer)."""
        by_type = {}
        for name, value in values.items():
            variable = self.variables.get(name)
            if variable is None:
                raise CosimError(f"{self.name} has no variable {name!r}", instance=self.name)
            kind = "Integer" if variable.type == "Enumeration" else variable.type
            vrs, vals = by_type.setdefault(kind, ([], []))
            vrs.append(variable.valueReference)
            vals.append(value)
        for kind, (vrs, vals) in by_type.items():
            getattr(self.slave, f"set{kind}")(vrs, vals)

    def free(self):
        if not self._freed:
            self._freed = True
            try:
                self.slave.freeInstance()
            finally:
                self._unpacked.release()


class Unpacked:
    """An FMU file unpacked into a folder of this process, with its model description, shared by
    the instances made from it. The folder is removed when the file has changed and no instance
    uses it any more, or at the process's exit.

    The archive is read by :mod:`.archive` (an :class:`~..errors.ArchiveError` before anything is
    written for a member that would leave the folder, a link, sizes over the limits, a
    ``modelDescription.xml`` with a DTD); a model description that fmpy cannot read, or no
    loadable binary for this platform (its header checked, then the library loaded and its FMI
    functions looked up, as an instance will), is an :class:`~..errors.FmuLoadError`. ``label``
    names the FMU in messages (default: its path). The folder is removed if any of this fails.
    """

    def __init__(self, path, identity, label=None):
        self.identity, self.users, self.pid = identity, 0, os.getpid()
        self.label = label = label or shown_name(path, 120)
        self.directory = str(archive.extract(path, label, prefix="suspension_preview_fmu_"))
        try:
            self.model_description = _model_description(self.directory, label)
            check_binary(self.directory, self.model_description, label)
            _load(self, None)
        except BaseException:
            self.remove()
            raise
        self.stale = False

    def release(self):
        with _UNPACKING:
            self.users -= 1
            if self.stale and self.users == 0:
                self.remove()

    def remove(self):
        shutil.rmtree(self.directory, ignore_errors=True)


#: FMU path -> its :class:`Unpacked` files, in this process. Unpacking a pythonfmu FMU (66 files)
#: and reading its model description take about 30 ms, a co-simulation of a few seconds makes
#: three instances, and a pythonfmu binary, once loaded, stays loaded: one folder per FMU file keeps
#: both the time and the process's mapped copies of the binary from growing with every run.
_UNPACKED = {}
_UNPACKING = threading.Lock()


def _load(unpacked, name):
    """fmpy's ``FMU2Slave`` of the :class:`Unpacked` FMU for the instance ``name`` (the binary loaded,
    its functions looked up, not instantiated); :class:`~..errors.FmuLoadError` naming the FMU if that fails."""
    md, cwd = unpacked.model_description, os.getcwd()
    try:
        return FMU2Slave(guid=md.guid, unzipDirectory=unpacked.directory,
                         modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    except Exception as exc:  # fmpy raises a bare Exception when the binary does not load
        why = " ".join(str(exc).replace(unpacked.directory + os.sep, "").split())  # paths inside the FMU
        raise FmuLoadError(f"{f'{name}: ' if name else ''}{unpacked.label}: its binary cannot be loaded: {why}",
                           instance=name, phase="load") from None
    finally:
        os.chdir(cwd)  # fmpy changes into the binary's folder, and stays there if the loading fails


def _model_description(directory, label):
    """fmpy's model description of the FMU unpacked in ``directory``, its XML checked first."""
    xml = os.path.join(directory, "modelDescription.xml")
    if not os.path.isfile(xml):
        raise FmuLoadError(f"{label}: no modelDescription.xml in the archive (not an FMU)")
    with open(xml, "rb") as f:
        archive.check_xml(f.read(), f"{label}: modelDescription.xml")
    try:
        md = fmpy.read_model_description(directory)
    except Exception as exc:  # fmpy and lxml raise plain exceptions of several kinds
        why = shown_name(" ".join(str(exc).split()), 160)
        raise FmuLoadError(f"{label}: modelDescription.xml cannot be read: {why}") from None
    if md.coSimulation is None:
        raise FmuLoadError(f"{label}: not a co-simulation FMU (its model description has no CoSimulation)")
    return md


#: ELF header fields (offset, size) that a binary must share with this Python to load: the class (1: 32-bit,
#: 2: 64-bit), the byte order (1: little-endian, 2: big-endian) and the machine (62: x86-64, 183: AArch64).
_ELF_FIELDS = {"class": (4, 1), "byte order": (5, 1), "machine": (18, 2)}
_ET_DYN = 3


def check_binary(directory, md, label):
    """Refuse (:class:`~..errors.FmuLoadError`, naming the FMU and the binary) an FMU unpacked in
    ``directory`` whose co-simulation binary for this platform is missing or, on Linux, is not an ELF
    shared object of this machine's class, byte order and architecture (read from its header, not loaded)."""
    member = f"binaries/{fmpy.platform}/{md.coSimulation.modelIdentifier}{fmpy.sharedLibraryExtension}"
    binary = os.path.join(directory, *member.split("/"))
    if not os.path.isfile(binary):
        raise FmuLoadError(f"{label}: no binary for this platform ({member})")
    if not sys.platform.startswith("linux"):
        return
    with open(binary, "rb") as f:
        header = f.read(20)
    with open(sys.executable, "rb") as f:
        host = f.read(20)
    if header[:4] != b"\x7fELF" or len(header) < 20:
        raise FmuLoadError(f"{label}: {member} is not a shared library (not an ELF file)")
    order = "little" if header[5] == 1 else "big"
    if int.from_bytes(header[16:18], order) != _ET_DYN:
        raise FmuLoadError(f"{label}: {member} is an ELF file but not a shared object (ELF type "
                           f"{int.from_bytes(header[16:18], order)}, a shared object is {_ET_DYN})")
    for what, (offset, size) in _ELF_FIELDS.items():
        theirs, ours = (int.from_bytes(h[offset:offset + size], order) for h in (header, host))
        if host[:4] == b"\x7fELF" and theirs != ours:
            raise FmuLoadError(f"{label}: {member} is built for another machine (its ELF {what} is {theirs}, "
                               f"this machine's {ours})")


def _file_identity(path):
    st = os.stat(path)
    return st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns


def unpack(path, label=None):
    """The :class:`Unpacked` files of the FMU at ``path`` (unpacked now if this process has not
    yet unpacked this file as it is now), with one more user; :meth:`Unpacked.release` when done.
    ``label`` names the FMU in the messages of a refused FMU (default: its path)."""
    key, identity = os.path.realpath(path), _file_identity(path)
    with _UNPACKING:
        entry = _UNPACKED.get(key)
        if entry is None or entry.identity != identity or entry.pid != os.getpid():
            if entry is not None and entry.pid == os.getpid():  # the file changed: a new folder
                entry.stale = True
                if entry.users == 0:
                    entry.remove()
            entry = _UNPACKED[key] = Unpacked(path, identity, label)  # (a forked child unpacks its own)
        entry.users += 1
        return entry


def discard(path):
    """Remove the folder unpacked from the FMU at ``path`` as soon as no instance uses it (for an FMU
    file that is itself about to be removed)."""
    key = os.path.realpath(path)
    with _UNPACKING:
        entry = _UNPACKED.get(key)
        if entry is not None and entry.pid == os.getpid():
            entry.stale = True
            if entry.users == 0:
                entry.remove()
                del _UNPACKED[key]


@atexit.register
def _remove_unpacked():
    for entry in _UNPACKED.values():
        if entry.pid == os.getpid():
            entry.remove()


def format_log(lines):
    """FMU log lines (instance, status, message) as an indented block, one line each."""
    return "".join(f"\n  [{status}] {message}" for _, status, message in lines)
