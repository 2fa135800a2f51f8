"""The batched simulator's structured loop in compiled code (``simulate(..., method="structured")``).

``structured_loop.c`` makes the steps of :func:`~.structured_simulation.structured_run` (the numpy
loop, ``method="structured-numpy"``) from the same matrices (:class:`~.structured_simulation.StepMatrices`:
``Q``, the estimate's columns it reads, the predictor rows it gives, ``-Kc``, every dropout pattern's
rows; kept per design, :func:`step_matrices`), 16 runs at a time through all their steps, and writes
each signal run-major into a new array of its own (:func:`aligned`). Each product is summed term by term in
column order over ``Q``'s nonzero entries, with no fused multiply-add (``-ffp-contract=off``), while
numpy's products sum every term in BLAS's order: the two loops agree to rounding (within 1e-12 of each
signal's peak, ~2e-15 in the tests), not to the bit; the look-ahead readings are the same to the bit.
The compiled numbers do not depend on the processor: on x86-64 Linux the loop is compiled for AVX2
and for any x86-64 and picked at load time, with every lane's operations the same.

The file is compiled with gcc at first use into the per-user cache (``$XDG_CACHE_HOME/suspension-preview/
structured_loop``, :func:`.clib.compiled`; "building the compiled simulator loop
into ... (about 1 s)" on stderr) and loaded with ctypes; where it cannot be, one line on stderr says why,
once per process, and the simulator steps in numpy.
"""

import ctypes
import weakref
from ctypes import POINTER, Structure, c_int, c_int64, c_void_p
from pathlib import Path

import numpy as np

from ..common import clib
from ..common.clib import STRICT_CFLAGS
from ..core.controller import measurement_limits
from .structured_simulation import LOGGED as STEPPED_LOGGED, StepMatrices

SOURCE = Path(__file__).with_name("structured_loop.c")
#: The project's strict C flags (:data:`.clib.STRICT_CFLAGS`: C99, warnings as errors, no fused
#: multiply-add), then -O3 for the loops over a group's runs.
EXTRA_CFLAGS = ("-O3", "-fPIC", "-shared")


def cflags():
    """The flags the loop is compiled with."""
    return (*STRICT_CFLAGS, *EXTRA_CFLAGS)
#: What the C loop logs, in the order of its output's planes.
LOGGED = (*STEPPED_LOGGED, "control_force", "preview_measurement", "road_rate", "road_height")


class Loop(Structure):
    """``struct sp_loop``: sizes, the step's matrices, the samples and the output."""

    _fields_ = [(name, c_int64) for name in ("runs", "steps", "n", "m", "lt", "preview_steps", "width", "height",
                                              "predictor")] + [
        ("entries_start", c_void_p), ("entries_column", c_void_p), ("entries_value", c_void_p),
        ("estimated", c_int64), ("columns", c_void_p), ("rows_count", c_int64), ("rows", c_void_p),
        ("minus_Kc", c_void_p), ("limits", c_void_p), ("dropout_start", c_void_p), ("dropout_rows", c_void_p),
        ("dropout_Q", c_void_p), ("rates", c_void_p), ("rate_steps", c_int64), ("sensors", c_void_p),
        ("preview_noise", c_void_p),
        ("noise_steps", c_int64), ("heights", c_void_p), ("height_steps", c_int64), ("logged", c_void_p)]


def library():
    """The compiled ``sp_structured_run``, or None (the reason said on stderr once)."""
    return clib.compiled(SOURCE, cflags(), "sp_structured_run", ((POINTER(Loop),), c_int),
                         "the compiled simulator loop", "the simulator steps in numpy", progress=True)


