"""Delay-aware stochastic optimal preview LQG design (eqs. 43-51).

``u(k) = -Kc xh(k)`` with the one-step Kalman predictor
``xh(k+1) = Fa xh + Ga u + Ke (ya - Ca xh - Dy u)``, ``xh(0) = 0``. With
``controller.lookahead = false`` the same equations hold on the augmented system without the
look-ahead channel (see :mod:`.augment`): the delay-aware LQG that has no preview.

:func:`design_lqg` is the computation, a pure function of the scenario; :func:`design` is the
same with a cache on the inputs that matter. A design's arrays are read-only, so the cached
design that many callers share cannot be changed by one of them.

Two methods give the same design: ``method="structured"`` (the default) solves the car's 4 x 4
DAREs and the recursions along the command and road chains (:mod:`.structured_design`,
O((4 + l)^2 (l + Np)) plus O(n^2) to write out ``Pc, Pe``, instead of O(n^3)); ``method="dense"``
solves both n x n DAREs with scipy, the reference it is tested against (gains to 1e-9, J to 1e-10,
relative). An augmented system that does not have :func:`~.augment.augment`'s layout (a hand-changed
one) is solved dense either way, and so is one whose 4 x 4 DARE scipy cannot solve; ``Design.method``
says which was used.
"""

import dataclasses
import functools
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..common.errors import DesignError, ParameterError
from ..common.readonly import freeze_arrays, read_only
from . import structured_design
from .augment import AugmentedSystem, augment
from .discretize import Discretization, discretize
from .road import road_rate_intensity
from .scenario import ControllerSettings, NoiseSettings, RoadSettings, Scenario

#: The design methods: the structured reduction (default) and the dense reference.
METHODS = ("structured", "dense")


@dataclass(frozen=True, eq=False)
class Design:
    """A designed controller and what it was designed for.

    Attributes
    ----------
    scenario : Scenario           the inputs (only the design-relevant parts are used)
    disc : Discretization         sampled plant and cost
    system : AugmentedSystem      the augmented model (eqs. 40-42)
    Kc : (n,)                     state-feedback gain (N per state unit)
    Ke : (n, m)                   predictor gain (m = 3 measured channels, 2 without the look-ahead sensor)
    Pc, Pe : (n, n)               control and filter DARE solutions
    performance_index : float     J of eq. 51 (dimensionless, unit "1": see :func:`performance_index`)
    road_intensity : float        Rw (m^2/s)
    method : str                  how the DAREs were solved: "structured" or "dense" (see :data:`METHODS`)

    The arrays are read-only (here and in ``disc`` and ``system``).
    """

    scenario: Scenario
    disc: Discretization
    system: AugmentedSystem
    Kc: np.ndarray
    Ke: np.ndarray
    Pc: np.ndarray
    Pe: np.ndarray
    performance_index: float
    road_intensity: float
    method: str = "dense"

    def __post_init__(self):
        freeze_arrays(self)

    @property
    def sample_time(self):
        """Ts (s)."""
        return self.disc.sample_time

    @property
    def delay_steps(self):
        """``l`` the design assumes."""
        return self.system.delay_steps

    @property
    def preview_steps(self):
        """``Np``."""
        return self.system.preview_steps

    def predictor_gain(self, channels=None):
        """The predictor gain for the measured ``channels`` only (default all: :attr:`Ke`); see
        :func:`predictor_gain` (O(n) through the structure of ``Pe`` when the design is structured)."""
        if self.method == "structured":
            return structured_design.predictor_gain(self.system, self.Pe, channels)
        return predictor_gain(self.system, self.Pe, channels)


def design(scenario=None, method="structured"):
    """Design the delay-aware preview LQG for ``scenario`` (default: the paper's values), cached.

    The same as :func:`design_lqg`, cached on the inputs that matter to the design (vehicle,
    road roughness and speed, sample time, delay, preview, look-ahead sensor, weights, noise
    intensities): a second call with the same inputs does not solve the Riccati equations again.
    The result's ``scenario`` is the one given.

    Parameters
    ----------
    scenario : Scenario, optional
    method : {"structured", "dense"}
        How the DAREs are solved (see the module's docstring); the designs agree to 1e-9.

    Returns
    -------
    Design
    """
    scenario = Scenario() if scenario is None else scenario
    cached = _cached_design(design_key(scenario), _check_method(method))
    return cached if cached.scenario == scenario else dataclasses.replace(cached, scenario=scenario)


