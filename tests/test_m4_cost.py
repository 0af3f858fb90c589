"""Cortex-M4 instruction counts (sim/verification/m4_cost.py): the counter on functions of known
length, the static path bounds on known control flow, and the committed fixed-point step:
bit-exact against the bit-true model, each step's count inside the step's static bounds."""
import subprocess

import pytest

from codegen.build import CBuild
from sim.verification.m4_cost import (BARE_LINK, BASELINE, M4_CC, TARGET_FLAGS, M4Core, M4CostError, m4_report,
                                      measure_law, triangle_stream)
from tests.conftest import GENERATED, needs_tools

pytestmark = needs_tools("arm-none-eabi-gcc", "arm-none-eabi-objdump", "arm-none-eabi-nm")

ASSEMBLY = """\
    .syntax unified
    .thumb
    .text
    .macro function name
    .global \\name
    .type \\name, %function
    .thumb_func
\\name:
    .endm
    function absval           @ 4 instructions whatever the sign: a failed IT condition counts
    cmp r0, #0
    it lt
    neglt r0, r0
    bx lr
    function skip2            @ 3 instructions for 0, else 5
    cmp r0, #0
    beq 1f
    adds r0, #1
    adds r0, #1
1:  bx lr
    function spin             @ a loop: no static bounds
    subs r0, #1
    bne spin
    bx lr
"""


def bare_elf(tmp_path, name, text):
    src = tmp_path / name
    src.write_text(text)
    return CBuild(M4_CC, (*TARGET_FLAGS, "-O2"), (), link=BARE_LINK).build([src], tmp_path / f"{name}.elf")


def listed_instructions(elf, function):
    """Instructions objdump shows in `function`."""
    listing = subprocess.run([M4_CC[:-3] + "objdump", "-d", "--no-show-raw-insn", str(elf)], check=True,
                             capture_output=True, text=True).stdout
    body = listing.split(f"<{function}>:\n", 1)[1].split("\n\n", 1)[0]
    return [line for line in body.splitlines() if line.strip()]


def test_the_counter_counts_the_instructions_objdump_shows(tmp_path):
    elf = bare_elf(tmp_path, "tiny.c", "int f(int a);\nint f(int a) { return a + 1; }\n")
    listed = listed_instructions(elf, "f")
    core = M4Core(elf)
    assert core.call("f", (41,)) == (42, len(listed)) and len(listed) >= 2
    assert core.bounds("f") == {"shortest": len(listed), "longest": len(listed)}


def test_an_it_block_counts_whole_and_branches_count_per_path(tmp_path):
    core = M4Core(bare_elf(tmp_path, "known.S", ASSEMBLY))
    assert core.call("absval", (-5,)) == (5, 4) and core.executed == 4
    assert core.call("absval", (5,)) == (5, 4) and core.executed == 3  # neglt skipped by the hook, counted
    assert core.bounds("absval") == {"shortest": 4, "longest": 4}
    assert [core.call("skip2", (a,))[1] for a in (0, 7)] == [3, 5]
    assert core.bounds("skip2") == {"shortest": 3, "longest": 5}
    assert core.call("spin", (3,)) == (0, 7)
    assert "loop" in core.bounds("spin")["skipped"]
    with pytest.raises(M4CostError, match="did not return"):
        core.call("spin", (0,))  # 2^32 turns: stopped at the instruction limit


