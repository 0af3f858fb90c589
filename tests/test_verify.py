"""Verification layers (issue 6, host part): each catches a deliberately broken firmware."""
import shutil

import pytest

from sim.verify import build_runner, expected_outputs, run_target
from sim.vectors import random_extreme_records, write_vectors
from tests.conftest import GENERATED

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
    gen = seeded(tmp_path, "pzc_term_u64(PZC_LAW_C0,", "pzc_term_u64(PZC_LAW_C0 + 1,")
    ok, _, why = run_target(build_runner("gcc", ["-O2"], gen, tmp_path / "r"), s, work)
    assert not ok and "differs from the bit-true model" in why


def test_an_out_of_bounds_write_fails_the_sanitizer(streams, tmp_path):
    s, work = streams
    gen = seeded(tmp_path, "    z[0] = max2(", "    z[PZC_N_PLAY] = z[0]; z[0] = max2(")
    ok, _, why = run_target(build_runner("gcc", SAN, gen, tmp_path / "s"), s, work, env={"PATH": "/usr/bin:/bin"})
    assert not ok and "AddressSanitizer" in why


def test_a_signed_overflow_fails_the_sanitizer(streams, tmp_path):
    s, work = streams
    gen = seeded(tmp_path, "    innov = sub(y, xp);", "    innov = sub(y, xp); innov = (y > 0) ? y + INT32_MAX : innov;")
    ok, _, why = run_target(build_runner("gcc", SAN, gen, tmp_path / "s"), s, work, env={"PATH": "/usr/bin:/bin"})
    assert not ok and "runtime error" in why


def test_eva_proves_the_committed_step_and_flags_a_seeded_overflow(tmp_path):
    from sim.verify import eva_alarms

    if shutil.which("frama-c") is None:
        pytest.skip("frama-c is not installed (make verify installs it)")
    assert eva_alarms(GENERATED, "x86_64") == 0
    gen = seeded(tmp_path, "    innov = sub(y, xp);", "    innov = sub(y, xp); innov = (y > 0) ? y + INT32_MAX : innov;")
    assert eva_alarms(gen, "x86_64") > 0
