"""Real-time pacing of the master, and the step latencies it measures.

A paced run gives step ``k`` (from ``t_k`` to ``t_k+1``) the wall-clock slot
``[w0 + k P, w0 + (k+1) P)``, with ``P = h / factor`` the period and ``w0`` the wall-clock time at
which the first step starts. The master waits for the start of a step's slot, runs the step (the
exchange at ``t_k``, the row, every FMU's doStep) and counts an **overrun** when the step finishes
after the end of its slot. A run that falls behind is not slowed further: the next step starts at
once, and the run catches up if later steps leave room. The last step's slot is waited out, so an
on-time run takes ``steps P`` of wall-clock time.

A step's **wake-up lateness** is how long after it could start it did start: from the later of
its slot's start and the previous step's end (the moment the master is ready for it) to the first
mark of the step; it is the oversleep of the wait plus the master's own time between steps, what a
bench tunes with a real-time priority, a CPU of its own and locked memory (:mod:`.scheduling`).
Step 0 has none (it sets the origin): the figures are over steps 1 .. n-1.

Each overrun is put down to one cause. With ``S`` the slot's length, ``c`` how late the slot's
start found the master (the previous step's lateness, 0 if it was on time), ``w`` the wake-up
lateness and ``d`` the step's duration (first mark to last), the step ends ``c + w + d - S`` after
its slot, and its **slack** is ``S - d``:

* **long step**: ``d > S`` (negative slack), the step alone is longer than its slot; no wake-up
  could have saved it;
* **late wake-up**: ``0 <= S - d < w``, the step fits its slot but woke up too late for it;
* **carried over**: ``w <= S - d``, the step would have fit its slot from an on-time start; it ends
  late because it started behind, after an earlier overrun.

The three counts add up to the overruns; each keeps its worst lateness.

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

from ..common.errors import check_positive

#: Bin width of the latency histograms: bin ``i`` holds latencies in [RATIO**i, RATIO**(i+1)) ns.
RATIO = 1.0025
_BINS = int(math.log(1e12) / math.log(RATIO)) + 1  # up to 1000 s
PERCENTILES = (("p50", 50.0), ("p99", 99.0), ("p99.9", 99.9))
#: The causes an overrun is put down to (see the module's docstring).
CAUSES = ("late_wake_up", "long_step", "carried_over")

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
        self.wake_up = Latencies()
        self.rows = []  # per step: the marks, in ns
        self.wakes = []  # per step from 1: the wake-up lateness, in ns
        self.marks = None
        self.wake_ns = 0
        self.overruns = 0
        self.worst_lateness_ns = 0
        self.causes = {cause: [0, 0] for cause in CAUSES}  # count, worst lateness (ns)
        self.scheduling = {}  # how the thread was run (:func:`.scheduling.scheduled`)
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
            self.marks = [self.clock()]
            self.wake_ns = 0
            return
        ready = max(self._deadline(k), self.marks[-1])  # the slot's start, or the previous step's end
        self._wait_until(self._deadline(k))
        self.marks = [self.clock()]
        self.wake_ns = self.marks[0] - ready
        self.wakes.append(self.wake_ns)

    def mark(self):
        self.marks.append(self.clock())

    def marked(self, times_ns):
        """Marks read elsewhere on the pacer's clock (ns), in order: as many calls of :meth:`mark`."""
        self.marks.extend(times_ns)

    def finish(self, k):
        """Step ``k`` is done: an overrun if it ended after its slot, put down to its cause."""
        end = self.marks[-1]
        late = end - self._deadline(k + 1)
        if late > 0:
            self.overruns += 1
            self.worst_lateness_ns = max(self.worst_lateness_ns, late)
            slack = self._deadline(k + 1) - self._deadline(k) - (end - self.marks[0])
            cause = self.causes["long_step" if slack < 0 else "late_wake_up" if self.wake_ns > slack
                                else "carried_over"]
            cause[0] += 1
            cause[1] = max(cause[1], late)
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
        self.wake_up.add(self.wakes)
        self.wakes = []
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
            "overrun_causes": {cause: {"count": n, "worst_lateness": worst * 1e-9}
                               for cause, (n, worst) in self.causes.items()},
            "stolen_time": self.stolen_time,
            "wake_up_lateness": self.wake_up.figures(self.step_size),
            "latency": {name: lat.figures(self.step_size) for name, lat in self.latencies.items()},
            **self.scheduling,
            "wake_up_lateness_note": "seconds from the later of a step's slot start and the previous step's end "
                                     "to the step's start (the wait's oversleep and the master's time between "
                                     "steps), over steps 1..n-1; percentiles as for the latencies",
            "overrun_causes_note": "each overrun's cause, with S its slot, d its duration, w its wake-up lateness: "
                                   "long_step if d > S; late_wake_up if w > S - d >= 0; carried_over otherwise "
                                   "(it would have fit from an on-time start: it started behind, after an earlier "
                                   "overrun); counts add up to overruns; worst_lateness in seconds",
            "stolen_time_note": "CPU time the hypervisor gave to other guests during the run, summed over the "
                                "machine's CPUs (the steal column of /proc/stat; null where not reported): "
                                "a virtual machine's steps can be late for want of a CPU",
            "latency_note": "seconds; per FMU its doStep, 'exchange' the outputs read and inputs set at the "
                            "communication point with the row recorded, 'macro_step' the whole step; percentiles "
                            f"are bin upper edges ({(RATIO - 1) * 100:g} % bins), the maximum is exact",
        }
