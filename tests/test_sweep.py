"""Sweeps on Dask: the paper's tables, montecarlo and cosim cells against the functions they stand for,
a real cluster of separate processes (a worker and the scheduler killed mid-sweep), resuming.

Every sweep here is small (a few cells, short runs): the point is the engine, not the numbers.
"""

import json
import logging
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from suspension_preview.commands.reproduce import TABLES, paper_values, readings
from suspension_preview.common.errors import SweepError
from suspension_preview.core.lqg import design
from suspension_preview.core.signals import PASSIVE_SIGNALS, PERFORMANCE
from suspension_preview.reports.summary import design_summary
from suspension_preview.simulation.simulate import simulate
from suspension_preview.sweeps.cells import montecarlo_seeds, ride_figures
from suspension_preview.sweeps.sweep import run_sweep
from suspension_preview.sweeps.sweep_file import load_sweep, sweep_from_dict

from helpers import dask_client, wait_for

ROOT = Path(__file__).resolve().parents[1]
SWEEPS = ROOT / "scenarios" / "sweeps"
# One BLAS thread in every worker process, as a LocalCluster's nanny sets it.
THREADS = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@pytest.fixture(scope="module")
def client():
    """A local cluster of two single-threaded worker processes, shared by this module's tests."""
    with dask_client(2) as c:
        yield c


def _parquet(path):
    import pyarrow.parquet as pq

    return pq.read_table(path).to_pydict()


def _close(a, b, rtol):
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isclose(a, b, rel_tol=rtol, abs_tol=0))


def test_paper_tables_analytic_cells_equal_reproduce_to_1e_12(tmp_path, client):
    sweep = load_sweep(SWEEPS / "paper_tables.toml")
    report = run_sweep(sweep, tmp_path, client=client, plots=False)
    assert report.complete and report.summary["done"] == 56
    res = _parquet(tmp_path / "results.parquet")
    rows = {}
    for i, part in enumerate(res["part"]):
        key = (part, res["controller.delay"][i], res["controller.preview"][i], res["plant.delay"][i])
        rows[key] = {name: values[i] for name, values in res.items()}
    paper = paper_values()
    as_printed = readings()[0]  # the paper's conventions as printed, which paper_tables.toml sweeps
    checked = 0
    for table in TABLES:
        for row in paper[table]:
            part = table if table in ("table1", "table2") else f"{table}_{row['design'].split('-')[1]}"
            sc = as_printed.scenario(row)  # the scenario reproduce builds for the row
            cell = rows[(part, sc.controller.delay, sc.controller.preview, sc.true_delay)]
            ours = design_summary(sc)  # what reproduce reports for it
            expected = {"performance_index": ours["performance_index"], "stable": ours["stable"],
                        "closed_loop_performance_index": ours["closed_loop_performance_index"],
                        **{f"rms_{s}": ours["rms"][s] for s in PERFORMANCE},
                        **{f"passive_rms_{s}": ours["passive_rms"][s] for s in PASSIVE_SIGNALS}}
            for name, value in expected.items():
                assert _close(cell[name], value, 1e-12), (table, row, name, cell[name], value)
            if "performance_index_percent" in row:  # reproduce's relative index, from the sweep's J
                reference = design_summary(as_printed.scenario(row, preview=0.0))["performance_index"]
                zero = rows[(part, sc.controller.delay, 0.0, sc.true_delay)]["performance_index"]
                assert _close(100.0 * cell["performance_index"] / zero,
                              100.0 * ours["performance_index"] / reference, 1e-12)
            checked += 1
    assert checked == sum(len(paper[t]) for t in TABLES) == 56
    # Designs are shared: the ignoring rows of a table share one design; no more designs than design inputs.
    assert report.summary["designs_solved_this_run"] <= 9 + 11 + 9 + 1 + 9 + 1


def _small_montecarlo(tmp_path, delays=(0.05, 0.1), seeds=12, duration=1.0, key="plant.delay"):
    path = tmp_path / "mc.toml"
    path.write_text(f'mode = "montecarlo"\nseeds = {seeds}\n[base.simulation]\nduration = {duration}\n'
                    f'[axes]\n"{key}" = {list(delays)}\n"controller.preview" = [0.0, 0.1]\n')
    return path


def test_montecarlo_cells_equal_the_batched_simulator_with_the_same_seeds(tmp_path, client):
    sweep = load_sweep(_small_montecarlo(tmp_path))
    report = run_sweep(sweep, tmp_path / "out", client=client, plots=False)
    assert report.complete
    res = _parquet(tmp_path / "out" / "results.parquet")
    for i, cell in enumerate(sweep.cells()):
        sc = sweep.scenario(cell)
        road, noise = montecarlo_seeds(sc, 12)
        assert road == list(range(1, 13)) and noise == list(range(2, 14))
        for passive, names, prefix in ((False, PERFORMANCE, ""), (True, PASSIVE_SIGNALS, "passive_")):
            runs = simulate(design(sc), road_seeds=road, noise_seeds=noise, without_controller=passive)
            for s in names:
                for kind in ("peak", "rms"):
                    values = getattr(runs, kind)(s)
                    for stat, expected in (("median", np.median(values)), ("p5", np.percentile(values, 5)),
                                           ("p95", np.percentile(values, 95))):
                        got = res[f"{prefix}{kind}_{stat}_{s}"][i]
                        # Same seeds, same arithmetic in another process: equal to rounding.
                        assert _close(got, float(expected), 1e-12), (cell, prefix, kind, stat, s)


