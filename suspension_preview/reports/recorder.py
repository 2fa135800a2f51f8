"""What a run records as it goes: the sink a co-simulation writes its rows to, chunk by chunk.

A :class:`RunRecorder` writes the rows to the result CSV and keeps, without holding the rows, what
the summary and the plots need: the ride statistics (:class:`~.metrics.RideStatistics`), the
Welch PSD of body acceleration and a plot trace (the min/max envelope of the whole run and its last
:data:`WINDOW` seconds at full resolution). Its memory does not depend on the run's length.
"""

import numpy as np

from ..core.signals import PERFORMANCE
from .chunk_statistics import Trace, WelchPSD
from .files import CsvWriter
from .metrics import RideStatistics

#: Seconds of the end of a run that the plots show at full resolution.
WINDOW = 10.0
#: Samples per segment of the acceleration PSD.
PSD_SEGMENT = 512
#: Bins of the envelope of a whole run.
ENVELOPE_BINS = 600


class RunRecorder:
    """The sink of one co-simulation: CSV rows, running ride statistics, the PSD and the plot trace.

    Parameters
    ----------
    csv_path : path or None  the CSV to write (moved into place by :meth:`close`); None writes none
    scenario : Scenario
    rows : int            the rows the run will have at most (``scenario.steps + 1``)
    """

    def __init__(self, csv_path, scenario, rows):
        ts = scenario.controller.sample_time
        self.csv = None if csv_path is None else CsvWriter(csv_path)
        self._rows = 0
        self.statistics = RideStatistics(scenario)
        self.psd = WelchPSD(ts, PSD_SEGMENT)
        self.trace = Trace(PERFORMANCE, rows, ENVELOPE_BINS, round(WINDOW / ts) + 1)

    @property
    def rows(self):
        """Rows recorded so far."""
        return self._rows

    def write(self, time, values):
        """Take rows from the master: ``time`` (s, 1-D) and ``values`` (name -> 1-D array)."""
        if "control_force" not in values:  # the passive car: no force
            values = {**values, "control_force": np.zeros(len(time))}
        if self.csv is not None:
            self.csv.write(time, values)
        self._rows += len(time)
        self.statistics.update(values)
        self.psd.update(values["body_acceleration"])
        self.trace.update(time, values)

    def metrics(self):
        """:func:`~.metrics.ride_metrics` of every row recorded."""
        return self.statistics.result()

    def close(self):
        """Finish the CSV (safe to call twice)."""
        if self.csv is not None:
            self.csv.close()
