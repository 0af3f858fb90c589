"""What design.json's derived section was computed from, and the check that it still is.

The firmware is generated from design.json's `fixed_point` section (integer coefficients,
formats, shifts), which `build_design` derives from every other field (the stage, the gains,
the PI model, the converters...). An edit of one of those fields afterwards (smc.gamma x10, say)
changes nothing in the firmware, silently. So the design records, in `derived_from`, a digest
of each of those fields as they were when `fixed_point` was computed, and codegen refuses a
design whose fields no longer match, naming them and the command that makes the design again.

A digest is the first 16 hex digits of the sha256 of the field's canonical JSON (keys sorted,
numbers as Python writes them: the same on every machine). A field is a leaf of design.json
outside `fixed_point`, `certificate` and `derived_from`; a list is one field.
"""
from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping

from design.errors import DesignError
from design.typed import Design

DERIVED_SECTIONS = ("fixed_point", "certificate")  # the certificate too: it is of the gains it was computed on
NOT_INPUTS = ("schema", "derived_from", *DERIVED_SECTIONS)
REGENERATE = ("python -m sim design SPEC -o design.json (or python -m design SPEC --model MODEL.json "
              "-o design.json); to change a value, change it in the spec")


def _digest(value) -> str:
    return hashlib.sha256(json.dumps(value, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:16]


def input_fields(design: Mapping) -> dict[str, str]:
    """Each input field of a design (module note) -> the digest of its value.

    Parameters
    ----------
    design : mapping
        design.json's content.

    Returns
    -------
    dict of str to str
        Dotted field path ("smc.gamma", "pi_model.inverse.play.r") -> 16 hex digits.
    """
    fields: dict[str, str] = {}

    def walk(value, path):
        if isinstance(value, Mapping):
            for key, item in value.items():
                walk(item, f"{path}.{key}" if path else key)
        else:
            fields[path] = _digest(value)

    walk({k: v for k, v in design.items() if k not in NOT_INPUTS}, "")
    return fields


def derived_from(design: Mapping) -> dict:
    """The `derived_from` section of a design whose derived sections were just computed.

    Parameters
    ----------
    design : mapping
        design.json's content, with its `fixed_point` section.

    Returns
    -------
    dict
        `sections` (the derived ones), `digest` (of every input field at once) and `fields`
        (path -> digest).
    """
    fields = input_fields(design)
    return {"sections": list(DERIVED_SECTIONS), "digest": _digest(fields), "fields": fields}


def check_derived(design: Design, where: str = "design.json") -> None:
    """Refuse a design whose input fields changed after its derived sections were computed.

    Parameters
    ----------
    design : Design
        The typed design (`design.pipeline.read_design`); the digests are of its design.json
        content (`Design.to_dict`), as `derived_from` took them.
    where : str
        The file, first in the message.

    Raises
    ------
    DesignError
        No `derived_from`, or the fields that were edited, added or removed, with the command
        that regenerates the design.
    """
    recorded = design.derived_from
    if not isinstance(recorded, Mapping) or not isinstance(recorded.get("fields"), Mapping):
        raise DesignError(f"{where}: derived_from: missing: the design does not say what its fixed_point section was "
                          f"computed from (written by an older piezo-fw?); regenerate it: {REGENERATE}")
    now, then = input_fields(design.to_dict()), recorded["fields"]
    changed = [path for path in now if path in then and now[path] != then[path]]
    added = [path for path in now if path not in then]
    removed = [path for path in then if path not in now]
    if changed or added or removed:
        parts = ([f"{', '.join(changed)} changed"] if changed else []) + \
                ([f"{', '.join(added)} added"] if added else []) + ([f"{', '.join(removed)} removed"] if removed else [])
        raise DesignError(f"{where}: {'; '.join(parts)} since its fixed_point section was computed: the firmware "
                          f"would keep the old values. Regenerate the design: {REGENERATE}")
