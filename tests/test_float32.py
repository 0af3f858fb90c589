"""The float32 flavour (issue 16, part 2): the generated C equals the independent numpy float32
model (sim/verification/bittrue_f32.py) bit for bit, codes and state values, over a recorded
closed-loop stream and the random/extreme stream, SMC and PID; seeded faults in a patched copy
of the C are caught; it compiles clean under the strict flags, and refuses excess precision."""
import ctypes
import re
import shutil
import subprocess

import numpy as np
import pytest

from codegen.build import FP_FLAGS, STRICT_FLAGS, CBuild
from codegen.generate import c_float, render
from design.pipeline import write_design
from sim.experiments.campaign import parse_controllers
from sim.experiments.campaign_run import install, measure
from sim.experiments.report import FLAVOUR_RUNS, PAPER, flavour_summary, run_one, table2_text
from sim.loop.fast_loop import run_firmware_loop
from sim.loop.firmware import Firmware, FirmwareController
from sim.plant.scenario import load_scenario
from sim.verification.bittrue_f32 import BitTruePid32, BitTrueSmc32, references_f32
from sim.verification.m4_cost import M4F_FLAGS as M4F_ELF_FLAGS
from sim.verification.m4_cost import M4Core, build_elf, float32_reference, input_streams, m4f_report, run_stream
from sim.verification.vectors import closed_loop_records, random_extreme_records
from sim.verification.verify import (F32_RULE, M4_CC, M4_LINK, M4F_FLAGS, M4F_SOURCES, failed_checks, float32_streams,
                                     float32_target, semihosted_m4)
from tests.conftest import GENERATED, compile_library, needs_tools, require_tools

SOURCES = [GENERATED / "pzc_controller.c", GENERATED / "pzc_controller_f64.c", GENERATED / "pzc_controller_f32.c"]
MODELS = {"smc": BitTrueSmc32, "pid": BitTruePid32}


def run_c(firmware: Firmware, law: str, records, refs):
    """(codes, state bit patterns per step) of the C float32 flavour; the state read raw."""
    state = firmware.state(law, "float")
    getattr(firmware.lib, f"pzc_f32_{law}_reset")(state)
    step = getattr(firmware.lib, f"pzc_f32_{law}_step")
    n_values = (11 if law == "smc" else 5) + 10  # first, the law's values, the 10 plays (checked below)
    codes, bits = [], []
    for (pos, force), (xd, vd, ad) in zip(records[:, :2].tolist(), refs):
        codes.append(step(state, pos, force, float(xd), float(vd), float(ad)))
        bits.append(np.frombuffer(state.raw, dtype=np.uint32)[:n_values].copy())
    return np.array(codes), np.array(bits)


def run_model(design, law: str, records, refs):
    model = MODELS[law](design)
    codes, bits = [], []
    for (pos, force), (xd, vd, ad) in zip(records[:, :2].tolist(), refs):
        codes.append(model.step(pos, force, xd, vd, ad))
        bits.append(model.bits())
    return np.array(codes), np.array(bits)


@pytest.fixture(scope="module")
def streams(default_design, firmware):
    """A recorded table2 stream (the fixed firmware in the loop, 0.6 s) and 8000 random/extreme steps."""
    run = run_firmware_loop(load_scenario("table2").replace(run={"duration_s": 0.6}),
                            FirmwareController(default_design, "smc", "fixed", firmware))
    return {"table2": closed_loop_records(run, default_design), "random": random_extreme_records(default_design, 8000, seed=6)}


