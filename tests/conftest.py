import numpy  # noqa: F401  (numpy and scipy.linalg each load a BLAS: load both before limiting them)
import pytest
import scipy.linalg  # noqa: F401
from threadpoolctl import threadpool_limits

from suspension_preview.core.scenario import Scenario

# The plain functions live in helpers.py; these names stay importable from conftest as well.
from helpers import assert_metrics_agree, signal_in_exchange, with_steps, without_lookahead  # noqa: F401


#: The most pytest-xdist workers ``-n auto`` starts: each builds the session's FMUs and holds its own caches.
MAX_WORKERS = 4


def pytest_xdist_auto_num_workers(config):
    """``-n auto`` (pyproject.toml's addopts): one worker per core this process may run on, at most
    :data:`MAX_WORKERS`."""
    import os

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(cores, MAX_WORKERS))


@pytest.fixture(autouse=True, scope="session")
def one_blas_thread():
    """BLAS on one thread for the whole session.

    The matrices here are small (n <= ~200): BLAS threads gain nothing on them, and the threads
    of two BLAS libraries on a two-core machine oversubscribe it (test_design took 29 s with the
    default threads, 7 s with one).
    """
    with threadpool_limits(limits=1, user_api="blas"):
        yield


@pytest.fixture(autouse=True, scope="session")
def private_cache(tmp_path_factory):
    """XDG_CACHE_HOME in a temporary folder for the whole session (child processes inherit it): FMUs a
    command builds into its default folder stay out of the user's home. The master's and the simulator's
    compiled step loops and the draws' transform are compiled into it first, so that no command's output
    depends on which test ran first."""
    import os

    from suspension_preview.core import noise
    from suspension_preview.simulation import structured_loop
    from suspension_preview.fmi import stepper

    before = os.environ.get("XDG_CACHE_HOME")
    os.environ["XDG_CACHE_HOME"] = str(tmp_path_factory.mktemp("cache"))
    stepper.library()  # the master's compiled step loop, there before any test: its first use says nothing
    structured_loop.library()  # and the simulator's
    noise.compiled_normals()  # and the draws' (built without a word)
    yield
    if before is None:
        del os.environ["XDG_CACHE_HOME"]
    else:
        os.environ["XDG_CACHE_HOME"] = before


@pytest.fixture
def paper():
    """The paper's random-road scenario (lambda = 0.05 s, Tp = 0.3 s)."""
    return Scenario()


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """The three FMUs, built once per test session (and validated by the build)."""
    from suspension_preview.fmi import exit_guard
    from suspension_preview.fmi.build import build_all

    exit_guard.install()
    out = tmp_path_factory.mktemp("fmu")
    build_all(out)
    return out


@pytest.fixture(scope="session")
def native_dir(tmp_path_factory):
    """The three native FMUs, built once per session and validated by fmpy in the build."""
    from suspension_preview.fmi import native

    out = tmp_path_factory.mktemp("fmu_native")
    native.build_all_native(out)
    return out


@pytest.fixture(scope="session")
def unzipped(native_dir, tmp_path_factory):
    """FMU name -> (folder of the extracted native FMU, model description)."""
    import zipfile

    from fmpy import read_model_description

    from suspension_preview.fmi import native

    out = {}
    for name, path in native.native_paths(native_dir).items():
        folder = tmp_path_factory.mktemp(f"unzipped_{name}")
        with zipfile.ZipFile(path) as z:
            z.extractall(folder)
        out[name] = (folder, read_model_description(str(path)))
    return out


@pytest.fixture(scope="session")
def host(tmp_path_factory):
    """The C host (tests/native_host/host.c) for Linux (gcc)."""
    from helpers import compile_host

    return compile_host("gcc", tmp_path_factory.mktemp("host") / "host", ("-ldl",))


@pytest.fixture(scope="module")
def ecos(tmp_path_factory):
    """The ecos and proxyfmu programs of the ecospy wheel, made executable, and the environment they need."""
    import os
    import shutil
    import stat
    import sys
    import sysconfig
    from importlib.util import find_spec
    from pathlib import Path

    if find_spec("ecospy") is None:
        pytest.skip("ecospy is not installed")
    binaries = Path(find_spec("ecospy").origin).parent / "binaries"
    folder = tmp_path_factory.mktemp("ecos")
    for program in ("ecos", "proxyfmu"):  # the wheel ships them without the executable bit
        shutil.copy(binaries / program, folder / program)
        (folder / program).chmod((folder / program).stat().st_mode | stat.S_IXUSR)
    libpython = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")
    tbb = Path(sys.prefix) / "lib"  # libtbb.so.12, from the tbb wheel
    env = {**os.environ, "LD_PRELOAD": str(libpython),
           "LD_LIBRARY_PATH": os.pathsep.join(filter(None, [str(tbb), os.environ.get("LD_LIBRARY_PATH")])),
           "PYTHONPATH": sysconfig.get_paths()["purelib"]}  # numpy and scipy for the FMUs' Python
    return folder / "ecos", env
