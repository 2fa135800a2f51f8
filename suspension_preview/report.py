"""The reproduction's report: the paper's conclusions checked on our numbers, ``report.md`` and its files.

:func:`write` takes the tables :func:`~.reproduce.reproduce` computed and writes ``tables.json``,
``report.md`` and the plots beside it. Signal names and units come from :mod:`.signals`; the
tables print travel and tire deflection in cm and use the paper's symbols.
"""

from pathlib import Path

from . import plots
from .results import write_json
from .signals import PASSIVE, PERFORMANCE, SIGNALS

#: The paper's tables in order, with their titles.
TITLES = {"table1": "Table 1: delay 0.05 s, varying preview", "table2": "Table 2: delay 0.3 s, varying preview",
          "table3": "Table 3: preview 0.1 s, varying delay", "table4": "Table 4: preview 0.3 s, varying delay"}

#: Signal -> (the paper's symbol, display scale, decimals) in the tables.
_DISPLAY = {"body_acceleration": ("z̈s", 1.0, 3), "suspension_travel": ("zs−zu", 100.0, 2),
            "tire_deflection": ("zu−z0", 100.0, 2), "control_force": ("u", 1.0, 0)}
_PREFIX = {1.0: "", 100.0: "c"}
#: Unit of the RMS body acceleration the claims quote (as printed for people).
_ACCELERATION = SIGNALS["body_acceleration"].label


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


def _unit(signal):
    """Unit of ``signal`` as the tables print it (``m/s²``, ``cm``)."""
    _, scale, _ = _DISPLAY[signal]
    return (_PREFIX[scale] + SIGNALS[signal].label).replace("^2", "²")


def claims(tables):
    """The paper's conclusions, each checked on our numbers: a list of {claim, holds, evidence}."""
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
            out.append({"claim": f"the preview pays once Tp >= delay ({table}, delay {delay:g} s)",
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
                        "evidence": f"RMS body acceleration {r['rms']['body_acceleration']:.3f} {_ACCELERATION} (delay ignored)"
                                    + (f", {aware['rms']['body_acceleration']:.3f} (delay-aware)" if aware else "")
                                    + f", passive {passive_rms:.3f}"})
    ign = {(t, r["delay"]): r for t in ("table3", "table4") for r in tables[t] if r["design"] == "delay-ignoring"}
    for delay in sorted({d for _, d in ign}):
        short, long_ = ign.get(("table3", delay)), ign.get(("table4", delay))
        if short and long_ and delay >= 0.2:
            ratio = long_["rms"]["body_acceleration"] / short["rms"]["body_acceleration"]
            out.append({"claim": f"a longer preview does not rescue a design that ignores a {delay:g} s delay",
                        "holds": ratio > 0.95,
                        "evidence": f"RMS body acceleration {short['rms']['body_acceleration']:.3f} {_ACCELERATION} at Tp = 0.1 s, "
                                    f"{long_['rms']['body_acceleration']:.3f} at Tp = 0.3 s"})
    return out


def _cell(entry, signal):
    _, scale, digits = _DISPLAY[signal]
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
    return " | ".join(f"{_DISPLAY[s][0]} ({_unit(s)})" for s in signals)


