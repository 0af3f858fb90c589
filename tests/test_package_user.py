"""The integration package as a user meets it (issue 16, part 4).

- The Simulink wrapper is instance-based: two instances (and the C Caller glue's two stages)
  interleaved step by step on two different streams each give the bit-true model's outputs run
  alone on its stream (DAC code, u, S, P_est), and a second simulation run after the reset
  repeats the first run.
- pzc_board.h's constants, compiled, equal the design's (computed here from design.json), and a
  design with another sample time changes them; a design-id check fails to compile against
  another design.
- The ISR example, cross-compiled for the Cortex-M4 with the shipped toolchain file (CMake) and
  linked with a test board (its own vector table, reset handler and semihosting, -nostdlib),
  runs under qemu-system-arm (mps2-an386) from SysTick; its DAC codes equal the host build's and
  the bit-true model's, and the image needs nothing from libc or libgcc.
- The README's Cortex-M4 figures agree with a fresh measurement.
"""
from __future__ import annotations

import ctypes
import dataclasses
import hashlib
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from codegen.fmu import converters
from codegen.generate import parameters
from codegen.package import FIGURES, render_package, sources_digest, write_package
from design.spec import load_spec
from design.typed import FrozenDict
from sim.loop.plant_design import design_from_spec
from sim.verification.bittrue import BitTruePid, BitTrueSmc
from sim.verification.m4_cost import triangle_stream
from sim.verification.m4_figures import OPT_LEVELS, package_figures
from sim.verification.m4_figures import sources_digest as folder_digest
from sim.verification.vectors import random_extreme_records
from sim.verification.verify import M4_CC, tool_version
from tests.conftest import GENERATED, STRICT, compile_library, missing_tool

QEMU_TIMEOUT_S = 120
M4_CLOCK_HZ = 25_000_000  # qemu's mps2-an386 SysTick runs from the 25 MHz processor clock


@pytest.fixture(scope="module")
def design(plant_model):
    """The default design without the range simulation (quick)."""
    return design_from_spec(load_spec("default").replace(fixed_point={"simulation_s": 0.0}), plant_model)


@pytest.fixture(scope="module")
def package(design, tmp_path_factory):
    folder = tmp_path_factory.mktemp("user") / "firmware"
    write_package(design, folder)
    return folder


def recorded_samples(design, n_smooth: int = 150, n_random: int = 250) -> np.ndarray:
    """(pos_code, force_code, xd, vd, ad) rows: a slow triangle, then random and extreme inputs."""
    smooth, _ = triangle_stream(n_smooth)
    return np.vstack([smooth, random_extreme_records(design, n_random, seed=16)]).astype(np.int64)


def bit_true_codes(design, rows) -> list[int]:
    model = BitTrueSmc(design.fixed_point)
    return [model.step(*map(int, r)) for r in rows]


# ------------------------------------------------------------------------------ Simulink wrapper
def si_rows(design, rows) -> list[tuple[float, ...]]:
    """SI inputs that the wrapper's conversions turn back into exactly these codes and words."""
    cv, f = converters(design), design.fixed_point.formats
    pos, force = cv["position_adc"], cv["force_adc"]
    return [(pos.low + int(p) * pos.lsb, force.low + int(c) * force.lsb, int(x) * 2.0 ** -f["position"],
             int(v) * 2.0 ** -f["velocity"], int(a) * 2.0 ** -f["acceleration"]) for p, c, x, v, a in rows]


