#!/usr/bin/env python3
"""Build the controller, plant and road FMUs.

``python build_fmu.py [--family python|native|all] [--out DIR]``: the pythonfmu family (default,
into build/fmu/), the native C family (into build/fmu-native/: linux64 with gcc, win64 with
x86_64-w64-mingw32-gcc when it is installed, sources/ for any other target) or both. Beside the
pythonfmu FMUs it writes ``SuspensionPreviewLoop.ssp``, the loop as an SSP 1.0 file with the
paper's values.
"""

import argparse
import sys
from pathlib import Path

from suspension_preview.common.errors import FmuFolderError, SuspensionPreviewError
from suspension_preview.core.scenario import Scenario
from suspension_preview.fmi import build, native
from suspension_preview.fmi.ssp import LOOP_NAME, write_loop

#: Family -> (the folder it is built into in a checkout, its builder). ``run`` and the other commands build their
#: own into the per-user cache unless given --fmu-dir.
BUILDERS = {"python": (Path("build") / "fmu", build.build_all),
            "native": (Path("build") / "fmu-native", native.build_all_native)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--family", choices=("python", "native", "all"), default="python",
                        help="which FMUs to build (default: python)")
    parser.add_argument("--out", metavar="DIR",
                        help="output folder (default: build/fmu, native: build/fmu-native; with --family all, "
                             "DIR/python and DIR/native)")
    args = parser.parse_args(argv)
    families = ("python", "native") if args.family == "all" else (args.family,)
    for family in families:
        default_dir, build_family = BUILDERS[family]
        out = default_dir if args.out is None else (f"{args.out}/{family}" if args.family == "all" else args.out)
        try:
            paths = build_family(out)
            system = write_loop(Path(out) / f"{LOOP_NAME}.ssp", Scenario(), paths) if family == "python" else None
        except SuspensionPreviewError as exc:
            print(f"build_fmu: error: --out: {exc}" if isinstance(exc, FmuFolderError) else f"build_fmu: error: {exc}",
                  file=sys.stderr)
            return 2 if isinstance(exc, FmuFolderError) else 1
        except OSError as exc:  # a full disk, a folder that cannot be written
            print(f"build_fmu: error: {exc.strerror or exc}: {exc.filename or out}", file=sys.stderr)
            return 1
        for name, path in paths.items():
            print(f"{family:<6} {name:<11} {path}  (validated)")
        if system is not None:
            print(f"{family:<6} {'system':<11} {system}  (SSP 1.0, the paper's values)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
