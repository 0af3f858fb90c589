"""python -m codegen DESIGN.json -o DIR [--flavour fixed|double|both]"""
from __future__ import annotations

import argparse
import sys

from design.pipeline import read_design

from .generate import CodegenError, generate


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m codegen", description="design.json -> C99 firmware")
    parser.add_argument("design", help="design JSON (python -m design SPEC -o FILE)")
    parser.add_argument("-o", "--out", required=True, help="output folder for the C sources")
    parser.add_argument("--flavour", choices=("fixed", "double", "both"), default="both")
    args = parser.parse_args(argv)
    flavours = ("fixed", "double") if args.flavour == "both" else (args.flavour,)
    try:
        for path in generate(read_design(args.design), args.out, flavours):
            print(path)
    except (CodegenError, ValueError) as err:
        print(f"codegen: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
