"""Benchmark: the native FMUs against a bare C loop, the pythonfmu loop and scipy's DAREs.

Run ``python benchmarks/native.py`` (needs gcc). Builds both families into a temporary folder, and
the controller a second time with ``-DSP_CONTROLLER_METHOD=SP_METHOD_DENSE`` (the dense design and
the one-matrix step), then prints, all measured in this one run:

* at n = 40, 135, 265, 555 ((l, Np) = (5, 30), (30, 100), (50, 210), (50, 500) at Ts = 1 ms; the last is
  scenarios/hil_1khz.toml), in a C host: the initialization (the whole design in C,
  fmi2ExitInitializationMode; best of 5 instances structured, one dense) and their ratio; the controller's step (set three
  inputs, fmi2DoStep, get the command; best of 35 blocks of 2,000) structured and dense, their ratio,
  and each against its bare C loop (the same operations without the FMU: the ring-buffer step's, and
  the product with W of (n + 1) x (n + 3)); the scaling exponent k of time ~ n^k over the four sizes
  (least squares in log-log);
* the worst single step over 100,000 steps of the structured controller at n = 555, as a fraction of
  sample_time;
* the structured initialization at n = 135 against scipy's pair of n x n DAREs on the same matrices
  (best of 5), BLAS on one thread (threadpoolctl) and at its default threading;
* the real-time factor of the paper's 10 s loop (road, controller, plant) under the project's fmpy
  master with the native FMUs and with the pythonfmu FMUs, and their ratio: the run (initialization and
  every step) of FMUs already loaded, best of 3; beside it the cost of loading and freeing them: the
  first time in the process (unzip, load the library, instantiate), then the best of the later times
  (the master keeps a file's unzipped folder for the process), and the ratio with the first loading
  included;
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
import zipfile
from pathlib import Path

import numpy as np
import scipy.linalg
from threadpoolctl import threadpool_limits

from suspension_preview import Scenario, design
from suspension_preview.core.scenario import paper_bump
from suspension_preview.fmi import native, stepper
from suspension_preview.fmi.build import build_all
from suspension_preview.fmi.master import Master
from suspension_preview.fmi.parameters import start_values

HERE = Path(__file__).resolve().parent
CHANNELS = ("measured_suspension_travel", "measured_body_acceleration", "preview_measurement")
WORST_STEPS = 100_000
SAMPLE_TIME = 0.001
SIZES = ((5, 30), (30, 100), (50, 210), (50, 500))  # (l, Np): n = 40, 135, 265, 555
MASTER_STEPS = 20_000
KINDS = {"Real": "R", "Integer": "I", "Boolean": "B", "String": "S"}


def compile_host(tmp):
    exe = tmp / "native_step"
    if not exe.exists():
        subprocess.run(["gcc", *native.PORTABLE_CFLAGS, "-O2", "-D_POSIX_C_SOURCE=200809L", "-I",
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
    for call in master.plan.calls:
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
    logged = [slot_of[(id(buffer), j)] for buffer, j in (master.plan.slots[key] for key in master.log_variables)]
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




def dense_controller_binary(tmp, guid):
    """The controller's binary built with the dense design and step (the same sources, the FMU's GUID)."""
    sources = tmp / "dense_sources"
    native.write_sources("controller", sources, guid)
    out = tmp / "controller_dense.so"
    subprocess.run(["gcc", *native.CFLAGS, "-fPIC", "-shared", "-DSP_CONTROLLER_METHOD=SP_METHOD_DENSE", "-I",
                    str(sources), *sorted(map(str, sources.glob("*.c"))), "-o", str(out), "-lm"], check=True)
    return out


class CHost:
    """native_step.c compiled, and the controller FMU's references."""

    def __init__(self, fmu_path, tmp):
        from fmpy import read_model_description

        folder = tmp / "controller"
        with zipfile.ZipFile(fmu_path) as z:
            z.extractall(folder)
        md = read_model_description(str(fmu_path))
        self.guid = md.guid
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.binary = folder / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
        self.exe = compile_host(tmp)

    def figures(self, l, Np, binary=None, worst_steps=1000, inits=1):
        """init (best of ``inits``), step, bare, rings and worst (s) of native_step.c at (l, Np), Ts = SAMPLE_TIME."""
        vr = self.vr
        out = subprocess.run([str(self.exe), str(binary or self.binary), self.guid, str(vr["controller.sample_time"]),
                              str(vr["controller.delay"]), str(vr["controller.preview"]), *(str(vr[c]) for c in CHANNELS),
                              str(vr["control_command"]), str(worst_steps), repr(SAMPLE_TIME), repr(l * SAMPLE_TIME),
                              repr(Np * SAMPLE_TIME), str(l), str(Np), str(inits)], check=True, capture_output=True,
                             text=True).stdout
        return {k: float(v) for k, v in (line.split() for line in out.splitlines())}


def scenario_of(l, Np):
    return Scenario().replace({"controller.sample_time": SAMPLE_TIME, "controller.delay": l * SAMPLE_TIME,
                               "controller.preview": Np * SAMPLE_TIME})


