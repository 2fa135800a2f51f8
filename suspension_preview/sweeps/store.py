"""A sweep's stored cells: one JSON file per finished task in ``cells/``, each written atomically, and
``sweep.json`` read back to resume; or, for ``reproduce``, in memory (:class:`MemoryStore`)."""

import json
import os
from pathlib import Path

from ..common.errors import SweepError
from .paper_cells import PAYLOAD

CELLS = "cells"


class CellStore:
    """Finished cells, one JSON file per finished task in ``folder``, each written atomically."""

    def __init__(self, folder, digest):
        self.folder = Path(folder)
        self.digest = digest

    def load(self):
        """Cell index -> (figures, seconds) of every stored cell.

        Raises :class:`SweepError` for a file of another sweep or one that cannot be read.
        """
        done = {}
        if not self.folder.is_dir():
            return done
        for path in sorted(self.folder.glob("*.json")):
            try:
                data = json.loads(path.read_text())
            except (OSError, ValueError) as exc:
                raise SweepError(f"{path}: cannot read the stored cells ({exc}); give --restart to start "
                                 f"over") from None
            if data.get("digest") != self.digest:
                raise SweepError(f"{path} holds cells of another sweep; give --restart to discard them")
            for index, figures, seconds in data["cells"]:
                done[index] = (figures, seconds)
        return done

    def write(self, rows):
        """Store the ``(index, figures, seconds)`` rows of one finished task (their columns: a paper cell's
        :data:`~.paper_cells.PAYLOAD` is left out)."""
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.folder / f"{min(r[0] for r in rows):09d}.json"
        tmp = path.with_suffix(".tmp")
        rows = [(i, {k: v for k, v in figures.items() if k != PAYLOAD}, seconds) for i, figures, seconds in rows]
        tmp.write_text(json.dumps({"digest": self.digest, "cells": rows}))
        os.replace(tmp, path)

    def clear(self):
        if self.folder.is_dir():
            for path in self.folder.iterdir():
                path.unlink()


class MemoryStore:
    """Finished cells kept in this process, whole (with a paper cell's :data:`~.paper_cells.PAYLOAD`): the
    store of ``reproduce``, whose report reads them and whose folder holds only its result set."""

    def __init__(self):
        self.done = {}

    def load(self):
        """Cell index -> (figures, seconds) of every stored cell."""
        return dict(self.done)

    def write(self, rows):
        """Store the ``(index, figures, seconds)`` rows of one finished task."""
        for index, figures, seconds in rows:
            self.done[index] = (figures, seconds)


def read_json(path):
    """The JSON at ``path`` (a sweep's ``sweep.json``), None if there is none; :class:`SweepError` if unreadable."""
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:
        raise SweepError(f"{path}: cannot read it ({exc}); give --restart to start the sweep over") from None
