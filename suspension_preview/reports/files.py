"""Result files: CSV readable by ``fmpy.util.read_csv`` and ``summary.json``."""

import json
import math
import os
from pathlib import Path

import numpy as np

from ..common.errors import naming
from ..core.signals import COLUMNS


class CsvWriter:
    """A result CSV written chunk of rows by chunk of rows: ``time`` and ``columns`` (default :data:`COLUMNS`).

    The format is the one fmpy reads: a header of names, comma-separated ``repr`` floats (which
    read back exactly), no spaces; one row per sampling instant. Rows go to a temporary file
    beside ``path``; :meth:`close` (or leaving the ``with`` block) moves it into place, so ``path``
    holds either the earlier file or every row written.
    """

    def __init__(self, path, columns=COLUMNS):
        self.path = Path(path)
        self.columns = tuple(columns)
        self.rows = 0
        self._tmp = self.path.with_suffix(".tmp")
        self._file = open(self._tmp, "w", newline="")
        with naming(self._tmp):
            self._file.write(",".join(("time",) + self.columns) + "\n")

    def write(self, time, values):
        """Append rows: ``time`` (s, 1-D) and ``values`` (name -> 1-D array; missing columns are zeros)."""
        n = len(time)
        columns = [np.asarray(time, dtype=float)]
        for name in self.columns:
            columns.append(np.asarray(values[name], dtype=float) if name in values else np.zeros(n))
        if n:
            # repr of a Python float: the shortest text that reads back exactly.
            with naming(self._tmp):
                self._file.writelines(",".join(map(repr, row)) + "\n" for row in np.column_stack(columns).tolist())
        self.rows += n

    def close(self):
        """Finish the file and move it into place (safe to call twice)."""
        if not self._file.closed:
            with naming(self._tmp):
                self._file.close()
            os.replace(self._tmp, self.path)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def write_csv(path, time, values, columns=COLUMNS):
    """Write ``time`` and ``columns`` (default :data:`COLUMNS`; missing ones as zeros) at once (see :class:`CsvWriter`)."""
    with CsvWriter(path, columns) as csv:
        csv.write(time, values)


def write_json(path, data):
    """Write ``data`` as JSON, non-finite numbers as null."""
    tmp = Path(path).with_suffix(".tmp")
    with naming(tmp), open(tmp, "w") as f:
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
