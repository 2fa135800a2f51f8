"""What a designed controller is reported by: one summary for ``design``, ``run`` and ``reproduce``."""

from .analysis import analyze, passive
from .lqg import design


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
    d = design(scenario)
    loop = analyze(d)
    return {
        "performance_index": d.performance_index,
        "augmented_state_dimension": d.system.dimension,
        "stable": loop.stable,
        "spectral_radius": loop.spectral_radius,
        "delay": scenario.controller.delay,
        "preview": scenario.controller.preview,
        "plant_delay": scenario.true_delay,
        "closed_loop_performance_index": loop.performance_index,
        "rms": loop.rms,
        "passive_rms": passive(scenario),
    }
