"""A sweep's figures, chosen from its axes (PNG, Agg canvas, never pyplot).

Per part (the whole sweep when it has none), over the axes with more than one value:

* one axis: ``curves.png``, the RMS of each performance signal against it;
* two axes: ``heatmap.png``, each RMS over the grid of the two, the contour where it equals the
  passive car's drawn dashed; and ``curves.png``, against the first axis, one curve per value of
  the second;
* more axes: ``curves.png`` against the first axis, one curve per combination of the others (up to
  :data:`MAX_CURVES`).

Axes and colour bars name their quantity and unit; a figure's title names the mode and the part, then
every headline setting the part holds fixed (:data:`HEADLINE`, and each axis of a single value), with
its unit. The passive level is drawn in every curve plot (dashed). Montecarlo curves show the median with
the 5-95 % band shaded. Numeric axes of distinct values are drawn to scale; others (a class, a
zip group whose first key repeats) at equal spacing, labelled.
"""

import itertools
import math

import numpy as np

from ..common.errors import with_unit
from ..core.scenario import PARAMETERS, flatten
from ..core.signals import PERFORMANCE
from ..reports.plots import DPI, axis_label, new_figure

MAX_CURVES = 12

#: The settings that say which loop a figure shows: its title names those the part does not vary.
HEADLINE = ("controller.delay", "plant.delay", "controller.preview", "controller.lookahead", "road.speed",
            "road.profile", "road.iso_class")

#: mode -> (controlled column, passive column, band columns) of each signal.
_FIGURES = {
    "analytic": lambda s: (f"rms_{s}", f"passive_rms_{s}", None),
    "montecarlo": lambda s: (f"rms_median_{s}", f"passive_rms_median_{s}", (f"rms_p5_{s}", f"rms_p95_{s}")),
    "cosim": lambda s: (f"rms_{s}", f"passive_rms_{s}", None),
}


def plot(out_dir, sweep, table):
    """Draw the figures of ``table`` (a :func:`~.outputs.result_table`) into ``out_dir``; the file names."""
    written = []
    if sweep.mode not in _FIGURES:  # margin: a few intervals per cell (results.csv); paper: reproduce draws its own
        return written
    parts = table.get("part", (str, [""] * len(table["cell"][1])))[1]
    for part in sweep.parts:
        rows = [i for i, p in enumerate(parts) if p == part.name]
        axes = [a for a in part.axes if len(a.values) > 1]
        if not rows or not axes:
            continue
        prefix = f"{part.name}_" if sweep.named_parts else ""
        where = _positions(table, rows, axes)
        title = figure_title(sweep, part)
        if len(axes) == 2:
            written.append(_heatmap(out_dir / f"{prefix}heatmap.png", sweep.mode, table, rows, axes, where, title))
        families = math.prod(len(a.values) for a in axes[1:])
        if families <= MAX_CURVES:
            written.append(_curves(out_dir / f"{prefix}curves.png", sweep.mode, table, rows, axes, where, title))
    return [p.name for p in written]


def _save(fig, path, **margins):
    # Fixed margins: tight_layout would cost more than the drawing itself.
    fig.subplots_adjust(**{"left": 0.08, "right": 0.97, "bottom": 0.1, "top": 0.92, "wspace": 0.3, "hspace": 0.25,
                           **margins})
    fig.savefig(path, dpi=DPI)


def _positions(table, rows, axes):
    """Row -> tuple of its point's index on each axis."""
    index = [{point: i for i, point in enumerate(a.values)} for a in axes]
    return {r: tuple(ix.get(tuple(table[k][1][r] for k in a.keys)) for ix, a in zip(index, axes)) for r in rows}


def _scale(axis):
    """x positions of an axis's points and their tick labels (None: drawn to scale)."""
    first = [p[0] for p in axis.values]
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in first) and len(set(first)) == len(first):
        return np.array(first, dtype=float), None
    return np.arange(len(axis.values), dtype=float), _tick_labels(axis)


