"""Instructions per controller step on a Cortex-M4, counted by executing the compiled step.

The controller is cross-compiled for the Cortex-M4 (arm-none-eabi-gcc, Thumb-2, soft-float ABI,
the strict flags of codegen.build) into a bare ELF without startup code. Its loadable segments
go into Unicorn (the CPU emulator, Cortex-M4 model) and the step function is called directly as
the AAPCS says: arguments in r0-r3 and on the stack, LR a return address that stops the
emulator. A code hook counts every instruction of the call, callees included; an instruction
whose IT condition fails is counted too (the core issues it). Every DAC code of the fixed
flavour is compared with a reference (the bit-true model for the generated firmware).

A static count checks the dynamic one (sim/verification/m4_static.py): the step's control-flow
graph, read from `arm-none-eabi-objdump -d`, with the callees' paths spliced in at each call,
gives the shortest and the longest path in instructions; every measured step must lie between
them. Code with a loop or an indirect branch has no such bound and is reported as skipped (the
double flavour's soft-float helpers normalise in a loop).

The Cortex-M4F build (`m4f_report`): the same counting on a hard-float image
(-mfpu=fpv4-sp-d16 -mfloat-abi=hard, -ffp-contract=off, the same compiler and -O2), the fixed
and float32 flavours side by side; the float32 flavour's DAC codes are compared with the numpy
float32 model (sim/verification/bittrue_f32.py). Its references go in s0-s2 (AAPCS-VFP).

    python -m sim.verification.m4_cost [--design build/design.json] [--gen DIR] [--steps N] [--m4f]
"""
from __future__ import annotations

import argparse
import ctypes
import json
import struct
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import unicorn
from unicorn import UC_ARCH_ARM, UC_HOOK_CODE, UC_MODE_MCLASS, UC_MODE_THUMB, Uc
from unicorn.arm_const import (UC_ARM_REG_FPEXC, UC_ARM_REG_LR, UC_ARM_REG_R0, UC_ARM_REG_R1, UC_ARM_REG_R2,
                               UC_ARM_REG_R3, UC_ARM_REG_PC, UC_ARM_REG_S0, UC_ARM_REG_S1, UC_ARM_REG_S2, UC_ARM_REG_SP,
                               UC_CPU_ARM_CORTEX_M4)

from codegen.build import CBuild
from codegen.generate import SUFFIX
from design.errors import run_cli
from design.pipeline import read_design
from design.typed import typed_design
from sim.verification.bittrue import BitTruePid, BitTrueSmc, from_q
from sim.verification.bittrue_f32 import BitTruePid32, BitTrueSmc32, references_f32
from sim.verification.m4_static import StaticBoundsError, disassemble, static_bounds
from sim.verification.tools import require
from sim.verification.vectors import random_extreme_records
from sim.verification.verify import F32_RULE, M4_CC, M4_DIR, M4_FLAGS, M4F_TARGET, ROOT, sizes, tool_version

GENERATED = ROOT / "firmware_c/generated"
BASELINE = ROOT / "firmware_c/baseline"
TARGET_FLAGS = tuple(f for f in M4_FLAGS if not f.startswith("-O"))  # the opt level is chosen per build
OPT_LEVELS = ("-O2", "-Os")
# A bare image: no crt0 (the step is called directly), the memory map of the verification
# target, and libgcc for the double flavour's soft-float helpers. The entry (address 0) only
# keeps ld from warning that the script's _start is missing: nothing starts there.
BARE_LINK = ("-nostartfiles", f"-T{M4_DIR / 'mps2_an386.ld'}", "-Wl,--entry=0", "-lgcc")
CODE_BASE, RAM_BASE, REGION_BYTES = 0x0000_0000, 0x2000_0000, 4 << 20  # mps2_an386.ld
RETURN_ADDR = 0x1000_0000  # LR of every call: a mapped page outside the image; reaching it ends the call
STATE_BYTES = 4096  # room for any controller state, below the stack
SOURCES = {flavour: f"pzc_controller{suffix}.c" for flavour, suffix in SUFFIX.items()}
PREFIX = {flavour: f"pzc{suffix}" for flavour, suffix in SUFFIX.items()}
# The Cortex-M4F build: hard float on the single-precision FPU, no contraction (the float32 rule).
M4F_FLAGS = (*M4F_TARGET, *F32_RULE)
FPEXC_EN = 1 << 30  # FPEXC.EN: the FPU enabled (what CPACR's CP10/CP11 full access gives on the core)
MASK32 = 0xFFFF_FFFF
# The runtime's primitives on the Armv7E-M DSP instructions (firmware_c/pzc_fixed_armv7em.h).
ARMV7EM = ('-DPZC_FIXED_TARGET_HEADER="pzc_fixed_armv7em.h"',)
MAX_INSNS_PER_CALL = 10_000_000  # a call still running then has not returned


