"""Measured road profiles (road.path): the one grammar and the limits of road_profile.py's module docstring,
read alike by the Python reader and the native road FMU (built and run with fmpy); files that are
not profiles refused at fmi2ExitInitializationMode and by the CLI, quickly, with one line quoting at
most a field's first characters; a path relative to the scenario file, from any working directory.

The subprocess timeouts are hang detectors (a FIFO or /dev/zero used to hang forever), not
performance assertions.
"""

import json
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from suspension_preview.common.errors import ParameterError
from suspension_preview.core.road import MeasuredRoad, RoadWithLookahead
from suspension_preview.core.road_profile import MAX_PROFILE_BYTES, MAX_PROFILE_ROWS
from suspension_preview.core.scenario import Scenario
from suspension_preview.fmi import native
from suspension_preview.fmi.build import fmu_paths
from suspension_preview.fmi.instance import FmuInstance
from suspension_preview.fmi.parameters import start_values
from suspension_preview.fmi.ssp import write_loop

ROOT = Path(__file__).resolve().parents[1]
CLI = str(Path(sys.executable).with_name("suspension-preview"))
SPEED, TS, PREVIEW, ETA, SEED = 20.0, 0.01, 0.3, 5.06e-4, 2
TAIL = b"\n50,0\n100,0\n"  # enough road for the look-ahead

#: (id, file bytes, the refusal's end or None if the file is a profile). The same table feeds both readers.
TRICKY = [
    ("plain", b"0,0.01" + TAIL, None),
    ("header", b"distance_m,height_m\n0,0.01" + TAIL, None),
    ("text-header", b"Road profile of 2026\n0,0.01" + TAIL, None),
    ("two-headers", b"distance,height\nd,h\n0,0" + TAIL, "row 2 must be two numbers (distance, height), "
                                                          "field 1 is not a decimal number: 'd'"),
    ("hex", b"0,0\n1,0x1p-3" + TAIL, "field 2 is not a decimal number: '0x1p-3'"),
    ("inf", b"0,0\n1,inf" + TAIL, "field 2 is not a decimal number: 'inf'"),
    ("minus-infinity", b"0,0\n1,-Infinity" + TAIL, "field 2 is not a decimal number: '-Infinity'"),
    ("nan", b"0,0\nnan,0" + TAIL, "field 1 is not a decimal number: 'nan'"),
    ("underscore", b"0,0\n1_0,0" + TAIL, "row 2 must be two numbers (distance, height), field 1 is not a "
                                         "decimal number: '1_0'"),
    ("bare-exponent", b"0,0\n1,1e" + TAIL, "field 2 is not a decimal number: '1e'"),
    ("exponent-sign-only", b"0,0\n1,1e+" + TAIL, "field 2 is not a decimal number: '1e+'"),
    ("point", b"0,0\n1,." + TAIL, "field 2 is not a decimal number: '.'"),
    ("sign", b"0,0\n1,-" + TAIL, "field 2 is not a decimal number: '-'"),
    ("two-signs", b"0,0\n1,--1" + TAIL, "field 2 is not a decimal number: '--1'"),
    ("fraction-exponent", b"0,0\n1,1e0.5" + TAIL, "field 2 is not a decimal number: '1e0.5'"),
    ("empty-field", b"0,0\n1," + TAIL, "field 2 is not a decimal number: ''"),
    ("inner-blank", b"0,0\n1,1 2" + TAIL, "field 2 is not a decimal number: '1 2'"),
    ("quoted", b'0,0\n"1",0' + TAIL, "field 1 is not a decimal number: '\"1\"'"),
    ("vertical-tab", b"0,0\n1,1\x0b" + TAIL, "field 2 is not a decimal number: '1\\x0b'"),
    ("arabic-digit", "0,0\n1,\u0661".encode() + TAIL, "field 2 is not a decimal number: '\\xd9\\xa1'"),
    ("nul", b"0,0\n1,\x00" + TAIL, "field 2 is not a decimal number: '\\x00'"),
    ("quote-and-backslash", b"0,0\n'\\,0" + TAIL, "field 1 is not a decimal number: '\\'\\\\'"),
    ("plus-point-five", b"0,+.5" + TAIL, None),
    ("blanks", b" 0 ,\t 2.5e-1 \t" + TAIL, None),
    ("point-exponent", b"0,1.E-1" + TAIL, None),
    ("leading-zeros", b"000,0001e-3" + TAIL, None),
    ("underflow", b"0,1e-999" + TAIL, None),
    ("subnormal", b"0,4.9e-324" + TAIL, None),
    ("overflow", b"0,0\n1,1e999" + TAIL, "row 2 must be two numbers (distance, height), field 2 is beyond the "
                                         "range of a double: '1e999'"),
    ("overflow-first-row", b"-1e999,0" + TAIL, "row 1 must be two numbers (distance, height), field 1 is beyond "
                                              "the range of a double: '-1e999'"),
    ("long-number", b"0,0." + b"1" * 100_000 + TAIL, None),
    ("long-bad-field", b"0,0\n1," + b"9" * 100 + b"x" + TAIL,
     "field 2 is not a decimal number: '99999999999999999999'..."),
    ("long-text-row", b"0,0\n" + b"secret" * 50 + TAIL, "row 2 must be two numbers (distance, height), got 1 field"),
    ("three-fields", b"0,0\n1,2,3" + TAIL, "row 2 must be two numbers (distance, height), got 3 fields"),
    ("one-field", b"0,0\n1" + TAIL, "row 2 must be two numbers (distance, height), got 1 field"),
    ("crlf", b"d,h\r\n0,0.01\r\n50,0\r\n100,0\r\n", None),
    ("cr-inside", b"0,0\n1,1\r\r" + TAIL, "field 2 is not a decimal number: '1\\x0d'"),
    ("bom", b"\xef\xbb\xbfdistance,height\n0,0.01" + TAIL, None),
    ("bom-data", b"\xef\xbb\xbf0,0.01" + TAIL, None),
    ("empty-blank-comment", b"\n# comment, with, commas\n  \n\t\n  # indented\n0,0.01\n\n" + TAIL, None),
    ("no-final-newline", b"0,0.01\n50,0\n100,0", None),
    ("one-row", b"0,0\n", "must have at least 2 rows of distance, height; got 1"),
    ("empty", b"", "must have at least 2 rows of distance, height; got 0"),
    ("height-bound", b"0,0\n1,11" + TAIL, "heights must lie within +-10 m, data row 2 has 11.0 m"),
    ("distance-bound", b"0,0\n2e9,0\n", "distances must lie within +-1e+09 m, data row 2 has 2000000000.0 m"),
    ("decreasing", b"0,0\n2,0\n1,0" + TAIL, "distance must increase strictly, row 3 has 1.0 after 2.0"),
]


