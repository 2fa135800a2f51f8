"""Real-time pacing of the master, and the step latencies it measures.

A paced run gives step ``k`` (from ``t_k`` to ``t_k+1``) the wall-clock slot
``[w0 + k P, w0 + (k+1) P)``, with ``P = h / factor`` the period and ``w0`` the wall-clock time at
which the first step starts. The master waits for the start of a step's slot, runs the step (the
exchange at ``t_k``, the row, every FMU's doStep) and counts an **overrun** when the step finishes
after the end of its slot. A run that falls behind is not slowed further: the next step starts at
once, and the run catches up if later steps leave room. The last step's slot is waited out, so an
on-time run takes ``steps P`` of wall-clock time.

A virtual machine's step can be late for want of a CPU: the hypervisor may run other guests on
it. The run reports that time too (``stolen_time``, from the ``steal`` column of /proc/stat), so
that an overrun can be told from a step that was too slow.

Latencies (s) are kept in a histogram of logarithmic bins 0.25 % wide, so that memory stays flat
over runs of any length; a percentile is the upper edge of its bin (never below the true value,
at most 0.25 % above it), the maximum is exact.
"""

import math
import os
import time

import numpy as np

from ..errors import check_positive

#: Bin width of the latency histograms: bin ``i`` holds latencies in [RATIO**i, RATIO**(i+1)) ns.
RATIO = 1.0025
_BINS = int(math.log(1e12) / math.log(RATIO)) + 1  # up to 1000 s
PERCENTILES = (("p50", 50.0), ("p99", 99.0), ("p99.9", 99.9))

#: How long a wait sleeps at a time, so that a deferred SIGINT or SIGTERM is acted on promptly (s).
WAIT_SLICE = 0.05


def stolen_ns():
    """CPU time the hypervisor gave to other guests, summed over this machine's CPUs since boot (ns):
    the ``steal`` column of /proc/stat; None where the system does not report it."""
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()
        return int(fields[8]) * 1_000_000_000 // os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


class Latencies:
    """A flat-memory histogram of durations in nanoseconds, with the exact maximum."""

    def __init__(self):
        self.counts = np.zeros(_BINS, dtype=np.int64)
        self.max_ns = 0
        self.count = 0

    def add(self, durations_ns):
        """Record an array of durations (ns, integers >= 0)."""
        d = np.maximum(np.asarray(durations_ns, dtype=np.int64), 1)
        if not d.size:
            return
        bins = np.minimum((np.log(d) / math.log(RATIO)).astype(np.int64), _BINS - 1)
        self.counts += np.bincount(bins, minlength=_BINS)
        self.max_ns = max(self.max_ns, int(d.max()))
        self.count += d.size

    def percentile(self, q):
        """The ``q``-th percentile (0 < q <= 100) in seconds: the upper edge of its bin, capped at the maximum."""
        if not self.count:
            return None
        rank = math.ceil(q / 100.0 * self.count)
        i = int(np.searchsorted(np.cumsum(self.counts), max(rank, 1)))
        return min(RATIO ** (i + 1), self.max_ns) * 1e-9

    def figures(self, sample_time):
        """p50, p99, p99.9 and max in seconds, and each as a fraction of ``sample_time``."""
        seconds = {name: self.percentile(q) for name, q in PERCENTILES}
        seconds["max"] = self.max_ns * 1e-9 if self.count else None
        return {**seconds, "fraction_of_sample_time": {
            k: None if v is None else v / sample_time for k, v in seconds.items()}}


