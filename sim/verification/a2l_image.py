"""The reference Cortex-M4 image of the A2L file, and the checked A2L that `make package` ships.

    python -m sim.verification.a2l_image design.json -o build/firmware [--workdir DIR]

`build_image` renders the fixed-point sources of a design, and compiles and links them with
firmware_c/targets/cortex-m4/pzc_a2l_image.c (a state `pzc_stage`, the last code
`pzc_dac_code`, the design id `pzc_epk`, a main that steps the controller) for qemu's mps2-an386 (verify's M4_CC,
M4_FLAGS and M4_LINK, plus -g), through codegen.build's strict builder. `package_a2l` writes
`pzc_controller.a2l` from that image (codegen.a2l) after the independent checker
(a2l_check) finds nothing in it; without arm-none-eabi-gcc (and newlib) the command stops with
one line naming the install command, status 1, and writes none.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from codegen.a2l import design_id, read_addresses, render_a2l
from codegen.build import CBuild
from codegen.generate import render, write_files
from design.errors import CodegenError, run_cli
from design.pipeline import read_design
from design.typed import Design
from sim.verification.a2l_check import check
from sim.verification.tools import require
from sim.verification.verify import M4_CC, M4_DIR, M4_FLAGS, M4_LINK

IMAGE_SOURCE = M4_DIR / "pzc_a2l_image.c"
A2L_NAME = "pzc_controller.a2l"


def build_image(design: Design, workdir: str | Path, compiler: str = M4_CC) -> Path:
    """Compile and link the reference image of a design, with debug information.

    Parameters
    ----------
    design : Design
        The typed design.
    workdir : str or Path
        Where the sources (`src/`) and the ELF go.
    compiler : str
        The Cortex-M4 cross compiler.

    Returns
    -------
    Path
        The ELF, `workdir/pzc_a2l_image.elf`.
    """
    workdir = Path(workdir)
    src = workdir / "src"
    write_files(render(design, "fixed"), src)
    build = CBuild(compiler, (*M4_FLAGS, "-g", f'-DPZC_A2L_EPK="{design_id(design)}"'), (src,), link=tuple(M4_LINK))
    return build.build([IMAGE_SOURCE, M4_DIR / "pzc_startup_m4.c", src / "pzc_controller.c"], workdir / "pzc_a2l_image.elf")


def package_a2l(design: Design, out_dir: str | Path, workdir: str | Path) -> tuple[Path, int, int]:
    """Build the image, render its A2L, check it, write `out_dir/pzc_controller.a2l`.

    Parameters
    ----------
    design : Design
        The typed design.
    out_dir : str or Path
        The package folder.
    workdir : str or Path
        For the image's build.

    Returns
    -------
    tuple
        (the A2L's path, CHARACTERISTICs, MEASUREMENTs).

    Raises
    ------
    CodegenError
        The checker found something (each finding listed); nothing is written.
    """
    elf = build_image(design, workdir)
    text = render_a2l(design, read_addresses(elf))
    findings = check(text, elf, design.to_dict())  # the independent checker reads design.json's content
    if findings:
        raise CodegenError(f"the A2L of {elf} fails its check:\n" + "\n".join(map(str, findings)))
    out = Path(out_dir) / A2L_NAME
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return out, text.count("/begin CHARACTERISTIC"), text.count("/begin MEASUREMENT")


def main(argv=None, prog: str = "python -m sim.verification.a2l_image") -> int:
    """The command line (module docstring).

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default: sys.argv[1:]).
    prog : str
        The program's name in usage and error lines (`<prog>: error: ...`, design.errors.run_cli).

    Returns
    -------
    int
        0 when written, 2 on an error (status 1, one line, without the cross compiler).
    """
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n")[0])
    parser.add_argument("design", help="design JSON")
    parser.add_argument("-o", "--out", required=True, help="folder to write pzc_controller.a2l into (the package)")
    parser.add_argument("--workdir", help="build folder for the image (default: a temporary one)")
    args = parser.parse_args(argv)
    require(parser.prog, M4_CC)  # with newlib (the image links rdimon.specs); else one line and status 1
    return run_cli(prog, lambda: _package(args))


def _package(args) -> None:
    design = read_design(args.design)
    with tempfile.TemporaryDirectory() as tmp:
        path, n_char, n_meas = package_a2l(design, args.out, args.workdir or tmp)
    print(f"{path} ({n_char} CHARACTERISTICs, {n_meas} MEASUREMENTs; checked against the image's DWARF: no findings)")


if __name__ == "__main__":
    sys.exit(main())
