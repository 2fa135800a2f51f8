"""The closed loop of eq. 52 through its structure: a core Lyapunov equation plus recursions along the road.

``p = [xt; xh]`` stacks the plant's augmented state (its true delay ``lt``) and the predictor's (the
design's ``l``). Split it into the **core** (the car's states and the command chains of both, size
``c = 8 + lt + l``) and the **road** (the true road chain and its estimate, ``2 (Np + 1)``). The road does
not depend on the core: the true road is exogenous, and its estimate only takes the look-ahead reading,
which reads the true road, and the newest estimated element, which stays 0 (the car's sensors do not
see the road chain; a structured design's gain corrects the road chain from the look-ahead channel
only). So ``Aq = [[Ac, B], [0, Ar]]`` in the order [core; road], and with the road elements paired
index by index (``w1(k+i)`` and its estimate), ``Ar`` is a block shift: its only non-zero 2 x 2 blocks
are ``(i, i + 1)``. The covariance ``P = Aq P Aq' + Wq`` then splits into

- ``Prr = Ar Prr Ar' + Wrr``: ``Prr[i, j] = A_i Prr[i+1, j+1] A_j' + Wrr[i, j]``, a recursion from the newest
  pair down, O(Np^2);
- ``Pcr = Ac Pcr Ar' + B Prr Ar' + Wcr``: column pair by column pair, ``Pcr[:, j] = Ac Pcr[:, j+1] A_j' + C[:, j]``,
  O(c^2 Np);
- ``Pcc = Ac Pcc Ac' + D``, ``D = Wcc + Ac Pcr B' + B Pcr' Ac' + B Prr B'``: Smith's doubling on the core,
  O(c^3 log).

The command chains cannot leave the core: the command ``u = -Kc xh`` feeds every element of them back,
so they are inside the loop, while the road chain is outside it. The stability bound
``||Aq^(2^j)||_F^(1/2^j)`` of :func:`~.analysis.spectral_radius_bound` is computed on the same blocks:
``[[A1, X], [0, A2]]^2 = [[A1^2, A1 X + X A2], [0, A2^2]]``, ``A2`` a block shift by ``2^j`` (zero once
``2^j`` passes the chain), so O(c^3 + c^2 Np) per squaring instead of O(n^3).

:func:`split` returns None when a stacked loop does not have this structure (a dense design's gain
rounding, a hand-changed system), and the dense computation is used.
"""

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Split:
    """The stacked loop in the order [core; road], the road in pairs (true element, estimate).

    order : (2n,) int           indices of ``p`` in that order
    c : int                     size of the core
    Ac, B, Wcc, Wcr, Wrr        blocks of ``Aq`` and ``Wq`` in that order
    shift : (q - 1, 2, 2)       ``A_i``, the road block ``(i, i + 1)`` of ``Ar`` (q pairs)
    """

    order: np.ndarray
    c: int
    Ac: np.ndarray
    B: np.ndarray
    Wcc: np.ndarray
    Wcr: np.ndarray
    Wrr: np.ndarray
    shift: np.ndarray


def split(Aq, Wq, road_true, road_estimate):
    """The :class:`Split` of ``Aq``, ``Wq`` (None: the blocks of ``Wq`` are None, enough for the stability bound)
    with the road chains at the indices ``road_true`` and ``road_estimate`` of ``p`` (oldest first, the same
    length), or None if the loop lacks the structure."""
    road_true, road_estimate = np.asarray(road_true), np.asarray(road_estimate)
    q = len(road_true)
    if len(road_estimate) != q or q == 0:
        return None
    road = np.stack([road_true, road_estimate], axis=1).reshape(-1)
    core = np.setdiff1d(np.arange(Aq.shape[0]), road)
    order = np.concatenate([core, road])
    A = Aq[np.ix_(order, order)]
    W = None if Wq is None else Wq[np.ix_(order, order)]
    c = len(core)
    if A[c:, :c].any():
        return None
    blocks = A[c:, c:].reshape(q, 2, q, 2).transpose(0, 2, 1, 3)  # (i, j, 2, 2)
    pairs = np.arange(q - 1)
    shift = blocks[pairs, pairs + 1].copy()
    blocks[pairs, pairs + 1] = 0.0
    if blocks.any():
        return None
    Wcc, Wcr, Wrr = (None, None, None) if W is None else (W[:c, :c], W[:c, c:], W[c:, c:])
    return Split(order=order, c=c, Ac=A[:c, :c], B=A[:c, c:], Wcc=Wcc, Wcr=Wcr, Wrr=Wrr, shift=shift)


