"""The A2L file of the calibration blocks (issue 16): pya2l parses it, the independent checker
(sim/verification/a2l_check.py, DWARF and design.json) finds nothing in it and catches each
seeded fault, and a gain changed through the block at the A2L's offset changes the firmware's
output exactly as the bit-true model predicts for the new coefficient."""
import ctypes
import math
import re

import pytest

from codegen.a2l import ImageAddresses, design_id, main, read_addresses, render_a2l
from codegen.build import CBuild
from codegen.generate import parameters, render, split_coefficient, write_files
from codegen.package import context as package_context
from design.errors import CodegenError
from design.pipeline import write_design
from design.typed import Design
from sim.loop.firmware import to_q
from sim.verification.a2l_check import Finding, check, parse, read_image
from sim.verification.a2l_check import design_id as checker_design_id
from sim.verification.a2l_image import build_image, package_a2l
from sim.verification.bittrue import BitTrueSmc
from sim.verification.verify import M4_CC
from tests.conftest import needs_tools

pytestmark = needs_tools(M4_CC)
STEPS = 400


@pytest.fixture(scope="module")
def image(default_design, tmp_path_factory):
    """(design, ELF, A2L text) of the reference Cortex-M4 image."""
    elf = build_image(default_design, tmp_path_factory.mktemp("a2l_image"))
    return default_design, elf, render_a2l(default_design, read_addresses(elf))


def block(text: str, kind: str, name: str) -> str:
    """The /begin KIND NAME ... /end KIND block of the A2L text."""
    m = re.search(rf"/begin {kind} {re.escape(name)} .*?/end {kind}", text, re.S)
    assert m, f"no {kind} {name}"
    return m[0]


def seeded(text: str, kind: str, name: str, old: str, new: str) -> str:
    """The text with `old` replaced by `new` inside one object's block (exactly once)."""
    original = block(text, kind, name)
    assert original.count(old) == 1, (old, original)
    return text.replace(original, original.replace(old, new))


def found(findings: list[Finding]) -> list[tuple[str, str]]:
    return [(f.name, f.check) for f in findings]


def test_the_a2l_parses_and_the_checker_finds_nothing(image):
    design, elf, text = image
    module = parse(text)
    params = parameters(design)
    n_play = len(design.fixed_point.constants.play_r)
    assert text.startswith("ASAP2_VERSION 1 71\n")
    assert len(module.CHARACTERISTIC) == 2 * len(params["compensator"]) + len(params["smc"]) + len(params["pid"])
    assert len(module.MEASUREMENT) == 10 + n_play + 1
    assert module.MOD_PAR.EPK.Identifier.Value == design_id(design) and len(module.MOD_PAR.ADDR_EPK) == 1
    assert check(text, elf, design.to_dict()) == []


def test_an_epk_address_that_misses_the_id_is_caught(image):
    design, elf, text = image
    address = read_addresses(elf).epk_address
    bad = text.replace(f"ADDR_EPK 0x{address:08X}", f"ADDR_EPK 0x{address + 1:08X}")
    assert bad != text and found(check(bad, elf, design.to_dict())) == [("MOD_PAR", "epk")]


def test_the_design_id_is_the_packages(default_design):
    """The package's id, the A2L's, and the independent checker's of design.json's content."""
    independent = checker_design_id(default_design.to_dict())
    assert design_id(default_design) == package_context(default_design)["design_id"] == independent


def test_rendering_is_a_function_of_the_design_and_the_addresses(image):
    design, elf, text = image
    addresses = read_addresses(elf)
    assert render_a2l(design, addresses) == text
    moved = ImageAddresses(addresses.image, {k: (a + 0x100, s) for k, (a, s) in addresses.symbols.items()},
                           section_address=addresses.section_address + 0x100, section_size=addresses.section_size,
                           working_address=addresses.working_address + 0x100, working_size=addresses.working_size)
    shifted = render_a2l(design, moved)
    assert shifted != text
    # The same image's checker catches every object moved (all 0x100 off), one address finding
    # each, the segments once, and the page pointer's handle once.
    findings = check(shifted, elf, design.to_dict())
    assert {f.check for f in findings} == {"address", "segment", "pages"}
    assert len(findings) == len(parse(text).CHARACTERISTIC) + len(parse(text).MEASUREMENT) + 2


