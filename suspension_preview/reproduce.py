"""Reproduce the paper's Tables 1-4 and Figure 2 beside the published values.

The paper's peaks come from one 10 s random realization, so a single run of ours cannot match them
number for number. For every cell this gives: the peak of one co-simulated 10 s run (FMUs and master),
the median and the 90 % band of the 10 s peak over many seeds (the core's batched simulator, which the
co-simulation equals to rounding), and the steady-state RMS; each paper value is marked as inside or
outside the band. Every row of a given seed shares its road and noise samples (common random numbers).
"""

import json
import shutil
from importlib import resources
from pathlib import Path

import numpy as np

from . import plots
from .analysis import passive
from .lqg import design
from .fmi.build import DEFAULT_DIR
from .fmi.master import CosimError
from .fmi.system import cosimulate
from .metrics import SIGNALS
from .progress import Progress
from .results import write_json
from .run import run_scenario
from .scenario import Scenario, paper_bump
from .simulate import simulate
from .summary import design_summary

TABLES = ("table1", "table2", "table3", "table4")
BAND = (5.0, 95.0)  # percentiles of the 90 % band
ROAD_SEED0, NOISE_SEED0 = 1000, 5000


def paper_values():
    """The paper's numbers (SI units), transcribed once in ``data/paper_tables.json``."""
    return json.loads(resources.files("suspension_preview").joinpath("data/paper_tables.json").read_text())


def _scenario(row):
    design_delay = row["delay"] if row["design"] == "delay-aware" else 0.0
    return Scenario().replace(controller__delay=design_delay, controller__preview=row["preview"],
                              plant_delay=row["delay"])


def _peaks_band(peaks):
    return ({s: float(np.median(p)) for s, p in peaks.items()},
            {s: [float(np.percentile(p, BAND[0])), float(np.percentile(p, BAND[1]))] for s, p in peaks.items()})


class _Evaluator:
    """Evaluates (design delay, preview, plant delay) once, however many rows share it."""

    def __init__(self, seeds, fmu_dir):
        self.road_seeds = [ROAD_SEED0 + i for i in range(seeds)]
        self.noise_seeds = [NOISE_SEED0 + i for i in range(seeds)]
        self.fmu_dir = fmu_dir
        self.cache = {}

    def controlled(self, sc):
        key = (sc.controller.delay, sc.controller.preview, sc.true_delay)
        if key not in self.cache:
            ds = design_summary(sc)
            run = cosimulate(sc, self.fmu_dir)
            batch = simulate(design(sc), road_seeds=self.road_seeds, noise_seeds=self.noise_seeds)
            median, band = _peaks_band({s: batch.peak(s) for s in SIGNALS})
            self.cache[key] = {
                "peak": {s: float(np.max(np.abs(run[s]))) for s in SIGNALS},
                "peak_median": median, "peak_band": band, "rms": ds["rms"], "stable": ds["stable"],
                "performance_index": ds["performance_index"],
            }
        return self.cache[key]

    def passive(self, sc):
        run = cosimulate(sc, self.fmu_dir, passive=True)
        batch = simulate(design(sc), road_seeds=self.road_seeds, noise_seeds=self.noise_seeds, passive=True)
        median, band = _peaks_band({s: batch.peak(s) for s in SIGNALS[:3]})
        return {"peak": {s: float(np.max(np.abs(run[s]))) for s in SIGNALS[:3]},
                "peak_median": median, "peak_band": band, "rms": passive(sc)}


def _inside(paper, ours):
    return {s: (ours["peak_band"][s][0] <= v <= ours["peak_band"][s][1]) for s, v in paper.items()
            if s in ours["peak_band"]}