class M4CostError(RuntimeError):
    """A count that cannot be trusted: a step outside its static bounds, a call that did not return."""


# ---------------------------------------------------------------------------------------------
# Building


def build_elf(gen: Path, out: Path, opt: str = "-O2", flavours=("fixed", "double"), defines=(), target=TARGET_FLAGS) -> Path:
    """Compile the controller of `gen` for the Cortex-M4 into a bare ELF.

    Parameters
    ----------
    gen : path
        Folder of the controller sources (pzc_controller.c, and pzc_controller_f64.c for the
        double flavour); searched for headers after firmware_c/.
    out : path
        The ELF to write.
    opt : str
        Optimisation flag, "-O2" or "-Os".
    flavours : tuple of str
        "fixed" and/or "double": which sources go in.
    defines : tuple of str
        More compiler flags, e.g. ARMV7EM (the target header of the DSP instructions).
    target : tuple of str
        The target flags: TARGET_FLAGS (soft float) or M4F_FLAGS (the Cortex-M4F, hard float).

    Returns
    -------
    Path
        `out`.
    """
    build = CBuild(M4_CC, (*target, opt, *defines), (gen,), link=BARE_LINK)
    return build.build([Path(gen) / SOURCES[f] for f in flavours], out)


def text_bytes(gen: Path, flavour: str, opt: str, workdir: Path, defines=(), target=TARGET_FLAGS) -> int:
    """Text size of one controller object for the Cortex-M4 (arm-none-eabi-size, bytes).

    Parameters
    ----------
    gen : path
        Folder of the controller sources.
    flavour : str
        "fixed" (pzc_controller.c) or "double" (pzc_controller_f64.c).
    opt : str
        Optimisation flag.
    workdir : path
        Where the object goes.
    defines : tuple of str
        More compiler flags (as `build_elf`).
    target : tuple of str
        The target flags (as `build_elf`).

    Returns
    -------
    int
        The object's .text bytes (both laws and the compensator).
    """
    return sizes(M4_CC, [*target, opt, *defines], gen, workdir, SOURCES[flavour])["text"]


def symbols(elf: Path) -> dict[str, int]:
    """The ELF's symbols (arm-none-eabi-nm).

    Parameters
    ----------
    elf : path
        An ARM ELF.

    Returns
    -------
    dict
        Name -> address (bytes from 0; the Thumb bit cleared).
    """
    listing = subprocess.run([M4_CC[:-3] + "nm", str(elf)], check=True, capture_output=True, text=True).stdout
    return {name: int(addr, 16) & ~1 for addr, _, name in (line.split() for line in listing.splitlines() if line.count(" ") == 2)}


def load_segments(elf: Path) -> list[tuple[int, bytes, int]]:
    """The loadable segments of a 32-bit little-endian ELF.

    Parameters
    ----------
    elf : path
        The ELF.

    Returns
    -------
    list of tuple
        (address, the bytes the file holds, the segment's size in memory in bytes) of each
        PT_LOAD segment; memory past the file bytes is zero.
    """
    data = Path(elf).read_bytes()
    if data[:6] != b"\x7fELF\x01\x01":
        raise M4CostError(f"{elf}: not a 32-bit little-endian ELF")
    phoff, = struct.unpack_from("<I", data, 28)
    phentsize, phnum = struct.unpack_from("<HH", data, 42)
    segments = []
    for k in range(phnum):
        p_type, offset, vaddr, _, filesz, memsz, _, _ = struct.unpack_from("<8I", data, phoff + k * phentsize)
        if p_type == 1 and memsz:
            segments.append((vaddr, data[offset:offset + filesz], memsz))
    return segments


# ---------------------------------------------------------------------------------------------
# Executing


