"""The built pythonfmu FMUs: model descriptions, fmpy runs against the core, faults, state, instances."""

import json
import os
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from suspension_preview import design, simulate
from suspension_preview.fmi.build import fmu_paths
from suspension_preview.fmi.instance import FmuInstance
from suspension_preview.fmi.parameters import start_values
from suspension_preview.fmi.system import cosimulate
from suspension_preview.simulation.simulate import SIGNALS

from helpers import BAD_PARAMETERS, BAD_PARAMETERS_HOST, initialized, with_steps


@pytest.mark.parametrize("name", ["controller", "plant", "road"])
def test_validates_and_every_real_has_a_unit(fmu_dir, name):
    path = fmu_paths(fmu_dir)[name]
    assert validate_fmu(str(path)) == []
    root = ET.fromstring(zipfile.ZipFile(path).read("modelDescription.xml"))
    declared = {u.get("name") for u in root.iter("Unit")}
    reals = [(sv.get("name"), sv.find("Real")) for sv in root.iter("ScalarVariable") if sv.find("Real") is not None]
    assert reals and all(r.get("unit") in declared for _, r in reals), [n for n, r in reals if not r.get("unit")]
    assert all(sv.get("description") for sv in root.iter("ScalarVariable"))
    assert float(root.find("DefaultExperiment").get("stepSize")) == 0.01
    assert root.find("CoSimulation").get("canGetAndSetFMUstate") == "true"


def test_declared_dependencies(fmu_dir):
    deps = {}
    for path in fmu_paths(fmu_dir).values():
        md = read_model_description(str(path))
        deps.update({u.variable.name: sorted(v.name for v in u.dependencies) for u in md.outputs})
    assert deps["control_command"] == [] and deps["preview_measurement"] == []
    assert deps["measured_body_acceleration"] == ["control_command"]
    assert deps["measured_suspension_travel"] == []
    assert deps["body_displacement"] == ["road_height"]


def test_connections_by_equal_names(fmu_dir):
    """Every input of one FMU is an output of another with the same name."""
    mds = {n: read_model_description(str(p)) for n, p in fmu_paths(fmu_dir).items()}
    outputs = {v.name for md in mds.values() for v in md.modelVariables if v.causality == "output"}
    inputs = {v.name for md in mds.values() for v in md.modelVariables if v.causality == "input"}
    assert inputs <= outputs


CASES = [(0, 10, None, True), (5, 30, None, True), (30, 10, None, True), (0, 30, 0.3, True),
         (0, 0, None, False), (5, 0, None, False), (0, 0, 0.3, False)]


@pytest.mark.parametrize("l, Np, plant_delay, lookahead", CASES)
def test_fmpy_run_equals_the_core(paper, fmu_dir, l, Np, plant_delay, lookahead):
    """The co-simulation equals the core to 1e-12. Without the look-ahead sensor (set as the FMU
    parameter controller.lookahead) the road FMU still offers its reading and the controller ignores it."""
    sc = with_steps(paper, l, Np).replace({"plant.delay": plant_delay, "simulation.duration": 3.0,
                                           "controller.lookahead": lookahead})
    assert start_values(sc)["controller"]["controller.lookahead"] is lookahead
    result = cosimulate(sc, fmu_dir)
    ref = simulate(design(sc), steps=sc.steps + 1)  # the co-simulation's rows include t = duration
    assert result.complete and result.time[-1] == pytest.approx(3.0, abs=1e-12)
    assert [m for m in result.messages if m[1] == "Warning"] == []  # no dropout, road height as the rate says
    for name in SIGNALS:
        scale = np.abs(ref[name][0]).max()
        np.testing.assert_allclose(result[name], ref[name][0], rtol=0, atol=1e-12 * scale, err_msg=name)


