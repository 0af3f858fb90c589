import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
MEASURED_RECORD = SHARED / "data" / "piezo_loop_10Hz_10kHz.csv"


@pytest.fixture
def python():
    return sys.executable


STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Wconversion", "-Wsign-conversion", "-Werror"]
GENERATED = ROOT / "firmware_c" / "generated"


@pytest.fixture(scope="session")
def default_design():
    """The design of the built-in default spec, as `make firmware` builds it."""
    from design.pipeline import build_design, identify_plant_record
    from design.spec import load_spec

    spec = load_spec("default")
    return build_design(spec, identify_plant_record(spec))


def compile_library(sources, out, compiler="gcc", extra=()):
    """Compile C sources into a shared library with the strict flags; returns the path."""
    import subprocess

    cmd = [compiler, *STRICT, "-O2", "-fPIC", "-shared", f"-I{ROOT / 'firmware_c'}",
           *(f"-I{Path(s).parent}" for s in sources), *extra, "-o", str(out), *map(str, sources)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0 and not done.stderr, done.stderr
    return out


@pytest.fixture(scope="session")
def firmware(tmp_path_factory):
    """The committed generated firmware, compiled into a temporary shared library."""
    from sim.firmware import Firmware

    out = tmp_path_factory.mktemp("fw") / "libpzc.so"
    compile_library([GENERATED / "pzc_controller.c", GENERATED / "pzc_controller_f64.c"], out)
    return Firmware(out)