class M4Core:
    """An ELF in Unicorn's Cortex-M4; `call` runs one function and counts its instructions.

    The count is of instructions issued: Unicorn's code hook skips an instruction of an IT
    block whose condition fails, so each IT instruction counts for itself and its whole block
    (a failed-condition instruction still takes its slot on the core, as a NOP), and the hook's
    own calls inside the block are not counted again. `executed` keeps the hook's raw count.

    Parameters
    ----------
    elf : path
        A bare image built by `build_elf` (code at 0, data and stack in the RAM at 0x20000000).
    """

    def __init__(self, elf: Path):
        self.symbols = symbols(elf)
        self.insns = disassemble(elf)
        self._weight = {a: 0 if i.in_it else 1 + i.it_covers for a, i in self.insns.items() if i.in_it or i.it_covers}
        self.uc = Uc(UC_ARCH_ARM, UC_MODE_THUMB | UC_MODE_MCLASS)
        self.uc.ctl_set_cpu_model(UC_CPU_ARM_CORTEX_M4)
        # The FPU on, as the startup's CPACR write leaves it on the core. Unicorn maps no System
        # Control Block to write CPACR through, and its M-profile model (2.1) starts with the FPU
        # usable and does not check FPEXC (a hard-float step runs with FPEXC 0 too, same counts):
        # FPEXC.EN is set so that the enabled state is stated, not assumed.
        self.uc.reg_write(UC_ARM_REG_FPEXC, self.uc.reg_read(UC_ARM_REG_FPEXC) | FPEXC_EN)
        self.uc.mem_map(CODE_BASE, REGION_BYTES)
        self.uc.mem_map(RAM_BASE, REGION_BYTES)
        self.uc.mem_map(RETURN_ADDR, 0x1000)
        for addr, content, _ in load_segments(elf):
            self.uc.mem_write(addr, content)  # .bss is already zero: mapped memory starts zeroed
        self.stack_top = self.symbols.get("__stack_top", RAM_BASE + REGION_BYTES) - STATE_BYTES
        self.state = self.stack_top  # the controller state sits just above the stack
        self.count = self.executed = 0
        self.uc.hook_add(UC_HOOK_CODE, self._tick, begin=CODE_BASE, end=CODE_BASE + REGION_BYTES - 1)

    def _tick(self, uc, address, size, user_data):
        self.executed += 1
        self.count += self._weight.get(address, 1)

    def has(self, function: str) -> bool:
        """Whether the ELF defines `function`.

        Parameters
        ----------
        function : str
            A symbol name.

        Returns
        -------
        bool
            True when the symbol is in the ELF's symbol table.
        """
        return function in self.symbols

    def bounds(self, function: str) -> dict:
        """The static path bounds of one call of `function`, or why there are none.

        Parameters
        ----------
        function : str
            A symbol name.

        Returns
        -------
        dict
            {"shortest": n, "longest": n} in instructions, or {"skipped": reason}.
        """
        try:
            shortest, longest = static_bounds(self.insns, self.symbols[function])
        except StaticBoundsError as err:
            return {"skipped": f"not acyclic or not analysable: {err}"}
        return {"shortest": shortest, "longest": longest}

    def call(self, function: str, regs=(), stack: bytes = b"", sregs=()) -> tuple[int, int]:
        """Call `function` with core registers r0.. = `regs`, `stack` at SP and single-precision
        registers s0.. = `sregs` (AAPCS, and AAPCS-VFP for float arguments).

        Parameters
        ----------
        function : str
            Symbol of the function.
        regs : sequence of int
            Values of r0, r1, ... (at most four; taken modulo 2^32).
        stack : bytes
            The stacked arguments, first at SP (8-byte aligned).
        sregs : sequence of int
            Bit patterns of s0, s1, s2 (float32 arguments of a hard-float call; at most three).

        Returns
        -------
        tuple of int
            (r0 on return, instructions the call issued, callees included).
        """
        uc = self.uc
        sp = self.stack_top - 256 - len(stack)
        sp -= sp % 8
        uc.mem_write(sp, stack)
        for reg, value in zip((UC_ARM_REG_R0, UC_ARM_REG_R1, UC_ARM_REG_R2, UC_ARM_REG_R3), regs):
            uc.reg_write(reg, int(value) & MASK32)
        for reg, value in zip((UC_ARM_REG_S0, UC_ARM_REG_S1, UC_ARM_REG_S2), sregs):
            uc.reg_write(reg, int(value) & MASK32)
        uc.reg_write(UC_ARM_REG_SP, sp)
        uc.reg_write(UC_ARM_REG_LR, RETURN_ADDR | 1)
        self.count = self.executed = 0
        uc.emu_start(self.symbols[function] | 1, RETURN_ADDR, count=MAX_INSNS_PER_CALL)
        pc, sp_after = uc.reg_read(UC_ARM_REG_PC), uc.reg_read(UC_ARM_REG_SP)
        if pc != RETURN_ADDR or sp_after != sp:
            raise M4CostError(f"{function} did not return (PC {pc:#x}, SP {sp_after:#x}, expected SP {sp:#x})")
        return uc.reg_read(UC_ARM_REG_R0), self.count

    def step_args(self, flavour: str, pos_code: int, force_code: int, xd, vd, ad) -> tuple:
        """Registers and stack of `pzc_*_step(state, pos_code, force_code, xd, vd, ad)`.

        Parameters
        ----------
        flavour : str
            "fixed": xd in r3, vd and ad (int32 words) on the stack; "double": the three
            doubles on the stack (r3 stays unused: a double takes an even register pair);
            "float" (hard-float image): the three floats in s0-s2.
        pos_code, force_code : int
            ADC codes.
        xd, vd, ad : int or float
            References: Q words (fixed) or SI values in m, m/s, m/s^2 (double; float: rounded
            to float32).

        Returns
        -------
        tuple
            (registers r0.., stacked bytes), and for "float" the bit patterns of s0-s2 third.
        """
        if flavour == "fixed":
            return (self.state, pos_code, force_code, xd), struct.pack("<ii", vd, ad)
        if flavour == "float":
            return (self.state, pos_code, force_code), b"", struct.unpack("<3I", struct.pack("<3f", xd, vd, ad))
        return (self.state, pos_code, force_code), struct.pack("<ddd", xd, vd, ad)


