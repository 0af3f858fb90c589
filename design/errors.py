"""The project's exceptions: one base, and one class per kind of input that can be wrong.

Every error a user can cause (a bad spec, scenario, record, PI model, design file, or a design
whose numbers cannot be represented or generated) derives from `PzcError`, itself a ValueError.
The command lines catch `PzcError` alone, so a bug (a numpy error, say) still shows its
traceback. Each message names the file, key or signal at fault.

`run_cli` is that catch, the one every command line uses: it prints `<prog>: error: <message>`
(argparse's own form for a usage error) as one line on stderr and returns EXIT_USAGE.
"""
from __future__ import annotations

import sys
from collections.abc import Callable

EXIT_USAGE = 2  # a user error: argparse's own status for a bad command line


class PzcError(ValueError):
    """Base of every piezo-fw error caused by its inputs."""


class SpecError(PzcError):
    """A design spec that cannot be used: names the file and the key."""


class ScenarioError(PzcError):
    """A scenario that cannot be used: names the file and the key."""


class RecordError(PzcError):
    """A record file that cannot be used, with the file (and column) named."""


class DataError(PzcError):
    """A record that cannot be identified; `column` is "input" or "output" when one is to blame."""

    def __init__(self, message: str, column: str | None = None):
        super().__init__(message)
        self.column = column


class ModelError(PzcError):
    """A PI model that is malformed or not invertible, or identification options that are."""


class DesignError(PzcError):
    """A design file (design.json) or design parameter that cannot be used: names the field."""


class FixedPointError(PzcError):
    """A design whose numbers cannot be represented: names the signal or coefficient."""


class CodegenError(PzcError):
    """A design that codegen refuses: says which field and why."""


class UsageError(PzcError):
    """A name or option that a command does not know (a controller, a law): lists the choices."""


class CampaignError(PzcError):
    """A Monte Carlo campaign file, or a campaign's output folder, that cannot be used: names the file and the key."""


def run_cli(prog: str, action: Callable[[], int | None], catch: tuple[type[Exception], ...] = ()) -> int:
    """Run a command line's work and turn a user error into one line and status 2.

    Parameters
    ----------
    prog : str
        The command as invoked (its argparse parser's `prog`, e.g. "python -m sim run" or
        "piezo-fw run"): the line is `<prog>: error: <message>`, as argparse writes its own.
    action : callable
        The work; returns the exit status, or None for 0.
    catch : tuple of exception classes
        Other exceptions that are the user's fault here (besides PzcError).

    Returns
    -------
    int
        The action's status (0 if None), or EXIT_USAGE after a PzcError (or one of `catch`).
    """
    try:
        status = action()
    except (PzcError, *catch) as err:
        print(f"{prog}: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    return status or 0
