"""Bit-exact (issue 4): the C firmware and the independent bit-true Python model agree on every
DAC code and every state word, over the full table2 closed loop and over 10^6 random and
extreme steps, for the default design and three variants; and, over random and extreme
streams, for two constructed designs that reach code the default never generates (issue 11):
dead-zone thresholds that quantise to 0, and a dot summed with 64-bit saturation."""
import copy
import dataclasses
import re
import subprocess
import zlib

import numpy as np
import pytest

from codegen.generate import CodegenError, context, generate, render
from design.errors import DesignError
from design.pi_model import PIModel
from design.spec import load_spec
from design.typed import Design, FixedPoint
from sim.loop.fast_loop import run_firmware_loop
from sim.loop.firmware import Firmware, FirmwareController
from sim.loop.plant_design import design_from_spec
from sim.plant.identification import identify_plant_record
from sim.plant.scenario import load_scenario
from sim.verification.bittrue import BitTruePid, BitTrueSmc
from sim.verification.vectors import closed_loop_records, random_extreme_records, read_outputs, write_vectors
from sim.verification.verify import DESIGN_VARIANTS
from tests.conftest import ROOT, STRICT, compile_library

# The default and three variants cover the five kinds the issue names: 1 and 50 play operators,
# Ts = 50 and 200 us, and a narrower word (the same variants the fuzzer runs on).
VARIANTS = {"default": {}, **DESIGN_VARIANTS}
RANDOM_STEPS = 1_000_000
CHUNK = 50_000


@pytest.fixture(scope="module", params=list(VARIANTS))
def built(request, tmp_path_factory, default_design):
    name = request.param
    if name == "default":
        design = default_design
    else:
        spec = load_spec("default").replace(**VARIANTS[name])
        design = design_from_spec(spec, identify_plant_record(spec))
    out = tmp_path_factory.mktemp(f"fw_{name}")
    generate(design, out)
    library = compile_library([out / "pzc_controller.c", out / "pzc_controller_f64.c"], out / "libpzc.so")
    return name, design, Firmware(library), build_runner(out), out


def build_runner(out):
    """The vector runner over the fixed-point source generated into `out`, with the strict flags."""
    runner = out / "pzc_runner"
    done = subprocess.run(["gcc", *STRICT, "-O2", f"-I{ROOT / 'firmware_c'}", f"-I{out}", "-o", str(runner),
                           str(ROOT / "firmware_c/runner/pzc_runner.c"), str(out / "pzc_controller.c")],
                          capture_output=True, text=True)
    assert done.returncode == 0 and not done.stderr, done.stderr
    return runner


def assert_bit_exact(runner, law, records, fixed_point, workdir, model=None):
    """Run the C runner over the records and the bit-true model beside it; compare every step.

    Returns the codes; `model` (a fresh BitTrueSmc/BitTruePid) may be passed to read its
    counters afterwards."""
    vec, res = workdir / f"{law}.vec", workdir / f"{law}.out"
    write_vectors(vec, records)
    subprocess.run([str(runner), law, str(vec), str(res)], check=True)
    codes, words = read_outputs(res, len(records))
    if model is None:
        model = (BitTrueSmc if law == "smc" else BitTruePid)(fixed_point)
    assert words.shape[1] == len(model.words())
    for start in range(0, len(records), CHUNK):
        chunk = records[start:start + CHUNK].tolist()
        c_codes = codes[start:start + CHUNK].tolist()
        c_words = words[start:start + CHUNK].tolist()
        for i, rec in enumerate(chunk):
            code = model.step(*rec)
            if code != c_codes[i] or model.words() != c_words[i]:
                pytest.fail(f"{law} step {start + i}: inputs {rec}: C code {c_codes[i]} words {c_words[i]}, "
                            f"model code {code} words {model.words()}")
    return codes


@pytest.mark.parametrize("law", ["smc", "pid"])
def test_closed_loop_bit_exact(built, law):
    name, design, fw, runner, out = built
    scenario = load_scenario("table2").replace(run={"sample_time_s": design.sample_time_s})
    if law == "pid":  # the PID shares the compensator and converters: a 10 s stretch covers it
        scenario = scenario.replace(run={"duration_s": 10.0})
    run = run_firmware_loop(scenario, FirmwareController(design, law, "fixed", fw))
    records = closed_loop_records(run, design)
    codes = assert_bit_exact(runner, law, records, design.fixed_point, out)
    assert np.array_equal(codes, run["dac_code"])  # the library in the loop and the runner agree too
    assert np.ptp(run["contact_force"]) > 0.05  # the run made and broke contact


