"""Command line of the design package.

    python -m design identify DATA.csv [--input-column C] [--output-column C] [--time-column C]
                              [--play N] [--deadzone M] [--skip K] -o model.json
    python -m design check-model model.json DATA.csv [--input-column C] [--output-column C]
    python -m design SPEC --model model.json -o design.json
    python -m design schema

User errors (bad files, bad data, bad models) print one line on stderr and exit with code 2.
The steps that need the reference plant (identification from the plant's own record, simulated
ranges, tuning) are `python -m sim design` and `python -m sim tune`: design/ does not run it.
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

from design.errors import PzcError
from design.pi_model import DataError, ModelError, PIModel, check_data, default_skip, identify, prediction_error
from design.pipeline import build_design, design_summary, write_design
from design.records import INPUT_COLUMN, OUTPUT_COLUMN, TIME_COLUMN, read_record
from design.spec import load_spec, spec_markdown

EXIT_USAGE = 2


class CliError(Exception):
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


def _subcommand_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m design", description="piezo-fw design tools")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("identify", help="fit a modified Prandtl-Ishlinskii model to a record")
    p.add_argument("data", help="record CSV")
    _columns(p)
    p.add_argument("--play", type=_count(1), default=10, help="number of play operators (default 10)")
    p.add_argument("--deadzone", type=_count(0), default=3, help="dead zones on each side of zero (default 3)")
    p.add_argument("--skip", type=_count(0), default=None,
                   help="leading samples left out of the fit (default: the warm-up, if short)")
    p.add_argument("-o", "--output", required=True, help="model JSON to write")
    p.set_defaults(run=_identify)

    p = sub.add_parser("check-model", help="forward-prediction error of a model on another record")
    p.add_argument("model", help="model JSON written by `identify`")
    p.add_argument("data", help="record CSV")
    _columns(p)
    p.set_defaults(run=_check_model)

    p = sub.add_parser("schema", help="print the spec schema (markdown)")
    p.set_defaults(run=lambda args: print(spec_markdown(), end=""))
    return parser


SUBCOMMANDS = ("identify", "check-model", "schema")


def _spec_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m design", description="design from a spec (TOML)")
    parser.add_argument("spec", help="design spec (TOML), or a name in design/specs/")
    parser.add_argument("--model", required=True, help="PI model JSON (python -m design identify)")
    parser.add_argument("-o", "--output", required=True, help="design JSON to write")
    parser.set_defaults(run=_design_from_spec)
    return parser


def _read(args):
    record = read_record(args.data, args.input_column, args.output_column, args.time_column)
    return record.input, record.output


def _data_error(args, exc: DataError) -> CliError:
    column = {"input": args.input_column, "output": args.output_column}.get(exc.column)
    where = f"{args.data}: column {column!r}" if column else f"{args.data}"
    return CliError(f"{where}: {exc}")


def _identify(args) -> None:
    x, y = _read(args)
    try:
        model = identify(x, y, args.play, args.deadzone, skip=args.skip)
    except DataError as exc:
        raise _data_error(args, exc) from None
    fit = dict(model.fit, record=str(args.data), input_column=args.input_column, output_column=args.output_column)
    model = replace(model, fit=fit)
    try:
        Path(args.output).write_text(model.to_json())
    except OSError as exc:
        raise CliError(f"{args.output}: cannot write the model: {exc.strerror}") from None
    print(json.dumps({k: fit[k] for k in ("rms_pct", "max_pct", "samples", "skipped")}))


def _check_model(args) -> None:
    try:
        text = Path(args.model).read_text()
    except OSError as exc:
        raise CliError(f"{args.model}: cannot read the model: {exc.strerror}") from None
    try:
        model = PIModel.from_json(text)
    except ModelError as exc:
        raise CliError(f"{args.model}: {exc}") from None
    x, y = _read(args)
    try:
        check_data(x, y)
    except DataError as exc:
        raise _data_error(args, exc) from None
    # Same rule as the fit: a short transient from the unknown pre-record state is left out.
    errors = prediction_error(model, x, y, default_skip(x))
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


def report_design(design: dict, path: str, prog: str = "design") -> None:
    """Write design.json, its warnings on stderr and its one-line summary on stdout.

    Parameters
    ----------
    design : dict
        The design (design.json's content, `design.pipeline.build_design`).
    path : str
        design.json to write; missing folders are made.
    prog : str
        Program name that prefixes each warning line.
    """
    write_design(design, path)
    for warning in design["impedance"]["warnings"]:
        print(f"{prog}: warning: {warning}", file=sys.stderr)
    print(json.dumps(design_summary(design)))


def _design_from_spec(args) -> None:
    report_design(build_design(load_spec(args.spec), read_model(args.model)), args.output)


def main(argv: list[str] | None = None) -> int:
    """Run `python -m design` with the given arguments.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments without the program name; `sys.argv[1:]` if None.

    Returns
    -------
    int
        Exit status: 0, or 2 after a user error (printed on stderr as one line).
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    # Known subcommands (and help) go to the subcommand parser; anything else is a spec path.
    if argv and argv[0] not in SUBCOMMANDS and argv[0] not in ("-h", "--help"):
        args = _spec_parser().parse_args(argv)
    else:
        args = _subcommand_parser().parse_args(argv)
    try:
        args.run(args)
    except (CliError, PzcError) as exc:
        print(f"design: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    return 0
