"""Plain functions and tables that several test modules use (the fixtures are in ``conftest.py``).

Tools outside Python: ``need`` skips a test with the reason when a program is not on PATH, except under CI
(CI=1, set by .ci/run), where a missing tool is a failure.
"""

import contextlib
import importlib.util
import math
import os
import shutil
import subprocess
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
IN_CI = os.environ.get("CI") == "1"


#: Program -> the Debian package that installs it (.ci/run installs them all).
DEBIAN_PACKAGES = {"gcc": "gcc", "x86_64-w64-mingw32-gcc": "gcc-mingw-w64-x86-64", "wine": "wine64",
                   "valgrind": "valgrind", "cmake": "cmake", "readelf": "binutils",
                   "aarch64-linux-gnu-gcc": "gcc-aarch64-linux-gnu", "qemu-aarch64": "qemu-user"}


def need(*tools):
    """Skip (or, under CI, fail) unless every tool is on PATH."""
    missing = [t for t in tools if shutil.which(t) is None]
    if missing:
        packages = sorted({DEBIAN_PACKAGES.get(t, t) for t in missing})
        reason = f"needs {', '.join(missing)} (Debian: {', '.join(packages)})"
        if IN_CI:
            pytest.fail(f"CI: {reason}")
        pytest.skip(reason)


#: Where :func:`built_tool` looks for a program built once by hand (docs/toolchains.md), after its variable.
TOOL_FOLDERS = (Path.home() / ".cache" / "suspension-preview" / "tools" / "bin", Path("/work/tools/bin"))


def built_tool(variable, name):
    """The path of a program that no package registry has and that is built once by hand from its upstream
    sources (fmusim, the FMU Compliance Checker; docs/toolchains.md): the environment variable ``variable``,
    else ``name`` in :data:`TOOL_FOLDERS`. Skips with the reason when there is none, also under CI (it cannot
    install it); a ``variable`` that names no executable file is a failure."""
    given = os.environ.get(variable)
    if given:
        assert os.access(given, os.X_OK) and Path(given).is_file(), f"{variable}={given} is not an executable file"
        return Path(given)
    for folder in TOOL_FOLDERS:
        if os.access(folder / name, os.X_OK):
            return folder / name
    pytest.skip(f"needs {name}: set {variable}, or put it (or a link to it) in {' or '.join(map(str, TOOL_FOLDERS))} "
                f"(docs/toolchains.md)")


@contextlib.contextmanager
def dask_client(workers):
    """A client of a local Dask cluster of ``workers`` single-threaded worker processes, closed on exit."""
    import logging

    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield client


def wait_for(condition, what, timeout=120.0):
    """Poll ``condition()`` every 50 ms until it is true; fail naming ``what`` after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


# --- scenarios and metrics -----------------------------------------------------------------------------

def _leaves(d, prefix=""):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _leaves(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


def assert_metrics_agree(streamed, batch, rel, where=""):
    """Two nested dicts of metrics hold the same keys, floats within ``rel`` relative, the rest equal."""
    streamed, batch = dict(_leaves(streamed)), dict(_leaves(batch))
    assert streamed.keys() == batch.keys()
    for key, value in batch.items():
        if isinstance(value, float):
            assert streamed[key] == pytest.approx(value, rel=rel), f"{where}{key}"
        else:
            assert streamed[key] == value, f"{where}{key}"


def with_steps(scenario, delay_steps, preview_steps):
    """The scenario with the design's delay and preview given in samples."""
    ts = scenario.controller.sample_time
    return scenario.replace({"controller.delay": delay_steps * ts, "controller.preview": preview_steps * ts})


def without_lookahead(scenario, delay_steps):
    """The scenario's controller without a look-ahead sensor (preview 0), its delay in samples."""
    return with_steps(scenario, delay_steps, 0).replace({"controller.lookahead": False})


def scenario_10s():
    """The default scenario (delay 0.05 s, preview 0.3 s) for 10 s."""
    from suspension_preview.core.scenario import Scenario

    return Scenario().replace({"controller.delay": 0.05, "controller.preview": 0.3, "simulation.duration": 10.0})


# --- the grid of designs the structured computations are held against the dense ones ---------------------------

