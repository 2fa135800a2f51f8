"""The reproduction's report: the paper's conclusions checked on our numbers, ``report.md`` and its files.

:func:`write` takes the tables :func:`~.reproduce.reproduce` computed (both readings of the paper)
and writes ``tables.json``, ``report.md`` and the plots beside it. Signal names and units come from
:mod:`.signals`; the tables print travel and tire deflection in cm and use the paper's symbols.

The account of the gap between the paper and the as-printed reading rests on numbers the tests
pin (``tests/test_paper_conventions.py``, on the analytic index): the per-sample variance
conventions of the noises (27 combinations), a sampled cost, the q34 of the paper's print,
weights in cm and a delay one sample longer all leave Table 1 at least 16 points from the
paper; the sensor noise hardly moves the index while the Tp = 0 design has the look-ahead
sensor. What the calibrated reading changes is computed here from the tables.
"""

from pathlib import Path

from ..core.signals import PASSIVE_SIGNALS, PERFORMANCE
from . import plots
from .files import write_json
from .paper_discussion import discussion
from .paper_labels import ACCELERATION, DISPLAY, TITLES, table_unit

#: How close to the paper a relative-index cell must be to count as reproduced (points).
INDEX_TOLERANCE = 2.0


def write(out_dir, tables, paper):
    """Write ``tables.json``, the plots and ``report.md`` into ``out_dir``.

    Parameters
    ----------
    out_dir : path
    tables : dict
        What :func:`~.reproduce.reproduce` computed, with its ``claims``.
    paper : dict
        The paper's values (:func:`~.reproduce.paper_values`).
    """
    out_dir = Path(out_dir)
    write_json(out_dir / "tables.json", tables)
    plots.performance_index(out_dir / "performance_index.png", tables, paper)
    if tables["passive"] is not None:
        plots.rms_against_delay(out_dir / "rms_against_delay.png", tables)
    (out_dir / "report.md").write_text(markdown(tables))


def in_band_counts(reading, passive=None):
    """How many paper values each table of a reading reproduces, per quantity.

    Returns ``{table: {signal: {"inside": k, "total": n}, "all": {...}}}`` for the peaks inside the
    90 % band and, for Tables 1-2, ``performance_index_percent``: ``{"within": k, "total": n,
    "tolerance": points, "largest_offset": points, "excludes": "Tp = 0"}`` over the cells with Tp > 0
    (a Tp = 0 cell is the reference, 100 % by construction); ``passive`` (the shared row) when given.
    """
    out = {}
    entries = {table: reading[table] for table in TITLES}
    if passive is not None:
        entries = {"passive": [passive], **entries}
    for table, rows in entries.items():
        counts = {}
        for signal in PERFORMANCE:
            marks = [r["inside_band"][signal] for r in rows if signal in r["inside_band"]]
            if marks:
                counts[signal] = {"inside": sum(marks), "total": len(marks)}
        counts["all"] = {"inside": sum(c["inside"] for c in counts.values()),
                         "total": sum(c["total"] for c in counts.values())}
        # A Tp = 0 cell is its own reference, 100 % by construction in the paper and here: not counted.
        offsets = [abs(r["performance_index_percent"] - r["paper"]["performance_index_percent"])
                   for r in rows if "performance_index_percent" in r and r["preview"] > 0]
        if offsets:
            counts["performance_index_percent"] = {"within": sum(o <= INDEX_TOLERANCE for o in offsets),
                                                   "total": len(offsets), "tolerance": INDEX_TOLERANCE,
                                                   "largest_offset": max(offsets), "excludes": "Tp = 0"}
        out[table] = counts
    return out


