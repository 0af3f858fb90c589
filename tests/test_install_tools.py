"""firmware_c/tools/install-verify-tools.sh on a machine that lacks a tool, without touching this one.

Each test runs the script with a PATH of symlinks to every command of this PATH except the ones it
hides, and PZC_SYSROOT pointing at a temporary folder for the library files it looks for (newlib's
rdimon.specs, libFuzzer's runtime): so the tool is missing whether or not it is installed here.
Where the script would install, a stand-in apt-get on that PATH records its arguments and
"installs" a stub of the command; nothing reaches Debian's packages or the system. Offline, < 10 s.
"""
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT

INSTALLER = ROOT / "firmware_c/tools/install-verify-tools.sh"
RDIMON = "usr/lib/arm-none-eabi/newlib/rdimon.specs"
AS_ROOT = pytest.mark.skipif(os.geteuid() != 0, reason="the script installs as root only")
INSTALL_LINE = ("install with: bash firmware_c/tools/install-verify-tools.sh arm-none-eabi-gcc "
                "(apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)")


def machine(tmp_path: Path, hide=("arm-none-eabi-gcc", "apt-get"), apt_get: str | None = None) -> dict:
    """The environment of a machine without `hide`: a bin/ of symlinks, an empty sysroot.

    apt_get, if given, is the body of a stand-in apt-get script put on that PATH.
    """
    bin_dir, sysroot = tmp_path / "bin", tmp_path / "sysroot"
    bin_dir.mkdir()
    sysroot.mkdir()
    for folder in os.environ["PATH"].split(os.pathsep):
        if not os.path.isdir(folder):
            continue
        for name in os.listdir(folder):
            link = bin_dir / name
            if name not in hide and not link.exists() and os.access(os.path.join(folder, name), os.X_OK):
                link.symlink_to(os.path.join(folder, name))
    if apt_get is not None:
        (bin_dir / "apt-get").write_text("#!/bin/bash\n" + apt_get)
        (bin_dir / "apt-get").chmod(0o755)
    return {"PATH": str(bin_dir), "PZC_SYSROOT": str(sysroot), "HOME": str(tmp_path)}


def run(env: dict, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(INSTALLER), *args], env=env, cwd=ROOT, capture_output=True, text=True, timeout=30)


def test_check_names_the_missing_tool_and_its_install_command(tmp_path):
    env = machine(tmp_path, hide=("arm-none-eabi-gcc", "apt-get", "cppcheck"))
    (Path(env["PATH"]) / "cppcheck").symlink_to("/bin/true")  # there: only the compiler is named
    done = run(env, "--check", "arm-none-eabi-gcc", "cppcheck")
    assert done.returncode == 1
    assert done.stderr.splitlines() == [f"missing: arm-none-eabi-gcc (not installed); {INSTALL_LINE}"]
    assert done.stdout == ""


def test_the_compiler_without_newlib_is_missing(tmp_path):
    env = machine(tmp_path, hide=("apt-get",))
    if not any((Path(p) / "arm-none-eabi-gcc").exists() for p in os.environ["PATH"].split(os.pathsep)):
        (Path(env["PATH"]) / "arm-none-eabi-gcc").symlink_to("/bin/true")
    assert run(env, "--check", "arm-none-eabi-gcc").returncode == 1  # the command alone is not enough
    (Path(env["PZC_SYSROOT"]) / RDIMON).parent.mkdir(parents=True)
    (Path(env["PZC_SYSROOT"]) / RDIMON).touch()
    done = run(env, "--check", "arm-none-eabi-gcc")
    assert (done.returncode, done.stdout, done.stderr) == (0, "", "")


@AS_ROOT
def test_installs_only_what_is_missing(tmp_path):
    """A stand-in apt-get: records its calls, and on install puts the compiler and newlib in place."""
    log = tmp_path / "apt.log"
    env = machine(tmp_path, apt_get=f"""echo "$*" >> {log}
if [ "$1" = install ]; then
  printf '#!/bin/sh\\n' > "$(dirname "$0")/arm-none-eabi-gcc"; chmod +x "$(dirname "$0")/arm-none-eabi-gcc"
  mkdir -p "$PZC_SYSROOT/{Path(RDIMON).parent}"; touch "$PZC_SYSROOT/{RDIMON}"
fi
""")
    done = run(env, "arm-none-eabi-gcc")
    assert done.returncode == 0, done.stderr
    assert log.read_text().splitlines() == ["update -qq", "install -y -qq gcc-arm-none-eabi libnewlib-arm-none-eabi"]
    assert "installing gcc-arm-none-eabi libnewlib-arm-none-eabi (for arm-none-eabi-gcc)" in done.stdout
    log.unlink()
    assert run(env, "arm-none-eabi-gcc").returncode == 0 and not log.exists()  # present now: apt-get not called


@AS_ROOT
@pytest.mark.parametrize("apt_get, why", [
    (None, "no apt-get here to install it"),
    ("exit 100\n", "apt-get update failed"),
    ('[ "$1" = update ]\n', "apt-get install failed"),
    ("exit 0\n", "still missing after apt-get install"),
])
def test_an_install_that_cannot_happen_stops_with_one_line(tmp_path, apt_get, why):
    done = run(machine(tmp_path, apt_get=apt_get), "arm-none-eabi-gcc")
    assert done.returncode == 1
    assert done.stderr.splitlines()[-1] == f"missing: arm-none-eabi-gcc ({why}); {INSTALL_LINE}"


def test_an_unknown_tool_is_refused(tmp_path):
    done = run(machine(tmp_path), "--check", "arm-none-eabi-gc")
    assert done.returncode == 2 and "unknown tool arm-none-eabi-gc" in done.stderr


def test_the_python_commands_stop_on_the_same_line(tmp_path):
    """sim.verification.tools.require: the installer's line behind the command's name, status 1."""
    code = "from sim.verification.tools import require; require('python -m sim.verification.bench', 'arm-none-eabi-gcc')"
    env = {**machine(tmp_path), "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=30)
    assert done.returncode == 1
    assert done.stderr.splitlines() == [f"python -m sim.verification.bench: missing: arm-none-eabi-gcc (not installed); {INSTALL_LINE}"]