@pytest.fixture(scope="module")
def folder():
    """A short folder for the files (messages name the path whole)."""
    with tempfile.TemporaryDirectory(prefix="prof") as d:
        yield Path(d)


def python_reader(path):
    """('ok', road heights at k = 0..3) or ('refused', message) from road.py."""
    try:
        road = RoadWithLookahead(MeasuredRoad.from_csv(path, SPEED), TS, PREVIEW, ETA, SEED)
    except ParameterError as exc:
        return "refused", str(exc)
    heights = []
    for _ in range(4):
        heights.append(road.outputs()["road_height"])
        road.step()
    return "ok", heights


def native_reader(fmu, path):
    """('ok', heights at k = 0..3) or ('refused', log) from the native road FMU, refused at exit."""
    inst = FmuInstance(fmu, "p", logging_on=False)
    try:
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.set({"road.profile": "file", "road.path": str(path), "road.speed": SPEED,
                  "controller.preview": PREVIEW, "noise.preview": ETA, "noise.seed": SEED})
        try:
            inst.slave.exitInitializationMode()
        except FMICallException as exc:
            assert exc.status == 3
            return "refused", inst.log_text()
        vr = inst.vr("road_height")
        heights = []
        for k in range(4):
            heights.append(inst.slave.getReal([vr])[0])
            inst.slave.doStep(k * TS, TS)
        return "ok", heights
    finally:
        inst.free()