def design_lqg(scenario=None, method="structured"):
    """Design the delay-aware preview LQG for ``scenario`` (default: the paper's values), uncached.

    Discretization (eqs. 20-39), augmentation (eqs. 40-42), both DAREs and the gains (eqs.
    43-48) and J (eq. 51). Only the design's inputs of ``scenario`` are used (see :func:`design`).

    Parameters
    ----------
    scenario : Scenario, optional
    method : {"structured", "dense"}
        How the DAREs are solved (see :func:`lqg_gains`).

    Returns
    -------
    Design
    """
    scenario = Scenario() if scenario is None else scenario
    c, r = scenario.controller, scenario.road
    disc = discretize(scenario.vehicle, c.weights, c.sample_time)
    system = system_for(scenario, c.delay_steps, disc)
    Kc, Ke, Pc, Pe, used = _gains(system, _check_method(method))
    return Design(scenario=scenario, disc=disc, system=system, Kc=Kc, Ke=Ke, Pc=Pc, Pe=Pe,
                  performance_index=performance_index(system, Kc, Pc, Pe),
                  road_intensity=road_rate_intensity(r.roughness_value, r.speed), method=used)


def _check_method(method):
    if method not in METHODS:
        raise ParameterError(f"method must be one of {', '.join(map(repr, METHODS))}, got {method!r}")
    return method


def system_for(scenario, delay_steps, disc=None):
    """The augmented model of ``scenario`` with ``delay_steps`` (the plant's, in a mismatch)."""
    c, n = scenario.controller, scenario.noise
    disc = discretize(scenario.vehicle, c.weights, c.sample_time) if disc is None else disc
    rw = road_rate_intensity(scenario.road.roughness_value, scenario.road.speed)
    return augment(disc, delay_steps, c.preview_steps, rw, (n.suspension_travel, n.body_acceleration),
                   n.preview, scenario.vehicle, lookahead=c.lookahead)


def lqg_gains(system, method="structured"):
    """Solve both DAREs of an :class:`AugmentedSystem`: ``Kc, Ke, Pc, Pe``.

    Control (eqs. 44-45, with the cross term ``Na`` when l = 0) and filter in one-step
    predictor form (eqs. 47-48). ``method="structured"``: the car's 4 x 4 DAREs and the chains'
    recursions (:mod:`.structured_design`; a system without :func:`~.augment.augment`'s layout is
    solved dense); ``"dense"``: both n x n DAREs by scipy.

    Raises :class:`DesignError` (one line) when either has no finite stabilizing solution, which
    only combinations of extreme parameters give.
    """
    return _gains(system, _check_method(method))[:4]


def _gains(system, method):
    """``Kc, Ke, Pc, Pe`` and the method used."""
    blocks = structured_design.structure_of(system) if method == "structured" else None
    if blocks is not None:
        try:
            Kc, Pc = structured_design.control(system, blocks, _small_dare("control"))
            Kc, Pc = _finite("control", Kc), _finite("control", Pc)
            Pe = _finite("filter", structured_design.filter_covariance(system, blocks, _small_dare("filter")))
            Ke = _finite("filter", structured_design.predictor_gain(system, Pe))
            return Kc, Ke, Pc, Pe, "structured"
        except DesignError:
            pass  # a 4 x 4 DARE that scipy cannot solve in floating point: the dense one may still be solvable
    return (*_dense_gains(system), "dense")


def _small_dare(which):
    """A DARE solver with scipy's signature ``(a, b, q, r, s)`` whose failure is a :class:`DesignError`."""
    return lambda a, b, q, r, s: _dare(which, lambda: scipy.linalg.solve_discrete_are(a, b, q, r, s=s))


def _dense_gains(system):
    """Both n x n DAREs by scipy: ``Kc, Ke, Pc, Pe``."""
    Fa, Ga, Ca = system.Fa, system.Ga[:, None], system.Ca
    cross = system.Na[:, None] if system.delay_steps == 0 else None
    Pc = _dare("control", lambda: scipy.linalg.solve_discrete_are(Fa, Ga, system.Qa, np.array([[system.Ra]]),
                                                                   s=cross))
    PcGa = Pc @ Ga
    Kc = _finite("control", (PcGa.T @ Fa + system.Na[None, :]).ravel() / (system.Ra + (Ga.T @ PcGa).item()))
    Pe = _dare("filter", lambda: scipy.linalg.solve_discrete_are(Fa.T, Ca.T, system.process_noise, system.Va))
    return Kc, _finite("filter", predictor_gain(system, Pe)), Pc, Pe