def claims(tables):
    """The paper's conclusions, each checked on our numbers: a list of {claim, holds, evidence}.

    ``tables`` holds ``passive`` and the four tables of one reading.
    """
    out = []
    if tables["passive"] is None:
        return out
    passive_rms = tables["passive"]["rms"]["body_acceleration"]
    for table in ("table1", "table2"):
        rows = sorted(tables[table], key=lambda r: r["preview"])
        if len(rows) < 3:
            continue
        pi = [r["performance_index_percent"] for r in rows]
        monotone = all(b <= a + 1e-9 for a, b in zip(pi, pi[1:]))
        tail = pi[-2] - pi[-1]
        out.append({"claim": f"preview helps and saturates ({table}, delay {rows[0]['delay']:g} s)",
                    "holds": monotone and tail < 1.0,
                    "evidence": f"index {pi[0]:.0f} % at Tp = 0 falls to {pi[-1]:.1f} % at Tp = {rows[-1]['preview']:g} s, "
                                f"never rising; the last step changes it by {tail:.2f} points"})
        delay = rows[0]["delay"]
        short = [r for r in rows if 0 < r["preview"] < delay]
        cover = [r for r in rows if r["preview"] >= delay]
        if short and cover:
            s, c = short[-1], cover[0]
            gain_short, gain_cover = 100.0 - s["performance_index_percent"], 100.0 - c["performance_index_percent"]
            # The step: going from the last preview short of the delay to one that covers it gains
            # more than all the shorter previews did together.
            out.append({"claim": f"the preview pays once Tp >= delay ({table}, delay {delay:g} s; a reading of "
                                 f"the paper's tables, not a conclusion its text states)",
                        "holds": gain_cover - gain_short > gain_short,
                        "evidence": f"Tp = {s['preview']:g} s lowers the index by {gain_short:.1f} points, "
                                    f"Tp = {c['preview']:g} s by {gain_cover:.1f}"})
    for table in ("table3", "table4"):
        worse = [r for r in tables[table] if r["design"] == "delay-ignoring" and r["delay"] >= 0.3]
        for r in worse:
            aware = next((a for a in tables[table] if a["design"] == "delay-aware" and a["delay"] == r["delay"]), None)
            holds = r["rms"]["body_acceleration"] > passive_rms and (
                aware is None or aware["rms"]["body_acceleration"] < passive_rms)
            out.append({"claim": f"ignoring a {r['delay']:g} s delay makes the active car worse than the passive one "
                                 f"(Tp = {r['preview']:g} s)",
                        "holds": holds,
                        "evidence": f"RMS body acceleration {r['rms']['body_acceleration']:.3f} {ACCELERATION} (delay ignored)"
                                    + (f", {aware['rms']['body_acceleration']:.3f} (delay-aware)" if aware else "")
                                    + f", passive {passive_rms:.3f}"})
    ign = {(t, r["delay"]): r for t in ("table3", "table4") for r in tables[t] if r["design"] == "delay-ignoring"}
    for delay in sorted({d for _, d in ign}):
        short, long_ = ign.get(("table3", delay)), ign.get(("table4", delay))
        if short and long_ and delay >= 0.2:
            ratio = long_["rms"]["body_acceleration"] / short["rms"]["body_acceleration"]
            out.append({"claim": f"a longer preview does not rescue a design that ignores a {delay:g} s delay",
                        "holds": ratio > 0.95,
                        "evidence": f"RMS body acceleration {short['rms']['body_acceleration']:.3f} {ACCELERATION} at Tp = 0.1 s, "
                                    f"{long_['rms']['body_acceleration']:.3f} at Tp = 0.3 s"})
    return out


def _cell(entry, signal):
    _, scale, digits = DISPLAY[signal]
    paper = entry["paper"]["peak"].get(signal)
    if signal not in entry["peak"]:
        return "–"
    lo, hi = (scale * v for v in entry["peak_band"][signal])
    text = (f"{scale * entry['peak'][signal]:.{digits}f} · {scale * entry['peak_median'][signal]:.{digits}f} "
            f"[{lo:.{digits}f}, {hi:.{digits}f}] · {scale * entry['rms'][signal]:.{digits}f}")
    if paper is not None:
        mark = "in" if entry["inside_band"][signal] else "**out**"
        text = f"{scale * paper:.{digits}f} ({mark}) ‖ " + text
    return text


