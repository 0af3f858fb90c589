"""design.json -> integration package for DSP and dSPACE builds (`python -m codegen D --package DIR`).

The package is one flat folder (DSP IDEs and Simulink's custom-code settings take one include
directory):

    pzc_controller.{c,h}, pzc_params.h           fixed-point firmware (generate.render "fixed")
    pzc_controller_f64.{c,h}, pzc_params_f64.h   double flavour (generate.render "double")
    pzc_controller_f32.{c,h}, pzc_params_f32.h   float32 flavour (generate.render "float")
    pzc_fixed.h                                  the runtime header (firmware_c/)
    pzc_fixed_armv7em.h                          its Armv7E-M target header (firmware_c/)
    fixed-point.md                               the step's specification (docs/fixed-point.md)
    pzc_board.h                                  the design's constants for an ISR (templates/pzc_board.h.j2)
    pzc_simulink.{c,h}, pzc_simulink_stages.{c,h},
    pzc_isr_example.{c,h}                        the C code blocks of the README, written out
    README.md                                    templates/package_README.md.j2
    CMakeLists.txt, pzc_firmware.mk              templates/CMakeLists.txt.j2, pzc_firmware.mk.j2
    arm-none-eabi.cmake                          a CMake toolchain file for bare Cortex-M builds
    design.json                                  the design, for provenance
    pzc_controller.a2l                           the A2L file of a reference Cortex-M4 image, written
                                                 after this by `make package` (sim/verification/a2l_image.py)

The README's C blocks marked `<!-- file: NAME -->` are the files of that name, byte for byte:
what the README shows is what is compiled (tests/test_fmu.py builds them).
"""
from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

from codegen.a2l import design_id
from codegen.build import STANDARD, WARNINGS
from codegen.fmu import RUNTIME_HEADER, _version, converters
from codegen.generate import CodegenError, _environment, c_double, render, write_files
from design.certificate_text import certificate_paragraph
from design.typed import Design, FixedPoint

ROOT = Path(__file__).resolve().parents[1]
SPECIFICATION = ROOT / "docs/fixed-point.md"  # the step, in words
# Cortex-M4 figures of the README (python -m sim.verification.m4_figures writes them): measured
# on the sources whose digest they carry; the README says whether those are the package's.
FIGURES = ROOT / "firmware_c/targets/cortex-m4/figures.json"
MEASURED_FILES = ("pzc_controller.c", "pzc_controller.h", "pzc_params.h")
README_FILES = ("pzc_simulink.c", "pzc_simulink.h", "pzc_simulink_stages.c", "pzc_simulink_stages.h",
                "pzc_isr_example.c", "pzc_isr_example.h")
# The compiler of make verify's big-endian PowerPC target (sim/verification/verify.py CROSS), as
# its --version said when the package README's dSPACE notes were written.
PPC_COMPILER = "powerpc-linux-gnu-gcc (Debian 12.2.0-13) 12.2.0"
FILE_BLOCK = re.compile(r"<!-- file: (?P<name>[A-Za-z0-9_.]+) -->\n```c\n(?P<body>.*?)```\n", re.S)


def _q(word_bits: int, frac: int) -> str:
    return f"Q{word_bits - 1 - frac}.{frac}"


def _range(fp: FixedPoint, frac: int) -> str:
    return f"{fp.word_min * 2.0 ** -frac:.6g} .. {fp.word_max * 2.0 ** -frac:.6g}"


def sources_digest(files: dict[str, str]) -> str:
    """The start (16 hex digits) of the sha256 of the generated fixed-point sources.

    Parameters
    ----------
    files : dict
        File name -> text; MEASURED_FILES must be among them.

    Returns
    -------
    str
        The digest of the files' UTF-8 bytes, in MEASURED_FILES order.
    """
    digest = hashlib.sha256()
    for name in MEASURED_FILES:
        digest.update(files[name].encode())
    return digest.hexdigest()[:16]


def sample_period_ns(ts: float) -> int:
    """Ts in whole nanoseconds; CodegenError if Ts is not one (the timer constants need it).

    Parameters
    ----------
    ts : float
        Sample time (s).

    Returns
    -------
    int
        round(Ts * 1e9).
    """
    ns = round(ts * 1e9)
    if ns <= 0 or abs(ts * 1e9 - ns) > 1e-6 * ns:
        raise CodegenError(f"sample time {ts!r} s is not a whole number of nanoseconds: pzc_board.h needs one")
    return ns


