"""The signal-flow table (design.json fixed_point.signal_flow) drives the state layout everywhere.

A state word added to a copy of the table, and nothing else, must appear in the generated
header's X-macro table and struct, in export_words, in the A2L's MEASUREMENTs (at the offset the
compiler gives the member), in the replay's word list and limits, and in the fuzz and EVA
harnesses, which compile unchanged and draw and check it; a fault seeded into the new word
(the firmware leaving it outside its declared range) is caught by the fuzz harness.
"""
from __future__ import annotations

import ctypes
import re
import subprocess

import pytest

from codegen.a2l import ImageAddresses, measurements
from codegen.build import STRICT_FLAGS, CBuild
from codegen.generate import render, write_files
from design.errors import DesignError
from design.typed import Design
from sim.loop.firmware_replay import state_word_limits
from tests.conftest import ROOT

EXTRA = "extra_word"
STRICT = list(STRICT_FLAGS)


def with_extra_word(design: Design, reset: int = 3, lo: int = -7, hi: int = 7) -> dict:
    """design.json's content of the design with its SMC "law" block keeping one more state
    word, just before the plays (a file edited by hand: typed by `Design.from_dict`)."""
    new = design.to_dict()
    flow = new["fixed_point"]["signal_flow"]["smc"]
    law = next(b for b in flow["blocks"] if b["name"] == "law")
    index = min(w["index"] for b in flow["blocks"] for w in b["state"] if w["name"].startswith("z["))
    for block in flow["blocks"]:
        for word in block["state"]:
            if word["index"] >= index:
                word["index"] += 1
    law["state"].append({"name": EXTRA, "index": index, "signal": "u", "class": "force",
                         "frac_bits": new["fixed_point"]["formats"]["force"], "range": [lo, hi], "clamped": False,
                         "reset": reset, "description": "a word the test adds"})
    flow["n_words"] += 1
    return new


@pytest.fixture(scope="module")
def extended(default_design, tmp_path_factory):
    design = Design.from_dict(with_extra_word(default_design))  # the table is checked on the way
    gen = tmp_path_factory.mktemp("flow") / "gen"
    write_files(render(design, "fixed"), gen)
    return design, gen


def _index(design: Design) -> int:
    return next(w.index for b in design.fixed_point.signal_flow["smc"].blocks for w in b.state if w.name == EXTRA)


def test_the_table_is_checked_on_read(default_design):
    broken = with_extra_word(default_design)
    broken["fixed_point"]["signal_flow"]["smc"]["n_words"] -= 1  # the indices no longer run 0..n-1
    with pytest.raises(DesignError, match="signal_flow.smc: the state words' indices"):
        Design.from_dict(broken)
    broken = with_extra_word(default_design, reset=9)  # the reset value outside the declared range
    with pytest.raises(DesignError, match=r"extra_word|state\[3\]\.reset"):
        Design.from_dict(broken)


def test_the_header_struct_and_export_follow_a_new_word(extended):
    design, gen = extended
    index = _index(design)
    header = (gen / "pzc_controller.h").read_text()
    assert f"X({index}u, {EXTRA}, ((int32_t)-7), ((int32_t)7))" in header
    assert f"X({index + 1}u, z[0]," in header
    assert re.search(rf"#define PZC_SMC_N_WORDS {design.fixed_point.signal_flow['smc'].n_words}u", header)
    assert f"int32_t {EXTRA};" in header
    source = (gen / "pzc_controller.c").read_text()
    assert f"state->{EXTRA} = ((int32_t)3);" in source  # its reset value
    export = " ".join(source.split("uint32_t pzc_smc_export_words(")[1].split("return count;")[0].split())
    assert f"state->dp, state->{EXTRA}}};" in export  # exported after the words before it, before the plays


def test_the_firmware_exports_the_new_word_where_the_table_and_the_replay_say(extended, tmp_path):
    design, gen = extended
    lib_path = CBuild("gcc", ("-O2",), (gen, ROOT / "firmware_c")).build([gen / "pzc_controller.c"],
                                                                        tmp_path / "libflow.so", "shared")
    lib = ctypes.CDLL(str(lib_path))
    lib.pzc_smc_state_bytes.restype = ctypes.c_uint32
    state = ctypes.create_string_buffer(lib.pzc_smc_state_bytes())
    lib.pzc_smc_init(state)
    words = (ctypes.c_int32 * 64)()
    lib.pzc_smc_export_words.restype = ctypes.c_uint32
    n = lib.pzc_smc_export_words(state, words, 64)
    index = _index(design)
    assert n == design.fixed_point.signal_flow["smc"].n_words
    assert words[index] == 3  # the new word, at its index, at its reset value
    names, low, high = state_word_limits(design, "smc", n)
    assert names[index] == EXTRA and names[index + 1] == "z0"
    assert (low[index], high[index]) == (design.fixed_point.word_min, design.fixed_point.word_max)
    with pytest.raises(ValueError, match="signal-flow table has"):
        state_word_limits(design, "smc", n - 1)  # a firmware of another layout


