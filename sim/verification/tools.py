"""The external tools a command needs, checked before it starts, and one line when one is missing.

`require` asks firmware_c/tools/install-verify-tools.sh (--check: it installs nothing) whether the
tools are present, with the files they need besides their commands (newlib for arm-none-eabi-gcc,
libFuzzer's runtime for clang), so the check and the install command are the script's alone. A
missing tool stops the command at once, before any output is written, with the script's one line
(the tool, and the command that installs it) and status 1: no command ends with status 0 without
its outputs.
"""
from __future__ import annotations

import subprocess
from pathlib import Path

INSTALLER = Path(__file__).resolve().parents[2] / "firmware_c/tools/install-verify-tools.sh"


def missing(*tools: str) -> str | None:
    """The installer's line for the tools of `tools` that are not installed, or None.

    Parameters
    ----------
    *tools : str
        Tool names the installer knows (arm-none-eabi-gcc, valgrind, clang, ...).

    Returns
    -------
    str or None
        "missing: TOOL (not installed); install with: COMMAND (apt-get install PACKAGES)", or
        None when every tool is there.
    """
    done = subprocess.run(["bash", str(INSTALLER), "--check", *tools], capture_output=True, text=True)
    if done.returncode == 0:
        return None
    lines = (done.stderr or done.stdout).strip().splitlines()
    return lines[-1] if lines else f"install-verify-tools.sh --check {' '.join(tools)} failed ({done.returncode})"


def require(prog: str, *tools: str) -> None:
    """Stop `prog` (status 1, one line on stderr) if any of `tools` is missing.

    Parameters
    ----------
    prog : str
        The command's name, which starts the line.
    *tools : str
        Tool names the installer knows.

    Raises
    ------
    SystemExit
        With the line "PROG: missing: TOOL ...; install with: COMMAND" (status 1).
    """
    line = missing(*tools)
    if line is not None:
        raise SystemExit(f"{prog}: {line}")