def _times_shift_transposed(s, X):
    """``X Ar'`` for ``X`` (rows, 2q): block column ``j`` is ``X[:, j+1] A_j'``, the last zero."""
    rows, q = X.shape[0], s.shift.shape[0] + 1
    pairs = X.reshape(rows, q, 2)
    out = np.zeros_like(pairs)
    out[:, :-1] = np.einsum("rjb,jab->rja", pairs[:, 1:], s.shift)
    return out.reshape(rows, 2 * q)


def covariance(s, steady_covariance):
    """The steady-state covariance of ``p`` (2n, 2n) in its own order, from the blocks of ``s``.

    ``steady_covariance(A, W)`` solves the core's ``P = A P A' + W`` (Smith's doubling); it raises
    ``ArithmeticError`` when that does not settle.
    """
    c, A_i = s.c, s.shift
    q = A_i.shape[0] + 1
    # Prr by pairs, from the newest pair down: Prr[i, j] = A_i Prr[i+1, j+1] A_j' + Wrr[i, j].
    W = s.Wrr.reshape(q, 2, q, 2).transpose(0, 2, 1, 3)
    Prr = np.zeros((q, q, 2, 2))
    Prr[q - 1] = W[q - 1]
    for i in range(q - 2, -1, -1):
        Prr[i, i:] = W[i, i:]
        inner = Prr[i + 1, i + 1:]  # Prr[i+1, j+1] for j = i .. q-2
        Prr[i, i:q - 1] += np.matmul(A_i[i] @ inner, A_i[i:].transpose(0, 2, 1))
        Prr[i + 1:, i] = Prr[i, i + 1:].transpose(0, 2, 1)
    Prr = Prr.transpose(0, 2, 1, 3).reshape(2 * q, 2 * q)
    # Pcr by column pairs, from the newest down: Pcr[:, j] = Ac Pcr[:, j+1] A_j' + C[:, j].
    C = (_times_shift_transposed(s, s.B @ Prr) + s.Wcr).reshape(c, q, 2)
    Pcr = np.zeros((c, q, 2))
    Pcr[:, q - 1] = C[:, q - 1]
    for j in range(q - 2, -1, -1):
        Pcr[:, j] = s.Ac @ Pcr[:, j + 1] @ A_i[j].T + C[:, j]
    Pcr = Pcr.reshape(c, 2 * q)
    cross = s.Ac @ Pcr @ s.B.T
    D = s.Wcc + cross + cross.T + s.B @ Prr @ s.B.T
    Pcc = steady_covariance(s.Ac, 0.5 * (D + D.T))
    n2 = len(s.order)
    P = np.empty((n2, n2))
    ordered = np.block([[Pcc, Pcr], [Pcr.T, Prr]])
    P[np.ix_(s.order, s.order)] = ordered
    return P


def spectral_radius_bound(s, squarings=20):
    """:func:`~.analysis.spectral_radius_bound` of ``Aq`` (an upper bound of its spectral radius), computed on
    the blocks of ``s``."""
    A1, X = np.array(s.Ac), np.array(s.B)
    A2 = np.array(s.shift)  # the blocks (i, i + shift) of Ar^(2^j), scaled
    step, q = 1, s.shift.shape[0] + 1
    c = s.c
    log_norm = 0.0
    for _ in range(squarings):
        scale = math.sqrt(np.sum(A1 * A1) + np.sum(X * X) + np.sum(A2 * A2))
        if scale == 0.0:
            return 0.0
        A1, X, A2 = A1 / scale, X / scale, A2 / scale
        log_norm = 2.0 * (log_norm + math.log(scale))
        # X A2: block column j + step of X A2 is X[:, j] A2_j (A2_j the block (j, j + step)).
        XA2 = np.zeros((c, q, 2))
        if len(A2):
            XA2[:, step:] = np.einsum("rjb,jbd->rjd", X.reshape(c, q, 2)[:, :q - step], A2)
        X = A1 @ X + XA2.reshape(c, 2 * q)
        A1 = A1 @ A1
        A2 = np.matmul(A2[:len(A2) - step], A2[step:]) if len(A2) > step else np.zeros((0, 2, 2))
        step *= 2
    scale = math.sqrt(np.sum(A1 * A1) + np.sum(X * X) + np.sum(A2 * A2))
    if scale == 0.0:
        return 0.0
    return math.exp((log_norm + math.log(scale)) / 2.0**squarings)
