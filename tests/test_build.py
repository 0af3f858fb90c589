"""One C builder: the strict flag list is written once (codegen/build.py), every build uses it,
and a warning fails the build."""
import re

import pytest

from codegen.build import STRICT_FLAGS, WARNINGS, BuildError, CBuild
from codegen.package import render_package
from tests.conftest import GENERATED, ROOT


def test_the_strict_flag_list_is_written_once():
    """No Python file, template or Makefile spells the list out again."""
    pattern = re.compile(r"-Wsign-conversion|-Wconversion")
    files = [*ROOT.glob("design/**/*.py"), *ROOT.glob("codegen/**/*.py"), *ROOT.glob("sim/**/*.py"),
             *ROOT.glob("tests/*.py"), *ROOT.glob("codegen/templates/*.j2"), ROOT / "Makefile", ROOT / ".ci/run"]
    spelled = [str(p.relative_to(ROOT)) for p in files if p != ROOT / "tests/test_build.py" and pattern.search(p.read_text())]
    assert spelled == ["codegen/build.py"]


def test_the_package_build_files_carry_the_same_list(default_design):
    files = render_package(default_design)
    assert " ".join(WARNINGS) in files["CMakeLists.txt"]
    assert f"PZC_WARNINGS := {' '.join(WARNINGS)}" in files["pzc_firmware.mk"]


def test_the_builder_puts_the_strict_flags_first_and_fails_on_a_warning(tmp_path):
    cmd = CBuild("gcc", ("-O2",), (GENERATED,)).command([GENERATED / "pzc_controller.c"], tmp_path / "a.o", "object")
    assert cmd[1:1 + len(STRICT_FLAGS)] == list(STRICT_FLAGS) and "-O2" in cmd and "-c" in cmd
    CBuild().build([GENERATED / "pzc_controller.c"], tmp_path / "a.o", "object")
    warns = tmp_path / "warns.c"
    warns.write_text("#include <stdint.h>\nint16_t narrow(int32_t x) { return x; }\n")  # -Wconversion
    with pytest.raises(BuildError, match="Wconversion"):
        CBuild().build([warns], tmp_path / "w.o", "object")
    CBuild(strict=False).build([warns], tmp_path / "w.o", "object")  # the same file builds without the list
