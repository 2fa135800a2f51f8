"""Figures (PNG): a run's Figure 2 layout and body-acceleration PSD; the reproduction's index and RMS plots.

Every figure is drawn on its own :class:`matplotlib.figure.Figure` with an Agg canvas, never through
pyplot, so a host application's matplotlib backend and open figures are left alone. The
reproduction's figures are titled with the design delay, the plant delay and the preview
(:func:`loop_title`), and draw both readings of the paper (as printed: solid, calibrated: dashed).
"""

from ..common.errors import naming
from ..core.signals import SIGNALS

#: Display scale of the time histories: travel and tire deflection in cm, as in the paper.
_SCALE = {"body_acceleration": 1.0, "suspension_travel": 100.0, "tire_deflection": 100.0, "control_force": 1.0}
_PREFIX = {1.0: "", 100.0: "c"}
DPI = 110


def _unit(name, scale=1.0):
    """Unit of signal ``name`` (from :mod:`.signals`) as mathtext, with the prefix of ``scale``."""
    return (_PREFIX[scale] + SIGNALS[name].label).replace("^2", "$^2$")


def axis_label(name, scale=1.0):
    """``body acceleration (m/s$^2$)``: the signal's name in words and its unit."""
    return f"{name.replace('_', ' ')} ({_unit(name, scale)})"


def loop_title(subject, design_delay, plant_delay, preview):
    """``subject: design delay 0.05 s, plant delay 0.05 s, preview 0.1 s`` (each a number in s or a text)."""
    def shown(value):
        return f"{value:g} s" if isinstance(value, (int, float)) else value
    return (f"{subject}: design delay {shown(design_delay)}, plant delay {shown(plant_delay)}, "
            f"preview {shown(preview)}")


#: Line style of each reading in the reproduction's figures.
_READING_STYLE = {"as_printed": "-", "calibrated": "--"}


def new_figure(**kwargs):
    """A matplotlib ``Figure(**kwargs)`` on the Agg canvas: no GUI backend, matplotlib imported on first use."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path):
    fig.tight_layout()
    with naming(path):
        fig.savefig(path, dpi=DPI)


def result_histories(path, controlled, passive, title):
    """Four time histories of whole results (:class:`~.fmi.master.Result`), passive against controlled, in
    the layout of the paper's Figure 2 (the reproduction's bump test: short runs held in memory).

    ``controlled`` is one run, or a dict of label -> run for several controllers on the same road.
    """
    runs = controlled if isinstance(controlled, dict) else {"preview control": controlled}
    fig = new_figure(figsize=(10, 6.5))
    axes = fig.subplots(2, 2, sharex=True)
    for ax, (name, scale) in zip(axes.ravel(), _SCALE.items()):
        if passive is not None and name != "control_force":
            ax.plot(passive.time, scale * passive[name], color="0.55", lw=1.0, ls="--", label="passive")
        for color, (label, run) in enumerate(runs.items()):
            if run is not None and name in run.values:
                ax.plot(run.time, scale * run[name], color=f"C{color}", lw=1.1, label=label)
        ax.set_ylabel(axis_label(name, scale))
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time (s)")
    if axes[0, 0].lines:
        axes[0, 0].legend(loc="best", fontsize=8)
    fig.suptitle(title)
    _save(fig, path)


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

    ``controlled`` and ``passive`` are :class:`~.chunk_statistics.Trace` objects (either may be None). A
    record that fits the trace's window is drawn whole, at full resolution; a longer one as its
    min/max envelope (left) beside its last seconds at full resolution (right). ``limits`` (from
    :func:`limits`) are drawn as dotted lines, red when a run went past them; an incomplete run
    says so on every panel.
    """
    traces = [(t, label) for t, label in ((passive, "passive"), (controlled, "preview control")) if t is not None]
    whole = all(t.whole for t, _ in traces)
    fig = new_figure(figsize=(10, 6.5) if whole else (12, 11))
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
        ax.set_ylabel(axis_label(name, scale))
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
    """Welch PSD of body acceleration, passive against controlled (log-log), from :class:`~.chunk_statistics.WelchPSD`."""
    fig = new_figure(figsize=(7, 4.5))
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
    """Relative performance index against preview, both readings beside the paper's (Tables 1 and 2)."""
    fig = new_figure(figsize=(7.5, 4.8))
    ax = fig.subplots()
    delays = []
    for table, color in (("table1", "C0"), ("table2", "C3")):
        if not paper[table]:
            continue
        delay = paper[table][0]["delay"]
        for name, reading in tables["readings"].items():
            rows = sorted(reading[table], key=lambda r: r["preview"])
            if rows:
                delays.append(delay)
                ax.plot([r["preview"] for r in rows], [r["performance_index_percent"] for r in rows],
                        _READING_STYLE[name], marker="o", color=color, ms=3,
                        label=f"{reading['label']}, delay {delay:g} s")
        if any(reading[table] for reading in tables["readings"].values()):
            ax.plot([r["preview"] for r in paper[table]], [r["performance_index_percent"] for r in paper[table]],
                    "s", mfc="none", color=color, label=f"paper, delay {delay:g} s")
            ax.axvline(delay, color=color, lw=0.8, ls=":")
    ax.set_xlabel("preview time Tp (s)")
    ax.set_ylabel("relative performance index (% of Tp = 0)")
    ax.grid(alpha=0.3)
    if ax.lines:
        ax.legend(fontsize=8)
    shown = " / ".join(f"{d:g} s" for d in sorted(set(delays))) or "none"
    ax.set_title(loop_title("Tables 1-2", shown, f"{shown} (the design's)", "on the axis"), fontsize=9)
    _save(fig, path)


def rms_against_delay(path, tables):
    """Steady-state RMS body acceleration against delay, delay-aware and delay-ignoring (Tables 3 and 4),
    in both readings."""
    fig = new_figure(figsize=(10, 4.6))
    axes = fig.subplots(1, 2, sharey=True)
    passive_rms = tables["passive"]["rms"]["body_acceleration"]
    for ax, table in zip(axes, ("table3", "table4")):
        for name, reading in tables["readings"].items():
            for color, design_kind in (("C0", "delay-aware"), ("C3", "delay-ignoring")):
                rows = sorted((r for r in reading[table] if r["design"] == design_kind), key=lambda r: r["delay"])
                if rows:
                    ax.plot([r["delay"] for r in rows], [r["rms"]["body_acceleration"] for r in rows],
                            _READING_STYLE[name], marker="o", color=color, ms=3,
                            label=f"{design_kind}, {reading['label']}")
        ax.axhline(passive_rms, color="0.4", lw=1.0, ls=":", label="passive")
        preview = 0.1 if table == "table3" else 0.3
        ax.set_title(f"Table {table[-1]}: preview {preview:g} s", fontsize=9)
        ax.set_xlabel("plant (actuator) delay (s)")
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=7)
    axes[0].set_ylabel(f"steady-state RMS {axis_label('body_acceleration')}")
    fig.suptitle(loop_title("Tables 3-4", "the plant's (delay-aware) or 0 (delay-ignoring)", "on the axis",
                            "0.1 s (left), 0.3 s (right)"), fontsize=10)
    _save(fig, path)
