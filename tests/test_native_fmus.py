"""The native (C) FMUs: their interface against the pythonfmu twins, their numbers against the
Python core and the twins, and the judging section of issue 11: a Python-free C host (20 runs,
valgrind), win64 under wine, fmpy's compile of sources/, libcosim, bad input and a fuzz test.

The native FMUs are built once per session (linux64 with gcc, win64 with x86_64-w64-mingw32-gcc).
The tests that need the Debian packages gcc-mingw-w64-x86-64, wine64, valgrind and cmake skip
with the reason when a tool is missing, except under CI (CI=1, set by .ci/run), where a missing
tool is a failure.
"""

import math
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException

from suspension_preview.core.controller import PreviewController
from suspension_preview.core.lqg import design
from suspension_preview.core.road import MeasuredRoad
from suspension_preview.core.scenario import Scenario, paper_bump
from suspension_preview.fmi import native, native_tables
from suspension_preview.fmi.build import fmu_paths
from suspension_preview.fmi.instance import FmuInstance
from suspension_preview.fmi.master import Master
from suspension_preview.fmi.parameters import start_values
from suspension_preview.fmi.system import cosimulate

from helpers import (BAD_PARAMETERS, IN_CI, LIBCOSIM_SIGNALS, LOGGED, compile_host, initialized, loop_plan,
                     need, outputs, plan_text, random_step, run_host, run_libcosim, scenario_10s)

ROOT = Path(__file__).resolve().parents[1]
CHANNELS = ("measured_suspension_travel", "measured_body_acceleration", "preview_measurement")


# --- interface --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["controller", "plant", "road"])
def test_same_interface_as_the_python_twin(fmu_dir, native_dir, name):
    """Names, causalities, variabilities, types, units, start values, descriptions and output
    dependencies equal the pythonfmu twin's (both controllers show performance_index, a fixed
    calculated parameter); sources/ holds every .c/.h and <SourceFiles> lists every .c."""
    twin = read_model_description(str(fmu_paths(fmu_dir)[name]))
    ours = read_model_description(str(native.native_paths(native_dir)[name]))

    def table(md):  # a Real's start as a number: pythonfmu writes 250.0 as "250"
        return [(v.name, v.causality, v.variability, v.type, v.unit,
                 float(v.start) if v.type == "Real" and v.start is not None else v.start, v.description)
                for v in md.modelVariables]
    assert sorted(table(ours)) == sorted(table(twin))  # pythonfmu numbers the variables in its own order
    assert ("performance_index", "calculatedParameter", "fixed", "Real", "1") in [e[:5] for e in table(ours)] or \
        name != "controller"

    def deps(md):
        return [(u.variable.name, sorted(d.name for d in u.dependencies)) for u in md.outputs]
    assert deps(ours) == deps(twin)
    with zipfile.ZipFile(native.native_paths(native_dir)[name]) as z:
        members = set(z.namelist())
    sources = {m[len("sources/"):] for m in members if m.startswith("sources/") and m != "sources/"}
    assert sources == set(native.source_files(name))
    listed = set(ours.buildConfigurations[0].sourceFileSets[0].sourceFiles)
    assert listed == {s for s in sources if s.endswith(".c")}
    assert f"binaries/linux64/{ours.coSimulation.modelIdentifier}.so" in members
    if IN_CI or native.compiler_available("win64"):
        assert f"binaries/win64/{ours.coSimulation.modelIdentifier}.dll" in members


# --- numbers: the design and the commands against the Python core and twin ------------------------------------

DESIGNS = [  # (l, Np, other changes): l in {0, 1, 5, 30}, Np in {0, 10, 100}, cs = 0 among them
    (0, 0, {}),
    (0, 100, {"vehicle.suspension_damping": 0.0, "road.speed": 30.0}),
    (1, 10, {"noise.body_acceleration": 1.0, "noise.preview": 1e-5}),
    (1, 100, {"controller.weights.control_force": 1.76e-3}),
    (5, 0, {"road.iso_class": "E", "road.speed": 35.0}),
    (5, 10, {"vehicle.suspension_damping": 0.0, "controller.weights.body_acceleration": 1000.0}),
    (5, 100, {"vehicle.sprung_mass": 400.0, "vehicle.tire_stiffness": 2e5}),
    (30, 0, {"road.roughness": 1e-5}),
    (30, 10, {"controller.weights.suspension_travel": 0.0, "controller.weights.tire_deflection": 50.0}),
    (30, 100, {"vehicle.suspension_damping": 0.0, "road.speed": 10.0}),
    (0, 10, {"controller.sample_time": 0.005, "noise.suspension_travel": 1e-5}),
    (1, 0, {"vehicle.unsprung_mass": 45.0, "road.speed": 5.0}),
]


