"""python -m codegen DESIGN.json [-o DIR | --check DIR] [--flavour fixed|double|float|both|all] [--fmu FILE.fmu] [--package DIR]"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from codegen.fmu import build_fmu
from codegen.generate import FLAVOURS, generate, render
from codegen.package import write_package
from design.errors import run_cli
from design.pipeline import read_design
from design.provenance import check_derived
from design.typed import Design


def stale_files(design: Design, folder: str | Path, flavours) -> list[str]:
    """Names of the files in `folder` that differ from what the design generates (or are missing)."""
    folder = Path(folder)
    stale = []
    for flavour in flavours:
        for name, text in render(design, flavour).items():
            path = folder / name
            if not path.is_file() or path.read_text() != text:
                stale.append(name)
    return stale


def main(argv=None, prog: str = "python -m codegen") -> int:
    """Run `python -m codegen` (module docstring); `prog` names it in usage and error lines.

    Returns 0, 1 when --check finds stale files, 2 after a user error (`<prog>: error: ...`).
    """
    parser = argparse.ArgumentParser(prog=prog, description="design.json -> C99 firmware")
    parser.add_argument("design", help="design JSON (python -m design SPEC -o FILE)")
    parser.add_argument("-o", "--out", help="output folder for the C sources (required unless --fmu or --package)")
    parser.add_argument("--check", metavar="DIR",
                        help="write nothing; fail (exit 1) if the C sources in DIR differ from what the design generates")
    parser.add_argument("--flavour", choices=("fixed", "double", "float", "both", "all"), default="all",
                        help="all (default): fixed, double and float; both: fixed and double")
    # Issue 7: deliverables for target tools (codegen/fmu.py, codegen/package.py).
    parser.add_argument("--fmu", metavar="PATH", help="also write an FMI 2.0 co-simulation FMU of the fixed-point step")
    parser.add_argument("--package", metavar="DIR",
                        help="also write the integration package (sources, runtime header, README, CMake, make)")
    args = parser.parse_args(argv)
    if not (args.out or args.check or args.fmu or args.package):
        parser.error("give -o DIR, --check DIR, --fmu PATH or --package DIR")
    if args.out and args.check:
        parser.error("-o and --check exclude each other")
    flavours = {"both": ("fixed", "double"), "all": FLAVOURS}.get(args.flavour, (args.flavour,))
    return run_cli(prog, lambda: _run(args, flavours, prog))


def _run(args, flavours, prog: str) -> int:
    design = read_design(args.design)
    check_derived(design, args.design)  # an edited field would be ignored by the firmware: refuse
    if args.check:
        stale = stale_files(design, args.check, flavours)
        if stale:
            print(f"{prog}: {args.check} is stale: {', '.join(stale)} differ from what {args.design} generates; "
                  "regenerate (make firmware) and commit", file=sys.stderr)
            return 1
        print(f"{args.check}: up to date with {args.design}")
    if args.out:
        for path in generate(design, args.out, flavours):
            print(path)
    if args.fmu:
        print(build_fmu(design, args.fmu))
    if args.package:
        for path in write_package(design, args.package):
            print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