def test_the_model_state_layout_is_the_structs(default_design, firmware):
    for law in ("smc", "pid"):
        model = MODELS[law](default_design)
        # the model's values, 4 bytes each, then the two pointers to calibration blocks (aligned):
        # the one the last step read (params) and the one select asked for (next)
        assert len(model.bits()) == len(model.values())
        ptr = ctypes.sizeof(ctypes.c_void_p)
        values = 4 * len(model.values())
        assert getattr(firmware.lib, f"pzc_f32_{law}_state_bytes")() == -(-values // ptr) * ptr + 2 * ptr


@pytest.mark.parametrize("law", ["smc", "pid"])
@pytest.mark.parametrize("stream", ["table2", "random"])
def test_c_float32_equals_the_numpy_model_bit_for_bit(default_design, firmware, streams, law, stream):
    records = streams[stream]
    refs = references_f32(default_design, records)
    c_codes, c_bits = run_c(firmware, law, records, refs)
    m_codes, m_bits = run_model(default_design, law, records, refs)
    assert np.array_equal(c_codes, m_codes), f"first code difference at step {np.argmax(c_codes != m_codes)}"
    differs = np.any(c_bits != m_bits, axis=1)
    assert not differs.any(), f"first state difference at step {np.argmax(differs)}"
    assert len(set(c_codes.tolist())) > 20  # the stream exercises the compensator


def test_the_float32_loop_tracks_like_the_double_one(default_design, firmware, streams):
    """Not a bit test: on the recorded stream the float32 and double codes stay close."""
    records = streams["table2"]
    refs = references_f32(default_design, records)
    c32, _ = run_c(firmware, "smc", records, refs)
    ctrl = FirmwareController(default_design, "smc", "double", firmware)
    c64 = np.array([ctrl.step(p, f, float(x), float(v), float(a)) for (p, f), (x, v, a) in zip(records[:, :2].tolist(), refs)])
    assert np.max(np.abs(c32 - c64)) <= 8


def test_constants_are_float32_values_written_exactly(default_design):
    params = render(default_design, "float")["pzc_params_f32.h"]
    literals = re.findall(r"\((-?0x[0-9a-f.]+p[+-]\d+f)\)", params)
    assert len(literals) > 100
    for lit in literals:
        value = float.fromhex(lit[:-1])
        assert float(np.float32(value)) == value, lit
    assert c_float(0.1) == "0x1.99999ap-4f" and c_float(-2.0) == "-0x1p+1f" and c_float(0.0) == "0x0p+0f"
    assert float.fromhex(c_float(1e-7)[:-1]) == float(np.float32(1e-7)) != 1e-7
    c = render(default_design, "float")["pzc_controller_f32.c"]
    assert "double" not in c and "(float)pos_code" in c and "(uint16_t)(code + 0.5f)" in c


def _patched_library(tmp_path, edit) -> Firmware:
    folder = tmp_path / "gen"
    shutil.copytree(GENERATED, folder)
    for name, (old, new) in edit.items():
        text = (folder / name).read_text()
        assert old in text, (name, old)
        (folder / name).write_text(text.replace(old, new, 1))
    return Firmware(compile_library([folder / p.name for p in SOURCES], tmp_path / "lib.so", extra=FP_FLAGS))


def _one_ulp_up(literal: str) -> str:
    bits = np.array([float.fromhex(literal[:-1])], dtype=np.float32).view(np.uint32) + np.uint32(1)
    return c_float(float(bits.view(np.float32)[0]))


def seeded_faults():
    params = (GENERATED / "pzc_params_f32.h").read_text()
    c0 = re.search(r"#define PZC_OBS_CORRECT_V_C1 \((\S+)\)", params)[1]
    c = (GENERATED / "pzc_controller_f32.c").read_text()
    # the second and third terms: (b + t1) + t2 against (b + t2) + t1 (swapping the first two
    # would change nothing, the bias being 0 and addition commutative)
    law = "prm->law_c1 * state->x + prm->law_c2 * fe"
    assert law in c
    swapped = "prm->law_c2 * fe + prm->law_c1 * state->x"
    return {"one constant one ulp off": {"pzc_params_f32.h": (f"PZC_OBS_CORRECT_V_C1 ({c0})", f"PZC_OBS_CORRECT_V_C1 ({_one_ulp_up(c0)})")},
            "two terms summed in another order": {"pzc_controller_f32.c": (law, swapped)},
            "the DAC rounding as truncation": {"pzc_controller_f32.c": ("(uint16_t)(code + 0.5f)", "(uint16_t)(code)")}}


@pytest.mark.parametrize("fault", list(seeded_faults()))
def test_a_seeded_fault_is_caught(default_design, streams, tmp_path, fault):
    patched = _patched_library(tmp_path, seeded_faults()[fault])
    records = streams["random"][:3000]
    refs = references_f32(default_design, records)
    c_codes, c_bits = run_c(patched, "smc", records, refs)
    m_codes, m_bits = run_model(default_design, "smc", records, refs)
    assert not (np.array_equal(c_codes, m_codes) and np.array_equal(c_bits, m_bits))


@pytest.mark.parametrize("compiler", ["gcc", "clang"])
@pytest.mark.parametrize("opt", ["-O0", "-O2", "-O3", "-Os"])
def test_the_float32_flavour_compiles_clean_under_the_strict_flags(tmp_path, compiler, opt):
    require_tools(compiler)
    CBuild(compiler, (opt, "-ffp-contract=off", "-Wdouble-promotion", "-Wfloat-conversion", "-Wfloat-equal"), (GENERATED,)).build(
        [GENERATED / "pzc_controller_f32.c"], tmp_path / "f32.o", "object")


def test_excess_precision_is_refused_at_compile_time(tmp_path):
    """x87 arithmetic (FLT_EVAL_METHOD 2) would not round each operation to float32: #error."""
    require_tools("gcc")
    cmd = ["gcc", *STRICT_FLAGS, "-mfpmath=387", f"-I{GENERATED}", "-c", str(GENERATED / "pzc_controller_f32.c"),
           "-o", str(tmp_path / "x87.o")]
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode != 0 and "FLT_EVAL_METHOD must be 0" in done.stderr
    done = subprocess.run([c for c in cmd if c != "-mfpmath=387"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


# make verify's float32 targets (sim/verification/verify.py), on a short stream
@pytest.fixture(scope="module")
def f32_streams(default_design, tmp_path_factory):
    work = tmp_path_factory.mktemp("verify_f32")
    return float32_streams(default_design, {"random": random_extreme_records(default_design, 1500, seed=6)}, work,
                           log=lambda line: None), work


def _seeded_gen(tmp_path, name, old, new):
    gen = tmp_path / "gen"
    shutil.copytree(GENERATED, gen)
    text = (gen / name).read_text()
    assert old in text
    (gen / name).write_text(text.replace(old, new, 1))
    return gen


def _summary(targets):
    """A summary whose other layers all passed: only the targets can fail it."""
    return {"targets": targets, "sanitizers": {"clean_and_bit_exact": True}, "eva_alarms": {"x86_64": 0},
            "misra_findings": 0, "fuzz_execs": 1, "fuzz": {"finding": False}}


def test_a_float32_mismatch_fails_make_verify(f32_streams, tmp_path):
    streams, work = f32_streams
    good = float32_target("gcc", ["-O2", *F32_RULE], GENERATED, tmp_path / "good", streams, work)
    assert good["bit_exact"] and good["vectors"] == 3000 and failed_checks(_summary({"float32-gcc": good})) == []
    (name, (old, new)), = seeded_faults()["one constant one ulp off"].items()
    gen = _seeded_gen(tmp_path, name, old, new)
    bad = float32_target("gcc", ["-O2", *F32_RULE], gen, tmp_path / "bad", streams, work)
    assert not bad["bit_exact"] and "differs from the bit-true model" in bad["problem"]
    failures = failed_checks(_summary({"float32-gcc": good, "float32-gcc-seeded": bad}))
    assert len(failures) == 1 and failures[0].startswith("float32-gcc-seeded:")


@needs_tools("arm-none-eabi-gcc", "qemu-system-arm")
def test_the_cortex_m4f_hard_float_target_is_bit_exact_and_needs_the_fpu_enabled(f32_streams, tmp_path):
    streams, work = f32_streams
    elf = tmp_path / "m4f.elf"
    entry = float32_target(M4_CC, M4F_FLAGS, GENERATED, elf, streams, work, command=semihosted_m4, link=M4_LINK,
                           sources=M4F_SOURCES, tools=("qemu-system-arm",))
    assert entry["bit_exact"] and entry["vectors"] == 3000, entry.get("problem")
    listing = subprocess.run([M4_CC[:-3] + "objdump", "-d", str(elf)], check=True, capture_output=True, text=True).stdout
    assert "vmul.f32" in listing and "vadd.f32" in listing and "bl\t" not in listing.split("<pzc_f32_smc_output>:")[1].split("\n\n")[0]
    assert "vfma" not in listing  # no fused multiply-add (vmla is VFP's chained, twice-rounded one)
    # without the CPACR write the first float instruction faults (UsageFault, NOCP): the run fails
    startup = tmp_path / "startup_no_fpu.c"
    text = M4F_SOURCES[1].read_text()
    assert "    PZC_CPACR |= 0xFu << 20;\n" in text
    startup.write_text(text.replace("    PZC_CPACR |= 0xFu << 20;\n", "", 1))
    no_fpu = float32_target(M4_CC, M4F_FLAGS, GENERATED, tmp_path / "nofpu.elf", streams, work, command=semihosted_m4,
                            link=M4_LINK, sources=[M4F_SOURCES[0], startup], tools=("qemu-system-arm",))
    assert not no_fpu["bit_exact"] and no_fpu["vectors"] == 0


# Closed loop: Table 2 with the float32 flavour in the loop (sim/experiments/report.py)
def test_table2_with_the_float32_flavour_is_within_1_percent_of_the_double_flavour(default_design, firmware):
    """The full 75 s table2 run (a few seconds compiled), each flavour on the same plant and noise."""
    library = firmware.lib._name
    runs = {key: run_one(default_design, library, "table2", key)[2] for key in (*FLAVOUR_RUNS, "proposed_fixed", "pid_fixed")}
    summary = flavour_summary(runs, runs)
    for law in ("proposed", "pid"):
        for metric, rel in summary[law]["float32_vs_double"].items():
            assert abs(rel) < 0.01, (law, metric, summary[law])
        assert summary[law]["float32"] != summary[law]["double"]  # a different step ran, not the double one again
    lines = table2_text({**{k: runs[k] for k in ("proposed_fixed", "pid_fixed")}, "pid_float": runs["pid_fixed"],
                         "proposed_float": runs["proposed_fixed"], "paper": PAPER, "firmware_flavours": summary}).splitlines()
    assert any(line.startswith("Proposed, float32 C") for line in lines) and any(line.startswith("PID, double C") for line in lines)


# Cost: the Cortex-M4F hard-float image under Unicorn (sim/verification/m4_cost.py)
@needs_tools("arm-none-eabi-gcc", "arm-none-eabi-objdump", "arm-none-eabi-nm")
def test_the_m4f_float32_step_under_unicorn_gives_the_models_dac_codes(default_design):
    report = m4f_report(default_design, GENERATED, steps=400, log=lambda line: None)
    for law in ("smc", "pid"):
        for flavour in ("fixed", "float"):
            entry = report[law][flavour]
            assert "shortest" in entry["static"], entry["static"]  # no loop, no soft-float helper: bounded
            for stream in ("random_extreme", "triangle"):
                assert entry[stream]["mismatches"] == 0 and entry[stream]["within_static_bounds"], (law, flavour, stream)
    assert set(report["headline"]) == {f"{law}_{f}_instr_per_step" for law in ("smc", "pid") for f in ("fixed", "float32")}


@needs_tools("arm-none-eabi-gcc", "arm-none-eabi-objdump", "arm-none-eabi-nm")
def test_the_m4f_count_catches_a_seeded_fault(default_design, tmp_path):
    (name, (old, new)), = seeded_faults()["one constant one ulp off"].items()
    gen = _seeded_gen(tmp_path, name, old, new)
    core = M4Core(build_elf(gen, tmp_path / "bad.elf", "-O2", ("float",), target=M4F_ELF_FLAGS))
    rows = input_streams(default_design, 1500, 6)["float"]["random_extreme"]
    assert run_stream(core, "smc", "float", rows, float32_reference(default_design, "smc"))["mismatches"] > 0


def test_a_campaign_runs_the_float32_firmware(default_design, firmware, tmp_path):
    """`python -m sim campaign --controllers smc-float32,...`: the float32 C step, not the Python float law."""
    design_path = write_design(default_design, tmp_path / "design.json")
    specs, payload = parse_controllers("smc-float32,smc-double", design_path, firmware.lib._name)
    assert [(s.law, s.flavour) for s in specs] == [("smc", "float32"), ("smc", "double")] and specs[0].library_sha
    install(payload)
    scenario = load_scenario("table2").replace(run={"duration_s": 1.0})
    rows = [measure(spec, scenario, 1000.0) for spec in specs]
    assert rows[0]["rms_um"] != rows[1]["rms_um"] and abs(rows[0]["rms_um"] / rows[1]["rms_um"] - 1) < 0.01