def _scenario(l, Np, changes):
    ts = changes.get("controller.sample_time", 0.01)
    return Scenario().replace({"controller.delay": l * ts, "controller.preview": Np * ts, **changes})


def test_performance_index_equals_the_python_design(native_dir):
    """J (performance_index) of the native controller equals lqg.design's to 1e-9 relative over
    12 designs; with (l, Np) in {0, 1, 5, 30} x {0, 10, 100} and cs = 0 among them."""
    path = native.native_paths(native_dir)["controller"]
    for l, Np, changes in DESIGNS:
        scenario = _scenario(l, Np, changes)
        inst = FmuInstance(path, "design")
        try:
            inst.slave.setupExperiment(startTime=0.0)
            inst.slave.enterInitializationMode()
            inst.set(start_values(scenario)["controller"])
            inst.slave.exitInitializationMode()
            J = inst.slave.getReal([inst.vr("performance_index")])[0]
        finally:
            inst.free()
        expected = design(scenario).performance_index
        assert abs(J / expected - 1.0) <= 1e-9, (l, Np, changes, J, expected)


def _native_commands(path, parameters, measurements):
    """The native controller's u(k+1) after each step on the rows of ``measurements``."""
    inst = FmuInstance(path, "twin")
    try:
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.set(parameters)
        inst.slave.exitInitializationMode()
        vrs, out = [inst.vr(n) for n in CHANNELS], [inst.vr("control_command")]
        commands = [inst.slave.getReal(out)[0]]
        for k, row in enumerate(measurements):
            inst.slave.setReal(vrs, [float(x) for x in row])
            inst.slave.doStep(k * 0.01, 0.01)
            commands.append(inst.slave.getReal(out)[0])
        return np.array(commands)
    finally:
        inst.free()


CASES = {"bump": paper_bump(), "random": Scenario(),
         "no look-ahead": Scenario().replace({"controller.lookahead": False, "controller.preview": 0.0})}


@pytest.mark.parametrize("case", list(CASES))
def test_commands_equal_the_pythonfmu_controller(fmu_dir, native_dir, case):
    """On the inputs the pythonfmu controller received in a 10 s co-simulation (the paper's bump,
    a random road, a random road without the look-ahead sensor), the native controller's commands
    equal the twin's to 1e-9 relative."""
    scenario = CASES[case].replace({"simulation.duration": 10.0})
    result = cosimulate(scenario, fmu_dir)
    measurements = np.column_stack([result[n] for n in CHANNELS])
    ours = _native_commands(native.native_paths(native_dir)["controller"], start_values(scenario)["controller"],
                            measurements)
    twin = result["control_command"]
    assert np.std(twin) > 10.0  # N: a moving command
    error = np.max(np.abs(ours[:-1] - twin)) / np.max(np.abs(twin))
    assert error <= 1e-9, error


def test_readings_beyond_the_range_are_the_same_dropouts_as_in_python(native_dir):
    """Readings beyond controller.measurement_range (and NaN, inf) are dropouts in C as in the core
    controller: the same commands to 1e-9 relative, the same count."""
    scenario = Scenario().replace({"controller.measurement_range.suspension_travel": 0.5})
    rng = np.random.default_rng(3)
    measurements = rng.normal(0.0, [0.2, 1.0, 0.05], size=(400, 3))
    measurements[rng.random(400) < 0.05, 0] = 2.0                    # beyond 0.5 m
    measurements[rng.random(400) < 0.05, 1] = -1e300                  # beyond 1e4 m/s^2
    measurements[rng.random(400) < 0.05, 2] = np.inf
    core = PreviewController(design(scenario))
    expected = [core.command]
    for row in measurements:
        core.step(*row)
        expected.append(core.command)
    ours = _native_commands(native.native_paths(native_dir)["controller"], start_values(scenario)["controller"],
                            measurements)
    assert sum(core.dropouts) > 40
    error = np.max(np.abs(ours - expected)) / np.max(np.abs(expected))
    assert error <= 1e-9, error


