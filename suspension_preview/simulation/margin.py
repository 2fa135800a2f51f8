"""Delay margin: the plant delays, in whole samples, on which a design stays stable and beats the passive car.

A design assumes the actuator delay ``l_d`` samples; the real plant's ``l_t`` may differ. For each
whole-sample ``l_t`` this closes the loop of eq. 52 on the plant with that delay
(:func:`~.analysis.analyze`) and asks two questions:

* **stable**: the project's verdict, the bound ``||Aq^(2^20)||^(1/2^20)`` on the spectral radius
  below 1 (:func:`~.analysis.spectral_radius_bound`; raw eigenvalues of the augmented matrices mean
  nothing near 0, see METHOD.md);
* **better than passive**: stable, and the steady-state RMS body acceleration (m/s^2) below the
  passive car's on the same random road (:func:`~.analysis.passive`).

Each answer is reported as the contiguous interval of whole-sample plant delays around the design
delay: the search walks outward from ``l_d`` one sample at a time on each side and stops at the
first delay that fails (or at 0 and the search limit). A delay farther out that passes again (the
set is then not an interval) is not part of the answer. The search limit is
:func:`search_limit`: the design delay + :data:`EXTRA_STEPS` samples or :data:`MIN_SEARCH` s,
whichever is larger, and never so long that the plant's augmented state would exceed
:data:`~.scenario.MAX_AUGMENTED_DIMENSION`. An interval that reaches the limit says so
(``upper_is_search_limit``): the property may hold farther up.

Cost: one closed loop per plant delay visited (the covariance only for the "better" question), each
growing as the cube of ``2 (5 + l_t + Np)``; BLAS runs on one thread meanwhile. The default scenario
(l_d = 5, Np = 10, stable on all 101 delays) takes about 0.4 s of CPU; Table 2's longest preview
(l_d = 30, Np = 100) about 6 s.
"""

import math
from dataclasses import dataclass

from threadpoolctl import ThreadpoolController

from ..common.errors import ParameterError
from ..core.scenario import MAX_AUGMENTED_DIMENSION
from .analysis import analyze, closed_loop_radius, passive

#: Samples searched above the design delay, at least.
EXTRA_STEPS = 50
#: Plant delays searched up to this time (s), at least.
MIN_SEARCH = 1.0
#: Largest augmented state of the plant (5 + l_t + Np) at the search limit that the search takes on: its
#: cost grows as the cube (about 20 s of CPU at 300), so a longer design's margin is not searched.
MAX_SEARCH_DIMENSION = 300


@dataclass(frozen=True)
class Interval:
    """A closed interval of whole-sample plant delays ``[lower_steps, upper_steps]``.

    ``upper_is_search_limit``: the upper end is the search limit, not the first failing delay minus
    one sample (the property may hold above it).
    """

    lower_steps: int
    upper_steps: int
    upper_is_search_limit: bool


@dataclass(frozen=True)
class DelayMargin:
    """The plant delays a design tolerates (whole samples; times in s = samples x ``sample_time``).

    Attributes
    ----------
    sample_time : float               Ts (s)
    design_delay_steps : int          l_d, the delay the design assumes
    search_limit_steps : int          the largest plant delay searched (from 0)
    stable : Interval or None         contiguous stable plant delays around l_d (None: unstable at l_d)
    better : Interval or None         contiguous plant delays around l_d on which the loop is stable and its
                                      RMS body acceleration is below the passive car's (None: not at l_d)
    passive_body_acceleration : float the passive car's RMS body acceleration (m/s^2)
    analysed : int                    plant delays whose closed loop was computed
    """

    sample_time: float
    design_delay_steps: int
    search_limit_steps: int
    stable: Interval
    better: Interval
    passive_body_acceleration: float
    analysed: int


def search_limit(design):
    """The largest plant delay (samples) :func:`delay_margin` searches by default.

    ``max(l_d + EXTRA_STEPS, ceil(MIN_SEARCH / Ts))``, lowered so that the plant's augmented state
    ``5 + l_t + Np`` stays within :data:`~.scenario.MAX_AUGMENTED_DIMENSION`.
    """
    wanted = max(design.delay_steps + EXTRA_STEPS, math.ceil(MIN_SEARCH / design.sample_time - 1e-9))
    return min(wanted, _largest(design))


def _largest(design):
    """The longest plant delay (samples) whose augmented state stays within the limit."""
    return max(design.delay_steps, MAX_AUGMENTED_DIMENSION - 5 - design.preview_steps)


def not_searched(design):
    """Why :func:`delay_margin`'s default search is not run for ``design`` (None: it is): its plant's augmented
    state at the search limit would exceed :data:`MAX_SEARCH_DIMENSION`."""
    limit = search_limit(design)
    n = 5 + limit + design.preview_steps
    if n <= MAX_SEARCH_DIMENSION:
        return None
    return (f"the plant's augmented state would reach {n} (5 + {limit} + {design.preview_steps} samples of delay and "
            f"preview) at the search limit, over the {MAX_SEARCH_DIMENSION} the search takes on (its cost grows as "
            f"the cube)")


def stable_at(design, plant_delay_steps):
    """Whether the loop of ``design`` on a plant delayed by ``plant_delay_steps`` samples is stable (the
    spectral-radius bound of :func:`~.analysis.analyze`, without its covariance)."""
    return closed_loop_radius(design, plant_delay_steps) < 1.0


def delay_margin(design, limit_steps=None):
    """The contiguous intervals of plant delays around the design delay on which ``design`` is stable and beats
    the passive car (see the module's text for the rules).

    Parameters
    ----------
    design : Design
    limit_steps : int, optional
        Largest plant delay searched (samples, >= the design delay); default :func:`search_limit`.

    Returns
    -------
    DelayMargin
    """
    ld = design.delay_steps
    limit = search_limit(design) if limit_steps is None else limit_steps
    largest = _largest(design)
    if isinstance(limit, bool) or not isinstance(limit, int) or not ld <= limit <= largest:
        raise ParameterError(f"limit_steps must be a whole number of samples from the design delay ({ld}) to "
                             f"{largest} (an augmented state of at most {MAX_AUGMENTED_DIMENSION}), got {limit!r}")
    reference = passive(design.scenario)["body_acceleration"]
    analysed = set()

    def better(lt):
        analysed.add(lt)
        loop = analyze(design, lt * design.sample_time)
        return loop.stable and loop.rms["body_acceleration"] < reference

    def stable(lt):
        analysed.add(lt)
        return stable_at(design, lt)

    # The matrices are small (a few hundred rows): BLAS on more threads only adds contention, which on
    # a busy machine makes the search tens of times slower.
    with ThreadpoolController().limit(limits=1, user_api="blas"):
        better_interval = _around(ld, limit, better, None)
        stable_interval = _around(ld, limit, stable, better_interval)
    return DelayMargin(design.sample_time, ld, limit, stable_interval, better_interval, reference, len(analysed))


def _around(start, limit, holds, known):
    """The run of whole numbers in ``[0, limit]`` around ``start`` on which ``holds`` is true, as an
    :class:`Interval` (None if it is false at ``start``); ``known``, an interval inside it already."""
    if known is None:
        if not holds(start):
            return None
        lower = upper = start
    else:
        lower, upper = known.lower_steps, known.upper_steps
    while lower > 0 and holds(lower - 1):
        lower -= 1
    while upper < limit and holds(upper + 1):
        upper += 1
    return Interval(lower, upper, upper == limit)
