#!/usr/bin/env python3
"""Build the controller, plant and road FMUs: ``python build_fmu.py [--out DIR]`` (default build/fmu/)."""

import argparse
import sys

from suspension_preview.errors import FmuFolderError, SuspensionPreviewError
from suspension_preview.fmi.build import DEFAULT_DIR, build_all


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default=str(DEFAULT_DIR), metavar="DIR", help="output folder (default: build/fmu)")
    args = parser.parse_args(argv)
    try:
        paths = build_all(args.out)
    except SuspensionPreviewError as exc:
        print(f"build_fmu: error: --out: {exc}" if isinstance(exc, FmuFolderError) else f"build_fmu: error: {exc}",
              file=sys.stderr)
        return 2 if isinstance(exc, FmuFolderError) else 1
    except OSError as exc:  # a full disk, a folder that cannot be written
        print(f"build_fmu: error: {exc.strerror or exc}: {exc.filename or args.out}", file=sys.stderr)
        return 1
    for name, path in paths.items():
        print(f"{name:<11} {path}  (validated)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
