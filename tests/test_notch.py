"""The notch (docs/laws.md, 5; docs/fixed-point.md, Notch), the example block of both laws.

Its coefficients against the filter's defining properties, evaluated independently (numpy's
complex arithmetic); the default spec has none; the notch design's firmware (both laws, the
fixed and float32 flavours) against the bit-true models over random and extreme inputs, with a
seeded fault in the state update caught; and the spec refusing a centre near Nyquist.
"""
from __future__ import annotations

import ctypes

import numpy as np
import pytest

from codegen.build import CBuild
from codegen.generate import parameters, render, write_files
from design.calibration_limits import limits
from design.errors import SpecError
from design.laws import Notch, notch_coefficients
from design.pipeline import read_design, write_design
from design.spec import load_spec
from sim.verification.bittrue import BitTruePid, BitTrueSmc
from sim.verification.proof_limits import broken, field_range
from sim.verification.vectors import random_extreme_records

TS = 1e-4


def response(c: dict, f_hz: float) -> complex:
    z1 = np.exp(-2j * np.pi * f_hz * TS)  # z^-1 on the unit circle
    b0, b1, b2 = c["b"]
    a1, a2 = c["a"]
    return (b0 + b1 * z1 + b2 * z1**2) / (1 + a1 * z1 + a2 * z1**2)


def test_the_coefficients_pass_dc_and_cut_the_centre_by_the_depth():
    c = notch_coefficients(2000.0, 10.0, 20.0, TS)
    assert abs(response(c, 0.0) - 1) < 1e-12
    assert abs(response(c, 2000.0)) == pytest.approx(0.1, rel=0.05)  # 20 dB: about (g D, g near 1)
    narrow = notch_coefficients(2000.0, 100.0, 20.0, TS)
    assert abs(response(narrow, 2000.0)) == pytest.approx(0.1, rel=0.005)  # exact as the notch narrows
    assert abs(response(c, 200.0)) == pytest.approx(1.0, abs=0.01)  # a decade below: untouched
    poles = np.roots([1, *c["a"]])
    assert np.allclose(abs(poles), np.exp(-np.pi * 2000.0 / 10.0 * TS), rtol=1e-12)
    assert np.allclose(abs(np.angle(poles)), 2 * np.pi * 2000.0 * TS, rtol=1e-12)


def test_the_float_notch_is_its_difference_equation():
    c = notch_coefficients(2000.0, 2.0, 20.0, TS)
    design = {"b": c["b"], "a": c["a"]}
    notch = Notch(type("N", (), design))
    x = np.sin(2 * np.pi * 2000.0 * TS * np.arange(400))
    y = np.array([notch(v) for v in x])
    gain = np.sqrt(np.mean(y[200:] ** 2) / np.mean(x[200:] ** 2))  # the steady state at the centre
    assert gain == pytest.approx(abs(response(c, 2000.0)), rel=1e-3)


def test_a_centre_near_nyquist_is_refused(tmp_path):
    spec = tmp_path / "bad.toml"
    spec.write_text('extends = "defaults"\n[notch]\ncentre_Hz = 4900.0\n')
    with pytest.raises(SpecError, match="notch.centre_Hz"):
        load_spec(spec)


@pytest.fixture(scope="module")
def notch_design(plant_model):
    from sim.loop.plant_design import design_from_spec

    return design_from_spec(load_spec("notch"), plant_model)


def test_the_default_design_has_no_notch(default_design):
    assert default_design.notch is None and "notch" not in default_design.to_dict()
    assert not any(name.startswith("notch") for name in default_design.fixed_point.dots)


def _library(gen, out):
    return ctypes.CDLL(str(CBuild("gcc", ("-O2",), (gen,)).build([gen / "pzc_controller.c"], out, "shared")))