def _header(signals):
    return " | ".join(f"{DISPLAY[s][0]} ({table_unit(s)})" for s in signals)


def _band_cell(entry, signal, extra_digits=0):
    """``median [lo, hi]`` of one reading's cell (or Figure 2's peaks over the seeds), with the paper value's
    verdict."""
    _, scale, digits = DISPLAY[signal]
    digits += extra_digits
    lo, hi = (scale * v for v in entry["peak_band"][signal])
    mark = "in" if entry["inside_band"][signal] else "**out**"
    return f"{scale * entry['peak_median'][signal]:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}] {mark}"


def _count(c):
    return f"{c['inside']}/{c['total']}"


def _readings_intro(t):
    lines = ["Two readings of the paper, side by side:", ""]
    for name, r in t["readings"].items():
        zero = ("keeps the look-ahead sensor (which then reads w1(k) itself)" if r["lookahead_at_zero_preview"]
                else "is the delay-aware LQG without a look-ahead sensor (two measured outputs, the road rate as "
                     "process noise)")
        fitted = ("" if r["lookahead_at_zero_preview"] else
                  " This rho4 is not the paper's (it prints 1e-4): it was fitted to the relative performance index "
                  "of Tables 1 and 2, so those index cells are not a test of this reading; the quantities that were "
                  "not fitted (the peaks, Figure 2) are.")
        lines.append(f"- **{r['label']}**: rho4 = {r['control_force_weight']:g} 1/N²; a Tp = 0 row {zero}.{fitted}")
    return lines + ["", "A peak cell reads: median of the 10 s peak over "
                    f"{t['seeds']} seeds [{t['band_percentiles'][0]:g} %, {t['band_percentiles'][1]:g} % band], and "
                    "whether the paper's value lies inside (in) or outside (**out**) that band. Peaks at the "
                    "sampling instants; travel and tire deflection in cm as in the paper. The single co-simulated "
                    "run and the steady-state RMS of each cell are in the details at the end and in tables.json.", ""]


def _closeness(t):
    """The summary table: per reading, the index offsets and the in-band counts of each table."""
    names = list(t["readings"])
    readings = [t["readings"][n] for n in names]
    lines = ["## How close each reading comes", "",
             "| | " + " | ".join(r["label"] for r in readings) + " |", "|" + " --- |" * (len(readings) + 1)]
    for table in ("table1", "table2"):
        cells = []
        for r in readings:
            c = r["in_band"][table].get("performance_index_percent")
            cells.append(f"{c['within']} of {c['total']} within {c['tolerance']:g} points, largest offset "
                         f"{c['largest_offset']:.1f}" if c else "–")
        lines.append(f"| {TITLES[table].split(':')[0]}: relative index (cells with Tp > 0) | " + " | ".join(cells)
                     + " |")
    for table in TITLES:
        cells = []
        for r in readings:
            c = r["in_band"][table]
            cells.append(" · ".join(_count(c[s]) for s in PERFORMANCE if s in c) or "–")
        lines.append(f"| {TITLES[table].split(':')[0]}: peaks in band ({' · '.join(DISPLAY[s][0] for s in PERFORMANCE)})"
                     " | " + " | ".join(cells) + " |")
    force = [sum(r["in_band"][tb].get("control_force", {"inside": 0})["inside"] for tb in ("table1", "table2"))
             for r in readings]
    total = sum(readings[0]["in_band"][tb].get("control_force", {"total": 0})["total"] for tb in ("table1", "table2"))
    lines.append(f"| Tables 1-2: force peaks in band | " + " | ".join(f"{k} of {total}" for k in force) + " |")
    if t["figure2"] is not None and all(r["figure2"] for r in readings):
        k = "body_acceleration"
        banded = "peak_band" in readings[0]["figure2"]
        lines.append(f"| Figure 2: controlled z̈s peak (paper {t['figure2']['paper']['controlled_peak'][k]:.3f} "
                     f"{table_unit(k)})" + (f"; one run, and median [band] over {t['figure2']['seeds']} seeds" if banded
                                       else "") + " | "
                     + " | ".join(f"{r['figure2']['controlled_peak'][k]:.3f}"
                                  + (f"; {_band_cell(r['figure2'], k, 1)}" if banded else "") for r in readings) + " |")
    return lines + [""]


