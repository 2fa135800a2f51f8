"""The reproduction as a sweep: the shipped scenarios/sweeps/paper_reproduction.toml lists the paper's rows in both
readings, its cells (mode = "paper") give the same rows on every executor, and `sweep` on it gives reproduce's
numbers."""

import dataclasses

import pytest
from threadpoolctl import threadpool_info

from suspension_preview.commands.catalog import scenarios_dir
from suspension_preview.commands.reproduce import (CALIBRATED_FORCE_WEIGHT, IGNORING_PREVIEWS, TABLES, paper_sweep,
                                                   paper_values, readings, reproduce)
from suspension_preview.core.scenario import Scenario, paper_bump
from suspension_preview.core.signals import PASSIVE_SIGNALS, PERFORMANCE
from suspension_preview.fmi.system import ensure_family
from suspension_preview.sweeps import engine
from suspension_preview.sweeps.cells import columns, compute_task
from suspension_preview.sweeps.paper_cells import PAYLOAD, shared_for, start_worker
from suspension_preview.sweeps.sweep import run_sweep
from suspension_preview.sweeps.sweep_file import load_sweep

from helpers import dask_client

SHIPPED = scenarios_dir() / "sweeps" / "paper_reproduction.toml"


def _named(sc):
    return dataclasses.replace(sc, name="cell")


def _by_part(sweep):
    out = {}
    for cell in sweep.cells():
        out.setdefault(cell.part, []).append(cell)
    return out


def test_the_shipped_file_lists_the_papers_rows_in_both_readings():
    """Every row of data/paper_tables.json once per reading, in order, with that reading's scenario; and the
    passive car, Figure 2's bump tests and the delay-ignoring margins beside them: nothing else."""
    sweep, paper = load_sweep(SHIPPED), paper_values()
    assert sweep.mode == "paper" and sweep.seeds == 1000
    parts = _by_part(sweep)
    for reading in readings():
        for table in TABLES:
            cells = [c for name, cs in parts.items() if name.startswith(f"{reading.name}-{table}") for c in cs]
            assert len(cells) == len(paper[table])
            assert {c.compute for c in cells} == {"row"}
            assert [_named(sweep.scenario(c)) for c in cells] == [_named(reading.scenario(r)) for r in paper[table]]
        assert [_named(sweep.scenario(c)) for c in parts[f"{reading.name}-first_unstable"]] == \
            [_named(reading.ignoring(p)) for p in IGNORING_PREVIEWS]
        for what in ("bump", "bump_seeds"):
            (cell,) = parts[f"{reading.name}-{what}"]
            assert cell.compute == what and _named(sweep.scenario(cell)) == _named(reading.bump())
    assert [_named(sweep.scenario(c)) for c in parts["passive"]] == [_named(Scenario())]
    assert [_named(sweep.scenario(c)) for c in parts["passive_bump"]] == [_named(paper_bump())]
    rows = sum(len(paper[t]) for t in TABLES)
    assert sweep.size == 2 * rows + 2 + 2 * (1 + 1 + len(IGNORING_PREVIEWS)) == 122
    calibrated = {v for c in sweep.cells() if c.part.startswith("calibrated-")
                  for v in [c.values["controller.weights.control_force"]]}
    assert calibrated == {CALIBRATED_FORCE_WEIGHT}


def test_paper_cells_give_the_same_rows_in_this_process_and_in_a_pool(fmu_dir):
    """One cell type on two executors: compute_task of mode "paper", task by task, row for row to the bit."""
    sweep = paper_sweep(seeds=6)
    parts = _by_part(sweep)
    cells = [parts["passive"][0], parts["calibrated-table1"][1], parts["as_printed-first_unstable"][0],
             parts["calibrated-bump_seeds"][0]]
    shared = shared_for(sweep, sweep.cells(), ensure_family("python", fmu_dir), threadpool_info())
    rows = {}
    for jobs, executor in ((1, engine.InProcess(start_worker, (shared, False))),
                           (2, engine.ProcessPool(2, start_worker, (shared, True)))):
        try:
            futures = [executor.submit(compute_task, sweep.base, sweep.mode, sweep.seeds, [c], None, shared)
                       for c in cells]
            rows[jobs] = [executor.result(f).rows[0] for f in futures]
        finally:
            executor.close()
            start_worker(None, False)
    names = {c.name for c in columns("paper")}
    for (i1, one, _), (i2, pooled, _) in zip(rows[1], rows[2]):
        assert i1 == i2 and one == pooled  # every figure and the per-seed peaks, exactly
        assert set(one) - {PAYLOAD} <= names
    assert len(rows[1][3][1][PAYLOAD]["peaks"]["body_acceleration"]) == 6


@pytest.fixture(scope="module")
def client():
    with dask_client(1) as c:
        yield c


def _parquet(path):
    import pyarrow.parquet as pq

    return pq.read_table(path).to_pylist()