def test_the_a2l_measures_the_new_word_at_the_offset_the_compiler_gives_it(extended, tmp_path):
    design, gen = extended
    probe = tmp_path / "offset.c"
    probe.write_text('#include <stddef.h>\n#include <stdio.h>\n#include "pzc_controller.h"\n'
                     f'int main(void) {{ printf("%lu %lu\\n", (unsigned long)offsetof(pzc_smc_state_t, {EXTRA}), '
                     '(unsigned long)offsetof(pzc_smc_state_t, z)); return 0; }\n')
    exe = tmp_path / "offset"
    subprocess.run(["gcc", *STRICT, f"-I{gen}", str(probe), "-o", str(exe)], check=True)
    extra_offset, z_offset = map(int, subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split())
    addresses = ImageAddresses("image.elf", {"pzc_stage": (0x2000, 0), "pzc_dac_code": (0x3000, 2)})
    by_name = {m["name"]: m for m in measurements(design, addresses)}
    assert by_name[f"pzc_stage.{EXTRA}"]["offset"] == extra_offset
    assert by_name["pzc_stage.z[0]"]["offset"] == z_offset == extra_offset + 4
    assert by_name[f"pzc_stage.{EXTRA}"]["unit"] == "N"


def _preprocessed(source, gen, tmp_path, extra=()) -> str:
    done = subprocess.run(["gcc", "-E", "-P", f"-I{gen}", f"-I{ROOT / 'firmware_c'}", *extra, str(source)],
                          capture_output=True, text=True, check=True)
    return done.stdout


def test_the_fuzz_and_eva_harnesses_draw_and_check_the_new_word(extended, tmp_path):
    design, gen = extended
    index = _index(design)
    fuzz = _preprocessed(ROOT / "firmware_c/fuzz/pzc_fuzz.c", gen, tmp_path)
    assert f"smc->{EXTRA} = in_range(p + 4u * (({index}u) - 1u), (((int32_t)-7)), (((int32_t)7)));" in fuzz
    assert f"check(smc.{EXTRA} >= (((int32_t)-7)) && smc.{EXTRA} <= (((int32_t)7)));" in fuzz
    stub = tmp_path / "stub"
    stub.mkdir()
    (stub / "__fc_builtin.h").write_text("long long Frama_C_long_long_interval(long long lo, long long hi);\n")
    eva = _preprocessed(ROOT / "firmware_c/eva/pzc_eva.c", gen, tmp_path, [f"-I{stub}"])
    assert f"smc.{EXTRA} = in_range((((int32_t)-7)), (((int32_t)7)));" in eva
    for source, include in ((ROOT / "firmware_c/fuzz/pzc_fuzz.c", ()), (ROOT / "firmware_c/eva/pzc_eva.c", (f"-I{stub}",))):
        subprocess.run(["gcc", *STRICT, "-Wno-type-limits", f"-I{gen}", f"-I{ROOT / 'firmware_c'}", *include, "-c",
                        str(source), "-o", str(tmp_path / (source.stem + ".o"))], check=True)


DRIVER = """
#include <stddef.h>
#include <stdint.h>
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int main(void)
{
    static uint8_t input[1u + 16u * 4u];
    size_t i;
    for (i = 0u; i < sizeof input; ++i) {
        input[i] = (uint8_t)(37u * i + 11u);
    }
    input[0] = 0u; /* start at init */
    return LLVMFuzzerTestOneInput(input, sizeof input);
}
"""


def test_the_fuzz_harness_catches_a_fault_seeded_into_the_new_word(extended, tmp_path):
    """The harness, unchanged, aborts when the firmware leaves the new word outside its declared
    range (its reset seeded to 9, outside [-7, 7]), and runs clean on the firmware as rendered."""
    _, gen = extended
    driver = tmp_path / "driver.c"
    driver.write_text(DRIVER)
    seeded = tmp_path / "seeded"
    seeded.mkdir()
    for f in gen.iterdir():
        (seeded / f.name).write_text(f.read_text())
    source = (seeded / "pzc_controller.c").read_text()
    assert f"state->{EXTRA} = ((int32_t)3);" in source
    (seeded / "pzc_controller.c").write_text(source.replace(f"state->{EXTRA} = ((int32_t)3);", f"state->{EXTRA} = 9;"))
    results = {}
    for name, folder in (("rendered", gen), ("seeded", seeded)):
        exe = tmp_path / f"fuzz_{name}"
        subprocess.run(["gcc", "-std=c99", "-O1", f"-I{folder}", f"-I{ROOT / 'firmware_c'}", str(driver),
                        str(ROOT / "firmware_c/fuzz/pzc_fuzz.c"), str(folder / "pzc_controller.c"), "-o", str(exe)],
                       check=True)
        results[name] = subprocess.run([str(exe)], capture_output=True).returncode
    assert results["rendered"] == 0
    assert results["seeded"] != 0  # abort(): the check of the new word fired
