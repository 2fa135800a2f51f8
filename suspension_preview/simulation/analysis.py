"""Closed-loop statistics of eq. 52, the delay-mismatch case and the passive baseline.

The plant is modelled with its true delay ``l_t`` and the controller with the delay ``l_d`` it
was designed for; stacking ``p = [xt; xh]`` gives ``p(k+1) = Aq p(k) + wq(k)``. Steady-state
covariances come from Smith's doubling, ``P = sum_k Aq^k Wq Aq'^k``, which sums positive terms only
and needs ``log2`` of the settling time in steps. Stability is judged from ``||Aq^(2^j)||^(1/2^j)``
for ``2^20`` powers, an upper bound of the spectral radius. The nilpotent shift blocks cannot
push it above 1: in floating point a length-m shift looks like radius ``eps^(1/m)`` (~0.7), which
is also where ``eig`` scatters its zero eigenvalues, so neither raw eigenvalues nor this bound
mean anything below that floor; the closed loops here sit at ~0.98, well above it.

A design without the look-ahead sensor (``controller.lookahead = false``) is stacked the same way:
the plant's model then has the same two measured channels as the controller's.
"""

import math
from dataclasses import dataclass

import numpy as np

from ..common.errors import ParameterError, steps_of
from ..core.discretize import discretize
from ..core.lqg import system_for
from ..core.road import road_rate_intensity
from ..core.scenario import Scenario
from ..core.signals import PERFORMANCE
from . import structured_analysis

SIGNALS = PERFORMANCE
#: How :func:`analyze` computes: through the structure of the stacked loop (default) or dense (the reference).
METHODS = ("structured", "dense")


@dataclass(frozen=True)
class ClosedLoop:
    """Steady-state closed loop of a design on a plant (SI units).

    Attributes
    ----------
    stable : bool
    spectral_radius : float       upper bound of the spectral radius of Aq (tight to ~1e-5 above ~0.7)
    rms : dict                    RMS at the sampling instants of ``SIGNALS`` (m/s^2, m, m, N);
                                  inf when unstable
    performance_index : float     the true cost of eq. 42 per unit time, from the covariance (unit "1", as J
                                  of eq. 51: see :func:`~.lqg.performance_index`)
    design_delay_steps, plant_delay_steps : int
    covariance : (2n, 2n) array or None    steady-state covariance of ``[xt; xh]``
    """

    stable: bool
    spectral_radius: float
    rms: dict
    performance_index: float
    design_delay_steps: int
    plant_delay_steps: int
    covariance: np.ndarray = None


def analyze(design, plant_delay=None, method="structured"):
    """Closed loop of ``design`` on a plant whose actuator delay is ``plant_delay`` (s).

    ``plant_delay`` defaults to the scenario's true delay (``plant.delay``, itself defaulting
    to the design's delay).

    Parameters
    ----------
    design : Design
    plant_delay : float, optional
    method : {"structured", "dense"}
        How the covariance and the stability bound are computed: through the structure of the
        stacked loop (default, :mod:`.structured_analysis`: a Lyapunov equation on the core of the car
        states and command chains, recursions along the road chains; O(c^3 + c^2 Np), c = 8 + l + lt)
        or on the whole 2n x 2n matrix (the reference, O(n^3)). They agree to 1e-9 relative; a loop
        without that structure is computed dense either way.

    Returns
    -------
    ClosedLoop
    """
    sc = design.scenario
    ts = design.sample_time
    plant_delay = sc.true_delay if plant_delay is None else plant_delay
    lt = steps_of("plant.delay", plant_delay, ts)
    truth = _truth(design, lt)
    ctrl = design.system
    Kc, Ke = design.Kc, design.Ke
    nt = truth.dimension

    Aq = _stacked(design, truth)
    Wq = np.zeros_like(Aq)
    Wq[truth.lookahead_index, truth.lookahead_index] = truth.Wa
    Wq[nt:, nt:] = Ke @ ctrl.Va @ Ke.T

    # Rows over p of the signals at t_k; u(k) = -Kc xh.
    command = np.concatenate([np.zeros(nt), -Kc])
    force = np.concatenate([truth.force_row, np.zeros(ctrl.dimension)]) + truth.force_direct * command
    # The plant part of p is its head, so the rows of the car's outputs are their values at the
    # columns of I (p, 4).
    rows = {
        "body_acceleration": sc.vehicle.body_acceleration(np.eye(Aq.shape[0], 4), force),
        "suspension_travel": _unit(0, Aq.shape[0]),
        "tire_deflection": _unit(1, Aq.shape[0]),
        "control_force": force,
    }

    if method not in METHODS:
        raise ParameterError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    blocks = None if method == "dense" else _split(Aq, Wq, truth, ctrl)
    radius = spectral_radius_bound(Aq) if blocks is None else structured_analysis.spectral_radius_bound(blocks)
    try:
        if radius >= 1.0:
            P = None
        else:
            P = steady_covariance(Aq, Wq) if blocks is None else structured_analysis.covariance(blocks,
                                                                                                steady_covariance)
    except ArithmeticError:  # marginal: the bound is just below 1 but the sum does not settle
        P = None
    if P is None:
        return ClosedLoop(False, radius, {s: math.inf for s in SIGNALS}, math.inf, design.delay_steps, lt)
    rms = {name: math.sqrt(max(float(r @ P @ r), 0.0)) for name, r in rows.items()}
    # True cost in the plant's own coordinates (eq. 42): E[xt'Qa xt + 2 xt'Na u + Ra u^2] / Ts.
    Pxx = P[:nt, :nt]
    Pxu = P[:nt] @ command
    Puu = float(command @ P @ command)
    cost = (np.sum(truth.Qa * Pxx) + 2.0 * truth.Na @ Pxu + truth.Ra * Puu) / ts
    return ClosedLoop(True, radius, rms, float(cost), design.delay_steps, lt, P)