# ---------------------------------------------------------------------------------------------
# Input streams


def triangle_stream(steps: int) -> tuple[np.ndarray, np.ndarray]:
    """The first `steps` inputs of firmware_c/runner/pzc_bench.c, the callgrind figures' stream.

    Parameters
    ----------
    steps : int
        Number of steps.

    Returns
    -------
    tuple of ndarray
        (fixed records: rows pos_code, force_code, xd_q, vd_q = 0, ad_q = 0, as int64;
        double references: rows xd (m), vd = 0 (m/s), ad = 0 (m/s^2)).
    """
    k = np.arange(steps, dtype=np.int64)
    phase = k % 20000
    tri = np.where(phase < 10000, phase, 20000 - phase)
    fixed = np.zeros((steps, 5), dtype=np.int64)
    fixed[:, 0] = 16384 + (tri * 32768) // 10000
    fixed[:, 1] = 13107 + k % 7
    fixed[:, 2] = (tri * 7036.0).astype(np.int64) + 8796093
    double = np.zeros((steps, 3))
    double[:, 0] = 2e-6 + 1.6e-9 * tri.astype(float)
    return fixed, double


def si_references(design, records: np.ndarray) -> np.ndarray:
    """The Q references of `records` as real values (from_q with the design's formats).

    Parameters
    ----------
    design : Design
        The design (its fixed_point formats).
    records : ndarray
        Rows pos_code, force_code, xd_q, vd_q, ad_q.

    Returns
    -------
    ndarray
        Rows xd (m), vd (m/s), ad (m/s^2).
    """
    f = typed_design(design, fixed_point_required=True).fixed_point.formats
    fmt = (f["position"], f["velocity"], f["acceleration"])
    return np.array([[from_q(int(q), b) for q, b in zip(row[2:], fmt)] for row in records], dtype=float).reshape(-1, 3)


def bit_true_reference(design, law: str):
    """The bit-true model of `law` ("smc" or "pid"), the reference for the generated firmware.

    Parameters
    ----------
    design : Design
        The design the firmware was generated from.
    law : str
        "smc" or "pid".

    Returns
    -------
    BitTrueSmc or BitTruePid
        `reset()`, and `step(pos_code, force_code, xd_q, vd_q, ad_q)` -> DAC code.
    """
    return (BitTrueSmc if law == "smc" else BitTruePid)(typed_design(design, fixed_point_required=True).fixed_point)


