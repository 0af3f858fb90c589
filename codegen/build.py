"""Compiling generated C: the one strict flag list and the one builder that uses it.

Generation and building are separate steps: `codegen.generate` writes sources and never runs a
compiler; `CBuild` compiles sources that exist. Every C build of the project goes through here:
the Makefile (`python -m codegen.build`), the FMU, target verification, the benchmarks and the
tests; the integration package's CMake and make files are rendered from `STRICT_FLAGS`.

    python -m codegen.build -o OUT.so [-I DIR]... SOURCE.c...   # a shared library: what make firmware runs
    python -m codegen.build --print-flags                       # the strict list
"""
from __future__ import annotations

import argparse
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from design.errors import PzcError, run_cli

# C99, and every warning that catches an implicit conversion, is an error.
STANDARD = "-std=c99"
WARNINGS = ("-pedantic", "-Wall", "-Wextra", "-Wconversion", "-Wsign-conversion")
STRICT_FLAGS = (STANDARD, *WARNINGS, "-Werror")
# Floating-point code is bit-true only without contraction to fused multiply-adds (the double and
# float flavours, docs/fixed-point.md); harmless for the integer step. Every library build adds it.
FP_FLAGS = ("-ffp-contract=off",)
RUNTIME_DIR = Path(__file__).resolve().parents[1] / "firmware_c"  # pzc_fixed.h


class BuildError(PzcError):
    """A compile that failed or warned: the command and the compiler's output."""


@dataclass(frozen=True)
class CBuild:
    """One compiler invocation, strict by default.

    Parameters
    ----------
    compiler : str
        The C compiler (gcc, clang, a cross gcc).
    flags : tuple of str
        Flags beyond the strict list: optimisation, target, sanitizers.
    include_dirs : tuple of path
        Searched after firmware_c/ (the runtime header).
    strict : bool
        Put STRICT_FLAGS first (off only for harnesses that are not ours to keep warning-free,
        such as libFuzzer's entry point).
    """

    compiler: str = "gcc"
    flags: tuple[str, ...] = ()
    include_dirs: tuple[str | Path, ...] = ()
    strict: bool = True
    link: tuple[str, ...] = ()

    def command(self, sources, output: str | Path, kind: str = "executable") -> list[str]:
        """The compiler's argument list; kind is "executable", "shared" or "object"."""
        if kind not in ("executable", "shared", "object"):
            raise BuildError(f"kind must be executable, shared or object, got {kind!r}")
        mode = {"executable": [], "shared": ["-fPIC", "-shared"], "object": ["-c"]}[kind]
        includes = [f"-I{d}" for d in (RUNTIME_DIR, *self.include_dirs)]
        return [self.compiler, *(STRICT_FLAGS if self.strict else ()), *self.flags, *mode, *includes,
                "-o", str(output), *map(str, sources), *(self.link if kind != "object" else ())]

    def build(self, sources, output: str | Path, kind: str = "executable") -> Path:
        """Compile; any warning is an error, and so is a compiler not on PATH. Returns the output path."""
        cmd = self.command(sources, output, kind)
        try:
            done = subprocess.run(cmd, capture_output=True, text=True)
        except FileNotFoundError:
            raise BuildError(f"{self.compiler} is not installed (not on PATH)") from None
        if done.returncode != 0 or done.stderr.strip():
            raise BuildError(f"{' '.join(cmd)} {'failed' if done.returncode else 'warned'}:\n{done.stderr}")
        return Path(output)


def main(argv=None, prog: str = "python -m codegen.build") -> int:
    """Run `python -m codegen.build` (module docstring); `prog` names it in usage and error lines.

    Returns 0, or 2 after a user error (`<prog>: error: ...`, a compiler's diagnostics included).
    """
    parser = argparse.ArgumentParser(prog=prog, description="compile generated C into a shared library, strictly")
    parser.add_argument("sources", nargs="*", help="C sources")
    parser.add_argument("-o", "--out", metavar="OUT", help="shared library to write")
    parser.add_argument("-I", dest="include", action="append", default=[], help="include folder (repeatable)")
    parser.add_argument("--cc", default="gcc", help="compiler (default gcc)")
    parser.add_argument("-O", dest="opt", default="2", help="optimisation level (default 2)")
    parser.add_argument("--print-flags", action="store_true", help="print the strict flag list and stop")
    args = parser.parse_args(argv)
    if args.print_flags:
        print(" ".join(STRICT_FLAGS))
        return 0
    if not (args.out and args.sources):
        parser.error("give -o OUT and the sources")
    return run_cli(prog, lambda: _build(args))


def _build(args) -> None:
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    print(CBuild(args.cc, (f"-O{args.opt}", *FP_FLAGS), tuple(args.include)).build(args.sources, args.out, "shared"))


if __name__ == "__main__":
    sys.exit(main())