#: Non-default weights, noises, roads and cars (each value inside its rule).
DESIGN_VARIANTS = {
    "paper": {},
    "other": {"controller.weights.body_acceleration": 120.0, "controller.weights.suspension_travel": 9.0,
              "controller.weights.tire_deflection": 0.5, "controller.weights.control_force": 1.76e-3,
              "noise.suspension_travel": 2e-3, "noise.body_acceleration": 0.04, "noise.preview": 3e-5,
              "vehicle.sprung_mass": 410.0, "vehicle.unsprung_mass": 45.0, "vehicle.suspension_stiffness": 2.2e4,
              "vehicle.suspension_damping": 1500.0, "road.speed": 12.0, "road.iso_class": "D"},
    "undamped": {"vehicle.suspension_damping": 0.0, "controller.weights.control_force": 1e-3,
                 "noise.preview": 1e-2, "road.speed": 30.0},
}

#: 44 designs: l in {0, 1, 5, 30} x Np in {0, 1, 10, 100} with the look-ahead sensor, and l without it.
DESIGN_GRID = ([(l, Np, True, v) for l in (0, 1, 5, 30) for Np in (0, 1, 10, 100) for v in ("paper", "other")]
               + [(l, 0, False, v) for l in (0, 1, 5, 30) for v in DESIGN_VARIANTS])


def grid_scenario(l, Np, lookahead, variant):
    """The scenario of one design of :data:`DESIGN_GRID` (Ts = 0.01 s)."""
    from suspension_preview.core.scenario import Scenario

    ts = 0.01
    return Scenario().replace({**DESIGN_VARIANTS[variant], "controller.delay": l * ts, "controller.preview": Np * ts,
                               "controller.lookahead": lookahead})

DESIGN_IDS = [f"l{l}-Np{Np}-{'la' if la else 'nola'}-{v}" for l, Np, la, v in DESIGN_GRID]


def relative(a, b):
    """Largest difference relative to ``b``'s largest element."""
    return np.abs(np.asarray(a) - b).max() / np.abs(b).max()


def largest_difference(ours, ref):
    """The largest difference of a batched simulator's signal (``simulate``'s runs, by name), relative to
    that signal's peak in ``ref``."""
    from suspension_preview.simulation.simulate import SIGNALS

    return max(np.abs(ours[name] - ref[name]).max() / max(np.abs(ref[name]).max(), 1e-300) for name in SIGNALS)


def transform_words(count, seed=20261220):
    """Seeded 64-bit words with the transform's edges: 0, all ones, both sides of 1/2, of |q| = 0.425
    and of p = exp(-25)."""
    words = np.random.default_rng(seed).integers(0, 2**64, size=count, dtype=np.uint64, endpoint=False)
    edges = [0, 2**64 - 1, 2**63, 2**63 - 1, 1 << 11, (2**53 - 1) << 11]
    for u in (0.075, 0.925, math.exp(-25.0), 1.0 - math.exp(-25.0)):
        m = int(u * 2**53)
        edges += [(m + d) << 11 for d in range(-2, 3)]
    words[:len(edges)] = edges
    return words


def signal_in_exchange(monkeypatch, signum, at):
    """Send ``signum`` to this process from inside the master's exchange of step ``at`` (FMU code under way).

    The masters made meanwhile step in Python (``master.STEPPER``): every step of theirs goes through
    ``Master.exchange``, where the compiled loop makes a block of steps in one call."""
    import suspension_preview.fmi.master as master

    real, calls = master.Master.exchange, []
    monkeypatch.setattr(master, "STEPPER", "python")

    def exchange(self):
        calls.append(None)
        if len(calls) == at + 1:  # call 0 is the initial exchange, call k that of step k
            os.kill(os.getpid(), signum)
        return real(self)

    monkeypatch.setattr(master.Master, "exchange", exchange)


class FakeClock:
    """A nanosecond clock that moves only when told to, or when the pacer sleeps."""

    def __init__(self):
        self.now = 1_000_000

    def __call__(self):
        return self.now

    def sleep(self, seconds):
        self.now += round(seconds * 1e9)


# --- FMUs under fmpy, either family ------------------------------------------------------------------------