@pytest.fixture(scope="module")
def simulink(package, tmp_path_factory):
    library = compile_library([package / "pzc_simulink.c", package / "pzc_simulink_stages.c", package / "pzc_controller.c"],
                              tmp_path_factory.mktemp("sl") / "libpzc_sl.so")
    lib = ctypes.CDLL(str(library))
    d, p = ctypes.c_double, ctypes.POINTER(ctypes.c_double)
    lib.pzc_sl_smc_step.argtypes = [ctypes.c_void_p, d, d, d, d, d, p, p, p]
    lib.pzc_sl_smc_step.restype = ctypes.c_uint16
    lib.pzc_sl_pid_step.argtypes = [ctypes.c_void_p, d, d, d, d, d, p, p]
    lib.pzc_sl_pid_step.restype = ctypes.c_uint16
    for stage in (lib.pzc_sl_stage1_step, lib.pzc_sl_stage2_step):
        stage.argtypes = [d, d, d, d, d, p, p, p]
        stage.restype = ctypes.c_uint16
    for name in ("pzc_sl_smc_init", "pzc_sl_smc_reset", "pzc_sl_pid_init", "pzc_sl_pid_reset"):
        getattr(lib, name).argtypes = [ctypes.c_void_p]
    lib.pzc_sl_smc_bytes.restype = lib.pzc_sl_pid_bytes.restype = ctypes.c_uint32
    return lib


def smc_call(step, inst=None):
    """One wrapper SMC step -> (code, u, S, P_est), through the pointer outputs."""
    def call(row):
        u, s, p = ctypes.c_double(), ctypes.c_double(), ctypes.c_double()
        args = (*row, ctypes.byref(u), ctypes.byref(s), ctypes.byref(p))
        code = step(inst, *args) if inst is not None else step(*args)
        return code, u.value, s.value, p.value
    return call


def test_two_wrapper_instances_run_two_streams_without_sharing_state(design, simulink):
    """SMC instances A and B and a PID instance, stepped in turn on different streams: each
    gives, at every step, what the bit-true model gives run alone on its stream; after the
    reset a second run repeats the first, output for output."""
    lib, fp = simulink, design.fixed_point
    f = fp.formats
    streams = {"a": recorded_samples(design, 300, 0), "b": random_extreme_records(design, 300, seed=23)}
    si = {k: si_rows(design, rows) for k, rows in streams.items()}
    insts = {k: ctypes.create_string_buffer(lib.pzc_sl_smc_bytes()) for k in ("a", "b")}
    pid = ctypes.create_string_buffer(lib.pzc_sl_pid_bytes())
    for inst in insts.values():
        lib.pzc_sl_smc_init(inst)
    lib.pzc_sl_pid_init(pid)
    models = {k: BitTrueSmc(fp) for k in streams}
    pid_model = BitTruePid(fp)
    force_lsb, s_lsb, i_lsb = 2.0 ** -f["force"], 2.0 ** -f["sliding"], 2.0 ** -f["integral"]

    def run(check: bool):
        seen = []
        for k in range(300):
            for name in ("a", "b"):
                got = smc_call(lib.pzc_sl_smc_step, insts[name])(si[name][k])
                if check:
                    m = models[name]
                    want = (m.step(*map(int, streams[name][k])), m.u * force_lsb, m.s * s_lsb, m.p_est * force_lsb)
                    assert got == want, (name, k, got, want)
                seen.append(got)
            u, integral = ctypes.c_double(), ctypes.c_double()
            code = lib.pzc_sl_pid_step(pid, *si["b"][k], ctypes.byref(u), ctypes.byref(integral))
            if check:
                assert (code, u.value, integral.value) == (pid_model.step(*map(int, streams["b"][k])),
                                                           pid_model.u * force_lsb, pid_model.s * i_lsb), k
            seen.append((code, u.value, integral.value))
        return seen

    first = run(check=True)
    assert len({row[0] for row in first[0::3]}) > 50 and len({row[0] for row in first[1::3]}) > 20  # both streams move
    for inst in insts.values():
        lib.pzc_sl_smc_reset(inst)
    lib.pzc_sl_pid_reset(pid)
    assert run(check=False) == first  # the second simulation run starts from rest, as the first did
    # the C Caller glue: its two stages are two instances, reset by the Initialize code
    lib.pzc_sl_stages_init()
    for _ in range(2):
        for k in range(300):
            assert smc_call(lib.pzc_sl_stage1_step)(si["a"][k]) == first[3 * k]
            assert smc_call(lib.pzc_sl_stage2_step)(si["b"][k]) == first[3 * k + 1]
        lib.pzc_sl_stages_init()
    # null pointers for the outputs a block does not use
    lib.pzc_sl_smc_init(insts["a"])
    assert lib.pzc_sl_smc_step(insts["a"], *si["a"][0], None, None, None) == first[0][0]