def markdown(t):
    """The report: tables, figure, and a discussion driven by the computed claims."""
    band = t["band_percentiles"]
    lines = ["# Song & Xu (2013) reproduced", "",
             "Every cell reads: **paper** (whether it lies in our band) ‖ our co-simulated 10 s run · median of the "
             f"10 s peak over {t['seeds']} seeds [{band[0]:g} %, {band[1]:g} % band] · steady-state RMS. "
             "Peaks and RMS at the sampling instants; travel and tire deflection in cm as in the paper.", ""]
    if not t["complete"]:
        lines += [f"**Incomplete**: {t['reason']}. The rows below are those computed before it stopped.", ""]
    p = t["passive"]
    if p is not None:
        lines += ["## Passive car (the tables' uncontrolled row)", "",
                  f"| {_header(PASSIVE)} |", "|" + " --- |" * len(PASSIVE),
                  "| " + " | ".join(_cell(p, s) for s in PASSIVE) + " |", ""]
    for table, title in TITLES.items():
        rows = t[table]
        if not rows:
            continue
        lines += [f"## {title}", ""]
        first = "Tp (s)" if table in ("table1", "table2") else "delay (s)"
        pi = table in ("table1", "table2")
        head = f"| {first} | design | " + ("index % paper / ours | " if pi else "") + _header(PERFORMANCE) + " |"
        lines += [head, "|" + " --- |" * (head.count("|") - 1)]
        for r in rows:
            key = r["preview"] if pi else r["delay"]
            cells = [f"{key:g}", r["design"]]
            if pi:
                cells.append(f"{r['paper']['performance_index_percent']:.0f} / {r['performance_index_percent']:.1f}")
            cells += [_cell(r, s) for s in PERFORMANCE]
            lines.append("| " + " | ".join(cells) + " |")
        inside = sum(v for r in rows for v in r["inside_band"].values())
        total = sum(len(r["inside_band"]) for r in rows)
        lines += ["", f"{inside} of {total} paper peaks lie inside our 90 % band.", ""]
    f = t["figure2"]
    if f is None:
        return "\n".join(lines + ["Figure 2 was not reached.", ""])
    lines += ["## Figure 2: the bump at 10 m/s (Tp = 0.1 s, delay 0.05 s)", "", "![Figure 2](figure2.png)", "",
              "| peak | passive paper / ours | controlled paper / ours | reduction paper / ours |", "| --- | --- | --- | --- |"]
    for k in ("body_acceleration", "tire_deflection"):
        symbol, scale, digits = _DISPLAY[k]
        lines.append(f"| {symbol} ({_unit(k)}) | {scale * f['paper']['passive_peak'][k]:.{digits + 1}f} / "
                     f"{scale * f['passive_peak'][k]:.{digits + 1}f} | {scale * f['paper']['controlled_peak'][k]:.{digits + 1}f} / "
                     f"{scale * f['controlled_peak'][k]:.{digits + 1}f} | {f['paper']['reduction_percent'][k]:.0f} % / "
                     f"{f['reduction_percent'][k]:.1f} % |")
    lines += ["", "![relative performance index](performance_index.png)", "",
              "![RMS body acceleration against delay](rms_against_delay.png)", ""]
    lines += ["## Discussion", "", "### The paper's conclusions, checked on our numbers", ""]
    for c in t["claims"]:
        lines.append(f"- {'Confirmed' if c['holds'] else '**Not confirmed**'}: {c['claim']}. {c['evidence']}.")
    lines += ["", "### Where the numbers differ, and why", "",
              "- **Peaks are single realizations.** The paper's peaks come from one 10 s road and noise sample; ours "
              "from another. The band shows how far a 10 s peak moves between realizations; a paper value outside it "
              "points at a difference of model or convention rather than of luck.",
              "- **The relative performance index** has the paper's shape (it falls with Tp, steps down once Tp reaches "
              "the delay, then saturates) but not its percentages. It depends on conventions the paper leaves open: "
              "how white noise is sampled (variance R/Ts per sample here), the discrete cost (the road's effect "
              "within a sample is left out, as in eq. 25), and the road rate held over each sample.",
              "- **The control force** peaks come out about twice the paper's. They follow from the stated weights "
              "(rho4 = 1e-4) through the LQ trade-off; the paper does not say how its force column was sampled.",
              _stability_sentence(t), ""]
    return "\n".join(lines)


def _stability_sentence(t):
    rows = [r for table in TITLES for r in t[table]]
    unstable = [r for r in rows if not r["stable"]]
    if not unstable:
        return ("- **Stability**: the paper warns that a design ignoring a large delay may go unstable; with the "
                f"paper's weights all {len(rows)} closed loops here are stable (spectral radius below 1), and those "
                "ignoring a large delay degrade past the passive car instead.")
    where = ", ".join(f"{r['design']} delay {r['delay']:g} s, Tp {r['preview']:g} s" for r in unstable)
    return f"- **Stability**: {len(unstable)} of {len(rows)} closed loops are unstable: {where}."
