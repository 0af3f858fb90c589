"""The same design, firmware and stored values under two numeric environments of one machine (issue 23).

sim/verification/numeric_environments.py designs the default stage and generates its firmware
under OpenBLAS's Haswell kernel, and under its SandyBridge kernel with glibc's FMA/AVX2 variants
and numpy's AVX2 loops off; design.json and every generated file must be identical in both and
equal to the committed ones. On the code before issue 23 it failed with
`pzc_params_f64.h: line 52: '#define PZC_OBS_CORRECT_X_C1 (0.22381889591076048) ...' against
'... (0.22381889591075949) ...'` (the observer gain from scipy's place_poles, 36 ulps apart).
"""
import json
import subprocess
import sys

from sim.verification import numeric_environments as ne
from tests.conftest import ROOT
from tests.test_plant_effects import GOLDEN, fingerprint_differences

BLAS_PROBE = ("import numpy as np; r = np.random.default_rng(1); a = r.standard_normal((64, 64)); "
              "print(float((a @ a)[3, 5]).hex())")


def _run_python(code: str, name: str) -> str:
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=ne.environment(ne.ENVIRONMENTS[name]),
                          capture_output=True, text=True, check=True)
    return done.stdout


def test_the_two_environments_compute_differently():
    """Not a vacuous check: the same BLAS product gives other bits in the two environments."""
    assert len({_run_python(BLAS_PROBE, name) for name in ne.ENVIRONMENTS}) == 2


def test_design_and_firmware_are_the_same_in_both_environments_and_committed(tmp_path):
    found = ne.check(tmp_path)
    assert not found, "\n".join(found)


def test_the_stored_plant_fingerprints_hold_in_both_environments(tmp_path):
    stored = json.loads(GOLDEN.read_text())
    for name in ne.ENVIRONMENTS:
        out = tmp_path / f"{name}.json"
        _run_python(f"from tests.nominal_golden import main; main({str(out)!r})", name)
        now = json.loads(out.read_text())
        wrong = {key: d for key in stored if (d := fingerprint_differences(stored[key], now[key]))}
        assert not wrong, f"{name}: {wrong}"


def test_a_changed_generated_line_is_named_with_its_file_and_line(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir(), b.mkdir()
    for folder in (a, b):
        for source in ne.COMMITTED.iterdir():
            (folder / source.name).write_bytes(source.read_bytes())
    header = b / "pzc_params_f64.h"
    lines = header.read_text().splitlines(keepends=True)
    target = next(i for i, line in enumerate(lines) if line.startswith("#define PZC_OBS_CORRECT_X_C1"))
    lines[target] = lines[target].replace("(", "(1e-17 + ", 1)
    header.write_text("".join(lines))
    (a / "extra.h").write_text("\n")
    found = ne.compare_folders(a, b)
    assert any(f.startswith(f"pzc_params_f64.h: line {target + 1}: ") and "1e-17 + " in f for f in found), found
    assert any(f.startswith("extra.h: only in") for f in found), found
    assert len(found) == 2, found