def test_measured_road_from_resources_equals_the_python_profile(unzipped, host, tmp_path):
    """road.path relative to the FMU's resources, under every resource URI form (file:///p,
    file:/p, file://localhost/p), percent-encoded (a folder with % and a non-ASCII letter): the
    heights equal MeasuredRoad's to 1e-12."""
    source = ROOT / "scenarios" / "profiles" / "sample_profile.csv"
    folder, md = unzipped["road"]
    copy = tmp_path / "percent%_\u00e9" / "road"
    shutil.copytree(folder, copy)
    shutil.copy(source, copy / "resources" / "profile.csv")
    params = {"road.profile": "file", "road.path": "profile.csv", "road.speed": 20.0, "controller.preview": 0.1}
    profile = MeasuredRoad.from_csv(source, 20.0)
    expected = profile.height_at(0.01 * np.arange(200))
    plain = (copy / "resources").as_posix()
    quoted = (copy / "resources").as_uri()[len("file://"):]
    for uri in (f"file://{quoted}", f"file:{quoted}", f"file://localhost{quoted}"):
        lines = plan_text({"road": (copy, md)}, {"road": params}, [("road", "road_height")], names=("road",))
        lines[0] = f"fmu road {copy}/binaries/linux64/{md.coSimulation.modelIdentifier}.so {md.guid} {uri}"
        code, rows, statuses, logs, out = run_host([str(host)], lines + ["run 200 0.01", "free"], tmp_path)
        assert code == 0 and ["exit", "road", "0"] in statuses, out
        assert np.max(np.abs(rows[:, 1] - expected)) <= 1e-12 * np.max(np.abs(expected)), uri
    assert "%" in plain and "%25" in quoted and "%C3%A9" in quoted


# --- a Python-free loop ------------------------------------------------------------------------------------

def test_c_host_runs_the_loop_without_python_20_times(unzipped, host, native_dir, tmp_path):
    """20 runs of 10 s in a C host exit 0 with identical rows and no libpython mapped; stepping
    neither allocates nor logs; the rows equal the project's fmpy master on the same native FMUs
    to 1e-12."""
    scenario = scenario_10s()
    lines = loop_plan(unzipped, scenario, scenario.steps)
    first = None
    for _ in range(20):
        code, rows, statuses, logs, out = run_host([str(host)], lines, tmp_path)
        assert code == 0, out
        assert "maps libpython 0" in out
        assert "run allocations 0 logs 0" in out
        assert ["run", "all", "0"] in statuses, out
        assert rows.shape == (scenario.steps, 1 + len(LOGGED))
        if first is None:
            first = rows
        assert np.array_equal(rows, first)
    paths = native.native_paths(native_dir)
    with Master(paths, 0.01, start_values(scenario)) as master:
        result = master.run(scenario.steps)
    for i, (fmu, name) in enumerate(LOGGED):
        reference = result[name][:scenario.steps]  # the master also records the state at the stop time
        np.testing.assert_allclose(first[:, 1 + i], reference, rtol=0, atol=1e-12 * np.max(np.abs(reference)),
                                   err_msg=name)
    assert np.std(first[:, 1]) > 10.0


@pytest.mark.external
def test_c_host_under_valgrind_is_clean(unzipped, host, tmp_path):
    """A 10 s loop, a bad parameter set and a fresh good instance under valgrind: no invalid read
    or write, nothing definitely lost."""
    need("valgrind")
    scenario = scenario_10s()
    bad = plan_text(unzipped, {"plant": {"vehicle.sprung_mass": -250.0}}, [], names=("plant",)) + ["free"]
    lines = bad + loop_plan(unzipped, scenario, scenario.steps)
    code, rows, statuses, logs, out = run_host(
        ["valgrind", "--error-exitcode=99", "--leak-check=full", "--errors-for-leak-kinds=definite",
         "--show-leak-kinds=definite", str(host)], lines, tmp_path, timeout=600)
    assert code == 0, out[-4000:]
    assert "ERROR SUMMARY: 0 errors" in out
    assert ["exit", "plant", "3"] in statuses and ["run", "all", "0"] in statuses


