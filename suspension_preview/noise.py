"""Seeded random streams shared by the core simulator and the FMUs.

A white noise of intensity R (two-sided, ``E[n(t) n(s)] = R delta(t - s)``) sampled at Ts becomes
independent samples of variance ``R / Ts``. Each noise source draws from its own generator,
``numpy.random.default_rng([seed, stream])``, so that the discrete simulator and a co-simulation
see the very same samples for the same seeds.
"""

import numpy as np

from .errors import check_seed

#: Stream of the random road rate w1 (seeded by ``road.seed``).
ROAD_STREAM = 0
#: Stream of the plant's two sensors, [suspension travel, body acceleration] per step (``noise.seed``).
SENSOR_STREAM = 1
#: Stream of the look-ahead sensor's noise eta (``noise.seed``).
PREVIEW_STREAM = 2


def generator(seed, stream):
    """Return the numpy Generator of ``stream`` for ``seed`` (a non-negative integer)."""
    return np.random.default_rng([check_seed("seed", seed), stream])
