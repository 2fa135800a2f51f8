"""Result files: CSV readable by ``fmpy.util.read_csv`` and ``summary.json``."""

import json
import math
import os
from pathlib import Path

import numpy as np

from .signals import COLUMNS



def write_csv(path, time, values, columns=COLUMNS):
    """Write ``time`` and ``columns`` (default :data:`COLUMNS`; missing ones as zeros), one row per sampling instant.

    The format is the one fmpy reads: a header of names, comma-separated ``repr`` floats (which
    read back exactly), no spaces.
    """
    data = [np.asarray(time, dtype=float)]
    for name in columns:
        data.append(np.asarray(values[name], dtype=float) if name in values else np.zeros(len(time)))
    table = np.column_stack(data) if len(time) else np.zeros((0, len(columns) + 1))
    tmp = Path(path).with_suffix(".tmp")
    with open(tmp, "w", newline="") as f:
        f.write(",".join(("time", *columns)) + "\n")
        for row in table:
            f.write(",".join(repr(float(v)) for v in row) + "\n")
    os.replace(tmp, path)


def write_json(path, data):
    """Write ``data`` as JSON, non-finite numbers as null."""
    tmp = Path(path).with_suffix(".tmp")
    with open(tmp, "w") as f:
        json.dump(json_ready(data), f, indent=2)
        f.write("\n")
    os.replace(tmp, path)


def json_ready(value):
    """``value`` with numpy scalars made plain and non-finite floats made None (JSON has no infinity)."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value
