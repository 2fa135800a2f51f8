"""Figures of a run: the paper's Figure 2 layout and the body-acceleration PSD (PNG)."""


_PANELS = (
    ("body_acceleration", 1.0, "body acceleration (m/s$^2$)"),
    ("suspension_travel", 100.0, "suspension travel (cm)"),
    ("tire_deflection", 100.0, "tire deflection (cm)"),
    ("control_force", 1.0, "control force (N)"),
)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def time_histories(path, controlled, passive, title):
    """Four time histories, passive against controlled, in the layout of the paper's Figure 2."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    for ax, (name, scale, label) in zip(axes.ravel(), _PANELS):
        if passive is not None and name != "control_force":
            ax.plot(passive.time, scale * passive[name], color="0.55", lw=1.0, ls="--", label="passive")
        if controlled is not None and name in controlled.values:
            ax.plot(controlled.time, scale * controlled[name], color="C0", lw=1.1, label="preview control")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time (s)")
    if axes[0, 0].lines:
        axes[0, 0].legend(loc="best", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def acceleration_psd(path, controlled, passive, sample_time, title):
    """Welch PSD of body acceleration, passive against controlled (log-log)."""
    from scipy.signal import welch

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for result, label, style in ((passive, "passive", dict(color="0.55", ls="--")),
                                 (controlled, "preview control", dict(color="C0"))):
        if result is None or len(result.time) < 16:
            continue
        x = result["body_acceleration"]
        f, p = welch(x, fs=1.0 / sample_time, nperseg=min(len(x), 512))
        ax.loglog(f[1:], p[1:], label=label, **style)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("body acceleration PSD ((m/s$^2$)$^2$/Hz)")
    ax.grid(alpha=0.3, which="both")
    if ax.lines:
        ax.legend()
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