def closed_loop_matrix(design, plant_delay_steps):
    """``Aq`` of eq. 52 for ``design`` on a plant delayed by ``plant_delay_steps`` samples (the
    matrix whose :func:`spectral_radius_bound` is :func:`analyze`'s stability verdict)."""
    return _stacked(design, _truth(design, plant_delay_steps))


def closed_loop_radius(design, plant_delay_steps):
    """:func:`spectral_radius_bound` of :func:`closed_loop_matrix` (the stability verdict of :func:`analyze`,
    < 1 when stable), through the structure of the loop when it has it (:mod:`.structured_analysis`)."""
    truth = _truth(design, plant_delay_steps)
    Aq = _stacked(design, truth)
    blocks = _split(Aq, None, truth, design.system)
    return spectral_radius_bound(Aq) if blocks is None else structured_analysis.spectral_radius_bound(blocks)


def _split(Aq, Wq, truth, ctrl):
    """The :class:`~.structured_analysis.Split` of the stacked loop of ``truth`` and ``ctrl``, or None."""
    nt = truth.dimension
    return structured_analysis.split(Aq, Wq, np.arange(truth.road_index, nt),
                                     nt + np.arange(ctrl.road_index, ctrl.dimension))


def _truth(design, plant_delay_steps):
    """The augmented model of the plant with ``plant_delay_steps`` (the design's own when they agree)."""
    if plant_delay_steps == design.delay_steps:
        return design.system
    return system_for(design.scenario, plant_delay_steps, design.disc)


def _stacked(design, truth):
    """``Aq`` of eq. 52: the plant's augmented model ``truth`` and the design's predictor, stacked."""
    ctrl, Kc, Ke = design.system, design.Kc, design.Ke
    return np.block([
        [truth.Fa, -np.outer(truth.Ga, Kc)],
        [Ke @ truth.Ca, ctrl.Fa - np.outer(ctrl.Ga, Kc) - Ke @ (ctrl.Ca + np.outer(truth.Dy - ctrl.Dy, Kc))],
    ])


def passive(scenario=None):
    """Steady-state RMS of the passive car (u = 0) on the same discrete road model.

    Only the sampled car and the road are needed: ``x(k+1) = F x + H w1(k)`` with ``w1(k)`` of
    variance ``Wa = Rw / Ts`` (eq. 49), as in the augmented model.

    Returns a dict of ``body_acceleration`` (m/s^2), ``suspension_travel`` and
    ``tire_deflection`` (m); inf for an undamped car, whose response grows without bound.
    """
    sc = Scenario() if scenario is None else scenario
    c, r = sc.controller, sc.road
    disc = discretize(sc.vehicle, c.weights, c.sample_time)
    F, H = disc.F, disc.H
    if max(abs(np.linalg.eigvals(F))) >= 1.0 - 1e-12:  # an undamped car: no steady state
        return {name: math.inf for name in SIGNALS[:3]}
    variance = road_rate_intensity(r.roughness_value, r.speed) / disc.sample_time  # Wa of eq. 49
    P = steady_covariance(F, np.outer(H, H) * variance)
    ca = sc.vehicle.body_acceleration_row
    return {
        "body_acceleration": math.sqrt(float(ca @ P @ ca)),
        "suspension_travel": math.sqrt(P[0, 0]),
        "tire_deflection": math.sqrt(P[1, 1]),
    }


def spectral_radius_bound(A, squarings=20):
    """``||A^(2^j)||_F^(1/2^j)`` by repeated normalized squaring: an upper bound of rho(A).

    Any consistent norm gives an upper bound; with ``2^20`` powers a transient amplification ``c``
    (and the Frobenius norm's ``sqrt(n)``) inflates it by only ``c^(1e-6)``.
    """
    B = np.asarray(A, dtype=float)
    log_norm = 0.0
    for _ in range(squarings):
        scale = np.linalg.norm(B)
        if scale == 0.0:
            return 0.0
        B = B / scale
        log_norm = 2.0 * (log_norm + math.log(scale))
        B = B @ B
    scale = np.linalg.norm(B)
    if scale == 0.0:
        return 0.0
    return math.exp((log_norm + math.log(scale)) / 2.0**squarings)


def steady_covariance(A, W, max_doublings=64):
    """Solve ``P = A P A' + W`` for a stable A by Smith's doubling (P symmetric, PSD).

    Raises ``ArithmeticError`` if the doubling has not converged after ``max_doublings``.
    """
    P = np.array(W, dtype=float)
    Ak = np.array(A, dtype=float)
    for _ in range(max_doublings):
        P = P + Ak @ P @ Ak.T
        Ak = Ak @ Ak
        if np.abs(Ak).max() < 1e-17:
            return 0.5 * (P + P.T)
    raise ArithmeticError(f"covariance did not converge in {max_doublings} doublings (marginally stable?)")


def _unit(i, n):
    e = np.zeros(n)
    e[i] = 1.0
    return e

