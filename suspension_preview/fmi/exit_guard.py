"""Work around pythonfmu 0.7.0's exit-time heap corruption (Linux), in a Python host and in a C host.

pythonfmu's binary is never unloaded (it has STB_GNU_UNIQUE symbols). At process exit its C++
static destructor frees a global ``shared_ptr<PyState>``, then its ELF destructor calls
``finalizePythonInterpreter()``, which assigns to the destroyed pointer: a use-after-free that
aborts the host *after* all work is done ("corrupted double-linked list", exit code 134) in
about half of the runs. Calling the exported ``finalizePythonInterpreter()`` ourselves from an
``atexit`` handler, before the static destructors run, empties the pointer and makes both
later destructions harmless. In a Python host the interpreter is not owned by the FMU, so
this is safe; a later instantiation would simply recreate the state.

In a host that is not Python (a C or C++ program embedding Python through the FMU: ecos, the FMU
Compliance Checker, a test bench) the same double destruction corrupts the heap at ``exit()``, and
the abort comes later, in whichever library's destructor frees memory next (scipy's bundled
libgfortran: "free(): corrupted unsorted chunks" in ``_dl_fini``, exit code 134, after the FMU was
freed and unloaded and every result written). There Python's ``atexit`` runs only when the
interpreter is finalized, too late; :func:`install_in_c_host` registers each loaded binary's
``finalizePythonInterpreter`` with the C library's ``__cxa_atexit`` instead. The C library runs
those handlers in reverse order of registration, so this one, registered at instantiation, runs
before the binary's static destructor (registered when the binary was loaded): the interpreter is
finalized once, by its owner, and both later destructions find an empty pointer.

The FMUs install the guard for their host themselves (:func:`install_for_this_host`, at every
instantiation), so neither a plain fmpy script nor a C host needs anything of ours.
"""

import atexit
import ctypes
import os
import sys

_installed = False
_guarded = {}  # path -> CDLL handle of each binary whose finalizer the C library runs at exit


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


def install_in_c_host():
    """Have the C library's ``exit()`` call ``finalizePythonInterpreter`` of every loaded pythonfmu binary
    not registered yet, before that binary's static destructors run.

    The handle kept for each binary holds it mapped until exit (pythonfmu's binaries are never
    unloaded anyway: their worker thread and STB_GNU_UNIQUE symbols pin them).
    """
    fresh = [lib for lib in _loaded_pythonfmu_libraries() if lib._name not in _guarded]
    if not fresh:
        return
    register = ctypes.CDLL(None).__cxa_atexit
    register.argtypes = (ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p)
    register.restype = ctypes.c_int
    for lib in fresh:
        if register(ctypes.cast(lib.finalizePythonInterpreter, ctypes.c_void_p), None, None) == 0:
            _guarded[lib._name] = lib


def install_for_this_host():
    """:func:`install` in a Python program, :func:`install_in_c_host` in a host embedding Python.

    An interpreter that pythonfmu started inside a C host has no command line (``sys.orig_argv``
    is empty); one that runs a Python program always has one.
    """
    if sys.orig_argv:
        install()
    else:
        install_in_c_host()
