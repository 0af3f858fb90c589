"""Shared fixtures, and the rule for checks that cannot run here.

A check that needs a tool the machine lacks (a cross compiler, frama-c, cppcheck, simavr, clang's
fuzzer, cmake) or the measured record that lives outside the repository calls `missing_tool` or
`missing_data`: a plain run skips it, and the session ends with one line naming what did not run
and how to install it. Under CI=true the same skip fails the test, so CI never passes on checks
that silently did not run.
"""
import os
import shutil
import sys
from pathlib import Path

import pytest

from codegen.build import FP_FLAGS, STRICT_FLAGS, CBuild

ROOT = Path(__file__).resolve().parents[1]
# The project's own measured record (MIT, see data/records/piezo_minor_loops_200Hz.LICENSE).
MINOR_LOOPS_RECORD = ROOT / "data" / "records" / "piezo_minor_loops_200Hz.csv"
# A second measured record without a licence: never copied into the repository; found in the
# `shared/data/` folder beside the checkout when there is one.
EXTERNAL_RECORD = ROOT.parent / "shared" / "data" / "piezo_loop_10Hz_10kHz.csv"
STRICT = list(STRICT_FLAGS)  # codegen.build's list, for tests that call a compiler with flags of their own
GENERATED = ROOT / "firmware_c" / "generated"

MISSING_TOOL = "missing tool: "
MISSING_DATA = "missing data: "
INSTALL_TOOLS = "bash firmware_c/tools/install-verify-tools.sh (make verify runs it)"


def in_ci() -> bool:
    return os.environ.get("CI", "").lower() == "true"


def missing_tool(what: str, detail: str = "") -> None:
    """Skip (fail under CI=true) the calling test: `what` is not installed here."""
    pytest.skip(f"{MISSING_TOOL}{what}" + (f" ({detail})" if detail else ""))


def missing_data(path: Path) -> None:
    pytest.skip(f"{MISSING_DATA}{path.name} (looked for it beside the checkout, in ../shared/data/)")


def require_tools(*tools: str) -> None:
    absent = [t for t in tools if shutil.which(t) is None]
    if absent:
        missing_tool(", ".join(absent))


def needs_tools(*tools: str):
    """A mark for tests that need commands on PATH; resolved at run time through `missing_tool`."""
    return pytest.mark.needs_tools(*tools)


def pytest_configure(config):
    config.addinivalue_line("markers", "needs_tools(*commands): the test needs these commands on PATH")


def pytest_runtest_setup(item):
    for mark in item.iter_markers("needs_tools"):
        require_tools(*mark.args)


def _skip_reason(report) -> str:
    longrepr = report.longrepr
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        return str(longrepr[2]).removeprefix("Skipped: ")
    return str(longrepr)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if report.skipped and in_ci():
        reason = _skip_reason(report)
        if reason.startswith((MISSING_TOOL, MISSING_DATA)):
            report.outcome = "failed"
            report.longrepr = f"CI=true: this check must run, but {reason}"


def pytest_terminal_summary(terminalreporter):
    reasons = sorted({_skip_reason(r) for r in terminalreporter.stats.get("skipped", [])
                      if _skip_reason(r).startswith((MISSING_TOOL, MISSING_DATA))})
    if reasons:
        tools = sorted({r.removeprefix(MISSING_TOOL) for r in reasons if r.startswith(MISSING_TOOL)})
        data = sorted({r.removeprefix(MISSING_DATA) for r in reasons if r.startswith(MISSING_DATA)})
        parts = ([f"tools: {'; '.join(tools)} - install with {INSTALL_TOOLS}"] if tools else []) + \
                ([f"data: {'; '.join(data)}"] if data else [])
        terminalreporter.write_line("checks not run for want of " + " | ".join(parts))


@pytest.fixture(scope="session")
def external_record():
    """The measured 10 kHz record beside the checkout (not in the repository: it has no licence)."""
    if not EXTERNAL_RECORD.is_file():
        missing_data(EXTERNAL_RECORD)
    return EXTERNAL_RECORD


@pytest.fixture
def python():
    return sys.executable


# Design fixtures: session-scoped, so each xdist worker builds them once for all modules.
@pytest.fixture(scope="session")
def default_spec():
    from design.spec import load_spec

    return load_spec("default")


@pytest.fixture(scope="session")
def plant_model(default_spec):
    """The PI model identified from the default plant's own identification record."""
    from sim.plant.identification import identify_plant_record

    return identify_plant_record(default_spec)


@pytest.fixture(scope="session")
def default_design(default_spec, plant_model):
    """The design of the built-in default spec, as `make firmware` builds it (certified, and
    built although it is not: --allow-uncertified)."""
    from sim.loop.plant_design import design_from_spec

    return design_from_spec(default_spec, plant_model, certify=True, allow_uncertified=True)


def compile_library(sources, out, compiler="gcc", extra=()):
    """Compile C sources into a shared library with the strict flags; returns the path."""
    includes = tuple(dict.fromkeys(Path(s).parent for s in sources))
    return CBuild(compiler, ("-O2", *extra), includes).build(sources, out, "shared")


@pytest.fixture(scope="session")
def firmware(tmp_path_factory):
    """The committed generated firmware, compiled into a temporary shared library."""
    from sim.loop.firmware import Firmware

    out = tmp_path_factory.mktemp("fw") / "libpzc.so"
    compile_library([GENERATED / "pzc_controller.c", GENERATED / "pzc_controller_f64.c", GENERATED / "pzc_controller_f32.c"], out,
                    extra=FP_FLAGS)
    return Firmware(out)
