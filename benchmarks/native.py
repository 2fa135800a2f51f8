"""Benchmark: the native FMUs against a bare C loop, the pythonfmu loop and scipy's DAREs.

Run ``python benchmarks/native.py`` (needs gcc). Builds both families into a temporary folder,
then prints, all measured in this one run:

* the native controller's step at (l, Np) = (30, 100) in a C host (set three inputs, fmi2DoStep,
  get the command; best of 7 blocks of 10,000) against a bare C loop doing the same
  matrix-vector product (W of (n + 1) x (n + 3), n = 135), and their ratio;
* the real-time factor of the paper's 10 s loop (road, controller, plant) under the project's fmpy
  master with the native FMUs and with the pythonfmu FMUs, and their ratio: the run (initialization
  and every step) of FMUs already loaded, best of 3; beside it the cost of loading and freeing them:
  the first time in the process (unzip, load the library, instantiate), then the best of the later
  times (the master keeps a file's unzipped folder for the process), and the ratio with the first
  loading included;
* the native initialization (the whole design in C, fmi2ExitInitializationMode) at (30, 100)
  against scipy's pair of DAREs on the same matrices (best of 5), and their ratio;
* the worst single step over 100,000 steps in the C host, as a fraction of sample_time;
* the master's macro step on the paper's bump with the native FMUs (road, controller, plant, every
  Real output logged), its compiled loop and its Python loop (a run of 20,000 steps less a run of
  none: initialization and the final row), against the bare C loop of native_step.c making the
  master's planned calls (the same gets, sets and doSteps, the same outputs read) with no Python
  (the best of 3 blocks of 20,000 steps); each the best of 5 rounds of all three; and the ratios.
  The C loop's row at step 19,999 is checked to equal the master's.
"""

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.linalg

from suspension_preview import Scenario, design
from suspension_preview.fmi import native, stepper
from suspension_preview.fmi.build import build_all
from suspension_preview.fmi.master import Master
from suspension_preview.fmi.parameters import start_values
from suspension_preview.scenario import paper_bump

HERE = Path(__file__).resolve().parent
CHANNELS = ("measured_suspension_travel", "measured_body_acceleration", "preview_measurement")
WORST_STEPS = 100_000
MASTER_STEPS = 20_000
KINDS = {"Real": "R", "Integer": "I", "Boolean": "B", "String": "S"}


def compile_host(tmp):
    exe = tmp / "native_step"
    if not exe.exists():
        subprocess.run(["gcc", "-std=c99", "-O2", "-D_POSIX_C_SOURCE=200809L", "-I",
                        str(native.FRAMEWORK_DIR / "fmi2"), str(HERE / "native_step.c"), "-o", str(exe), "-ldl"],
                       check=True)
    return exe


def loop_plan(master, parameters):
    """native_step.c's plan of the master's loop: its FMUs, parameter values, planned calls and logged values."""
    lines, index, slot_of, slots = [], {}, {}, 0
    for i, (name, inst) in enumerate(master.instances.items()):
        md = inst.md
        binary = Path(inst.unzip_dir) / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
        lines.append(f"fmu {binary} {md.guid} {(Path(inst.unzip_dir) / 'resources').as_uri()}")
        index[inst.slave.component] = i
    for i, (name, inst) in enumerate(master.instances.items()):
        for key, value in parameters.get(name, {}).items():
            kind = KINDS[inst.variables[key].type]
            text = str(int(value)) if kind in "IB" else value if kind == "S" else repr(float(value))
            lines.append(f"param {i} {kind} {inst.vr(key)} {text}")
    for call in master._calls:
        component, vrs, n, values = call.arguments
        fmu = index[component.value]
        if call.name == "fmi2GetReal":
            for j in range(n.value):
                slot_of[(id(values), j)] = slots + j
            slots += n.value
            lines.append(f"get {fmu} {n.value} {' '.join(map(str, vrs))}")
        else:
            sources = [slot_of[(id(buffer), j)] for buffer, j in call.sources]
            lines.append(f"set {fmu} {n.value} {' '.join(map(str, vrs))} {' '.join(map(str, sources))}")
    logged = [slot_of[(id(buffer), j)] for buffer, j in (master._slots[key] for key in master.log_variables)]
    lines.append("log " + " ".join(map(str, logged)))
    return "\n".join(lines) + "\n"


def master_step_figures(paths, tmp, rounds=5):
    """Per macro step (s): the master's compiled loop, its Python loop and the bare C loop of the same plan,
    each the best of ``rounds`` rounds (one run of each in a round: a load on the machine hits all three);
    and whether the C loop's row at step MASTER_STEPS - 1 equals the master's."""
    scenario = paper_bump()
    parameters = start_values(scenario)
    h = scenario.controller.sample_time
    with Master(paths, h, parameters) as master:
        plan = tmp / "loop_plan.txt"
        plan.write_text(loop_plan(master, parameters))
    command = [str(compile_host(tmp)), "loop", str(plan), str(MASTER_STEPS), "3", repr(h)]

    def run(how, steps):
        with Master(paths, h, parameters, stepper=how) as master:
            start = time.perf_counter()
            result = master.run(steps)
            return time.perf_counter() - start, result

    best = {"compiled": np.inf, "python": np.inf, "bare": np.inf}
    for _ in range(rounds):
        for how in ("compiled", "python"):
            (elapsed, result), (idle, _) = run(how, MASTER_STEPS), run(how, 0)  # less initialization, final row
            best[how] = min(best[how], (elapsed - idle) / MASTER_STEPS)
            last = [values[MASTER_STEPS - 1] for values in result.values.values()]
        out = subprocess.run(command, check=True, capture_output=True, text=True).stdout
        figures = {line.split()[0]: line.split()[1:] for line in out.splitlines()}
        best["bare"] = min(best["bare"], float(figures["loop"][0]))
    same = [float(v) for v in figures["row"]] == last
    return best, len(last), same