class HostReference:
    """The same controller sources built for the host (gcc -O2, ctypes): the reference for a
    frozen controller that the current bit-true model need not match.

    Parameters
    ----------
    gen : path
        Folder of pzc_controller.c.
    law : str
        "smc" or "pid".
    workdir : path
        Where the shared library goes.
    """

    def __init__(self, gen: Path, law: str, workdir: Path):
        lib_path = CBuild("gcc", ("-O2",), (gen,)).build([Path(gen) / SOURCES["fixed"]], Path(workdir) / f"host_{law}.so", "shared")
        self.lib = ctypes.CDLL(str(lib_path))
        self._step = getattr(self.lib, f"pzc_{law}_step")
        self._step.argtypes = [ctypes.c_void_p, ctypes.c_uint16, ctypes.c_uint16, ctypes.c_int32, ctypes.c_int32, ctypes.c_int32]
        self._step.restype = ctypes.c_uint16
        self._init = getattr(self.lib, f"pzc_{law}_init")
        self._state = ctypes.create_string_buffer(STATE_BYTES)
        self.reset()

    def reset(self) -> None:
        """Start again from the initial state (`pzc_<law>_init`)."""
        self._init(self._state)

    def step(self, pos_code: int, force_code: int, xd_q: int, vd_q: int, ad_q: int) -> int:
        """One host step.

        Parameters
        ----------
        pos_code, force_code : int
            ADC codes.
        xd_q, vd_q, ad_q : int
            Q references (words).

        Returns
        -------
        int
            DAC code.
        """
        return int(self._step(self._state, pos_code, force_code, xd_q, vd_q, ad_q))


# ---------------------------------------------------------------------------------------------
# Measuring


def summary(counts) -> dict:
    """Median, mean, min, max and max / median of per-step instruction counts.

    Parameters
    ----------
    counts : sequence of int
        Instructions of each step.

    Returns
    -------
    dict
        The statistics (instructions; max_over_median a ratio).
    """
    c = np.asarray(counts)
    median = float(np.median(c))
    return {"steps": int(c.size), "median": median, "mean": round(float(c.mean()), 2), "min": int(c.min()),
            "max": int(c.max()), "max_over_median": round(float(c.max()) / median, 4)}


def run_stream(core: M4Core, law: str, flavour: str, rows, reference=None, split: bool = False) -> dict:
    """Step one controller from its initial state over `rows`, counting every call.

    Parameters
    ----------
    core : M4Core
        The loaded image.
    law : str
        "smc" or "pid".
    flavour : str
        "fixed" or "double".
    rows : iterable of tuple
        (pos_code, force_code, xd, vd, ad): Q words for the fixed flavour, SI values (m, m/s,
        m/s^2) for the double one.
    reference : object, optional
        `reset()` and `step(*row)` -> DAC code; every returned code is compared with it.
    split : bool
        Call `<prefix>_<law>_output` (input to DAC code) then `<prefix>_<law>_update`
        instead of the step.

    Returns
    -------
    dict
        "counts" (instructions of each step, or of each output call), "update_counts" (split
        only), "mismatches" (codes that differ from the reference; None without one).
    """
    prefix = PREFIX[flavour]
    core.call(f"{prefix}_{law}_init", (core.state,))
    if reference is not None:
        reference.reset()
    entry = f"{prefix}_{law}_{'output' if split else 'step'}"
    counts, update_counts, mismatches = [], [], 0
    for row in rows:
        code, n = core.call(entry, *core.step_args(flavour, *row))
        counts.append(n)
        if split:
            update_counts.append(core.call(f"{prefix}_{law}_update", (core.state,))[1])
        if reference is not None:
            mismatches += int((code & 0xFFFF) != reference.step(*row))
    return {"counts": counts, "update_counts": update_counts, "mismatches": mismatches if reference is not None else None}


def _checked(run: dict, bounds: dict, what: str) -> dict:
    """The run's summary; a count outside the static bounds is an M4CostError."""
    out = summary(run["counts"])
    if "shortest" in bounds and not bounds["shortest"] <= out["min"] <= out["max"] <= bounds["longest"]:
        raise M4CostError(f"{what}: measured {out['min']}..{out['max']} instructions, outside the static bounds "
                          f"{bounds['shortest']}..{bounds['longest']}")
    out["within_static_bounds"] = True if "shortest" in bounds else None  # None: no bounds to check
    if run["mismatches"] is not None:
        out["mismatches"] = run["mismatches"]
    return out


