"""A reduced reproduction of the paper: structure, both readings, the paper's values, claims and determinism."""

import json

import pytest

from suspension_preview.commands.reproduce import CALIBRATED_FORCE_WEIGHT, TABLES, paper_values, readings, reproduce
from suspension_preview.common.errors import ParameterError
from suspension_preview.core.scenario import Scenario

ROWS = {"table1": [0, 2, 5], "table2": [0, 2, 3],
        "table3": [6, 15], "table4": [6, 15]}   # delay 0.4 s, delay-aware and delay-ignoring


@pytest.fixture(scope="module")
def reduced(tmp_path_factory, fmu_dir):
    out = tmp_path_factory.mktemp("paper")
    return out, reproduce(out, seeds=12, rows=ROWS, fmu_dir=fmu_dir)


def test_rows_carry_ours_and_the_papers_values(reduced):
    out, tables = reduced
    paper = paper_values()
    assert list(tables["readings"]) == ["as_printed", "calibrated"]
    for name, reading in tables["readings"].items():
        _check_reading(reading, paper)
    assert tables == json.loads((out / "tables.json").read_text())


def _check_reading(tables, paper):
    for table in TABLES:
        assert len(tables[table]) == len(ROWS[table])
        for row, index in zip(tables[table], ROWS[table]):
            source = paper[table][index]
            assert (row["preview"], row["delay"], row["design"]) == (source["preview"], source["delay"], source["design"])
            assert row["paper"]["peak"] == source["peak"]
            for key in ("peak", "peak_median", "peak_band", "rms"):
                assert set(row[key]) == {"body_acceleration", "suspension_travel", "tire_deflection", "control_force"}
            for signal, (lo, hi) in row["peak_band"].items():
                assert lo <= row["peak_median"][signal] <= hi
                assert row["inside_band"][signal] == (lo <= source["peak"][signal] <= hi)
            if table in ("table1", "table2"):
                assert row["paper"]["performance_index_percent"] == source["performance_index_percent"]
        # The in-band counts are those of the rows' marks, per quantity.
        for signal in ("body_acceleration", "control_force"):
            marks = [r["inside_band"][signal] for r in tables[table]]
            assert tables["in_band"][table][signal] == {"inside": sum(marks), "total": len(marks)}
    assert tables["table1"][0]["performance_index_percent"] == pytest.approx(100.0, rel=1e-12)  # Tp = 0
    assert set(tables["figure2"]["controlled_peak"]) == {"body_acceleration", "suspension_travel",
                                                         "tire_deflection", "control_force"}
    assert set(tables["figure2"]["reduction_percent"]) == {"body_acceleration", "tire_deflection"}


def test_the_readings_differ_where_they_should(reduced):
    """The calibrated reading's Tp = 0 rows have no look-ahead sensor and its designs the effective
    rho4; the passive car and the paper's Figure 2 values are shared."""
    _, tables = reduced
    printed, calibrated = tables["readings"]["as_printed"], tables["readings"]["calibrated"]
    assert (printed["control_force_weight"], calibrated["control_force_weight"]) == (1e-4, CALIBRATED_FORCE_WEIGHT)
    assert [r["lookahead"] for r in printed["table1"]] == [True, True, True]
    assert [r["lookahead"] for r in calibrated["table1"]] == [False, True, True]
    # A heavier force weight: smaller force peaks (the median of 12 seeds) in every row.
    for table in TABLES:
        for a, b in zip(printed[table], calibrated[table]):
            assert b["peak_median"]["control_force"] < a["peak_median"]["control_force"]
    f = tables["figure2"]
    assert (f["design_delay"], f["plant_delay"], f["preview"]) == (0.05, 0.05, 0.1)
    assert f["paper"]["reduction_percent"] == {"body_acceleration": 30, "tire_deflection": 26}


def test_the_as_printed_reading_is_todays_scenario():
    """As printed, a row is designed exactly as before the readings existed (its numbers stay identical)."""
    printed, calibrated = readings()
    for table in TABLES:
        for row in paper_values()[table]:
            design_delay = row["delay"] if row["design"] == "delay-aware" else 0.0
            today = Scenario().replace({"controller.delay": design_delay, "controller.preview": row["preview"],
                                        "plant.delay": row["delay"]})
            assert printed.scenario(row) == today
            assert calibrated.scenario(row).controller.lookahead is (row["preview"] > 0)


def test_the_calibrated_weight_can_be_overridden():
    assert readings(2e-3)[1].scenario(paper_values()["table1"][3]).controller.weights.control_force == 2e-3
    with pytest.raises(ParameterError, match=r"^--rho4 must be >= 1e-12 1/N2, got -1 1/N2$"):
        readings(-1.0)


