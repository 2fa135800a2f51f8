"""Command line: ``suspension-preview run | design | reproduce``.

User errors (bad parameters, bad scenario files) print one line to stderr and exit 2; a run that
stops part-way keeps its partial results and exits 1 (130 when interrupted).
"""

import argparse
import json
import math
import sys
from pathlib import Path

from .errors import SuspensionPreviewError
from .signals import PASSIVE, PERFORMANCE, SIGNALS, label

EXIT_USAGE = 2
EXIT_INCOMPLETE = 1
EXIT_INTERRUPTED = 130


def main(argv=None):
    parser = _parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return args.handler(args)
    except SuspensionPreviewError as exc:
        print(f"suspension-preview {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:  # an output folder that cannot be written, a disk that is full
        print(f"suspension-preview {args.command}: error: {exc.strerror or exc}: {exc.filename or ''}",
              file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"suspension-preview {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def _parser():
    parser = argparse.ArgumentParser(
        prog="suspension-preview",
        description="Delay-aware stochastic optimal preview control of an active quarter-car suspension.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("design", help="design the controller and print its performance index and RMS",
                       description="Design the LQG preview controller of a scenario (default: the paper's "
                                   "values) and print its performance index (eq. 51) and steady-state RMS.")
    p.add_argument("scenario", nargs="?", help="scenario TOML file (default: the paper's values)")
    p.add_argument("--delay", type=float, metavar="S", help="delay the design assumes (s)")
    p.add_argument("--preview", type=float, metavar="S", help="preview time Tp (s)")
    p.add_argument("--plant-delay", type=float, metavar="S",
                   help="true actuator delay of the plant (s); default: the design's delay")
    p.add_argument("--json", action="store_true", help="print a JSON object instead of a table")
    p.set_defaults(handler=_design)

    p = sub.add_parser("run", help="co-simulate a scenario with the FMUs, controlled and passive",
                       description="Co-simulate a scenario (default: the paper's bump test, Figure 2) with the "
                                   "controller, plant and road FMUs, controlled and passive, and write result.csv, "
                                   "passive.csv, summary.json and plots. Exit 1 if an FMU fails part-way (the "
                                   "rows computed so far are kept).")
    p.add_argument("scenario", nargs="?", help="scenario TOML file (default: the paper's bump test)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: results/<scenario name>)")
    p.add_argument("--fmu-dir", metavar="DIR", default="build/fmu",
                   help="where the FMUs are built and kept (default: build/fmu)")
    p.set_defaults(handler=_run)

    p = sub.add_parser("reproduce", help="reproduce the paper's Tables 1-4 and Figure 2",
                       description="Recompute every row of the paper's Tables 1-4 and Figure 2 (co-simulated runs, "
                                   "peak bands over many seeds, steady-state RMS) and write tables.json, report.md "
                                   "and plots beside the published values.")
    p.add_argument("--out", metavar="DIR", default="results/paper", help="output folder (default: results/paper)")
    p.add_argument("--seeds", type=int, default=1000, metavar="N",
                   help="realizations for each peak's median and 90%% band (default: 1000)")
    p.add_argument("--fmu-dir", metavar="DIR", default="build/fmu",
                   help="where the FMUs are built and kept (default: build/fmu)")
    p.set_defaults(handler=_reproduce)
    return parser


def _load(args, default=None):
    from .scenario import Scenario, load_scenario

    if args.scenario:
        return load_scenario(args.scenario)
    return default() if default else Scenario()


def _run(args):
    from .run import run_scenario
    from .scenario import paper_bump

    scenario = _load(args, paper_bump)
    out = Path(args.out) if args.out else Path("results") / scenario.name
    report = run_scenario(scenario, out, args.fmu_dir, progress=True)
    s = report.summary
    warnings = _warnings(s, scenario.vehicle)
    if not report.complete:
        for line in warnings:
            print(line)
        print(f"suspension-preview run: incomplete: {s['reason']}", file=sys.stderr)
        print(f"partial results written to {out}"
              + (" (replacing the earlier results there)" if report.replaced else "")
              + "; summary.json says complete: false", file=sys.stderr)
        return EXIT_INTERRUPTED if report.interrupted else EXIT_INCOMPLETE
    c, p = s["controlled"], s["passive"]
    print(f"{scenario.name}: {s['steps']} steps of {s['sample_time']:g} s, results in {out}")
    print(f"{'peak':<26}{'controlled':>12}{'passive':>12}{'reduction':>11}")
    for name in PASSIVE:
        r = s["reduction_percent"]["peak"][name]
        print(f"{label(name):<26}{c['peak'][name]:>12.5g}{p['peak'][name]:>12.5g}"
              f"{(f'{r:+.1f}%' if r is not None else '-'):>11}")
    print(f"{label('control_force'):<26}{c['peak']['control_force']:>12.5g}{'-':>12}")
    print(REDUCTION_NOTE)
    print(f"ISO 2631-1 weighted RMS body acceleration: {c['comfort']['weighted_rms']:.4g} "
          f"{SIGNALS['body_acceleration'].label} controlled, {p['comfort']['weighted_rms']:.4g} passive")
    for line in warnings or ["within the rattle space, no tire lift-off"]:
        print(line)
    return 0


#: One sign convention for every command's comparison with the passive car.
REDUCTION_NOTE = "reduction = 1 - controlled / passive (+ is better than passive)"


def _warnings(summary, vehicle):
    """One line per run that leaves the rattle space or lifts the tire off the road."""
    lines = []
    for run in ("controlled", "passive"):
        m = summary.get(run)
        if not m or not m["samples"]:
            continue
        if m["rattle"]["exceeded"]:
            lines.append(f"warning: {run}: suspension travel exceeds the rattle space of +-{vehicle.rattle_space:g} m "
                         f"(peak {m['peak']['suspension_travel']:.4g} m, {100.0 * m['rattle']['peak_fraction']:.0f} %)")
        if m["tire_load"]["lifts_off"]:
            lines.append(f"warning: {run}: the tire lifts off the road (peak dynamic load "
                         f"{m['tire_load']['peak_fraction']:.2f} x the static load)")
    return lines


def _design(args):
    from .summary import design_summary

    scenario = _load(args)
    changes = {}
    if args.delay is not None:
        changes["controller.delay"] = args.delay
    if args.preview is not None:
        changes["controller.preview"] = args.preview
    if args.plant_delay is not None:
        changes["plant.delay"] = args.plant_delay
    scenario = scenario.replace(changes) if changes else scenario
    result = design_summary(scenario)
    if args.json:
        from .results import json_ready

        json.dump(json_ready(result), sys.stdout, indent=2)
        print()
        return 0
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
    return 0


def _reproduce(args):
    from .errors import ParameterError
    from .reproduce import reproduce

    if args.seeds < 2:
        raise ParameterError(f"--seeds must be >= 2, got {args.seeds}")
    tables = reproduce(args.out, seeds=args.seeds, fmu_dir=args.fmu_dir, progress=True)
    if not tables["complete"]:
        print(f"suspension-preview reproduce: incomplete: {tables['reason']}; the rows computed so far are in "
              f"{args.out}/tables.json and report.md, marked incomplete", file=sys.stderr)
        return EXIT_INCOMPLETE
    print(f"wrote {args.out}/report.md, tables.json and plots")
    for claim in tables["claims"]:
        print(f"  {'confirmed' if claim['holds'] else 'NOT confirmed'}: {claim['claim']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
