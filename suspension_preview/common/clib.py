"""C helpers compiled on first use: the project's C flags, the per-user cache, and a C file compiled and loaded.

:func:`compiled` compiles a C file with gcc into the per-user cache (:func:`cache_dir`), under a name that changes
with its source, its flags and the machine (:func:`library_path`), and loads one of its functions with ctypes.
Where it cannot (no gcc, a failed compilation, no writable cache) it says why in one line on stderr, once per
process, and returns None: the caller then does the same work in Python (the master's compiled loop,
``fmi/stepper.c``; the batched simulator's, ``simulation/structured_loop.c``). The native FMUs' builds
(``fmi/native.py``) take their flags and cache folder from here too.
"""

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from pathlib import Path

COMPILER = "gcc"
#: The flags that fix the numbers: ISO C99 and no fused multiply-add, so every platform rounds alike
#: (the generated sources/CMakeLists.txt passes the same, :data:`~..fmi.native_tables.CMAKE_LISTS`).
PORTABLE_CFLAGS = ("-std=c99", "-ffp-contract=off")
#: The project's C flags: the portable ones, optimized, warnings as errors. Every build of the C sources
#: uses them (the FMUs, the core's shim ``native/shim``, the compiled stepper, the tests' sanitized and
#: cross builds).
STRICT_CFLAGS = (*PORTABLE_CFLAGS, "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror")


def cache_dir():
    """The per-user cache folder of the package: ``$XDG_CACHE_HOME/suspension-preview``, or
    ``~/.cache/suspension-preview`` when XDG_CACHE_HOME is unset or not an absolute path."""
    base = os.environ.get("XDG_CACHE_HOME", "")
    return (Path(base) if os.path.isabs(base) else Path.home() / ".cache") / "suspension-preview"


@contextmanager
def announced(what, out_dir, expected, progress=True):
    """Say on stderr that ``what`` is being built into ``out_dir`` (taking about ``expected``), then how long it took.

    Only around a build that happens, and only when ``progress``: a command whose FMUs are up to
    date prints nothing.
    """
    if not progress:
        yield
        return
    print(f"building {what} into {out_dir} ({expected})", file=sys.stderr, flush=True)
    started = time.perf_counter()
    yield
    print(f"built {what} in {time.perf_counter() - started:.1f} s", file=sys.stderr, flush=True)


def native_dir():
    """The native family's C sources: ``native/`` of a checkout, or the copy installed as
    ``suspension_preview/native``; None where neither is there (the copy of the package an FMU bundles)."""
    package = Path(__file__).resolve().parents[1]
    for candidate in (package / "native", package.parent / "native"):
        if (candidate / "src").is_dir() and (candidate / "fmi").is_dir():
            return candidate
    return None


def library_path(source, flags):
    """Where the compiled ``source`` of ``flags`` and this machine is kept:
    ``<cache>/<stem>/<stem>-<digest>.so``."""
    digest = hashlib.sha256(source.read_bytes())
    digest.update(" ".join((COMPILER, *flags, platform.machine(), sys.platform)).encode())
    return cache_dir() / source.stem / f"{source.stem}-{digest.hexdigest()[:16]}.so"


_LOADED = {}  # path -> the loaded function, or why it is unavailable (an _Unavailable)
_LOADING = threading.Lock()


def compiled(source, flags, symbol, signature, what, otherwise, progress=False):
    """The function ``symbol`` of the C file ``source`` compiled with ``flags`` into the per-user cache
    (:func:`library_path`; compiled first if missing, ``progress`` announces that on stderr as ``what``),
    typed by ``signature`` ((argtypes, restype)); or None where it is unavailable: the reason is then
    printed on stderr in one line, with ``otherwise`` (what is done instead), once per process."""
    with _LOADING:
        try:
            path = library_path(source, flags)
        except (OSError, RuntimeError) as exc:  # the source unreadable; no home folder for the cache
            path = ("no file", source)
            _LOADED.setdefault(path, _Unavailable(f"no file for it: {getattr(exc, 'strerror', None) or exc}"))
        if path not in _LOADED:
            try:
                _LOADED[path] = _load(path, progress, source, flags, symbol, signature, what)
            except OSError as exc:
                _LOADED[path] = _Unavailable(f"{path}: {exc.strerror or exc}")
            except _Unavailable as exc:
                _LOADED[path] = exc
        found = _LOADED[path]
        if isinstance(found, _Unavailable):
            if not found.said:
                found.said = True
                print(f"suspension-preview: {what} is unavailable ({found}); {otherwise}", file=sys.stderr,
                      flush=True)
            return None
        return found


class _Unavailable(Exception):
    said = False


def _load(path, progress, source, flags, symbol, signature, what):
    """``symbol`` of the library at ``path``, compiled first if missing; a cached file that does not load
    (truncated, damaged) is compiled again, once."""
    for attempt in range(2):
        if not path.is_file():
            _compile(path, progress, source, flags, what)
        try:
            function = getattr(ctypes.CDLL(str(path)), symbol)
            break
        except (OSError, AttributeError) as exc:
            if attempt:
                raise _Unavailable(f"cannot load {path}: {exc}") from None
            path.unlink()
    function.argtypes, function.restype = signature
    return function


def _compile(path, progress, source, flags, what):
    """Compile ``source`` into ``path`` (written beside it, then renamed: concurrent first uses are safe)."""
    if shutil.which(COMPILER) is None:
        raise _Unavailable(f"{COMPILER} is not on PATH")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, part = tempfile.mkstemp(prefix=path.stem, suffix=".part", dir=path.parent)
        os.close(fd)
    except OSError as exc:
        raise _Unavailable(f"cannot write into {path.parent}: {exc.strerror or exc}") from None
    try:
        with announced(what, path.parent, "about 1 s", progress):
            result = subprocess.run([COMPILER, *flags, str(source), "-o", part], capture_output=True, text=True)
            if result.returncode != 0:
                first = (result.stderr.strip().splitlines() or ["no message"])[0]
                raise _Unavailable(f"{COMPILER} failed on {source.name}: {first}")
        os.replace(part, path)
    except OSError as exc:
        raise _Unavailable(f"cannot compile {source.name}: {exc.strerror or exc}") from None
    finally:
        if os.path.exists(part):
            os.unlink(part)