@pytest.mark.parametrize("name, content, refusal", TRICKY, ids=[t[0] for t in TRICKY])
def test_both_readers_accept_and_refuse_the_same_fields(native_dir, folder, name, content, refusal):
    """Each row of the table: both readers accept it with the same heights (to 1e-12) or refuse it with
    the same message, naming the row, at fmi2ExitInitializationMode for the FMU."""
    path = folder / f"{name}.csv"
    path.write_bytes(content)
    ours, value = python_reader(path)
    theirs, log = native_reader(native.native_paths(native_dir)["road"], path)
    if refusal is None:
        assert ours == "ok", value
        assert theirs == "ok", log
        np.testing.assert_allclose(log, value, rtol=1e-12, atol=1e-15)
    else:
        assert ours == "refused" and value.endswith(refusal), value
        assert theirs == "refused" and f": {value}" in log, (value, log)
        assert len(value) < 200


def test_both_readers_agree_on_random_fields(native_dir, folder):
    """300 seeded random fields over the characters of numbers, blanks and a few others: the two
    readers accept the same ones, with the same messages."""
    rng = np.random.default_rng(8608)
    alphabet = list("0123456789+-.eE \t_xi")
    fmu = native.native_paths(native_dir)["road"]
    accepted = 0
    for i in range(300):
        field = "".join(rng.choice(alphabet, size=rng.integers(0, 8))).encode()
        path = folder / f"random{i}.csv"
        path.write_bytes(b"0,0\n0.5," + field + TAIL)
        ours, value = python_reader(path)
        theirs, log = native_reader(fmu, path)
        assert ours == theirs, (field, value, log)
        if ours == "ok":
            accepted += 1
            np.testing.assert_allclose(log, value, rtol=1e-12, atol=1e-15)
        else:
            assert f": {value}" in log, (field, value, log)
    assert 10 < accepted < 290  # both outcomes were exercised


# --- files that are not profiles, at the FMU and in the CLI -----------------------------------------------------

PASSWD = (b"root:x:0:0:root:/root:/bin/bash\n"
          b"daemon:x:1:1:daemon:/usr/sbin:/usr/sbin/nologin\n"
          b"alice:x:1000:1000:Alice Secret,Room 101:/home/alice:/bin/bash\n")