_WHAT_TO_DO = "move the extreme ones (masses, stiffnesses, sample time, weights, noise intensities) towards the paper's"


def _dare(which, solve):
    """``solve()``, a DARE solution, or a :class:`DesignError` naming the equation and scipy's reason."""
    try:
        return _finite(which, solve())
    except (np.linalg.LinAlgError, ValueError) as exc:
        reason = " ".join(str(exc).split())
        raise DesignError(f"no design for these parameters: the {which} Riccati equation has no stabilizing "
                          f"solution in floating point (scipy: {reason}); {_WHAT_TO_DO}") from None


def _finite(which, array):
    if not np.all(np.isfinite(array)):
        raise DesignError(f"no design for these parameters: the {which} Riccati equation gives non-finite gains; "
                          f"{_WHAT_TO_DO}")
    return array


def predictor_gain(system, Pe, channels=None):
    """Predictor gain ``Fa Pe Cs' (Cs Pe Cs' + Vs)^-1`` (eq. 47) for a subset of the measured channels.

    Parameters
    ----------
    system : AugmentedSystem
    Pe : (n, n) array
        Filter DARE solution (the predicted error covariance).
    channels : (m,) bool array or sequence of int, optional
        The rows of ``Ca`` that are measured (``Cs``, ``Vs`` their rows and columns of ``Ca``
        and ``Va``); default all: the design's ``Ke``.

    Returns
    -------
    (n, len(channels)) array
    """
    Cs, Vs = system.Ca, system.Va
    if channels is not None:
        Cs, Vs = Cs[channels], Vs[np.ix_(channels, channels)]
    PeCt = Pe @ Cs.T
    return read_only(system.Fa @ scipy.linalg.solve(Cs @ PeCt + Vs, PeCt.T, assume_a="pos").T)


def performance_index(system, Kc, Pc, Pe):
    """J of eq. 51: ``(1/Ts) {tr(Pc Wa) + tr(Pe Kc'(Ga'Pc Ga + Ra) Kc)}``, dimensionless (unit "1").

    J is the mean rate of the continuous cost of eq. 23, ``lim 1/Tf E int (...) dt``. Each weight
    carries the inverse unit of its squared signal (rho1 s4/m2 on zs'' in m/s2, rho2 and rho3 1/m2
    on lengths in m, rho4 1/N2 on a force in N), so the integrand is dimensionless; the integral over
    time has the unit s and the 1/Tf in front takes it away again. Eq. 51 is the same: the cost of one
    sample (a time integral, s) divided by Ts. Hence "1", not "1/s".
    """
    weight = float(system.Ga @ Pc @ system.Ga) + system.Ra
    i = system.lookahead_index  # tr(Pc Wa): Wa has this one element
    return (Pc[i, i] * system.Wa + weight * float(Kc @ Pe @ Kc)) / system.sample_time


def design_key(scenario):
    """What a design of ``scenario`` depends on, as a hashable key (that of :func:`design`'s cache): two
    scenarios with equal keys have the same design."""
    c, n, r = scenario.controller, scenario.noise, scenario.road
    return (scenario.vehicle, c.weights, c.sample_time, c.delay_steps, c.preview_steps, c.lookahead,
            r.roughness_value, r.speed, n.suspension_travel, n.body_acceleration, n.preview)


def design_cache_info():
    """The statistics of :func:`design`'s cache (``functools.lru_cache``'s ``cache_info()``): ``misses``
    counts the designs solved in this process."""
    return _cached_design.cache_info()


@functools.lru_cache(maxsize=32)
def _cached_design(inputs, method="structured"):
    """:func:`design_lqg` of the scenario made of ``inputs`` alone (the defaults elsewhere), by ``method``."""
    car, weights, ts, l, np_steps, lookahead, roughness, speed, rv1, rv2, reta = inputs
    return design_lqg(Scenario(
        vehicle=car,
        road=RoadSettings(speed=speed, roughness=roughness),
        controller=ControllerSettings(sample_time=ts, delay=l * ts, preview=np_steps * ts, lookahead=lookahead,
                                      weights=weights),
        noise=NoiseSettings(suspension_travel=rv1, body_acceleration=rv2, preview=reta),
    ), method)
