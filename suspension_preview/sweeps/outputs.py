"""A sweep's results: ``results.parquet``, ``results.csv`` and ``sweep.json`` of the finished cells, and
:func:`check_sweep`, which says whether a sweep's folder is consistent."""

import csv
import json
import math
import os
import platform
import time
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from .. import __version__
from ..core.scenario import PARAMETERS, flatten
from ..reports.files import json_ready, write_json
from ..reports.result_set import lock_owner
from . import sweep_plots
from .cells import columns
from .store import CELLS

#: The files a sweep writes at the top of its folder, beside ``cells/`` and the plots.
SUMMARY, RESULTS = "sweep.json", ("results.parquet", "results.csv")
_PLOTS = ("heatmap.png", "curves.png")  # how the name of a sweep's plot ends (sweep_plots)


def _ranges(indices):
    """``[[first, last], ...]`` of sorted integers."""
    out = []
    for i in indices:
        if out and out[-1][1] == i - 1:
            out[-1][1] = i
        else:
            out.append([i, i])
    return out


def _versions():
    out = {"python": platform.python_version()}
    for name in ("suspension-preview", "numpy", "scipy", "dask", "distributed", "pyarrow", "fmpy", "pythonfmu"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    out["suspension-preview"] = out["suspension-preview"] or __version__
    return out


def write_summary(run, running=False):
    """Write ``sweep.json`` of ``run`` (a :class:`~.sweep.SweepRun`); its content, ready for JSON."""
    sweep, done, cells, stats = run.sweep, run.done, run.cells, run.stats
    missing = [c.index for c in cells if c.index not in done]
    wall = time.time() - run.started
    summary = {
        "file": sweep.source,
        "digest": run.digest,
        "complete": not missing,
        "running": running,
        "reason": "; ".join(stats["failures"]) if missing else "",
        "cells": len(cells),
        "done": len(done),
        "missing": len(missing),
        "missing_cells": _ranges(missing),
        "computed_this_run": stats["computed"],
        "designs_solved_this_run": stats["designs_solved"],
        "engine": {k: stats[k] for k in ("scheduler", "workers", "tasks")},
        "timing": {"wall_seconds": wall, "wall_seconds_total": run.spent + wall,
                   "compute_wall_seconds": stats["compute_wall_seconds"],
                   "cell_seconds_this_run": stats["cell_seconds"],
                   "cell_seconds_total": sum(s for _, s in done.values()),
                   "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(run.started))},
        "versions": _versions(),
        "columns": {c.name: c.unit for c in columns(sweep.mode)},
        "sweep": sweep.definition(),
    }
    write_json(run.out_dir / SUMMARY, summary)
    return json_ready(summary)


def finish(run):
    """The results of ``run`` (a :class:`~.sweep.SweepRun`): the tables, ``sweep.json``, the plots; the summary."""
    table = result_table(run.sweep, run.cells, run.done)
    write_results(run.out_dir, table)
    summary = write_summary(run)
    if run.plots:
        summary["plots"] = sweep_plots.plot(run.out_dir, run.sweep, table)
        write_json(run.out_dir / SUMMARY, summary)
    return summary


def result_table(sweep, cells, done):
    """Column name -> (type, values) of the finished cells, in cell order."""
    base = flatten(sweep.base)
    rows = [c for c in cells if c.index in done]
    table = {"cell": (int, [c.index for c in rows])}
    if sweep.named_parts:
        table["part"] = (str, [c.part for c in rows])
    for key in sweep.keys:
        table[key] = (PARAMETERS[key].type, [c.values.get(key, base[key]) for c in rows])
    for col in columns(sweep.mode):
        table[col.name] = (col.type, [done[c.index][0].get(col.name) for c in rows])
    return table


def write_results(out_dir, table):
    """``results.parquet`` (pyarrow) and ``results.csv`` of a :func:`result_table`, each written atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    kinds = {float: pa.float64(), int: pa.int64(), bool: pa.bool_(), str: pa.string()}
    arrays = {}
    for name, (kind, values) in table.items():
        if kind is float:
            values = [math.nan if v is None else float(v) for v in values]
        arrays[name] = pa.array(values, type=kinds[kind])
    out_dir = Path(out_dir)
    tmp = out_dir / "results.parquet.tmp"
    pq.write_table(pa.table(arrays), tmp)
    os.replace(tmp, out_dir / "results.parquet")
    tmp = out_dir / "results.csv.tmp"
    with open(tmp, "w", newline="") as f:
        f.write(",".join(table) + "\n")
        for i in range(len(table["cell"][1])):
            f.write(",".join(_csv(kind, values[i]) for kind, values in table.values()) + "\n")
    os.replace(tmp, out_dir / "results.csv")


def _csv(kind, value):
    if value is None:
        return ""
    if kind is bool:
        return "true" if value else "false"
    if kind is float:
        return repr(float(value))
    if kind is str:
        return '"' + str(value).replace('"', '""') + '"' if any(ch in str(value) for ch in ',"\n') else str(value)
    return str(value)


def check_sweep(folder):
    """Problems with the sweep in ``folder`` (an empty list: consistent), and its ``sweep.json`` (None if unread).

    A sweep's folder is not sealed as a run's (its cells are stored as they finish, so that it
    can be resumed). It is consistent when ``sweep.json`` can be read and says no sweep is under
    way, every file in ``cells/`` holds cells of the sweep that ``sweep.json`` names (its digest),
    they are as many as ``sweep.json`` counts done, ``results.parquet`` and ``results.csv`` hold
    one row for each of them in cell order, every plot ``sweep.json`` lists is there, and there
    is no other file. An incomplete sweep (cells missing) can be consistent.
    """
    folder = Path(folder)
    try:
        summary = json.loads((folder / SUMMARY).read_text())
    except (OSError, ValueError) as exc:
        return [f"{SUMMARY} cannot be read as JSON ({getattr(exc, 'strerror', None) or exc})"], None
    needed = ("digest", "cells", "done", "complete", "running")
    if not isinstance(summary, dict) or any(key not in summary for key in needed):
        return [f"{SUMMARY} is not a sweep's summary (it needs {', '.join(needed)})"], None
    if summary["running"]:
        owner = lock_owner(folder)
        if owner is not None:
            return [f"a sweep is writing into it now (process {owner}); check it when that sweep has ended"], summary
    problems = [f"{SUMMARY} says a sweep is under way, but none is: it was stopped before it finished (killed?); "
                f"the same sweep command resumes it"] if summary["running"] else []
    done = _stored_cells(folder / CELLS, summary["digest"], problems)
    if not summary["running"] and len(done) != summary["done"]:
        problems.append(f"{CELLS}/ holds {len(done)} cells, {SUMMARY} says {summary['done']} are done")
    outside = sorted(i for i in done if not 0 <= i < summary["cells"])
    if outside:
        problems.append(f"{CELLS}/ holds cell {outside[0]}, beyond the {summary['cells']} cells of the sweep")
    for name in RESULTS if not summary["running"] else ():
        rows = _result_cells(folder / name)
        if rows is None:
            problems.append(f"{name} is missing")
        elif isinstance(rows, str):
            problems.append(f"{name} cannot be read ({rows})")
        elif rows != sorted(done):
            problems.append(f"{name} holds {len(rows)} rows, not one for each of the {len(done)} cells stored in "
                            f"{CELLS}/ in order")
    plots = summary.get("plots") or []
    for name in plots:
        if not (folder / name).is_file():
            problems.append(f"{name} is listed in {SUMMARY} but missing")
    known = {SUMMARY, CELLS, *RESULTS, *plots}
    for path in sorted(folder.iterdir()):
        if path.name not in known and not (path.is_file() and path.name.endswith(_PLOTS)):
            problems.append(f"{path.name} is not a file a sweep writes")
    return problems, summary


def _stored_cells(folder, digest, problems):
    """The cell indices stored in ``folder`` (a sweep's ``cells/``); what is wrong there goes to ``problems``."""
    done = set()
    if not folder.is_dir():
        if folder.exists():
            problems.append(f"{CELLS} is a file, not the folder of stored cells")
        return done
    for path in sorted(folder.iterdir()):
        name = f"{CELLS}/{path.name}"
        if path.suffix == ".tmp":
            problems.append(f"{name} is a partial file left by a sweep stopped while storing cells (the next "
                            f"sweep into this folder replaces it)")
            continue
        if path.suffix != ".json" or not path.is_file():
            problems.append(f"{name} is not a file a sweep writes")
            continue
        try:
            data = json.loads(path.read_text())
            indices = [int(row[0]) for row in data["cells"]]
        except (OSError, ValueError, KeyError, TypeError, IndexError) as exc:
            problems.append(f"{name} cannot be read as stored cells ({getattr(exc, 'strerror', None) or exc})")
            continue
        if data.get("digest") != digest:
            problems.append(f"{name} holds cells of another sweep (its digest is not that of {SUMMARY})")
            continue
        done.update(indices)
    return done


def _result_cells(path):
    """The ``cell`` column of ``results.parquet`` or ``results.csv``; None if missing, a reason if unreadable."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    if not path.is_file():
        return None
    try:
        if path.suffix == ".parquet":
            return [int(c) for c in pq.read_table(path, columns=["cell"]).column("cell").to_pylist()]
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        if not rows or rows[0][:1] != ["cell"]:
            return "no cell column"
        return [int(row[0]) for row in rows[1:]]
    except (OSError, ValueError, KeyError, TypeError, IndexError, pa.ArrowException) as exc:
        return str(getattr(exc, "strerror", None) or exc).splitlines()[0]
