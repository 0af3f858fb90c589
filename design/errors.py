"""The project's exceptions: one base, and one class per kind of input that can be wrong.

Every error a user can cause (a bad spec, scenario, record, PI model, design file, or a design
whose numbers cannot be represented or generated) derives from `PzcError`, itself a ValueError.
The command lines catch `PzcError` alone, so a bug (a numpy error, say) still shows its
traceback. Each message names the file, key or signal at fault.
"""
from __future__ import annotations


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