# The step split in two, as the firmware's coming API has it: the DAC code from the inputs
# (pzc_smc_output), then the state's advance (pzc_smc_update).
SPLIT_STEP = """\
#include <stdint.h>
typedef struct { int32_t acc; int32_t pending; } toy_t;
void pzc_smc_init(toy_t *s);
uint16_t pzc_smc_output(toy_t *s, uint16_t pos, uint16_t force, int32_t xd, int32_t vd, int32_t ad);
void pzc_smc_update(toy_t *s);
uint16_t pzc_smc_step(toy_t *s, uint16_t pos, uint16_t force, int32_t xd, int32_t vd, int32_t ad);
void pzc_smc_init(toy_t *s) { s->acc = 0; s->pending = 0; }
uint16_t pzc_smc_output(toy_t *s, uint16_t pos, uint16_t force, int32_t xd, int32_t vd, int32_t ad)
{
    s->pending = (xd ^ vd ^ ad) & 1;
    return (uint16_t)((uint32_t)pos + (uint32_t)force + (uint32_t)s->acc);
}
void pzc_smc_update(toy_t *s) { if (s->pending != 0) { s->acc += 3; } }
uint16_t pzc_smc_step(toy_t *s, uint16_t pos, uint16_t force, int32_t xd, int32_t vd, int32_t ad)
{
    const uint16_t code = pzc_smc_output(s, pos, force, xd, vd, ad);
    pzc_smc_update(s);
    return code;
}
"""


class ToyReference:
    def reset(self):
        self.acc = 0

    def step(self, pos, force, xd, vd, ad):
        code = (pos + force + self.acc) & 0xFFFF
        self.acc += 3 * ((xd ^ vd ^ ad) & 1)
        return code


def test_the_input_to_dac_figure_counts_the_output_call_when_the_image_has_it(tmp_path):
    core = M4Core(bare_elf(tmp_path, "split.c", SPLIT_STEP))
    rows = [(100 * k, 7, k, 0, 0) for k in range(50)]  # odd xd: the update takes its longer path
    got = measure_law(core, "smc", "fixed", {"toy": rows}, ToyReference())
    split = got["input_to_dac"]
    assert got["toy"]["mismatches"] == 0 and split["toy"]["mismatches"] == 0
    assert split["toy"]["within_static_bounds"] and split["toy_update"]["within_static_bounds"]
    assert split["static"]["longest"] < got["static"]["shortest"]  # the output alone is shorter than the step
    assert split["toy_update"]["min"] < split["toy_update"]["max"]  # both paths of the update ran
    wrong = ToyReference()
    wrong.step = lambda pos, force, xd, vd, ad: (pos + force) & 0xFFFF  # misses the state
    assert measure_law(core, "smc", "fixed", {"toy": rows}, wrong)["toy"]["mismatches"] > 0


def test_the_committed_step_is_bit_exact_on_the_m4_and_inside_its_static_bounds(default_design):
    report = m4_report(default_design, GENERATED, steps=200, flavours=("fixed",), log=lambda line: None)
    for opt, level in report["levels"].items():
        assert level["text_bytes"]["fixed"] > 0
        for law in ("smc", "pid"):
            got = level[law]["fixed"]
            bounds = got["static"]
            assert "shortest" in bounds, (opt, law, bounds)
            for stream in ("random_extreme", "triangle"):
                s = got[stream]
                assert s["steps"] == 200 and s["mismatches"] == 0, (opt, law, stream, s)
                assert bounds["shortest"] <= s["min"] <= s["median"] <= s["max"] <= bounds["longest"], (opt, law, stream)
    assert report["headline"]["smc_fixed_instr_per_step"] == report["levels"]["-O2"]["smc"]["fixed"]["random_extreme"]["median"]


def test_the_baseline_builds_and_agrees_with_its_host_build(default_design):
    report = m4_report(default_design, BASELINE, steps=100, opt_levels=("-O2",), flavours=("fixed",), reference="host",
                       log=lambda line: None)
    smc = report["levels"]["-O2"]["smc"]["fixed"]
    assert smc["random_extreme"]["mismatches"] == 0 and smc["triangle"]["mismatches"] == 0
    assert smc["input_to_dac"] is None  # the baseline has no pzc_smc_output
    assert report["headline"]["input_to_dac_instr"] is None


def test_the_triangle_is_pzc_bench_c_s_stream():
    fixed, double = triangle_stream(3)
    assert fixed.tolist() == [[16384, 13107, 8796093, 0, 0], [16387, 13108, 8803129, 0, 0], [16390, 13109, 8810165, 0, 0]]
    assert double[:, 0].tolist() == [2e-6, 2e-6 + 1.6e-9, 2e-6 + 3.2e-9]
