"""Seeded random streams shared by the core simulator and the FMUs.

A white noise of intensity R (two-sided, ``E[n(t) n(s)] = R delta(t - s)``) sampled at Ts becomes
independent samples of variance ``R / Ts``. Each noise source draws from its own generator,
``numpy.random.default_rng([seed, stream])``, so that the discrete simulator and a co-simulation
see the very same samples for the same seeds.
"""

import numpy as np

from .errors import ParameterError, check_count, check_record, check_seed, shown

#: Stream of the random road rate w1 (seeded by ``road.seed``).
ROAD_STREAM = 0
#: Stream of the plant's two sensors, [suspension travel, body acceleration] per step (``noise.seed``).
SENSOR_STREAM = 1
#: Stream of the look-ahead sensor's noise eta (``noise.seed``).
PREVIEW_STREAM = 2


def generator(seed, stream):
    """Return the numpy Generator of ``stream`` for ``seed`` (a non-negative integer)."""
    return np.random.default_rng([check_seed("seed", seed), stream])


def check_generator_state(name, state):
    """Return ``state`` if it is the ``bit_generator.state`` of a :func:`generator` (PCG64: a 128-bit
    state, an odd 128-bit increment, a kept 32-bit word and its flag), else raise
    :class:`~suspension_preview.errors.ParameterError` naming the field."""
    check_record(name, state, ("bit_generator", "state", "has_uint32", "uinteger"))
    if state["bit_generator"] != "PCG64":
        raise ParameterError(f"{name}.bit_generator must be 'PCG64', got {shown(state['bit_generator'])}")
    check_record(f"{name}.state", state["state"], ("state", "inc"))
    check_count(f"{name}.state.state", state["state"]["state"], 0, 2**128 - 1)
    if check_count(f"{name}.state.inc", state["state"]["inc"], 0, 2**128 - 1) % 2 == 0:
        raise ParameterError(f"{name}.state.inc must be odd, got {state['state']['inc']}")
    check_count(f"{name}.has_uint32", state["has_uint32"], 0, 1)
    check_count(f"{name}.uinteger", state["uinteger"], 0, 2**32 - 1)
    return state
