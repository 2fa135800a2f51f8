"""The predictor's step (eq. 46) through the shift structure of the augmented state.

With every reading at hand the step is ``[xh(k+1); u(k+1)] = W [xh(k); ya(k)]`` (``W`` of
:func:`~.controller.one_matrix_step`, (n + 1) x (n + m)). Most of its rows are a pure shift: element
``i`` of the command chain ``u(k-l) .. u(k-1)`` or of the road chain ``w1(k) .. w1(k+Np)`` takes element
``i + 1``, except each chain's newest element and the rows the predictor gain corrects. Only the other
rows are dense: the car's four states, the newest command ``u(k)``, the road elements the gain corrects
(with the structured design the one the look-ahead sensor has just read) and the newest road element,
and ``u(k+1)`` (:func:`step_rows`: about 8 of them; ``W - [Fa 0; 0 0]`` has rank 5).

So ``[xh; ya]`` lives in a window sliding along a buffer (:class:`Window`): a step is the product of
those few rows with the window, the window's start moved on by one (the shift of both chains at once:
no data copied; the newest command takes the place of the road element that leaves), and the product's
values written into their rows. The chains' shifts cost nothing and the product is O(rows n); once every
``S = n + m`` steps the window is moved back to the buffer's start (one copy of ``xh``, O(1) per step on
average).

This holds for an :class:`~.augment.AugmentedSystem` of :func:`~.augment.augment`'s layout (checked by
:func:`~.structured_design.structure_of`) and any gains: a row is left out only where ``W`` has exactly
the shift's row, and the rows computed are ``W``'s own, so the result is the dense step's to rounding.
A gain that is dense along the chains (a dense design's rounding) leaves few rows out, which is still
right, only not cheaper.
"""

from dataclasses import dataclass

import numpy as np

from ..common.readonly import freeze_arrays, read_only
from .structured_design import structure_of


def applies(system):
    """Whether ``system`` has the layout the structured step assumes (:func:`~.structured_design.structure_of`)."""
    return structure_of(system) is not None


def shift_rows(system):
    """Indices ``i`` of ``xh`` whose next value is a chain's shift, ``xh(k+1)[i] = xh(k)[i+1]``, when the gain
    does not correct them: every element of both chains but the newest."""
    iu, iw, n = system.command_index, system.road_index, system.dimension
    return np.concatenate([np.arange(iu, iw - 1), np.arange(iw, n - 1)]).astype(int)


@dataclass(frozen=True)
class StepRows:
    """The rows of a step's ``W`` that are not a pure shift (read-only arrays).

    W : (r + 1, n + m)     those rows of ``W``, then its last row (``u(k+1)``)
    rows : (r,) int        the elements of ``xh(k+1)`` the first r rows give, ascending
                           (the car's four states first)
    """

    W: np.ndarray
    rows: np.ndarray

    def __post_init__(self):
        freeze_arrays(self)


def step_rows(system, W):
    """The :class:`StepRows` of the step matrix ``W`` ((n + 1) x (n + m)) of ``system``."""
    n = system.dimension
    chain = shift_rows(system)
    shift = np.zeros((len(chain), W.shape[1]))
    shift[np.arange(len(chain)), chain + 1] = 1.0
    pure = np.zeros(n, dtype=bool)
    pure[chain] = (W[chain] == shift).all(axis=1)
    rows = np.flatnonzero(~pure)
    return StepRows(W=np.ascontiguousarray(np.vstack([W[rows], W[n:n + 1]])), rows=rows)


def predictor_rows(system, gain, channels, also=()):
    """The predictor's step on ``[xh; ya; u]`` without the command's feedback: the rows of
    ``xh(k+1) = (Fa - K Ca) xh + K ya + (Ga - K Dy) u`` (eq. 46) that are not a chain's shift, for the
    predictor ``gain`` (n, k) of the ``channels`` (bool mask, (m,)) that arrived.

    Returns ``(rows, P)``: the elements of ``xh(k+1)`` (the car's four first; ``also`` added to them)
    and their matrix
    ``P`` (r, n + m + 1) on ``[xh; ya; u]``, zero in the column of a channel that did not arrive. Its
    columns are zero but for a few contiguous ranges (:func:`column_ranges`): the car's states and the
    force in effect, the oldest road element, the newest with the readings and ``u``.
    """
    s = system
    n, m = s.dimension, len(s.channels)
    K = np.zeros((n, m))
    K[:, np.asarray(channels, dtype=bool)] = gain
    P = np.hstack([s.Fa - K @ s.Ca, K, (s.Ga - K @ s.Dy)[:, None]])
    chain = shift_rows(s)
    shift = np.zeros((len(chain), P.shape[1]))
    shift[np.arange(len(chain)), chain + 1] = 1.0
    pure = np.zeros(n, dtype=bool)
    pure[chain] = (P[chain] == shift).all(axis=1)
    pure[np.asarray(also, dtype=int)] = False
    rows = np.flatnonzero(~pure)
    return rows, read_only(P[rows])


def column_ranges(P):
    """``[(start, stop), ...]``: the contiguous ranges of ``P``'s columns that are not all zero."""
    used = np.flatnonzero(P.any(axis=0))
    if not len(used):
        return []
    breaks = np.flatnonzero(np.diff(used) > 1)
    starts = np.concatenate([used[:1], used[breaks + 1]])
    stops = np.concatenate([used[breaks], used[-1:]]) + 1
    return list(zip(starts.tolist(), stops.tolist()))


class Window:
    """``xh`` of one run or of many and ``m`` slots after it (the readings), as a window of ``n + m`` rows
    sliding along a buffer.

    :attr:`buffer` has ``n + m + S`` rows (``S = n + m``), each a scalar or a row of ``runs`` values; the
    window is ``buffer[head:head + n + m]``: ``xh`` (n) then the slots (m). :meth:`advance` moves
    it on by one, which shifts both chains; :meth:`make_room` moves it back to the start when it reaches
    the end.
    """

    def __init__(self, n, m, runs=None):
        self.n, self.m = n, m
        self.slack = n + m  # how far the window moves before it is moved back
        self.buffer = np.zeros((2 * (n + m),) if runs is None else (2 * (n + m), runs))
        self.head = 0

    @property
    def estimate(self):
        """``xh`` (a view)."""
        return self.buffer[self.head:self.head + self.n]

    def make_room(self):
        """Move the window back to the buffer's start if it cannot move on (once every ``S`` steps)."""
        if self.head == self.slack:
            self.buffer[:self.n] = self.buffer[self.head:self.head + self.n]
            self.head = 0

    def place(self, estimate, head):
        """Put ``estimate`` (n, ...) at ``head`` (0 .. S), the rest of the buffer zero."""
        self.buffer[...] = 0.0
        self.head = head
        self.buffer[head:head + self.n] = estimate