def measure_law(core: M4Core, law: str, flavour: str, streams: dict, reference=None) -> dict:
    """Counts of one law and flavour over each stream, checked against the static bounds.

    Parameters
    ----------
    core : M4Core
        The loaded image.
    law, flavour : str
        "smc" or "pid"; "fixed" or "double".
    streams : dict
        Stream name -> rows for `run_stream` (in the flavour's units).
    reference : object, optional
        The DAC-code reference (fixed flavour).

    Returns
    -------
    dict
        "static" bounds, a summary per stream (instructions per step, "mismatches"), and for
        the SMC "input_to_dac": the output call's summary per stream and the update's, or None
        when the image has no `<prefix>_smc_output` and `<prefix>_smc_update`.
    """
    prefix = PREFIX[flavour]
    step = f"{prefix}_{law}_step"
    bounds = core.bounds(step)
    out = {"static": bounds}
    for name, rows in streams.items():
        out[name] = _checked(run_stream(core, law, flavour, rows, reference), bounds, f"{step}, {name}")
    if law == "smc":
        split = core.has(f"{prefix}_smc_output") and core.has(f"{prefix}_smc_update")
        out["input_to_dac"] = _split(core, flavour, streams, reference) if split else None
    return out


def _split(core: M4Core, flavour: str, streams: dict, reference) -> dict:
    prefix = PREFIX[flavour]
    out = {"static": core.bounds(f"{prefix}_smc_output"), "update_static": core.bounds(f"{prefix}_smc_update")}
    for name, rows in streams.items():
        run = run_stream(core, "smc", flavour, rows, reference, split=True)
        out[name] = _checked(run, out["static"], f"{prefix}_smc_output, {name}")
        out[f"{name}_update"] = _checked({"counts": run["update_counts"], "mismatches": None}, out["update_static"],
                                         f"{prefix}_smc_update, {name}")
    return out


def input_streams(design, steps: int, seed: int) -> dict:
    """The streams every law and flavour is counted on, as rows per flavour.

    Parameters
    ----------
    design : Design
        The design (formats of the references, ranges of the random stream).
    steps : int
        Steps of each stream.
    seed : int
        Seed of random_extreme_records.

    Returns
    -------
    dict
        flavour -> {"random_extreme": rows, "triangle": rows}: the first `steps` of make
        verify's random and extreme stream, the references converted to SI with from_q for the
        double flavour (and rounded to float32 for the float one); and pzc_bench.c's triangle
        (the callgrind figures' stream).
    """
    records = random_extreme_records(design, steps, seed=seed)
    si = si_references(design, records)
    tri_fixed, tri_si = triangle_stream(steps)
    codes = [tuple(r) for r in records[:, :2].tolist()]
    tri_codes = [tuple(r) for r in tri_fixed[:, :2].tolist()]
    return {"fixed": {"random_extreme": [tuple(r) for r in records.tolist()], "triangle": [tuple(r) for r in tri_fixed.tolist()]},
            "double": {"random_extreme": [(*c, *x) for c, x in zip(codes, si.tolist())],
                       "triangle": [(*c, *x) for c, x in zip(tri_codes, tri_si.tolist())]},
            "float": {"random_extreme": [(*c, *x) for c, x in zip(codes, references_f32(design, records).tolist())],
                      "triangle": [(*c, *x) for c, x in zip(tri_codes, tri_si.astype(np.float32).tolist())]}}


