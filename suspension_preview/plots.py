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


def time_histories(path, controlled, passive, title):
    """Four time histories, passive against controlled, in the layout of the paper's Figure 2."""
    fig = _figure(figsize=(10, 6.5))
    axes = fig.subplots(2, 2, sharex=True)
    for ax, (name, scale) in zip(axes.ravel(), _SCALE.items()):
        if passive is not None and name != "control_force":
            ax.plot(passive.time, scale * passive[name], color="0.55", lw=1.0, ls="--", label="passive")
        if controlled is not None and name in controlled.values:
            ax.plot(controlled.time, scale * controlled[name], color="C0", lw=1.1, label="preview control")
        ax.set_ylabel(_axis_label(name, scale))
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time (s)")
    if axes[0, 0].lines:
        axes[0, 0].legend(loc="best", fontsize=8)
    fig.suptitle(title)
    _save(fig, path)


def acceleration_psd(path, controlled, passive, sample_time, title):
    """Welch PSD of body acceleration, passive against controlled (log-log)."""
    from scipy.signal import welch

    fig = _figure(figsize=(7, 4.5))
    ax = fig.subplots()
    for result, label, style in ((passive, "passive", dict(color="0.55", ls="--")),
                                 (controlled, "preview control", dict(color="C0"))):
        if result is None or len(result.time) < 16:
            continue
        x = result["body_acceleration"]
        f, p = welch(x, fs=1.0 / sample_time, nperseg=min(len(x), 512))
        ax.loglog(f[1:], p[1:], label=label, **style)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(f"body acceleration PSD (({_unit('body_acceleration')})$^2$/Hz)")
    ax.grid(alpha=0.3, which="both")
    if ax.lines:
        ax.legend()
    ax.set_title(title)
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
