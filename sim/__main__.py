"""Command line: python -m sim {openloop,record} SCENARIO ..."""
from __future__ import annotations

import argparse
import json
import sys

from design.errors import PzcError

from .scenario import load_scenario


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sim", description="piezo-fw reference plant and experiments")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("openloop", help="run an open-loop experiment: CSV and PNG figures")
    p.add_argument("scenario", help="scenario TOML file (or a name in sim/scenarios/)")
    p.add_argument("--out", required=True, help="output folder")
    p = sub.add_parser("record", help="write an identification record time_s,input_V,displacement_m")
    p.add_argument("scenario")
    p.add_argument("--out", required=True, help="output CSV file")
    p = sub.add_parser("run", help="closed loop: a controller from a design against the plant")
    p.add_argument("--design", required=True, help="design JSON (python -m design SPEC -o FILE)")
    p.add_argument("--scenario", required=True, help="scenario TOML file (or a name in sim/scenarios/)")
    p.add_argument("--controller", required=True, help="smc-fixed, smc-float, pid-fixed, pid-float (or *-bittrue)")
    p.add_argument("--library", help="firmware shared library for *-fixed (default build/libpzc.so)")
    p.add_argument("--out", required=True, help="output folder: metrics.json and figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p = sub.add_parser("report", help="Table 2 and figures: four controllers on table2 and fig11")
    p.add_argument("--design", required=True)
    p.add_argument("--library", required=True, help="firmware shared library (make firmware)")
    p.add_argument("--out", required=True)
    p.add_argument("--workers", type=int, default=2)
    sub.add_parser("schema", help="print the scenario schema (markdown)")
    args = parser.parse_args(argv)
    try:
        if args.command == "schema":
            from .schema_doc import schema_markdown
            print(schema_markdown(), end="")
        elif args.command == "openloop":
            from .openloop import run_openloop
            run_openloop(load_scenario(args.scenario), args.out)
        elif args.command == "run":
            from .run import run_command
            metrics = run_command(args.design, args.scenario, args.controller, args.out, progress=not args.quiet,
                                  library=args.library)
            print(json.dumps(metrics, indent=2))
        elif args.command == "report":
            from .report import build_report
            build_report(args.design, args.library, args.out, args.workers)
        elif args.command == "record":
            from .openloop import record
            print(record(load_scenario(args.scenario), args.out))
    except (PzcError, FileNotFoundError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
