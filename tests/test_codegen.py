"""Codegen (issue 4): deterministic, committed, warning-free, refuses bad designs; the double
flavour matches the Python float reference."""
import dataclasses
import re
import shutil
import subprocess
import sys

import pytest

from codegen.generate import CodegenError, generate, render
from design.errors import DesignError
from design.typed import Design
from tests.conftest import GENERATED, ROOT, compile_library, require_tools


def test_committed_firmware_is_what_the_default_design_generates(default_design):
    for name, text in {**render(default_design, "fixed"), **render(default_design, "double"),
                       **render(default_design, "float")}.items():
        assert (GENERATED / name).read_text() == text, f"{name} differs: run `make firmware` and commit"


def test_the_stale_firmware_check_fails_on_an_edited_committed_file(default_design, tmp_path):
    """What make verify (and so CI) runs before it uses the committed firmware_c/generated/."""
    from design.pipeline import write_design

    design_path = write_design(default_design, tmp_path / "design.json")
    copy_dir = tmp_path / "generated"
    shutil.copytree(GENERATED, copy_dir)

    def check():
        return subprocess.run([sys.executable, "-m", "codegen", str(design_path), "--check", str(copy_dir)],
                              capture_output=True, text=True, cwd=ROOT)

    done = check()
    assert done.returncode == 0, done.stderr
    params = copy_dir / "pzc_params.h"
    text = params.read_text()
    params.write_text(text.replace("#define", "#define  ", 1))  # one extra blank: still valid C
    done = check()
    assert done.returncode == 1 and "pzc_params.h" in done.stderr and "stale" in done.stderr
    params.write_text(text)
    (copy_dir / "pzc_controller_f64.c").unlink()
    done = check()
    assert done.returncode == 1 and "pzc_controller_f64.c" in done.stderr


def test_generation_is_deterministic(default_design):
    assert render(Design.from_dict(default_design.to_dict()), "fixed") == render(default_design, "fixed")


@pytest.mark.parametrize("compiler", ["gcc", "clang"])
def test_strict_flags_compile_clean(tmp_path, compiler):
    require_tools(compiler)
    compile_library([GENERATED / "pzc_controller.c", GENERATED / "pzc_controller_f64.c", GENERATED / "pzc_controller_f32.c"],
                    tmp_path / "lib.so", compiler, extra=("-Wdouble-promotion", "-Wfloat-conversion", "-ffp-contract=off"))


def test_generated_code_has_no_libm_heap_or_mutable_globals():
    for path in GENERATED.glob("*.[ch]"):
        text = path.read_text()
        tokens = ("malloc", "free(", "<math.h>", "static int32_t state") + (() if "_f32" in path.name else ("float ",))
        for token in tokens:  # the float32 flavour is float throughout; the others have none
            assert token not in text, f"{path.name}: {token}"
    c = (GENERATED / "pzc_controller.c").read_text()
    for line in c.splitlines():  # file-scope statics are functions or const data only
        if line.startswith("static ") and "(" not in line:
            assert " const " in f" {line} ", line


def broken(design, path, value):
    """design.json's content of `design` with the field at the dotted path replaced (or deleted)."""
    bad = design.to_dict()
    node = bad
    keys = path.split(".")
    for key in keys[:-1]:
        node = node[int(key)] if isinstance(node, list) else node[key]
    if value is KeyError:
        del node[keys[-1]]
    else:
        node[int(keys[-1]) if isinstance(node, list) else keys[-1]] = value
    return bad


