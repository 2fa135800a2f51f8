"""suspension-preview: delay-aware stochastic optimal preview control of an active quarter car.

The method of Song & Xu (2013): precise-integration discretization of the plant and the cost,
augmentation with the past commands and the previewed road, then a discrete LQG (Kalman
predictor plus state feedback). A few calls cover the library::

    from suspension_preview import Scenario, design, analyze, passive, simulate
    d = design(Scenario())                # the paper's values
    loop = analyze(d, plant_delay=0.3)    # closed loop on a plant with another delay
    runs = simulate(d, road_seeds=range(100), noise_seeds=range(100))
"""

import importlib
import sys
import types

__version__ = "0.1.0"

#: Each public name and the submodule that defines it, imported when the name is first used: importing the
#: package costs nothing, so the console script (:func:`main`) handles Ctrl-C before numpy and scipy load.
_EXPORTS = {
    "ClosedLoop": "simulation.analysis", "analyze": "simulation.analysis", "passive": "simulation.analysis",
    "CostWeights": "core.cost", "Design": "core.lqg", "design": "core.lqg", "ParameterError": "common.errors",
    "ScenarioError": "common.errors", "SuspensionPreviewError": "common.errors", "BumpRoad": "core.road",
    "MeasuredRoad": "core.road", "RandomRoad": "core.road", "ControllerSettings": "core.scenario",
    "NoiseSettings": "core.scenario", "RoadSettings": "core.scenario", "Scenario": "core.scenario",
    "load_scenario": "core.scenario", "Trajectories": "simulation.simulate", "simulate": "simulation.simulate",
    "QuarterCar": "core.vehicle",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))


class _Package(types.ModuleType):
    """The package's module object: a public name stays what it names (``simulate`` the function) when the
    import system binds a submodule of the same name to it."""

    def __setattr__(self, name, value):
        if name in _EXPORTS and isinstance(value, types.ModuleType):
            return  # __getattr__ gives the public object
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def main(argv=None):
    """The console script ``suspension-preview``: the command line ``argv`` (default ``sys.argv[1:]``); the exit code.

    A Ctrl-C from the first line of the package on ends the command in one line, never a traceback:
    the handler of :func:`.interrupts.stop_on_first` is installed and the ``try`` that catches the
    interrupt entered before the command line and its dependencies (numpy, scipy, matplotlib,
    Dask) are imported. An interrupt while the command starts ends it with
    ``suspension-preview: interrupted`` and exit 130; once the command is known, :func:`.cli.main`
    names it. Once the command is over, SIGINT is ignored (:func:`.interrupts.over`): a late Ctrl-C
    leaves its output and exit code as they are. Only the interpreter's start and its lookup of
    this package on ``sys.path`` come earlier.
    """
    try:
        from .common import interrupts

        interrupts.stop_on_first()
        from .commands.cli import main as command_line

        return command_line(argv)
    except KeyboardInterrupt:
        from .common import interrupts

        interrupts.over()  # whoever raised it, the later ones change nothing
        print("suspension-preview: interrupted", file=sys.stderr)
        return 130
    finally:  # --help and --version end in SystemExit
        from .common import interrupts

        interrupts.over()
