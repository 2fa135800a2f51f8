"""pythonfmu 0.7.0 puts an FMU's resources folder first in ``sys.path`` at every instantiation; the FMUs
take the entry out again, so a host that instantiates an FMU many times keeps its ``sys.path``."""

import sys

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from suspension_preview.fmi.build import fmu_paths


def _run_plant(folder, md, steps, force):
    """Instantiate the plant, apply ``force`` N for ``steps`` steps of 0.01 s, free it; the body accelerations."""
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="plant")
    slave.instantiate()
    try:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        out = []
        for k in range(steps):
            slave.setReal([vr["control_command"]], [force])
            slave.doStep(k * 0.01, 0.01)
            out.append(slave.getReal([vr["body_acceleration"]])[0])
        slave.terminate()
        return np.array(out)
    finally:
        slave.freeInstance()


def test_100_instances_leave_sys_path_as_it_was(fmu_dir, tmp_path):
    """100 instantiations of the pythonfmu plant in this process: ``sys.path`` keeps its length and entries,
    and the 100th instance gives the first one's accelerations (bit for bit)."""
    path = fmu_paths(fmu_dir)["plant"]
    folder = extract(str(path), unzipdir=str(tmp_path / "plant"))
    md = read_model_description(str(path))
    before = list(sys.path)
    first = _run_plant(folder, md, 5, 100.0)
    for _ in range(98):
        _run_plant(folder, md, 0, 0.0)
    last = _run_plant(folder, md, 5, 100.0)
    assert sys.path == before, [p for p in sys.path if p not in before][:3]
    assert np.all(np.isfinite(first)) and np.any(first != 0.0)
    assert np.array_equal(last, first)
