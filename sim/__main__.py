"""Command line of the plant side: python -m sim {openloop,record,design,tune,robustness,run,report,campaign,schema} ...

`design` and `tune` are the design steps that need the reference plant: the PI model identified
from the plant's own record (unless --model gives one), the simulated ranges, the tuning runs.
`piezo-fw COMMAND` (sim/cli.py) runs the same subcommands (`schema` as `scenario-schema`).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from design.cli import ALLOW_UNCERTIFIED_HELP, read_model, report_design
from design.errors import run_cli
from design.spec import SPEC_DIR, load_spec
from sim.experiments.campaign import run_campaign
from sim.experiments.openloop import record, run_openloop
from sim.experiments.report import build_report
from sim.experiments.run import CONTROLLER_NAMES, run_command
from sim.loop.plant_design import design_from_spec, plant_notes
from sim.loop.robustness import report_markdown, robustness_report
from sim.loop.tuning import tune_both, tuned_spec_toml
from sim.plant.identification import identify_plant_record
from sim.plant.scenario import load_scenario
from sim.plant.schema_doc import schema_markdown


def _count(minimum: int):
    def parse(text: str) -> int:
        value = int(text)
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {value}")
        return value
    return parse


def _model(args, spec):
    return read_model(args.model) if args.model else identify_plant_record(spec)


def _tune(args) -> None:
    spec = load_spec(args.spec)
    model = _model(args, spec)
    laws = ("smc", "pid") if args.law == "both" else (args.law,)
    results = tune_both(spec, model, args.evaluations, ensemble=args.ensemble,
                        log=lambda line: print(line, file=sys.stderr, flush=True), laws=laws)
    base = Path(args.spec).resolve() if Path(args.spec).exists() else (SPEC_DIR / f"{args.spec}.toml")
    out = Path(args.out)
    relative = os.path.relpath(base, out.resolve().parent)
    out.write_text(tuned_spec_toml(relative, results))
    print(json.dumps({r["law"]: {k: r[k] for k in ("cost", "worst", "start_cost", "budget", "evaluations", "runs",
                                                   "refused", "at_bounds", "members", "values", "margins", "member_margins") if k in r}
                      for r in results}, indent=2))


def _robustness(args) -> None:
    reports = {}
    for item in args.specs:
        label, _, name = item.rpartition("=")
        spec = load_spec(name)
        reports[label or Path(name).stem] = robustness_report(spec, _model(args, spec))
    text = report_markdown(reports)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "robustness.json").write_text(json.dumps(reports, indent=2) + "\n")
        (out / "robustness.md").write_text(text)
    print(text, end="")


def _parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description="piezo-fw reference plant and experiments")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("openloop", help="run an open-loop experiment: CSV and PNG figures")
    p.add_argument("scenario", help="scenario TOML file (or a name in sim/plant/scenarios/)")
    p.add_argument("-o", "--out", required=True, help="output folder")
    p = sub.add_parser("record", help="write an identification or sweep record time_s,input_V,displacement_m (scenario identification, sweep, ...)")
    p.add_argument("scenario")
    p.add_argument("-o", "--out", required=True, help="output CSV file")
    p = sub.add_parser("design", help="design from a spec on the reference plant (identification, simulated ranges)")
    p.add_argument("spec", help="design spec (TOML), or a name in design/specs/")
    p.add_argument("--model", help="PI model JSON (default: identify from the plant's identification record)")
    p.add_argument("-o", "--out", required=True, help="design JSON to write")
    p.add_argument("--allow-uncertified", action="store_true", help=ALLOW_UNCERTIFIED_HELP)
    p = sub.add_parser("tune", help="tune the SMC and PID gains with the same cost and budget (PID: margins >= 45 deg, 6 dB)")
    p.add_argument("spec", help="design spec (TOML) to start from")
    p.add_argument("--model", help="PI model JSON (default: identify from the plant's identification record)")
    p.add_argument("--evaluations", type=_count(1), default=120, help="cost evaluations per law (default 120)")
    p.add_argument("--ensemble", action=argparse.BooleanOptionalAction, default=True,
                   help="average the cost over the nominal plant and the 8 perturbed plants of "
                        "sim/loop/ensemble.py (default); --no-ensemble: the nominal plant alone")
    p.add_argument("--law", choices=("both", "smc", "pid"), default="both",
                   help="tune both laws (default), or one with the same budget (to redo one law's run)")
    p.add_argument("-o", "--out", required=True, help="spec TOML to write (extends the input spec)")
    p = sub.add_parser("robustness", help="both laws of one or more specs on the nominal plant, the tuning ensemble "
                                          "and the held-out plants: tracking, PID margins, SMC sliding and Theorem 1")
    p.add_argument("specs", nargs="+", help="specs to compare, each SPEC or LABEL=SPEC (e.g. old=nominal new=default)")
    p.add_argument("--model", help="PI model JSON (default: identify from the plant's identification record)")
    p.add_argument("-o", "--out", help="folder for robustness.json and robustness.md (default: print only)")
    p = sub.add_parser("run", help="closed loop: a controller from a design against the plant")
    p.add_argument("--design", required=True, help="design JSON (python -m sim design SPEC -o FILE)")
    p.add_argument("--scenario", required=True, help="scenario TOML file (or a name in sim/plant/scenarios/)")
    p.add_argument("--controller", required=True, help=", ".join(CONTROLLER_NAMES))
    p.add_argument("--library", help="firmware shared library for *-fixed, *-double and *-float32 (default build/libpzc.so)")
    p.add_argument("-o", "--out", required=True, help="output folder: metrics.json and figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p = sub.add_parser("report", help="Table 2 and figures: four controllers on table2 and fig11")
    p.add_argument("--design", required=True)
    p.add_argument("--library", required=True, help="firmware shared library (make firmware)")
    p.add_argument("-o", "--out", required=True, help="output folder: Table 2 and the figures")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--campaign", help="a campaign's output folder: its summary becomes the robustness section")
    p = sub.add_parser("campaign", help="Monte Carlo robustness campaign over plant uncertainty, on Dask distributed")
    p.add_argument("campaign", help="campaign TOML file (or a name in sim/campaigns/, e.g. robustness)")
    p.add_argument("--design", required=True, help="design JSON of the controllers")
    p.add_argument("--library", help="firmware shared library for the *-fixed, *-double and *-float32 controllers")
    p.add_argument("--controllers", default="smc-fixed,pid-fixed",
                   help="comma-separated law-flavour names (smc-fixed, pid-fixed, smc-float, pid-float, smc-double, pid-double, "
                        "smc-float32, pid-float32), or NAME=law-flavour@DESIGN.json,LIBRARY.so (default smc-fixed,pid-fixed)")
    p.add_argument("-o", "--out", required=True, help="output folder (rerun with the same folder to resume)")
    p.add_argument("--draws", type=_count(1), help="number of draws (default: the file's)")
    p.add_argument("--duration", type=float, help="run length in s (default: the base scenario's)")
    p.add_argument("--scheduler", help="tcp://HOST:PORT of a Dask scheduler (default DASK_SCHEDULER_ADDRESS, "
                                       "else an embedded LocalCluster)")
    p.add_argument("--workers", type=_count(1), help="worker processes of the embedded cluster (default: one per core); "
                                                     "with --scheduler, workers to wait for")
    p.add_argument("--retry-failed", action="store_true", help="run the stored failed runs again")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    sub.add_parser("schema", help="print the scenario schema (markdown)")
    return parser


def _dispatch(args) -> None:
    if args.command == "schema":
        print(schema_markdown(), end="")
    elif args.command == "openloop":
        run_openloop(load_scenario(args.scenario), args.out)
    elif args.command == "run":
        metrics = run_command(args.design, args.scenario, args.controller, args.out, progress=not args.quiet,
                              library=args.library, warn=lambda line: print(f"{args.prog}: {line}", file=sys.stderr))
        print(json.dumps(metrics, indent=2))
    elif args.command == "campaign":
        run_campaign(args.campaign, args.design, args.library, args.controllers, args.out, draws=args.draws,
                     duration_s=args.duration, scheduler=args.scheduler, workers=args.workers,
                     progress=not args.quiet, retry_failed=args.retry_failed,
                     log=lambda line: print(line, file=sys.stderr))
    elif args.command == "report":
        build_report(args.design, args.library, args.out, args.workers, campaign_dir=args.campaign)
    elif args.command == "record":
        print(record(load_scenario(args.scenario), args.out))
    elif args.command == "design":
        spec = load_spec(args.spec)
        for line in plant_notes(spec, identified=not args.model):
            print(f"{args.prog}: {line}", file=sys.stderr)
        design = design_from_spec(spec, _model(args, spec), certify=True, allow_uncertified=args.allow_uncertified)
        report_design(design, args.out, prog=args.prog)
    elif args.command == "tune":
        _tune(args)
    elif args.command == "robustness":
        _robustness(args)


def main(argv=None, prog: str = "python -m sim") -> int:
    """Run `python -m sim` with the given arguments.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments without the program name; `sys.argv[1:]` if None.
    prog : str
        The program's name in usage and error lines ("piezo-fw" from sim/cli.py).

    Returns
    -------
    int
        0; 2 after a user error (one line, `<prog> <command>: error: ...`); 130 after an
        interrupted campaign.
    """
    args = _parser(prog).parse_args(argv)
    args.prog = f"{prog} {args.command}"  # as argparse names the subcommand in its own errors
    try:
        return run_cli(args.prog, lambda: _dispatch(args), catch=(FileNotFoundError,))
    except KeyboardInterrupt:
        if args.command != "campaign":
            raise
        print(f"interrupted: the finished runs are in {args.out}/rows.jsonl; the same command resumes", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