def initialized(path, params=None, name="n", logging_on=True):
    """An FmuInstance of the FMU at ``path`` through initialization, ``params`` set before its end."""
    from suspension_preview.fmi.instance import FmuInstance

    inst = FmuInstance(path, name, logging_on=logging_on)
    inst.slave.setupExperiment(startTime=0.0)
    inst.slave.enterInitializationMode()
    inst.set(params or {})
    inst.slave.exitInitializationMode()
    return inst


def outputs(inst):
    """The instance's Real outputs, in the order of its model description."""
    names = [v.name for v in inst.md.modelVariables if v.causality == "output" and v.type == "Real"]
    return inst.slave.getReal([inst.vr(n) for n in names])


def random_step(inst, k, rng):
    """Step ``k`` (0.01 s from t = 0.01 k s) of ``inst``, every input first set to a draw of ``rng``'s
    standard normal; returns the outputs after it."""
    names = [v.name for v in inst.md.modelVariables if v.causality == "input"]
    if names:
        inst.slave.setReal([inst.vr(n) for n in names], list(rng.standard_normal(len(names))))
    inst.slave.doStep(k * 0.01, 0.01)
    return outputs(inst)


# Bad parameters either family refuses at fmi2ExitInitializationMode: (FMU, values, message).
BAD_PARAMETERS = [
    ("plant", {"vehicle.sprung_mass": -250.0}, "vehicle.sprung_mass must be >= 10 kg, got -250 kg"),
    ("plant", {"plant.delay": 0.055}, "plant.delay must be a whole number of samples of sample_time=0.01 s"),
    ("plant", {"noise.body_acceleration": 0.0}, "noise.body_acceleration must be >= 1e-12 m2/s3, got 0 m2/s3"),
    ("controller", {"controller.delay": 0.033}, "controller.delay must be a whole number of samples"),
    ("controller", {"controller.weights.control_force": 0.0}, "controller.weights.control_force must be >= 1e-12 1/N2, got 0 1/N2"),
    ("controller", {"vehicle.tire_stiffness": -1.0}, "vehicle.tire_stiffness must be >= 10000 N/m, got -1 N/m"),
    ("road", {"road.iso_class": "Q"}, "road.iso_class must be one of A-H, got 'Q'"),
    ("road", {"road.profile": "file", "road.path": "/no/such/profile.csv"}, "road.path must name an existing file"),
    ("road", {"controller.preview": -0.1}, "controller.preview must be >= 0 s, got -0.1 s"),
    ("road", {"road.profile": "bump", "road.bump_height": 1e300}, "road.bump_height must be <= 1 m, got 1e+300 m"),
    ("controller", {"controller.measurement_range.preview": 0.0},
     "controller.measurement_range.preview must be > 0 m/s, got 0 m/s"),
    ("controller", {"controller.lookahead": False},
     "controller.preview must be 0 when controller.lookahead = false (no look-ahead sensor), got 0.3 s"),
]

# A Python host run as ``python -c BAD_PARAMETERS_HOST JSON`` on [[path, values], ...]: sets each case's
# values, prints one JSON line of [status of exitInitializationMode, status of a later doStep, log].
BAD_PARAMETERS_HOST = textwrap.dedent("""
    import json, sys
    from fmpy.fmi1 import FMICallException
    from suspension_preview.fmi.instance import FmuInstance
    cases = json.loads(sys.argv[1])
    out = []
    for path, values in cases:
        inst = FmuInstance(path, "bad")
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.set(values)
        try:
            inst.slave.exitInitializationMode()
            status = "OK"
        except FMICallException as exc:
            status = exc.status
        try:
            inst.slave.doStep(0.0, 0.01)  # a later call on the failed instance must not crash
            later = "OK"
        except FMICallException as exc:
            later = exc.status
        out.append([status, later, inst.log_text()])
        inst.free()
    print(json.dumps(out))
""")


# --- the pythonfmu FMU classes instantiated directly (no FMI binary) ------------------------------------

