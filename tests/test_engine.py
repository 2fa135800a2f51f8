"""The cell engine: the same cells give the same rows on every executor (in-process, process pool, Dask local)."""

import pytest

from suspension_preview.common.errors import WorkerError
from suspension_preview.sweeps import engine
from suspension_preview.sweeps.cells import compute_task
from suspension_preview.sweeps.sweep_file import sweep_from_dict

import helpers


def _cells(mode):
    data = {"mode": mode, "base": {"simulation": {"duration": 0.5}},
            "axes": {"controller.delay": [0.0, 0.03, 0.05], "controller.preview": [0.0, 0.1]}}
    sweep = sweep_from_dict({**data, "seeds": 6} if mode == "montecarlo" else data)
    cells = sweep.cells()
    return sweep, [cells[:2], cells[2:5], cells[5:]]


def _rows(executor, sweep, tasks):
    """Every cell's (index, figures) from ``executor``, in the order submitted (the seconds left out)."""
    try:
        futures = [executor.submit(compute_task, sweep.base, sweep.mode, sweep.seeds, task) for task in tasks]
        return [(index, figures) for f in futures for index, figures, _ in executor.result(f).rows]
    finally:
        executor.close()


@pytest.fixture(scope="module")
def dask_client():
    with helpers.dask_client(2) as c:
        yield c


@pytest.mark.parametrize("mode", ["analytic", "montecarlo", "margin"])
def test_every_executor_gives_the_same_rows(mode, dask_client):
    """Exact equality: a cell is a pure function of its inputs, wherever it runs."""
    sweep, tasks = _cells(mode)
    here = _rows(engine.InProcess(), sweep, tasks)
    assert [index for index, _ in here] == list(range(6))
    assert _rows(engine.ProcessPool(2), sweep, tasks) == here
    assert _rows(engine.Dask(dask_client), sweep, tasks) == here


def _half(x):
    return x / 2


def _fails(x):
    raise ValueError(f"cell {x} fails")


def test_in_process_cells_run_when_asked_for_and_keep_their_error():
    """InProcess computes a cell at its first result (so a command can stop between cells) and raises its
    exception to every caller, as a pool's future does."""
    executor = engine.InProcess()
    ok, bad = executor.submit(_half, 3.0), executor.submit(_fails, 1)
    assert not ok.done() and not bad.done()
    assert executor.wait(ok, 0.1) and ok.done() and executor.result(ok) == 1.5
    for _ in range(2):
        with pytest.raises(ValueError, match=r"^cell 1 fails$"):
            executor.result(bad)


def _exit(code):
    import os

    os._exit(code)


def test_a_lost_worker_process_is_a_worker_error():
    executor = engine.ProcessPool(1)
    try:
        with pytest.raises(WorkerError, match=r"^a worker process ended before it returned its cell"):
            executor.result(executor.submit(_exit, 3))
    finally:
        executor.close()