def test_resume_computes_only_missing_cells_and_a_changed_sweep_is_refused(tmp_path, client):
    path = tmp_path / "s.toml"
    # A car of its own: no design of it is in the workers' caches yet.
    car = '[base.vehicle]\nsprung_mass = 261.0\n'
    path.write_text(car + '[axes]\n"plant.delay" = [0.0, 0.05, 0.1, 0.15]\n"controller.preview" = [0.0, 0.1]\n')
    out = tmp_path / "out"
    first = run_sweep(load_sweep(path), out, client=client)
    assert first.summary["computed_this_run"] == 8
    assert first.summary["plots"] == ["heatmap.png", "curves.png"]  # two axes
    assert all((out / name).stat().st_size > 10_000 for name in first.summary["plots"])
    # Two designs (one per preview) for eight cells; each worker solves at most the two.
    assert 2 <= first.summary["designs_solved_this_run"] <= 4
    reference = (out / "results.csv").read_bytes()
    files = sorted((out / "cells").glob("*.json"))
    lost = json.loads(files[-1].read_text())["cells"]
    files[-1].unlink()  # as if the sweep had stopped before that task finished
    again = run_sweep(load_sweep(path), out, client=client, plots=False)
    assert again.summary["computed_this_run"] == len(lost) < 8
    assert (out / "results.csv").read_bytes() == reference

    path.write_text(car + '[axes]\n"plant.delay" = [0.0, 0.05, 0.1, 0.2]\n"controller.preview" = [0.0, 0.1]\n')
    with pytest.raises(SweepError, match="holds the results of another sweep .* give --restart"):
        run_sweep(load_sweep(path), out, client=client, plots=False)
    restarted = run_sweep(load_sweep(path), out, client=client, restart=True, plots=False)
    assert restarted.complete and restarted.summary["computed_this_run"] == 8