@pytest.mark.parametrize("reading", ["as_printed", "calibrated"])
def test_claims_hold_on_our_numbers(reduced, reading):
    _, tables = reduced
    r = tables["readings"][reading]
    claims = {c["claim"]: c["holds"] for c in r["claims"]}
    assert claims["ignoring a 0.4 s delay makes the active car worse than the passive one (Tp = 0.3 s)"] is True
    assert claims["a longer preview does not rescue a design that ignores a 0.4 s delay"] is True
    assert claims["the preview pays once Tp >= delay (table2, delay 0.3 s; a reading of the paper's tables, not a "
                  "conclusion its text states)"] is True
    ignoring = next(e for e in r["table4"] if e["design"] == "delay-ignoring")
    assert ignoring["rms"]["body_acceleration"] > tables["passive"]["rms"]["body_acceleration"]


def test_report_has_the_tables_figure_and_discussion(reduced):
    out, tables = reduced
    text = (out / "report.md").read_text()
    for heading in ("## How close each reading comes", "## Table 1", "## Table 2", "## Table 3", "## Table 4",
                    "## Figure 2: the bump at 10 m/s: design delay 0.05 s, plant delay 0.05 s, preview 0.1 s",
                    "## Discussion", "### as printed", "### calibrated"):
        assert heading in text
    assert "3.351" in text  # the paper's passive body-acceleration peak
    assert "| controlled u (N) | not given in the text |" in text
    for png in ("figure2.png", "performance_index.png", "rms_against_delay.png"):
        assert (out / png).read_bytes()[:4] == b"\x89PNG"
        assert f"({png})" in text


def test_the_same_report_twice(reduced, tmp_path, fmu_dir):
    out, _ = reduced
    again = tmp_path / "again"
    reproduce(again, seeds=12, rows=ROWS, fmu_dir=fmu_dir)
    assert (again / "report.md").read_text() == (out / "report.md").read_text()
    assert (again / "tables.json").read_text() == (out / "tables.json").read_text()


def test_two_worker_processes_write_the_same_files(reduced, tmp_path, fmu_dir):
    """The cells computed by two worker processes, gathered in a fixed order: every file byte for byte as
    in one process (the manifest differs by its run id only)."""
    out, _ = reduced
    again = tmp_path / "workers"
    reproduce(again, seeds=12, rows=ROWS, fmu_dir=fmu_dir, jobs=2)
    for name in ("tables.json", "report.md", "figure2.png", "performance_index.png", "rms_against_delay.png"):
        assert (again / name).read_bytes() == (out / name).read_bytes(), name


@pytest.mark.parametrize("jobs", [0, -1, 1.5, True])
def test_jobs_must_be_a_whole_number_of_processes(tmp_path, jobs):
    with pytest.raises(ParameterError, match=r"^--jobs must be an integer >= 1, got "):
        reproduce(tmp_path / "out", seeds=4, rows={}, jobs=jobs)
    assert not (tmp_path / "out").exists()


def test_a_failure_in_a_worker_keeps_the_rows_before_it(monkeypatch, tmp_path, fmu_dir):
    """A cell that fails in a worker process stops the tables at its row, as in one process: the rows
    before it are kept (later cells that workers finished are not shown out of order)."""
    import suspension_preview.fmi.controlled_passive as cells
    from suspension_preview.fmi.master import CosimError

    real = cells.cosimulate

    def failing(scenario, *args, **kwargs):  # the workers are forked: they run this too
        if scenario.controller.preview == 0.05 and scenario.controller.lookahead:
            raise CosimError("road: do_step at t=1.0 s: profile ends")
        return real(scenario, *args, **kwargs)

    monkeypatch.setattr(cells, "cosimulate", failing)
    tables = reproduce(tmp_path / "partial", seeds=4, rows={"table1": [0, 1, 2, 3]}, fmu_dir=fmu_dir, jobs=2)
    assert tables["complete"] is False and "profile ends" in tables["reason"]
    assert [r["preview"] for r in tables["readings"]["as_printed"]["table1"]] == [0.0, 0.02]
    assert tables["readings"]["calibrated"]["table1"] == []
    assert tables["figure2"] is None


