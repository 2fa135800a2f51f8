"""What a designed controller is reported by: one summary for ``design``, ``run`` and ``reproduce``."""

from ..core.lqg import design as design_of
from ..simulation.analysis import analyze, passive
from ..simulation.margin import delay_margin, not_searched


def design_summary(scenario):
    """Design the controller of ``scenario`` and analyse its closed loop; plain data only.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    dict
        ``performance_index`` (J of eq. 51, cost units per second), ``augmented_state_dimension``,
        ``stable``, ``spectral_radius`` (upper bound, of the closed loop on the true plant), ``delay``
        and ``preview`` the design assumes and ``plant_delay`` (s), ``closed_loop_performance_index``
        (the true cost per second, eq. 42), ``rms`` of the controlled car and ``passive_rms`` of the
        passive one (steady state on the design's random road, m/s^2, m, m, N; inf when unstable).

    Raises
    ------
    ParameterError
        If the scenario cannot be designed for.
    """
    design = design_of(scenario)
    loop = analyze(design)
    return {
        "performance_index": design.performance_index,
        "augmented_state_dimension": design.system.dimension,
        "stable": loop.stable,
        "spectral_radius": loop.spectral_radius,
        "delay": scenario.controller.delay,
        "preview": scenario.controller.preview,
        "plant_delay": scenario.true_delay,
        "closed_loop_performance_index": loop.performance_index,
        "rms": loop.rms,
        "passive_rms": passive(scenario),
    }


#: What "better than passive" means in a delay margin.
CRITERION = "stable and steady-state RMS body acceleration below the passive car's"


def delay_margin_summary(scenario):
    """The delay margin of the design of ``scenario`` (:func:`~.margin.delay_margin`) as plain data.

    Returns
    -------
    dict
        ``unit`` ("s": every time below is in s, each with its count of samples beside it),
        ``sample_time``, ``design_delay`` and ``design_delay_samples``, ``searched`` (``from`` 0 s
        ``to`` the search limit, and the same in samples), and ``stable`` and ``better_than_passive``:
        each the contiguous closed interval of whole-sample plant delays around the design delay
        (``from``, ``to``, ``from_samples``, ``to_samples``, ``to_is_search_limit``), or None when the
        design fails at its own delay. ``not_searched``: why the search was not run (a design too long
        for it, :data:`~.margin.MAX_SEARCH_DIMENSION`; ``searched`` and the intervals are then None), else
        None. ``criterion`` says what "better" means; ``passive_rms_body_acceleration``
        is the passive car's RMS (m/s^2).
    """
    design = design_of(scenario)
    ts = design.sample_time
    reason = not_searched(design)
    if reason is not None:
        return {"unit": "s", "sample_time": ts, "design_delay": _time(design.delay_steps, ts),
                "design_delay_samples": design.delay_steps, "not_searched": reason, "searched": None, "stable": None,
                "better_than_passive": None, "criterion": CRITERION,
                "passive_rms_body_acceleration": passive(scenario)["body_acceleration"]}
    m = delay_margin(design)

    def interval(i):
        if i is None:
            return None
        return {"from": _time(i.lower_steps, ts), "to": _time(i.upper_steps, ts), "from_samples": i.lower_steps,
                "to_samples": i.upper_steps, "to_is_search_limit": i.upper_is_search_limit}

    return {
        "unit": "s",
        "sample_time": ts,
        "design_delay": _time(m.design_delay_steps, ts),
        "design_delay_samples": m.design_delay_steps,
        "not_searched": None,
        "searched": {"from": 0.0, "to": _time(m.search_limit_steps, ts), "from_samples": 0,
                     "to_samples": m.search_limit_steps},
        "stable": interval(m.stable),
        "better_than_passive": interval(m.better),
        "criterion": CRITERION,
        "passive_rms_body_acceleration": m.passive_body_acceleration,
    }


def _time(steps, sample_time):
    """``steps`` samples in s, rounded to 12 digits (7 x 0.01 s is 0.07 s, not 0.07000000000000001)."""
    return round(steps * sample_time, 12)
