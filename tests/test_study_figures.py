"""The figures of the reproduction in docs/study.md are the computed ones (a figure that drifts fails here).

The relative index is analytic (J of eq. 51), so its figures are checked in the default run; the peak
counts need the full reproduction (1000 seeds, about 1.5 minutes on two cores) and are checked with
``-m stress``.
"""

from pathlib import Path

import pytest

from suspension_preview.commands.reproduce import paper_values, readings
from suspension_preview.core.lqg import design

#: The page of the manual that quotes the reproduction's figures (typed once, there).
STUDY = (Path(__file__).resolve().parents[1] / "docs" / "study.md").read_text()


def _relative_index(reading, table):
    """(Tp, ours %, paper %) of every row of ``table`` (Table 1 or 2) in ``reading``."""
    out = []
    for row in paper_values()[table]:
        ours = design(reading.scenario(row)).performance_index
        reference = design(reading.scenario(row, preview=0.0)).performance_index
        out.append((row["preview"], 100.0 * ours / reference, row["performance_index_percent"]))
    return out


def _text(value, digits):
    return f"{value:.{digits}f}"


def test_the_as_printed_saturation_level():
    """"saturates at X % (Table 1, ...) and Y % (Table 2, ...)": each table's index at its longest preview."""
    printed, _ = readings()
    level = [_relative_index(printed, t)[-1][1] for t in ("table1", "table2")]
    assert (f"saturates at {_text(level[0], 1)} % (Table 1, Tp = 0.6 s) and {_text(level[1], 1)} % (Table 2, "
            f"Tp = 1 s) instead of the paper's 65 %") in " ".join(STUDY.split())


def test_the_calibrated_offsets():
    """"within X points of the paper (Table 1: Y)": the largest offsets over the cells with Tp > 0."""
    _, calibrated = readings()
    offsets = {t: max(abs(ours - paper) for tp, ours, paper in _relative_index(calibrated, t) if tp > 0)
               for t in ("table1", "table2")}
    both = max(offsets.values())
    assert (f"lies within {_text(both, 1)} points of the paper (Table 1: {_text(offsets['table1'], 1)})"
            in " ".join(STUDY.split()))


@pytest.mark.stress
def test_the_peak_counts_of_the_full_reproduction(tmp_path, fmu_dir):
    """Every in-band count docs/study.md quotes, from a full reproduction (the default 1000 seeds)."""
    from suspension_preview.commands.reproduce import default_jobs, reproduce

    check_peak_counts(reproduce(tmp_path / "paper", fmu_dir=fmu_dir, jobs=default_jobs()))


def check_peak_counts(tables):
    """docs/study.md's in-band counts and Figure 2 medians against ``tables`` (a full reproduction's tables.json)."""
    printed, calibrated = (tables["readings"][n] for n in ("as_printed", "calibrated"))
    text = " ".join(STUDY.split())

    def count(reading, table, signal):
        return reading["in_band"][table][signal]["inside"]

    force = [sum(count(r, t, "control_force") for t in ("table1", "table2")) for r in (printed, calibrated)]
    assert f"({force[0]} of 20 inside as printed, {force[1]} of 20 calibrated)" in text
    assert (f"Table 3 ({count(printed, 'table3', 'control_force')} to "
            f"{count(calibrated, 'table3', 'control_force')} of 18)") in text
    for table, signal, words in (("table2", "suspension_travel", "Table 2's travel"),
                                 ("table3", "suspension_travel", "Table 3's travel"),
                                 ("table3", "body_acceleration", "Table 3's acceleration"),
                                 ("table4", "body_acceleration", "Table 4's acceleration")):
        total = calibrated["in_band"][table][signal]["total"]
        assert f"{words} ({count(printed, table, signal)} to {count(calibrated, table, signal)} of {total})" in text
    peak = {r: tables["readings"][r]["figure2"]["peak_median"]["body_acceleration"] for r in tables["readings"]}
    assert (f"median of {tables['figure2']['seeds']} noise seeds: {peak['calibrated']:.2f} against the paper's "
            f"3.53 m/s^2; {peak['as_printed']:.2f} as printed") in text
