"""A refusal of a pythonfmu FMU reaches a host that did not turn debug logging on (fmpy's ``simulate_fmu``
default): one line on stderr naming the parameter, its value and the rule, and an error status, never a
quiet result.

Each case runs in its own Python process, so that the C-level stderr of the FMU is captured too.
"""

import json
import subprocess
import sys

import pytest

from suspension_preview.fmi.build import fmu_paths

_HOST = """
import json, sys
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
path, start_values, output_interval = json.loads(sys.argv[1])
try:
    result = simulate_fmu(path, start_values=start_values, output_interval=output_interval, stop_time=0.1)
    print(json.dumps({"rows": len(result)}))
except FMICallException as exc:
    print(json.dumps({"function": exc.function, "status": exc.status}))
"""

CASES = [
    ("controller", {"controller.delay": 0.055}, None, "fmi2ExitInitializationMode",
     "exit_initialization_mode: controller SuspensionPreviewController: controller.delay must be a whole number "
     "of samples of sample_time=0.01 s, got 0.055 s (5.5 samples)"),
    ("plant", {"vehicle.sprung_mass": -250.0}, None, "fmi2ExitInitializationMode",
     "exit_initialization_mode: plant SuspensionPreviewPlant: vehicle.sprung_mass must be >= 10 kg, got -250 kg"),
    ("controller", {}, 0.02, "fmi2DoStep",
     "do_step(t=0.0 s): communication step must equal sample_time=0.01 s, got 0.02 s"),
    ("plant", {}, 0.02, "fmi2DoStep",
     "do_step(t=0.0 s): communication step must equal sample_time=0.01 s, got 0.02 s"),
]


@pytest.mark.parametrize("kind, start_values, output_interval, function, message", CASES,
                         ids=["bad-delay", "bad-mass", "controller-step", "plant-step"])
def test_refusal_reaches_a_host_without_debug_logging(fmu_dir, kind, start_values, output_interval, function,
                                                      message):
    """fmpy's ``simulate_fmu`` with logging off gets fmi2Fatal from ``function`` (pythonfmu 0.7 cannot return
    fmi2Error), and stderr holds one line with the model, the instance, the reason and the status."""
    path = str(fmu_paths(fmu_dir)[kind])
    proc = subprocess.run([sys.executable, "-c", _HOST, json.dumps([path, start_values, output_interval])],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == {"function": function, "status": 4}
    model = f"SuspensionPreview{kind.title()}"
    lines = [line for line in proc.stderr.splitlines() if line.startswith("[ERROR]")]
    assert len(lines) == 1, proc.stderr[-2000:]
    assert lines[0].startswith(f"[ERROR] {model} '{model}': ") and lines[0].endswith(" (fmi2Fatal)"), lines
    assert message in lines[0], lines
