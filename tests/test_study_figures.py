"""The reproduction's report shipped in the manual (docs/study/report.md and its figures) is the one the code writes,
and docs/study.md's verdicts hold on its numbers (a figure that drifts fails here).

The relative index is analytic (J of eq. 51), so the report's index figures are checked in the default run; the
peaks need the full reproduction (1000 seeds, under a minute on two cores), which is compared with the shipped
report byte for byte under ``-m stress``.
"""

from pathlib import Path

import pytest

from suspension_preview.commands.reproduce import paper_values, readings
from suspension_preview.core.lqg import design

DOCS = Path(__file__).resolve().parents[1] / "docs"
#: The report as ``suspension-preview reproduce`` writes it, and the files it shows.
STUDY = DOCS / "study"
SHIPPED = ("report.md", "figure2.png", "performance_index.png", "rms_against_delay.png")
REGENERATE = "run suspension-preview reproduce --out /tmp/paper and copy its report.md and *.png into docs/study/"
#: How close to the paper a relative-index cell must be to count as reproduced (points), as the report counts.
TOLERANCE = 2.0


def _relative_index(reading, table):
    """(Tp, ours %, paper %) of every row of ``table`` (Table 1 or 2) in ``reading``."""
    out = []
    for row in paper_values()[table]:
        ours = design(reading.scenario(row)).performance_index
        reference = design(reading.scenario(row, preview=0.0)).performance_index
        out.append((row["preview"], 100.0 * ours / reference, row["performance_index_percent"]))
    return out


@pytest.fixture(scope="module")
def indices():
    """{table: [(Tp, as printed %, calibrated %, paper %)]} for Tables 1 and 2."""
    printed, calibrated = readings()
    out = {}
    for table in ("table1", "table2"):
        rows = zip(_relative_index(printed, table), _relative_index(calibrated, table))
        out[table] = [(tp, ours_p, ours_c, paper) for (tp, ours_p, paper), (_, ours_c, _) in rows]
    return out


def test_every_index_cell_of_the_shipped_report_is_the_computed_one(indices):
    """Each row of Tables 1-2 in the report: ``| Tp | delay-aware | paper · as printed · calibrated |``."""
    report = (STUDY / "report.md").read_text(encoding="utf-8")
    for table, rows in indices.items():
        assert len(rows) >= 9
        for tp, ours_p, ours_c, paper in rows:
            assert f"| {tp:g} | delay-aware | {paper:g} · {ours_p:.1f} · {ours_c:.1f} |" in report, (table, tp)


def test_the_shipped_reports_closeness_lines_are_the_computed_ones(indices):
    """The first table's index lines: cells with Tp > 0 within 2 points of the paper, and the largest offset."""
    report = (STUDY / "report.md").read_text(encoding="utf-8")
    for table, rows in indices.items():
        cells = []
        for column in (1, 2):  # as printed, calibrated
            offsets = [abs(row[column] - row[3]) for row in rows if row[0] > 0]
            within = sum(offset <= TOLERANCE for offset in offsets)
            cells.append(f"{within} of {len(offsets)} within 2 points, largest offset {max(offsets):.1f}")
        line = f"| Table {table[-1]}: relative index (cells with Tp > 0) | {cells[0]} | {cells[1]} |"
        assert line in report, (line, REGENERATE)


def test_the_study_pages_index_verdicts_hold(indices):
    """docs/study.md: the as-printed index saturates below the paper's 65 %; calibrated, every Tp > 0 cell of
    Tables 1-2 lies within 2 points of the paper."""
    for rows in indices.values():
        assert rows[-1][3] == 65 and rows[-1][1] < 60
        assert all(abs(ours_c - paper) <= TOLERANCE for tp, _, ours_c, paper in rows if tp > 0)


@pytest.mark.stress
def test_a_full_reproduction_writes_the_shipped_report(tmp_path, fmu_dir):
    """The default reproduction (1000 seeds) writes docs/study/'s report and figures byte for byte, and
    docs/study.md's verdicts on the peaks hold on its tables."""
    from suspension_preview.commands.reproduce import default_jobs, reproduce

    tables = reproduce(tmp_path / "paper", fmu_dir=fmu_dir, jobs=default_jobs())
    for name in SHIPPED:
        assert (tmp_path / "paper" / name).read_bytes() == (STUDY / name).read_bytes(), (name, REGENERATE)
    check_peak_verdicts(tables)


def check_peak_verdicts(tables):
    """docs/study.md's sentences on the peaks, on ``tables`` (a full reproduction's tables.json)."""
    printed, calibrated = (tables["readings"][n] for n in ("as_printed", "calibrated"))

    def inside(reading, table, signal):
        return reading["in_band"][table][signal]["inside"]

    tables_1_to_4 = ("table1", "table2", "table3", "table4")
    assert all(inside(printed, t, "control_force") == 0 for t in tables_1_to_4)  # "no force peak ... as printed"
    assert all(inside(calibrated, t, "control_force") > 0 for t in tables_1_to_4)  # "move into the bands"
    for table, signal in (("table2", "suspension_travel"), ("table3", "suspension_travel"),
                          ("table3", "body_acceleration"), ("table4", "body_acceleration")):  # "move out"
        assert inside(calibrated, table, signal) < inside(printed, table, signal), (table, signal)
    figure2 = {name: tables["readings"][name]["figure2"] for name in ("as_printed", "calibrated")}
    assert figure2["calibrated"]["inside_band"]["body_acceleration"] is True
    assert figure2["as_printed"]["inside_band"]["body_acceleration"] is False
