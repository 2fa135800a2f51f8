"""The margin sweep mode and the shipped scenarios/sweeps/delay_margin.toml."""

import csv
import logging
import math
from pathlib import Path

import pytest

from suspension_preview.core.lqg import design
from suspension_preview.simulation.margin import delay_margin
from suspension_preview.sweeps.cells import columns
from suspension_preview.sweeps.sweep import run_sweep
from suspension_preview.sweeps.sweep_file import load_sweep, sweep_from_dict

SHIPPED = Path(__file__).resolve().parents[1] / "scenarios" / "sweeps" / "delay_margin.toml"


def test_the_shipped_margin_sweep_maps_design_delay_against_preview():
    sweep = load_sweep(SHIPPED)
    assert sweep.mode == "margin" and sweep.size == 15
    assert sweep.keys == ("controller.delay", "controller.preview")


def test_margin_cells_equal_delay_margin(tmp_path):
    """A reduced version of the shipped sweep (2 design delays x 2 previews, in this process): every cell's
    intervals are those of :func:`delay_margin` of its design, in s (exact: the same computation)."""
    from distributed import Client

    reduced = sweep_from_dict({"mode": "margin", "axes": {"controller.delay": [0.0, 0.05],
                                                          "controller.preview": [0.0, 0.1]}}, source="reduced.toml")
    with Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=":0",
                silence_logs=logging.ERROR) as client:
        report = run_sweep(reduced, tmp_path, client=client)
    assert report.complete and report.summary["plots"] == []
    assert report.summary["columns"]["stable_to"] == "s"
    with open(tmp_path / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4 and [c.name for c in columns("margin")] == list(rows[0])[-len(columns("margin")):]
    for row, cell in zip(rows, reduced.cells()):
        sc = reduced.scenario(cell)
        m = delay_margin(design(sc))
        ts = sc.controller.sample_time
        assert float(row["searched_to"]) == pytest.approx(m.search_limit_steps * ts, abs=1e-12)
        for key, interval in (("stable", m.stable), ("better", m.better)):
            assert float(row[f"{key}_from"]) == pytest.approx(interval.lower_steps * ts, abs=1e-12)
            assert float(row[f"{key}_to"]) == pytest.approx(interval.upper_steps * ts, abs=1e-12)
            assert row[f"{key}_to_is_search_limit"] == ("true" if interval.upper_is_search_limit else "false")
        assert math.isfinite(float(row["passive_rms_body_acceleration"]))
    # Designed for 0.05 s with Tp = 0.1 s: better than passive on 0.04 to 0.08 s only.
    paper = next(r for r in rows if (r["controller.delay"], r["controller.preview"]) == ("0.05", "0.1"))
    assert (float(paper["better_from"]), float(paper["better_to"])) == (0.04, 0.08)
