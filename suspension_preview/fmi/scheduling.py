"""How the operating system runs a paced run's thread: real-time priority, CPU and locked memory.

A :class:`RealTime` holds what a paced run asks for: the factor (:mod:`.pacing`), and optionally a
SCHED_FIFO priority and one CPU. :func:`check` refuses, in one line naming the option, a value the
system does not allow or a request it does not permit, by trying it and undoing it at once, before
any work. :func:`scheduled` applies them to the calling thread for the paced part of a run and
restores the thread's policy, priority and CPUs afterwards; it also locks the process's memory
(``mlockall(MCL_CURRENT | MCL_FUTURE)``, so that no page fault stalls a step) where permitted, and
unlocks it after.

Rules (Linux): ``--rt-priority N`` sets SCHED_FIFO at priority N, an integer in
``os.sched_get_priority_min(SCHED_FIFO) .. os.sched_get_priority_max(SCHED_FIFO)`` (1..99); it
needs CAP_SYS_NICE (root) or an RLIMIT_RTPRIO of at least N (``ulimit -r``). ``--cpu K`` pins the
thread to CPU K, one of ``os.sched_getaffinity(0)`` (the CPUs this process may run on). Locking the
memory needs CAP_IPC_LOCK or an RLIMIT_MEMLOCK (``ulimit -l``) above the process's size; where it
is refused the run goes on unlocked and the summary says why.
"""

import ctypes
import errno
import os
from contextlib import contextmanager
from dataclasses import dataclass

from ..common.errors import ParameterError

MCL_CURRENT, MCL_FUTURE = 1, 2  # <sys/mman.h> on Linux


@dataclass(frozen=True)
class RealTime:
    """A paced run's request: ``factor`` simulated seconds per wall-clock second, and optionally the
    SCHED_FIFO ``priority`` and the ``cpu`` of the run's thread (None: left as they are)."""

    factor: float
    priority: int = None
    cpu: int = None


def settings(real_time):
    """``real_time`` (a factor or a :class:`RealTime`) as a :class:`RealTime`."""
    return real_time if isinstance(real_time, RealTime) else RealTime(real_time)


def _fifo_range():
    return os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)


def parse_priority(text):
    """``--rt-priority``'s value as an int in SCHED_FIFO's range, else :class:`ParameterError`."""
    if not hasattr(os, "sched_setscheduler"):
        raise ParameterError(f"--rt-priority {text} is not available on this system (no SCHED_FIFO scheduling)")
    low, high = _fifo_range()
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or not low <= value <= high:
        raise ParameterError(f"--rt-priority must be an integer in {low}..{high} (SCHED_FIFO's priorities on this "
                             f"system), got {text!r}")
    return value


def _cpus_text(cpus):
    """``0, 2, 4-7``: the CPUs, runs of three or more as ranges (a line stays short on a large machine)."""
    runs = []
    for c in sorted(cpus):
        if runs and c == runs[-1][1] + 1:
            runs[-1][1] = c
        else:
            runs.append([c, c])
    return ", ".join(f"{a}-{b}" if b - a >= 2 else ", ".join(map(str, range(a, b + 1))) for a, b in runs)


def parse_cpu(text):
    """``--cpu``'s value as one of the CPUs this process may run on, else :class:`ParameterError`."""
    if not hasattr(os, "sched_setaffinity"):
        raise ParameterError(f"--cpu {text} is not available on this system (no CPU affinity)")
    allowed = os.sched_getaffinity(0)
    try:
        value = int(text)
    except ValueError:
        value = None
    if value not in allowed:
        raise ParameterError(f"--cpu must be one of the CPUs this process may run on ({_cpus_text(allowed)}), "
                             f"got {text!r}")
    return value


def _priority_refused(priority, exc):
    if isinstance(exc, PermissionError):
        why = (f"SCHED_FIFO needs CAP_SYS_NICE (run as root) or an RLIMIT_RTPRIO of at least {priority} "
               f"(ulimit -r)")
    else:
        why = exc.strerror or str(exc)
    return ParameterError(f"--rt-priority {priority} is not permitted: {why}")


def _cpu_refused(cpu, exc):
    return ParameterError(f"--cpu {cpu} is not permitted: {exc.strerror or exc}")


def _apply(rt):
    """Set ``rt``'s priority and CPU on the calling thread, or refuse in one line."""
    if rt.priority is not None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(rt.priority))
        except OSError as exc:
            raise _priority_refused(rt.priority, exc) from None
    if rt.cpu is not None:
        try:
            os.sched_setaffinity(0, {rt.cpu})
        except OSError as exc:
            raise _cpu_refused(rt.cpu, exc) from None


def check(real_time):
    """Refuse (:class:`ParameterError`, one line) a priority or CPU the system does not permit this
    process: each is set on the calling thread and undone at once."""
    rt = settings(real_time)
    with _kept():
        _apply(rt)


@contextmanager
def _kept():
    """Restore the calling thread's policy, priority and CPUs on leaving."""
    has = hasattr(os, "sched_getscheduler")
    policy, param = (os.sched_getscheduler(0), os.sched_getparam(0)) if has else (None, None)
    cpus = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    try:
        yield
    finally:
        if has and (os.sched_getscheduler(0), os.sched_getparam(0)) != (policy, param):
            os.sched_setscheduler(0, policy, param)
        if cpus is not None and os.sched_getaffinity(0) != cpus:
            os.sched_setaffinity(0, cpus)


def _libc():
    try:
        return ctypes.CDLL(None, use_errno=True)
    except OSError:
        return None


def lock_memory():
    """``mlockall(MCL_CURRENT | MCL_FUTURE)``; returns (locked, reason), the reason in words."""
    libc = _libc()
    if libc is None or not hasattr(libc, "mlockall"):
        return False, "mlockall is not available on this system"
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
        return True, "mlockall(MCL_CURRENT | MCL_FUTURE): every page of the process stays in memory"
    code = ctypes.get_errno()
    if code in (errno.ENOMEM, errno.EPERM):
        why = "needs CAP_IPC_LOCK (root) or an RLIMIT_MEMLOCK above the process's size (ulimit -l)"
    else:
        why = os.strerror(code)
    return False, f"mlockall refused ({errno.errorcode.get(code, code)}): {why}"


def unlock_memory():
    libc = _libc()
    if libc is not None and hasattr(libc, "munlockall"):
        libc.munlockall()


def _policy_name(policy):
    names = {getattr(os, n): n for n in ("SCHED_OTHER", "SCHED_FIFO", "SCHED_RR", "SCHED_BATCH", "SCHED_IDLE")
             if hasattr(os, n)}
    return names.get(policy, str(policy))


@contextmanager
def scheduled(real_time):
    """Run the body with ``real_time``'s priority and CPU on the calling thread and the memory locked;
    yields the figures for the summary (``policy``, ``rt_priority``, ``cpu``, ``memory_locked`` and
    its reason) and restores the thread and unlocks the memory on leaving. ``real_time`` None (an
    unpaced run): nothing is changed, the figures are empty."""
    if real_time is None:
        yield {}
        return
    rt = settings(real_time)
    with _kept():
        _apply(rt)
        locked, reason = lock_memory()
        try:
            policy = os.sched_getscheduler(0) if hasattr(os, "sched_getscheduler") else None
            yield {"policy": None if policy is None else _policy_name(policy),
                   "rt_priority": rt.priority, "cpu": rt.cpu,
                   "memory_locked": locked, "memory_locked_reason": reason}
        finally:
            if locked:
                unlock_memory()
