"""Read-only arrays for the core's results.

A design is shared: :func:`~suspension_preview.design` caches it, and every caller in the process
(the FMUs included) gets the same arrays. Writing into one of them would change the design for
all of them, so the dataclasses of the core hold read-only arrays only.
"""

import dataclasses

import numpy as np


def read_only(array):
    """A read-only array with the values of ``array``: ``array`` itself if it already is one that
    owns its data, else a copy (so that no writable alias remains)."""
    if isinstance(array, np.ndarray) and not array.flags.writeable and array.flags.owndata:
        return array
    out = np.array(array)
    out.setflags(write=False)
    return out


def freeze_arrays(instance):
    """Make every array field of a frozen dataclass ``instance`` read-only (for ``__post_init__``)."""
    for f in dataclasses.fields(instance):
        value = getattr(instance, f.name)
        if isinstance(value, np.ndarray):
            object.__setattr__(instance, f.name, read_only(value))
