"""Every user error of the command line: exit 2, one line under 300 characters, no traceback, nothing on disk.

The table covers the cases found under bad input (scenario files, options, output folders, memory);
each runs in an empty working folder that must hold only its input files afterwards.
"""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from suspension_preview.commands.cli import main
from suspension_preview.common import memory
from suspension_preview.common.errors import ParameterError
from suspension_preview.core.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]

#: (name, files to create: name -> bytes or text, arguments, a piece of the message)
CASES = [
    ("binary garbage", {"s.toml": bytes(range(256)) * 4}, ["run", "s.toml"],
     "s.toml: a scenario file must be UTF-8 text (TOML), byte 128 is not"),
    ("deep nesting", {"s.toml": "x = " + "[" * 5000 + "]" * 5000 + "\n"}, ["run", "s.toml"],
     "s.toml: malformed TOML: arrays or tables nested too deeply"),
    ("huge speed", {"s.toml": "[road]\nspeed = 1e300\n"}, ["run", "s.toml"], "road.speed must be <= 100 m/s, got 1e+300 m/s"),
    ("huge bump", {"s.toml": "[road]\nprofile = \"bump\"\nbump_height = 1e300\n"}, ["run", "s.toml"],
     "road.bump_height must be <= 1 m, got 1e+300 m"),
    ("negative mass", {"s.toml": "[vehicle]\nsprung_mass = -250.0\n"}, ["design", "s.toml"],
     "s.toml: vehicle.sprung_mass must be >= 10 kg, got -250 kg"),
    ("conflicting keys", {"s.toml": "[road]\niso_class = \"B\"\nroughness = 1e-4\n"}, ["run", "s.toml"],
     "road.roughness and road.iso_class are both given"),
    ("huge delay", {}, ["design", "--delay", "100"], "controller.delay must be <= 10 s, got 100 s"),
    ("tiny sample time", {"s.toml": "[controller]\nsample_time = 1e-7\n"}, ["run", "s.toml"],
     "controller.sample_time must be >= 0.0001 s, got 1e-07 s"),
    ("huge duration", {"s.toml": "[simulation]\nduration = 1e9\n"}, ["run", "s.toml"],
     "simulation.duration must be <= 1000000 s, got 1000000000 s"),
    ("reproduce out of memory", {}, ["reproduce", "--seeds", "100000000", "--out", "o", "--jobs", "1"],
     "--seeds = 100000000: 100000000 runs of 1000 samples at once would take about 15 TB of memory"),
    ("reproduce out of memory in two workers", {}, ["reproduce", "--seeds", "100000000", "--out", "o", "--jobs", "2"],
     "--seeds = 100000000: 100000000 runs of 1000 samples at once in each of 2 processes would take about 30 TB"),
    ("no worker processes", {}, ["reproduce", "--jobs", "0", "--out", "o"], "--jobs must be an integer >= 1, got 0"),
    ("long missing path", {}, ["run", "x" * 5000 + ".toml"], "(5005 characters)"),
    ("--out is a file", {"o": "mine"}, ["run", "--out", "o"], "the output folder (--out) "),
    ("--out under a file", {"f": "mine"}, ["run", "--out", "f/o"],
     "cannot write the output folder (--out) "),
    ("--out holds other files", {"o/notes.txt": "mine"}, ["run", "--out", "o"],
     "holds files that are not results of this command (notes.txt)"),
    ("--fmu-dir is a file", {"f": "mine"}, ["run", "--fmu-dir", "f"], "--fmu-dir f is a file"),
    ("too few seeds", {}, ["reproduce", "--seeds", "1"], "--seeds must be >= 2, got 1"),
]


def _files(folder):
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))


