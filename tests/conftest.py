import numpy  # noqa: F401  (numpy and scipy.linalg each load a BLAS: load both before limiting them)
import pytest
import scipy.linalg  # noqa: F401
from threadpoolctl import threadpool_limits

from suspension_preview.scenario import Scenario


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
    command builds into its default folder stay out of the user's home."""
    import os

    before = os.environ.get("XDG_CACHE_HOME")
    os.environ["XDG_CACHE_HOME"] = str(tmp_path_factory.mktemp("cache"))
    yield
    if before is None:
        del os.environ["XDG_CACHE_HOME"]
    else:
        os.environ["XDG_CACHE_HOME"] = before


@pytest.fixture
def paper():
    """The paper's random-road scenario (lambda = 0.05 s, Tp = 0.3 s)."""
    return Scenario()


def _leaves(d, prefix=""):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _leaves(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


def assert_metrics_agree(streamed, batch, rel, where=""):
    """Two nested dicts of metrics hold the same keys, floats within ``rel`` relative, the rest equal."""
    streamed, batch = dict(_leaves(streamed)), dict(_leaves(batch))
    assert streamed.keys() == batch.keys()
    for key, value in batch.items():
        if isinstance(value, float):
            assert streamed[key] == pytest.approx(value, rel=rel), f"{where}{key}"
        else:
            assert streamed[key] == value, f"{where}{key}"


def with_steps(scenario, delay_steps, preview_steps):
    """The scenario with the design's delay and preview given in samples."""
    ts = scenario.controller.sample_time
    return scenario.replace({"controller.delay": delay_steps * ts, "controller.preview": preview_steps * ts})


def without_lookahead(scenario, delay_steps):
    """The scenario's controller without a look-ahead sensor (preview 0), its delay in samples."""
    return with_steps(scenario, delay_steps, 0).replace({"controller.lookahead": False})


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


def signal_in_exchange(monkeypatch, signum, at):
    """Send ``signum`` to this process from inside the master's exchange of step ``at`` (FMU code under way)."""
    import os

    import suspension_preview.fmi.master as master

    real, calls = master.Master._exchange, []

    def exchange(self):
        calls.append(None)
        if len(calls) == at + 1:  # call 0 is the initial exchange, call k that of step k
            os.kill(os.getpid(), signum)
        return real(self)

    monkeypatch.setattr(master.Master, "_exchange", exchange)
