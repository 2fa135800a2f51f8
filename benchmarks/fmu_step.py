"""Benchmark: per-step cost of the controller FMU under fmpy against an empty FMU.

Run ``python benchmarks/fmu_step.py``. Both FMUs are stepped in the same process, alternately
in blocks, with the same calls per step (set three inputs, doStep, get one output); the design is
(l, Np) = (30, 100) (n = 135). Prints the best block time per step of each and their ratio.
"""

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from pythonfmu import FmuBuilder  # noqa: E402

from suspension_preview.fmi.build import build_all, complete_model_description  # noqa: E402
from suspension_preview.fmi.instance import FmuInstance  # noqa: E402

INPUTS = ("measured_suspension_travel", "measured_body_acceleration", "preview_measurement")


def build_empty(name, out):
    """Build a baseline FMU and declare its output dependencies like the real one's."""
    import importlib

    fmu = FmuBuilder.build_FMU(HERE / f"{name}.py", dest=out, project_files=[HERE / "empty_fmus.py"])
    module = importlib.import_module(name)
    cls = next(c for c in vars(module).values() if isinstance(c, type) and c.__module__ == name)
    slave = cls(instance_name="build")
    slave.OUTPUTS = tuple((n, u, "output") for n, u in cls.OUTPUTS)
    complete_model_description(fmu, slave)
    return fmu


def prepare(path, name, params):
    inst = FmuInstance(path, name)
    inst.slave.setupExperiment(startTime=0.0)
    inst.slave.enterInitializationMode()
    inst.set(params)
    inst.slave.exitInitializationMode()
    return inst


def block(inst, rows, start):
    slave = inst.slave
    vrs = [inst.vr(n) for n in INPUTS]
    out = [inst.vr("control_command")]
    begin = time.perf_counter()
    for k, row in enumerate(rows):
        slave.setReal(vrs, row)
        slave.doStep((start + k) * 0.01, 0.01)
        slave.getReal(out)
    return (time.perf_counter() - begin) / len(rows)


def main(steps=2000, blocks=7):
    with tempfile.TemporaryDirectory() as tmp:
        paths = build_all(Path(tmp) / "fmu")
        empty = build_empty("empty_controller", Path(tmp) / "empty")
        ours = prepare(paths["controller"], "controller", {"controller.delay": 0.3, "controller.preview": 1.0})
        base = prepare(empty, "empty", {})
        rows = (np.random.default_rng(0).standard_normal((steps, 3)) * [0.01, 1.0, 0.3]).tolist()
        best = {"ours": np.inf, "empty": np.inf}
        for b in range(blocks):
            best["ours"] = min(best["ours"], block(ours, rows, b * steps))
            best["empty"] = min(best["empty"], block(base, rows, b * steps))
        ours.free()
        base.free()
    print(f"controller FMU (l, Np) = (30, 100): {best['ours'] * 1e6:7.2f} us per step")
    print(f"empty FMU, same inputs/outputs:     {best['empty'] * 1e6:7.2f} us per step")
    print(f"ratio: {best['ours'] / best['empty']:.2f}")


if __name__ == "__main__":
    main()