@pytest.mark.external
def test_win64_under_wine_equals_linux64(unzipped, host, tmp_path):
    """The win64 binaries in the same host built for win64, under wine: exit 0 and rows equal to
    linux64's to 1e-12."""
    need("x86_64-w64-mingw32-gcc", "wine")
    exe = compile_host("x86_64-w64-mingw32-gcc", tmp_path / "host.exe", ("-static",))
    scenario = scenario_10s()
    code, linux, _, _, out = run_host([str(host)], loop_plan(unzipped, scenario, scenario.steps), tmp_path)
    assert code == 0, out
    env = {**os.environ, "WINEDEBUG": "-all"}
    plan = tmp_path / "win_plan.txt"
    plan.write_text("\n".join(loop_plan(unzipped, scenario, scenario.steps, platform="win64",
                                        windows_paths=True)) + "\n")
    proc = subprocess.run(["wine", str(exe), "Z:" + str(plan).replace("/", "\\")], capture_output=True,
                          text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = np.array([[float(x) for x in line.split()[1:]] for line in proc.stdout.splitlines()
                     if line.startswith("row ")])
    assert rows.shape == linux.shape, proc.stdout[-2000:]
    scale = np.max(np.abs(linux), axis=0)
    assert np.all(np.abs(rows - linux) <= 1e-12 * scale)


# --- compliance -------------------------------------------------------------------------------------------

def test_fmpy_validate_and_fmutool_check_find_no_problem(native_dir):
    from fmpy.validation import validate_fmu

    fmutool = shutil.which("fmutool") or str(Path(sys.executable).with_name("fmutool"))
    for name, path in native.native_paths(native_dir).items():
        assert validate_fmu(str(path)) == [], name
        proc = subprocess.run([fmutool, "-input", str(path), "-check"], capture_output=True, text=True, timeout=120)
        out = proc.stdout + proc.stderr
        assert proc.returncode == 0, out
        assert "This FMU seems to be compliant with FMI-2.0." in out and "No semantic error" in out, out
        assert "ERROR" not in out and "WARNING" not in out, out


@pytest.mark.external
def test_fmpy_compiles_sources_into_a_binary_that_runs_the_loop(unzipped, native_dir, tmp_path):
    """fmpy.build.build_platform_binary on the controller's sources/ (CMake, the C99 files of
    <SourceFiles>) gives a binary that runs the 10 s loop under the fmpy master with the prebuilt
    binary's results."""
    need("cmake")
    from fmpy.build import build_platform_binary

    def rebuild(name):
        folder = tmp_path / name
        with zipfile.ZipFile(native.native_paths(native_dir)[name]) as z:
            z.extractall(folder)
        binary = folder / "binaries" / "linux64" / f"{unzipped[name][1].coSimulation.modelIdentifier}.so"
        binary.unlink()
        (tmp_path / f"build_{name}").mkdir()
        build_platform_binary(folder, tmp_path / f"build_{name}")
        assert binary.is_file()
        fmu = tmp_path / f"{name}.fmu"
        shutil.make_archive(str(fmu.with_suffix("")), "zip", folder)
        return fmu.with_suffix(".zip").rename(fmu)

    # The controller (the whole design in C); the plant and road list the same core and framework.
    rebuilt = {**native.native_paths(native_dir), "controller": rebuild("controller")}
    scenario = scenario_10s()
    with Master(rebuilt, 0.01, start_values(scenario)) as master:
        ours = master.run(scenario.steps)
    with Master(native.native_paths(native_dir), 0.01, start_values(scenario)) as master:
        reference = master.run(scenario.steps)
    for name in ("control_command", "body_acceleration", "road_height"):
        scale = np.max(np.abs(reference[name]))
        np.testing.assert_allclose(ours[name], reference[name], rtol=0, atol=1e-12 * scale, err_msg=name)


@pytest.mark.external
def test_libcosim_runs_the_native_loop(native_dir):
    """libcosim (a Jacobi master) on the native FMUs at l = 5 equals our master to 1e-12."""
    pytest.importorskip("libcosimpy.CosimExecution")
    scenario = scenario_10s().replace({"simulation.duration": 2.0})
    params = start_values(scenario)
    params["road"].pop("road.path")
    paths = native.native_paths(native_dir)
    out = run_libcosim(paths, params, scenario.steps)
    with Master(paths, 0.01, params) as master:
        reference = master.run(scenario.steps + 1)
    for signal in LIBCOSIM_SIGNALS:
        steps, values = out[signal]
        assert steps.size >= scenario.steps - 1
        expected = reference[signal][steps]
        scale = np.max(np.abs(reference[signal]))
        np.testing.assert_allclose(values, expected, rtol=0, atol=1e-12 * scale, err_msg=signal)


# --- bad input ------------------------------------------------------------------------------------------

def test_bad_parameters_in_a_c_host(unzipped, host, tmp_path):
    """Each row of the Python FMUs' bad-parameter table: fmi2Error (3) from
    fmi2ExitInitializationMode with the message logged (logging off), then a good instance of the
    same FMU initializes and steps in the same process."""
    lines = []
    for name, values, _ in BAD_PARAMETERS:
        lines += plan_text(unzipped, {name: values}, [], names=(name,)) + ["free"]
        lines += plan_text(unzipped, {}, [], names=(name,)) + ["step %s 0.01" % name, "free"]
    code, _, statuses, logs, out = run_host([str(host)], lines, tmp_path)
    assert code == 0, out
    exits = [s for s in statuses if s[0] == "exit"]
    steps = [s for s in statuses if s[0] == "step"]
    assert [s[2] for s in exits] == ["3", "0"] * len(BAD_PARAMETERS)
    assert all(s[2] == "0" for s in steps) and len(steps) == len(BAD_PARAMETERS)
    errors = [line for line in logs if " 3 logStatusError " in line]
    for (name, values, message), line in zip(BAD_PARAMETERS, errors):
        assert message in line, (name, values, line)


@pytest.mark.parametrize("name, values, message", BAD_PARAMETERS, ids=[f"{n}-{next(iter(v))}" for n, v, _ in BAD_PARAMETERS])
def test_bad_parameters_in_fmpy(native_dir, name, values, message):
    """The same table under fmpy, in process: fmi2Error, the message, then a good instance runs."""
    path = native.native_paths(native_dir)[name]
    inst = FmuInstance(path, "bad", logging_on=False)
    try:
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.set(values)
        with pytest.raises(FMICallException) as info:
            inst.slave.exitInitializationMode()
        assert info.value.status == 3
        assert message in inst.log_text()
    finally:
        inst.free()
    good = initialized(path)
    try:
        good.slave.doStep(0.0, 0.01)
    finally:
        good.free()


def test_recoverable_errors_are_fmi2error_and_the_instance_goes_on(native_dir):
    """A parameter set after initialization, a bad value reference and a step other than
    sample_time each give fmi2Error with a message at logStatusError (debug logging off); the
    instance then steps normally."""
    path = native.native_paths(native_dir)["controller"]
    inst = initialized(path, logging_on=False)
    try:
        calls = [(lambda: inst.slave.setReal([inst.vr("controller.delay")], [0.1]),
                  "parameter controller.delay is fixed: it can be set only before exitInitializationMode"),
                 (lambda: inst.slave.setReal([9999], [1.0]), "valueReference 9999 is not a settable Real"),
                 (lambda: inst.slave.getReal([inst.vr("dropped_measurements")]),
                  f"valueReference {inst.vr('dropped_measurements')} is not a Real"),
                 (lambda: inst.slave.doStep(0.0, 0.02),
                  "communication step must equal sample_time=0.01 s, got 0.02 s")]
        for call, message in calls:
            before = len(inst.messages)
            with pytest.raises(FMICallException) as info:
                call()
            assert info.value.status == 3, message
            assert [(s, c) for s, c, _ in inst.messages[before:]] == [("Error", "logStatusError")]
            assert message in inst.messages[-1][2]
        assert inst.slave.getReal([inst.vr("controller.delay")]) == [0.05]
        inst.slave.setReal([inst.vr(n) for n in CHANNELS], [0.01, 0.5, 0.1])
        inst.slave.doStep(0.0, 0.01)
        assert inst.slave.getReal([inst.vr("control_command")])[0] != 0.0
    finally:
        inst.free()


def test_nan_is_a_dropout_counted_and_warned_once(native_dir):
    path = native.native_paths(native_dir)["controller"]
    inst = initialized(path)
    try:
        vrs = [inst.vr(n) for n in CHANNELS]
        for k in range(6):
            inst.slave.setReal(vrs, [0.01, math.nan if k in (2, 4) else 0.5, math.inf if k == 3 else 0.1])
            inst.slave.doStep(k * 0.01, 0.01)
        assert inst.slave.getInteger([inst.vr("dropped_measurements")]) == [3]
        warnings = [m for s, _, m in inst.messages if s == "Warning"]
        assert len(warnings) == 2 and "measured_body_acceleration is not finite (nan)" in warnings[0]
        assert "preview_measurement is not finite (inf)" in warnings[1]
    finally:
        inst.free()


# --- state and reset -------------------------------------------------------------------------------------

def _steps(inst, k0, count, rng):
    return [random_step(inst, k, rng) for k in range(k0, k0 + count)]


@pytest.mark.parametrize("name", ["controller", "plant", "road"])
def test_state_get_set_serialize_and_reset(native_dir, name):
    """Save at k = 5, run 10 steps; restore, the same 10 steps bit for bit; a serialized state
    restores into a fresh instance the same way; fmi2Reset runs the first steps again."""
    path = native.native_paths(native_dir)[name]
    params = {"controller.delay": 0.03, "controller.preview": 0.05}
    params = {k: v for k, v in params.items() if k in {p[0] for p in native.INTERFACES[name].parameters}}
    inst = initialized(path, params)
    other = initialized(path, {})
    try:
        start = _steps(inst, 0, 5, np.random.default_rng(1))
        state = inst.slave.getFMUstate()
        after = _steps(inst, 5, 10, np.random.default_rng(2))
        inst.slave.setFMUstate(state)
        assert _steps(inst, 5, 10, np.random.default_rng(2)) == after
        blob = inst.slave.serializeFMUstate(state)
        inst.slave.freeFMUstate(state)
        restored = other.slave.deSerializeFMUstate(blob)
        other.slave.setFMUstate(restored)  # parameters too: the model is built again
        other.slave.freeFMUstate(restored)
        assert _steps(other, 5, 10, np.random.default_rng(2)) == after
        inst.slave.reset()
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.set(params)
        inst.slave.exitInitializationMode()
        assert _steps(inst, 0, 5, np.random.default_rng(1)) == start
        assert any(any(x != 0.0 for x in row) for row in after)
    finally:
        inst.free()
        other.free()


# --- fuzz ---------------------------------------------------------------------------------------------

_WILD = (math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0, -1.0, 5e-324)


def test_fuzz_10000_calls_never_crash(native_dir):
    """Random parameter sets (valid, wild and wrong values) and random NaN/inf/1e300 inputs: 10,000
    FMI calls in this process, none crashes it; each status is one of OK, Warning, Discard or
    Error (never Fatal), and each initialized instance shows finite or NaN outputs, never garbage
    types. Seeded."""
    rng = np.random.default_rng(2026)
    paths = native.native_paths(native_dir)
    calls, statuses = 0, set()
    while calls < 10_000:
        name = ("controller", "plant", "road")[rng.integers(3)]
        md_params = [p for p in native_tables.variables(name) if p.causality == "parameter"]
        inst = FmuInstance(paths[name], "fuzz", logging_on=bool(rng.integers(2)))
        try:
            inst.slave.setupExperiment(startTime=0.0)
            inst.slave.enterInitializationMode()
            calls += 2
            for p in rng.choice(md_params, size=rng.integers(0, 4), replace=False):
                value = _fuzz_value(p, rng)
                try:
                    inst.set({p.name: value})
                except FMICallException as exc:
                    statuses.add(exc.status)
                calls += 1
            try:
                inst.slave.exitInitializationMode()
                initialized = True
            except FMICallException as exc:
                statuses.add(exc.status)
                initialized = False
            calls += 1
            inputs = [inst.vr(v.name) for v in inst.md.modelVariables if v.causality == "input"]
            for k in range(int(rng.integers(1, 60)) if initialized else 2):
                if inputs:
                    wild = rng.random(len(inputs)) < 0.3
                    values = np.where(wild, rng.choice(_WILD, len(inputs)), rng.standard_normal(len(inputs)))
                    inst.slave.setReal(inputs, [float(x) for x in values])
                    calls += 1
                step = 0.01 if rng.random() < 0.9 else float(rng.choice([0.02, math.nan, -1.0, 1e300]))
                try:
                    inst.slave.doStep(k * 0.01, step)
                except FMICallException as exc:
                    statuses.add(exc.status)
                calls += 1
                if initialized:
                    outputs(inst)
                    calls += 1
        finally:
            inst.free()
        calls += 1
    assert statuses <= {1, 2, 3} and 3 in statuses


def _fuzz_value(p, rng):
    kind = p.kind
    if kind == "Real":
        choice = rng.random()
        if choice < 0.4:
            return float(rng.choice(_WILD))
        return float(p.start) * float(rng.choice([0.0, 0.5, 1.0, 2.0, 10.0, -1.0]))
    if kind == "Integer":
        return int(rng.choice([-1, 0, 7, 2**31 - 1]))
    if kind == "Boolean":
        return bool(rng.integers(2))
    return str(rng.choice(["", "C", "c", "Q", "bump", "random", "file", "/no/such.csv", "x" * 5000]))


# --- the main job with either family -------------------------------------------------------------------

def test_run_with_either_family_writes_the_same_files(fmu_dir, native_dir, tmp_path):
    """``run --fmus python|native`` on the paper's bump: the same files, CSV columns, rows and
    summary keys; the bump's road columns equal (the sensor noise differs: each family has its own
    seeded generator)."""
    import csv
    import json

    from suspension_preview.commands.cli import main

    for family, folder in (("python", fmu_dir), ("native", native_dir)):
        assert main(["run", "--fmus", family, "--fmu-dir", str(folder), "--out", str(tmp_path / family)]) == 0
    names = sorted(p.name for p in (tmp_path / "python").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "native").iterdir())

    def table(family, name):
        with open(tmp_path / family / name, newline="") as f:
            rows = list(csv.reader(f))
        return rows[0], np.array(rows[1:], dtype=float)
    for name in ("result.csv", "passive.csv"):
        (head_p, p), (head_n, n) = table("python", name), table("native", name)
        assert head_p == head_n and p.shape == n.shape
        for column in ("time", "road_height", "road_rate"):
            i = head_p.index(column)
            np.testing.assert_allclose(n[:, i], p[:, i], rtol=0, atol=1e-12, err_msg=column)

    def keys(tree):
        return {k: keys(v) for k, v in tree.items()} if isinstance(tree, dict) else None
    summaries = [json.loads((tmp_path / f / "summary.json").read_text()) for f in ("python", "native")]
    assert keys(summaries[0]) == keys(summaries[1]) and summaries[1]["complete"]