def dare_pair_time(l, Np, repeat=5):
    s = design(scenario_of(l, Np)).system
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        scipy.linalg.solve_discrete_are(s.Fa, s.Ga[:, None], s.Qa, np.array([[s.Ra]]))
        scipy.linalg.solve_discrete_are(s.Fa.T, s.Ca.T, s.process_noise, s.Va)
        best = min(best, time.perf_counter() - start)
    return best


def exponent(sizes, times):
    """k of time ~ n^k, least squares on the logarithms."""
    return float(np.polyfit(np.log(sizes), np.log(times), 1)[0])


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
        host = CHost(native_paths["controller"], tmp)
        dense_binary = dense_controller_binary(tmp, host.guid)
        rows = []
        for l, Np in SIZES:
            last = (l, Np) == SIZES[-1]
            structured = host.figures(l, Np, worst_steps=WORST_STEPS if last else 1000, inits=5)
            dense = host.figures(l, Np, dense_binary)
            rows.append((4 + l + Np + 1, structured, dense))
        with threadpool_limits(1):
            dares_one = dare_pair_time(*SIZES[1])
        dares_default = dare_pair_time(*SIZES[1])
        scenario = Scenario().replace({"simulation.duration": 10.0})
        t_native = loop_time(native_paths, scenario)
        t_python = loop_time(python_paths, scenario)
        stepper.library(progress=True)  # compiled before the timing, if it is not in the cache
        macro, logged, same = master_step_figures(native_paths, tmp)
    sizes = [n for n, _, _ in rows]
    print(f"native controller in a C host, Ts = {SAMPLE_TIME * 1e3:g} ms, structured (the default) and dense "
          f"(-DSP_CONTROLLER_METHOD=SP_METHOD_DENSE):")
    print("     n | init structured    dense    ratio | step structured    dense  ratio | bare rings  ratio "
          "| bare W   ratio")
    for n, st, de in rows:
        print(f"  {n:4d} | {st['init'] * 1e3:11.3f} ms {de['init'] * 1e3:8.1f} ms {de['init'] / st['init']:7.0f}x "
              f"| {st['step'] * 1e6:10.3f} us {de['step'] * 1e6:7.2f} us {de['step'] / st['step']:5.1f}x "
              f"| {st['rings'] * 1e6:7.3f} us {st['step'] / st['rings']:5.2f} "
              f"| {de['bare'] * 1e6:6.2f} us {de['step'] / de['bare']:5.2f}")
    by = {n: (st, de) for n, st, de in rows}
    print(f"  targets: init ratio >= 100 at n = 265 (got {by[265][1]['init'] / by[265][0]['init']:.0f}), "
          f"structured init < 10 ms at n = 555 (got {by[555][0]['init'] * 1e3:.2f} ms); step ratio >= 8 at n = 135 "
          f"(got {by[135][1]['step'] / by[135][0]['step']:.1f}) and >= 30 at n = 555 "
          f"(got {by[555][1]['step'] / by[555][0]['step']:.1f}); step / bare rings <= 1.5")
    for what, key, which in (("init structured", "init", 0), ("init dense", "init", 1),
                             ("step structured", "step", 0), ("step dense", "step", 1)):
        times = [by[n][which][key] for n in sizes]
        print(f"  scaling of {what}: time ~ n^{exponent(sizes, times):.2f} over n = {sizes}")
    worst = by[555][0]["worst"]
    print(f"worst structured step over {WORST_STEPS} steps at n = 555: {worst * 1e6:.1f} us = "
          f"{worst / SAMPLE_TIME:.4f} of sample_time ({SAMPLE_TIME * 1e3:g} ms)")
    init = by[135][0]["init"]
    print(f"initialization at n = 135: the structured design in C {init * 1e3:.2f} ms; scipy's n x n DARE pair "
          f"{dares_one * 1e3:.1f} ms on one BLAS thread (ratio {dares_one / init:.0f}x), {dares_default * 1e3:.1f} ms "
          f"at the default threading (ratio {dares_default / init:.0f}x)")
    ts = scenario.controller.sample_time
    print(f"paper's 10 s loop under the fmpy master (road, controller, plant), the run (initialization and "
          f"{scenario.steps} steps at {ts * 1e3:g} ms):")
    (run_native, load_native, again_native), (run_python, load_python, again_python) = t_native, t_python
    print(f"  native:    {run_native:.3f} s   real-time factor {scenario.duration / run_native:.0f}x "
          f"(loading and freeing the FMUs besides: {load_native:.3f} s the first time, {again_native:.3f} s later)")
    print(f"  pythonfmu: {run_python:.3f} s   real-time factor {scenario.duration / run_python:.0f}x "
          f"(loading and freeing the FMUs besides: {load_python:.3f} s the first time, {again_python:.3f} s later)")
    print(f"  ratio of real-time factors: {run_python / run_native:.1f}  (target >= 3); with the loading: "
          f"{(run_python + load_python) / (run_native + load_native):.1f}")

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