def test_an_interrupt_with_workers_keeps_the_rows_done_in_order(monkeypatch, tmp_path, fmu_dir):
    """SIGINT to the command's process while two workers compute: it stops at the first row whose cells
    are not done, seals what it has (one consistent set) and reports the interruption (exit 130)."""
    import os
    import signal

    from suspension_preview.sweeps import engine
    from suspension_preview.common.errors import Interrupted
    from suspension_preview.reports.result_set import check

    real, calls = engine.ProcessPool.result, []

    def result(future):
        calls.append(future)
        if len(calls) == 3:  # the passive car, the first row, then the signal
            os.kill(os.getpid(), signal.SIGINT)
        return real(future)

    monkeypatch.setattr(engine.ProcessPool, "result", staticmethod(result))
    rows = {"table1": [0, 1, 2, 3, 4, 5], "table3": [0, 1, 2, 3]}
    out = tmp_path / "partial"
    with pytest.raises(Interrupted) as caught:
        reproduce(out, seeds=4, rows=rows, fmu_dir=fmu_dir, jobs=2)
    assert caught.value.signum == signal.SIGINT
    assert check(out) == []
    tables = json.loads((out / "tables.json").read_text())
    paper = paper_values()
    done = [(name, table, row["preview"], row["delay"]) for name, reading in tables["readings"].items()
            for table in TABLES for row in reading[table]]
    planned = [(name, table, paper[table][i]["preview"], paper[table][i]["delay"])
               for name in ("as_printed", "calibrated") for table in TABLES for i in rows.get(table, [])]
    assert done == planned[:len(done)] and len(done) >= 1  # a prefix, in the rows' order
    if len(done) < len(planned):
        assert tables["complete"] is False and tables["reason"] == "interrupted by the user"
        assert tables["figure2"] is None


def test_a_failure_part_way_keeps_the_rows_done(monkeypatch, tmp_path, fmu_dir):
    import suspension_preview.fmi.controlled_passive as cells
    from suspension_preview.fmi.master import CosimError

    real, calls = cells.cosimulate, []

    def failing(scenario, *args, **kwargs):
        calls.append(scenario)
        if len(calls) > 3:  # passive, then two rows (one of them the Tp = 0 reference), then fail
            raise CosimError("road: do_step at t=1.0 s: profile ends")
        return real(scenario, *args, **kwargs)

    monkeypatch.setattr(cells, "cosimulate", failing)
    out = tmp_path / "partial"
    tables = reproduce(out, seeds=4, rows={"table1": [0, 1, 2, 3]}, fmu_dir=fmu_dir)
    assert tables["complete"] is False and "profile ends" in tables["reason"]
    assert [r["preview"] for r in tables["readings"]["as_printed"]["table1"]] == [0.0, 0.02]
    assert tables["readings"]["calibrated"]["table1"] == []
    assert tables["figure2"] is None
    text = (out / "report.md").read_text()
    assert "**Incomplete**: road: do_step at t=1.0 s: profile ends" in text and "## Table 1" in text


def test_an_interrupt_in_figure_2_keeps_the_rows_done(monkeypatch, tmp_path, fmu_dir):
    """SIGINT inside a Figure 2 co-simulation (which used to end in a KeyError): the rows done are one sealed
    set marked incomplete, and the interruption reaches the caller (the CLI exits 130)."""
    import signal

    from suspension_preview.common.errors import Interrupted
    from suspension_preview.reports.result_set import check
    from suspension_preview.sweeps import paper_cells

    from helpers import signal_in_exchange

    real = paper_cells.COMPUTE["passive_bump"]  # Figure 2's first cell

    def figure2(*args, **kwargs):
        signal_in_exchange(monkeypatch, signal.SIGINT, 100)
        return real(*args, **kwargs)

    monkeypatch.setitem(paper_cells.COMPUTE, "passive_bump", figure2)
    out = tmp_path / "partial"
    with pytest.raises(Interrupted) as caught:
        reproduce(out, seeds=4, rows={"table1": [0]}, fmu_dir=fmu_dir)
    assert caught.value.signum == signal.SIGINT
    tables = json.loads((out / "tables.json").read_text())
    assert tables["complete"] is False and tables["reason"] == "interrupted by the user"
    assert tables["figure2"] is None
    for reading in tables["readings"].values():
        assert len(reading["table1"]) == 1 and reading["figure2"] is None
    assert check(out) == []


def test_the_cli_exits_128_plus_the_signal(monkeypatch, capsys):
    import suspension_preview.commands.reproduce as rep
    from suspension_preview.commands.cli import main
    from suspension_preview.common.errors import Interrupted

    def stopped(*args, **kwargs):
        raise Interrupted("interrupted by SIGTERM; the rows computed so far are in results/paper", 15)

    monkeypatch.setattr(rep, "reproduce", stopped)
    assert main(["reproduce"]) == 143
    assert capsys.readouterr().err == ("suspension-preview reproduce: interrupted by SIGTERM; the rows computed so far "
                                       "are in results/paper\n")
