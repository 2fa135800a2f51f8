"""Work around pythonfmu 0.7.0's exit-time heap corruption in a Python host (Linux).

pythonfmu's binary is never unloaded (it has STB_GNU_UNIQUE symbols). At process exit its C++
static destructor frees a global ``shared_ptr<PyState>``, then its ELF destructor calls
``finalizePythonInterpreter()``, which assigns to the destroyed pointer: a use-after-free that
aborts the host *after* all work is done ("corrupted double-linked list", exit code 134) in
about half of the runs. Calling the exported ``finalizePythonInterpreter()`` ourselves from an
``atexit`` handler, before the static destructors run, empties the pointer and makes both
later destructions harmless. In a Python host the interpreter is not owned by the FMU, so
this is safe; a later instantiation would simply recreate the state.

The FMUs install the guard themselves when they are loaded by a Python host
(:func:`install_in_python_host`), so a plain fmpy script needs nothing of ours. In a host that is
not Python, pythonfmu owns the interpreter and finalizes it itself; there the guard stays off.
"""

import atexit
import ctypes
import os
import sys

_installed = False


def _loaded_pythonfmu_libraries():
    """Paths of mapped FMU binaries that export ``finalizePythonInterpreter``."""
    paths = set()
    try:
        with open("/proc/self/maps") as maps:
            for line in maps:
                parts = line.split(maxsplit=5)
                path = parts[5].rstrip().removesuffix(" (deleted)") if len(parts) == 6 else ""
                if path.endswith(".so") and "/binaries/" in path:
                    paths.add(path)
    except OSError:  # not Linux: nothing to do
        return []
    found = []
    for path in sorted(paths):
        try:  # RTLD_NOLOAD: a handle only if already loaded
            lib = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
        except OSError:
            continue
        if hasattr(lib, "finalizePythonInterpreter"):
            found.append(lib)
    return found


def _finalize_all():
    for lib in _loaded_pythonfmu_libraries():
        lib.finalizePythonInterpreter()


def install():
    """Register the exit handler once per process (call before loading any pythonfmu FMU)."""
    global _installed
    if not _installed:
        atexit.register(_finalize_all)
        _installed = True


def install_in_python_host():
    """:func:`install`, if the process is a Python program rather than a host embedding Python.

    An interpreter that pythonfmu started inside a C host has no command line (``sys.orig_argv``
    is empty); one that runs a Python program always has one.
    """
    if sys.orig_argv:
        install()
