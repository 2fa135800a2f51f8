"""The master's compiled step loop (fmi/stepper.c) against its Python loop: the same rows to the byte on
every shipped scenario in both families, the same partial rows, message and exit status when an FMU fails
part-way through a block, Ctrl-C acted on at the end of the block under way, and the fallback to the
Python loop where the C loop cannot be compiled."""

import json
import os
import signal
from ctypes import CFUNCTYPE, POINTER, c_double, c_int, c_size_t, c_uint, c_void_p
from pathlib import Path

import pytest

from suspension_preview import load_scenario
from suspension_preview.commands.cli import main
from suspension_preview.common import clib
from suspension_preview.core.scenario import paper_bump
from suspension_preview.fmi import master as master_module, plan, stepper
from suspension_preview.fmi.build import fmu_paths
from suspension_preview.fmi.master import CosimError, Master
from suspension_preview.fmi.native import native_paths
from suspension_preview.fmi.parameters import start_values
from suspension_preview.fmi.system import cosimulate
from suspension_preview.reports.recorder import RunRecorder

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
#: Long enough to cross a recorder chunk (4096 rows) and to end inside a block of the compiled loop (steps).
LONGEST = 4500
#: The same for a scenario sampled faster than 5 ms (the 1 kHz bench: n = 555), a block and a half.
FAST_LONGEST = 400


@pytest.fixture
def family_dirs(fmu_dir, native_dir):
    return {"python": fmu_dir, "native": native_dir}


def paths_of(family, folder):
    return fmu_paths(folder) if family == "python" else native_paths(folder)


def counted_blocks(monkeypatch):
    """Count the calls into the C loop (a run that fell back to Python makes none)."""
    real, calls = stepper.CompiledLoop.run, []

    def run(self, *args, **kwargs):
        calls.append(args[:2])
        return real(self, *args, **kwargs)

    monkeypatch.setattr(stepper.CompiledLoop, "run", run)
    return calls


def csv_of(scenario, folder, family, out, passive, how, monkeypatch):
    """result.csv of one co-simulation of ``scenario`` stepped ``how``, as the run command streams it."""
    monkeypatch.setattr(master_module, "STEPPER", how)
    recorder = RunRecorder(out, scenario, scenario.steps + 1)
    try:
        cosimulate(scenario, folder, without_controller=passive, family=family, sink=recorder)
    finally:
        recorder.close()
    return out.read_bytes()