def test_fmpy_bump_and_passive_equal_the_core(paper, fmu_dir):
    sc = paper.replace({"road.profile": "bump", "road.speed": 10.0, "controller.preview": 0.1, "simulation.duration": 3.0})
    for passive in (False, True):
        result = cosimulate(sc, fmu_dir, without_controller=passive)
        ref = simulate(design(sc), steps=sc.steps + 1, without_controller=passive)
        assert [m for m in result.messages if m[1] == "Warning"] == []
        for name in ("body_acceleration", "suspension_travel", "tire_deflection", "road_height"):
            scale = np.abs(ref[name][0]).max()
            np.testing.assert_allclose(result[name], ref[name][0], rtol=0, atol=1e-12 * scale, err_msg=name)


# --- bad parameters: in a subprocess, whose exit code shows that the host survived --------------

def test_bad_parameters_fail_initialization_and_the_host_survives(fmu_dir):
    paths = fmu_paths(fmu_dir)
    cases = [[str(paths[name]), values] for name, values, _ in BAD_PARAMETERS]
    proc = subprocess.run([sys.executable, "-c", BAD_PARAMETERS_HOST, json.dumps(cases)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    results = json.loads(proc.stdout.strip().splitlines()[-1])
    for (name, values, message), (status, later, log) in zip(BAD_PARAMETERS, results):
        assert status == 4, (name, values)  # fmi2Fatal: pythonfmu 0.7 cannot return fmi2Error
        assert later == 2, (name, values)   # a later doStep is refused with fmi2Discard
        assert message in log, (name, values, log)


# --- runtime behaviour through fmpy ----------------------------------------------------------------

def _controller(fmu_dir, name="c", params=None):
    return initialized(fmu_paths(fmu_dir)["controller"], params, name)


def _drive(inst, inputs, first=0):
    """Set (travel, acceleration, preview) inputs, step from sample ``first``, and return the command after
    each step."""
    vrs = [inst.vr(n) for n in ("measured_suspension_travel", "measured_body_acceleration", "preview_measurement")]
    out_vr = [inst.vr("control_command")]
    commands = []
    for k, row in enumerate(inputs, first):
        inst.slave.setReal(vrs, list(row))
        inst.slave.doStep(k * 0.01, 0.01)
        commands.append(inst.slave.getReal(out_vr)[0])
    return np.array(commands)


def _inputs(steps, seed=0):
    return np.random.default_rng(seed).standard_normal((steps, 3)) * [0.01, 1.0, 0.3]


def test_dropout_predicts_only_and_warns_once(fmu_dir):
    inst = _controller(fmu_dir)
    try:
        rows = _inputs(20)
        rows[5, 1] = np.nan
        rows[9, 1] = np.inf
        rows[12, 2] = np.nan
        commands = _drive(inst, rows)
        assert np.all(np.isfinite(commands))
        assert inst.slave.getInteger([inst.vr("dropped_measurements")]) == [3]
        warnings = [m for s, _, m in inst.messages if s == "Warning"]
        assert sum("measured_body_acceleration is not finite" in m for m in warnings) == 1
        assert sum("preview_measurement is not finite" in m for m in warnings) == 1
    finally:
        inst.free()


def test_controller_without_lookahead_ignores_the_preview_input(fmu_dir):
    """With controller.lookahead = false the preview_measurement input is not read: NaN there is
    no dropout, and the commands are those of any other value; a design with the sensor does read it."""
    params = {"controller.lookahead": False, "controller.preview": 0.0}
    rows = _inputs(25)
    silent = rows.copy()
    silent[:, 2] = np.nan
    commands = []
    for name, values in (("a", rows), ("b", silent)):
        inst = _controller(fmu_dir, name, params)
        try:
            commands.append(_drive(inst, values))
            assert inst.slave.getInteger([inst.vr("dropped_measurements")]) == [0]
            assert not [m for s, _, m in inst.messages if s == "Warning"]
        finally:
            inst.free()
    assert np.all(np.isfinite(commands[1])) and commands[0].tolist() == commands[1].tolist()
    inst = _controller(fmu_dir, "with", {"controller.preview": 0.0})
    try:
        assert not np.allclose(_drive(inst, rows), commands[0])
    finally:
        inst.free()


def test_state_save_step_restore_step_is_bit_identical(fmu_dir):
    inst = _controller(fmu_dir)
    try:
        rows = _inputs(40)
        _drive(inst, rows[:20])
        state = inst.slave.getFMUstate()
        first = _drive(inst, rows[20:], 20)
        inst.slave.setFMUstate(state)
        again = _drive(inst, rows[20:], 20)
        blob = inst.slave.serializeFMUstate(state)
        inst.slave.freeFMUstate(state)
        assert first.tolist() == again.tolist()
    finally:
        inst.free()
    fresh = _controller(fmu_dir, "fresh")
    try:
        fresh.slave.setFMUstate(fresh.slave.deSerializeFMUstate(blob))
        assert _drive(fresh, rows[20:], 20).tolist() == first.tolist()
    finally:
        fresh.free()


def test_plant_and_road_state_round_trip(paper, fmu_dir):
    params = start_values(paper)
    for name in ("plant", "road"):
        inst = initialized(fmu_paths(fmu_dir)[name], params[name], name)
        try:
            outs = [inst.vr(v.name) for v in inst.md.modelVariables if v.causality == "output"]

            def run(k0, n):
                values = []
                for k in range(k0, k0 + n):
                    inst.slave.doStep(k * 0.01, 0.01)
                    values.append(inst.slave.getReal(outs))
                return values

            run(0, 10)
            state = inst.slave.getFMUstate()
            first = run(10, 10)
            inst.slave.setFMUstate(state)
            assert run(10, 10) == first
        finally:
            inst.free()


def test_two_instances_are_independent(fmu_dir):
    a = _controller(fmu_dir, "a")
    b = _controller(fmu_dir, "b", {"controller.delay": 0.3})
    try:
        rows = _inputs(30)
        ca, cb = _drive(a, rows), _drive(b, rows)
    finally:
        a.free()
        b.free()
    alone = _controller(fmu_dir, "alone", {"controller.delay": 0.3})
    try:
        assert _drive(alone, rows).tolist() == cb.tolist()
        assert not np.allclose(ca, cb)
    finally:
        alone.free()


def test_reset_returns_to_the_start(fmu_dir):
    inst = _controller(fmu_dir)
    try:
        rows = _inputs(15)
        first = _drive(inst, rows)
        inst.slave.reset()
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.slave.exitInitializationMode()
        assert _drive(inst, rows).tolist() == first.tolist()
    finally:
        inst.free()


def test_wrong_communication_step_is_refused(fmu_dir):
    from fmpy.fmi1 import FMICallException

    inst = _controller(fmu_dir)
    try:
        with pytest.raises(FMICallException, match="status 4"):  # the host's error: pythonfmu 0.7 has no fmi2Error
            inst.slave.doStep(0.0, 0.02)
        assert "communication step must equal sample_time=0.01 s, got 0.02 s" in inst.log_text()
    finally:
        inst.free()


def test_fmu_code_needs_only_numpy_and_scipy(fmu_dir, tmp_path):
    """Import what the FMUs run, from an extracted FMU's resources, with matplotlib and fmpy blocked: the
    bundle under its own name, nothing of an installed copy."""
    resources = tmp_path / "controller"
    zipfile.ZipFile(fmu_paths(fmu_dir)["controller"]).extractall(resources)
    code = textwrap.dedent(f"""
        import sys
        for name in ("matplotlib", "fmpy", "libcosimpy", "control"):
            sys.modules[name] = None  # importing any of them now fails
        sys.path[:0] = [{str(resources / "resources")!r}]
        import suspension_preview_controller
        bundle = suspension_preview_controller.ProjectSlave.__module__.split(".")[0]
        assert bundle.startswith("suspension_preview_controller_"), bundle
        assert sys.modules[bundle].__file__.startswith({str(resources)!r}), sys.modules[bundle].__file__
        assert "suspension_preview" not in sys.modules  # the FMU runs its own bundle, never the host's copy
        slave = suspension_preview_controller.SuspensionPreviewController(instance_name="x")
        slave.enter_initialization_mode()
        slave.exit_initialization_mode()
        print(slave.controller.design.system.dimension)
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          cwd=str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "40"


@pytest.mark.parametrize("kind, other", [("plant", {"noise.seed": 7, "plant.delay": 0.1}), ("road", {"road.seed": 9})])
def test_plant_and_road_instances_are_independent(paper, fmu_dir, kind, other):
    """Two instances stepped in turn give what each gives alone."""
    params = start_values(paper)[kind]

    def outputs(inst, k):
        inst.slave.doStep(k * 0.01, 0.01)
        return inst.slave.getReal([inst.vr(v.name) for v in inst.md.modelVariables
                                   if v.causality == "output" and v.type == "Real"])

    a = initialized(fmu_paths(fmu_dir)[kind], params, "a")
    b = initialized(fmu_paths(fmu_dir)[kind], {**params, **other}, "b")
    try:
        together = [(outputs(a, k), outputs(b, k)) for k in range(20)]
    finally:
        a.free()
        b.free()
    for which, values in ((0, params), (1, {**params, **other})):
        alone = initialized(fmu_paths(fmu_dir)[kind], values, "alone")
        try:
            assert [outputs(alone, k) for k in range(20)] == [pair[which] for pair in together]
        finally:
            alone.free()
    assert together[5][0] != together[5][1]


# --- unpacking: one folder per FMU file and process --------------------------------------------------


def test_instances_of_one_file_share_its_folder_until_the_file_changes(fmu_dir, tmp_path):
    """Instances of one FMU file share one unpacked folder. Once the file has changed, a new instance gets
    a folder of its own, and the old folder goes when the last instance using it is freed."""
    path = tmp_path / "road.fmu"
    shutil.copy(fmu_paths(fmu_dir)["road"], path)
    a, b = FmuInstance(path, "a"), FmuInstance(path, "b")
    try:
        first = Path(a.unzip_dir)
        assert Path(b.unzip_dir) == first and (first / "modelDescription.xml").is_file()
        a.free()
        assert first.is_dir()  # b still uses it
        shutil.copy(fmu_paths(fmu_dir)["road"], path)  # the file written anew: another mtime
        st = os.stat(path)
        os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
        c = FmuInstance(path, "c")
        try:
            second = Path(c.unzip_dir)
            assert second != first and second.is_dir() and first.is_dir()
            b.free()
            assert not first.exists() and second.is_dir()
        finally:
            c.free()
        assert second.is_dir()  # kept for the next instance of the file, until the process exits
    finally:
        a.free()
        b.free()


#: An instance in this process, then one in a forked child: each process unpacks into a folder of its own
#: and removes only its own at exit.
FORK_SCRIPT = """
import os, sys
from suspension_preview.fmi.instance import FmuInstance
inst = FmuInstance(sys.argv[1], "parent")
inst.free()
read, write = os.pipe()
pid = os.fork()
if pid == 0:
    child = FmuInstance(sys.argv[1], "child")
    child.free()
    os.write(write, str(child.unzip_dir).encode())
    sys.exit(0)  # a normal exit: the atexit handlers run
os.close(write)
child_dir = os.read(read, 4096).decode()
status = os.waitpid(pid, 0)[1]
print(inst.unzip_dir, child_dir, os.path.isdir(inst.unzip_dir), os.path.isdir(child_dir), status)
"""


def test_each_process_removes_the_folders_it_unpacked_at_exit(native_dir):
    from suspension_preview.fmi.native import native_paths

    done = subprocess.run([sys.executable, "-c", FORK_SCRIPT, str(native_paths(native_dir)["road"])],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    parent_dir, child_dir, parent_kept, child_kept, child_status = done.stdout.split()
    assert child_status == "0" and parent_dir != child_dir
    assert (parent_kept, child_kept) == ("True", "False")  # the child removed its own folder only
    assert not Path(parent_dir).exists()  # and the parent its own at its exit