def reproduce(out_dir="results/paper", seeds=1000, rows=None, fmu_dir=DEFAULT_DIR, progress=False):
    """Compute the tables and Figure 2, write ``tables.json``, ``report.md`` and the plots.

    Parameters
    ----------
    out_dir : path
    seeds : int
        Realizations for the median and band of each peak.
    rows : dict, optional
        Table name -> indices of the paper's rows to compute (default: every row of every table).
    fmu_dir : path
        Where the FMUs are built.

    Returns
    -------
    dict, the content of ``tables.json``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paper = paper_values()
    chosen = {t: (range(len(paper[t])) if rows is None else rows.get(t, [])) for t in TABLES}
    work = [(t, i) for t in TABLES for i in chosen[t]]
    ev = _Evaluator(seeds, fmu_dir)
    bar = Progress(len(work) + 2, "reproduce ") if progress else None
    tables = {"complete": True, "reason": "", "seeds": seeds, "band_percentiles": list(BAND), "passive": None,
              **{t: [] for t in TABLES}, "figure2": None}
    interrupted = False
    try:
        _compute(tables, work, paper, ev, out_dir, fmu_dir, bar)
    except (CosimError, KeyboardInterrupt) as exc:
        # Keep every row computed so far; say the tables are incomplete and why.
        interrupted = isinstance(exc, KeyboardInterrupt)
        tables["complete"] = False
        tables["reason"] = "interrupted by the user" if interrupted else str(exc)
    finally:
        if bar:
            bar.close()
    tables["claims"] = claims(tables)
    write_json(out_dir / "tables.json", tables)
    _plots(out_dir, tables, paper)
    (out_dir / "report.md").write_text(report_markdown(tables))
    if interrupted:
        raise KeyboardInterrupt
    return json.loads((out_dir / "tables.json").read_text())


def _compute(tables, work, paper, ev, out_dir, fmu_dir, bar):
    """Fill ``tables`` row by row (so that an interruption keeps what is done)."""
    base = Scenario()
    tables["passive"] = {**ev.passive(base), "paper": {"peak": paper["passive"]}}
    tables["passive"]["inside_band"] = _inside(paper["passive"], tables["passive"])
    for done, (table, index) in enumerate(work, start=1):
        row = paper[table][index]
        sc = _scenario(row)
        ours = ev.controlled(sc)
        entry = {"preview": row["preview"], "delay": row["delay"], "design": row["design"],
                 "peak": ours["peak"], "peak_median": ours["peak_median"], "peak_band": ours["peak_band"],
                 "rms": ours["rms"], "stable": ours["stable"],
                 "paper": {"peak": row["peak"]}, "inside_band": _inside(row["peak"], ours)}
        if "performance_index_percent" in row:
            reference = ev.controlled(_scenario({**row, "preview": 0.0}))["performance_index"]
            entry["performance_index_percent"] = 100.0 * ours["performance_index"] / reference
            entry["paper"]["performance_index_percent"] = row["performance_index_percent"]
        tables[table].append(entry)
        if bar:
            bar.update(done)

    figure = run_scenario(paper_bump(), out_dir / "figure2", fmu_dir)
    shutil.copyfile(out_dir / "figure2" / "time_histories.png", out_dir / "figure2.png")
    s, f2 = figure.summary, paper["figure2"]
    tables["figure2"] = {
        "passive_peak": {k: s["passive"]["peak"][k] for k in ("body_acceleration", "tire_deflection")},
        "controlled_peak": {k: s["controlled"]["peak"][k] for k in ("body_acceleration", "tire_deflection")},
        "reduction_percent": {k: s["reduction_percent"]["peak"][k] for k in ("body_acceleration", "tire_deflection")},
        "paper": {k: f2[k] for k in ("passive_peak", "controlled_peak", "reduction_percent")},
    }
    if not figure.complete:
        raise CosimError(f"Figure 2 run: {figure.summary['reason']}")
    if bar:
        bar.update(len(work) + 2)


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
                        "evidence": f"RMS body acceleration {r['rms']['body_acceleration']:.3f} m/s^2 (delay ignored)"
                                    + (f", {aware['rms']['body_acceleration']:.3f} (delay-aware)" if aware else "")
                                    + f", passive {passive_rms:.3f}"})
    ign = {(t, r["delay"]): r for t in ("table3", "table4") for r in tables[t] if r["design"] == "delay-ignoring"}
    for delay in sorted({d for _, d in ign}):
        short, long_ = ign.get(("table3", delay)), ign.get(("table4", delay))
        if short and long_ and delay >= 0.2:
            ratio = long_["rms"]["body_acceleration"] / short["rms"]["body_acceleration"]
            out.append({"claim": f"a longer preview does not rescue a design that ignores a {delay:g} s delay",
                        "holds": ratio > 0.95,
                        "evidence": f"RMS body acceleration {short['rms']['body_acceleration']:.3f} m/s^2 at Tp = 0.1 s, "
                                    f"{long_['rms']['body_acceleration']:.3f} at Tp = 0.3 s"})
    return out


# --- the report ------------------------------------------------------------------------------------

_UNITS = {"body_acceleration": (1.0, "m/s²", 3), "suspension_travel": (100.0, "cm", 2),
          "tire_deflection": (100.0, "cm", 2), "control_force": (1.0, "N", 0)}
_SHORT = {"body_acceleration": "z̈s", "suspension_travel": "zs−zu", "tire_deflection": "zu−z0", "control_force": "u"}


def _cell(entry, signal):
    scale, _, digits = _UNITS[signal]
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
    return " | ".join(f"{_SHORT[s]} ({_UNITS[s][1]})" for s in signals)


def report_markdown(t):
    """The report: tables, figure, and a discussion driven by the computed claims."""
    lines = ["# Song & Xu (2013) reproduced", "",
             "Every cell reads: **paper** (whether it lies in our band) ‖ our co-simulated 10 s run · median of the "
             f"10 s peak over {t['seeds']} seeds [{BAND[0]:g} %, {BAND[1]:g} % band] · steady-state RMS. "
             "Peaks and RMS at the sampling instants; travel and tire deflection in cm as in the paper.", ""]
    if not t["complete"]:
        lines += [f"**Incomplete**: {t['reason']}. The rows below are those computed before it stopped.", ""]
    p = t["passive"]
    if p is not None:
        lines += ["## Passive car (the tables' uncontrolled row)", "",
                  f"| {_header(SIGNALS[:3])} |", "|" + " --- |" * 3,
                  "| " + " | ".join(_cell(p, s) for s in SIGNALS[:3]) + " |", ""]
    titles = {"table1": "Table 1: delay 0.05 s, varying preview", "table2": "Table 2: delay 0.3 s, varying preview",
              "table3": "Table 3: preview 0.1 s, varying delay", "table4": "Table 4: preview 0.3 s, varying delay"}
    for table in TABLES:
        rows = t[table]
        if not rows:
            continue
        lines += [f"## {titles[table]}", ""]
        first = "Tp (s)" if table in ("table1", "table2") else "delay (s)"
        pi = table in ("table1", "table2")
        head = f"| {first} | design | " + ("index % paper / ours | " if pi else "") + _header(SIGNALS) + " |"
        lines += [head, "|" + " --- |" * (head.count("|") - 1)]
        for r in rows:
            key = r["preview"] if pi else r["delay"]
            cells = [f"{key:g}", r["design"]]
            if pi:
                cells.append(f"{r['paper']['performance_index_percent']:.0f} / {r['performance_index_percent']:.1f}")
            cells += [_cell(r, s) for s in SIGNALS]
            lines.append("| " + " | ".join(cells) + " |")
        inside = sum(v for r in rows for v in r["inside_band"].values())
        total = sum(len(r["inside_band"]) for r in rows)
        lines += ["", f"{inside} of {total} paper peaks lie inside our 90 % band.", ""]
    f = t["figure2"]
    if f is None:
        return "\n".join(lines + ["Figure 2 was not reached.", ""])
    lines += ["## Figure 2: the bump at 10 m/s (Tp = 0.1 s, delay 0.05 s)", "", "![Figure 2](figure2.png)", "",
              "| peak | passive paper / ours | controlled paper / ours | reduction paper / ours |", "| --- | --- | --- | --- |"]
    for k, (scale, unit, digits) in (("body_acceleration", _UNITS["body_acceleration"]),
                                     ("tire_deflection", _UNITS["tire_deflection"])):
        lines.append(f"| {_SHORT[k]} ({unit}) | {scale * f['paper']['passive_peak'][k]:.{digits + 1}f} / "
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
    rows = [r for table in TABLES for r in t[table]]
    unstable = [r for r in rows if not r["stable"]]
    if not unstable:
        return ("- **Stability**: the paper warns that a design ignoring a large delay may go unstable; with the "
                f"paper's weights all {len(rows)} closed loops here are stable (spectral radius below 1), and those "
                "ignoring a large delay degrade past the passive car instead.")
    where = ", ".join(f"{r['design']} delay {r['delay']:g} s, Tp {r['preview']:g} s" for r in unstable)
    return f"- **Stability**: {len(unstable)} of {len(rows)} closed loops are unstable: {where}."


def _plots(out_dir, t, paper):
    plt = plots._pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for table, color in (("table1", "C0"), ("table2", "C3")):
        rows = sorted(t[table], key=lambda r: r["preview"])
        if not rows:
            continue
        delay = rows[0]["delay"]
        ax.plot([r["preview"] for r in rows], [r["performance_index_percent"] for r in rows], "-o", color=color,
                ms=4, label=f"ours, delay {delay:g} s")
        ax.plot([r["preview"] for r in paper[table]], [r["performance_index_percent"] for r in paper[table]], "s",
                mfc="none", color=color, label=f"paper, delay {delay:g} s")
        ax.axvline(delay, color=color, lw=0.8, ls=":")
    ax.set_xlabel("preview time Tp (s)")
    ax.set_ylabel("relative performance index (% of Tp = 0)")
    ax.grid(alpha=0.3)
    if ax.lines:
        ax.legend()
    fig.tight_layout()
    fig.savefig(out_dir / "performance_index.png", dpi=110)
    plt.close(fig)

    if t["passive"] is None:
        return
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), sharey=True)
    passive_rms = t["passive"]["rms"]["body_acceleration"]
    for ax, table in zip(axes, ("table3", "table4")):
        for design_kind, style in (("delay-aware", "-o"), ("delay-ignoring", "--s")):
            rows = sorted((r for r in t[table] if r["design"] == design_kind), key=lambda r: r["delay"])
            if rows:
                ax.plot([r["delay"] for r in rows], [r["rms"]["body_acceleration"] for r in rows], style, ms=4,
                        label=design_kind)
        ax.axhline(passive_rms, color="0.4", lw=1.0, ls=":", label="passive")
        preview = 0.1 if table == "table3" else 0.3
        ax.set_title(f"preview {preview:g} s")
        ax.set_xlabel("actuator delay (s)")
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=8)
    axes[0].set_ylabel("steady-state RMS body acceleration (m/s$^2$)")
    fig.tight_layout()
    fig.savefig(out_dir / "rms_against_delay.png", dpi=110)
    plt.close(fig)