def _bad_files(folder):
    """Name -> (path, what the refusal says). Made once per folder."""
    fifo = folder / "fifo.csv"
    if not fifo.exists():
        os.mkfifo(fifo)
        (folder / "huge.csv").write_bytes(b"0,0\n1," + b"1" * MAX_PROFILE_BYTES + b"\n")
        (folder / "big-field.csv").write_bytes(b"0,0\n1," + b"1" * (MAX_PROFILE_BYTES // 2) + b"\n")
        (folder / "rows.csv").write_bytes(b"0,0\n" * (MAX_PROFILE_ROWS + 1))
        (folder / "passwd").write_bytes(PASSWD)
        (folder / "passwd-one-comma").write_bytes(PASSWD.replace(b"nologin\n", b"nologin,7\n"))
        (folder / "a-folder").mkdir()
    return {
        "dev-zero": ("/dev/zero", "road.path must name a regular file, got '/dev/zero', a character device"),
        "fifo": (str(fifo), f"road.path must name a regular file, got '{fifo}', a FIFO"),
        "directory": (str(folder / "a-folder"), f"road.path must name a regular file, got "
                                                f"'{folder / 'a-folder'}', a directory"),
        "huge-field": (str(folder / "huge.csv"), f"road profile {folder / 'huge.csv'} is larger than "
                                                 f"{MAX_PROFILE_BYTES} bytes (16 MiB), the limit"),
        "big-field": (str(folder / "big-field.csv"), "row 2 must be two numbers (distance, height), field 2 is "
                                                     "beyond the range of a double: '11111111111111111111'..."),
        "too-many-rows": (str(folder / "rows.csv"), f"road profile {folder / 'rows.csv'} has more than "
                                                    f"{MAX_PROFILE_ROWS} rows, the limit"),
        "passwd": (str(folder / "passwd"), "row 2 must be two numbers (distance, height), got 1 field"),
        "passwd-one-comma": (str(folder / "passwd-one-comma"), "row 2 must be two numbers (distance, height), "
                                                               "field 1 is not a decimal number: "
                                                               "'daemon:x:1:1:daemon:'..."),
    }


def _leaks(text):
    """The lines (and long pieces) of PASSWD that appear in ``text``."""
    pieces = [line for line in PASSWD.decode().splitlines()]
    pieces += ["/usr/sbin/nologin", "Alice Secret", "/home/alice", "/bin/bash"]
    return [p for p in pieces if p in text]


_FMU_HOST = textwrap.dedent("""
    import json, sys
    from fmpy.fmi1 import FMICallException
    from suspension_preview.fmi.instance import FmuInstance
    fmu, paths = sys.argv[1], json.loads(sys.argv[2])
    out = []
    for path in paths:
        inst = FmuInstance(fmu, "bad")
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.set({"road.profile": "file", "road.path": path})
        try:
            inst.slave.exitInitializationMode()
            status = "OK"
        except FMICallException as exc:
            status = exc.status
        out.append([status, inst.log_text()])
        inst.free()
    print(json.dumps(out))
""")


@pytest.mark.parametrize("family", ["python", "native"])
def test_files_that_are_not_profiles_are_refused_at_exit_initialization(fmu_dir, native_dir, folder, family):
    """/dev/zero, a FIFO, a folder, a file over the size limit, a huge field, too many rows and
    /etc/passwd-like text: fmi2ExitInitializationMode refuses each (fmi2Error native, fmi2Fatal
    pythonfmu) with the Python reader's message, in one process within 120 s (a hang detector), and
    no line of the text reaches the log."""
    cases = _bad_files(folder)
    fmu = (fmu_paths(fmu_dir) if family == "python" else native.native_paths(native_dir))["road"]
    proc = subprocess.run([sys.executable, "-c", _FMU_HOST, str(fmu), json.dumps([p for p, _ in cases.values()])],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    results = json.loads(proc.stdout.strip().splitlines()[-1])
    for (name, (path, message)), (status, log) in zip(cases.items(), results):
        assert status == (4 if family == "python" else 3), (name, status, log)
        assert message in log, (name, log)
        assert "exit_initialization_mode" in log and "Traceback" not in log, (name, log)
        with pytest.raises(ParameterError) as info:
            MeasuredRoad.from_csv(path, SPEED)
        assert str(info.value) in log, (name, str(info.value), log)
        assert not _leaks(log), (name, log)


def _scenario_file(folder, name, path):
    scenario = folder / f"{name}.toml"
    scenario.write_text(f'[road]\nprofile = "file"\npath = {json.dumps(path)}\nspeed = 20.0\n'
                        f'[simulation]\nduration = 1.0\n')
    return scenario


@pytest.mark.parametrize("family", ["python", "native"])
def test_the_cli_refuses_files_that_are_not_profiles_quickly(folder, tmp_path, family):
    """``run SCENARIO --out DIR [--fmus native]`` on each of those files: exit 2, one line naming
    the rule, no traceback, nothing of the text, within 20 s each (a hang detector)."""
    for name, (path, message) in _bad_files(folder).items():
        out = tmp_path / name
        cmd = [CLI, "run", str(_scenario_file(tmp_path, name, path)), "--out", str(out)]
        proc = subprocess.run(cmd + (["--fmus", "native"] if family == "native" else []), capture_output=True,
                              text=True, timeout=20)
        assert proc.returncode == 2, (name, proc.stderr[-2000:])
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and message in lines[0] and "Traceback" not in proc.stderr, (name, proc.stderr)
        assert not _leaks(proc.stdout + proc.stderr), (name, proc.stderr)
        assert not (out / "summary.json").exists()


@pytest.mark.parametrize("family", ["python", "native"])
def test_an_ssp_naming_a_file_that_is_not_a_profile_is_refused_quickly(fmu_dir, native_dir, folder, tmp_path,
                                                                         family):
    """``run --system`` of an SSP whose road.path is /dev/zero, a FIFO or passwd-like text: exit 2,
    one line, no traceback, no summary.json and nothing of the text, within 60 s (a hang detector)."""
    paths = fmu_paths(fmu_dir) if family == "python" else native.native_paths(native_dir)
    cases = _bad_files(folder)
    for name in ("dev-zero", "fifo", "passwd", "passwd-one-comma"):
        path, message = cases[name]
        scenario = Scenario().replace({"road.profile": "file", "road.path": path, "simulation.duration": 1.0})
        ssp = write_loop(tmp_path / f"{name}.ssp", scenario, paths)
        out = tmp_path / f"{name}-out"
        proc = subprocess.run([CLI, "run", "--system", str(ssp), "--out", str(out)], capture_output=True, text=True,
                              timeout=60)
        assert proc.returncode == 2, (name, proc.stderr[-2000:])
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and message in lines[0] and "Traceback" not in proc.stderr, (name, proc.stderr)
        assert not _leaks(proc.stdout + proc.stderr), (name, proc.stderr)
        assert not (out / "summary.json").exists()


def test_etc_passwd_itself_is_not_copied_into_messages(native_dir):
    """The real /etc/passwd: both readers refuse it and no line of it appears in their messages."""
    if not Path("/etc/passwd").is_file():
        pytest.skip("no /etc/passwd here")
    lines = [line for line in Path("/etc/passwd").read_text(errors="replace").splitlines() if len(line) > 20]
    ours, message = python_reader("/etc/passwd")
    theirs, log = native_reader(native.native_paths(native_dir)["road"], "/etc/passwd")
    assert ours == theirs == "refused"
    assert f": {message}" in log
    assert not [line for line in lines if line in message or line in log]


# --- paths relative to the scenario file ---------------------------------------------------------------------


def test_the_shipped_measured_profile_runs_from_any_folder_in_both_families(tmp_path, fmu_dir, native_dir):
    """``run scenarios/measured_profile.toml`` from another working directory, both families: exit 0
    and the same road heights (to 1e-12) as the Python reader's profile. The shipped file and its profile
    are copied as they lie (the scenario names the profile relative to itself), its run cut to 3 s."""
    shipped = tmp_path / "checkout" / "scenarios"
    shutil.copytree(ROOT / "scenarios" / "profiles", shipped / "profiles")
    text = (ROOT / "scenarios" / "measured_profile.toml").read_text()
    assert "duration = 20.0" in text
    (shipped / "measured_profile.toml").write_text(text.replace("duration = 20.0", "duration = 3.0"))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    scenario = os.path.relpath(shipped / "measured_profile.toml", elsewhere)
    heights = {}
    for family, built in (("python", fmu_dir), ("native", native_dir)):  # the session's FMUs: nothing to build
        out = tmp_path / family
        proc = subprocess.run([CLI, "run", scenario, "--out", str(out), "--fmus", family, "--fmu-dir", str(built)],
                              cwd=elsewhere, capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-2000:]
        table = np.genfromtxt(out / "result.csv", delimiter=",", names=True)
        heights[family] = table["road_height"]
    profile = MeasuredRoad.from_csv(ROOT / "scenarios" / "profiles" / "sample_profile.csv", 20.0)
    expected = profile.height_at(TS * np.arange(heights["python"].size))
    np.testing.assert_allclose(heights["python"], expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(heights["native"], heights["python"], rtol=0, atol=1e-12)


def test_a_scenario_path_is_made_absolute_before_any_fmu(tmp_path, monkeypatch):
    """load_scenario from another working directory: road.path is absolute and names the profile, so
    the start values every FMU gets name it from anywhere."""
    from suspension_preview.core.scenario import load_scenario

    monkeypatch.chdir(tmp_path)
    sc = load_scenario(os.path.relpath(ROOT / "scenarios" / "measured_profile.toml", tmp_path))
    path = start_values(sc)["road"]["road.path"]
    assert os.path.isabs(path) and Path(path).samefile(ROOT / "scenarios" / "profiles" / "sample_profile.csv")