def _side_by_side(t, table):
    """One paper table: the paper's value and each reading's band, cell by cell."""
    names = list(t["readings"])
    rows = [t["readings"][n][table] for n in names]
    if not any(rows):
        return []
    labels = [t["readings"][n]["label"] for n in names]
    pi = table in ("table1", "table2")
    first = "Tp (s)" if pi else "delay (s)"
    head = [first, "design"]
    if pi:
        head.append("index % paper · " + " · ".join(labels))
    for signal in PERFORMANCE:
        head += [f"{DISPLAY[signal][0]} ({table_unit(signal)}) paper"] + [f"{label}" for label in labels]
    lines = [f"## {TITLES[table]}", "", "| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for i in range(max(len(r) for r in rows)):
        entries = [r[i] if i < len(r) else None for r in rows]  # a reading cut short has fewer rows
        ref = next(e for e in entries if e)
        cells = [f"{(ref['preview'] if pi else ref['delay']):g}", ref["design"]]
        if pi:
            cells.append(f"{ref['paper']['performance_index_percent']:.0f} · "
                         + " · ".join(f"{e['performance_index_percent']:.1f}" if e else "–" for e in entries))
        for signal in PERFORMANCE:
            _, scale, digits = DISPLAY[signal]
            cells.append(f"{scale * ref['paper']['peak'][signal]:.{digits}f}")
            cells += [_band_cell(e, signal) if e else "–" for e in entries]
        lines.append("| " + " | ".join(cells) + " |")
    counts = " · ".join(f"{label}: {t['readings'][n]['in_band'][table]['all']['inside']} of "
                        f"{t['readings'][n]['in_band'][table]['all']['total']}" for n, label in zip(names, labels))
    return lines + ["", f"Paper peaks inside our 90 % band: {counts}.", ""]


def _details(t, name):
    """A reading's tables in full: paper (verdict) ‖ co-simulated run · median [band] · RMS."""
    r = t["readings"][name]
    lines = [f"### {r['label']}", ""]
    for table, title in TITLES.items():
        rows = r[table]
        if not rows:
            continue
        pi = table in ("table1", "table2")
        first = "Tp (s)" if pi else "delay (s)"
        head = f"| {first} | design | " + ("index % paper / ours | " if pi else "") + _header(PERFORMANCE) + " |"
        lines += [f"#### {title}", "", head, "|" + " --- |" * (head.count("|") - 1)]
        for e in rows:
            cells = [f"{(e['preview'] if pi else e['delay']):g}", e["design"]]
            if pi:
                cells.append(f"{e['paper']['performance_index_percent']:.0f} / {e['performance_index_percent']:.1f}")
            cells += [_cell(e, s) for s in PERFORMANCE]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def _figure2(t):
    f = t["figure2"]
    readings = [r for r in t["readings"].values() if r["figure2"]]
    lines = ["## Figure 2: " + plots.loop_title("the bump at 10 m/s", f["design_delay"], f["plant_delay"], f["preview"]),
             "", "![Figure 2](figure2.png)", "",
             "| peak | paper | " + " | ".join(r["label"] for r in readings) + " |", "|" + " --- |" * (len(readings) + 2)]
    for k in FIGURE2:
        symbol, scale, digits = DISPLAY[k]
        unit = table_unit(k)
        lines.append(f"| passive {symbol} ({unit}) | {scale * f['paper']['passive_peak'][k]:.{digits + 1}f} | "
                     + " | ".join(f"{scale * f['passive_peak'][k]:.{digits + 1}f}" for _ in readings) + " |")
        lines.append(f"| controlled {symbol} ({unit}) | {scale * f['paper']['controlled_peak'][k]:.{digits + 1}f} | "
                     + " | ".join(f"{scale * r['figure2']['controlled_peak'][k]:.{digits + 1}f}" for r in readings) + " |")
        lines.append(f"| reduction of {symbol} | {f['paper']['reduction_percent'][k]:.0f} % | "
                     + " | ".join(f"{r['figure2']['reduction_percent'][k]:.1f} %" for r in readings) + " |")
        if "peak_band" in readings[0]["figure2"]:
            lines.append(f"| controlled {symbol}: median [band] over {f['seeds']} seeds, the paper's value | "
                         f"{scale * f['paper']['controlled_peak'][k]:.{digits + 1}f} | "
                         + " | ".join(_band_cell(r["figure2"], k, 1) for r in readings) + " |")
    k = "control_force"
    lines.append(f"| controlled {DISPLAY[k][0]} ({table_unit(k)}) | not given in the text | "
                 + " | ".join(f"{r['figure2']['controlled_peak'][k]:.0f}" for r in readings) + " |")
    lines += ["", "The paper's text gives no force peak for Figure 2, so ours are shown and not judged."]
    if "peak_band" in readings[0]["figure2"]:
        lines += ["", f"The bump is the same in every run; only the sensor and look-ahead noise differ. So the "
                  f"passive peaks are exact, and the controlled ones are judged against their "
                  f"{t['band_percentiles'][0]:g}-{t['band_percentiles'][1]:g} % band over {f['seeds']} noise seeds, "
                  f"not against the one co-simulated run above: "
                  + "; ".join(_figure2_percentiles(r) for r in readings) + "."]
    return lines + [""]


def _figure2_percentiles(r):
    """Where the paper's value and the co-simulated run sit among a reading's Figure 2 peaks over the seeds."""
    f = r["figure2"]
    parts = [f"{DISPLAY[k][0]}: the paper's value at percentile {f['paper_percentile'][k]:.1f}, our run's at "
             f"{f['run_percentile'][k]:.1f}" for k in FIGURE2]
    return f"{r['label']}, " + ", ".join(parts)


def markdown(t):
    """The report: both readings side by side, the figures, and a discussion driven by the numbers."""
    lines = ["# Song & Xu (2013) reproduced", ""] + _readings_intro(t)
    if not t["complete"]:
        lines += [f"**Incomplete**: {t['reason']}. The rows below are those computed before it stopped.", ""]
    p = t["passive"]
    if p is None:
        return "\n".join(lines)
    lines += _closeness(t)
    lines += ["## Passive car (the tables' uncontrolled row, the same in both readings)", "",
              "Paper (whether it lies in our band) ‖ our co-simulated 10 s run · median of the 10 s peak [band] · "
              "steady-state RMS.", "",
              f"| {_header(PASSIVE_SIGNALS)} |", "|" + " --- |" * len(PASSIVE_SIGNALS),
              "| " + " | ".join(_cell(p, s) for s in PASSIVE_SIGNALS) + " |", ""]
    for table in TITLES:
        lines += _side_by_side(t, table)
    if t["figure2"] is None:
        lines += ["Figure 2 was not reached.", ""]
    else:
        lines += _figure2(t)
    lines += ["![relative performance index](performance_index.png)", "",
              "![RMS body acceleration against delay](rms_against_delay.png)", ""]
    lines += discussion(t)
    lines += ["## Details per reading", "",
              "Every cell reads: **paper** (whether it lies in our band) ‖ our co-simulated 10 s run · median of the "
              "10 s peak [band] · steady-state RMS.", ""]
    for name in t["readings"]:
        lines += _details(t, name)
    return "\n".join(lines)


#: The peaks Figure 2 compares with the paper (its text gives no force peak).
FIGURE2 = ("body_acceleration", "tire_deflection")
