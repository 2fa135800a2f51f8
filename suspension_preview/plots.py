"""Figures (PNG): a run's Figure 2 layout and body-acceleration PSD; the reproduction's index and RMS plots.

Every figure is drawn on its own :class:`matplotlib.figure.Figure` with an Agg canvas, never through
pyplot, so a host application's matplotlib backend and open figures are left alone.
"""

from .signals import SIGNALS

#: Display scale of the time histories: travel and tire deflection in cm, as in the paper.
_SCALE = {"body_acceleration": 1.0, "suspension_travel": 100.0, "tire_deflection": 100.0, "control_force": 1.0}
_PREFIX = {1.0: "", 100.0: "c"}
DPI = 110


def _unit(name, scale=1.0):
    """Unit of signal ``name`` (from :mod:`.signals`) as mathtext, with the prefix of ``scale``."""
    return (_PREFIX[scale] + SIGNALS[name].label).replace("^2", "$^2$")


def _axis_label(name, scale=1.0):
    """``body acceleration (m/s$^2$)``: the signal's name in words and its unit."""
    return f"{name.replace('_', ' ')} ({_unit(name, scale)})"


def _figure(**kwargs):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)


def limits(vehicle, summary):
    """The lines a run's time histories mark: signal -> [(value (SI), label, exceeded by a run)].

    Suspension travel: the rattle space each way; tire deflection: the deflection at which the tire
    lifts off (``static load / kt``). ``exceeded`` names the runs that went past it.
    """
    runs = [r for r in ("controlled", "passive") if r in summary]
    rattle = [r for r in runs if summary[r]["rattle"]["exceeded"]]
    lift = [r for r in runs if summary[r]["tire_load"]["lifts_off"]]
    space, off = vehicle.rattle_space, vehicle.static_tire_load / vehicle.tire_stiffness
    return {"suspension_travel": [(space, "rattle space", rattle), (-space, None, rattle)],
            "tire_deflection": [(off, "tire lift-off", lift)]}


def _mark_limits(ax, lines, scale):
    for value, text, exceeded in lines:
        color = "C3" if exceeded else "0.3"
        label = None if text is None else text + (f" (exceeded: {', '.join(exceeded)})" if exceeded else "")
        ax.axhline(scale * value, color=color, lw=1.0, ls=":", label=label)


_STYLE = {"passive": dict(color="0.55", ls="--"), "preview control": dict(color="C0")}


def time_histories(path, controlled, passive, title, limits=None, complete=True):
    """Four time histories, passive against controlled, in the layout of the paper's Figure 2.

    ``controlled`` and ``passive`` are :class:`~.running.Trace` objects (either may be None). A
    record that fits the trace's window is drawn whole, at full resolution; a longer one as its
    min/max envelope (left) beside its last seconds at full resolution (right). ``limits`` (from
    :func:`limits`) are drawn as dotted lines, red when a run went past them; an incomplete run
    says so on every panel.
    """
    traces = [(t, label) for t, label in ((passive, "passive"), (controlled, "preview control")) if t is not None]
    whole = all(t.whole for t, _ in traces)
    fig = _figure(figsize=(10, 6.5) if whole else (12, 11))
    axes = fig.subplots(2, 2, sharex=True) if whole else fig.subplots(4, 2, sharex="col")
    panels = list(zip(axes.ravel(), _SCALE.items())) if whole else \
        [(ax, item) for row, item in zip(axes, _SCALE.items()) for ax in row]
    for i, (ax, (name, scale)) in enumerate(panels):
        envelope = not whole and i % 2 == 0
        for trace, label in traces:
            if name == "control_force" and label == "passive":
                continue
            style = _STYLE[label]
            if envelope:
                t, low, high = trace.envelope(name)
                ax.fill_between(t, scale * low, scale * high, lw=0.3, alpha=0.45, label=label,
                                color=style["color"])
            else:
                ax.plot(trace.tail("time"), scale * trace.tail(name), lw=1.0 if label == "passive" else 1.1,
                        label=label, **style)
        _mark_limits(ax, (limits or {}).get(name, []), scale)
        ax.set_ylabel(_axis_label(name, scale))
        ax.grid(alpha=0.3)
        if not complete and not any(trace.count for trace, _ in traces):
            ax.text(0.5, 0.5, "incomplete: no rows computed", transform=ax.transAxes, ha="center", va="center",
                    color="C3")
    bottom = axes[-1]
    for ax in bottom:
        ax.set_xlabel("time (s)")
    if not whole:
        axes[0, 0].set_title("whole run: min/max envelope", fontsize=9)
        axes[0, 1].set_title("last seconds at full resolution", fontsize=9)
    for i, (ax, (name, _)) in enumerate(panels):
        if (i == 0 or name in (limits or {})) and (whole or i % 2 == 0) and ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize=8)
    fig.suptitle(title, color="black" if complete else "C3")
    _save(fig, path)


def acceleration_psd(path, controlled, passive, title, complete=True):
    """Welch PSD of body acceleration, passive against controlled (log-log), from :class:`~.running.WelchPSD`."""
    fig = _figure(figsize=(7, 4.5))
    ax = fig.subplots()
    for psd, label in ((passive, "passive"), (controlled, "preview control")):
        result = psd.result() if psd is not None and psd.count >= 16 else None
        if result is None:
            continue
        f, p = result
        ax.loglog(f[1:], p[1:], label=label, **_STYLE[label])
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(f"body acceleration PSD (({_unit('body_acceleration')})$^2$/Hz)")
    ax.grid(alpha=0.3, which="both")
    if ax.lines:
        ax.legend()
    elif not complete:
        ax.text(0.5, 0.5, "incomplete: too few rows for a spectrum", transform=ax.transAxes, ha="center",
                va="center", color="C3")
    ax.set_title(title, color="black" if complete else "C3", fontsize=9)
    _save(fig, path)


def performance_index(path, tables, paper):
    """Relative performance index against preview, ours beside the paper's (Tables 1 and 2)."""
    fig = _figure(figsize=(7, 4.5))
    ax = fig.subplots()
    for table, color in (("table1", "C0"), ("table2", "C3")):
        rows = sorted(tables[table], key=lambda r: r["preview"])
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
    _save(fig, path)


def rms_against_delay(path, tables):
    """Steady-state RMS body acceleration against delay, delay-aware and delay-ignoring (Tables 3 and 4)."""
    fig = _figure(figsize=(10, 4.2))
    axes = fig.subplots(1, 2, sharey=True)
    passive_rms = tables["passive"]["rms"]["body_acceleration"]
    for ax, table in zip(axes, ("table3", "table4")):
        for design_kind, style in (("delay-aware", "-o"), ("delay-ignoring", "--s")):
            rows = sorted((r for r in tables[table] if r["design"] == design_kind), key=lambda r: r["delay"])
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
    axes[0].set_ylabel(f"steady-state RMS {_axis_label('body_acceleration')}")
    _save(fig, path)
