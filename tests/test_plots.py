"""Figures: drawn without pyplot, so that a host application's matplotlib backend stays its own."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# A host that chose the SVG backend before using the library; every call that draws a figure.
HOST = r"""
import sys
from pathlib import Path

import matplotlib
matplotlib.use("svg")

from suspension_preview.commands.reproduce import paper_values
from suspension_preview.commands.run import run_scenario
from suspension_preview.core.scenario import paper_bump
from suspension_preview.reports import plots, paper_report as report

out, fmu_dir = Path(sys.argv[1]), sys.argv[2]
run_scenario(paper_bump().replace({"simulation.duration": 0.5}), out / "run", fmu_dir)
reading = {"label": "as printed", "control_force_weight": 1e-4, "lookahead_at_zero_preview": True, "table1": [],
           "table2": [], "table3": [], "table4": [], "figure2": None, "claims": [], "in_band": {}}
empty = {"complete": False, "reason": "nothing computed", "seeds": 2, "band_percentiles": [5.0, 95.0],
         "passive": None, "figure2": None, "readings": {"as_printed": reading}}
(out / "paper").mkdir()
report.write(out / "paper", empty, paper_values())
rows = [{"design": "delay-aware", "delay": d, "rms": {"body_acceleration": 0.7 + d}} for d in (0.0, 0.1)]
plots.rms_against_delay(out / "rms.png", {**empty, "passive": {"rms": {"body_acceleration": 1.0}},
                                          "readings": {"as_printed": {**reading, "table3": rows}}})
print(matplotlib.get_backend(), "matplotlib.pyplot" in sys.modules)
"""


def test_drawing_leaves_the_hosts_backend_alone(tmp_path, fmu_dir):
    proc = subprocess.run([sys.executable, "-c", HOST, str(tmp_path), str(fmu_dir)], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["svg", "False"]  # backend unchanged, pyplot never imported
    for png in ("run/time_histories.png", "run/acceleration_psd.png", "paper/performance_index.png", "rms.png"):
        assert (tmp_path / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", png
