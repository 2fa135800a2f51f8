"""The command line's parser: ``suspension-preview [--version] [--list-scenarios] COMMAND ...``, the arguments of
each command (``design``, ``run``, ``reproduce``, ``sweep``, ``export``, ``check``) and their help.

:mod:`.cli` builds it (:func:`build_parser`) when a command line is parsed and gives it the function that runs each
command; the commands' own modules are imported only when that command runs.
"""

import argparse

from .. import __version__
from .catalog import DEFAULT, listing


def _version():
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("suspension-preview")
    except PackageNotFoundError:  # a checkout that is not installed
        return __version__


class _Version(argparse.Action):
    """``--version``: the version is looked up (importlib.metadata) only when asked for."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest, nargs=0, default=default, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"{parser.prog} {_version()}")
        parser.exit()


def build_parser(handlers):
    """The command line's parser; ``handlers``: command name -> the function that runs it (``args.handler``)."""
    parser = argparse.ArgumentParser(
        prog="suspension-preview",
        description="Delay-aware stochastic optimal preview control of an active quarter-car suspension.")
    parser.add_argument("--version", action=_Version, help="show program's version number and exit")
    _list_option(parser)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    _design_command(sub, handlers["design"])
    _run_command(sub, handlers["run"])
    _reproduce_command(sub, handlers["reproduce"])
    _sweep_command(sub, handlers["sweep"])
    _export_command(sub, handlers["export"])
    _check_command(sub, handlers["check"])
    return parser


def _design_command(sub, handler):
    """The ``design`` command's arguments."""
    p = sub.add_parser("design", help="design the controller and print its performance index and RMS",
                       description="Design the LQG preview controller of a scenario (default: paper_bump, the "
                                   "paper's bump test, Figure 2) and print its performance index (eq. 51) and "
                                   "steady-state RMS.")
    _scenario_argument(p)
    p.add_argument("--delay", type=float, metavar="S", help="delay the design assumes (s)")
    p.add_argument("--preview", type=float, metavar="S", help="preview time Tp (s)")
    p.add_argument("--plant-delay", type=float, metavar="S",
                   help="true actuator delay of the plant (s); default: the design's delay")
    p.add_argument("--json", action="store_true", help="print a JSON object instead of a table")
    p.set_defaults(handler=handler)


def _run_command(sub, handler):
    """The ``run`` command's arguments."""
    p = sub.add_parser("run", help="co-simulate a scenario with the FMUs, controlled and passive",
                       description="Co-simulate a scenario (default: the paper's bump test, Figure 2) with the "
                                   "controller, plant and road FMUs, controlled and passive, and write result.csv, "
                                   "passive.csv, summary.json and plots. Exit 1 if an FMU fails part-way (the "
                                   "rows computed so far are kept).")
    _scenario_argument(p)
    p.add_argument("--out", metavar="DIR", help="output folder (default: results/<scenario name>)")
    p.add_argument("--fmus", choices=("python", "native"), default="python",
                   help="the FMU family: pythonfmu (default) or native C")
    p.add_argument("--fmu-dir", metavar="DIR", help=FMU_DIR_HELP)
    p.add_argument("--system", metavar="FILE.ssp",
                   help="run an SSP 1.0 system instead (connections and parameter values from the file); "
                        "for the project's own loop the same files as run on its scenario")
    p.add_argument("--real-time", nargs="?", const="1", metavar="FACTOR",
                   help="pace the controlled run on the wall clock, FACTOR simulated seconds per second "
                        "(default 1); summary.json gains the achieved factor, the overruns and their causes, the "
                        "wake-up lateness and the step latencies")
    p.add_argument("--rt-priority", metavar="N",
                   help="with --real-time: run the paced part at SCHED_FIFO priority N (1..99 on Linux; needs "
                        "CAP_SYS_NICE or ulimit -r >= N); the thread's policy is restored after")
    p.add_argument("--cpu", metavar="K",
                   help="with --real-time: pin the paced part to CPU K (one this process may run on); the CPUs "
                        "are restored after")
    p.set_defaults(handler=handler)


