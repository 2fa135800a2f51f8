"""Imported by the fork server of ``forked_cli``: the command line's imports, and both of a run's figures
drawn once so that forked runs find matplotlib's caches filled."""

import io

import numpy as np

import forked_cli  # noqa: F401  (imported here to be inherited by the forks)
from suspension_preview import cli, plots  # noqa: F401
from suspension_preview.fmi.master import Result
from suspension_preview.signals import COLUMNS

_time = 0.01 * np.arange(64)
_result = Result(_time, {name: np.sin(_time) for name in COLUMNS})
plots.result_histories(io.BytesIO(), _result, _result, "warm")
plots.acceleration_psd(io.BytesIO(), _result, _result, 0.01, "warm")
