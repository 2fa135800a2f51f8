"""Discretization of the plant and the cost by precise integration (eqs. 20, 25-39).

Over one sample with the force and the road rate held, ``x(k+1) = F x + G u(k-l) + H w1(k)``,
and the cost of one sample is ``x'Q1 x + 2 x'Q12 u(k-l) + Q21 u(k-l)^2 + Q22 u(k)^2``.

All integrals are computed on ``tau = Ts / 2^Nk`` by a Taylor series and then doubled ``Nk``
times (eqs. 34-39). ``F`` is carried as ``F - I`` through the doublings, so the small increment
is never rounded against the identity (Zhong's precise integration).
"""

from dataclasses import dataclass

import numpy as np

from ..common.errors import ParameterError, check_positive
from ..common.readonly import freeze_arrays
from .cost import cost_matrices

#: Taylor terms kept on tau; with ||A tau|| <= 0.1 the first dropped term is below 1e-18.
_TAYLOR_ORDER = 12


@dataclass(frozen=True)
class Discretization:
    """Sampled plant and cost of one sample time (SI units, shapes for the 4-state car).

    Attributes
    ----------
    F : (4, 4)      exp(A Ts)
    G1 : (4, 4)     int_0^Ts exp(A t) dt
    Z : (4, 4)      int_0^Ts G1(t) dt
    G : (4,)        G1 B, force input (per N)
    H : (4,)        G1 E, road-rate input (per m/s)
    Q1 : (4, 4)     int F' Q F
    Q12 : (4,)      int F' Q G + G1' N
    Q21 : float     int G' Q G + 2 B' Z' N + R21 Ts
    Q22 : float     R22 Ts
    sample_time : float   Ts (s)

    The arrays are read-only (copies of those given).
    """

    F: np.ndarray
    G1: np.ndarray
    Z: np.ndarray
    G: np.ndarray
    H: np.ndarray
    Q1: np.ndarray
    Q12: np.ndarray
    Q21: float
    Q22: float
    sample_time: float

    def __post_init__(self):
        freeze_arrays(self)


def precise_integration(A, Q, sample_time, doublings=10):
    """Return ``F - I, G1, Z, Q1, W12, W22`` over one sample by precise integration.

    ``W12 = int_0^Ts F(t)' Q G1(t) dt`` and ``W22 = int_0^Ts G1(t)' Q G1(t) dt`` are the
    input-free forms of ``Q12t`` and ``Q21t`` (``Q12t = W12 B``, ``Q21t = B' W22 B``).

    Parameters
    ----------
    A : (n, n) array
        Continuous state matrix.
    Q : (n, n) array
        Symmetric state weight.
    sample_time : float
        Ts (s), > 0.
    doublings : int
        Nk, the number of doublings; the series runs on ``Ts / 2^Nk`` (paper: 10).
    """
    A = np.asarray(A, dtype=float)
    Q = np.asarray(Q, dtype=float)
    n = A.shape[0]
    tau = sample_time / 2.0**doublings
    doublings += _extra_doublings(A, tau)
    tau = sample_time / 2.0**doublings

    # Taylor coefficients of F(s) = sum Fn s^n and of the integrands (derivatives in brackets):
    #   M(s) = F'QF,  M' = A'M + MA;   P(s) = F'QG1, P' = A'P + M;   S(s) = G1'QG1, S' = P + P'.
    Ta = np.zeros((n, n))
    G1 = np.zeros((n, n))
    Z = np.zeros((n, n))
    Q1 = np.zeros((n, n))
    W12 = np.zeros((n, n))
    W22 = np.zeros((n, n))
    Fn = np.eye(n)
    M = Q.copy()
    P = np.zeros((n, n))
    S = np.zeros((n, n))
    power = 1.0  # tau^n
    for order in range(_TAYLOR_ORDER + 1):
        # int_0^tau c s^n ds = c tau^(n+1) / (n+1); G1 = int F, Z = int G1.
        if order:
            Ta += Fn * power
        G1 += Fn * (power * tau / (order + 1))
        Z += Fn * (power * tau * tau / ((order + 1) * (order + 2)))
        Q1 += M * (power * tau / (order + 1))
        W12 += P * (power * tau / (order + 1))
        W22 += S * (power * tau / (order + 1))
        k = order + 1
        Fn = A @ Fn / k
        S = (P + P.T) / k
        P = (A.T @ P + M) / k
        M = (A.T @ M + M @ A) / k
        power *= tau

    t = tau
    for _ in range(doublings):
        # eqs. 34-39 with F = I + Ta, evaluated at t before the update.
        TaG1 = Ta @ G1
        Q1G1 = Q1 @ G1
        W22 = 2.0 * W22 + W12.T @ G1 + G1.T @ W12 + G1.T @ Q1G1
        W12 = 2.0 * W12 + Ta.T @ W12 + Q1G1 + Ta.T @ Q1G1
        Q1 = 2.0 * Q1 + Ta.T @ Q1 + Q1 @ Ta + Ta.T @ Q1 @ Ta
        Z = 2.0 * Z + Z @ Ta + G1 * t
        G1 = 2.0 * G1 + TaG1
        Ta = 2.0 * Ta + Ta @ Ta
        t *= 2.0
    return Ta, G1, Z, 0.5 * (Q1 + Q1.T), W12, 0.5 * (W22 + W22.T)


def _extra_doublings(A, tau):
    """Doublings to add so that ``||A tau|| <= 0.1`` (only for unusually stiff parameters)."""
    norm = np.linalg.norm(A, 1) * tau
    return max(0, int(np.ceil(np.log2(norm / 0.1)))) if norm > 0.1 else 0


def discretize(car, weights, sample_time, doublings=10):
    """Sample the quarter car and its cost at ``sample_time`` (s) by precise integration.

    Parameters
    ----------
    car : QuarterCar
    weights : CostWeights
    sample_time : float
        Ts (s), > 0.
    doublings : int
        Nk (paper: 10).

    Returns
    -------
    Discretization
    """
    sample_time = check_positive("sample_time", sample_time, "s")
    if not isinstance(doublings, (int, np.integer)) or not 0 <= doublings <= 60:
        raise ParameterError(f"doublings must be an integer in 0..60, got {doublings!r}")
    A, B, E, _, _ = car.matrices()
    Q, N, R21, R22 = cost_matrices(car, weights)
    Ta, G1, Z, Q1, W12, W22 = precise_integration(A, Q, sample_time, doublings)
    return Discretization(
        F=np.eye(4) + Ta,
        G1=G1,
        Z=Z,
        G=G1 @ B,
        H=G1 @ E,
        Q1=Q1,
        Q12=W12 @ B + G1.T @ N,
        Q21=float(B @ W22 @ B + 2.0 * B @ Z.T @ N + R21 * sample_time),
        Q22=R22 * sample_time,
        sample_time=sample_time,
    )
