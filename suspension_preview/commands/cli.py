"""Command line: ``suspension-preview run | design | reproduce | sweep | export``.

User errors (bad parameters, bad scenario files, an output folder in use) print one line to stderr
and exit 2, before anything is written; a run that stops part-way keeps its partial results and
exits 1, or 130 after SIGINT (Ctrl-C) and 143 after SIGTERM. A closed output pipe ends the command
quietly (exit 141, as for SIGPIPE).
"""

import json
import math
import os
import sys
from pathlib import Path

from ..common.errors import Interrupted, ParameterError, SuspensionPreviewError, shown_name
from ..common.exits import EXIT_BROKEN_PIPE, EXIT_INCOMPLETE, EXIT_INTERRUPTED, EXIT_USAGE
from ..common.interrupts import exit_code
from ..core.signals import PASSIVE_SIGNALS, PERFORMANCE, SIGNALS, label


def main(argv=None):
    parser = _parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        code = args.handler(args)
        sys.stdout.flush()  # a closed pipe shows here, not at exit
        return code
    except BrokenPipeError:  # `suspension-preview design | head -1`: the reader has what it wants
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except Interrupted as exc:
        print(f"suspension-preview {args.command}: {exc}", file=sys.stderr)
        return exit_code(exc.signum)
    except SuspensionPreviewError as exc:
        print(f"suspension-preview {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:  # a disk that is full, a folder that cannot be written
        name = exc.filename
        where = "" if name is None else f": {shown_name(os.fsdecode(name) if isinstance(name, bytes) else name, 160)}"
        print(f"suspension-preview {args.command}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"suspension-preview {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def _parser():
    """The command line's parser (:func:`~.cli_parser.build_parser`), each command's handler from here."""
    from .cli_parser import build_parser

    return build_parser({"design": _design, "run": _run, "reproduce": _reproduce, "sweep": _sweep,
                         "export": _export, "check": _check})


def _check(args):
    """``check DIR``: a run's, a reproduction's or a sweep's folder; one line per problem (exit 1) or one OK line."""
    from ..reports.result_set import MANIFESTS, check
    from ..sweeps.sweep import SUMMARY as SWEEP, check_sweep

    folder = Path(args.folder)
    kind = next((name for name in MANIFESTS + (SWEEP,) if (folder / name).is_file()), None)
    if not folder.is_dir():
        problems = ["no such folder" if not folder.exists() else "a file, not a folder of results"]
    elif kind is None:
        problems = [f"no results here: no {MANIFESTS[1]} (run), {MANIFESTS[0]} (reproduce) or {SWEEP} (sweep)"]
    elif kind == SWEEP:
        problems, summary = check_sweep(folder)
    else:
        problems = check(folder)
    if problems:
        for problem in problems:
            print(f"{args.folder}: {problem}", file=sys.stderr)
        return EXIT_INCOMPLETE
    if kind == SWEEP:
        print(f"{args.folder}: one consistent sweep of {summary['file']}, {summary['done']} of {summary['cells']} "
              f"cells" + ("" if summary["complete"] else
                          " (incomplete: the same sweep command computes the missing cells)"))
        return 0
    summary = json.loads((folder / kind).read_text())
    print(f"{args.folder}: one consistent result set, run {summary['run_id']}"
          + ("" if summary.get("complete", True) else " (marked incomplete)"))
    return 0


def _fmu_dir(args):
    """``--fmu-dir``, refused before any work if it names a file."""
    if args.fmu_dir is not None and Path(args.fmu_dir).exists() and not Path(args.fmu_dir).is_dir():
        raise ParameterError(f"--fmu-dir {shown_name(args.fmu_dir)} is a file; give a folder where the FMUs are "
                             f"built and kept (it is created if missing)")
    return args.fmu_dir


def _load(args):
    """The command's scenario (:func:`~.catalog.choose`). Its ``scenario: NAME (SOURCE)`` line is the first
    line a command prints once its input is checked (nothing is printed on stdout for bad input)."""
    from .catalog import choose

    return choose(args.scenario)


def _run(args):
    from .run import run_scenario

    real_time = _real_time(args)
    if args.system:
        from .system_run import run_system

        if args.scenario:
            raise ParameterError(f"give a scenario or --system, not both (got {args.scenario} and {args.system})")
        report = run_system(args.system, args.out, progress=True, real_time=real_time)
    else:
        chosen = _load(args)
        scenario = chosen.scenario
        report = run_scenario(scenario, Path(args.out) if args.out else Path("results") / scenario.name,
                              _fmu_dir(args), progress=True, family=args.fmus, real_time=real_time,
                              started=lambda: print(chosen.line, flush=True))
    out, s = report.out_dir, report.summary
    warnings, paced = _warnings(s), _real_time_lines(s.get("real_time"))
    if not report.complete:
        for line in warnings + paced:
            print(line)
        print(f"suspension-preview run: incomplete: {s['reason']}", file=sys.stderr)
        print(f"partial results written to {out}"
              + (" (replacing the earlier results there)" if report.replaced else "")
              + "; summary.json says complete: false", file=sys.stderr)
        return exit_code(report.signum) if report.interrupted else EXIT_INCOMPLETE
    if report.interrupted:  # the signal came after the last step: the set is complete
        print(f"suspension-preview run: interrupted after the last step; the complete results are in {out}",
              file=sys.stderr)
        return exit_code(report.signum)
    if "controlled" not in s:  # an SSP system that is not the project's loop
        print(f"{s['system']}: {s['steps']} steps of {s['step_size']:g} s, results in {out}: result.csv and "
              f"summary.json only, as it is not the project's loop ({s['not_the_loop']})")
        for line in paced:
            print(line)
        return 0
    c, p = s["controlled"], s["passive"]
    print(f"{s['scenario']}: {s['steps']} steps of {s['sample_time']:g} s, results in {out}")
    print(f"{'peak':<26}{'controlled':>12}{'passive':>12}{'reduction':>11}")
    for name in PASSIVE_SIGNALS:
        r = s["reduction_percent"]["peak"][name]
        print(f"{label(name):<26}{c['peak'][name]:>12.5g}{p['peak'][name]:>12.5g}"
              f"{(f'{r:+.1f}%' if r is not None else '-'):>11}")
    print(f"{label('control_force'):<26}{c['peak']['control_force']:>12.5g}{'-':>12}")
    comfort = [_number(r["comfort"]["weighted_rms"], ".4g") for r in (c, p)]
    print(REDUCTION_NOTE)
    print(f"ISO 2631-1 weighted RMS body acceleration: {comfort[0]} "
          f"{SIGNALS['body_acceleration'].label} controlled, {comfort[1]} passive")
    for line in (warnings or ["within the rattle space, no tire lift-off"]) + paced:
        print(line)
    return 0


def _real_time_factor(text):
    """``--real-time``'s factor (None when not given); a clear error unless a finite number > 0."""
    if text is None:
        return None
    try:
        factor = float(text)
    except ValueError:
        factor = None
    if factor is None or not (math.isfinite(factor) and factor > 0):
        raise ParameterError(f"--real-time must be a finite number > 0 (simulated seconds per wall-clock second), "
                             f"got {text!r}")
    return factor


def _real_time(args):
    """``--real-time`` with ``--rt-priority`` and ``--cpu``: None, a factor, or a
    :class:`~.fmi.scheduling.RealTime`; priority and CPU are tried (and undone) here, so that one
    the system does not permit is refused before any work."""
    from ..fmi import scheduling

    factor = _real_time_factor(args.real_time)
    for option, value in (("--rt-priority", args.rt_priority), ("--cpu", args.cpu)):
        if value is not None and factor is None:
            raise ParameterError(f"{option} {value} needs --real-time (it applies to the paced run)")
    if args.rt_priority is None and args.cpu is None:
        return factor
    priority = None if args.rt_priority is None else scheduling.parse_priority(args.rt_priority)
    cpu = None if args.cpu is None else scheduling.parse_cpu(args.cpu)
    real_time = scheduling.RealTime(factor, priority, cpu)
    scheduling.check(real_time)
    return real_time


def _real_time_lines(figures):
    """The paced run in two lines (the achieved factor and step latencies; the wake-up lateness and how
    the thread ran), and a warning if it fell behind, with each overrun's cause."""
    if figures is None:
        return []
    step = figures["latency"]["macro_step"]
    if step["max"] is None:
        return ["real time: no step was run"]
    share = step["fraction_of_sample_time"]
    lines = [f"real time: factor {figures['achieved_factor']:.4f} achieved ({figures['factor']:g} asked), "
             f"{figures['overruns']} overruns in {figures['steps']} steps; macro step p50 {step['p50'] * 1e3:.3g} ms, "
             f"p99.9 {step['p99.9'] * 1e3:.3g} ms, max {step['max'] * 1e3:.3g} ms "
             f"({100 * share['max']:.3g} % of the sample time)"]
    wake = figures["wake_up_lateness"]
    how = [f"{figures['policy']}" + (f" priority {figures['rt_priority']}" if figures["rt_priority"] else ""),
           "every CPU allowed" if figures["cpu"] is None else f"CPU {figures['cpu']}",
           "memory locked" if figures["memory_locked"] else "memory not locked"]
    lines.append("real time: wake-up lateness " + (
        "- (one step)" if wake["max"] is None else ", ".join(
            f"{p} {wake[p] * 1e3:.3g} ms" for p in ("p50", "p99", "p99.9", "max"))) + f"; {', '.join(how)}")
    if figures["overruns"]:
        stolen = figures["stolen_time"]
        causes = ", ".join(f"{c['count']} {cause.replace('_', ' ')} (worst {c['worst_lateness'] * 1e3:.3g} ms)"
                           for cause, c in figures["overrun_causes"].items() if c["count"])
        lines.append(f"warning: real time: the run fell behind: {figures['overruns']} of {figures['steps']} steps "
                     f"finished after their slot, the worst by {figures['worst_lateness'] * 1e3:.3g} ms: {causes}"
                     + ("" if not stolen else f" (the hypervisor gave {stolen * 1e3:.0f} ms of this machine's CPU "
                                               f"time to other guests during the run)"))
    return lines


def _export(args):
    from ..fmi.ssp import write_loop
    from ..fmi.system import ensure_family

    chosen = _load(args)
    scenario = chosen.scenario
    path = write_loop(args.ssp, scenario, ensure_family(args.fmus, args.fmu_dir, progress=True),
                      proxyfmu=args.proxyfmu)
    print(chosen.line)
    print(f"wrote {path}: the loop with the parameter set {scenario.name!r}, {scenario.duration:g} s in steps of "
          f"{scenario.controller.sample_time:g} s")
    if scenario.road.profile == "file":
        print(f"note: road.path is {scenario.road.path}: the file runs only where that profile is", file=sys.stderr)
    return 0


def _number(value, spec):
    """``value`` formatted, or ``-`` when there is none (a run too short for the metric)."""
    return "-" if value is None else format(value, spec)


#: One sign convention for every command's comparison with the passive car.
REDUCTION_NOTE = "reduction = 1 - controlled / passive (+ is better than passive)"


def _warnings(summary):
    """One line per run that leaves the rattle space or lifts the tire off the road."""
    lines = []
    for run in ("controlled", "passive"):
        m = summary.get(run)
        if not m or not m["samples"]:
            continue
        if m["rattle"]["exceeded"]:
            lines.append(f"warning: {run}: suspension travel exceeds the rattle space of +-{m['rattle']['rattle_space']:g} m "
                         f"(peak {m['peak']['suspension_travel']:.4g} m, {100.0 * m['rattle']['peak_fraction']:.0f} %)")
        if m["tire_load"]["lifts_off"]:
            lines.append(f"warning: {run}: the tire lifts off the road (peak dynamic load "
                         f"{m['tire_load']['peak_fraction']:.2f} x the static load)")
    return lines


def _design(args):
    from ..common.memory import check_design
    from ..reports.summary import delay_margin_summary, design_summary

    chosen = _load(args)
    scenario = chosen.scenario
    changes = {}
    if args.delay is not None:
        changes["controller.delay"] = args.delay
    if args.preview is not None:
        changes["controller.preview"] = args.preview
    if args.plant_delay is not None:
        changes["plant.delay"] = args.plant_delay
    scenario = scenario.replace(changes) if changes else scenario
    check_design(scenario)
    result = design_summary(scenario)
    margin = delay_margin_summary(scenario)
    if args.json:
        from ..reports.files import json_ready

        json.dump(json_ready({"scenario": {"name": scenario.name, "source": chosen.source}, **result,
                              "delay_margin": margin}), sys.stdout, indent=2)
        print()
        return 0
    print(chosen.line)
    print(f"design for delay {result['delay']:g} s, preview {result['preview']:g} s, "
          f"plant delay {result['plant_delay']:g} s "
          f"(augmented state dimension {result['augmented_state_dimension']})")
    print(f"performance index J (eq. 51): {result['performance_index']:.6g}")
    print(f"closed loop: {'stable' if result['stable'] else 'UNSTABLE'} "
          f"(spectral radius {result['spectral_radius']:.6f})")
    print(f"{'steady-state RMS':<26}{'active':>12}{'passive':>12}{'reduction':>11}")
    for name in PERFORMANCE:
        active = result["rms"][name]
        ref = result["passive_rms"].get(name)
        reduction = f"{100.0 * (1.0 - active / ref):+.1f}%" if ref and math.isfinite(ref * active) else ""
        ref_text = f"{ref:.5g}" if ref is not None else "-"
        print(f"{label(name):<26}{active:>12.5g}{ref_text:>12}{reduction:>11}")
    print(REDUCTION_NOTE.replace("controlled", "active"))
    for line in margin_lines(margin):
        print(line)
    return 0


def margin_lines(margin):
    """``design``'s account of a :func:`~.summary.delay_margin_summary`: the searched range, then the
    interval of plant delays that stays stable and the one that beats the passive car."""
    if margin["not_searched"]:
        return [f"delay margin: not searched: {margin['not_searched']}"]
    searched = margin["searched"]
    lines = [f"delay margin: plant delays from 0 to {searched['to']:g} s ({searched['to_samples']} samples) searched "
             f"in whole samples outward from the design's {margin['design_delay']:g} s, on each side up to the "
             f"first that fails (steady state on the design's random road)"]
    for key, what in (("stable", "stable"), ("better_than_passive", "better than passive (RMS body acceleration)")):
        i = margin[key]
        if i is None:
            lines.append(f"  {what}: not even at the design's delay")
            continue
        beyond = ", up to the search limit (perhaps farther)" if i["to_is_search_limit"] else ""
        lines.append(f"  {what}: {i['from']:g} to {i['to']:g} s ({i['from_samples']} to {i['to_samples']} "
                     f"samples){beyond}: a drift of {margin['design_delay'] - i['from']:g} s down and "
                     f"{i['to'] - margin['design_delay']:g} s up")
    return lines


def _reproduce(args):
    from .reproduce import CALIBRATED_FORCE_WEIGHT, default_jobs, reproduce

    if args.seeds < 2:
        raise ParameterError(f"--seeds must be >= 2, got {args.seeds}")
    rho4 = CALIBRATED_FORCE_WEIGHT if args.rho4 is None else args.rho4
    jobs = default_jobs() if args.jobs is None else args.jobs
    tables = reproduce(args.out, seeds=args.seeds, fmu_dir=_fmu_dir(args), progress=True, control_force_weight=rho4,
                       jobs=jobs)
    if not tables["complete"]:
        print(f"suspension-preview reproduce: incomplete: {tables['reason']}; the rows computed so far are in "
              f"{args.out}/tables.json and report.md, marked incomplete", file=sys.stderr)
        return EXIT_INCOMPLETE
    print(f"wrote {args.out}/report.md, tables.json and plots")
    for reading in tables["readings"].values():
        print(f"{reading['label']} (rho4 = {reading['control_force_weight']:g}):")
        for claim in reading["claims"]:
            print(f"  {'confirmed' if claim['holds'] else 'NOT confirmed'}: {claim['claim']}")
        for m in reading["delay_ignoring_stability"] or ():
            where = (f"unstable from a plant delay of {m['first_unstable']:g} s" if m["first_unstable"] is not None
                     else f"stable on every plant delay from 0 to {m['searched_to']:g} s")
            print(f"  ignoring the delay (designed for 0 s, Tp = {m['preview']:g} s): {where}")
    return 0


def _sweep(args):
    from ..sweeps.sweep import command

    return command(args)


if __name__ == "__main__":
    from suspension_preview import main as console_script

    sys.exit(console_script())