def _first_mismatch(lib, design, law, records) -> int | None:
    getattr(lib, f"pzc_{law}_state_bytes").restype = ctypes.c_uint32
    state = ctypes.create_string_buffer(getattr(lib, f"pzc_{law}_state_bytes")())
    getattr(lib, f"pzc_{law}_init")(state)
    step = getattr(lib, f"pzc_{law}_step")
    step.restype = ctypes.c_uint16
    step.argtypes = [ctypes.c_void_p, ctypes.c_uint16, ctypes.c_uint16, ctypes.c_int32, ctypes.c_int32, ctypes.c_int32]
    export = getattr(lib, f"pzc_{law}_export_words")
    export.restype = ctypes.c_uint32
    model = (BitTrueSmc if law == "smc" else BitTruePid)(design.fixed_point)
    words = (ctypes.c_int32 * 128)()
    for k, rec in enumerate(records.tolist()):
        code = step(state, *rec)
        n = export(state, words, 128)
        if code != model.step(*rec) or list(words[:n]) != model.words():
            return k
    return None


def test_the_notch_firmware_is_bit_exact_and_a_seeded_fault_is_caught(notch_design, default_design, tmp_path):
    fp = notch_design.fixed_point
    assert fp.signal_flow["smc"].n_words == default_design.fixed_point.signal_flow["smc"].n_words + 4
    assert [r["dot"] for r in fp.recursions if r["dot"] == "notch"] == ["notch"]
    gen = tmp_path / "gen"
    write_files(render(notch_design, "fixed"), gen)
    records = random_extreme_records(notch_design, 3000, seed=11)
    lib = _library(gen, tmp_path / "libnotch.so")
    for law in ("smc", "pid"):
        assert _first_mismatch(lib, notch_design, law, records) is None, law
    source = (gen / "pzc_controller.c").read_text()
    update = "    state->notch_x2 = state->notch_x1;\n    state->notch_x1 = x_app;\n"
    assert source.count(update) == 2
    seeded = tmp_path / "seeded"
    write_files(render(notch_design, "fixed"), seeded)  # the past commands shifted in the wrong order
    (seeded / "pzc_controller.c").write_text(source.replace(
        update, "    state->notch_x1 = x_app;\n    state->notch_x2 = state->notch_x1;\n"))
    bad = _library(seeded, tmp_path / "libseeded.so")
    assert _first_mismatch(bad, notch_design, "smc", records) is not None


def test_the_float32_notch_firmware_is_bit_exact(notch_design, tmp_path):
    from sim.verification.verify import F32_CONTROLLER, F32_RULE, F32_RUNNER, build_runner, float32_streams, run_target

    gen = tmp_path / "gen"
    write_files(render(notch_design, "float"), gen)
    streams = float32_streams(notch_design, {"random": random_extreme_records(notch_design, 2000, seed=5)}, tmp_path,
                              log=lambda *_: None)
    runner = build_runner("gcc", ["-O2", *F32_RULE], gen, tmp_path / "runner_f32", sources=(F32_RUNNER,),
                          controller=F32_CONTROLLER)
    ok, steps, problem = run_target(runner, streams, tmp_path)
    assert ok, problem
    assert steps == 4000


def test_the_notch_design_reads_back_typed(notch_design, tmp_path):
    design = read_design(write_design(notch_design, tmp_path / "notch.json"))
    assert design == notch_design and design.notch.centre_Hz == 2000.0
    names = [b.name for b in design.fixed_point.signal_flow["pid"].blocks]
    assert names.index("notch") == names.index("compensator") - 1  # on the command, before the compensator


def test_the_a2l_limits_of_the_notch_design_agree_by_both_routes(notch_design):
    """The notch is a recursion: its coefficients are READ_ONLY; its output clamp (notch_limit)
    is not, and the command clamps ahead of it may not widen the notch's drive. The checker's
    route (sim/verification/proof_limits.py) gives every field's range as the A2L's does."""
    params = parameters(notch_design)
    for law in ("smc", "pid"):
        names = [p.name for p in params["compensator"]] + [p.name for p in params[law]]
        mine = limits(notch_design, law, names)
        fp = notch_design.to_dict()["fixed_point"]  # the checker reads design.json's dict (its own route)
        values, failing = broken(fp, law)
        assert failing == []
        for name in names:
            assert field_range(fp, law, name, values) == (mine[name].lower, mine[name].upper), (law, name)
        assert all(mine[n].read_only for n in names if n.startswith("notch_") and not n.startswith("notch_limit"))
        assert not mine["notch_limit_hi"].read_only
    command_hi = limits(notch_design, "smc", ["command_hi"])["command_hi"]
    assert command_hi.upper == command_hi.value and "notch" in command_hi.above
