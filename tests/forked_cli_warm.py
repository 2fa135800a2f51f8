"""Imported by the fork server of ``forked_cli``: the command line's imports, and both of a run's figures
drawn once so that forked runs find matplotlib's caches filled."""

import io
import tempfile
from pathlib import Path

import numpy as np

import forked_cli  # noqa: F401  (imported here to be inherited by the forks)
from suspension_preview.commands import cli
from suspension_preview.core.scenario import Scenario
from suspension_preview.core.signals import COLUMNS
from suspension_preview.reports import plots  # noqa: F401
from suspension_preview.reports.recorder import RunRecorder

_time = 0.01 * np.arange(64)
with tempfile.TemporaryDirectory() as _tmp:
    _recorder = RunRecorder(Path(_tmp) / "warm.csv", Scenario(), len(_time))
    _recorder.write(_time, {name: np.sin(_time) for name in COLUMNS})
    _recorder.close()
plots.time_histories(io.BytesIO(), _recorder.trace, _recorder.trace, "warm")
plots.acceleration_psd(io.BytesIO(), _recorder.psd, _recorder.psd, "warm")
