"""SIGINT and SIGTERM deferred while FMU code runs, acted on between steps.

A signal that raises ``KeyboardInterrupt`` inside an FMU's callback can leave the FMU (and the
process) in a broken state. Inside :func:`deferred` both signals are only recorded; the master
looks at :func:`pending` at every step boundary and stops there, and a command that runs several
co-simulations does not start the next one. Handlers are installed only in the main thread (the
only one Python delivers signals to), only for the duration of the block, and the previous ones
are restored afterwards. Blocks nest: an inner block shares the outermost one.
"""

import signal
import threading
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Deferral:
    """What :func:`deferred` recorded: ``signum``, the first signal received (None if none)."""

    def __init__(self):
        self.signum = None

    def _record(self, signum, frame):
        if self.signum is None:
            self.signum = signum


_active = None


@contextmanager
def deferred():
    """Record SIGINT and SIGTERM instead of acting on them for the duration of the block.

    Yields the :class:`Deferral` in effect. Outside the main thread nothing is installed and the
    yielded deferral never records anything.
    """
    global _active
    if _active is not None:
        yield _active
        return
    deferral = Deferral()
    if threading.current_thread() is not threading.main_thread():
        yield deferral
        return
    previous = {}
    try:
        for signum in SIGNALS:
            previous[signum] = signal.signal(signum, deferral._record)
        _active = deferral
        yield deferral
    finally:
        _active = None
        for signum, handler in previous.items():
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)


def leave_to_parent():
    """In a worker process of a command (forked or spawned): SIGINT and SIGTERM are ignored, outside
    the deferred blocks of its own co-simulations, and the deferral a fork copied is dropped. The
    command's process receives them too (Ctrl-C reaches the whole process group), stops handing out
    work and keeps what is done."""
    global _active
    _active = None
    for signum in SIGNALS:
        signal.signal(signum, signal.SIG_IGN)


def pending():
    """The signal recorded by the deferral in effect, or None."""
    return None if _active is None else _active.signum


def name(signum):
    """``SIGINT``, ``SIGTERM``."""
    return signal.Signals(signum).name


def by(signum):
    """Who stopped the work, for messages: ``the user`` for SIGINT (Ctrl-C), else the signal's name."""
    return "the user" if signum == signal.SIGINT else name(signum)


def exit_code(signum):
    """The shell's exit code for a process stopped by ``signum``: 130 for SIGINT, 143 for SIGTERM."""
    return 128 + int(signum)
