"""design.json says what its fixed_point section was computed from; codegen refuses an edited
design (issue 26, step 3: smc.gamma x10 in design.json was accepted and ignored).

The digests are recomputed here from the rule as design/provenance.py states it (sha256 of the
field's canonical JSON, first 16 hex digits), not with its functions.
"""
from __future__ import annotations

import hashlib
import json

import codegen.__main__ as codegen_cli
from design.pipeline import write_design
from design.typed import Design


def _codegen(capsys, design: dict, tmp_path, name: str):
    """Write design.json's content `design` (typed on the way, as a file is read) and run codegen on it."""
    path = write_design(Design.from_dict(design), tmp_path / f"{name}.json")
    code = codegen_cli.main([str(path), "-o", str(tmp_path / name), "--flavour", "fixed"])
    out, err = capsys.readouterr()
    return code, err, path


def test_the_design_records_a_digest_of_every_field_it_was_computed_from(default_design):
    recorded = default_design.derived_from
    assert recorded["sections"] == ["fixed_point", "certificate"]
    value = default_design.smc.gamma
    digest = hashlib.sha256(json.dumps(value, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:16]
    assert recorded["fields"]["smc.gamma"] == digest
    assert "stage.m" in recorded["fields"] and "pi_model.inverse.play.r" in recorded["fields"]
    assert not any(path.startswith(("fixed_point", "derived_from", "certificate")) for path in recorded["fields"])


def test_codegen_refuses_an_edited_gain_and_names_it(default_design, tmp_path, capsys):
    code, err, _ = _codegen(capsys, default_design.to_dict(), tmp_path, "unedited")
    assert code == 0, err
    edited = default_design.to_dict()
    edited["smc"]["gamma"] *= 10
    code, err, path = _codegen(capsys, edited, tmp_path, "edited")
    assert code == 2
    assert err.count("\n") == 1 and err.startswith(f"python -m codegen: error: {path}: smc.gamma changed since its "
                                                   "fixed_point section was computed")
    assert "python -m sim design SPEC -o design.json" in err
    assert not (tmp_path / "edited").exists()


def test_codegen_refuses_a_design_without_its_digests(default_design, tmp_path, capsys):
    bare = {k: v for k, v in default_design.to_dict().items() if k != "derived_from"}
    code, err, path = _codegen(capsys, bare, tmp_path, "bare")
    assert code == 2 and f"{path}: derived_from: missing" in err and "python -m sim design" in err


def test_every_edited_field_is_named(default_design, tmp_path, capsys):
    edited = default_design.to_dict()
    edited["stage"]["m"] = edited["stage"]["m"] * 0.5
    edited["ranges"]["position_max_m"] = 1e-5
    code, err, _ = _codegen(capsys, edited, tmp_path, "two")
    assert code == 2 and "stage.m, ranges.position_max_m changed" in err
