"""Bounds before work: the memory a command would take, checked before anything is allocated.

Each estimate counts the arrays the command holds at its peak (float64, 8 bytes a value). A need
over :data:`LIMIT` or over the memory available now (``MemAvailable`` of ``/proc/meminfo``, where
there is one) is refused with a :class:`~.errors.ParameterError` naming the parameter, its value,
the limit and the memory it would take.
"""

from .errors import ParameterError

#: The most memory a command may plan to take (bytes), whatever the machine has.
LIMIT = 8e9

#: Bytes per augmented dimension squared: the closed-loop analysis holds a few (2n x 2n) matrices.
DESIGN_BYTES_PER_N2 = 256
#: Bytes a ``run`` holds beyond the design, whatever its duration: the rows are streamed (chunks of
#: 4096 rows to the CSV, running statistics, the Welch segments, the plot envelope and its last 10 s,
#: the road's blocks), so this is a fixed budget. ``benchmarks/memory.py`` measures the whole process
#: (libraries and FMUs included) flat at about 167 MB from 3600 s to 14,400 s of simulated time.
RUN_BYTES = 64e6
#: Bytes per seed and step of a batched simulation: the samples drawn once per process (road rates and
#: heights for the longest preview, sensor and look-ahead noise, step-major copies: about 50), the loop's
#: rows and their transposes, the 10 logged signals, and one temporary for each peak (tracemalloc
#: measures 149 at a preview of 100 samples).
BATCH_BYTES_PER_SAMPLE = 152


def design_bytes(dimension):
    """Memory the design and the closed-loop analysis of an augmented state of ``dimension`` take (bytes)."""
    return DESIGN_BYTES_PER_N2 * dimension * dimension


def available():
    """Memory available to a new allocation now (bytes), or None where the system does not say."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def size_text(nbytes):
    """``512 MB``, ``51 GB``: a size in decimal units, two significant digits."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if nbytes >= scale:
            return f"{nbytes / scale:.2g} {unit}"
    return f"{nbytes:.0f} B"


def check(parameter, value, need, what):
    """Raise :class:`ParameterError` if ``need`` bytes exceed :data:`LIMIT` or the memory available."""
    free = available()
    if need > LIMIT:
        rule = f"over the limit of {size_text(LIMIT)}"
    elif free is not None and need > free:
        rule = f"over the {size_text(free)} available (limit {size_text(LIMIT)})"
    else:
        return
    raise ParameterError(f"{parameter} = {value}: {what} would take about {size_text(need)} of memory, {rule}")


def _dimension(scenario):
    c = scenario.controller
    return 5 + c.delay_steps + c.preview_steps


def check_design(scenario):
    """Refuse a design whose augmented state would not fit in memory."""
    n = _dimension(scenario)
    c = scenario.controller
    check("controller.delay + controller.preview", f"{c.delay!r} s + {c.preview!r} s (augmented state {n})",
          design_bytes(n), "the design")


def run_bytes(scenario):
    """Memory a ``run`` of ``scenario`` takes beyond the libraries and the FMUs (bytes)."""
    return design_bytes(_dimension(scenario)) + RUN_BYTES


def check_run(scenario):
    """Refuse a run that would not fit in memory, naming the duration (or the design when it dominates)."""
    check_design(scenario)
    check("simulation.duration", f"{scenario.duration!r} s ({scenario.steps} samples of "
          f"{scenario.controller.sample_time!r} s)", run_bytes(scenario), "the run")


def check_batch(parameter, seeds, steps, dimension, processes=1):
    """Refuse a batched simulation of ``seeds`` runs of ``steps`` samples (one in each of ``processes``
    at once) that would not fit in memory."""
    where = f" in each of {processes} processes" if processes > 1 else ""
    check(parameter, seeds, processes * (BATCH_BYTES_PER_SAMPLE * seeds * steps + design_bytes(dimension)),
          f"{seeds} runs of {steps} samples at once{where}")