def characteristic_address(text: str, name: str) -> int:
    return int(re.search(r"VALUE 0x([0-9A-F]+)", block(text, "CHARACTERISTIC", name))[1], 16)


def test_an_address_off_by_4_is_caught(image):
    design, elf, text = image
    name = "pzc_smc_params.law_bias"
    address = characteristic_address(text, name)
    bad = seeded(text, "CHARACTERISTIC", name, f"VALUE 0x{address:08X}", f"VALUE 0x{address + 4:08X}")
    assert found(check(bad, elf, design.to_dict())) == [(name, "address")]


def test_a_limit_one_lsb_beyond_the_proofs_and_a_wrong_read_only_are_caught(image):
    """The A2L's limits are the proofs' (issue 29, step 1): an UPPER_LIMIT one LSB higher than
    the checker's own recomputation is a finding, and so is a READ_ONLY dropped or added."""
    design, elf, text = image
    name = "pzc_smc_params.law_k2"
    line = re.search(r"VALUE 0x\S+ RL_VALUE_SLONG 0 (\S+) (\S+) (\S+)\n", block(text, "CHARACTERISTIC", name))
    sign, digits = re.search(r"CM_F(m?)(\d+)", line[1]).groups()
    step = 2.0 ** (int(digits) if sign else -int(digits))  # one LSB: 2^-f, f = -digits for CM_Fm
    bad = seeded(text, "CHARACTERISTIC", name, f" {line[3]}\n", f" {float(line[3]) + step!r}\n")
    assert found(check(bad, elf, design.to_dict())) == [(name, "limits")]
    observer = "pzc_smc_params.obs_correct_x_r1"
    bad = seeded(text, "CHARACTERISTIC", observer, "      READ_ONLY\n", "")
    assert found(check(bad, elf, design.to_dict())) == [(observer, "read_only")]
    bad = seeded(text, "CHARACTERISTIC", name, "      SYMBOL_LINK", "      READ_ONLY\n      SYMBOL_LINK")
    assert found(check(bad, elf, design.to_dict())) == [(name, "read_only")]


def test_the_two_pages_are_described_and_a_wrong_page_pointer_is_caught(image):
    """The reference page (the section, flash) and the working page (pzc_working, RAM) are two
    MEMORY_SEGMENTs; the CALIBRATION_METHOD "InCircuit2" handle is the pointer the step reads its
    page through (pzc_stage.next) and the reference page. A handle 4 bytes off, or a working
    page of the wrong size, is a finding."""
    design, elf, text = image
    module = parse(text)
    assert [s.Name.Value for s in module.MOD_PAR.MEMORY_SEGMENT] == ["pzc_calibration", "pzc_working"]
    (method,) = module.MOD_PAR.CALIBRATION_METHOD
    (handle,) = method.CALIBRATION_HANDLE
    pointer, size, entry, start, length = (h.Value for h in handle.Handle)
    addresses = read_addresses(elf)
    assert (size, entry, start, length) == (4, 4, addresses.section_address, addresses.section_size)
    assert addresses.working_size == addresses.section_size
    bad = text.replace(f"0x{pointer:08X} 0x4 0x4", f"0x{pointer + 4:08X} 0x4 0x4")
    assert found(check(bad, elf, design.to_dict())) == [("MOD_PAR", "pages")]
    line = f"DATA RAM INTERN 0x{addresses.working_address:08X} 0x{addresses.working_size:X}"
    bad = text.replace(line, f"DATA RAM INTERN 0x{addresses.working_address:08X} 0x{addresses.working_size + 4:X}")
    assert found(check(bad, elf, design.to_dict())) == [("MOD_PAR", "segment")]


def test_a_wrong_q_factor_in_one_compu_method_is_caught(image):
    design, elf, text = image
    module = parse(text)
    users = {}
    for obj in (*module.CHARACTERISTIC, *module.MEASUREMENT):
        users.setdefault(obj.Conversion.Value, []).append(obj.Name.Value)
    method = next(c for c in module.COMPU_METHOD if c.ConversionType == "LINEAR" and len(users[c.Name.Value]) == 1)
    factor = re.search(r"COEFFS_LINEAR (\S+) 0", block(text, "COMPU_METHOD", method.Name.Value))[1]
    bad = seeded(text, "COMPU_METHOD", method.Name.Value, f"COEFFS_LINEAR {factor} 0",
                 f"COEFFS_LINEAR {float(factor) * 2!r} 0")
    assert found(check(bad, elf, design.to_dict())) == [(users[method.Name.Value][0], "conversion")]