def _tick_labels(axis):
    return [", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in p) for p in axis.values]


def key_label(key):
    """``controller.delay (s)``: a scenario key and its unit (none for a dimensionless or text one)."""
    unit = PARAMETERS[key].unit if key in PARAMETERS else None
    return f"{key} ({unit})" if unit not in (None, "", "1") else key


def _label(axis):
    return " + ".join(key_label(k) for k in axis.keys)


def _setting(key, value):
    if isinstance(value, bool):
        value = "true" if value else "false"
    elif isinstance(value, (int, float)):
        value = with_unit(value, PARAMETERS[key].unit if key in PARAMETERS else None)
    return f"{key} = {value}"


def figure_title(sweep, part):
    """The mode and the part, then what the part holds fixed: each axis of one value, and each setting of
    :data:`HEADLINE` that no axis varies, as ``key = value unit`` (``plant.delay`` only when it is set,
    ``controller.lookahead`` only when false, ``road.iso_class`` only for a random road)."""
    head = f"{sweep.mode}: {part.name}" if part.name else sweep.mode
    varied = {k for a in part.axes if len(a.values) > 1 for k in a.keys}
    held = {k: v for a in part.axes if len(a.values) == 1 for k, v in zip(a.keys, a.values[0])}
    base = flatten(sweep.base)
    for key in HEADLINE:
        if key in varied or key in held or key not in base:
            continue
        value = base[key]
        if value is None or value is True or (key == "road.iso_class" and base.get("road.profile") != "random"):
            continue  # unset, the default look-ahead sensor, or a class that no random road uses
        held[key] = value
    if not held:
        return head
    settings = [_setting(k, v) for k, v in held.items()]
    lines, line = [], head + " |"
    for text in settings:  # wrapped so that a long list stays inside the figure
        if len(line) + len(text) > 95:
            lines.append(line)
            line = ""
        line = f"{line} {text}," if line else f"{text},"
    lines.append(line.rstrip(","))
    return "\n".join(lines)


def _values(table, name, rows):
    return np.array([np.nan if v is None else float(v) for v in (table[name][1][r] for r in rows)])


def _curves(path, mode, table, rows, axes, where, title):
    fig = new_figure(figsize=(10, 6.5))
    panels = fig.subplots(2, 2, sharex=True)
    x_axis, others = axes[0], axes[1:]
    x, ticks = _scale(x_axis)
    families = list(itertools.product(*(range(len(a.values)) for a in others)))
    for ax, signal in zip(panels.ravel(), PERFORMANCE):
        column, passive, band = _FIGURES[mode](signal)
        passive_drawn = False
        for n, family in enumerate(families):
            mine = sorted((r for r in rows if where[r][1:] == family), key=lambda r: where[r][0])
            if not mine:
                continue
            xs = x[[where[r][0] for r in mine]]
            name = ", ".join(_setting(k, v) for a, i in zip(others, family) for k, v in zip(a.keys, a.values[i]))
            color = f"C{n % 10}"
            ax.plot(xs, _values(table, column, mine), "-o", ms=3, color=color, label=name or None)
            if band is not None:
                ax.fill_between(xs, _values(table, band[0], mine), _values(table, band[1], mine), color=color,
                                alpha=0.15, lw=0)
            if passive in table:
                level = _values(table, passive, mine)
                same = len(families) > 1 and _constant_over_families(table, passive, rows)
                if not (same and passive_drawn):
                    ax.plot(xs, level, ls="--", lw=1.0, color="0.45" if same else color,
                            label="passive" if same or len(families) == 1 else None)
                    passive_drawn = True
        ax.set_ylabel(f"RMS {axis_label(signal)}")
        ax.grid(alpha=0.3)
        if ticks is not None:
            ax.set_xticks(x, ticks, rotation=30, fontsize=7)
    for ax in panels[1]:
        ax.set_xlabel(_label(x_axis))
    if panels[0, 0].get_legend_handles_labels()[0]:
        panels[0, 0].legend(fontsize=7, loc="best")
    fig.suptitle(title, fontsize=10)
    _save(fig, path, top=0.92 - 0.03 * title.count("\n"))
    return path


def _constant_over_families(table, passive, rows):
    values = _values(table, passive, rows)
    return bool(np.all(np.isnan(values))) or bool(np.nanmax(values) - np.nanmin(values) <= 1e-12 * np.nanmax(values))


def _heatmap(path, mode, table, rows, axes, where, title):
    fig = new_figure(figsize=(11, 8))
    panels = fig.subplots(2, 2)
    (xa, ya) = axes
    x, xticks = np.arange(len(xa.values)), _tick_labels(xa)
    y, yticks = np.arange(len(ya.values)), _tick_labels(ya)
    for ax, signal in zip(panels.ravel(), PERFORMANCE):
        column, passive, _ = _FIGURES[mode](signal)
        grid = np.full((len(y), len(x)), np.nan)
        level = np.full_like(grid, np.nan)
        for r in rows:
            i, j = where[r]
            grid[j, i] = _values(table, column, [r])[0]
            if passive in table:
                level[j, i] = _values(table, passive, [r])[0]
        finite = np.where(np.isfinite(grid), grid, np.nan)
        mesh = ax.pcolormesh(np.arange(len(x)), np.arange(len(y)), finite, shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=f"RMS {axis_label(signal)}")
        ratio = grid / level
        if np.isfinite(ratio).sum() >= 4 and np.nanmin(ratio) < 1.0 < np.nanmax(ratio):
            ax.contour(np.arange(len(x)), np.arange(len(y)), ratio, levels=[1.0], colors="w", linestyles="--")
            ax.set_title("dashed: equal to the passive car", fontsize=8)
        for ticks, values, setter in ((xticks, x, ax.set_xticks), (yticks, y, ax.set_yticks)):
            step = max(1, len(values) // 8)
            positions = np.arange(0, len(values), step)
            setter(positions, ticks[::step], fontsize=7)
        ax.set_xlabel(_label(xa))
        ax.set_ylabel(_label(ya))
    fig.suptitle(title, fontsize=10)
    _save(fig, path, wspace=0.35, hspace=0.3, top=0.92 - 0.03 * title.count("\n"))
    return path