@pytest.mark.parametrize("family", ["python", "native"])
@pytest.mark.parametrize("name", sorted(p.stem for p in SCENARIOS.glob("*.toml")))
def test_every_shipped_scenario_gives_the_same_csv_bytes_compiled_and_in_python(name, family, family_dirs,
                                                                                   tmp_path, monkeypatch):
    scenario = load_scenario(SCENARIOS / f"{name}.toml")
    longest = LONGEST if scenario.controller.sample_time >= 0.005 else FAST_LONGEST
    if scenario.steps > longest:
        scenario = scenario.replace({"simulation.duration": longest * scenario.controller.sample_time})
    blocks = counted_blocks(monkeypatch)
    for passive in (False, True):
        python = csv_of(scenario, family_dirs[family], family, tmp_path / "python.csv", passive, "python",
                        monkeypatch)
        assert not blocks
        compiled = csv_of(scenario, family_dirs[family], family, tmp_path / "compiled.csv", passive, "compiled",
                          monkeypatch)
        assert len(blocks) == -(-scenario.steps // stepper.BLOCK)
        blocks.clear()
        assert python.count(b"\n") == scenario.steps + 2  # the header, t_0 .. t_N
        assert compiled == python, (name, family, passive)


# --- an FMU failing part-way -------------------------------------------------------------------------------

_DO_STEP = CFUNCTYPE(c_int, c_void_p, c_double, c_double, c_int)
_GET_REAL = CFUNCTYPE(c_int, c_void_p, POINTER(c_uint), c_size_t, POINTER(c_double))
_ARGUMENTS = {"fmi2DoStep": (_DO_STEP, (c_void_p, c_double, c_double, c_int)),
              "fmi2GetReal": (_GET_REAL, (c_void_p, POINTER(c_uint), c_size_t, POINTER(c_double)))}


def failing(monkeypatch, instance, function, call, status=3, then=None):
    """Make ``instance``'s FMI ``function`` (fmi2DoStep or fmi2GetReal) return ``status`` at its ``call``-th
    call (1 = the first) instead of calling the FMU, as the master looks its functions up; ``then``: called
    there instead of failing (return None to call the FMU). Both loops call the same function objects."""
    real = plan.fmi_function
    kept = []

    def function_of(slave, name):
        found = real(slave, name)
        if name != function or slave.instanceName != instance:
            return found
        prototype, argtypes = _ARGUMENTS[name]
        fmu = slave.dll[name]  # its own object: typed here for the calls from the wrapper
        fmu.argtypes, fmu.restype = argtypes, c_int
        count = [0]

        def wrapper(*args):
            count[0] += 1
            if count[0] == call:
                if then is None:
                    return status
                then()
            return fmu(*args)

        kept.append(prototype(wrapper))
        return kept[-1]

    monkeypatch.setattr(plan, "fmi_function", function_of)


def outcome(paths, parameters, steps, how):
    """(rows by name, message, instance, phase, time) of a run that fails, stepped ``how``."""
    with Master(paths, 0.01, parameters, stepper=how) as m:
        with pytest.raises(CosimError) as caught:
            m.run(steps)
    exc = caught.value
    assert exc.interrupted is False
    return exc.result.values, str(exc), exc.instance, exc.phase, exc.time


@pytest.mark.parametrize("family", ["python", "native"])
@pytest.mark.parametrize("function, instance, call, status, where, rows", [
    ("fmi2DoStep", "plant", 300, 3, ("plant", "doStep", 2.99), 300),   # step 299, in the second block: its row kept
    ("fmi2DoStep", "controller", 1, 2, ("controller", "doStep", 0.0), 1),  # the first step: Discard
    ("fmi2GetReal", "controller", 401, 3, (None, "exchange", 4.0), 400),  # step 400's exchange (call 1: the
])                                                                         # initial one): no row of its own
def test_a_failure_inside_a_block_keeps_the_python_loops_rows_message_and_place(family, function, instance, call,
                                                                               status, where, rows, family_dirs,
                                                                               monkeypatch):
    scenario = paper_bump()
    paths = paths_of(family, family_dirs[family])
    failing(monkeypatch, instance, function, call, status)
    blocks = counted_blocks(monkeypatch)
    python = outcome(paths, start_values(scenario), scenario.steps, "python")
    failing(monkeypatch, instance, function, call, status)  # a fresh count
    compiled = outcome(paths, start_values(scenario), scenario.steps, "compiled")
    assert blocks and len(blocks) <= 2
    values, message, *place = compiled
    assert place[:2] == list(where[:2]) and place[2] == pytest.approx(where[2], abs=1e-12)
    assert f"failed with status {status}" in message
    assert message == python[1] and place == list(python[2:])
    assert set(values) == set(python[0])
    for name in values:
        assert len(values[name]) == rows and values[name].tobytes() == python[0][name].tobytes(), name


def _short_profile(tmp_path):
    (tmp_path / "short.csv").write_text("distance,height\n0,0\n20,0.02\n40,0\n")  # 40 m: 2 s at 20 m/s
    path = tmp_path / "short.toml"
    path.write_text("[road]\nprofile = \"file\"\npath = \"short.csv\"\n[simulation]\nduration = 5.0\n")
    return path


@pytest.mark.parametrize("family", ["python", "native"])
def test_a_profile_that_ends_mid_block_exits_1_with_the_same_files(family, family_dirs, tmp_path, monkeypatch,
                                                                   capsys):
    """The road's own failure at 170 rows, inside the first block: the same exit status, partial
    result.csv and reason, from either loop."""
    scenario = _short_profile(tmp_path)
    outs = {}
    for how in ("python", "compiled"):
        monkeypatch.setattr(master_module, "STEPPER", how)
        outs[how] = out = tmp_path / how
        args = ["run", str(scenario), "--out", str(out), "--fmu-dir", str(family_dirs[family]), "--fmus", family]
        assert main(args) == 1
        capsys.readouterr()
    summaries = {how: json.loads((out / "summary.json").read_text()) for how, out in outs.items()}
    assert summaries["compiled"]["complete"] is False and "ends at 40.0 m" in summaries["compiled"]["reason"]
    assert summaries["compiled"]["reason"] == summaries["python"]["reason"]
    assert summaries["compiled"]["controlled"]["samples"] == 170
    for csv in ("result.csv", "passive.csv"):
        assert (outs["compiled"] / csv).read_bytes() == (outs["python"] / csv).read_bytes(), csv


# --- interrupts --------------------------------------------------------------------------------------------

def test_a_signal_inside_an_fmu_call_stops_the_run_at_the_end_of_that_block(native_dir, monkeypatch):
    """SIGTERM from inside the plant's doStep of step 300 (FMU code under way, inside the second block): the
    block runs to its end (step 511), the run stops there with its 512 rows, the same as the Python loop's."""
    scenario = paper_bump().replace({"simulation.duration": 10.0})
    paths = native_paths(native_dir)
    with Master(paths, 0.01, start_values(scenario), stepper="python") as m:
        full = m.run(scenario.steps)
    failing(monkeypatch, "plant", "fmi2DoStep", 301, then=lambda: os.kill(os.getpid(), signal.SIGTERM))
    blocks = counted_blocks(monkeypatch)
    with pytest.raises(CosimError) as caught:
        cosimulate(scenario, loop=_loop(paths, scenario))
    exc = caught.value
    assert exc.interrupted is True and exc.signum == signal.SIGTERM
    assert [first for first, _ in blocks] == [0, 256]
    assert (exc.instance, exc.phase) == ("plant", "doStep") and exc.time == pytest.approx(5.11, abs=1e-12)
    assert str(exc).startswith("interrupted by SIGTERM (after plant: doStep at t=5.11")
    assert exc.result.rows == 2 * stepper.BLOCK
    for name, values in exc.result.values.items():
        assert values.tobytes() == full.values[name][:2 * stepper.BLOCK].tobytes(), name


def _loop(paths, scenario):
    from suspension_preview.fmi.system import Loop

    return Loop(paths, start_values(scenario), None)


def test_ctrl_c_in_a_run_command_exits_130_with_the_blocks_done(native_dir, tmp_path, monkeypatch):
    """SIGINT as the third block of the controlled run starts: that block is still run (the signal is acted on
    between blocks), 768 rows are written and sealed, marked incomplete, and the passive run is not started."""
    from suspension_preview.reports.result_set import check

    real = stepper.CompiledLoop.run
    blocks = []

    def run(self, first, *args, **kwargs):
        blocks.append(first)
        if len(blocks) == 3:
            os.kill(os.getpid(), signal.SIGINT)
        return real(self, first, *args, **kwargs)

    monkeypatch.setattr(stepper.CompiledLoop, "run", run)
    (tmp_path / "ten.toml").write_text("[simulation]\nduration = 10.0\n")
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "ten.toml"), "--out", str(out), "--fmu-dir", str(native_dir),
                 "--fmus", "native"]) == 130
    assert blocks == [0, 256, 512]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and "interrupted by the user" in summary["reason"]
    assert summary["controlled"]["samples"] == 3 * stepper.BLOCK
    assert (out / "result.csv").read_text().count("\n") == 3 * stepper.BLOCK + 1
    assert "passive" not in summary and check(out) == []


