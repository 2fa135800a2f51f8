"""The command line in forked processes, for the tests that run it many times.

The fork server (``multiprocessing``'s ``forkserver``) imports ``forked_cli_warm`` once: the
imports and matplotlib's font and mathtext caches are then paid once, not by every run. A forked
run goes through the very :func:`suspension_preview.main` the console script runs, in a process of its
own (its own pid, signals and exit code); only the interpreter start and the imports are skipped.
"""

import multiprocessing
import os
import sys


def _main(argv, log, cpu_log):
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    import suspension_preview  # its command line imported by the fork server already
    try:
        code = suspension_preview.main(argv)  # the console script's function
    finally:
        times = os.times()
        with open(cpu_log, "a") as f:  # one line per finished run: the CPU seconds it took
            f.write(f"{times.user + times.system}\n")
    sys.exit(code)


#: Where the runs forked for this process append the CPU seconds they took (a run killed by SIGKILL writes nothing).
CPU_LOG = os.path.join(os.environ.get("TMPDIR", "/tmp"), f"forked_cli_cpu.{os.getpid()}")


def cpu_seconds():
    """CPU seconds taken by the forked runs that finished since the last call (they append to :data:`CPU_LOG`)."""
    try:
        with open(CPU_LOG) as f:
            total = sum(float(line) for line in f)
        os.remove(CPU_LOG)
    except FileNotFoundError:
        return 0.0
    return total


def context():
    """The ``forkserver`` context whose server has imported the command line and drawn its figures once.

    The server is started here, with this checkout and ``tests/`` first on its ``PYTHONPATH``: Python 3.11's
    fork server does not take the caller's ``sys.path``, and skips a preload it cannot import.
    """
    from multiprocessing import forkserver

    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["forked_cli_warm"])
    here = os.path.dirname(os.path.abspath(__file__))
    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = os.pathsep.join([os.path.dirname(here), here] + ([old] if old else []))
    try:
        forkserver.ensure_running()
    finally:
        if old is None:
            del os.environ["PYTHONPATH"]
        else:
            os.environ["PYTHONPATH"] = old
    return ctx


def start(ctx, argv, log):
    """Start ``suspension-preview ARGV`` in a forked process, stdout and stderr to ``log``; returns the process."""
    process = ctx.Process(target=_main, args=(list(argv), str(log), CPU_LOG))
    process.start()
    return process
