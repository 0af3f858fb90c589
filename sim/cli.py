"""`piezo-fw COMMAND ...`: the one command line over every tool of the project.

Each command is an existing main (`python -m design`, `python -m sim`, `python -m codegen`,
codegen.build, codegen.a2l, the verification tools, the campaign benchmark), run with the rest of
the arguments and named `piezo-fw COMMAND` in its usage and error lines. Every command that
writes takes -o/--out; a user error prints `piezo-fw COMMAND: error: ...` and exits with 2
(design.errors.run_cli). The mains are imported when their command runs: `piezo-fw --help`
loads none of them.

It lives in sim, the top import layer, since it reaches every package (pyproject.toml's contract).
"""
from __future__ import annotations

import argparse
import importlib
import sys

PROG = "piezo-fw"

# name: (module whose main runs it, its subcommand or None, one line for --help). The modules'
# subcommand mains (design.cli, sim.__main__) take the subcommand as their first argument.
COMMANDS = {
    "record": ("sim.__main__", "record", "write an identification record of the reference plant (CSV)"),
    "identify": ("design.cli", "identify", "fit a PI hysteresis model to a record, its orders chosen by validation"),
    "check-model": ("design.cli", "check-model", "forward-prediction error of a PI model on another record"),
    "identify-dynamics": ("design.cli", "identify-dynamics", "modes, delay and their uncertainty from a sweep record or a frequency response"),
    "design": ("sim.__main__", "design", "design.json from a spec on the reference plant (identification, simulated ranges)"),
    "tune": ("sim.__main__", "tune", "tune the SMC and PID gains with the same cost and budget -> a spec"),
    "robustness": ("sim.__main__", "robustness", "both laws of one or more specs on the nominal, ensemble and held-out plants"),
    "codegen": ("codegen.__main__", None, "design.json -> C99 firmware (also --check, --fmu, --package)"),
    "compile": ("codegen.build", None, "compile generated C into a shared library with the strict flags"),
    "a2l": ("codegen.a2l", None, "design.json + linked ELF -> A2L file"),
    "openloop": ("sim.__main__", "openloop", "an open-loop experiment of the plant: CSV and figures"),
    "run": ("sim.__main__", "run", "closed loop: one controller of a design against the plant, metrics and figures"),
    "campaign": ("sim.__main__", "campaign", "Monte Carlo robustness campaign over plant uncertainty, on Dask"),
    "report": ("sim.__main__", "report", "Table 2 and the figures, the firmware in the loop"),
    "verify": ("sim.verification.verify", None, "target verification: bit-exact on every build and target, sanitizers, "
                                                "static analysis"),
    "fuzz": ("sim.verification.fuzz", None, "libFuzzer alone on the committed firmware"),
    "bench": ("sim.verification.bench", None, "benchmarks: plant, closed loop, firmware instructions, identification"),
    "dynamics-truth": ("sim.experiments.dynamics_truth", None, "identify-dynamics on random plants' sweeps against their truth"),
    "campaign-bench": ("sim.experiments.campaign_bench", None, "benchmark of the campaign on Dask and a process pool"),
    "m4-cost": ("sim.verification.m4_cost", None, "Cortex-M4 instructions per step, executed in Unicorn"),
    "m4-figures": ("sim.verification.m4_figures", None, "Cortex-M4 figures of the step for the package README"),
    "a2l-image": ("sim.verification.a2l_image", None, "the reference Cortex-M4 image and its checked A2L"),
    "a2l-check": ("sim.verification.a2l_check", None, "check an A2L file against the ELF's DWARF and the design"),
    "numeric-environments": ("sim.verification.numeric_environments", None,
                             "the same design and firmware under two numeric environments"),
    "spec-schema": ("design.cli", "schema", "print the design spec schema (markdown)"),
    "certificate": ("design.cli", "certificate", "print a design's certificate: per law, the smallest margins over the "
                    "corners of its declared uncertainty (markdown)"),
    "scenario-schema": ("sim.__main__", "schema", "print the scenario schema (markdown)"),
}


def parser() -> argparse.ArgumentParser:
    """The top-level parser: the command; its arguments are left to the command's own parser.

    Returns
    -------
    argparse.ArgumentParser
        `piezo-fw`, with one subparser per command (no options of its own).
    """
    top = argparse.ArgumentParser(prog=PROG, description="piezo-fw: a piezo nanopositioning stage's design spec -> "
                                  "verified fixed-point C99 firmware. `piezo-fw COMMAND --help`: a command's options.")
    sub = top.add_subparsers(dest="command", required=True, metavar="COMMAND", title="commands")
    for name, (_, _, help_line) in COMMANDS.items():
        sub.add_parser(name, help=help_line, add_help=False)  # -h/--help goes to the command's own parser
    return top


def main(argv: list[str] | None = None) -> int:
    """Run `piezo-fw` with the given arguments (the console script of pyproject.toml).

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments without the program name; `sys.argv[1:]` if None.

    Returns
    -------
    int
        The command's exit status.
    """
    args, rest = parser().parse_known_args(sys.argv[1:] if argv is None else argv)
    module, subcommand, _ = COMMANDS[args.command]
    command_main = importlib.import_module(module).main
    if subcommand is None:
        return command_main(rest, prog=f"{PROG} {args.command}")
    # design.cli and sim.__main__ name a subcommand `prog SUBCOMMAND`: the same as this command's
    # name, but for the two schemas (`piezo-fw spec-schema` shows as `piezo-fw schema`).
    return command_main([subcommand, *rest], prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
