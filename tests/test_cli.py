"""The command line: JSON shape, human output, and one-line errors with exit code 2."""

import json
import subprocess
import sys

import pytest

from suspension_preview.commands.cli import main
from suspension_preview.core.lqg import design
from suspension_preview.core.scenario import Scenario
from suspension_preview.simulation.analysis import analyze, passive


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "suspension_preview.commands.cli", *args],
                          capture_output=True, text=True, timeout=120)


def test_design_json_matches_the_library(capsys):
    assert main(["design", "paper_table1", "--delay", "0", "--preview", "0.3", "--plant-delay", "0.4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    sc = Scenario().replace({"controller.delay": 0.0, "plant.delay": 0.4})
    d = design(sc)
    assert out["performance_index"] == pytest.approx(d.performance_index, rel=1e-12)
    assert out["augmented_state_dimension"] == 4 + 0 + 30 + 1
    assert out["stable"] is True
    assert out["rms"] == pytest.approx(analyze(d).rms, rel=1e-12)
    assert out["passive_rms"] == pytest.approx(passive(sc), rel=1e-12)
    assert out["rms"]["body_acceleration"] > out["passive_rms"]["body_acceleration"]


def test_design_table(capsys):
    assert main(["design", "paper_table1"]) == 0
    text = capsys.readouterr().out
    assert "augmented state dimension 40" in text
    assert f"{design(Scenario()).performance_index:.6g}" in text


def test_unstable_json_has_null_rms(tmp_path, capsys):
    path = tmp_path / "undamped.toml"
    path.write_text("[vehicle]\nsuspension_damping = 0.0\n[controller]\ndelay = 0.0\npreview = 0.0\n")
    assert main(["design", str(path), "--plant-delay", "0.05", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["stable"] is False and out["rms"]["body_acceleration"] is None


@pytest.mark.parametrize("args, message", [
    (["design", "--delay", "0.055"], "delay must be a whole number of samples of sample_time=0.01 s"),
    (["design", "--preview", "-0.1"], "controller.preview must be >= 0 s, got -0.1 s"),
    (["design", "missing.toml"], "missing.toml: cannot read the scenario file"),
])
def test_user_errors_are_one_line_exit_2(args, message):
    result = run_cli(*args)
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_a_bad_rho4_is_a_one_line_error_before_anything_is_written(tmp_path):
    out = tmp_path / "paper"
    result = run_cli("reproduce", "--rho4", "-0.001", "--out", str(out), "--fmu-dir", str(tmp_path / "fmu"))
    assert result.returncode == 2
    assert result.stderr.strip() == ("suspension-preview reproduce: error: --rho4 must be >= 1e-12 1/N2, "
                                    "got -0.001 1/N2")
    assert not out.exists() and not (tmp_path / "fmu").exists()


BAR = """
import time
from suspension_preview.common.progress import bar
b = bar(40, "co-simulation")
for _ in range(40):
    time.sleep(0.05)  # 2 s in all: over the 1 s after which a bar shows
    b.update(1)
b.close()
"""


def _bar_output(terminal):
    """What the 2 s bar writes to stderr when it is a terminal (a pty of 100 columns) or a pipe."""
    import fcntl
    import os
    import pty
    import struct
    import termios

    if not terminal:
        return subprocess.run([sys.executable, "-c", BAR], capture_output=True, text=True, timeout=120).stderr
    main_fd, child_fd = pty.openpty()
    fcntl.ioctl(child_fd, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    proc = subprocess.Popen([sys.executable, "-c", BAR], stdin=child_fd, stdout=child_fd, stderr=child_fd)
    os.close(child_fd)
    out = b""
    while True:
        try:
            chunk = os.read(main_fd, 4096)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        out += chunk
    proc.wait(timeout=120)
    os.close(main_fd)
    return out.decode(errors="replace")


def test_progress_shows_on_a_terminal_only():
    shown = _bar_output(terminal=True)
    assert "co-simulation:" in shown and "/40 [" in shown
    assert _bar_output(terminal=False) == ""
