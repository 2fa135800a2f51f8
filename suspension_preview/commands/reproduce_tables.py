"""The reproduction's report: ``tables.json``'s tables from the stored rows of the paper sweep, and Figure 2.

The paper sweep (``scenarios/sweeps/paper_reproduction.toml``) names its parts ``<reading>-<what>``:
``<reading>-table1`` ... ``<reading>-table4_ignoring`` (a table's rows are the cells of its parts in
order), ``<reading>-bump``, ``<reading>-bump_seeds``, ``<reading>-first_unstable``, and ``passive`` and
``passive_bump``, shared by the readings. :func:`roles` finds them; :func:`fill` turns the rows the
cells stored (:mod:`.store`) into the tables, the same ones in any executor, and stops at the first row
whose cells are not stored (an interrupted reproduction keeps the rows before it).
"""

import numpy as np

from ..common.errors import ScenarioError
from ..core.signals import PASSIVE_SIGNALS, PERFORMANCE
from ..reports import plots
from ..sweeps.paper_cells import PAYLOAD

TABLES = ("table1", "table2", "table3", "table4")
#: The peaks Figure 2 compares; the paper's text gives no force peak for it (ours is shown, not judged).
FIGURE2_SIGNALS = ("body_acceleration", "tire_deflection")
SHARED_PARTS = ("passive", "passive_bump")


def roles(sweep, reading_names, paper):
    """The cells of the paper sweep by what the report takes them for: ``("passive",)`` and
    ``("passive_bump",)`` one cell each; per reading ``(name, table)`` the cells of the table's rows in the
    paper's order, ``(name, "bump")`` and ``(name, "bump_seeds")`` one cell, ``(name, "first_unstable")``
    its cells. Raises :class:`ScenarioError` when a table's cells are not the paper's rows."""
    out = {}
    for cell in sweep.cells():
        if cell.part in SHARED_PARTS:
            out.setdefault((cell.part,), []).append(cell)
            continue
        name, _, what = cell.part.partition("-")
        what = what.partition("_")[0] if what.startswith("table") else what
        out.setdefault((name, what), []).append(cell)
    for name in reading_names:
        for table in TABLES:
            cells, rows = out.get((name, table), []), paper[table]
            keys = ("controller.preview", "plant.delay", "controller.delay")
            if [tuple(c.values[k] for k in keys) for c in cells] != \
                    [(r["preview"], r["delay"], r["delay"] if r["design"] == "delay-aware" else 0.0) for r in rows]:
                raise ScenarioError(f"{sweep.source}: the parts {name}-{table}* must hold the {len(rows)} rows of "
                                    f"the paper's {table} in order ({', '.join(keys)})")
    return out


def reference(cells):
    """The Tp = 0 row of a table's cells, whose J is the relative index's 100 %."""
    return next(c for c in cells if c.values["controller.preview"] == 0.0)


def _signals(figures, prefix, signals):
    return {s: figures[f"{prefix}{s}"] for s in signals}


def _band(figures, signals):
    """``peak_median`` and ``peak_band`` (signal -> [5 %, 95 %]) of a cell's figures."""
    return {"peak_median": _signals(figures, "peak_median_", signals),
            "peak_band": {s: [figures[f"peak_p5_{s}"], figures[f"peak_p95_{s}"]] for s in signals}}


def _ours(figures, signals):
    """A row's or the passive car's ``peak``, ``peak_median``, ``peak_band`` and ``rms``."""
    return {"peak": _signals(figures, "peak_", signals), **_band(figures, signals),
            "rms": _signals(figures, "rms_", signals)}


def _inside(paper, ours):
    return {s: (ours["peak_band"][s][0] <= v <= ours["peak_band"][s][1]) for s, v in paper.items()
            if s in ours["peak_band"]}