def test_a_wrong_datatype_size_is_caught(image):
    design, elf, text = image
    name = "pzc_pid_params.comp.play_r1"
    layout = "    /begin RECORD_LAYOUT RL_VALUE_SWORD\n      FNC_VALUES 1 SWORD COLUMN_DIR DIRECT\n    /end RECORD_LAYOUT\n"
    bad = seeded(text, "CHARACTERISTIC", name, "RL_VALUE_SLONG", "RL_VALUE_SWORD")
    bad = bad.replace("    /begin RECORD_LAYOUT RL_VALUE_SLONG", layout + "    /begin RECORD_LAYOUT RL_VALUE_SLONG")
    assert found(check(bad, elf, design.to_dict())) == [(name, "datatype")]
    bad = seeded(text, "MEASUREMENT", "pzc_dac_code", "UWORD", "ULONG")
    assert found(check(bad, elf, design.to_dict())) == [("pzc_dac_code", "datatype")]


def test_a_measurement_at_a_wrong_offset_is_caught(image):
    design, elf, text = image
    name = "pzc_stage.v"
    original = block(text, "MEASUREMENT", name)
    address = int(re.search(r"ECU_ADDRESS 0x([0-9A-F]+)", original)[1], 16)
    offset = int(re.search(r'SYMBOL_LINK "pzc_stage" (\d+)', original)[1])
    bad = seeded(text, "MEASUREMENT", name, f"ECU_ADDRESS 0x{address:08X}", f"ECU_ADDRESS 0x{address + 4:08X}")
    bad = seeded(bad, "MEASUREMENT", name, f'SYMBOL_LINK "pzc_stage" {offset}', f'SYMBOL_LINK "pzc_stage" {offset + 4}')
    assert found(check(bad, elf, design.to_dict())) == [(name, "address"), (name, "symbol_link")]


def test_a_missing_object_and_another_designs_image_are_caught(image):
    design, elf, text = image
    name = "pzc_smc_params.u_max"
    assert found(check(text.replace(block(text, "CHARACTERISTIC", name), ""), elf, design.to_dict())) == [(name, "coverage")]
    other = design.to_dict()  # another design.json: the checker reads the file's content
    other["fixed_point"]["constants"]["u_max"] += 1
    assert ("MOD_PAR", "epk") in found(check(text, elf, other))
    assert {f.name for f in check(text, elf, other) if f.check == "value"} == {name}


def test_a_missing_symbol_names_the_symbol_and_the_elf(image, tmp_path, capsys):
    design, elf, _ = image
    with pytest.raises(CodegenError, match=rf"symbol pzc_other_stage is not defined in .*{elf.name}"):
        read_addresses(elf, state_symbol="pzc_other_stage")
    path = write_design(design, tmp_path / "design.json")
    assert main([str(path), "--elf", str(elf), "-o", str(tmp_path / "x.a2l"), "--code-symbol", "nope"]) == 2
    assert "symbol nope is not defined in" in capsys.readouterr().err and not (tmp_path / "x.a2l").exists()
    assert main([str(path), "--elf", str(tmp_path / "none.elf"), "-o", str(tmp_path / "x.a2l")]) == 2
    assert "no ELF file" in capsys.readouterr().err
    assert main([str(path), "--elf", str(elf), "-o", str(tmp_path / "x.a2l")]) == 0
    assert (tmp_path / "x.a2l").read_text() == image[2]


def test_package_a2l_writes_the_checked_file(default_design, tmp_path):
    path, n_char, n_meas = package_a2l(default_design, tmp_path / "pkg", tmp_path / "work")
    assert path.name == "pzc_controller.a2l" and n_char > 0 and n_meas > 0
    assert parse(path.read_text()).MOD_PAR.EPK.Identifier.Value == design_id(default_design)


