"""Verification layers (issue 6, host part): each catches a deliberately broken firmware."""
import shutil
import subprocess

import pytest

from sim.verification.vectors import random_extreme_records, write_vectors
from sim.verification.verify import build_runner, expected_outputs, run_target
from tests.conftest import GENERATED, needs_tools, require_tools

SAN = ["-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all"]


@pytest.fixture(scope="module")
def streams(default_design, tmp_path_factory):
    work = tmp_path_factory.mktemp("verify")
    rec = random_extreme_records(default_design, 3000, seed=1)
    return {"random": (write_vectors(work / "r.vec", rec), "smc", expected_outputs(default_design, rec))}, work


def seeded(tmp_path, old, new):
    """A copy of the generated firmware with one deliberate bug."""
    gen = tmp_path / "gen"
    shutil.copytree(GENERATED, gen)
    src = gen / "pzc_controller.c"
    text = src.read_text()
    assert old in text
    src.write_text(text.replace(old, new, 1))
    return gen


def test_committed_firmware_passes_both_layers(streams, tmp_path):
    s, work = streams
    assert run_target(build_runner("gcc", ["-O2"], GENERATED, tmp_path / "r"), s, work)[0]
    assert run_target(build_runner("gcc", SAN, GENERATED, tmp_path / "s"), s, work, env={"PATH": "/usr/bin:/bin"})[0]


def test_a_wrong_coefficient_fails_the_bit_exact_check(streams, tmp_path):
    s, work = streams
    gen = seeded(tmp_path, "pzc_mlahr_s32(acc32, prm->law_r0,", "pzc_mlahr_s32(acc32, prm->law_r0 + 65536,")
    ok, _, why = run_target(build_runner("gcc", ["-O2"], gen, tmp_path / "r"), s, work)
    assert not ok and "differs from the bit-true model" in why


def test_an_out_of_bounds_write_fails_the_sanitizer(streams, tmp_path):
    s, work = streams
    gen = seeded(tmp_path, "    z[1] = max2(", "    z[PZC_N_PLAY + 4u] = z[1]; z[1] = max2(")
    ok, _, why = run_target(build_runner("gcc", SAN, gen, tmp_path / "s"), s, work, env={"PATH": "/usr/bin:/bin"})
    assert not ok and "AddressSanitizer" in why


def test_a_signed_overflow_fails_the_sanitizer(streams, tmp_path):
    s, work = streams
    gen = seeded(tmp_path, "    innov = sub(y, state->xp);", "    innov = sub(y, state->xp); innov = (y > 0) ? y + INT32_MAX : innov;")
    ok, _, why = run_target(build_runner("gcc", SAN, gen, tmp_path / "s"), s, work, env={"PATH": "/usr/bin:/bin"})
    assert not ok and "runtime error" in why


def test_eva_proves_the_committed_step_and_flags_a_seeded_overflow(tmp_path):
    from sim.verification.verify import eva_alarms

    require_tools("frama-c")
    assert eva_alarms(GENERATED, "x86_64") == 0
    gen = seeded(tmp_path, "    innov = sub(y, state->xp);", "    innov = sub(y, state->xp); innov = (y > 0) ? y + INT32_MAX : innov;")
    assert eva_alarms(gen, "x86_64") > 0


def test_the_avr_uart_lines_parse_to_int32_words():
    from sim.verification.verify import parse_avr_uart

    # simavr prints each USART line in colour and shows the newline itself as '.'
    text = ("Loaded 21620 .text at address 0x0\n"
            "\x1b[32m00006667 00000002 ffffffff 80000000.\n\x1b[0m"
            "\x1b[32m00000000 00000002 7fffffff 00000010.\n\x1b[0m\x1b[32mEND.\n\x1b[0m")
    assert parse_avr_uart(text).tolist() == [26215, 2, -1, -2**31, 0, 2, 2**31 - 1, 16]
    with pytest.raises(ValueError, match="END"):
        parse_avr_uart("\x1b[32m00006667 00000000.\n")


def test_the_avr_vector_header_spells_int32_min_without_overflow():
    import numpy as np

    from sim.verification.verify import avr_vector_header

    text = avr_vector_header(np.array([[0, 65535, -2**31, 2**31 - 1, -5]]))
    assert "#define PZC_AVR_STEPS 1u" in text
    assert "{0L, 65535L, (-2147483647L - 1L), 2147483647L, -5L}" in text
    assert "PZC_AVR_START_WORDS" not in text
    started = avr_vector_header(np.array([[0, 0, 0, 0, 0]]), start_words=[0, -7, 2**31 - 1])
    assert "#define PZC_AVR_START_WORDS 1" in started and "pzc_avr_start[3] PROGMEM = {0L, -7L, 2147483647L};" in started


needs = needs_tools


