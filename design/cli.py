"""Command line of the design package.

    python -m design SPEC --model model.json -o design.json
    python -m design identify DATA.csv [--input-column C] [--output-column C] [--time-column C]
                              [--columns TIME,INPUT,OUTPUT] [--time-unit U] [--input-unit U] [--output-unit U]
                              [--play N] [--deadzone M] [--skip K | --initial-state S]
                              [--validate OTHER.csv] -o model.json
    python -m design check-model model.json DATA.csv [--input-column C] [--output-column C]
    python -m design identify-dynamics RECORD.csv -o dynamics.json [--spec-out stage.toml --stiffness-N-per-m K]
    python -m design schema
    python -m design certificate DESIGN.json

`piezo-fw identify`, `piezo-fw check-model` and `piezo-fw spec-schema` (sim/cli.py) run the same.
User errors (bad files, bad data, bad models) print one line on stderr, `<prog>: error: ...`,
and exit with code 2 (design.errors.run_cli).
The steps that need the reference plant (identification from the plant's own record, simulated
ranges, tuning) are `python -m sim design` and `python -m sim tune`: design/ does not run it.
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

from design.dynamics_cli import add_parser as add_identify_dynamics
from design.errors import DataError, DesignError, ModelError, PzcError, run_cli
from design.pi_identification import INITIAL_STATES, record_prediction
from design.pi_model import PIModel
from design.pi_selection import DEADZONE_CANDIDATES, FOLDS, PLAY_CANDIDATES, identify_by_validation
from design.certificate_text import certificate_line, certificate_markdown
from design.certified_tuning import tune_certified, tuned_toml
from design.pipeline import build_design, design_summary, read_design, write_design
from design.records import (INPUT_COLUMN, INPUT_UNITS, OUTPUT_COLUMN, OUTPUT_UNITS, TIME_COLUMN, TIME_UNITS,
                            read_record, record_warnings)
from design.spec import load_spec, spec_markdown
from design.typed import Design

PROG = "python -m design"


class CliError(PzcError):
    """A user-facing error: its message is printed as is."""


def _count(minimum: int):
    def parse(text: str) -> int:
        value = int(text)
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {value}")
        return value
    return parse


def _columns(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--input-column", default=INPUT_COLUMN, help=f"input column (default {INPUT_COLUMN})")
    parser.add_argument("--output-column", default=OUTPUT_COLUMN, help=f"output column (default {OUTPUT_COLUMN})")
    parser.add_argument("--time-column", default=TIME_COLUMN, help=f"time column (default {TIME_COLUMN})")
    parser.add_argument("--columns", metavar="TIME,INPUT,OUTPUT", type=_column_triple, default=None,
                        help="the three columns at once, each a name or a number counted from 1 (a headerless "
                             "record needs numbers, e.g. 1,2,3); overrides the three options above")
    parser.add_argument("--time-unit", choices=sorted(TIME_UNITS), default=None, help="unit of the time column (default s)")
    parser.add_argument("--input-unit", choices=sorted(INPUT_UNITS), default=None, help="unit of the input column (default V)")
    parser.add_argument("--output-unit", choices=sorted(OUTPUT_UNITS), default=None,
                        help="unit of the output column (default m; raw: an uncalibrated sensor, taken as it is)")
    parser.add_argument("--spec", default=None,
                        help="design spec of the stage: the record's magnitudes are checked against its travel and "
                             "stroke voltage (default: against 1 mm and 1 mV)")


def _column_triple(text: str) -> tuple[str, str, str]:
    parts = [part.strip() for part in text.split(",")]
    if len(parts) != 3 or not all(parts):
        raise argparse.ArgumentTypeError(f"three columns are needed, time,input,output; got {text!r}")
    return tuple(parts)


SUBCOMMANDS = ("identify", "check-model", "identify-dynamics", "schema", "certificate", "tune-certified")


def _subcommand_parser(prog: str) -> argparse.ArgumentParser:
    # The help shows the main form first: it has no subcommand (any first word but these is a spec).
    parser = argparse.ArgumentParser(
        prog=prog, usage=f"%(prog)s SPEC --model MODEL.json -o DESIGN.json\n       %(prog)s {{{','.join(SUBCOMMANDS)}}} ...",
        description="piezo-fw design tools. The main form designs from a spec (TOML, or a name in design/specs/) "
                    "and a PI model (`identify`) into design.json, without the reference plant (`python -m sim design` "
                    "runs it: simulated ranges, identification from the plant's record); its options: %(prog)s SPEC --help.")
    sub = parser.add_subparsers(dest="command", required=True, title="subcommands", prog=prog)  # not the usage above

    p = sub.add_parser("identify", help="fit a modified Prandtl-Ishlinskii model to a record, its orders "
                       "chosen by validation")
    p.add_argument("data", help="record CSV")
    _columns(p)
    p.add_argument("--play", type=_count(1), default=None,
                   help=f"number of play operators (default: chosen by validation among {PLAY_CANDIDATES})")
    p.add_argument("--deadzone", type=_count(0), default=None,
                   help=f"dead zones on each side of zero (default: chosen among {DEADZONE_CANDIDATES})")
    p.add_argument("--folds", type=_count(2), default=FOLDS, help=f"validation blocks (default {FOLDS})")
    state = p.add_mutually_exclusive_group()
    state.add_argument("--skip", type=_count(0), default=None,
                       help="leading samples neither fitted nor scored (0: the record starts at rest)")
    state.add_argument("--initial-state", choices=INITIAL_STATES, default=None,
                       help="how the record's unknown initial state is handled (default: warm-up if it "
                       "is short, else estimated)")
    p.add_argument("--validate", metavar="OTHER.csv", default=None,
                   help="also report the model's prediction error on this record (same columns)")
    p.add_argument("-o", "--out", required=True, help="model JSON to write")
    p.set_defaults(run=_identify)

    p = sub.add_parser("check-model", help="forward-prediction error of a model on another record")
    p.add_argument("model", help="model JSON written by `identify`")
    p.add_argument("data", help="record CSV")
    _columns(p)
    p.set_defaults(run=_check_model)

    add_identify_dynamics(sub)

    p = sub.add_parser("schema", help="print the spec schema (markdown)")
    p.set_defaults(run=lambda args: print(spec_markdown(), end=""))

    p = sub.add_parser("certificate", help="print a design's certificate: per law, the smallest disk, gain and phase "
                       "margins over the corners and where (markdown)")
    p.add_argument("design", help="design JSON with a certificate (python -m sim design SPEC -o FILE)")
    p.set_defaults(run=_certificate)

    p = sub.add_parser("tune-certified", help="tune a law's gains on its linear loops: least low-frequency "
                       "sensitivity with the disk margin held at every corner (design/certified_tuning.py)")
    p.add_argument("spec", help="spec TOML (or a name in design/specs/); the law's values in it are the start")
    p.add_argument("--law", choices=("smc", "pid"), default="smc", help="smc: the [tuned] set (default); pid: [pid]")
    p.add_argument("--evaluations", type=_count(1), default=600, help="objective evaluations (default 600, about "
                   "a second each)")
    p.add_argument("-o", "--out", default=None, help="also write the [tuned] section to this TOML file")
    p.set_defaults(run=_tune_certified)
    return parser


def _tune_certified(args) -> None:
    spec = load_spec(args.spec)
    result = tune_certified(spec, args.law, args.evaluations, log=lambda line: print(line, file=sys.stderr))
    if not result["feasible"]:
        raise DesignError(f"{args.spec}: no {args.law} gains within {result['evaluations']} evaluations holds the disk "
                          f"margin at every corner (best alpha {result['alpha']:.3f}, need "
                          f"{spec.uncertainty.min_disk_margin:g}): narrow [uncertainty] or start elsewhere")
    text = tuned_toml(result, spec, args.law)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text)
    print(text, end="")


def _certificate(args) -> None:
    design = read_design(args.design)
    if design.certificate is None:
        raise CliError(f"{args.design}: no certificate (design it with python -m sim design or python -m design SPEC)")
    print(certificate_markdown(design.certificate, args.design), end="")


ALLOW_UNCERTIFIED_HELP = ("build the design even where a corner of the spec's [uncertainty] has a disk margin below "
                          "uncertainty.min_disk_margin; the certificate and the generated header say so")


def _spec_parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description="design from a spec (TOML) and a PI model, "
                                     f"without the reference plant; other forms: {prog} --help")
    parser.add_argument("spec", help="design spec (TOML), or a name in design/specs/")
    parser.add_argument("--model", required=True, help="PI model JSON (python -m design identify)")
    parser.add_argument("-o", "--out", required=True, help="design JSON to write")
    parser.add_argument("--allow-uncertified", action="store_true", help=ALLOW_UNCERTIFIED_HELP)
    parser.set_defaults(run=_design_from_spec)
    return parser


def _read(args, path=None):
    time, inp, out = args.columns or (args.time_column, args.input_column, args.output_column)
    record = read_record(path or args.data, inp, out, time, time_unit=args.time_unit, input_unit=args.input_unit,
                         output_unit=args.output_unit)
    return record


def _say(args, record, path) -> None:
    """The units assumed and the suspicious magnitudes, on stderr (after the record was usable)."""
    for line in record.assumed:
        print(f"{args.prog}: note: {path}: {line}", file=sys.stderr)
    stage = load_spec(args.spec).stage if args.spec else None
    limits = (stage.travel_um * 1e-6, stage.stroke_voltage_V) if stage else (None, None)
    for line in record_warnings(record, *limits):
        print(f"{args.prog}: warning: {path}: {line}", file=sys.stderr)


def _xy(record):
    return record.input, record.output


def _data_error(args, exc: DataError, path=None) -> CliError:
    names = args.columns[1:] if args.columns else (args.input_column, args.output_column)
    column = dict(zip(("input", "output"), names)).get(exc.column)
    where = f"{path or args.data}: column {column!r}" if column else f"{path or args.data}"
    return CliError(f"{where}: {exc}")


def _identify(args) -> None:
    record = _read(args)
    x, y = record.input, record.output
    other_record = _read(args, args.validate) if args.validate else None
    other = _xy(other_record) if other_record else None
    plays = PLAY_CANDIDATES if args.play is None else (args.play,)
    deadzones = DEADZONE_CANDIDATES if args.deadzone is None else (args.deadzone,)
    try:
        model = identify_by_validation(x, y, plays, deadzones, folds=args.folds, skip=args.skip,
                                       initial_state=args.initial_state,
                                       progress=lambda line: print(line, file=sys.stderr))
    except DataError as exc:
        raise _data_error(args, exc) from None
    fit = dict(model.fit, record=str(args.data), input_column=record.input_name, output_column=record.output_name,
               record_units=record.units)
    if other is not None:
        fit["other_record"] = dict(_prediction(model, other, args, args.validate), record=str(args.validate))
    model = replace(model, fit=fit)
    _say(args, record, args.data)
    if other_record:
        _say(args, other_record, args.validate)
    try:
        Path(args.out).write_text(model.to_json())
    except OSError as exc:
        raise CliError(f"{args.out}: cannot write the model: {exc.strerror}") from None
    print(candidates_table(fit))
    # the same names as the table's columns: the fit's figures and the validation's (the one chosen by)
    summary = {"n_play": fit["n_play"], "n_deadzone": fit["n_deadzone"], "fit_rms_pct": fit["rms_pct"],
               "fit_max_pct": fit["max_pct"], "validation_rms_pct": fit["validation_rms_pct"],
               "validation_max_pct": fit["validation_max_pct"], "chosen_by": "validation_rms_pct",
               "initial_state": fit["initial_state"]["method"], "samples": fit["samples"], "skipped": fit["skipped"]}
    if other is not None:
        summary["other_record"] = {k: fit["other_record"][k] for k in ("record", "rms_pct", "max_pct", "samples", "skipped")}
    print(json.dumps(summary))


def candidates_table(fit: dict) -> str:
    """The selection's candidates as a text table, the chosen row marked, and the reason.

    Parameters
    ----------
    fit : dict
        A model's `fit` (design.pi_selection.identify_by_validation).

    Returns
    -------
    str
        Lines: plays, dead zones, weights, smoothing, fit and validation RMS and max (% of range).
    """
    selection = fit["selection"]
    if not selection["candidates"]:
        return f"chosen: {selection['reason']}"
    chosen = selection["chosen"]
    lines = ["plays  dead zones  weights  smoothing  fit_rms_pct  validation_rms_pct  validation_max_pct"]
    for row in selection["candidates"]:
        mark = " <- chosen" if (row["n_play"], row["n_deadzone"]) == (chosen["n_play"], chosen["n_deadzone"]) else ""
        lines.append(f"{row['n_play']:5d}  {row['n_deadzone']:10d}  {row['weights']:7d}  {row['smoothing']:9.0e}  "
                     f"{row['fit_rms_pct']:11.3f}  {row['validation_rms_pct']:18.3f}  {row['validation_max_pct']:18.3f}{mark}")
    lines.append(f"chosen: {selection['reason']}")
    return "\n".join(lines)


def _prediction(model: PIModel, xy, args, path) -> dict:
    try:
        return record_prediction(model, *xy)
    except DataError as exc:
        raise _data_error(args, exc, path) from None


def _check_model(args) -> None:
    try:
        text = Path(args.model).read_text()
    except OSError as exc:
        raise CliError(f"{args.model}: cannot read the model: {exc.strerror}") from None
    try:
        model = PIModel.from_json(text)
    except ModelError as exc:
        raise CliError(f"{args.model}: {exc}") from None
    # Same rule as the fit: the warm-up from the unknown pre-record state is left out if short.
    record = _read(args)
    errors = _prediction(model, _xy(record), args, args.data)
    _say(args, record, args.data)
    print(json.dumps({k: errors[k] for k in ("rms_pct", "max_pct", "samples", "skipped")}))


def read_model(path: str) -> PIModel:
    """A PI model JSON file (python -m design identify); CliError names the file.

    Parameters
    ----------
    path : str
        Model JSON file.

    Returns
    -------
    PIModel
        The validated model.
    """
    try:
        return PIModel.from_json(Path(path).read_text())
    except OSError as exc:
        raise CliError(f"{path}: cannot read the model: {exc.strerror}") from None
    except ModelError as exc:
        raise CliError(f"{path}: {exc}") from None


def report_design(design: Design, path: str, prog: str = PROG) -> None:
    """Write design.json, its warnings on stderr and its one-line summary on stdout.

    Parameters
    ----------
    design : Design
        The typed design (`design.pipeline.build_design`).
    path : str
        design.json to write; missing folders are made.
    prog : str
        Program name that prefixes each warning line.
    """
    write_design(design, path)
    for warning in design.impedance.warnings:
        print(f"{prog}: warning: {warning}", file=sys.stderr)
    certificate = design.certificate
    if certificate and certificate["built_uncertified"]:
        print(f"{prog}: warning: built uncertified (--allow-uncertified): {certificate_line(certificate)}", file=sys.stderr)
    print(json.dumps(design_summary(design)))


def _design_from_spec(args) -> None:
    design = build_design(load_spec(args.spec), read_model(args.model), certify=True,
                          allow_uncertified=args.allow_uncertified)
    report_design(design, args.out, prog=args.prog)


def main(argv: list[str] | None = None, prog: str = PROG) -> int:
    """Run `python -m design` with the given arguments.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments without the program name; `sys.argv[1:]` if None.
    prog : str
        The program's name in usage and error lines ("piezo-fw" from sim/cli.py).

    Returns
    -------
    int
        Exit status: 0, or 2 after a user error (printed on stderr as one line, `<prog>: error: ...`).
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    # Known subcommands (and help) go to the subcommand parser; anything else is a spec path.
    if argv and argv[0] not in SUBCOMMANDS and argv[0] not in ("-h", "--help"):
        args = _spec_parser(prog).parse_args(argv)
        args.prog = prog
    else:
        args = _subcommand_parser(prog).parse_args(argv)
        args.prog = f"{prog} {args.command}"  # as argparse names the subcommand in its own errors
    return run_cli(args.prog, lambda: args.run(args))
