import pytest

from suspension_preview.scenario import Scenario


@pytest.fixture
def paper():
    """The paper's random-road scenario (lambda = 0.05 s, Tp = 0.3 s)."""
    return Scenario()


def with_steps(scenario, delay_steps, preview_steps):
    """The scenario with the design's delay and preview given in samples."""
    ts = scenario.controller.sample_time
    return scenario.replace({"controller.delay": delay_steps * ts, "controller.preview": preview_steps * ts})


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """The three FMUs, built once per test session (and validated by the build)."""
    from suspension_preview.fmi import exit_guard
    from suspension_preview.fmi.build import build_all

    exit_guard.install()
    out = tmp_path_factory.mktemp("fmu")
    build_all(out)
    return out