def test_a_second_sweep_into_a_folder_in_use_is_refused_in_one_line_and_touches_nothing(tmp_path, client, capsys,
                                                                                        monkeypatch):
    """While a sweep writes into a folder (after its first task is stored), the same command with --restart
    into that folder: exit 2, one line, no cluster started, no file changed; the first sweep completes."""
    import re

    from suspension_preview.commands import cli
    from suspension_preview.sweeps import cluster as sweep_cluster
    from suspension_preview.sweeps import sweep as engine

    path, out = _small_montecarlo(tmp_path, seeds=4), tmp_path / "out"

    def no_cluster(workers):
        raise AssertionError("the second sweep started a cluster")
    monkeypatch.setattr(sweep_cluster, "local_cluster", no_cluster)

    def files():
        return {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    second, write = [], engine.CellStore.write

    def write_then_second_sweep(store, rows):
        write(store, rows)
        if not second:
            before = files()
            code = cli.main(["sweep", str(path), "--out", str(out), "--restart"])
            second.append((code, capsys.readouterr().err, before, files()))
    monkeypatch.setattr(engine.CellStore, "write", write_then_second_sweep)
    report = run_sweep(load_sweep(path), out, client=client, plots=False)
    code, err, before, after = second[0]
    assert code == 2 and len(err.splitlines()) == 1, err
    assert re.fullmatch(rf"suspension-preview sweep: error: the output folder {re.escape(str(out))} is in use by "
                        rf"another sweep \(process {os.getpid()}\); it holds the lock out\.lock beside the folder\n",
                        err), err
    assert len(before) >= 2 and after == before  # sweep.json and the first task's cells, unchanged
    assert report.complete and report.summary["computed_this_run"] == 4
    assert not (tmp_path / "out.lock").exists()  # released: the lock file removed


def test_cosim_cells_on_the_workers_equal_run_bit_for_bit(tmp_path, client, fmu_dir):
    from suspension_preview.commands.run import run_scenario

    sweep = sweep_from_dict({"mode": "cosim", "base": {"simulation": {"duration": 0.5},
                                                       "controller": {"preview": 0.1}},
                             "axes": {"controller.delay": [0.0, 0.05]}})
    report = run_sweep(sweep, tmp_path / "sweep", client=client, fmu_dir=fmu_dir, plots=False)
    assert report.complete
    res = _parquet(tmp_path / "sweep" / "results.parquet")
    for i, cell in enumerate(sweep.cells()):
        summary = run_scenario(sweep.scenario(cell), tmp_path / f"run{i}", fmu_dir).summary
        expected = {**ride_figures(summary["controlled"]), **ride_figures(summary["passive"], "passive_")}
        assert res["complete"][i] is True and res["reason"][i] == ""
        assert len(expected) > 30
        for name, value in expected.items():
            assert res[name][i] == value, (cell, name)  # bit for bit


# --- a real cluster: a scheduler and two workers, each its own process -----------------------------

def _spawn(*args):
    env = {**os.environ, **THREADS, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-m", *args], cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def _workers(address, count):
    from distributed import Client

    with Client(address, timeout=20) as c:
        c.wait_for_workers(count, timeout=60)


def _stop(processes):
    for p in processes:
        if p.poll() is None:
            p.kill()
    for p in processes:
        p.wait(timeout=30)


def test_a_real_cluster_gives_the_local_results_and_survives_a_worker_and_the_scheduler(tmp_path, client):
    # Twelve designs (the design's delay varies) in six tasks of two cells: work left for both workers
    # when the first task finishes.
    sweep_file = _small_montecarlo(tmp_path, (0.0, 0.01, 0.02, 0.03, 0.04, 0.05), seeds=24, duration=2.0,
                                   key="controller.delay")
    local = run_sweep(load_sweep(sweep_file), tmp_path / "local", client=client, plots=False)
    expected = (tmp_path / "local" / "results.csv").read_bytes()
    total = local.summary["cells"]
    assert total == 12

    scheduler_file = tmp_path / "scheduler.json"
    processes = [_spawn("dask", "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                        "--scheduler-file", str(scheduler_file))]
    try:
        wait_for(scheduler_file.exists, "the scheduler", 60)
        address = json.loads(scheduler_file.read_text())["address"]
        worker = ("dask", "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard", "--host",
                  "127.0.0.1", "--death-timeout", "10")
        workers = [_spawn(*worker), _spawn(*worker)]
        processes += workers
        _workers(address, 2)

        def sweep(out):
            return _spawn("suspension_preview.commands.cli", "sweep", str(sweep_file), "--out", str(out),
                          "--scheduler", address, "--no-plots")

        def started(out):
            return lambda: len(list((out / "cells").glob("*.json"))) >= 1

        # 1. Through --scheduler: the very same results as the local cluster.
        run = sweep(tmp_path / "cluster")
        assert run.wait(timeout=120) == 0
        assert (tmp_path / "cluster" / "results.csv").read_bytes() == expected

        # 2. A worker killed mid-sweep: its tasks go to the other one; the full, identical result.
        run = sweep(tmp_path / "worker_killed")
        wait_for(started(tmp_path / "worker_killed"), "the first finished task", 120)
        workers[0].kill()
        assert run.wait(timeout=120) == 0
        summary = json.loads((tmp_path / "worker_killed" / "sweep.json").read_text())
        assert summary["complete"] and summary["done"] == total
        assert (tmp_path / "worker_killed" / "results.csv").read_bytes() == expected

        # 3. The scheduler killed mid-sweep: the finished cells are kept and the rest named missing.
        out = tmp_path / "scheduler_killed"
        run = sweep(out)
        wait_for(started(out), "the first finished task", 120)
        processes[0].kill()
        assert run.wait(timeout=120) == 1
        summary = json.loads((out / "sweep.json").read_text())
        done = sum(len(json.loads(p.read_text())["cells"]) for p in (out / "cells").glob("*.json"))
        assert not summary["complete"] and summary["done"] == done and summary["missing"] == total - done > 0
        assert sum(b - a + 1 for a, b in summary["missing_cells"]) == total - done
    finally:
        _stop(processes)
    # The same sweep again (here on the local cluster) computes only the missing cells.
    rerun = run_sweep(load_sweep(sweep_file), out, client=client, plots=False)
    assert rerun.complete and rerun.summary["computed_this_run"] == total - done
    assert (out / "results.csv").read_bytes() == expected


def test_shipped_sweeps_load_and_say_what_they_show():
    for path in sorted(SWEEPS.glob("*.toml")):
        first = path.read_text().splitlines()[0]
        assert first.startswith("# ") and first.endswith(".") and len(first.split()) >= 6, path
        assert load_sweep(path).size > 10


def test_a_cluster_without_workers_stops_the_sweep_incomplete(tmp_path, monkeypatch):
    from distributed import Client, LocalCluster

    from suspension_preview.sweeps import cluster as sweep_cluster

    monkeypatch.setattr(sweep_cluster, "NO_WORKERS", 1.0)
    monkeypatch.setattr(sweep_cluster, "POLL", 0.2)
    sweep = sweep_from_dict({"axes": {"plant.delay": [0.0, 0.05]}})
    with LocalCluster(n_workers=0, processes=False, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as c:
        report = run_sweep(sweep, tmp_path, client=c, plots=False)
    assert not report.complete and report.summary["missing"] == 2
    assert "no worker in the cluster for 1 s" in report.summary["reason"]
    assert json.loads((tmp_path / "sweep.json").read_text())["missing_cells"] == [[0, 1]]
