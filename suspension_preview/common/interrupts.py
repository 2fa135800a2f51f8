"""SIGINT and SIGTERM deferred while FMU code runs, acted on between steps; a command stops on the first.

A signal that raises ``KeyboardInterrupt`` inside an FMU's callback can leave the FMU (and the
process) in a broken state. Inside :func:`deferred` both signals are only recorded; the master
looks at :func:`pending` at every step boundary and stops there, and a command that runs several
co-simulations does not start the next one. Handlers are installed only in the main thread (the
only one Python delivers signals to), only for the duration of the block, and the previous ones
are restored afterwards. Blocks nest: an inner block shares the outermost one.

A command's process (the console script, :func:`suspension_preview.main`) stops on its first signal
(:func:`stop_on_first`): the first SIGINT outside a deferred block raises ``KeyboardInterrupt``,
and once a first SIGINT or SIGTERM has come (raised, or recorded by a deferred block) SIGINT is
ignored. The command is stopping then, and a burst of Ctrl-C cannot break the writing of what it
keeps, its message or its exit.
"""

import signal
import sys
import threading
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Deferral:
    """What :func:`deferred` recorded: ``signum``, the first signal received (None if none)."""

    def __init__(self):
        self.signum = None
        self._wakers = []

    def _record(self, signum, frame):
        if self.signum is None:
            self.signum = signum
        for wake in self._wakers:
            wake()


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
            if handler is _first_interrupt and deferral.signum is not None:
                _stop()  # the first signal has come: the process is stopping
                handler = signal.SIG_IGN
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)


@contextmanager
def waking(callback):
    """Call ``callback()`` whenever the deferral in effect records a signal, for the duration of the block.

    For a wait that should end at once on a signal rather than at its timeout. ``callback`` runs
    inside the signal handler, so it must be safe there (``queue.SimpleQueue.put`` is,
    ``queue.Queue.put`` is not). Without a deferral in effect nothing is registered.
    """
    deferral = _active
    if deferral is None:
        yield
        return
    deferral._wakers.append(callback)
    try:
        yield
    finally:
        deferral._wakers.remove(callback)


#: Seconds after which an interrupt that came during an import is tried again (the import is most likely over).
RETRY = 0.01

_stopping = False  # the first interrupt has been raised: the later ones are ignored
_over = False  # the command is over: SIGINT is ignored (over())


def _first_interrupt(signum, frame):
    """SIGINT (and its retry, SIGALRM) in a process that stops on its first signal.

    Raises ``KeyboardInterrupt`` and ignores the later SIGINTs; but during an import it tries again
    :data:`RETRY` s later instead, as Python cannot always raise there (a module's C code turns the
    interrupt into an ``ImportError``, importlib's lock callbacks drop it), and inside a deferred
    block begun in the meantime it is recorded there. The SIGALRM handler stays in place afterwards
    (a timer that fired as the interrupt was raised finds it and does nothing).
    """
    if _stopping:
        return
    if _active is not None:
        _active._record(signal.SIGINT, frame)
        return
    if _importing(frame) and hasattr(signal, "setitimer"):
        _retry()
        return
    _stop()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    raise KeyboardInterrupt


def _stop():
    """The first interrupt is acted on: no retry is left to come, and later ones are ignored."""
    global _stopping
    _stopping = True
    if hasattr(signal, "setitimer"):
        signal.setitimer(signal.ITIMER_REAL, 0)


def _importing(frame):
    """Whether ``frame`` runs inside an import (a frame of importlib's bootstrap is among its callers)."""
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):
            return True
        frame = frame.f_back
    return False


def _retry():
    signal.signal(signal.SIGALRM, _first_interrupt)
    signal.setitimer(signal.ITIMER_REAL, RETRY)


def _unraisable(unraisable, _default=sys.unraisablehook):
    """A ``KeyboardInterrupt`` raised where Python cannot raise it (a ``__del__``, a callback) is tried again."""
    global _stopping
    main = threading.current_thread() is threading.main_thread()
    if issubclass(unraisable.exc_type, KeyboardInterrupt) and main and not _over and hasattr(signal, "setitimer"):
        _stopping = False
        signal.signal(signal.SIGINT, _first_interrupt)
        _retry()
        return
    _default(unraisable)


def stop_on_first():
    """Make this process stop on its first signal (module docstring), for the rest of its life.

    In effect already, or SIGINT ignored already (the process is stopping): nothing changes. Main
    thread only; elsewhere nothing changes.
    """
    if threading.current_thread() is not threading.main_thread():
        return
    current = signal.getsignal(signal.SIGINT)
    if current is not _first_interrupt and current != signal.SIG_IGN:
        signal.signal(signal.SIGINT, _first_interrupt)
        sys.unraisablehook = _unraisable


def over():
    """The command is over (its exit code known, its last line written): SIGINT is ignored from now on.

    A late Ctrl-C then changes nothing, rather than breaking the exit handlers (the FMUs', Dask's)
    with a traceback or ending the process by the signal. Main thread only.
    """
    global _over
    if threading.current_thread() is threading.main_thread():
        _over = True
        _stop()
        signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextmanager
def kept_from_children():
    """SIGINT blocked in this thread for the duration of the block, and in the threads and processes
    started in it for their whole life (a blocked signal stays blocked through fork and exec).

    For the worker processes of a command: Ctrl-C at a terminal signals the whole process group,
    and the command's process, not its workers, acts on it (it stops handing out work and keeps
    what is done). A SIGINT that arrives during the block is not lost: it stays pending and is
    delivered as the block ends. Main thread only; where there is no ``pthread_sigmask``, nothing.
    """
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()  # as it starts its process it unblocks SIGINT, whatever the mask was: first
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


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