def context(design: Design) -> dict:
    fp = design.fixed_point
    word = fp.word_bits
    f = fp.formats
    cv = converters(design)
    conv = design.converters
    consts = fp.constants
    dac, pos, force = cv["dac"], cv["position_adc"], cv["force_adc"]
    gain = float(conv.amplifier_gain)
    ts = float(design.sample_time_s)
    n_play = len(design.pi_model["inverse"]["play"]["r"])  # pi_model is a plain dict (its own schema)
    volts = lambda code: f"{(dac.low + code * dac.lsb) * gain:.6g}"  # noqa: E731
    return {
        "design": design, "design_id": design_id(design), "version": _version(), "fp": fp, "word_bits": word,
        "formats": f, "ts": repr(ts), "ts_us": f"{ts * 1e6:g}", "fs_hz": f"{1 / ts:g}", "fs_khz": f"{1e-3 / ts:g}",
        "smc_words": 9 + n_play, "pid_words": 5 + n_play,
        "pos": pos, "force": force, "dac": dac, "amp_gain": f"{gain:g}",
        "pos_min_um": f"{pos.low * 1e6:g}", "pos_max_um": f"{pos.high * 1e6:g}",
        "pos_lsb_nm": f"{pos.lsb * 1e9:.4g}", "force_lsb_mN": f"{force.lsb * 1e3:.4g}",
        "dac_lsb_mV": f"{dac.lsb * 1e3:.4g}",
        "q": {name: _q(word, f[name]) for name in ("position", "velocity", "acceleration", "force", "sliding")},
        "rng": {name: _range(fp, f[name]) for name in ("position", "velocity", "acceleration")},
        "code_min": consts.code_min, "code_max": consts.code_max,
        "v_code_min": volts(consts.code_min), "v_code_max": volts(consts.code_max),
        "voltage_min": f"{conv.voltage_min_V:g}", "voltage_max": f"{conv.voltage_max_V:g}",
        "c_standard": STANDARD, "c_warnings": " ".join(WARNINGS),  # codegen.build's strict list
        "ts_ns": sample_period_ns(ts), "fs_hz_c": c_double(1 / ts), "ts_us_c": c_double(ts * 1e6),
        "amp_gain_c": c_double(gain),
        "dac_v_code_min": c_double(dac.low + consts.code_min * dac.lsb),
        "dac_v_code_max": c_double(dac.low + consts.code_max * dac.lsb),
        "ppc_compiler": PPC_COMPILER,
        "certificate_paragraph": certificate_paragraph(design.certificate),
    }


def render_package(design: Design) -> dict[str, str]:
    """{file name: text} of the whole package; CodegenError before anything is written."""
    files = {**render(design, "fixed"), **render(design, "double"), **render(design, "float")}
    files["pzc_fixed.h"] = RUNTIME_HEADER.read_text()
    files["pzc_fixed_armv7em.h"] = (RUNTIME_HEADER.parent / "pzc_fixed_armv7em.h").read_text()
    files["fixed-point.md"] = SPECIFICATION.read_text()
    env = _environment()
    ctx = context(design)
    figures = json.loads(FIGURES.read_text()) if FIGURES.is_file() else None
    digest = sources_digest(files)
    files["pzc_board.h"] = env.get_template("pzc_board.h.j2").render(**ctx)
    readme = env.get_template("package_README.md.j2").render(
        **ctx, figures=figures, sources_digest=digest,
        figures_are_these=figures is not None and figures["sources_digest"] == digest)
    files["README.md"] = readme
    for block in FILE_BLOCK.finditer(readme):
        files[block["name"]] = block["body"]
    for name in README_FILES:
        if name not in files:
            raise CodegenError(f"package_README.md.j2 lost the code block of {name}")
    headers = sorted(name for name in files if name.endswith(".h"))
    files["CMakeLists.txt"] = env.get_template("CMakeLists.txt.j2").render(**ctx, headers=headers)
    files["pzc_firmware.mk"] = env.get_template("pzc_firmware.mk.j2").render(**ctx, headers=headers)
    files["arm-none-eabi.cmake"] = env.get_template("arm-none-eabi.cmake.j2").render(**ctx)
    files["design.json"] = json.dumps(design.to_dict(), indent=1, sort_keys=True) + "\n"  # the file boundary
    return files


def write_package(design: Design, out_dir: str | Path) -> list[Path]:
    """Render everything, then write it into out_dir (other files there are left alone)."""
    return write_files(render_package(design), out_dir)