def test_a_paced_compiled_run_steps_one_block_per_slot_and_stops_on_ctrl_c_after_that_step(native_dir,
                                                                                           monkeypatch):
    """Paced: one step per call into C, its latencies marked in C on the pacer's clock; SIGINT as step 30
    starts stops the run after it, with 31 rows and 31 steps' figures, as the Python loop does."""
    real = stepper.CompiledLoop.run
    blocks = []

    def run(self, first, count, *args, **kwargs):
        blocks.append((first, count))
        if first == 30:
            os.kill(os.getpid(), signal.SIGINT)
        return real(self, first, count, *args, **kwargs)

    monkeypatch.setattr(stepper.CompiledLoop, "run", run)
    scenario = paper_bump()
    with Master(native_paths(native_dir), 0.01, start_values(scenario)) as m:
        with pytest.raises(CosimError) as caught:
            m.run(scenario.steps, real_time=4.0)
    exc = caught.value
    assert blocks == [(k, 1) for k in range(31)]
    assert exc.interrupted and exc.result.rows == 31
    rt = exc.result.real_time
    assert rt["steps"] == 31
    for name in ("road", "controller", "plant", "exchange", "macro_step"):
        figures = rt["latency"][name]
        assert 0 < figures["p50"] <= figures["max"] <= rt["latency"]["macro_step"]["max"], (name, figures)