def fill(tables, sweep, chosen, done, paper, chosen_readings, out_dir):
    """Fill ``tables`` from ``done`` (cell index -> (figures, seconds)); ``chosen`` is :func:`roles`' cells of
    the rows asked for (``(reading, table)`` -> the paper's row indices). Draws ``figure2.png`` into ``out_dir``
    when the bump tests are there."""
    cells = chosen["cells"]
    figures = {i: f for i, (f, _) in done.items()}
    passive = cells[("passive",)][0].index
    if passive not in figures:
        return
    tables["passive"] = {**_ours(figures[passive], PASSIVE_SIGNALS), "paper": {"peak": paper["passive"]}}
    tables["passive"]["inside_band"] = _inside(paper["passive"], tables["passive"])
    for reading, table, index in chosen["work"]:
        if not _row(tables["readings"][reading.name][table], cells[reading.name, table], index, paper[table][index],
                    figures, sweep):
            return
    if _figure2(tables, paper["figure2"], chosen_readings, out_dir, cells, figures, sweep):
        for reading in chosen_readings:
            margins = cells[reading.name, "first_unstable"]
            if any(c.index not in figures for c in margins):
                return
            tables["readings"][reading.name]["delay_ignoring_stability"] = [
                {"preview": c.values["controller.preview"], **figures[c.index]} for c in margins]


def _row(entries, cells, index, row, figures, sweep):
    """Append the ``index``-th row of a table (``cells``) to ``entries``; False if its cells are not stored."""
    cell = cells[index]
    needed = [cell] + ([reference(cells)] if "performance_index_percent" in row else [])
    if any(c.index not in figures for c in needed):
        return False
    ours = figures[cell.index]
    entry = {"preview": row["preview"], "delay": row["delay"], "design": row["design"],
             "lookahead": sweep.scenario(cell).controller.lookahead, **_ours(ours, PERFORMANCE),
             "stable": ours["stable"], "paper": {"peak": row["peak"]}}
    entry["inside_band"] = _inside(row["peak"], entry)
    if "performance_index_percent" in row:
        entry["performance_index_percent"] = 100.0 * ours["performance_index"] / figures[needed[1].index][
            "performance_index"]
        entry["paper"]["performance_index_percent"] = row["performance_index_percent"]
    entries.append(entry)
    return True


def _percentile_of(samples, value):
    """The share of ``samples`` at or below ``value`` (%): where ``value`` sits in their distribution."""
    return 100.0 * float(np.mean(samples <= value))


def _figure2(tables, paper, chosen_readings, out_dir, cells, figures, sweep):
    """The bump test co-simulated, passive and in each reading: its peaks and ``figure2.png``; False if
    its cells are not all stored."""
    needed = [cells[("passive_bump",)][0]] + [cells[r.name, what][0] for r in chosen_readings
                                               for what in ("bump", "bump_seeds")]
    if any(c.index not in figures for c in needed):
        return False
    passive = figures[needed[0].index]
    passive_peak = {k: passive[f"peak_{k}"] for k in FIGURE2_SIGNALS}
    sc = sweep.scenario(needed[0])
    tables["figure2"] = {"design_delay": sc.controller.delay, "plant_delay": sc.true_delay,
                         "preview": sc.controller.preview, "passive_peak": passive_peak,
                         "paper": {k: paper[k] for k in ("passive_peak", "controlled_peak", "reduction_percent")}}
    runs = {}
    for reading in chosen_readings:
        run = figures[cells[reading.name, "bump"][0].index]
        runs[reading.name] = run[PAYLOAD]["run"]
        peak = _signals(run, "peak_", PERFORMANCE)
        band = figures[cells[reading.name, "bump_seeds"][0].index]
        seeds = {k: np.array(v) for k, v in band[PAYLOAD]["peaks"].items()}
        ours = _band(band, PERFORMANCE)
        tables["figure2"]["seeds"] = band["seeds"]
        tables["readings"][reading.name]["figure2"] = {
            "controlled_peak": peak,
            "reduction_percent": {k: 100.0 * (1.0 - peak[k] / passive_peak[k]) for k in FIGURE2_SIGNALS},
            "peak_median": ours["peak_median"], "peak_band": ours["peak_band"],
            "inside_band": {k: ours["peak_band"][k][0] <= paper["controlled_peak"][k] <= ours["peak_band"][k][1]
                            for k in FIGURE2_SIGNALS},
            "paper_percentile": {k: _percentile_of(seeds[k], paper["controlled_peak"][k]) for k in FIGURE2_SIGNALS},
            "run_percentile": {k: _percentile_of(seeds[k], peak[k]) for k in FIGURE2_SIGNALS},
        }
    plots.result_histories(out_dir / "figure2.png",
                           {f"{r.label} (rho4 = {r.control_force_weight:g})": runs[r.name] for r in chosen_readings},
                           passive[PAYLOAD]["run"], plots.loop_title("Figure 2, bump at 10 m/s", sc.controller.delay,
                                                                   sc.true_delay, sc.controller.preview))
    return True
