"""The native family: the same three FMUs in portable C (``native/``), built here.

Per FMU, the generated files (``fmu_config.h``, ``fmu_variables.c``, ``modelDescription.xml`` and
``sources/CMakeLists.txt``: :mod:`.native_tables`) beside the C sources of ``native/src`` and
``native/fmi``, in ``sources/``; ``binaries/linux64`` (gcc) and, when ``x86_64-w64-mingw32-gcc`` is
installed (or required), ``binaries/win64``; the FMUs kept in the cache folder (:func:`default_dir`)
and rebuilt when their sources or tables change (:func:`ensure_native_built`).
"""

import hashlib
import os
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from ..common.clib import (PORTABLE_CFLAGS, STRICT_CFLAGS, announced, cache_dir,  # noqa: F401 (the flags, here too)
                           native_dir)
from ..common.errors import FmuBuildError
from .build import build_lock
from .interfaces import INTERFACES
from .native_tables import cmake_lists, config_header, model_description, variables_source


def _native_dir():
    """The C sources (:func:`.clib.native_dir`), or FmuBuildError where they are missing."""
    found = native_dir()
    if found is None:
        raise FmuBuildError(f"the native C sources (native/src, native/fmi) are not next to "
                            f"{Path(__file__).resolve().parents[1]}")
    return found


NATIVE_DIR = _native_dir()
CORE_DIR = NATIVE_DIR / "src"
FRAMEWORK_DIR = NATIVE_DIR / "fmi"
FRAMEWORK_FILES = ("fmu_framework.h", "fmu_models.h", "fmu_framework.c", "fmu_rules.c", "fmu_text.c", "fmu_uri.c")
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")

#: The flags every native binary is built with: the strict ones, and only the fmi2 functions exported.
CFLAGS = (*STRICT_CFLAGS, "-fvisibility=hidden")
#: Platform folder -> (compiler, extra flags, library suffix).
PLATFORMS = {
    "linux64": ("gcc", ("-fPIC",), ".so"),
    "win64": ("x86_64-w64-mingw32-gcc", ("-static-libgcc",), ".dll"),
}

MODELS = {"controller": "model_controller.c", "plant": "model_plant.c", "road": "model_road.c"}


def default_dir():
    """Where the native FMUs are built and kept unless a folder is given: ``fmu-native`` in the cache folder
    (:func:`~.build.cache_dir`)."""
    return cache_dir() / "fmu-native"


def source_files(fmu):
    """The file names in ``sources/`` of the native FMU ``fmu`` (the .c files first, as listed, then the .h
    files and ``CMakeLists.txt``)."""
    core = sorted(p.name for p in CORE_DIR.glob("*.[ch]"))
    names = core + list(FRAMEWORK_FILES) + [MODELS[fmu], "fmu_variables.c", "fmu_config.h"] + list(FMI_HEADERS)
    return (sorted(n for n in names if n.endswith(".c")) + sorted(n for n in names if n.endswith(".h"))
            + ["CMakeLists.txt"])


# --- building ---------------------------------------------------------------------------------------