def load(name):
    """The FMU class ``name`` (road, controller, plant) loaded from the FMU sources."""
    from suspension_preview.fmi.build import FMUS, source_dir

    script, cls = FMUS[name]
    spec = importlib.util.spec_from_file_location(f"direct_{name}", source_dir() / script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return getattr(module, cls)


def start(name, values, instance="t"):
    """An instance of FMU class ``name`` through initialization with ``values``; (slave, name -> reference)."""
    slave = load(name)(instance_name=instance)
    refs = {v.name: vr for vr, v in slave.vars.items()}
    slave.enter_initialization_mode()
    for key, value in values.items():
        setter = {float: slave.set_real, int: slave.set_integer, str: slave.set_string,
                  bool: slave.set_boolean}[type(value)]
        setter([refs[key]], [value])
    slave.exit_initialization_mode()
    return slave, refs


# --- the C host (tests/native_host/host.c) and its plans ----------------------------------------------

def embedding_environment():
    """The environment a host that is not Python needs to run the pythonfmu FMUs, which embed Python: this
    interpreter's libpython preloaded (``LD_PRELOAD``), numpy and scipy on ``PYTHONPATH`` (README, "Non-Python
    hosts")."""
    import sysconfig

    libpython = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")
    return {**os.environ, "LD_PRELOAD": str(libpython), "PYTHONPATH": sysconfig.get_paths()["purelib"]}


HOST_SOURCE = Path(__file__).resolve().parent / "native_host" / "host.c"


def compile_host(compiler, out, extra=()):
    """The C host built with ``compiler`` into ``out``."""
    from suspension_preview.fmi.native import PORTABLE_CFLAGS

    # A host converts dlsym's and GetProcAddress's pointers to functions: ISO C, but not -Wpedantic.
    cmd = [compiler, *PORTABLE_CFLAGS, "-O2", "-Wall", "-Wextra", "-Werror", "-D_POSIX_C_SOURCE=200809L",
           "-I", str(ROOT / "native" / "fmi" / "fmi2"), str(HOST_SOURCE), "-o", str(out), *extra]
    result = subprocess.run(cmd, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return out


def _literal(value):
    if isinstance(value, bool):
        return "B", str(int(value))
    if isinstance(value, int):
        return "I", str(value)
    if isinstance(value, str):
        return "S", value
    return "R", repr(float(value))


def plan_text(unzipped, parameters, log, platform="linux64", windows_paths=False, names=("road", "controller",
                                                                                          "plant")):
    """A plan that loads ``names``, sets ``parameters`` ({fmu: {key: value}}), wires equal names in
    the order road -> controller -> plant -> controller, and logs ``log`` ([(fmu, variable)])."""
    from suspension_preview.fmi import native

    lines = []
    variables = {n: {v.name: v for v in unzipped[n][1].modelVariables} for n in names}
    for name in names:
        folder, md = unzipped[name]
        suffix = native.PLATFORMS[platform][2]
        binary = folder / "binaries" / platform / (md.coSimulation.modelIdentifier + suffix)
        resources = (folder / "resources").as_uri()
        if windows_paths:
            binary = "Z:" + str(binary).replace("/", "\\")
            resources = "file:///Z:" + (folder / "resources").as_posix()
        lines.append(f"fmu {name} {binary} {md.guid} {resources}")
    for name in names:
        for key, value in parameters.get(name, {}).items():
            kind, text = _literal(value)
            lines.append(f"param {name} {kind} {variables[name][key].valueReference} {text}")
    lines.append("init")
    order = [("road", "controller"), ("road", "plant"), ("controller", "plant"), ("plant", "controller")]
    for source, target in order:
        if source in names and target in names:
            for v in variables[target].values():
                out = variables[source].get(v.name)
                if v.causality == "input" and out is not None and out.causality == "output":
                    lines.append(f"connect {source} {out.valueReference} {target} {v.valueReference}")
    for name, key in log:
        lines.append(f"log {name} {variables[name][key].valueReference}")
    return lines


def run_host(command, plan_lines, tmp_path, timeout=300):
    """Run a host on a plan; returns (exit code, rows array, status lines, log lines, stdout)."""
    plan = tmp_path / f"plan_{abs(hash(tuple(plan_lines)))}.txt"
    plan.write_text("\n".join(plan_lines) + "\n")
    proc = subprocess.run([*command, str(plan)], capture_output=True, text=True, timeout=timeout)
    lines = proc.stdout.splitlines()
    rows = np.array([[float(x) for x in line.split()[1:]] for line in lines if line.startswith("row ")])
    statuses = [line.split()[1:] for line in lines if line.startswith("status ")]
    logs = [line for line in lines if line.startswith("log ")]
    return proc.returncode, rows, statuses, logs, proc.stdout + proc.stderr


LOGGED = [("controller", "control_command"), ("plant", "body_acceleration"), ("plant", "suspension_travel"),
          ("plant", "measured_body_acceleration"), ("road", "road_height"), ("road", "preview_measurement")]


def loop_plan(unzipped, scenario, steps, **kwargs):
    """A plan that runs the loop of ``scenario`` for ``steps`` steps, logging LOGGED, then frees it."""
    from suspension_preview.fmi.parameters import start_values

    params = start_values(scenario)
    return plan_text(unzipped, params, LOGGED, **kwargs) + [f"run {steps} {scenario.controller.sample_time!r}",
                                                            "free"]


# --- libcosim (DNV's co-simulation library, libcosimpy) ----------------------------------------------

LIBCOSIM_SIGNALS = ("body_acceleration", "suspension_travel", "tire_deflection", "control_force", "control_command",
                    "measured_body_acceleration", "preview_measurement", "road_rate")


def run_libcosim(paths, parameters, steps, step_ns=10_000_000):
    """The FMUs ``paths`` ({name: path}) under libcosim, every input connected from the output of the same
    name, ``parameters`` ({name: {key: value}}) as initial values, ``steps`` steps of ``step_ns`` ns;
    LIBCOSIM_SIGNALS as {signal: (step numbers, values)}."""
    from fmpy import read_model_description
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_step_size(step_size=step_ns)
    index, variables = {}, {}
    for name, path in paths.items():
        index[name] = execution.add_local_slave(CosimLocalSlave(fmu_path=str(path), instance_name=name))
        assert index[name] >= 0
        variables[name] = {v.name: v for v in read_model_description(str(path)).modelVariables}
    # Connections by equal names: every input from the output of the same name.
    owner = {v: n for n, vs in variables.items() for v, var in vs.items() if var.causality == "output"}
    for name, vs in variables.items():
        for var in vs.values():
            if var.causality == "input":
                src = owner[var.name]
                assert execution.connect_real_variables(index[src], variables[src][var.name].valueReference,
                                                        index[name], var.valueReference) == 0
    for name, values in parameters.items():
        for key, value in values.items():
            vr = variables[name][key].valueReference
            if isinstance(value, str):
                ok = execution.string_initial_value(index[name], vr, value)
            elif isinstance(value, bool):
                ok = execution.boolean_initial_value(index[name], vr, value)
            elif isinstance(value, int):
                ok = execution.integer_initial_value(index[name], vr, value)
            else:
                ok = execution.real_initial_value(index[name], vr, float(value))
            assert ok, (name, key)
    series = CosimObserver.create_time_series()
    execution.add_observer(series)
    for signal in LIBCOSIM_SIGNALS:
        src = owner[signal]
        assert series.start_time_series(index[src], variables[src][signal].valueReference, CosimVariableType.REAL)
    assert execution.step(steps)
    out = {}
    for signal in LIBCOSIM_SIGNALS:
        src = owner[signal]
        # libcosimpy 0.0.6 drops the last sample of a read that starts at step 0: read from step 1.
        _, step_numbers, values = series.time_series_real_samples(index[src], variables[src][signal].valueReference,
                                                                  from_step=1, sample_count=steps)
        out[signal] = (np.asarray(step_numbers), np.asarray(values))
    return out


def dropout_scenario():
    """Narrow measurement ranges (l = 3, Np = 10): readings beyond them are dropouts, in every pattern of
    channels (for the simulators' structured loops against the reference)."""
    from suspension_preview import Scenario
    return with_steps(Scenario().replace({"controller.measurement_range.suspension_travel": 0.004,
                                          "controller.measurement_range.body_acceleration": 0.6,
                                          "controller.measurement_range.preview": 0.35}), 3, 10)