# --- the build -------------------------------------------------------------------------------------------

def test_without_a_compiler_the_master_says_so_once_and_steps_in_python(native_dir, tmp_path, monkeypatch,
                                                                       capsys):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(clib, "COMPILER", "no-such-compiler")
    monkeypatch.setattr(clib, "_LOADED", {})
    blocks = counted_blocks(monkeypatch)
    scenario = paper_bump()
    runs = []
    for _ in range(2):
        with Master(native_paths(native_dir), 0.01, start_values(scenario)) as m:
            runs.append(m.run(scenario.steps))
    assert not blocks and runs[0].complete and runs[0].rows == scenario.steps + 1
    assert capsys.readouterr().err == ("suspension-preview: the compiled step loop is unavailable (no-such-compiler "
                                       "is not on PATH); the master steps in Python\n")
    assert not (tmp_path / "cache" / "suspension-preview" / "stepper").exists()


class _Bar:
    def update(self, n):
        pass


def test_the_loop_is_compiled_once_into_the_cache_with_a_progress_line(native_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(clib, "_LOADED", {})
    scenario = paper_bump().replace({"simulation.duration": 0.5})
    with Master(native_paths(native_dir), 0.01, start_values(scenario)) as m:
        m.run(scenario.steps, progress=_Bar())  # a bar of the caller's: progress on
    err = capsys.readouterr().err
    folder = tmp_path / "cache" / "suspension-preview" / "stepper"
    assert err.startswith(f"building the compiled step loop into {folder} (about 1 s)\nbuilt the compiled step loop in ")
    assert [p.name for p in folder.iterdir()] == [stepper.library_path().name]
    monkeypatch.setattr(clib, "_LOADED", {})  # a new process: loads the cached file, compiles nothing
    monkeypatch.setattr(clib, "_compile", lambda path, *rest: pytest.fail(f"compiled {path} again"))
    with Master(native_paths(native_dir), 0.01, start_values(scenario)) as m:
        assert m.run(scenario.steps).complete
    assert capsys.readouterr().err == ""


def test_a_damaged_cached_loop_is_compiled_again(native_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(clib, "_LOADED", {})
    path = stepper.library_path()
    path.parent.mkdir(parents=True)
    path.write_bytes(b"\x7fELF truncated")
    blocks = counted_blocks(monkeypatch)
    scenario = paper_bump().replace({"simulation.duration": 0.5})
    with Master(native_paths(native_dir), 0.01, start_values(scenario)) as m:
        assert m.run(scenario.steps).complete
    assert blocks == [(0, scenario.steps)] and capsys.readouterr().err == ""
    assert path.read_bytes()[:4] == b"\x7fELF" and path.stat().st_size > 1000


def test_a_failed_compilation_says_why_in_one_line_and_steps_in_python(native_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(clib, "_LOADED", {})
    broken = tmp_path / "stepper.c"
    broken.write_text("int sp_run(void) { return }\n")
    monkeypatch.setattr(stepper, "SOURCE", broken)
    blocks = counted_blocks(monkeypatch)
    scenario = paper_bump().replace({"simulation.duration": 0.5})
    with Master(native_paths(native_dir), 0.01, start_values(scenario)) as m:
        assert m.run(scenario.steps, progress=_Bar()).complete
    err = capsys.readouterr().err.splitlines()
    assert not blocks and len(err) == 2 and err[0].startswith("building the compiled step loop into ")
    assert err[1].startswith("suspension-preview: the compiled step loop is unavailable (gcc failed on stepper.c: ")
    assert err[1].endswith("); the master steps in Python")
    assert list((tmp_path / "cache" / "suspension-preview" / "stepper").iterdir()) == []  # no partial file left


def test_the_stepper_is_checked():
    with pytest.raises(ValueError, match="stepper must be one of compiled, python, got 'c'"):
        Master({}, 0.01, stepper="c")
