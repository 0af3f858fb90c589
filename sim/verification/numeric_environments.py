"""The same firmware under two numeric environments of one machine (issue 23).

The design must not depend on the CPU it runs on. One machine can play two: OpenBLAS takes its
kernel from OPENBLAS_CORETYPE (Haswell's uses FMA, SandyBridge's does not, and they sum in
other orders), glibc drops its FMA and AVX2 variants of exp, log, sin... under
GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA (glibc 2.33 and later spell the names without the
old `_Usable` suffix, which this glibc ignores), and numpy drops its AVX2 loops under
NPY_DISABLE_CPU_FEATURES=X86_V3. This module designs the default stage and generates its
firmware in each environment, in subprocesses, and compares design.json and every generated
file byte for byte, with each other and with the committed `firmware_c/generated/`.

    python -m sim.verification.numeric_environments --out build/numeric_environments

exits 1 and names the first differing file and line when they differ.
"""
from __future__ import annotations

import argparse
import difflib
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from design.errors import run_cli

ROOT = Path(__file__).resolve().parents[2]
COMMITTED = ROOT / "firmware_c" / "generated"
ENVIRONMENTS = {
    "haswell": {"OPENBLAS_CORETYPE": "Haswell"},
    "sandybridge-nofma": {"OPENBLAS_CORETYPE": "SandyBridge", "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA",
                          "NPY_DISABLE_CPU_FEATURES": "X86_V3"},
}


def environment(overrides: dict[str, str]) -> dict[str, str]:
    """This process's environment with `overrides`, one BLAS thread (so its order is fixed too).

    Every variable that either environment sets is dropped first, so that neither inherits the
    other's from the caller."""
    chosen = {key for env in ENVIRONMENTS.values() for key in env}
    env = {key: val for key, val in os.environ.items() if key not in chosen}
    return {**env, "OPENBLAS_NUM_THREADS": "1", **overrides}


def generate(name: str, out: Path, spec: str = "default") -> Path:
    """Design `spec` and generate its firmware under ENVIRONMENTS[name] into out/name.

    Returns
    -------
    Path
        The folder, holding design.json and firmware/.
    """
    folder = out / name
    env = environment(ENVIRONMENTS[name])
    for args in (["-m", "sim", "design", spec, "--allow-uncertified", "-o", str(folder / "design.json")],
                 ["-m", "codegen", str(folder / "design.json"), "-o", str(folder / "firmware")]):
        done = subprocess.run([sys.executable, *args], cwd=ROOT, env=env, capture_output=True, text=True)
        if done.returncode:
            raise RuntimeError(f"{name}: python {' '.join(args)} failed:\n{done.stdout}{done.stderr}")
    return folder


def first_difference(a: Path, b: Path) -> str | None:
    """None if the files are equal, else 'file: line N: -a +b' for the first differing line."""
    if a.read_bytes() == b.read_bytes():
        return None
    lines_a, lines_b = a.read_text().splitlines(), b.read_text().splitlines()
    for tag, i, _, j, _ in difflib.SequenceMatcher(None, lines_a, lines_b, autojunk=False).get_opcodes():
        if tag != "equal":
            left = lines_a[i] if i < len(lines_a) else "<end of file>"
            right = lines_b[j] if j < len(lines_b) else "<end of file>"
            return f"{a.name}: line {i + 1}: {left.strip()!r} against {right.strip()!r}"
    return f"{a.name}: differs"


def compare_folders(a: Path, b: Path) -> list[str]:
    """First differences of every file in either folder (by name), missing files included."""
    names = sorted({p.name for p in a.iterdir()} | {p.name for p in b.iterdir()})
    found = []
    for name in names:
        if not (a / name).exists() or not (b / name).exists():
            found.append(f"{name}: only in {a if (a / name).exists() else b}")
        elif (diff := first_difference(a / name, b / name)):
            found.append(diff)
    return found


def check(out: Path) -> list[str]:
    """Generate in both environments (in parallel) and list every difference found.

    Returns
    -------
    list of str
        Empty when design.json and the firmware are the same in both and equal the committed files.
    """
    out.mkdir(parents=True, exist_ok=True)
    with ThreadPoolExecutor(len(ENVIRONMENTS)) as pool:
        folders = list(pool.map(lambda name: generate(name, out), ENVIRONMENTS))
    first, second = folders
    found = [f"{first.name} vs {second.name}: {d}" for d in
             ([d for d in [first_difference(first / "design.json", second / "design.json")] if d]
              + compare_folders(first / "firmware", second / "firmware"))]
    found += [f"{f.name} vs committed: {d}" for f in folders for d in compare_folders(f / "firmware", COMMITTED)]
    return found


def main(argv=None, prog: str = "python -m sim.verification.numeric_environments") -> int:
    """The command line (module docstring); `prog` names it in usage and error lines. Returns 1 on a difference."""
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n")[0])
    parser.add_argument("-o", "--out", type=Path, default=ROOT / "build" / "numeric_environments",
                        help="folder for each environment's design.json and firmware")
    args = parser.parse_args(argv)
    return run_cli(prog, lambda: _report(check(args.out)))


def _report(found: list[str]) -> int:
    for line in found:
        print(line)
    print(f"numeric environments: {', '.join(ENVIRONMENTS)}: "
          + ("the same design and firmware, equal to the committed files" if not found else f"{len(found)} differences"))
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