def m4_report(design, gen: Path = GENERATED, steps: int = 2000, seed: int = 6, opt_levels=OPT_LEVELS,
              flavours=("fixed", "double"), reference: str = "bit-true", log=print, defines=()) -> dict:
    """Cortex-M4 instructions per step of the controller in `gen`, per opt level, law and flavour.

    Parameters
    ----------
    design : Design
        The design (streams, and the bit-true reference).
    gen : path
        Folder of the controller sources (firmware_c/generated, or firmware_c/baseline with
        flavours=("fixed",)).
    steps : int
        Steps of each stream.
    seed : int
        Seed of the random and extreme stream (make verify's is 6).
    opt_levels : tuple of str
        Optimisation flags, each a separate build.
    flavours : tuple of str
        "fixed" and/or "double".
    reference : str
        The fixed flavour's DAC codes are compared with the "bit-true" model, or with the same
        sources built for the "host" (for a frozen controller).
    log : callable
        Progress lines.
    defines : tuple of str
        More compiler flags (ARMV7EM: the primitives on the DSP instructions).

    Returns
    -------
    dict
        Per opt level: text bytes of each flavour's object, and per law and flavour the static
        bounds and the per-step summaries (instructions) of each stream; "headline" holds
        the -O2 figures.
    """
    streams = input_streams(design, steps, seed)
    levels = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        refs = {law: bit_true_reference(design, law) if reference == "bit-true" else HostReference(gen, law, work)
                for law in ("smc", "pid")}
        for opt in opt_levels:
            core = M4Core(build_elf(gen, work / f"pzc{opt}.elf", opt, flavours, defines))
            level = {"text_bytes": {f: text_bytes(gen, f, opt, work, defines) for f in flavours}}
            for law in ("smc", "pid"):
                level[law] = {f: measure_law(core, law, f, streams[f], refs[law] if f == "fixed" else None) for f in flavours}
                log(f"  cortex-m4 {opt} {law}: " + ", ".join(f"{f} {level[law][f]['random_extreme']['median']:.0f}"
                                                           for f in flavours) + " instr/step (median, random stream)")
            levels[opt] = level
    return {"target": f"Cortex-M4, Unicorn {unicorn.__version__} (UC_CPU_ARM_CORTEX_M4)",
            "compiler": f"{tool_version(M4_CC)}: {' '.join((*TARGET_FLAGS, *defines))}, strict flags",
            "sources": str(Path(gen).resolve().relative_to(ROOT)) if Path(gen).resolve().is_relative_to(ROOT) else str(gen),
            "count": "instructions issued per call, callees included; an IT-block instruction whose condition "
                     "fails counts (the core issues it as a NOP)",
            "streams": {"random_extreme": f"first {steps} steps of random_extreme_records(design, {steps}, seed={seed}); "
                                          "double flavour: the references converted with from_q",
                        "triangle": f"first {steps} steps of firmware_c/runner/pzc_bench.c's stream (callgrind's)"},
            "reference": {"bit-true": "the bit-true model (sim/verification/bittrue.py)",
                          "host": "the same sources built with the host's gcc -O2"}[reference],
            "levels": levels, "headline": headline(levels)}


def float32_reference(design, law: str):
    """The numpy float32 model of `law`, the reference for the float32 flavour's DAC codes.

    Parameters
    ----------
    design : Design
        The design the firmware was generated from.
    law : str
        "smc" or "pid".

    Returns
    -------
    BitTrueSmc32 or BitTruePid32
        `reset()`, and `step(pos_code, force_code, xd, vd, ad)` (SI, float32) -> DAC code.
    """
    return (BitTrueSmc32 if law == "smc" else BitTruePid32)(design)


def m4f_report(design, gen: Path = GENERATED, steps: int = 2000, seed: int = 6, opt: str = "-O2", log=print) -> dict:
    """Cortex-M4F (hard float) instructions per step: the fixed and float32 flavours in one image.

    Parameters
    ----------
    design : Design
        The design (streams, and both references).
    gen : path
        Folder of pzc_controller.c and pzc_controller_f32.c.
    steps : int
        Steps of each stream.
    seed : int
        Seed of the random and extreme stream.
    opt : str
        Optimisation flag (the same for both flavours).
    log : callable
        Progress lines.

    Returns
    -------
    dict
        target, compiler, per law and flavour the static bounds and per-stream summaries
        (instructions per step; "mismatches" against the bit-true model, fixed, and the numpy
        float32 model, float), the text bytes of each object, and "headline": the median
        instructions per step on the random stream of each law and flavour.
    """
    streams = input_streams(design, steps, seed)
    flavours = ("fixed", "float")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        core = M4Core(build_elf(gen, work / "pzc_m4f.elf", opt, flavours, target=M4F_FLAGS))
        out = {"text_bytes": {f: text_bytes(gen, f, opt, work, target=M4F_FLAGS) for f in flavours}}
        for law in ("smc", "pid"):
            refs = {"fixed": bit_true_reference(design, law), "float": float32_reference(design, law)}
            out[law] = {f: measure_law(core, law, f, streams[f], refs[f]) for f in flavours}
            log(f"  cortex-m4f {opt} {law}: " + ", ".join(f"{f} {out[law][f]['random_extreme']['median']:.0f}" for f in flavours)
                + " instr/step (median, random stream)")
    return {"target": f"Cortex-M4F, Unicorn {unicorn.__version__} (UC_CPU_ARM_CORTEX_M4, FPEXC.EN set)",
            "compiler": f"{tool_version(M4_CC)}: {' '.join((*M4F_FLAGS, opt))}, strict flags",
            "streams": {"random_extreme": f"first {steps} steps of random_extreme_records(design, {steps}, seed={seed}); "
                                          "float32 flavour: the references converted with from_q and rounded to float32",
                        "triangle": f"first {steps} steps of firmware_c/runner/pzc_bench.c's stream"},
            "reference": {"fixed": "the bit-true model (sim/verification/bittrue.py)",
                          "float32": "the numpy float32 model (sim/verification/bittrue_f32.py)"},
            "opt": opt, **out,
            "headline": {f"{law}_{name}_instr_per_step": out[law][f]["random_extreme"]["median"]
                         for law in ("smc", "pid") for f, name in (("fixed", "fixed"), ("float", "float32"))}}


