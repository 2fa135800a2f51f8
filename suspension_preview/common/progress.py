"""Progress bars (tqdm) on stderr: shown only on a terminal, and only for work that lasts over a second."""

import sys


def bar(total, label):
    """A ``tqdm`` bar of ``total`` items; silent when stderr is not a terminal (pipes, CI)."""
    from tqdm import tqdm

    return tqdm(total=total, desc=label, unit="step", delay=1.0, disable=None, file=sys.stderr, leave=False,
                dynamic_ncols=True)
