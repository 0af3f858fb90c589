"""python -m codegen DESIGN.json [-o DIR] [--flavour fixed|double|both] [--fmu FILE.fmu] [--package DIR]"""
from __future__ import annotations

import argparse
import sys

from design.pipeline import read_design

from .generate import CodegenError, generate


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m codegen", description="design.json -> C99 firmware")
    parser.add_argument("design", help="design JSON (python -m design SPEC -o FILE)")
    parser.add_argument("-o", "--out", help="output folder for the C sources (required unless --fmu or --package)")
    parser.add_argument("--flavour", choices=("fixed", "double", "both"), default="both")
    # Issue 7: deliverables for target tools (codegen/fmu.py, codegen/package.py).
    parser.add_argument("--fmu", metavar="PATH", help="also write an FMI 2.0 co-simulation FMU of the fixed-point step")
    parser.add_argument("--package", metavar="DIR",
                        help="also write the integration package (sources, runtime header, README, CMake, make)")
    args = parser.parse_args(argv)
    if not (args.out or args.fmu or args.package):
        parser.error("give -o DIR, --fmu PATH or --package DIR")
    flavours = ("fixed", "double") if args.flavour == "both" else (args.flavour,)
    try:
        design = read_design(args.design)
        if args.out:
            for path in generate(design, args.out, flavours):
                print(path)
        if args.fmu:
            from .fmu import build_fmu

            print(build_fmu(design, args.fmu))
        if args.package:
            from .package import write_package

            for path in write_package(design, args.package):
                print(path)
    except (CodegenError, ValueError) as err:
        print(f"codegen: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