@needs("avr-gcc", "simavr")
def test_the_avr_target_runs_the_committed_step_and_catches_a_seeded_bug(default_design, tmp_path):
    from sim.verification.verify import run_avr

    rec = random_extreme_records(default_design, 400, seed=1)
    expected = expected_outputs(default_design, rec)
    # the first 200 steps from init, the last 200 from the model's state after step 199
    segments = {"head": (rec[:200], None, expected[:200]), "tail": (rec[200:], expected[199, 2:], expected[200:])}
    assert run_avr(GENERATED, segments, tmp_path) == (True, 400, "")
    gen = seeded(tmp_path, "pzc_mlahr_s32(acc32, prm->law_r0,", "pzc_mlahr_s32(acc32, prm->law_r0 + 65536,")
    (tmp_path / "bad").mkdir()
    ok, _, why = run_avr(gen, {"tail": segments["tail"]}, tmp_path / "bad")
    assert not ok and "differs from the bit-true model" in why


@needs("arm-none-eabi-gcc", "qemu-system-arm")
def test_the_cortex_m4_target_runs_the_committed_step_and_catches_a_seeded_bug(streams, tmp_path):
    from sim.verification.verify import M4_CC, M4_DIR, M4_FLAGS, M4_LINK, ROOT, semihosted_m4

    s, work = streams
    sources = [ROOT / "firmware_c/runner/pzc_runner.c", M4_DIR / "pzc_startup_m4.c"]
    good = build_runner(M4_CC, M4_FLAGS, GENERATED, tmp_path / "good.elf", sources=sources, link=M4_LINK)
    assert run_target(good, s, work, command=semihosted_m4) == (True, 3000, "")
    gen = seeded(tmp_path, "pzc_mlahr_s32(acc32, prm->law_r0,", "pzc_mlahr_s32(acc32, prm->law_r0 + 65536,")
    bad = build_runner(M4_CC, M4_FLAGS, gen, tmp_path / "bad.elf", sources=sources, link=M4_LINK)
    ok, _, why = run_target(bad, s, work, command=semihosted_m4)
    assert not ok and "differs from the bit-true model" in why


def deviation_rules() -> set[str]:
    """The MISRA rules that firmware_c/README.md's deviation table lists (its counts are one
    cppcheck version's output, for the reader: the rules are the contract)."""
    import re

    from sim.verification.verify import ROOT

    rules = set()
    for line in (ROOT / "firmware_c/README.md").read_text().splitlines():
        m = re.match(r"\| ([0-9.]+(?:, [0-9.]+)*) [^|]*\| \d+ \|", line)
        if m:
            rules.update(m.group(1).split(", "))
    return rules


@needs("cppcheck")
def test_every_misra_finding_is_a_listed_deviation(tmp_path):
    """Each rule cppcheck reports is a listed deviation, and each listed deviation still occurs."""
    from sim.verification.verify import misra_findings

    listed = deviation_rules()
    assert {"2.5", "8.7", "10.7", "10.8"} <= listed  # the table was read
    found = set(misra_findings(GENERATED)["by_rule"])
    assert found - listed == set(), "findings that are not listed deviations"
    assert listed - found == set(), "listed deviations that no longer occur: remove them from the table"
    # a finding of a rule outside the table (15.1: goto) is caught
    gen = seeded(tmp_path, "    innov = sub(y, state->xp);", "    innov = sub(y, state->xp);\n    goto pzc_done;\npzc_done:")
    assert "15.1" in set(misra_findings(gen)["by_rule"]) - listed


@needs("clang")
def test_the_fuzzer_finds_a_state_word_leaving_its_declared_range(tmp_path):
    """Without the clamp on S, some declared state and input drive S past PZC_SLIDING_MAX.

    A run count and a seed, not a time: the same run every time. From an empty corpus (the
    committed one already holds such an input, found while it is read in), seeds 1..20 needed
    22,704 to 35,010 runs (seed 1: 24,413, under a second); the limit is about 8.5 times the most.
    """
    from sim.verification.verify import run_fuzzer

    gen = seeded(tmp_path, "    S_new = clamp(acc32, prm->sliding_lo, prm->sliding_hi);\n", "    S_new = acc32;\n")
    result = run_fuzzer(gen, tmp_path, runs=300_000, seed=1, corpus=None)
    assert result["finding"] and "deadly signal" in result["problem"]
    assert list(tmp_path.glob("crash-*"))


def test_the_calibration_constant_build_is_bit_exact_and_cannot_bind_a_block(streams, tmp_path):
    """-DPZC_CALIBRATION_CONSTANT folds the design's block into the step: the same bits as the
    bit-true model, and no init_with to bind another block with (a link error, not an ignore)."""
    s, work = streams
    runner = build_runner("gcc", ["-O2", "-DPZC_CALIBRATION_CONSTANT"], GENERATED, tmp_path / "r")
    assert run_target(runner, s, work)[0]
    symbols = subprocess.run(["nm", str(runner)], capture_output=True, text=True, check=True).stdout
    assert " T pzc_smc_init\n" in symbols and "pzc_smc_init_with" not in symbols
    default = build_runner("gcc", ["-O2"], GENERATED, tmp_path / "d")
    assert "pzc_smc_init_with" in subprocess.run(["nm", str(default)], capture_output=True, text=True, check=True).stdout