def compiled_run(run, design, lt, draws, steps, names):
    """:func:`~.structured_simulation.structured_run` made by ``run`` (:func:`library`): the look-ahead
    readings (runs, steps) and the signals ``names`` and the road's as rows, name -> (steps, runs)
    (transposed views of run-major arrays)."""
    logged = [aligned((draws.rates.shape[0], steps)) for _ in LOGGED]  # arrays of their own: each freed alone
    loop, _arrays = plan(design, lt, draws, steps, logged)
    if run(ctypes.byref(loop)) != 0:
        raise MemoryError("the compiled simulator loop could not allocate its state")
    signals = dict(zip(LOGGED, logged))
    return signals["preview_measurement"], {name: signals[name].T for name in (*names, "road_rate", "road_height")}


def aligned(shape):
    """A new float64 array of ``shape`` that starts on a 64-byte boundary (a cache line: the C loop writes
    whole lines past the cache)."""
    size = int(np.prod(shape))
    block = np.empty(size + 8)
    start = (-block.ctypes.data % 64) // 8
    return block[start:start + size].reshape(shape)


def plan(design, lt, draws, steps, logged):
    """The :class:`Loop` of ``steps`` steps of ``draws``' runs into ``logged`` (one (runs, steps) array of
    :func:`aligned` per name of :data:`LOGGED`), and the arrays it points into (to be kept alive while it
    is used)."""
    sizes, matrices = step_matrices(design)
    samples = [np.ascontiguousarray(a) for a in (draws.rates, draws.sensors, draws.preview_noise, draws.heights)]
    pointers = {name: array.ctypes.data for name, array in matrices.items()}
    planes = (c_void_p * len(LOGGED))(*(a.ctypes.data for a in logged))
    loop = Loop(runs=draws.rates.shape[0], steps=steps, lt=lt, preview_steps=design.preview_steps,
                noise_steps=draws.steps, height_steps=draws.heights.shape[1], rate_steps=draws.count,
                logged=ctypes.addressof(planes), **sizes, **pointers,
                **dict(zip(("rates", "sensors", "preview_noise", "heights"), (a.ctypes.data for a in samples))))
    return loop, (matrices, samples, planes)


_MATRICES = weakref.WeakKeyDictionary()  # design -> its step_matrices


def step_matrices(design):
    """The sizes (name -> int) and the arrays (name -> contiguous array) of :class:`Loop` that depend on the
    design only: ``Q``'s nonzero entries, the estimate's columns, the predictor rows, ``-Kc``, the
    readings' limits and every dropout pattern's rows (pattern p: bit i set when channel i arrived).
    Kept for each design while it lives."""
    found = _MATRICES.get(design)
    if found is not None:
        return found
    step = StepMatrices(design)
    (rows, Q), m, n = step.full, step.m, step.n
    dropouts = [step.dropout([(p >> i) & 1 for i in range(m)]) for p in range(2 ** m - 1)]
    width = Q.shape[1]
    entry_rows, entry_columns = np.nonzero(Q)  # row by row, columns ascending
    integers = {"entries_start": np.searchsorted(entry_rows, np.arange(Q.shape[0] + 1)),
                "entries_column": entry_columns, "columns": step.columns, "rows": rows,
                "dropout_start": np.cumsum([0] + [len(r) for r, _ in dropouts] + [0]),
                "dropout_rows": np.concatenate([r for r, _ in dropouts] + [np.zeros(1, dtype=int)])}  # never empty
    reals = {"entries_value": Q[entry_rows, entry_columns], "minus_Kc": -np.asarray(design.Kc, dtype=float).ravel(),
             "limits": measurement_limits(design),
             "dropout_Q": np.vstack([q for _, q in dropouts] + [np.zeros((1, width))])}
    matrices = {**{k: np.ascontiguousarray(v, dtype=np.int64) for k, v in integers.items()},
                **{k: np.ascontiguousarray(v, dtype=np.float64) for k, v in reals.items()}}
    sizes = {"n": n, "m": m, "width": width, "height": Q.shape[0], "predictor": step.predictor,
             "estimated": len(step.columns), "rows_count": len(rows)}
    _MATRICES[design] = found = (sizes, matrices)
    return found


def library_path():
    """Where the compiled loop of this source, these flags and this machine is kept."""
    return clib.library_path(SOURCE, cflags())
