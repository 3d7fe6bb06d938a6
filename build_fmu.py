#!/usr/bin/env python3
"""Build the FMUs of the components into fmus/.

    python build_fmu.py                 # every component that is not up to date
    python build_fmu.py Inertia GearMesh
    python build_fmu.py --force --out /tmp/fmus
    python build_fmu.py --list
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tracdyn.builder import BuildError, build_fmu, exports_by_name
from tracdyn.dsl import ModelError

ROOT = Path(__file__).resolve().parent


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("names", nargs="*", help="FMU names to build (default: all)")
    parser.add_argument("--out", default=str(ROOT / "fmus"), help="output folder (default fmus/)")
    parser.add_argument("--force", action="store_true", help="rebuild even if up to date")
    parser.add_argument("--list", action="store_true", help="list the exports and exit")
    args = parser.parse_args(argv)

    try:
        exports = list(exports_by_name(None if args.list else args.names or None).values())
    except (ModelError, BuildError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.list:
        for e in exports:
            print(f"{e.name:24s} {e.component.__module__}")
        return 0

    failed = []
    for export in exports:
        try:
            result = build_fmu(export, args.out, force=args.force)
        except BuildError as exc:
            failed.append(export.name)
            print(f"FAILED  {export.name} ({export.component.__module__}):\n{exc}", file=sys.stderr)
            continue
        except ModelError as exc:
            failed.append(export.name)
            print(f"FAILED  {export.name} ({export.component.__module__}): model error:\n{exc}",
                  file=sys.stderr)
            continue
        label = "built     " if result.status == "built" else "up to date"
        print(f"{label} {result.path}  ({result.seconds:.1f} s)")
    if failed:
        print(f"{len(failed)} of {len(exports)} FMUs failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
