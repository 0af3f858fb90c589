"""`python -m design identify-dynamics RECORD -o dynamics.json [--spec-out stage.toml ...]`.

RECORD is a time record (the columns `design identify` takes) or a measured frequency response
(a CSV whose header has `frequency_Hz`). Registered by design/cli.py; the work is in
design/dynamics.py (estimate, fit) and design/dynamics_report.py (dynamics.json, the spec fragment).
"""
from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

from design.dynamics import MAX_MODES, DynamicsError, estimate_response, identify_dynamics, read_frequency_response
from design.dynamics_report import WIDEN, dynamics_json, parameters, spec_fragment, stage_from_first_mode
from design.errors import RecordError
from design.records import INPUT_COLUMN, OUTPUT_COLUMN, TIME_COLUMN


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def add_parser(sub) -> None:
    """Add the `identify-dynamics` subcommand to a subparsers object.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        design/cli.py's subcommands.
    """
    p = sub.add_parser("identify-dynamics", help="modes, delay and their uncertainty from a sweep record or a "
                       "measured frequency response -> dynamics.json (and a [stage]/[uncertainty] spec fragment)")
    p.add_argument("record", help="time record CSV (time, input, output columns), or a frequency response CSV "
                   "(frequency_Hz, then re,im or magnitude_dB,phase_deg, optional coherence)")
    p.add_argument("--input-column", default=INPUT_COLUMN, help=f"time record: input column (default {INPUT_COLUMN})")
    p.add_argument("--output-column", default=OUTPUT_COLUMN, help=f"time record: output column (default {OUTPUT_COLUMN})")
    p.add_argument("--time-column", default=TIME_COLUMN, help=f"time record: time column (default {TIME_COLUMN})")
    p.add_argument("--segment", type=int, default=None, help="time record: Welch segment length in samples "
                   "(default: the longest power of two giving 8 segments, at most 8192)")
    p.add_argument("--sample-time-s", type=_positive, default=None, help="frequency response: the controller's sample "
                   "time (s), for delay_samples (a time record gives its own). The response is taken as continuous")
    p.add_argument("--band-Hz", type=_positive, nargs=2, metavar=("LOW", "HIGH"), default=None,
                   help="fit only this band (Hz); default every point of squared coherence >= 0.5")
    p.add_argument("--max-modes", type=int, default=MAX_MODES, help=f"most modes tried (default {MAX_MODES})")
    p.add_argument("--widen", type=_positive, default=WIDEN,
                   help=f"the spec's ranges: the 95 %% intervals' half-widths times this (default {WIDEN:g})")
    p.add_argument("-o", "--out", required=True, help="dynamics JSON to write")
    p.add_argument("--spec-out", default=None, help="also write the spec fragment [stage] and [uncertainty] (TOML)")
    given = p.add_mutually_exclusive_group()
    given.add_argument("--stiffness-N-per-m", type=_positive, default=None, help="the stage's stiffness k (N/m), "
                       "from a datasheet: m and b follow from the first mode")
    given.add_argument("--mass-kg", type=_positive, default=None, help="or its moving mass m (kg): k and b follow")
    p.set_defaults(run=run)


def _is_frequency_response(path: Path) -> bool:
    if not path.is_file():
        raise RecordError(f"{path}: no such record file")
    with path.open(newline="") as handle:
        for line in handle:
            if line.strip() and not line.lstrip().startswith("#"):
                return "frequency_Hz" in [name.strip() for name in next(csv.reader([line]))]
    raise RecordError(f"{path}: empty record (no header row)")


def run(args) -> None:
    """Identify the dynamics of args.record and write dynamics.json (and the spec fragment).

    Parameters
    ----------
    args : argparse.Namespace
        The subcommand's options (`add_parser`).
    """
    if args.spec_out and args.stiffness_N_per_m is None and args.mass_kg is None:
        raise DynamicsError("--spec-out needs the stage's stiffness (--stiffness-N-per-m) or its mass (--mass-kg)")
    path = Path(args.record)
    if _is_frequency_response(path):
        response = read_frequency_response(path, args.sample_time_s)
    else:
        response = estimate_response(path, args.input_column, args.output_column, args.time_column, args.segment)
    fit, candidates, mask = identify_dynamics(response, args.band_Hz, args.max_modes)
    dynamics = dynamics_json(fit, candidates, response, mask, args.widen)
    if args.spec_out:
        stage = stage_from_first_mode(parameters(fit), args.stiffness_N_per_m, args.mass_kg, args.widen)
        dynamics["stage"] = stage
        _write(args.spec_out, spec_fragment(dynamics, stage, path.name), "the spec fragment")
    _write(args.out, json.dumps(dynamics, indent=2) + "\n", "the dynamics")
    print(json.dumps({"modes": dynamics["modes"], "delay_s": dynamics["delay_s"], "lag_Hz": dynamics["lag_Hz"],
                      "fit": {k: dynamics["fit"][k] for k in ("relative_rms", "band_Hz", "points")}}))


def _write(path: str, text: str, what: str) -> None:
    try:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(text)
    except OSError as exc:
        raise DynamicsError(f"{path}: cannot write {what}: {exc.strerror}") from None