@pytest.mark.parametrize("law,steps", [("smc", RANDOM_STEPS), ("pid", 100_000)])
def test_random_and_extreme_inputs_bit_exact(built, law, steps):
    name, design, fw, runner, out = built
    records = random_extreme_records(design, steps, seed=zlib.crc32(name.encode()))
    assert {0, 65535} <= set(records[:, 0].tolist())  # the extremes are in the stream
    codes = assert_bit_exact(runner, law, records, design.fixed_point, out)
    consts = design.fixed_point.constants
    assert codes.min() >= consts.code_min and codes.max() <= consts.code_max


# ------------------------------------------------------------------------------ constructed designs
#
# Both are built by the design pipeline from the default spec and the default plant's PI model,
# without the float simulation of the range check (simulation_s = 0: only the integer design is
# compared here, and these designs are not meant to control the stage).

CONSTRUCTED_STEPS = {"smc": 200_000, "pid": 50_000}


def _constructed_spec(default_spec):
    return default_spec.replace(fixed_point={"simulation_s": 0.0})


def _tiny_threshold_model(model: PIModel, tiny: float = 1e-10) -> PIModel:
    """The PI model with its two dead zones next to zero moved to -tiny and +tiny.

    The inverse's thresholds next to zero are then +-tiny * s_0 = +-1e-10 (s_0 = 1, the linear
    term), far below half an LSB of the normalised class (2^-28 = 3.7e-9 at 27 fractional bits):
    they quantise to 0 while the features stay one-sided.
    """
    d = model.d.copy()
    zero = int(np.flatnonzero(d == 0.0)[0])
    d[zero - 1], d[zero + 1] = -tiny, tiny
    return dataclasses.replace(model, d=d)


def _fixed_source(design, out):
    generate(design, out, flavours=("fixed",))
    return (out / "pzc_controller.c").read_text(), (out / "pzc_params.h").read_text()


def test_deadzone_threshold_that_quantises_to_zero_bit_exact(default_spec, plant_model, tmp_path):
    """A one-sided dead-zone feature whose threshold rounds to 0: C and bit-true take the same
    branch (the real threshold's side, max/min(yn - 0, 0)), not yn, which the quantised
    threshold alone would suggest."""
    design = design_from_spec(_constructed_spec(default_spec), _tiny_threshold_model(plant_model))
    fp = design.fixed_point
    real, quantised = fp.constants_real.deadzone_d, fp.constants.deadzone_d
    tiny = [j for j, (r, q) in enumerate(zip(real, quantised)) if r != 0 and q == 0]
    assert sorted(int(np.sign(real[j])) for j in tiny) == [-1, 1], (real, quantised)
    source, params = _fixed_source(design, tmp_path)
    for j in tiny:
        assert f"#define PZC_DEADZONE_D{j} ((int32_t)0)" in params
        assert f"dz{j} = {'max2' if real[j] > 0 else 'min2'}(sub(yn, cp->deadzone_d{j}), 0);" in source
    runner = build_runner(tmp_path)
    for law, steps in CONSTRUCTED_STEPS.items():
        records = random_extreme_records(design, steps, seed=zlib.crc32(b"tiny_deadzone" + law.encode()))
        codes = assert_bit_exact(runner, law, records, fp, tmp_path)
        # The stream depends on those two branches: read as yn (what the quantised threshold 0
        # says), the model's codes differ on a good share of the steps.
        wrong = dataclasses.replace(fp, deadzone_side=tuple(0 if j in tiny else int(np.sign(r)) for j, r in enumerate(real)))
        other = (BitTrueSmc if law == "smc" else BitTruePid)(wrong)
        first = records[:20_000].tolist()
        differ = sum(other.step(*rec) != code for rec, code in zip(first, codes[:20_000].tolist()))
        print(f"{law}: read as yn, {differ} of {len(first)} codes would differ")
        assert differ > 1000, differ


def saturating_design(default_spec, plant_model):
    """A target mass of 0.1 g and a boundary layer of 1e-10 m/s: S is held at 60 fractional bits
    (|S| <= 8 phi) while Ts kb / mb = 1e5 and Ts / mb = 1, so the sliding dot's e, de and fe
    terms shift left (by 4, 8 and 21 bits) and its worst case is far beyond 64 bits: the
    generator must emit the saturating sum, and references anywhere in the word drive it."""
    spec = _constructed_spec(default_spec).replace(impedance={"mass_kg": 1e-4}, tuned={"phi_m_per_s": 1e-10})
    return design_from_spec(spec, plant_model)