LAW_R0_STEP = 1 << 24  # added to the law's first residual: a second stage, another gain


def test_two_wrapper_instances_run_two_calibrations_from_one_build(design, simulink):
    """Instance A on the design's block, instance B bound (init_with) to a copy whose law gain
    differs, stepped in turn on one stream: each equals the bit-true model of its own
    coefficients, the two differ, and A's block is untouched."""
    lib, fp = simulink, design.fixed_point
    blocks = parameters(design)
    fields = [p.name for p in blocks["compensator"]] + [p.name for p in blocks["smc"]]
    default = (ctypes.c_int32 * len(fields)).in_dll(lib, "pzc_smc_params")
    before = list(default)
    tuned = (ctypes.c_int32 * len(fields))(*default)
    where = fields.index("law_r0")
    tuned[where] += LAW_R0_STEP
    lib.pzc_sl_smc_init_with.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    a, b = (ctypes.create_string_buffer(lib.pzc_sl_smc_bytes()) for _ in range(2))
    lib.pzc_sl_smc_init(a)
    lib.pzc_sl_smc_init_with(b, ctypes.byref(tuned))
    law = fp.dots["law"]
    tuned_law = dataclasses.replace(law, terms=(dataclasses.replace(law.terms[0], coef=law.terms[0].coef + LAW_R0_STEP),
                                                *law.terms[1:]))
    tuned_fp = dataclasses.replace(fp, dots=FrozenDict({**fp.dots, "law": tuned_law}))
    models = {"a": BitTrueSmc(fp), "b": BitTrueSmc(tuned_fp)}
    rows = recorded_samples(design, 300, 0)
    si = si_rows(design, rows)
    differ = 0
    for k in range(300):
        got = {name: smc_call(lib.pzc_sl_smc_step, inst)(si[k]) for name, inst in (("a", a), ("b", b))}
        for name, m in models.items():
            assert got[name][0] == m.step(*map(int, rows[k])), (name, k)
        differ += got["a"] != got["b"]
    assert differ > 100  # another gain: another controller
    assert list(default) == before  # the design's block is const: B's tuning did not touch it


# ------------------------------------------------------------------------------ pzc_board.h
BOARD_PRINT = r"""
#include <stdio.h>
#include "pzc_board.h"

int main(void)
{
    printf("ts %.17g\nfs %.17g\nts_us %.17g\nts_ns %lu\n", PZC_SAMPLE_TIME_S, PZC_SAMPLE_RATE_HZ,
           PZC_SAMPLE_PERIOD_US, PZC_SAMPLE_PERIOD_NS);
    printf("reload_25M %lu\nreload_168M %lu\nexact_25M %d\nexact_1 %d\n", PZC_TIMER_RELOAD(25000000),
           PZC_TIMER_RELOAD(168000000), (int)PZC_TIMER_TICKS_EXACT(25000000), (int)PZC_TIMER_TICKS_EXACT(25000001));
    printf("xd_bits %d\nvd_bits %d\nad_bits %d\nword_min %ld\nword_max %ld\n", PZC_XD_FRAC_BITS, PZC_VD_FRAC_BITS,
           PZC_AD_FRAC_BITS, (long)PZC_WORD_MIN, (long)PZC_WORD_MAX);
    printf("pos_bits %d\npos_min %.17g\npos_max %.17g\n", PZC_POS_ADC_BITS, PZC_POS_ADC_MIN_M, PZC_POS_ADC_MAX_M);
    printf("force_bits %d\nforce_min %.17g\nforce_max %.17g\n", PZC_FORCE_ADC_BITS, PZC_FORCE_ADC_MIN_N, PZC_FORCE_ADC_MAX_N);
    printf("dac_bits %d\ndac_min %.17g\ndac_max %.17g\ngain %.17g\n", PZC_DAC_BITS, PZC_DAC_MIN_V, PZC_DAC_MAX_V, PZC_AMP_GAIN);
    printf("code_min %u\ncode_max %u\ncode_min_v %.17g\ncode_max_v %.17g\n", PZC_DAC_CODE_MIN, PZC_DAC_CODE_MAX,
           PZC_DAC_CODE_MIN_V, PZC_DAC_CODE_MAX_V);
    printf("id %s\nid_u32 %lx\n", PZC_DESIGN_ID, PZC_DESIGN_ID_U32);
    printf("neg %.17g\n", -PZC_POS_ADC_MIN_M); /* a negative constant is parenthesised */
    return 0;
}
"""


