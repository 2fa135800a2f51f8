"""report.md says no more than its numbers: the fit, the counts, the band's miss rate, Figure 2 over seeds."""

import numpy as np
import pytest

from suspension_preview.commands.reproduce import IGNORING_PREVIEWS, readings, reproduce
from suspension_preview.core.lqg import design
from suspension_preview.reports.paper_report import markdown
from suspension_preview.simulation.margin import stable_at

ROWS = {"table1": [0, 2], "table2": [], "table3": [15], "table4": []}   # Tp 0 and 0.05 s; delay 0.4 s ignored
SEEDS = 12


@pytest.fixture(scope="module")
def small(tmp_path_factory, fmu_dir):
    out = tmp_path_factory.mktemp("paper")
    tables = reproduce(out, seeds=SEEDS, rows=ROWS, fmu_dir=fmu_dir)
    return tables, (out / "report.md").read_text()


def test_the_calibrated_reading_is_introduced_with_its_fit(small):
    _, text = small
    line = next(line for line in text.splitlines() if line.startswith("- **calibrated**"))
    assert "fitted to the relative performance index of Tables 1 and 2" in line
    assert "not a test of this reading" in line
    assert "rho4 = 0.00176 1/N², fitted to the relative index of Tables 1-2" in text


def test_the_index_counts_leave_out_the_tp_0_cells(small):
    """Table 1's rows here are Tp = 0 (100 % by construction) and Tp = 0.05 s: one cell is counted."""
    tables, text = small
    for reading in tables["readings"].values():
        count = reading["in_band"]["table1"]["performance_index_percent"]
        assert (count["total"], count["excludes"]) == (1, "Tp = 0")
    assert "| Table 1: relative index (cells with Tp > 0) |" in text
    assert "of 1 cells with Tp > 0 within 2, by the fit" in text


def test_the_bands_miss_rate_is_stated_and_the_misses_counted(small):
    tables, text = small
    assert "rather than of luck" not in text
    assert "about one paper value in ten falls outside by luck alone" in text
    for reading in tables["readings"].values():
        counts = [c["all"] for c in reading["in_band"].values()]
        total = sum(c["total"] for c in counts)
        outside = total - sum(c["inside"] for c in counts)
        assert (f"{reading['label']}: {outside} of {total} paper peaks outside, about {0.1 * total:.0f} expected "
                f"by luck") in text


def test_figure2_is_judged_against_its_band_over_seeds(small):
    """The band, the verdicts and the percentiles follow from the peaks of min(200, seeds) noise seeds,
    recomputed here with the batched simulator (exact: the same runs)."""
    from suspension_preview.commands.reproduce import NOISE_SEED0, ROAD_SEED0
    from suspension_preview.simulation.simulate import simulate

    tables, text = small
    f = tables["figure2"]
    assert f["seeds"] == SEEDS
    for reading in readings():
        entry = tables["readings"][reading.name]["figure2"]
        runs = simulate(design(reading.bump()), road_seeds=[ROAD_SEED0 + i for i in range(SEEDS)],
                        noise_seeds=[NOISE_SEED0 + i for i in range(SEEDS)])
        for k in ("body_acceleration", "tire_deflection"):
            peaks = runs.peak(k)
            lo, hi = np.percentile(peaks, [5.0, 95.0])
            assert entry["peak_band"][k] == pytest.approx([lo, hi], rel=1e-12)
            paper = f["paper"]["controlled_peak"][k]
            assert entry["inside_band"][k] == (lo <= paper <= hi)
            assert entry["paper_percentile"][k] == pytest.approx(100.0 * np.mean(peaks <= paper), abs=1e-9)
            assert entry["run_percentile"][k] == pytest.approx(100.0 * np.mean(peaks <= entry["controlled_peak"][k]),
                                                               abs=1e-9)
    assert f"median [band] over {SEEDS} seeds, the paper's value" in text
    assert f"judged against their 5-95 % band over {SEEDS} noise seeds, not against the one co-simulated run" in text


def test_preview_pays_once_tp_covers_the_delay_is_a_reading_of_the_tables():
    """Table 1 (delay 0.05 s) with Tp = 0.02 and 0.05 s: the claim appears, labelled as a reading."""
    from suspension_preview.reports.paper_report import claims

    rows = [{"preview": tp, "delay": 0.05, "performance_index_percent": pi}
            for tp, pi in ((0.0, 100.0), (0.02, 98.0), (0.05, 80.0))]
    out = claims({"passive": {"rms": {"body_acceleration": 1.0}}, "table1": rows, "table2": [], "table3": [],
                  "table4": []})
    pays = [c for c in out if "the preview pays once Tp >= delay" in c["claim"]]
    assert len(pays) == 1 and pays[0]["holds"]
    assert "a reading of the paper's tables, not a conclusion its text states" in pays[0]["claim"]


def test_where_ignoring_the_delay_destabilizes(small):
    """The delay-ignoring designs of Tables 3-4 stay stable on every whole-sample plant delay up to 1 s:
    each checked here by the closed-loop verdict at every delay (the 101 of them, Tp = 0.1 s as printed;
    the others at the ends and the middle)."""
    tables, text = small
    for reading in readings():
        margins = tables["readings"][reading.name]["delay_ignoring_stability"]
        assert [m["preview"] for m in margins] == list(IGNORING_PREVIEWS)
        for m in margins:
            assert (m["searched_to"], m["searched_to_samples"], m["first_unstable"]) == (1.0, 100, None)
            lqg = design(reading.ignoring(m["preview"]))
            delays = range(101) if (reading.name, m["preview"]) == ("as_printed", 0.1) else (0, 50, 100)
            assert all(stable_at(lqg, lt) for lt in delays)
    assert ("Searched on every whole-sample plant delay from 0 to 1 s, the delay-ignoring designs (l_d = 0, "
            "Tp = 0.1 and 0.3 s) never go unstable") in text


def test_an_unstable_delay_ignoring_design_is_reported_where_it_goes_unstable(small):
    """The sentence names the first unstable delay when the margin finds one (tables altered here)."""
    tables, _ = small
    altered = {**tables, "readings": {name: dict(r) for name, r in tables["readings"].items()}}
    r = altered["readings"]["as_printed"]
    r["delay_ignoring_stability"] = [dict(r["delay_ignoring_stability"][0], first_unstable=0.18,
                                          first_unstable_samples=18), r["delay_ignoring_stability"][1]]
    assert ("The delay-ignoring designs (l_d = 0) go unstable from a plant delay of 0.18 s (18 samples) at Tp = "
            "0.1 s, beyond 1 s at Tp = 0.3 s") in markdown(altered)


def test_reproduce_prints_where_ignoring_the_delay_destabilizes(small, monkeypatch, capsys, tmp_path):
    """The command's summary has a line per delay-ignoring design (the tables of the small reproduction)."""
    import suspension_preview.commands.reproduce as reproduce_module
    from suspension_preview.commands.cli import main

    tables, _ = small
    monkeypatch.setattr(reproduce_module, "reproduce", lambda *args, **kwargs: tables)
    assert main(["reproduce", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for preview in IGNORING_PREVIEWS:
        line = f"  ignoring the delay (designed for 0 s, Tp = {preview:g} s): stable on every plant delay from 0 to 1 s"
        assert out.count(line + "\n") == 2  # once per reading