@pytest.mark.parametrize("files, args, message", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_user_error_is_one_line_and_leaves_nothing(tmp_path, monkeypatch, capsys, files, args, message):
    monkeypatch.chdir(tmp_path)
    for name, content in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(content if isinstance(content, bytes) else content.encode())
    before = _files(tmp_path)
    assert main(args) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and len(lines[0]) < 300 and "Traceback" not in captured.err, captured.err
    assert message in lines[0]
    assert captured.out == ""
    assert _files(tmp_path) == before  # nothing created (no output folder, no lock, no FMUs)


def test_a_run_needs_the_same_memory_whatever_its_duration():
    """Rows are streamed: a 1e6 s run is planned with the memory of a 10 s one (the design's and a fixed budget)."""
    short, long = (Scenario().replace({"simulation.duration": d}) for d in (10.0, 1e6))
    assert memory.run_bytes(long) == memory.run_bytes(short) == memory.design_bytes(40) + memory.RUN_BYTES
    memory.check_run(long)  # under the limit


def test_the_memory_available_is_checked_too(monkeypatch):
    monkeypatch.setattr(memory, "available", lambda: 10e6)
    with pytest.raises(ParameterError, match=r"^simulation\.duration = 300\.0 s \(30000 samples of 0\.01 s\): the "
                                             r"run would take about 64 MB of memory, over the 10 MB available "
                                             r"\(limit 8 GB\)$"):
        memory.check_run(Scenario().replace({"simulation.duration": 300.0}))
    monkeypatch.setattr(memory, "available", lambda: None)  # a system that does not say: the limit alone
    memory.check_run(Scenario().replace({"simulation.duration": 300.0}))


def test_version(capsys):
    with pytest.raises(SystemExit) as caught:
        main(["--version"])
    assert caught.value.code == 0
    assert capsys.readouterr().out.strip() == "suspension-preview 0.1.0"


def test_a_closed_pipe_ends_quietly():
    """`design | head -1`: the reader is gone before the first write; no message, the SIGPIPE exit code."""
    read, write = os.pipe()
    os.close(read)
    proc = subprocess.run([sys.executable, "-m", "suspension_preview.commands.cli", "design"], stdout=write,
                          stderr=subprocess.PIPE, text=True, timeout=120, cwd=ROOT)
    os.close(write)
    assert (proc.returncode, proc.stderr) == (141, "")


def test_build_fmu_out_file_names_the_option(tmp_path):
    target = tmp_path / "file"
    target.write_text("mine")
    proc = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--out", str(target)], capture_output=True,
                          text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip() == f"build_fmu: error: --out: the FMU folder {target} is a file; give a folder where " \
                                  f"the FMUs are built and kept (it is created if missing)"
    assert target.read_text() == "mine"


def test_a_truncated_fmu_is_rebuilt(tmp_path, monkeypatch, fmu_dir):
    """An FMU cut short (or altered) in --fmu-dir no longer matches its stamp: it is rebuilt, not loaded."""
    import shutil

    from suspension_preview.fmi import build

    folder = tmp_path / "fmu"
    shutil.copytree(fmu_dir, folder)
    builds = []
    monkeypatch.setattr(build, "build_all", lambda out: builds.append(out) or build.fmu_paths(out))
    build.ensure_built(folder)
    assert builds == []  # intact: used as it is
    plant = build.fmu_paths(folder)["plant"]
    plant.write_bytes(plant.read_bytes()[:1000])
    build.ensure_built(folder)
    assert builds == [folder]


def test_a_one_step_run_reports_without_metrics_it_cannot_compute(tmp_path, fmu_dir, capsys):
    """duration = 0.01 s: one step (two rows, t = 0 and the stop time); the summary is written and printed
    instead of failing (a metric a run is too short for would print as -)."""
    from suspension_preview.reports.result_set import check

    path = tmp_path / "one.toml"
    path.write_text("[road]\nprofile = \"bump\"\n[simulation]\nduration = 0.01\n")
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--fmu-dir", str(fmu_dir)]) == 0
    out = capsys.readouterr().out
    assert re.search(r"ISO 2631-1 weighted RMS body acceleration: (-|[0-9.e+-]+) m/s\^2 controlled, (-|[0-9.e+-]+) "
                     r"passive", out), out
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["controlled"]["samples"] == 2
    assert check(tmp_path / "o") == []