# Refused by the typed loader (design.typed, DesignError naming the field) or by codegen's own
# checks (CodegenError); either way before a single file is written.
@pytest.mark.parametrize("path,value,error,message", [
    ("fixed_point", KeyError, DesignError, "fixed_point: missing field"),
    ("observer.Ad", KeyError, DesignError, "observer.Ad: missing field"),
    ("fixed_point.dots.law.terms.0.shift", 70, DesignError, "fixed_point.dots.law.terms[0].shift: expected an integer in -62..62"),
    ("fixed_point.dots.law.terms.0.coef", 2**62, DesignError,
     "fixed_point.dots.law.terms[0].coef: expected an integer in -2^62..2^62 - 1 (a normal-form coefficient)"),
    ("fixed_point.dots.law.bias", 2**70, DesignError,
     "fixed_point.dots.law.bias: expected an integer in -9223372036854775808..9223372036854775807"),
    ("pi_model.play.w.0", -0.5, DesignError, "pi_model: not invertible"),
    ("fixed_point.deadzone_side.4", 1, CodegenError, "disagrees with pi_model.inverse.deadzone.d[4]"),
])
def test_bad_designs_write_no_c(default_design, tmp_path, path, value, error, message):
    out = tmp_path / "out"
    with pytest.raises(error) as err:
        # typed at the file boundary; a missing fixed_point section is codegen's refusal
        generate(Design.from_dict(broken(default_design, path, value), fixed_point_required=False), out)
    assert message in str(err.value)
    assert not out.exists() or not any(out.iterdir())


def test_cli_reports_a_bad_design(tmp_path, default_design):
    import json

    path = tmp_path / "bad.json"
    path.write_text(json.dumps(broken(default_design, "pi_model.play.w.0", -0.5)))
    done = subprocess.run([sys.executable, "-m", "codegen", str(path), "-o", str(tmp_path / "c")], cwd=ROOT,
                          capture_output=True, text=True)
    assert done.returncode == 2 and "not invertible" in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "c").exists()


def test_a_narrow_word_is_designed_and_its_bound_says_what_it_costs(plant_model, default_design):
    """At 12-bit words every coefficient still has its 32-bit residual (the normal form), so the
    design is made; what the narrow word costs is in the one-step bound, which must grow with
    the storage LSB (2^20 times coarser than at 32 bits, and the bound at least 1000 times)."""
    from design.spec import load_spec
    from sim.loop.plant_design import design_from_spec

    spec = load_spec("default").replace(fixed_point={"word_bits": 12, "simulation_s": 0.0})
    narrow = design_from_spec(spec, plant_model).fixed_point
    assert all(dot.accumulator is not None for dot in narrow.dots.values())
    assert narrow.quantisation["u_N"] > 1000 * default_design.fixed_point.quantisation["u_N"]


def worst_case_over_simulated(fp: dict) -> dict[str, float]:  # the fixed_point section's content
    """Per simulated class: the largest magnitude of the worst-case intervals of the class's
    signals over the largest magnitude the float simulation saw (not the design's own ratios:
    its class bounds already include the simulated range times the margin)."""
    worst: dict[str, float] = {}
    for signal, (lo, hi) in fp["intervals"].items():
        klass = fp["signal_class"][signal]
        worst[klass] = max(worst.get(klass, 0.0), abs(lo), abs(hi))
    return {klass: worst[klass] / seen for klass, seen in fp["simulated_max"].items()}


def test_worst_case_ranges_contain_the_simulated_ones(default_design):
    """The worst-case analysis covers what the simulation saw, with the range margin to spare:
    measured 14.9 (position) to 33,000 (sliding) against a margin of 2."""
    fp = default_design.fixed_point.to_dict()
    assert fp["simulated_max"]["force"] > 0.1  # the simulation really ran
    ratios = worst_case_over_simulated(fp)
    assert set(ratios) == {"position", "velocity", "acceleration", "force", "sliding", "integral"}
    short = {klass: ratio for klass, ratio in ratios.items() if ratio < fp["range_margin"]}
    assert not short, f"simulated ranges (x margin) outside the worst-case intervals: {short}"


def test_a_simulated_range_beyond_the_worst_case_is_caught(default_design, default_spec):
    """A simulation that saw 1 mm (four times the worst case of class position): the design
    widens the class to cover it (its own ratio is then exactly the margin), the check above
    sees the worst-case intervals fall short."""
    from design.fixed_point import design_fixed_point

    float_design = dataclasses.replace(default_design, fixed_point=None)
    simulated = {**default_design.fixed_point.simulated_max, "position": 1e-3}
    fp = design_fixed_point(float_design, default_spec.fixed_point, simulated)
    ratios = worst_case_over_simulated(fp)
    assert ratios["position"] < 1 < fp["range_margin"] <= min(r for k, r in ratios.items() if k != "position")
