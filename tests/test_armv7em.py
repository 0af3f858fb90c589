"""The Armv7E-M DSP target header (firmware_c/pzc_fixed_armv7em.h) on a Cortex-M4 under qemu:
each replaced primitive against its rule, and the generated step on it, bit-exact against the
bit-true model."""
import subprocess

from sim.verification.vectors import random_extreme_records, write_vectors
from sim.verification.verify import (
    ARMV7EM_FLAGS,
    ARMV7EM_HEADER,
    M4_CC,
    M4_FLAGS,
    M4_LINK,
    M4_SOURCES,
    armv7em_primitive_check,
    armv7em_replaced,
    build_runner,
    expected_outputs,
    run_target,
    semihosted_m4,
)
from tests.conftest import GENERATED, needs_tools

M4_TOOLS = (M4_CC, "arm-none-eabi-objdump", "qemu-system-arm")


def test_the_header_names_the_replacements_the_step_uses():
    used = (GENERATED / "pzc_controller.c").read_text()
    replaced = armv7em_replaced()
    assert {"pzc_mlahr_s32", "pzc_mulhr_s32"} <= set(replaced)
    assert all(f"{name}(" in used for name in ("pzc_mlahr_s32", "pzc_mulhr_s32"))


@needs_tools(*M4_TOOLS)
def test_every_replaced_primitive_matches_its_rule_under_qemu(tmp_path):
    ok, cases, why = armv7em_primitive_check(tmp_path)
    assert ok, why
    assert cases > 1_000_000


@needs_tools(*M4_TOOLS)
def test_the_step_on_the_dsp_instructions_is_bit_exact(default_design, tmp_path):
    rec = random_extreme_records(default_design, 2000, seed=3)
    streams = {"random": (write_vectors(tmp_path / "r.vec", rec), "smc", expected_outputs(default_design, rec))}
    runner = build_runner(M4_CC, ARMV7EM_FLAGS, GENERATED, tmp_path / "runner_armv7em.elf", link=M4_LINK, sources=M4_SOURCES)
    disassembly = subprocess.run(["arm-none-eabi-objdump", "-d", str(runner)], capture_output=True, text=True, check=True).stdout
    assert "smmlar" in disassembly and "smmulr" in disassembly  # the step runs on the DSP instructions
    ok, n, why = run_target(runner, streams, tmp_path, command=semihosted_m4)
    assert ok, why
    assert n == 2000


@needs_tools(*M4_TOOLS)
def test_a_truncating_smmla_fails_the_bit_exact_check(default_design, tmp_path):
    """The stream catches a replacement that drops the rounding (SMMLA for SMMLAR)."""
    header = ARMV7EM_HEADER.read_text().replace("smmlar %0", "smmla %0")
    (tmp_path / "pzc_fixed_seeded.h").write_text(header)
    rec = random_extreme_records(default_design, 200, seed=3)
    streams = {"random": (write_vectors(tmp_path / "r.vec", rec), "smc", expected_outputs(default_design, rec))}
    flags = [*M4_FLAGS, '-DPZC_FIXED_TARGET_HEADER="pzc_fixed_seeded.h"']
    runner = build_runner(M4_CC, flags, GENERATED, tmp_path / "seeded.elf", link=M4_LINK, sources=M4_SOURCES, include=(tmp_path,))
    ok, _, why = run_target(runner, streams, tmp_path, command=semihosted_m4)
    assert not ok and "differs from the bit-true model" in why