def _reproduce_command(sub, handler):
    """The ``reproduce`` command's arguments."""
    p = sub.add_parser("reproduce", help="reproduce the paper's Tables 1-4 and Figure 2",
                       description="Recompute every row of the paper's Tables 1-4 and Figure 2 (co-simulated runs, "
                                   "peak bands over many seeds, steady-state RMS) and write tables.json, report.md "
                                   "and plots beside the published values.")
    p.add_argument("--out", metavar="DIR", default="results/paper", help="output folder (default: results/paper)")
    p.add_argument("--seeds", type=int, default=1000, metavar="N",
                   help="realizations for each peak's median and 90%% band (default: 1000)")
    p.add_argument("--rho4", type=float, metavar="VALUE",
                   help="force weight rho4 (1/N^2) of the calibrated reading (default: the effective weight "
                        "reproduce.CALIBRATED_FORCE_WEIGHT; the paper prints 1e-4)")
    p.add_argument("--fmu-dir", metavar="DIR", help=FMU_DIR_HELP)
    p.add_argument("--jobs", type=int, metavar="N",
                   help="worker processes that compute the cells (default: the CPUs available, at most 2; "
                        "1: all in this process); the results are the same for any number")
    p.set_defaults(handler=handler)


def _sweep_command(sub, handler):
    """The ``sweep`` command's arguments."""
    p = sub.add_parser("sweep", help="run a design-space sweep on a Dask cluster (local by default)",
                       description="Compute every cell of a sweep file (a base scenario and axes over its keys; "
                                   "mode analytic, montecarlo or cosim) on a local Dask cluster or an existing "
                                   "one, and write results.parquet, results.csv, sweep.json and plots. Finished "
                                   "cells are kept: the same command resumes an interrupted sweep.")
    p.add_argument("sweep", help="sweep TOML file")
    p.add_argument("--out", metavar="DIR", help="output folder (default: results/<sweep file name>)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--workers", type=int, metavar="N", help="worker processes of the local cluster "
                                                            "(default: one per core)")
    p.add_argument("--yes", action="store_true", help="run a sweep of more than a million cells")
    p.add_argument("--restart", action="store_true", help="discard the cells stored in --out and start over")
    p.add_argument("--no-plots", action="store_true", help="write the results without the figures")
    p.add_argument("--fmu-dir", metavar="DIR", help=f"cosim mode: {FMU_DIR_HELP}")
    p.set_defaults(handler=handler)


def _export_command(sub, handler):
    """The ``export`` command's arguments."""
    p = sub.add_parser("export", help="write the loop as an SSP 1.0 file",
                       description="Write the controller, plant and road FMUs, their connections and a scenario's "
                                   "parameter values (default: paper_bump, the paper's bump test) as an SSP 1.0 "
                                   "file.")
    _scenario_argument(p)
    p.add_argument("--ssp", metavar="FILE", required=True, help="the .ssp file to write")
    p.add_argument("--fmus", choices=("python", "native"), default="python",
                   help="the FMU family: pythonfmu (default) or native C")
    p.add_argument("--proxyfmu", action="store_true",
                   help="sources as proxyfmu://localhost?file=...: ecos runs each FMU in a process of its own")
    p.add_argument("--fmu-dir", metavar="DIR", help=FMU_DIR_HELP)
    p.set_defaults(handler=handler)


def _check_command(sub, handler):
    """The ``check`` command's arguments."""
    p = sub.add_parser("check", help="check that a results folder holds one consistent result set",
                       description="Check that a folder written by run or reproduce holds one run's files (every "
                                   "file listed in its manifest, summary.json or manifest.json, with a matching "
                                   "SHA-256, and nothing else), or that a sweep's folder is consistent (its stored "
                                   "cells, sweep.json, results and plots agree). One line if so and exit 0; one line "
                                   "per problem and exit 1 if not.")
    p.add_argument("folder", metavar="DIR")
    p.set_defaults(handler=handler)


#: What ``--fmu-dir`` says of the default folder.
FMU_DIR_HELP = ("where the FMUs are built and kept (default: fmu, native: fmu-native, in "
                "$XDG_CACHE_HOME/suspension-preview, else ~/.cache/suspension-preview)")


def _scenario_argument(p):
    p.add_argument("scenario", nargs="?", metavar="SCENARIO",
                   help=f"a scenario TOML file, or the name of a built-in or shipped scenario (default: {DEFAULT}, "
                        f"the paper's bump test; --list-scenarios lists them)")
    _list_option(p)


class _ListScenarios(argparse.Action):
    """``--list-scenarios``: print the known scenarios and exit 0 (as ``--version`` does)."""

    def __call__(self, parser, namespace, values, option_string=None):
        print("\n".join(listing()))
        parser.exit(0)


def _list_option(parser):
    parser.add_argument("--list-scenarios", action=_ListScenarios, nargs=0,
                        help="list the built-in and shipped scenarios, a line each, and exit")