def headline(levels: dict) -> dict:
    """The -O2 figures the goals name, from `m4_report`'s levels.

    Parameters
    ----------
    levels : dict
        `m4_report(...)["levels"]`.

    Returns
    -------
    dict
        Median instructions per step on the random stream (SMC and PID, fixed flavour; SMC
        double if measured), its max / median, and the median of pzc_smc_output (None when
        the image has none).
    """
    o2 = levels["-O2"]
    smc = o2["smc"]["fixed"]
    split = smc.get("input_to_dac")
    return {"smc_fixed_instr_per_step": smc["random_extreme"]["median"],
            "smc_fixed_max_over_median": smc["random_extreme"]["max_over_median"],
            "pid_fixed_instr_per_step": o2["pid"]["fixed"]["random_extreme"]["median"],
            "smc_double_instr_per_step": o2["smc"]["double"]["random_extreme"]["median"] if "double" in o2["smc"] else None,
            "input_to_dac_instr": split["random_extreme"]["median"] if split else None,
            "text_bytes_fixed": o2["text_bytes"]["fixed"]}


def m4_step_mean(gen: Path, steps: int = 2000, law: str = "smc", opt: str = "-O2") -> float:
    """Mean Cortex-M4 instructions per fixed-point step on pzc_bench.c's triangle stream.

    Parameters
    ----------
    gen : path
        Folder of pzc_controller.c.
    steps : int
        Steps counted.
    law : str
        "smc" or "pid".
    opt : str
        Optimisation flag.

    Returns
    -------
    float
        Instructions per step, the mean (as callgrind's figure is).
    """
    rows = [tuple(r) for r in triangle_stream(steps)[0].tolist()]
    with tempfile.TemporaryDirectory() as tmp:
        core = M4Core(build_elf(gen, Path(tmp) / "pzc.elf", opt, ("fixed",)))
        return float(np.mean(run_stream(core, law, "fixed", rows)["counts"]))


def main(argv=None, prog: str = "python -m sim.verification.m4_cost") -> int:
    """Command line: print (and with --out write) `m4_report`'s JSON; returns the exit status."""
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument("--design", default="build/design.json")
    parser.add_argument("--gen", default=str(GENERATED), help="controller sources (default firmware_c/generated)")
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--fixed-only", action="store_true", help="leave the double flavour out (firmware_c/baseline has none)")
    parser.add_argument("--reference", choices=("bit-true", "host"), default="bit-true")
    parser.add_argument("--m4f", action="store_true", help="the Cortex-M4F hard-float image: fixed against float32")
    parser.add_argument("-o", "--out", help="write the JSON here too")
    args = parser.parse_args(argv)
    require(parser.prog, M4_CC)
    return run_cli(prog, lambda: _run(args))


def _run(args) -> int:
    design = read_design(args.design)
    if args.m4f:
        report = m4f_report(design, Path(args.gen), args.steps)
    else:
        report = m4_report(design, Path(args.gen), args.steps,
                           flavours=("fixed",) if args.fixed_only else ("fixed", "double"), reference=args.reference)
    text = json.dumps(report, indent=2) + "\n"
    if args.out:
        Path(args.out).write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