def _native_plant_log(native_dir, heights, rates):
    """The native plant's logged road-height warnings after stepping on ``heights`` and ``rates``."""
    inst = FmuInstance(native.native_paths(native_dir)["plant"], "road_check")
    try:
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.slave.exitInitializationMode()
        vrs = [inst.vr("road_height"), inst.vr("road_rate")]
        for k, (height, rate) in enumerate(zip(heights, rates)):
            inst.slave.setReal(vrs, [float(height), float(rate)])
            inst.slave.doStep(k * 0.01, 0.01)
        return [m[2] for m in inst.messages if "road_height" in m[2]]
    finally:
        inst.free()


def test_native_plant_checks_road_height_against_road_rate_as_the_twin(native_dir):
    """The inputs of the Python plant's tests: a 5 cm step fed as a height only is reported once, at
    t = 0.1 s; the road's own heights and rates are not; a micrometre more is."""
    logged = _native_plant_log(native_dir, np.where(np.arange(40) >= 10, 0.05, 0.0), np.zeros(40))
    assert len(logged) == 1 and "t=0.1 s" in logged[0] and "moved by 0.05 m" in logged[0], logged
    rng = np.random.default_rng(4)
    rates = rng.standard_normal(300) * 3.0
    heights = 5.0 + np.concatenate([[0.0], np.cumsum(0.01 * rates)])
    assert _native_plant_log(native_dir, heights[:-1], rates[:-1]) == []
    heights[150:] += 1e-6
    assert len(_native_plant_log(native_dir, heights[:-1], rates[:-1])) == 1
