"""The reproduction report's discussion: how far each reading of the paper lands from its numbers, and why,
computed from the tables (:func:`discussion`, the last section of ``report.md``)."""

from ..core.signals import PERFORMANCE
from .paper_labels import DISPLAY, TITLES, table_unit


def discussion(t):
    names = list(t["readings"])
    readings = [t["readings"][n] for n in names]
    lines = ["## Discussion", "", "### The paper's conclusions, and readings of its tables, checked on our numbers",
             ""]
    by_claim = {}
    for r in readings:
        for c in r["claims"]:
            by_claim.setdefault(c["claim"], []).append((r["label"], c))
    for claim, verdicts in by_claim.items():
        text = "; ".join(f"{label}: {'confirmed' if c['holds'] else '**not confirmed**'} ({c['evidence']})"
                         for label, c in verdicts)
        lines.append(f"- {claim[0].upper() + claim[1:]}. {text}.")
    lines += ["", "### Where the numbers differ, and why", "",
              "- **Peaks are single realizations.** The paper's peaks come from one 10 s road and noise sample; ours "
              "from another. The band shows how far a 10 s peak moves between realizations. A 90 % band leaves out "
              f"{100 - (t['band_percentiles'][1] - t['band_percentiles'][0]):g} % of the realizations of the same "
              "model by construction, so about one paper value in ten falls outside by luck alone; a count of "
              "misses is judged against that (" + "; ".join(_misses(t, name) for name in names) + "), and only "
              "misses well above it point at a difference of model or convention. The paper's cells of one table "
              "share one road, so their misses are not independent."]
    lines += _gap_account(t)
    lines += [_stability_sentence(t, name) for name in names] + [""]
    return lines


def _misses(t, name):
    """``label: k of n paper peaks outside the band (about m expected by luck)``."""
    r = t["readings"][name]
    counts = [r["in_band"][table]["all"] for table in ("passive",) + tuple(TITLES) if table in r["in_band"]]
    total = sum(c["total"] for c in counts)
    outside = total - sum(c["inside"] for c in counts)
    share = (100.0 - (t["band_percentiles"][1] - t["band_percentiles"][0])) / 100.0  # 0.1 for a 90 % band
    return f"{r['label']}: {outside} of {total} paper peaks outside, about {share * total:.0f} expected by luck"