def test_a_sweep_of_the_shipped_file_gives_reproduces_numbers(tmp_path, fmu_dir, client):
    """Part of the shipped file run by the sweep machinery on Dask: its results table holds, to the bit, the
    numbers reproduce writes into tables.json for the same rows (the passive car, Table 1's first two rows
    in the calibrated reading, the delay-ignoring margins)."""
    tables = reproduce(tmp_path / "paper", seeds=8, rows={"table1": [0, 1]}, fmu_dir=fmu_dir, jobs=1)
    whole = load_sweep(SHIPPED)
    keep = {"passive": None, "calibrated-table1": 2, "calibrated-first_unstable": None}
    parts = tuple(dataclasses.replace(p, axes=tuple(dataclasses.replace(a, values=a.values[:keep[p.name]])
                                                    for a in p.axes)) for p in whole.parts if p.name in keep)
    sweep = dataclasses.replace(whole, parts=parts, seeds=8)
    report = run_sweep(sweep, tmp_path / "sweep", client=client, fmu_dir=fmu_dir, plots=False)
    assert report.complete
    rows = _parquet(tmp_path / "sweep" / "results.parquet")
    assert [r["part"] for r in rows] == ["passive", "calibrated-table1", "calibrated-table1",
                                         "calibrated-first_unstable", "calibrated-first_unstable"]
    _same(rows[0], tables["passive"], PASSIVE_SIGNALS)
    calibrated = tables["readings"]["calibrated"]
    for row, entry in zip(rows[1:3], calibrated["table1"]):
        assert row["controller.preview"] == entry["preview"]
        _same(row, entry, PERFORMANCE)
        assert row["stable"] is entry["stable"]
    for row, margin in zip(rows[3:], calibrated["delay_ignoring_stability"]):
        assert row["controller.preview"] == margin["preview"]
        assert (row["searched_to"], row["searched_to_samples"]) == (margin["searched_to"],
                                                                    margin["searched_to_samples"])
        assert row["first_unstable_samples"] == margin["first_unstable_samples"]


def _same(row, entry, signals):
    for s in signals:
        assert row[f"peak_{s}"] == entry["peak"][s]
        assert row[f"peak_median_{s}"] == entry["peak_median"][s]
        assert [row[f"peak_p5_{s}"], row[f"peak_p95_{s}"]] == entry["peak_band"][s]
        assert row[f"rms_{s}"] == entry["rms"][s]


@pytest.mark.parametrize("data, message", [
    ({"mode": "analytic", "part": [{"name": "a", "compute": "row", "axes": {"controller.preview": [0.1]}}]},
     "sweep: part[0].compute is used only with mode = 'paper', got it with mode = 'analytic'"),
    ({"mode": "paper", "seeds": 4, "part": [{"name": "a", "compute": "fast"}]},
     "sweep: part[0].compute must be one of row, passive, bump, passive_bump, bump_seeds, first_unstable, "
     "got 'fast'"),
    ({"mode": "paper", "part": [{"name": "a"}]},
     "sweep: seeds must be an integer from 1 to 100000 (runs per cell) with mode = 'paper', got None"),
])
def test_a_bad_paper_part_is_one_line(data, message):
    from suspension_preview.common.errors import ScenarioError
    from suspension_preview.sweeps.sweep_file import sweep_from_dict

    with pytest.raises(ScenarioError) as caught:
        sweep_from_dict(data)
    assert str(caught.value) == message


def test_a_paper_part_without_axes_is_one_cell_of_the_base():
    from suspension_preview.sweeps.sweep_file import sweep_from_dict

    sweep = sweep_from_dict({"mode": "paper", "seeds": 4, "part": [{"name": "passive", "compute": "passive"},
                                                                   {"name": "rows"}]})
    assert [(c.part, c.compute, c.values) for c in sweep.cells()] == [("passive", "passive", {}), ("rows", "row", {})]
    assert sweep.definition()["parts"][0]["compute"] == "passive" and sweep.definition()["seeds"] == 4


def test_a_paper_sweep_whose_table_is_not_the_papers_is_refused():
    """The report takes a table's rows from its parts in order: a row missing is one line, not a shifted table."""
    from suspension_preview.commands.reproduce_tables import roles
    from suspension_preview.common.errors import ScenarioError

    whole = paper_sweep()
    parts = tuple(dataclasses.replace(p, axes=tuple(dataclasses.replace(a, values=a.values[1:]) if len(a.values) > 1
                                                    else a for a in p.axes)) if p.name == "calibrated-table3_ignoring"
                  else p for p in whole.parts)
    with pytest.raises(ScenarioError) as caught:
        roles(dataclasses.replace(whole, parts=parts), [r.name for r in readings()], paper_values())
    assert str(caught.value).endswith(": the parts calibrated-table3* must hold the 18 rows of the paper's table3 in "
                                      "order (controller.preview, plant.delay, controller.delay)")
    assert roles(whole, [r.name for r in readings()], paper_values())[("calibrated", "table3")][9].values[
        "controller.delay"] == 0.0
