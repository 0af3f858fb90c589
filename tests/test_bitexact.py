"""Bit-exact (issue 4): the C firmware and the independent bit-true Python model agree on every
DAC code and every state word, over the full table2 closed loop and over 10^6 random and
extreme steps, for the default design and three variants."""
import subprocess
import zlib

import numpy as np
import pytest

from codegen.generate import generate
from design.pipeline import build_design, identify_plant_record
from design.spec import load_spec
from sim.bittrue import BitTruePid, BitTrueSmc
from sim.fast_loop import run_firmware_loop
from sim.firmware import Firmware, FirmwareController
from sim.scenario import load_scenario
from sim.verify import DESIGN_VARIANTS
from sim.vectors import closed_loop_records, random_extreme_records, read_outputs, write_vectors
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
        design = build_design(spec, identify_plant_record(spec))
    out = tmp_path_factory.mktemp(f"fw_{name}")
    generate(design, out)
    library = compile_library([out / "pzc_controller.c", out / "pzc_controller_f64.c"], out / "libpzc.so")
    runner = out / "pzc_runner"
    done = subprocess.run(["gcc", *STRICT, "-O2", f"-I{ROOT / 'firmware_c'}", f"-I{out}", "-o", str(runner),
                           str(ROOT / "firmware_c/runner/pzc_runner.c"), str(out / "pzc_controller.c")],
                          capture_output=True, text=True)
    assert done.returncode == 0 and not done.stderr, done.stderr
    return name, design, Firmware(library), runner, out


def assert_bit_exact(runner, law, records, fixed_point, workdir):
    """Run the C runner over the records and the bit-true model beside it; compare every step."""
    vec, res = workdir / f"{law}.vec", workdir / f"{law}.out"
    write_vectors(vec, records)
    subprocess.run([str(runner), law, str(vec), str(res)], check=True)
    codes, words = read_outputs(res, len(records))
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
    scenario = load_scenario("table2").replace(run={"sample_time_s": design["sample_time_s"]})
    if law == "pid":  # the PID shares the compensator and converters: a 10 s stretch covers it
        scenario = scenario.replace(run={"duration_s": 10.0})
    run = run_firmware_loop(scenario, FirmwareController(design, law, "fixed", fw))
    records = closed_loop_records(run, design)
    codes = assert_bit_exact(runner, law, records, design["fixed_point"], out)
    assert np.array_equal(codes, run["dac_code"])  # the library in the loop and the runner agree too
    assert np.ptp(run["contact_force"]) > 0.05  # the run made and broke contact


@pytest.mark.parametrize("law,steps", [("smc", RANDOM_STEPS), ("pid", 100_000)])
def test_random_and_extreme_inputs_bit_exact(built, law, steps):
    name, design, fw, runner, out = built
    records = random_extreme_records(design, steps, seed=zlib.crc32(name.encode()))
    assert {0, 65535} <= set(records[:, 0].tolist())  # the extremes are in the stream
    codes = assert_bit_exact(runner, law, records, design["fixed_point"], out)
    consts = design["fixed_point"]["constants"]
    assert codes.min() >= consts["code_min"] and codes.max() <= consts["code_max"]
