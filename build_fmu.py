#!/usr/bin/env python3
"""Build the controller, plant and road FMUs: ``python build_fmu.py [--out DIR]`` (default build/fmu/).

Beside them it writes ``SuspensionPreviewLoop.ssp``, the loop as an SSP 1.0 file with the paper's values.
"""

import argparse
import sys
from pathlib import Path

from suspension_preview.errors import SuspensionPreviewError
from suspension_preview.fmi.build import DEFAULT_DIR, build_all
from suspension_preview.fmi.ssp import LOOP_NAME, write_loop
from suspension_preview.scenario import Scenario


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default=str(DEFAULT_DIR), metavar="DIR", help="output folder (default: build/fmu)")
    args = parser.parse_args(argv)
    try:
        paths = build_all(args.out)
        system = write_loop(Path(args.out) / f"{LOOP_NAME}.ssp", Scenario(), paths)
    except SuspensionPreviewError as exc:
        print(f"build_fmu: error: {exc}", file=sys.stderr)
        return 1
    for name, path in paths.items():
        print(f"{name:<11} {path}  (validated)")
    print(f"{'system':<11} {system}  (SSP 1.0, the paper's values)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
