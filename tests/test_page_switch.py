"""Page switching at a step boundary (issue 29, step 3): `pzc_smc_select` / `pzc_pid_select`.

A calibration tool writes the inactive page word by word between steps, then switches. Every
step of the compiled fixed-point firmware must then be exactly the old design's step or the new
design's, as the bit-true model computes each from the same state: never a mix. The seeded
fault, the tool writing the active page word by word, gives steps that are neither, so the check
is not vacuous. A select between the SMC's output and update leaves that sample on the block its
output took.
"""
import ctypes
import re

import pytest

from codegen.build import CBuild
from codegen.generate import parameters, render, write_files
from design.typed import Design
from sim.verification.bittrue import BitTruePid, BitTrueSmc
from sim.verification.proof_limits import locate
from sim.verification.vectors import random_extreme_records
from tests.test_a2l import stimulus

NAMES = {"smc": ["x", "v", "d", "fe", "u_prev", "S", "u", "xp", "vp", "dp"],
         "pid": ["pid_e_prev", "pid_D", "pid_I", "pid_u"]}
MODELS = {"smc": BitTrueSmc, "pid": BitTruePid}


@pytest.fixture(scope="module")
def lib(default_design, tmp_path_factory):
    out = tmp_path_factory.mktemp("pages")
    write_files(render(default_design, "fixed"), out / "src")
    lib = ctypes.CDLL(str(CBuild("gcc", ("-O2",), (out / "src",)).build([out / "src" / "pzc_controller.c"],
                                                                       out / "libpzc.so", "shared")))
    for law in ("smc", "pid"):
        getattr(lib, f"pzc_{law}_state_bytes").restype = ctypes.c_uint32
        getattr(lib, f"pzc_{law}_export_words").restype = ctypes.c_uint32
        getattr(lib, f"pzc_{law}_step").restype = ctypes.c_uint16
        getattr(lib, f"pzc_{law}_step").argtypes = [ctypes.c_void_p, ctypes.c_uint16, ctypes.c_uint16,
                                                   *(ctypes.c_int32,) * 3]
    lib.pzc_smc_output.restype = ctypes.c_uint16
    lib.pzc_smc_output.argtypes = lib.pzc_smc_step.argtypes
    return lib


def new_design(design: Design, law: str) -> tuple[Design, list[int]]:
    """Another calibration of the same structure: every dot's residual R in the law's block (and
    its compensator's) an eighth smaller, everything else kept. Returns (design, block words)."""
    changed = design.to_dict()
    words = []
    for p in parameters(design)["compensator"] + parameters(design)[law]:
        value = int(p.value)
        if re.search(r"_r\d+$", p.name) and not p.name.startswith("play_r"):
            value -= value // 8
            locate(changed["fixed_point"], p.name)[1](value)
        words.append(value)
    return Design.from_dict(changed), words


class Firmware:
    """One law's state in the library, run step by step, its words read after each step."""

    def __init__(self, lib, law: str, page):
        self.lib, self.law = lib, law
        self.state = ctypes.create_string_buffer(getattr(lib, f"pzc_{law}_state_bytes")())
        getattr(lib, f"pzc_{law}_init_with")(self.state, ctypes.byref(page))
        self.buffer = (ctypes.c_int32 * 64)()

    def words(self) -> list[int]:
        n = getattr(self.lib, f"pzc_{self.law}_export_words")(self.state, self.buffer, 64)
        return list(self.buffer[:n])

    def select(self, page) -> None:
        getattr(self.lib, f"pzc_{self.law}_select")(self.state, ctypes.byref(page))

    def step(self, row) -> tuple:
        code = getattr(self.lib, f"pzc_{self.law}_step")(self.state, *row)
        return (code, *self.words())


def model_step(design: Design, law: str, words: list[int], row) -> tuple:
    """The bit-true step of `design` from the state `words` (export order)."""
    model = MODELS[law](design.fixed_point)
    model.first = words[0]
    for name, value in zip(NAMES[law], words[1:]):
        setattr(model, name, value)
    model.z = list(words[1 + len(NAMES[law]):])
    code = model.step(*row)
    return (code, *model.words())


def classify(design, changed, law, fw, row) -> str:
    """Step the firmware and say whose step it was: "old", "new", "both" (they agree) or "neither"."""
    before = fw.words()
    got = fw.step(row)
    old, new = model_step(design, law, before, row), model_step(changed, law, before, row)
    return "both" if got == old == new else "old" if got == old else "new" if got == new else "neither"


def rows_for(design: Design, law: str, n: int):
    if law == "smc":
        return stimulus(design, n)
    return [tuple(int(v) for v in r) for r in random_extreme_records(design, n, seed=4)]


@pytest.mark.parametrize("law", ["smc", "pid"])
def test_a_page_written_word_by_word_then_selected_gives_old_or_new_steps_never_a_mix(lib, default_design, law):
    changed, new_words = new_design(default_design, law)
    block_t = ctypes.c_int32 * len(new_words)
    reference = block_t.in_dll(lib, f"pzc_{law}_params")
    active, inactive = block_t.from_buffer_copy(reference), block_t.from_buffer_copy(reference)
    assert list(active) != new_words
    fw = Firmware(lib, law, active)
    rows = rows_for(default_design, law, 60 + len(new_words) + 60)
    seen = []
    for k, row in enumerate(rows):
        if 60 <= k < 60 + len(new_words):
            inactive[k - 60] = new_words[k - 60]  # the tool, one word between two steps
        if k == 60 + len(new_words):
            fw.select(inactive)
        seen.append(classify(default_design, changed, law, fw, row))
    switch = 60 + len(new_words)
    assert "neither" not in seen
    assert all(s in ("old", "both") for s in seen[:switch]) and all(s in ("new", "both") for s in seen[switch:])
    assert seen.count("old") > 20 and seen.count("new") > 20  # the two designs differ on these steps


@pytest.mark.parametrize("law", ["smc", "pid"])
def test_writing_the_active_page_word_by_word_tears_steps(lib, default_design, law):
    """The seeded fault: the tool writes the page the step reads. Steps then read a block that
    is neither design's, and the check finds them."""
    changed, new_words = new_design(default_design, law)
    block_t = ctypes.c_int32 * len(new_words)
    active = block_t.from_buffer_copy(block_t.in_dll(lib, f"pzc_{law}_params"))
    fw = Firmware(lib, law, active)
    seen = []
    for k, row in enumerate(rows_for(default_design, law, 20 + len(new_words))):
        if 20 <= k:
            active[k - 20] = new_words[k - 20]
        seen.append(classify(default_design, changed, law, fw, row))
    assert seen.count("neither") > 5


def test_a_select_between_output_and_update_waits_for_the_next_output(lib, default_design):
    changed, new_words = new_design(default_design, "smc")
    block_t = ctypes.c_int32 * len(new_words)
    old_page = block_t.from_buffer_copy(block_t.in_dll(lib, "pzc_smc_params"))
    new_page = block_t(*new_words)
    fw = Firmware(lib, "smc", old_page)
    rows = stimulus(default_design, 40)
    for row in rows[:20]:
        fw.step(row)
    before = fw.words()
    code = lib.pzc_smc_output(fw.state, *rows[20])
    fw.select(new_page)  # e.g. from another context, while this sample's update is pending
    lib.pzc_smc_update(fw.state)
    assert (code, *fw.words()) == model_step(default_design, "smc", before, rows[20])
    assert classify(default_design, changed, "smc", fw, rows[21]) == "new"