def stimulus(design: Design, steps: int):
    """A few hundred samples of a stage that follows a sine reference (10 +- 5 um, 50 Hz) one
    sample late, out of contact: the law works in its linear range, not at a DAC limit."""
    fp, conv, ts = design.fixed_point, design.converters, design.sample_time_s
    f, lo, hi = fp.formats, fp.word_min, fp.word_max

    def code(value, adc):
        full = 2 ** adc.bits
        return min(max(math.floor((value - adc.min) / (adc.max - adc.min) * full + 0.5), 0), full - 1)

    w = 2 * math.pi * 50.0
    rows = []
    for k in range(steps):
        t = k * ts
        xd, vd, ad = 10e-6 + 5e-6 * math.sin(w * t), 5e-6 * w * math.cos(w * t), -5e-6 * w * w * math.sin(w * t)
        x = 10e-6 + 5e-6 * math.sin(w * (t - ts))
        rows.append((code(x, conv.position_adc), code(0.0, conv.force_adc), to_q(xd, f["position"], lo, hi),
                     to_q(vd, f["velocity"], lo, hi), to_q(ad, f["acceleration"], lo, hi)))
    return rows


def run_firmware(lib, params, rows) -> list[tuple]:
    state = ctypes.create_string_buffer(lib.pzc_smc_state_bytes())
    lib.pzc_smc_init_with(state, ctypes.byref(params))
    words = (ctypes.c_int32 * 64)()
    out = []
    for row in rows:
        code = lib.pzc_smc_step(state, *row)
        n = lib.pzc_smc_export_words(state, words, 64)
        out.append((code, *words[:n]))
    return out


def run_bittrue(design: Design, rows) -> list[tuple]:
    model = BitTrueSmc(design.fixed_point)
    return [(model.step(*row), *model.words()) for row in rows]


def test_a_gain_changed_through_the_block_changes_the_output_as_the_bit_true_model_predicts(image, tmp_path):
    design, elf, text = image
    src = tmp_path / "src"
    write_files(render(design, "fixed"), src)
    lib = ctypes.CDLL(str(CBuild("gcc", ("-O2",), (src,)).build([src / "pzc_controller.c"], tmp_path / "libpzc.so", "shared")))
    lib.pzc_smc_state_bytes.restype = ctypes.c_uint32
    lib.pzc_smc_step.restype = ctypes.c_uint16
    lib.pzc_smc_step.argtypes = [ctypes.c_void_p, ctypes.c_uint16, ctypes.c_uint16, ctypes.c_int32, ctypes.c_int32,
                                 ctypes.c_int32]
    lib.pzc_smc_export_words.restype = ctypes.c_uint32
    addresses = read_addresses(elf)
    base, size = addresses.symbols["pzc_smc_params"]
    block_t = ctypes.c_int32 * (size // 4)
    default = block_t.in_dll(lib, "pzc_smc_params")
    # The host's block is the image's, word for word (one layout on both targets).
    start, _, data = read_image(elf, ()).section
    assert bytes(default) == data[base - start:base - start + size]
    # The law's coefficient of the position error e: its residual R, at the A2L's offset.
    law = design.fixed_point.dots["law"]
    term = next(i for i, t in enumerate(law.terms) if t.signal == "e")
    whole, resid = split_coefficient(law.terms[term].coef)
    offset = characteristic_address(text, f"pzc_smc_params.law_r{term}") - base
    assert offset % 4 == 0 and default[offset // 4] == resid
    new_resid = resid + resid // 4 if abs(resid) < 2**30 else resid - resid // 4
    tuned = block_t.from_buffer_copy(default)
    tuned[offset // 4] = new_resid
    changed = design.to_dict()  # the design with the tuned word, as a file would hold it
    changed["fixed_point"]["dots"]["law"]["terms"][term]["coef"] = whole * 2**32 + new_resid
    changed = Design.from_dict(changed)
    rows = stimulus(design, STEPS)
    assert run_firmware(lib, default, rows) == run_bittrue(design, rows)
    got = run_firmware(lib, tuned, rows)
    assert got == run_bittrue(changed, rows)
    assert [r[0] for r in got] != [r[0] for r in run_bittrue(design, rows)]  # the DAC codes moved