def sources_digest():
    """SHA-256 over the C sources and the tables they are generated from: a change means rebuild."""
    digest = hashlib.sha256()
    for path in sorted(CORE_DIR.glob("*.[ch]")) + sorted(FRAMEWORK_DIR.rglob("*.[ch]")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    for fmu in MODELS:
        digest.update(config_header(fmu).encode())
        digest.update(variables_source(fmu, "").encode())
    digest.update(cmake_lists("{model}").encode())
    digest.update(" ".join(CFLAGS).encode())
    return digest.hexdigest()


def guid_of(fmu, digest):
    """A GUID that changes whenever the FMU's sources or tables do."""
    return "{" + str(uuid.UUID(hashlib.sha256(f"{fmu}:{digest}".encode()).hexdigest()[:32])) + "}"


def write_sources(fmu, folder, guid):
    """Write every .c/.h of the native FMU ``fmu`` into ``folder`` (its ``sources/``)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for path in CORE_DIR.glob("*.[ch]"):
        shutil.copy2(path, folder / path.name)
    for name in FRAMEWORK_FILES + (MODELS[fmu],):
        shutil.copy2(FRAMEWORK_DIR / name, folder / name)
    for name in FMI_HEADERS:
        shutil.copy2(FRAMEWORK_DIR / "fmi2" / name, folder / name)
    (folder / "fmu_config.h").write_text(config_header(fmu))
    (folder / "CMakeLists.txt").write_text(cmake_lists(INTERFACES[fmu].model_name))
    (folder / "fmu_variables.c").write_text(variables_source(fmu, guid))


def compiler_available(platform):
    """Whether the compiler of ``platform`` ("linux64", "win64") is on PATH."""
    return shutil.which(PLATFORMS[platform][0]) is not None


def compile_binary(sources, platform, out_path):
    """Compile the .c files in ``sources`` into the shared library ``out_path`` for ``platform``."""
    compiler, extra, _ = PLATFORMS[platform]
    files = sorted(str(p) for p in Path(sources).glob("*.c"))
    cmd = [compiler, *CFLAGS, *extra, "-shared", "-I", str(sources), *files, "-o", str(out_path), "-lm"]
    try:
        result = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as exc:
        raise FmuBuildError(f"cannot run {compiler} for {platform}: {exc}") from None
    if result.returncode != 0:
        raise FmuBuildError(f"compiling for {platform} failed:\n{' '.join(cmd)}\n{result.stderr}")


def build_native(fmu, out_dir, platforms=None):
    """Build the native FMU ``fmu`` into ``out_dir``; return its path.

    ``platforms``: the binaries to build (default: linux64, and win64 when its compiler is
    installed). The FMU holds ``modelDescription.xml``, ``sources/``, ``binaries/<platform>/``
    and an empty ``resources/``.
    """
    if platforms is None:
        platforms = [p for p in PLATFORMS if p == "linux64" or compiler_available(p)]
    digest = sources_digest()
    guid = guid_of(fmu, digest)
    identifier = INTERFACES[fmu].model_name
    out = Path(out_dir) / f"{identifier}.fmu"
    with tempfile.TemporaryDirectory(prefix="suspension_preview_native_") as tmp:
        tmp = Path(tmp)
        write_sources(fmu, tmp / "sources", guid)
        for platform in platforms:
            folder = tmp / "binaries" / platform
            folder.mkdir(parents=True)
            compile_binary(tmp / "sources", platform, folder / (identifier + PLATFORMS[platform][2]))
        (tmp / "modelDescription.xml").write_bytes(model_description(fmu, guid, source_files(fmu)))
        part = out.with_suffix(".part")
        with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
            z.write(tmp / "modelDescription.xml", "modelDescription.xml")
            z.writestr("resources/", b"")
            for path in sorted(tmp.rglob("*")):
                relative = path.relative_to(tmp).as_posix()
                if path.is_file() and relative != "modelDescription.xml":
                    z.write(path, relative)
        os.replace(part, out)
    return out


def build_all_native(out_dir=None, platforms=None):
    """Build and validate (fmpy) the three native FMUs into ``out_dir`` (default :func:`default_dir`); returns
    name -> path."""
    from fmpy.validation import validate_fmu

    out_dir = default_dir() if out_dir is None else Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {}
    with ThreadPoolExecutor(max_workers=min(3, os.cpu_count() or 1)) as pool:  # each build waits on its compiler
        built = dict(zip(MODELS, pool.map(lambda fmu: build_native(fmu, out_dir, platforms), MODELS)))
    for fmu, path in built.items():
        problems = [str(p) for p in validate_fmu(str(path))]
        if problems:
            raise FmuBuildError(f"{path.name} fails validation: " + "; ".join(problems))
        paths[fmu] = path
    (out_dir / "sources.sha256").write_text(sources_digest() + "\n")
    return paths


def native_paths(out_dir=None):
    """FMU name -> path of its native .fmu in ``out_dir`` (default :func:`default_dir`)."""
    out_dir = default_dir() if out_dir is None else out_dir
    return {fmu: Path(out_dir) / f"{INTERFACES[fmu].model_name}.fmu" for fmu in MODELS}


def ensure_native_built(out_dir=None, progress=False):
    """Build the native FMUs into ``out_dir`` (default :func:`default_dir`) unless they are there and their
    sources have not changed; ``progress`` says so on stderr when it builds (about 20 s, each platform's
    compiler on three files). Concurrent callers wait for one another's build (a lock on ``build.lock`` in
    ``out_dir``, as for the pythonfmu FMUs), so one of them builds."""
    out_dir = default_dir() if out_dir is None else Path(out_dir)
    paths = native_paths(out_dir)
    if _is_current(out_dir, paths):
        return paths
    out_dir.mkdir(parents=True, exist_ok=True)
    with build_lock(out_dir):
        if _is_current(out_dir, paths):  # another process built them while we waited
            return paths
        with announced("the native FMUs", out_dir, "about 20 s", progress):
            return build_all_native(out_dir)


def _is_current(out_dir, paths):
    stamp = out_dir / "sources.sha256"
    return (all(p.is_file() for p in paths.values()) and stamp.is_file()
            and stamp.read_text().strip() == sources_digest())