class Pacer:
    """Wall-clock slots for the steps of a run; times the steps and counts overruns.

    ``names``: the FMU instances in the order they are stepped. The master calls :meth:`start`
    before step ``k``, :meth:`mark` after the exchange and after each doStep, :meth:`finish` after
    the step, and :meth:`end` after the last one.
    """

    CHUNK = 4096

    def __init__(self, step_size, factor, names, deferral=None, clock=time.perf_counter_ns, stolen=stolen_ns):
        self.step_size, self.names = step_size, list(names)
        self.factor = check_positive("real_time", factor)
        self.period_ns = step_size / self.factor * 1e9
        self.deferral, self.clock, self.stolen = deferral, clock, stolen
        self.stolen_at_origin = self.stolen_time = None
        self.latencies = {name: Latencies() for name in ["exchange", *self.names, "macro_step"]}
        self.rows = []  # per step: the marks, in ns
        self.marks = None
        self.overruns = 0
        self.worst_lateness_ns = 0
        self.steps = 0
        self.origin = None
        self.wall_time = None

    def _deadline(self, k):
        return self.origin + round(k * self.period_ns)

    def _wait_until(self, deadline_ns):
        while True:
            left = deadline_ns - self.clock()
            if left <= 0 or (self.deferral is not None and self.deferral.signum is not None):
                return
            time.sleep(min(left * 1e-9, WAIT_SLICE))

    def start(self, k):
        """Wait for the slot of step ``k`` (the first call sets the origin) and start timing it."""
        if self.origin is None:
            self.origin = self.clock()
            self.stolen_at_origin = self.stolen()
        else:
            self._wait_until(self._deadline(k))
        self.marks = [self.clock()]

    def mark(self):
        self.marks.append(self.clock())

    def finish(self, k):
        """Step ``k`` is done: an overrun if it ended after its slot."""
        end = self.marks[-1]
        late = end - self._deadline(k + 1)
        if late > 0:
            self.overruns += 1
            self.worst_lateness_ns = max(self.worst_lateness_ns, late)
        self.steps += 1
        self.rows.append(self.marks)
        if len(self.rows) == self.CHUNK:
            self._flush()

    def end(self):
        """Wait out the last step's slot; returns the wall-clock time since the first step started (s).

        Later calls return the same time without waiting.
        """
        self._flush()
        if self.wall_time is None:
            if self.origin is not None:
                self._wait_until(self._deadline(self.steps))
            self.wall_time = 0.0 if self.origin is None else (self.clock() - self.origin) * 1e-9
            now = self.stolen()
            if self.stolen_at_origin is not None and now is not None:
                self.stolen_time = (now - self.stolen_at_origin) * 1e-9
        return self.wall_time

    def _flush(self):
        if not self.rows:
            return
        marks = np.asarray(self.rows, dtype=np.int64)
        self.rows = []
        durations = np.diff(marks, axis=1)  # exchange, then each doStep
        for j, name in enumerate(["exchange", *self.names]):
            self.latencies[name].add(durations[:, j])
        self.latencies["macro_step"].add(marks[:, -1] - marks[:, 0])

    def summary(self, wall_time):
        """The figures of the run, for ``summary.json`` (seconds and fractions of the sample time)."""
        simulated = self.steps * self.step_size
        return {
            "factor": self.factor,
            "period": self.step_size / self.factor,
            "steps": self.steps,
            "simulated_time": simulated,
            "wall_time": wall_time,
            "achieved_factor": simulated / wall_time if wall_time > 0 else None,
            "overruns": self.overruns,
            "worst_lateness": self.worst_lateness_ns * 1e-9,
            "stolen_time": self.stolen_time,
            "latency": {name: lat.figures(self.step_size) for name, lat in self.latencies.items()},
            "stolen_time_note": "CPU time the hypervisor gave to other guests during the run, summed over the "
                                "machine's CPUs (the steal column of /proc/stat; null where not reported): "
                                "a virtual machine's steps can be late for want of a CPU",
            "latency_note": "seconds; per FMU its doStep, 'exchange' the outputs read and inputs set at the "
                            "communication point with the row recorded, 'macro_step' the whole step; percentiles "
                            f"are bin upper edges ({(RATIO - 1) * 100:g} % bins), the maximum is exact",
        }