def test_saturating_dot_bit_exact(default_spec, plant_model, tmp_path):
    """The dot branch with 64-bit saturation (pzc_add_sat_s64 / pzc_lshift_sat_s64), C against
    the bit-true model over a random/extreme stream on which the saturation acts."""
    design = saturating_design(default_spec, plant_model)
    fp = design.fixed_point
    ctx = context(design, "fixed")
    saturating = [name for name, dot in ctx["dots"].items() if not dot["normal"] and not dot["modular"]]
    assert saturating == ["sliding"], saturating
    assert min(t.shift for t in fp.dots["sliding"].terms) < 0
    source, _ = _fixed_source(design, tmp_path)
    block = re.search(r"/\* sliding -> S_new \*/\n(.*?)\n    S_new = clamp", source, re.S).group(1)
    assert "pzc_add_sat_s64" in block and "pzc_lshift_sat_s64" in block and "accu" not in block, block
    runner = build_runner(tmp_path)
    records = random_extreme_records(design, CONSTRUCTED_STEPS["smc"], seed=zlib.crc32(b"saturating_dot"))
    model = BitTrueSmc(fp)
    assert not model.dots["sliding"].fast and all(dot.fast for name, dot in model.dots.items() if name != "sliding")
    assert_bit_exact(runner, "smc", records, fp, tmp_path, model=model)
    saturated = model.dots["sliding"].saturated
    print(f"sliding dot, steps of {len(records)} in which a 64-bit saturation acted: {saturated}")
    # both saturations act (measured: 33 % and 38 % of the steps), and where a partial sum
    # saturates the terms' order changes the result (4 % of the steps), so a C sum in another
    # order, or without the saturation, would differ from the model
    assert min(saturated.values()) >= len(records) // 100, saturated


def test_deadzone_side_is_one_declared_fact(default_design):
    """The side comes from fixed_point.deadzone_side, or else from the sign of
    constants_real.deadzone_d; both readers refuse a side its quantised threshold contradicts.
    The seeded designs are design.json's content, typed at the boundary (`Design.from_dict`,
    `FixedPoint.from_dict`: the loader's refusals happen there)."""
    fp = default_design.fixed_point
    sides = [int(np.sign(d)) for d in fp.constants_real.deadzone_d]
    assert list(fp.deadzone_side) == sides  # the designer declares it
    explicit = default_design.to_dict()
    implicit = default_design.to_dict()
    del implicit["fixed_point"]["deadzone_side"]  # a design written before the field existed
    assert render(Design.from_dict(implicit)) == render(default_design)  # the field changes no byte
    assert BitTrueSmc(FixedPoint.from_dict(implicit["fixed_point"])).deadzone_side == tuple(sides) == BitTrueSmc(fp).deadzone_side
    j_pos, j_zero = sides.index(1), sides.index(0)
    # a side other than -1, 0, +1 is refused by the typed loader (DesignError naming the field),
    # a side its quantised threshold contradicts by codegen (CodegenError)
    for j, side, error, why in [(j_pos, -1, CodegenError, "deadzone_d"), (j_pos, 0, CodegenError, "deadzone_d"),
                                (j_pos, 2, DesignError, rf"deadzone_side\[{j_pos}\]: expected an integer in -1\.\.1")]:
        bad = copy.deepcopy(explicit)
        bad["fixed_point"]["deadzone_side"][j] = side
        with pytest.raises(error, match=why):
            render(Design.from_dict(bad))
        with pytest.raises(ValueError, match="side"):
            BitTrueSmc(FixedPoint.from_dict(bad["fixed_point"]))
    # a zero threshold declared one-sided: a valid integer step (the case of a threshold that
    # quantises to 0), but not the float compensator's branch, which codegen checks
    bad = copy.deepcopy(explicit)
    bad["fixed_point"]["deadzone_side"][j_zero] = 1
    with pytest.raises(CodegenError, match="disagrees with pi_model.inverse.deadzone.d"):
        render(Design.from_dict(bad))
    bare = copy.deepcopy(implicit)
    del bare["fixed_point"]["constants_real"]["deadzone_d"]
    with pytest.raises(DesignError, match=r"constants_real\.deadzone_d: missing field"):  # the typed loader
        render(Design.from_dict(bare))
    with pytest.raises(ValueError, match=r"constants_real\.deadzone_d"):  # the field named
        BitTrueSmc(FixedPoint.from_dict(bare["fixed_point"]))