def board_constants(folder: Path, workdir: Path) -> dict[str, str]:
    """pzc_board.h's constants as a C program prints them (strict flags)."""
    (workdir / "print.c").write_text(BOARD_PRINT)
    exe = workdir / "print"
    done = subprocess.run(["gcc", *STRICT, f"-I{folder}", "-o", str(exe), str(workdir / "print.c")], capture_output=True, text=True)
    assert done.returncode == 0 and not done.stderr, done.stderr
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    return dict(line.split(" ", 1) for line in out.splitlines())


def expected_constants(design) -> dict[str, str]:
    """The same constants, from design.json alone (not through codegen)."""
    design = design.to_dict()  # design.json's content: the id is the digest of its JSON
    ts, conv, fp = design["sample_time_s"], design["converters"], design["fixed_point"]
    c = fp["constants"]
    g = lambda v: f"{float(v):.17g}"  # noqa: E731 - as printf's %.17g (the same shortest round trip)
    ns = round(ts * 1e9)
    dac = conv["dac"]
    volts = lambda code: dac["min"] + code * (dac["max"] - dac["min"]) / 2 ** dac["bits"]  # noqa: E731
    design_id = hashlib.sha256(json.dumps(design, sort_keys=True, default=str).encode()).hexdigest()[:16]
    return {"ts": g(ts), "fs": g(1 / ts), "ts_us": g(ts * 1e6), "ts_ns": str(ns),
            "reload_25M": str(25_000_000 * ns // 10**9 - 1), "reload_168M": str(168_000_000 * ns // 10**9 - 1),
            "exact_25M": "1", "exact_1": "0",
            "xd_bits": str(fp["formats"]["position"]), "vd_bits": str(fp["formats"]["velocity"]),
            "ad_bits": str(fp["formats"]["acceleration"]), "word_min": str(fp["word_min"]), "word_max": str(fp["word_max"]),
            "pos_bits": str(conv["position_adc"]["bits"]), "pos_min": g(conv["position_adc"]["min"]),
            "pos_max": g(conv["position_adc"]["max"]),
            "force_bits": str(conv["force_adc"]["bits"]), "force_min": g(conv["force_adc"]["min"]),
            "force_max": g(conv["force_adc"]["max"]),
            "dac_bits": str(dac["bits"]), "dac_min": g(dac["min"]), "dac_max": g(dac["max"]), "gain": g(conv["amplifier_gain"]),
            "code_min": str(c["code_min"]), "code_max": str(c["code_max"]),
            "code_min_v": g(volts(c["code_min"])), "code_max_v": g(volts(c["code_max"])),
            "id": design_id, "id_u32": design_id[:8].lstrip("0") or "0", "neg": g(-conv["position_adc"]["min"])}


def test_board_header_constants_are_the_designs(design, package, plant_model, tmp_path):
    got = board_constants(package, tmp_path)
    assert got == expected_constants(design)
    assert got["ts_ns"] == "100000" and got["reload_25M"] == "2499"  # the default design: 10 kHz
    # A design with another sample time changes them, and a design-id check written against
    # the first design no longer compiles.
    other = design_from_spec(load_spec("default").replace(fixed_point={"simulation_s": 0.0},
                                                          sampling={"sample_time_s": 5e-5}), plant_model)
    folder = tmp_path / "other"
    folder.mkdir()
    (folder / "pzc_board.h").write_text(render_package(other)["pzc_board.h"])
    moved = board_constants(folder, tmp_path)
    assert moved == expected_constants(other)
    assert moved["fs"] == "20000" and moved["ts_ns"] == "50000" and moved["reload_25M"] == "1249"
    assert moved["id"] != got["id"]
    check = tmp_path / "check.c"
    check.write_text(f'#include "pzc_board.h"\nPZC_STATIC_ASSERT_DESIGN(0x{got["id"][:8]}u);\n')
    for where, ok in ((package, True), (folder, False)):
        done = subprocess.run(["gcc", *STRICT, "-c", f"-I{where}", "-o", str(tmp_path / "check.o"), str(check)],
                              capture_output=True, text=True)
        assert (done.returncode == 0) == ok, done.stderr


# ------------------------------------------------------------------------------ the ISR under qemu
def c_int32(v: int) -> str:
    return "(-2147483647 - 1)" if v == -2**31 else str(v)


def samples_header(rows) -> str:
    body = ",\n".join("    {" + ", ".join(c_int32(int(v)) for v in r) + "}" for r in rows)
    return (f"/* recorded samples: pos_code, force_code, xd, vd, ad */\n#define PZC_TEST_N {len(rows)}u\n"
            f"static const int32_t pzc_test_samples[PZC_TEST_N][5] = {{\n{body}\n}};\n")


# The board functions of pzc_isr_example.h over the recorded samples (host and target alike).
BOARD_SAMPLES = r"""
#include <stdint.h>

#include "pzc_isr_example.h"
#include "samples.h"

static volatile uint32_t pzc_test_k; /* the sample the next interrupt reads */
static uint16_t pzc_test_dac[PZC_TEST_N];

static uint32_t pzc_test_index(void)
{
    const uint32_t k = pzc_test_k;
    return k < PZC_TEST_N ? k : PZC_TEST_N - 1u;
}

uint16_t pzc_board_position_adc(void) { return (uint16_t)pzc_test_samples[pzc_test_index()][0]; }
uint16_t pzc_board_force_adc(void) { return (uint16_t)pzc_test_samples[pzc_test_index()][1]; }

void pzc_board_reference(int32_t *xd_q, int32_t *vd_q, int32_t *ad_q)
{
    const int32_t *row = pzc_test_samples[pzc_test_index()];
    *xd_q = row[2];
    *vd_q = row[3];
    *ad_q = row[4];
}

void pzc_board_dac_write(uint16_t code)
{
    const uint32_t k = pzc_test_k;
    if (k < PZC_TEST_N) {
        pzc_test_dac[k] = code;
        pzc_test_k = k + 1u;
        if (k + 1u == PZC_TEST_N) { pzc_board_timer_stop(); }
    }
}
"""

# Host: the timer is the loop of main; its first interrupt fires inside pzc_board_timer_start, as
# a pending timer interrupt would the moment it is enabled (so a start order that enabled the
# interrupt before the init would step a state that is not initialised).
HOST_BOARD = BOARD_SAMPLES + r"""
#include <stdio.h>

static int pzc_test_running;

void pzc_board_timer_start(uint32_t reload)
{
    (void)reload;
    pzc_test_running = 1;
    PZC_ISR_HANDLER();
}

void pzc_board_timer_stop(void) { pzc_test_running = 0; }

int main(void)
{
    uint32_t k;
    pzc_isr_start();
    while (pzc_test_running) { PZC_ISR_HANDLER(); }
    for (k = 0; k < PZC_TEST_N; ++k) { printf("%u\n", (unsigned)pzc_test_dac[k]); }
    return 0;
}
"""

# Cortex-M4 on qemu mps2-an386: our own vector table, reset handler (copy .data, zero .bss) and
# semihosting (SYS_WRITE0, SYS_EXIT); SysTick raises the example's SysTick_Handler. No FPU.
M4_BOARD = BOARD_SAMPLES + r"""
#define PZC_SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define PZC_SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define PZC_SYST_CVR (*(volatile uint32_t *)0xE000E018u)

void pzc_board_timer_start(uint32_t reload)
{
    PZC_SYST_RVR = reload;
    PZC_SYST_CVR = 0u;
    PZC_SYST_CSR = 7u; /* processor clock, interrupt, enable: the last step of pzc_isr_start */
}

void pzc_board_timer_stop(void) { PZC_SYST_CSR = 0u; }

static void pzc_test_semihost(uint32_t op, uint32_t arg)
{
    __asm__ volatile("mov r0, %0\n\tmov r1, %1\n\tbkpt 0xab" : : "r"(op), "r"(arg) : "r0", "r1", "memory");
}

static void pzc_test_exit(int ok)
{
    pzc_test_semihost(0x18u, ok ? 0x20026u : 0x20023u); /* ApplicationExit, or RunTimeErrorUnknown */
    for (;;) { }
}

static volatile uint32_t pzc_test_data_word = 0x5a5aa5a5u; /* .data: checks the copy */
static char pzc_test_text[PZC_TEST_N * 6u + 1u];

static void pzc_test_main(void)
{
    uint32_t k, n = 0u;
    pzc_isr_start();
    while (pzc_test_k < PZC_TEST_N) { __asm__ volatile("wfi"); }
    pzc_isr_stop();
    for (k = 0u; k < PZC_TEST_N; ++k) {
        char digits[5];
        uint32_t v = pzc_test_dac[k], i = 0u;
        do { digits[i++] = (char)('0' + v % 10u); v /= 10u; } while (v != 0u);
        while (i > 0u) { pzc_test_text[n++] = digits[--i]; }
        pzc_test_text[n++] = '\n';
    }
    pzc_test_text[n] = '\0';
    pzc_test_semihost(0x04u, (uint32_t)(uintptr_t)pzc_test_text);
    pzc_test_exit(pzc_test_data_word == 0x5a5aa5a5u);
}

extern uint32_t __data_load, __data_start, __data_end, __bss_start, __bss_end, __stack_top;

void pzc_test_reset(void);
void pzc_test_reset(void)
{
    volatile uint32_t *dst = &__data_start;
    const volatile uint32_t *src = &__data_load;
    while (dst < &__data_end) { *dst++ = *src++; }
    for (dst = &__bss_start; dst < &__bss_end;) { *dst++ = 0u; }
    pzc_test_main();
}

void pzc_test_fault(void);
void pzc_test_fault(void) { pzc_test_exit(0); }

typedef void (*pzc_test_vector_t)(void);

__attribute__((section(".vectors"), used)) static const pzc_test_vector_t pzc_test_vectors[16] = {
    (pzc_test_vector_t)(uintptr_t)&__stack_top, pzc_test_reset,
    pzc_test_fault, pzc_test_fault, pzc_test_fault, pzc_test_fault, pzc_test_fault, /* NMI .. UsageFault */
    0, 0, 0, 0, pzc_test_fault, pzc_test_fault, 0, pzc_test_fault,                   /* SVCall, DebugMon, PendSV */
    PZC_ISR_HANDLER,                                                                   /* 15: SysTick */
};
"""

M4_LINKER_SCRIPT = """
MEMORY
{
  CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
  RAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
ENTRY(pzc_test_reset)
SECTIONS
{
  .text : { KEEP(*(.vectors)) *(.text .text.*) *(.rodata .rodata.*) . = ALIGN(4); } > CODE
  .ARM.exidx : { *(.ARM.exidx*) } > CODE
  .data : { __data_start = .; *(.data .data.*) . = ALIGN(4); __data_end = .; } > RAM AT > CODE
  __data_load = LOADADDR(.data);
  .bss (NOLOAD) : { __bss_start = .; *(.bss .bss.*) *(COMMON) . = ALIGN(4); __bss_end = .; } > RAM
  __stack_top = ORIGIN(RAM) + LENGTH(RAM);
}
"""


def _cmake(*args):
    done = subprocess.run([shutil.which("cmake"), *map(str, args)], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return done


def test_the_isr_example_runs_on_a_cortex_m4_under_qemu_like_on_the_host(design, package, tmp_path):
    """CMake with the shipped toolchain file builds the package and a -nostdlib image of the ISR
    example with the test's board; qemu runs it from SysTick for 400 samples; its DAC codes are
    the host build's and the bit-true model's, and the image calls nothing outside itself."""
    for tool in ("cmake", M4_CC, "qemu-system-arm"):
        if shutil.which(tool) is None:
            missing_tool(tool)
    rows = recorded_samples(design)
    want = bit_true_codes(design, rows)
    assert len(set(want)) > 100  # the samples exercise the law

    # host: the same package sources with gcc, driven by the same samples
    host = tmp_path / "host"
    host.mkdir()
    (host / "samples.h").write_text(samples_header(rows))
    (host / "board.c").write_text(HOST_BOARD)
    exe = host / "isr"
    done = subprocess.run(["gcc", *STRICT, "-O2", f"-I{host}", f"-I{package}", f"-DPZC_ISR_TIMER_CLOCK_HZ={M4_CLOCK_HZ}",
                           "-o", str(exe), str(host / "board.c"), str(package / "pzc_isr_example.c"),
                           str(package / "pzc_controller.c")], capture_output=True, text=True)
    assert done.returncode == 0 and not done.stderr, done.stderr
    host_codes = [int(v) for v in subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()]
    assert host_codes == want

    # target: a user's CMake project around the package, cross-compiled with its toolchain file
    app = tmp_path / "m4"
    app.mkdir()
    (app / "samples.h").write_text(samples_header(rows))
    (app / "board_m4.c").write_text(M4_BOARD)
    (app / "m4.ld").write_text(M4_LINKER_SCRIPT)
    strict = " ".join(f for f in STRICT if not f.startswith("-std="))
    (app / "CMakeLists.txt").write_text(f"""cmake_minimum_required(VERSION 3.13)
project(pzc_isr_m4 C)
add_subdirectory({package.as_posix()} pzc_firmware)
add_executable(isr board_m4.c {package.as_posix()}/pzc_isr_example.c)
set_target_properties(isr PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF SUFFIX .elf)
target_include_directories(isr PRIVATE ${{CMAKE_CURRENT_SOURCE_DIR}})
target_compile_definitions(isr PRIVATE PZC_ISR_TIMER_CLOCK_HZ={M4_CLOCK_HZ})
target_compile_options(isr PRIVATE -ffreestanding {strict})
target_link_libraries(isr PRIVATE pzc::firmware)
target_link_options(isr PRIVATE -nostdlib -T${{CMAKE_CURRENT_SOURCE_DIR}}/m4.ld)
""")
    build = tmp_path / "m4-build"
    _cmake("-S", app, "-B", build, f"-DCMAKE_TOOLCHAIN_FILE={package / 'arm-none-eabi.cmake'}", "-DCMAKE_BUILD_TYPE=Release",
           "-DPZC_BUILD_F64=OFF", "-DPZC_BUILD_SIMULINK=OFF", "-DPZC_WARNINGS_AS_ERRORS=ON")
    made = _cmake("--build", build, "--verbose")
    assert "warning" not in made.stdout.lower() + made.stderr.lower(), made.stdout[-3000:]
    elf = build / "isr.elf"
    link = next(line for line in made.stdout.splitlines() if "-o isr.elf" in line)
    assert "-nostdlib" in link and "-mcpu=cortex-m4" in link and "-mfloat-abi=soft" in link, link
    prefix = M4_CC[:-3]
    undefined = subprocess.run([prefix + "nm", "-u", str(elf)], capture_output=True, text=True, check=True).stdout.split()
    assert undefined == []  # nothing from libc or libgcc
    symbols = subprocess.run([prefix + "nm", str(elf)], capture_output=True, text=True, check=True).stdout
    assert re.search(r"^00000000 [RrTt] pzc_test_vectors$", symbols, re.M), "vector table at 0"
    assert " T SysTick_Handler" in symbols and " T pzc_smc_output" in symbols
    attributes = subprocess.run([prefix + "readelf", "-A", str(elf)], capture_output=True, text=True, check=True).stdout
    assert "Tag_CPU_arch: v7E-M" in attributes and "Tag_FP_arch" not in attributes  # Cortex-M4, no FPU code

    console = tmp_path / "semihosting.txt"  # the semihosting console, apart from qemu's own messages
    run = subprocess.run(["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
                          "-chardev", f"file,id=pzc,path={console}",
                          "-semihosting-config", "enable=on,target=native,chardev=pzc", "-kernel", str(elf)],
                         capture_output=True, text=True, timeout=QEMU_TIMEOUT_S)
    assert run.returncode == 0, (run.returncode, run.stdout[-2000:], run.stderr[-2000:])  # SYS_EXIT: ran, .data intact
    m4_codes = [int(v) for v in console.read_text().split()]
    assert len(m4_codes) == len(rows)
    mismatch = [k for k, (a, b) in enumerate(zip(m4_codes, host_codes)) if a != b]
    assert not mismatch, f"first DAC code difference at sample {mismatch[0]}: {m4_codes[mismatch[0]]} != {host_codes[mismatch[0]]}"


# ------------------------------------------------------------------------------ Cortex-M4 figures
README_ROW = re.compile(r"^\| (?P<what>[^|]+?) \| (?P<o2>[\d.]+)(?: B)? \| (?P<os>[\d.]+)(?: B)? \|$", re.M)


def test_the_readme_shows_the_committed_figures(default_design):
    """The committed figures (python -m sim.verification.m4_figures) belong to today's
    firmware_c/generated, the README of the design that generated those sources shows them as
    its own, and another design's README says they were measured on other sources. No compiler
    needed: this runs wherever the fresh measurement below cannot."""
    recorded = json.loads(FIGURES.read_text())
    assert recorded["sources_digest"] == folder_digest(GENERATED), \
        "firmware_c/generated changed since the figures: rerun python -m sim.verification.m4_figures"
    files = render_package(default_design)
    assert sources_digest(files) == recorded["sources_digest"]  # make package's design is the committed one
    readme = files["README.md"]
    assert "measured\non these very sources" in readme
    rows = {m["what"]: (m["o2"], m["os"]) for m in README_ROW.finditer(readme)}
    levels = recorded["levels"]
    assert rows["instructions per SMC step (`pzc_smc_step`)"] == tuple(str(levels[o]["instr_per_step"]["smc"]) for o in OPT_LEVELS)
    assert rows["stack, deepest call chain (`pzc_smc_step`)"] == tuple(str(levels[o]["stack"]["chains"]["pzc_smc_step"]) for o in OPT_LEVELS)
    assert rows["code (`.text` of `pzc_controller.o`, both laws)"] == tuple(str(levels[o]["text_bytes"]) for o in OPT_LEVELS)
    assert levels["-O2"]["stack"]["chains"]["pzc_smc_step"] >= max(levels["-O2"]["stack"]["functions"].values())
    moved = dataclasses.replace(default_design, sample_time_s=5e-5)  # other sources (their comments and the f64 flavour's Ts)
    other = render_package(moved)["README.md"]
    assert "measured on **other sources**" in other and "measured\non these very sources" not in other


def test_the_readme_figures_are_a_fresh_measurement():
    """The committed figures are those of today's firmware_c/generated measured again: text and
    stack exactly, instructions per step within 0.5 %. Only the compiler they were measured
    with can repeat them, so another version counts as a missing tool (fails under CI=true)."""
    if shutil.which(M4_CC) is None:
        missing_tool(M4_CC)
    recorded = json.loads(FIGURES.read_text())
    if tool_version(M4_CC) != recorded["compiler"]:
        missing_tool(recorded["compiler"], f"the figures' compiler; this machine has {tool_version(M4_CC)}")
    fresh = package_figures(GENERATED)
    for opt in OPT_LEVELS:
        old, new = recorded["levels"][opt], fresh["levels"][opt]
        assert new["text_bytes"] == old["text_bytes"], opt
        assert new["stack"] == old["stack"], opt
        for law in ("smc", "pid"):
            assert new["instr_per_step"][law] == pytest.approx(old["instr_per_step"][law], rel=0.005), (opt, law)