def c_host_figures(fmu_path, tmp):
    """init, step, bare and worst (s) from native_step.c on the controller FMU."""
    import zipfile

    from fmpy import read_model_description

    folder = tmp / "controller"
    with zipfile.ZipFile(fmu_path) as z:
        z.extractall(folder)
    md = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    exe = compile_host(tmp)
    n = design(Scenario().replace({"controller.delay": 0.3, "controller.preview": 1.0})).system.dimension
    binary = folder / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    out = subprocess.run([str(exe), str(binary), md.guid, str(vr["controller.delay"]), str(vr["controller.preview"]),
                          *(str(vr[c]) for c in CHANNELS), str(vr["control_command"]), str(WORST_STEPS),
                          str(n + 1), str(n + 3)], check=True, capture_output=True, text=True).stdout
    figures = dict(line.split() for line in out.splitlines())
    return {k: float(v) for k, v in figures.items()}, n


def dare_pair_time(repeat=5):
    s = design(Scenario().replace({"controller.delay": 0.3, "controller.preview": 1.0})).system
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        scipy.linalg.solve_discrete_are(s.Fa, s.Ga[:, None], s.Qa, np.array([[s.Ra]]))
        scipy.linalg.solve_discrete_are(s.Fa.T, s.Ca.T, s.process_noise, s.Va)
        best = min(best, time.perf_counter() - start)
    return best


def loop_time(paths, scenario, repeat=3):
    """In seconds: the best of ``repeat`` runs (initialization and every step), the first loading and
    freeing of the FMUs (unzip, load, instantiate, free), and the best of the later ones."""
    best_run, loads = np.inf, []
    for _ in range(repeat):
        start = time.perf_counter()
        master = Master(paths, scenario.controller.sample_time, start_values(scenario))
        loaded = time.perf_counter()
        with master:
            master.run(scenario.steps)
            ran = time.perf_counter()
        freed = time.perf_counter()
        best_run = min(best_run, ran - loaded)
        loads.append((loaded - start) + (freed - ran))
    return best_run, loads[0], min(loads[1:])


def main():
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        native_paths = native.build_all_native(tmp / "native", platforms=["linux64"])
        python_paths = build_all(tmp / "python")
        figures, n = c_host_figures(native_paths["controller"], tmp)
        dares = dare_pair_time()
        scenario = Scenario().replace({"simulation.duration": 10.0})
        t_native = loop_time(native_paths, scenario)
        t_python = loop_time(python_paths, scenario)
        stepper.library(progress=True)  # compiled before the timing, if it is not in the cache
        macro, logged, same = master_step_figures(native_paths, tmp)
    ts = scenario.controller.sample_time
    print(f"controller step in a C host, (l, Np) = (30, 100), n = {n}:")
    print(f"  native FMU (set 3 inputs, doStep, get command): {figures['step'] * 1e6:8.2f} us")
    print(f"  bare C loop, W of {n + 1} x {n + 3} times [xh; y]:     {figures['bare'] * 1e6:8.2f} us")
    print(f"  ratio: {figures['step'] / figures['bare']:.2f}  (target <= 1.5)")
    print(f"paper's 10 s loop under the fmpy master (road, controller, plant), the run (initialization and "
          f"{scenario.steps} steps):")
    (run_native, load_native, again_native), (run_python, load_python, again_python) = t_native, t_python
    print(f"  native:    {run_native:.3f} s   real-time factor {scenario.duration / run_native:.0f}x "
          f"(loading and freeing the FMUs besides: {load_native:.3f} s the first time, {again_native:.3f} s later)")
    print(f"  pythonfmu: {run_python:.3f} s   real-time factor {scenario.duration / run_python:.0f}x "
          f"(loading and freeing the FMUs besides: {load_python:.3f} s the first time, {again_python:.3f} s later)")
    print(f"  ratio of real-time factors: {run_python / run_native:.1f}  (target >= 3); with the loading: "
          f"{(run_python + load_python) / (run_native + load_native):.1f}")
    print(f"initialization at (30, 100): the design in C {figures['init'] * 1e3:.1f} ms, "
          f"scipy's DARE pair {dares * 1e3:.1f} ms, ratio {figures['init'] / dares:.2f}  (target <= 5)")
    print(f"worst step over {WORST_STEPS} steps in the C host: {figures['worst'] * 1e6:.1f} us = "
          f"{figures['worst'] / ts:.4f} of sample_time ({ts * 1e3:g} ms)")
    print(f"master macro step, paper's bump, native road, controller and plant, {logged} outputs logged:")
    print(f"  compiled loop (blocks of {stepper.BLOCK}): {macro['compiled'] * 1e6:6.2f} us")
    print(f"  Python loop:                  {macro['python'] * 1e6:6.2f} us")
    print(f"  bare C loop, the same calls:  {macro['bare'] * 1e6:6.2f} us  (its row at step {MASTER_STEPS - 1} "
          f"{'equals' if same else 'DIFFERS FROM'} the master's)")
    print(f"  ratio compiled / bare C: {macro['compiled'] / macro['bare']:.2f}  (target <= 3); "
          f"Python / bare C: {macro['python'] / macro['bare']:.1f}; Python / compiled: "
          f"{macro['python'] / macro['compiled']:.1f}")


if __name__ == "__main__":
    sys.exit(main())
