"""Command line of the design package.

    python -m design identify DATA.csv [--input-column C] [--output-column C] [--time-column C]
                              [--play N] [--deadzone M] [--skip K] -o model.json
    python -m design check-model model.json DATA.csv [--input-column C] [--output-column C]
    python -m design SPEC [--model model.json] -o design.json
    python -m design tune SPEC [--model model.json] [--evaluations N] -o tuned.toml
    python -m design schema

User errors (bad files, bad data, bad models) print one line on stderr and exit with code 2.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import replace
from pathlib import Path

from sim.records import INPUT_COLUMN, OUTPUT_COLUMN, TIME_COLUMN, read_record

from design.errors import PzcError
from design.pipeline import build_design, design_summary, identify_plant_record, write_design
from design.spec import SPEC_DIR, load_spec, spec_markdown
from design.tuning import tune, tuned_spec_toml
from design.pi_model import DataError, ModelError, PIModel, check_data, default_skip, identify, prediction_error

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

    p = sub.add_parser("tune", help="tune the SMC and PID gains with the same cost and budget")
    p.add_argument("spec", help="design spec (TOML) to start from")
    p.add_argument("--model", help="PI model JSON (default: identify from the plant's identification record)")
    p.add_argument("--evaluations", type=_count(1), default=120, help="cost evaluations per law (default 120)")
    p.add_argument("-o", "--output", required=True, help="spec TOML to write (extends the input spec)")
    p.set_defaults(run=_tune)

    p = sub.add_parser("schema", help="print the spec schema (markdown)")
    p.set_defaults(run=lambda args: print(spec_markdown(), end=""))
    return parser


SUBCOMMANDS = ("identify", "check-model", "tune", "schema")


def _spec_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m design", description="design from a spec (TOML)")
    parser.add_argument("spec", help="design spec (TOML), or a name in design/specs/")
    parser.add_argument("--model", help="PI model JSON (default: identify from the plant's identification record)")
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


def _model_for(args, spec) -> PIModel:
    """The PI model from --model, or identified from the plant's own identification record."""
    if args.model:
        try:
            return PIModel.from_json(Path(args.model).read_text())
        except OSError as exc:
            raise CliError(f"{args.model}: cannot read the model: {exc.strerror}") from None
        except ModelError as exc:
            raise CliError(f"{args.model}: {exc}") from None
    return identify_plant_record(spec)


def _design_from_spec(args) -> None:
    spec = load_spec(args.spec)
    design = build_design(spec, _model_for(args, spec))
    write_design(design, args.output)
    for warning in design["impedance"]["warnings"]:
        print(f"design: warning: {warning}", file=sys.stderr)
    print(json.dumps(design_summary(design)))


def _tune(args) -> None:
    spec = load_spec(args.spec)
    model = _model_for(args, spec)
    results = [tune(spec, model, law, args.evaluations, log=lambda line: print(line, file=sys.stderr))
               for law in ("smc", "pid")]
    base = Path(args.spec).resolve() if Path(args.spec).exists() else (SPEC_DIR / f"{args.spec}.toml")
    out = Path(args.output)
    relative = os.path.relpath(base, out.resolve().parent)
    out.write_text(tuned_spec_toml(relative, results))
    print(json.dumps({r["law"]: {"cost": r["cost"], "start_cost": r["start_cost"], **r["values"]} for r in results}, indent=2))


def main(argv: list[str] | None = None) -> int:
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