def _gap_account(t):
    """What the numbers say about the gap between the paper and each reading."""
    printed, calibrated = (t["readings"].get(n) for n in ("as_printed", "calibrated"))
    out = []
    if printed and printed["table1"]:
        last = sorted(printed["table1"], key=lambda r: r["preview"])[-1]
        c = printed["in_band"]["table1"].get("performance_index_percent")
        out.append(
            f"- **As printed, the relative index** has the paper's shape (it falls with Tp, steps down once Tp "
            f"reaches the delay, then saturates) but not its level: {last['performance_index_percent']:.1f} % at "
            f"Tp = {last['preview']:g} s against the paper's {last['paper']['performance_index_percent']:.0f} % "
            + (f"(largest offset in Table 1: {c['largest_offset']:.1f} points). " if c else ". ")
            + "Its Tp = 0 design keeps the look-ahead sensor, which reads w1(k) itself: the design then "
            "reconstructs the road input it would otherwise have to guess, and the sensor noise Rv hardly matters "
            "(x 1000 moves Table 1 by less than 0.5 points).")
        out.append(
            "- **Ruled out** (each tested on the analytic index, tests/test_paper_conventions.py): the per-sample "
            "variance of the road, sensor and look-ahead noises (R/Ts, R or R·Ts each, 27 combinations: Table 1 "
            "stays at least 17 points off in its worst cell); a cost sampled at the instants instead of integrated "
            "over the sample; the q34 of the paper's print (-rho1 cs/ms²); weights read in cm; a delay one sample "
            "longer (each at least 16 points off). None of them is the gap.")
    if printed and calibrated and calibrated["table1"]:
        parts = []
        for table in ("table1", "table2"):
            a = printed["in_band"][table].get("performance_index_percent")
            b = calibrated["in_band"][table].get("performance_index_percent")
            if a and b:
                parts.append(f"{TITLES[table].split(':')[0]} from {a['largest_offset']:.1f} to "
                             f"{b['largest_offset']:.1f} points ({b['within']} of {b['total']} cells with Tp > 0 "
                             f"within {b['tolerance']:g}, by the fit)")
        force = [sum(r["in_band"][tb].get("control_force", {"inside": 0})["inside"] for tb in ("table1", "table2"))
                 for r in (printed, calibrated)]
        total = sum(printed["in_band"][tb].get("control_force", {"total": 0})["total"] for tb in ("table1", "table2"))
        table3 = [r["in_band"]["table3"].get("control_force") for r in (printed, calibrated)]
        ratio = calibrated["control_force_weight"] / printed["control_force_weight"]
        text = (f"- **The calibrated reading** makes two changes together: the Tp = 0 reference is the LQG without a "
                f"look-ahead sensor, and rho4 = {calibrated['control_force_weight']:g} 1/N², fitted to the relative "
                f"index of Tables 1-2. The largest offset of the "
                f"relative index moves " + "; ".join(parts) + ". Quantities that were not fitted move too: "
                f"the force peaks of Tables 1-2 inside the band go from {force[0]} to {force[1]} of {total}")
        if all(table3):
            text += f", Table 3's from {table3[0]['inside']} to {table3[1]['inside']} of {table3[1]['total']}"
        fig = t["figure2"]
        if fig and printed["figure2"] and calibrated["figure2"]:
            k = "body_acceleration"
            if "peak_band" in calibrated["figure2"]:
                a, b = printed["figure2"], calibrated["figure2"]
                text += (f", and the bump test's controlled acceleration peak (median over {fig['seeds']} noise "
                         f"seeds) from {a['peak_median'][k]:.3f} to {b['peak_median'][k]:.3f} {table_unit(k)}, the "
                         f"paper's {fig['paper']['controlled_peak'][k]:.3f} "
                         + ("inside" if b["inside_band"][k] else "outside") + " the calibrated band"
                         + (", as printed inside" if a["inside_band"][k] else ", as printed outside"))
            else:
                text += (f", and the bump test's controlled acceleration peak from "
                         f"{printed['figure2']['controlled_peak'][k]:.3f} to "
                         f"{calibrated['figure2']['controlled_peak'][k]:.3f} {table_unit(k)} (paper "
                         f"{fig['paper']['controlled_peak'][k]:.3f}, one run each)")
        out.append(text + ".")
        worse = [f"{DISPLAY[signal][0]} in {TITLES[table].split(':')[0]} ({a[signal]['inside']} to "
                 f"{b[signal]['inside']} of {b[signal]['total']})"
                 for table in TITLES for a, b in [(printed["in_band"][table], calibrated["in_band"][table])]
                 for signal in PERFORMANCE if signal in a and signal in b and b[signal]["inside"] < a[signal]["inside"]]
        if worse:
            out.append("- **It is not better everywhere**: fewer paper peaks lie inside the calibrated bands for "
                       + ", ".join(worse) + ".")
        out.append("- **Neither change alone is enough** (tests/test_paper_conventions.py): without a look-ahead "
                   "sensor at Tp = 0 but with the printed rho4, Table 1 stays more than 15 points off; with the "
                   "effective rho4 but the look-ahead sensor kept at Tp = 0, its Tp = 0.02 s cell is more than "
                   "3 points above the paper's.")
        out.append(f"- **It contradicts the printed weight.** The paper's text gives rho4 = "
                   f"{printed['control_force_weight']:g}; the calibrated weight is {ratio:.1f} times that. No unit "
                   "reading of the weights gives the factor (weights in cm are ruled out above), so it is an effective "
                   "weight of the authors' computation, not a recovered convention; the as-printed reading is kept "
                   "beside it.")
    return out


def _stability_sentence(t, name):
    r = t["readings"][name]
    rows = [e for table in TITLES for e in r[table]]
    unstable = [e for e in rows if not e["stable"]]
    if not unstable:
        text = (f"- **Stability ({r['label']})**: the paper warns that a design ignoring a large delay may go "
                f"unstable; all {len(rows)} closed loops of the tables here are stable (spectral radius below 1), "
                "and those ignoring a large delay degrade past the passive car instead.")
    else:
        where = ", ".join(f"{e['design']} delay {e['delay']:g} s, Tp {e['preview']:g} s" for e in unstable)
        text = f"- **Stability ({r['label']})**: {len(unstable)} of {len(rows)} closed loops are unstable: {where}."
    return text + _ignoring_sentence(r.get("delay_ignoring_stability"))


def _ignoring_sentence(margins):
    """Where the delay-ignoring designs of Tables 3-4 (l_d = 0) go unstable, from their delay margins."""
    if not margins:
        return ""
    found = [m for m in margins if m["first_unstable"] is not None]
    searched = max(m["searched_to"] for m in margins)
    if not found:
        return (f" Searched on every whole-sample plant delay from 0 to {searched:g} s, the delay-ignoring designs "
                f"(l_d = 0, Tp = " + " and ".join(f"{m['preview']:g}" for m in margins) + " s) never go unstable: "
                "in this model ignoring the delay costs performance, not stability, within that range.")
    return " The delay-ignoring designs (l_d = 0) go unstable from a plant delay of " + ", ".join(
        f"{m['first_unstable']:g} s ({m['first_unstable_samples']} samples) at Tp = {m['preview']:g} s"
        if m["first_unstable"] is not None else f"beyond {m['searched_to']:g} s at Tp = {m['preview']:g} s"
        for m in margins) + " (whole-sample search from 0)."
