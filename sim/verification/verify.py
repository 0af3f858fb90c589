"""Target verification (make verify): the firmware computes the bit-true model's integers on
every build and target, and runs clean under the sanitizers.

    python -m sim.verification.verify --out build/verify [--random-steps N] [--fuzz-seconds S]

Two input streams go to vector files: the table2 closed-loop stream and a random and extreme
stream. The bit-true model's outputs are the expected ones; firmware_c/runner/pzc_runner.c,
built for each target, must reproduce them byte for byte. Results: build/verify/summary.json.

Checked: host builds (gcc and clang at -O0, -O2, -O3, -Os), PowerPC 603e and 32-bit ARM under
qemu-user, Cortex-M4 bare metal under qemu-system-arm (mps2-an386, files through semihosting;
once more with the Armv7E-M DSP target header pzc_fixed_armv7em.h, after its primitive check),
the 8-bit AVR under simavr (vectors in flash, outputs on the USART; a shortened set), the
AddressSanitizer/UBSan build, Frama-C EVA (x86_64 and x86_16), cppcheck's MISRA addon and a
bounded libFuzzer run.

The float32 flavour (targets named float32-*): firmware_c/runner/pzc_runner_f32.c against the
numpy float32 model (sim/verification/bittrue_f32.py), codes and state bit patterns, SMC and
PID over the same two streams (the references rounded to float32), every build with
-ffp-contract=off: host gcc and clang at -O0..-Os and at -O2 with FMA hardware (-march=haswell),
PowerPC 603e and 32-bit ARM hard float under qemu-user, and the Cortex-M4F hard-float build
(-mfpu=fpv4-sp-d16 -mfloat-abi=hard) under qemu-system-arm. `float32_without_the_rule` shows
what the rule prevents: the FMA build with contraction allowed, against the same model.
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np

from codegen.build import BuildError, CBuild
from codegen.generate import generate
from design.errors import run_cli
from design.fixed_point import FixedPointError
from design.pipeline import read_design
from design.spec import load_spec
from design.typed import Design
from sim.loop.closed_loop import scenario_for_design
from sim.loop.fast_loop import run_firmware_loop
from sim.loop.firmware import Firmware, FirmwareController
from sim.loop.plant_design import design_from_spec
from sim.loop.tuning import PID_KNOBS, SMC_KNOBS
from sim.plant.identification import identify_plant_record
from sim.plant.scenario import load_scenario
from sim.verification.bittrue import BitTruePid, BitTrueSmc
from sim.verification.bittrue_f32 import expected_outputs_f32, records_f32
from sim.verification.vectors import closed_loop_records, random_extreme_records, write_vectors

ROOT = Path(__file__).resolve().parents[2]
TIMEOUT_S = 900  # a hung simulator fails the target instead of blocking make verify
# Linux user-mode cross targets: (compiler, flags, how to run a binary). binfmt_misc is not
# mounted here, so qemu is called explicitly.
CROSS = {
    "powerpc-603e-big-endian": ("powerpc-linux-gnu-gcc", ["-mcpu=603e", "-static", "-O2"], ["qemu-ppc-static", "-cpu", "603e"]),
    "arm-linux-gnueabihf": ("arm-linux-gnueabihf-gcc", ["-static", "-O2"], ["qemu-arm-static"]),
}
# Cortex-M4 bare metal: newlib's semihosting crt0 (rdimon.specs) behind our own vector table and
# memory map; the FPU is not used by the fixed-point step, so the soft-float ABI is enough.
M4_DIR = ROOT / "firmware_c/targets/cortex-m4"
M4_CC = "arm-none-eabi-gcc"
M4_FLAGS = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=soft", "-O2"]
M4_LINK = ["--specs=rdimon.specs", f"-T{M4_DIR / 'mps2_an386.ld'}"]
M4_SOURCES = [ROOT / "firmware_c/runner/pzc_runner.c", M4_DIR / "pzc_startup_m4.c"]
# The same Cortex-M4 build with the Armv7E-M DSP target header (SMMLAR, SMMULR, QADD, QSUB), and
# the primitive check that compares each replacement with its rule under qemu.
ARMV7EM_HEADER = ROOT / "firmware_c/pzc_fixed_armv7em.h"
ARMV7EM_FLAGS = [*M4_FLAGS, f'-DPZC_FIXED_TARGET_HEADER="{ARMV7EM_HEADER.name}"']
ARMV7EM_CHECK = ROOT / "firmware_c/tests/pzc_fixed_armv7em_check.c"
# AVR: int is 16 bits; -Os and section garbage collection keep code and vectors in 32 KiB.
AVR_MCU = "atmega328p"
AVR_FLAGS = [f"-mmcu={AVR_MCU}", "-Os", "-ffunction-sections", "-fdata-sections"]
AVR_STEPS_PER_IMAGE = 1000
# Designs besides the default that the fuzzer also runs on: the structural extremes (1 and 50
# play operators, Ts = 50 and 200 us, a narrower word) ...
DESIGN_VARIANTS = {
    "1_play_Ts_200us": {"hysteresis_model": {"orders": "fixed", "play_operators": 1}, "sampling": {"sample_time_s": 2e-4}},
    "50_plays_Ts_50us": {"hysteresis_model": {"orders": "fixed", "play_operators": 50}, "sampling": {"sample_time_s": 5e-5}},
    "24_bit_words": {"fixed_point": {"word_bits": 24}},
}
GAIN_DRAWS = 2  # ... and gain sets drawn log-uniformly inside the tuner's bounds
# The float32 flavour: its runner, the rule's flag (no contraction to FMA), the Cortex-M4F
# hard-float build (the same startup, which enables the FPU, and newlib's v7e-m+fp/hard multilib).
F32_RUNNER = ROOT / "firmware_c/runner/pzc_runner_f32.c"
F32_CONTROLLER = "pzc_controller_f32.c"
F32_RULE = ["-ffp-contract=off"]
M4F_TARGET = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"]
M4F_FLAGS = [*M4F_TARGET, *F32_RULE, "-O2"]
M4F_SOURCES = [F32_RUNNER, M4_DIR / "pzc_startup_m4.c"]
FMA_HOST = ["-march=haswell"]  # x86-64 with FMA3: what contraction would use


def expected_outputs(design: Design, records: np.ndarray, law: str = "smc") -> np.ndarray:
    """The runner's output file, as the bit-true model computes it (little-endian int32)."""

    model = (BitTrueSmc if law == "smc" else BitTruePid)(design.fixed_point)
    rows = []
    for rec in records.tolist():
        code = model.step(*rec)
        words = model.words()
        rows.append([code, len(words), *words])
    return np.asarray(rows, dtype="<i4")


def build_runner(compiler: str, flags: list[str], gen: Path, out: Path, sources=(ROOT / "firmware_c/runner/pzc_runner.c",),
                 link=(), include=(), controller: str = "pzc_controller.c") -> Path:
    """Compile a runner with the strict flags (codegen.build); any warning is a BuildError."""
    return CBuild(compiler, tuple(flags), (*include, gen), link=tuple(link)).build([*sources, gen / controller], out)


def sizes(compiler: str, flags: list[str], gen: Path, workdir: Path, source: str = "pzc_controller.c") -> dict:
    """text, data, bss of one controller object alone (size(1) in Berkeley format)."""
    obj = Path(workdir) / (Path(source).stem + ".o")
    CBuild(compiler, tuple(f for f in flags if not f.startswith("-fsanitize")), (gen,)).build([Path(gen) / source], obj, "object")
    size_tool = compiler[:-3] + "size" if compiler.endswith("-gcc") else "size"  # the cross binutils' size
    text, data, bss = subprocess.run([size_tool, str(obj)], check=True, capture_output=True, text=True).stdout.splitlines()[1].split()[:3]
    return {"text": int(text), "data": int(data), "bss": int(bss)}


def tool_version(tool: str) -> str:
    """First line of `tool --version` (Debian's simavr has none: its package version instead)."""
    done = subprocess.run([tool, "--version"], capture_output=True, text=True)
    line = (done.stdout or "").strip().splitlines()
    if done.returncode == 0 and line:
        return line[0]
    pkg = subprocess.run(["dpkg-query", "-W", "-f=${Version}", tool], capture_output=True, text=True)
    return f"{tool} {pkg.stdout.strip()}" if pkg.returncode == 0 else f"{tool} (version unknown)"


def first_difference(got: np.ndarray, expected: np.ndarray) -> str:
    """Where an output stream first departs from the bit-true model's."""
    width = expected.shape[1]
    if got.size % width == 0 and got.size // width == len(expected):
        rows = got.reshape(-1, width)
        return f"output differs from the bit-true model (first step {int(np.argmax(np.any(rows != expected, axis=1)))})"
    return f"output differs from the bit-true model ({got.size} words, expected {expected.size})"


def user_mode(prefix=()):
    """Command line of a hosted runner, directly or under qemu-user."""
    return lambda runner, law, vec, out: [*prefix, str(runner), law, str(vec), str(out)]


def qemu_m4(elf, args):
    """Command line of a Cortex-M4 program under qemu-system-arm; argv and the files go through
    semihosting (qemu splits the option at commas, so arguments must not hold one)."""
    if any("," in a for a in args):
        raise ValueError(f"semihosting arguments cannot contain a comma: {args}")
    return ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
            "-semihosting-config", "enable=on,target=native," + ",".join(f"arg={a}" for a in args), "-kernel", str(elf)]


def semihosted_m4(runner, law, vec, out):
    """Command line of the Cortex-M4 runner under qemu-system-arm."""
    return qemu_m4(runner, ["pzc_runner", law, str(vec), str(out)])


def armv7em_replaced() -> list[str]:
    """The primitives pzc_fixed_armv7em.h replaces (its PZC_TARGET_<NAME> macros)."""
    return [f"pzc_{m.lower()}" for m in re.findall(r"^#define PZC_TARGET_(\w+)", ARMV7EM_HEADER.read_text(), re.MULTILINE)]


def armv7em_primitive_check(out_dir: Path) -> tuple[bool, int, str]:
    """Build and run firmware_c/tests/pzc_fixed_armv7em_check.c under qemu: (no mismatch, cases, output)."""
    elf = CBuild(M4_CC, tuple(ARMV7EM_FLAGS), link=tuple(M4_LINK)).build(
        [ARMV7EM_CHECK, M4_DIR / "pzc_startup_m4.c"], out_dir / "pzc_fixed_armv7em_check.elf")
    try:
        done = subprocess.run(qemu_m4(elf, ["check"]), capture_output=True, text=True, timeout=TIMEOUT_S, check=False)
    except subprocess.TimeoutExpired:
        return False, 0, f"primitive check: no result within {TIMEOUT_S} s"
    cases = re.search(r"^cases: (\d+)$", done.stdout, re.MULTILINE)
    ok = done.returncode == 0 and cases is not None and re.search(r"^mismatches: 0$", done.stdout, re.MULTILINE) is not None
    why = "" if ok else f"primitive check: exit {done.returncode}: {(done.stdout + done.stderr)[-2000:]}"
    return ok, int(cases[1]) if cases else 0, why


def run_target(runner: Path, streams: dict, workdir: Path, env=None, prefix=(), command=None) -> tuple[bool, int, str]:
    """Run every stream; (all bit-exact, vectors compared, first difference or sanitizer output)."""
    command = command or user_mode(prefix)
    vectors = 0
    for name, (vec, law, expected) in streams.items():
        out = workdir / f"{runner.name}.{name}.out"
        out.unlink(missing_ok=True)
        try:
            done = subprocess.run(command(runner, law, vec, out), capture_output=True, text=True, env=env, timeout=TIMEOUT_S)
        except subprocess.TimeoutExpired:
            return False, vectors, f"{name}: no result within {TIMEOUT_S} s"
        if done.returncode != 0 or done.stderr or not out.exists():
            return False, vectors, f"{name}: exit {done.returncode}: {done.stderr[:2000]}"
        got = np.frombuffer(out.read_bytes(), dtype="<i4")
        if not np.array_equal(got, expected.ravel()):
            return False, vectors, f"{name}: {first_difference(got, expected)}"
        vectors += len(expected)
    return True, vectors, ""


def avr_vector_header(records: np.ndarray, start_words=None) -> str:
    """C source of pzc_vectors_avr.h: the records in flash (PROGMEM), as 32-bit long literals,
    and, for a run that does not start at init, the state words to start from (export order)."""
    def literal(v: int) -> str:
        return "(-2147483647L - 1L)" if v == -2**31 else f"{v}L"

    rows = ",\n".join("    {" + ", ".join(literal(int(v)) for v in rec) + "}" for rec in records)
    text = ("/* Written by sim/verification/verify.py: input records for pzc_runner_avr.c. */\n"
            f"#define PZC_AVR_STEPS {len(records)}u\n"
            f"static const int32_t pzc_avr_records[PZC_AVR_STEPS][5] PROGMEM = {{\n{rows}\n}};\n")
    if start_words is not None:
        words = ", ".join(literal(int(v)) for v in start_words)
        text += ("#define PZC_AVR_START_WORDS 1\n"
                 f"static const int32_t pzc_avr_start[{len(start_words)}] PROGMEM = {{{words}}};\n")
    return text


ANSI = re.compile(r"\x1b\[[0-9;]*m")


def parse_avr_uart(text: str) -> np.ndarray:
    """The runner's USART lines as simavr prints them (coloured, a newline shown as '.') ->
    one flat int32 array like a runner's output file; ValueError if the END line is missing."""
    words: list[int] = []
    for line in ANSI.sub("", text).splitlines():
        line = line.strip().rstrip(".")
        if line == "END":
            return np.asarray(words, dtype=np.int64).astype("<i4")
        tokens = line.split()
        if tokens and all(len(t) == 8 and all(c in "0123456789abcdef" for c in t) for t in tokens):
            words += [int(t, 16) - (1 << 32) * (int(t, 16) >> 31) for t in tokens]
    raise ValueError("the AVR runner did not reach its END line")


def avr_segments(design: Design, records: dict, table2_expected: np.ndarray, steps: int = AVR_STEPS_PER_IMAGE) -> dict:
    """The shortened AVR vector set, one flash image per segment: {name: (records, start words
    or None for init, expected outputs)}. Table2 windows: its start, from init, and three
    stretches where the stage makes contact (once per 1 s period, 0.35 s in), early, midway and
    at the end, each started from the bit-true model's state before it and checked against the
    model's outputs over the whole stream. Random and extreme: four blocks, each from init."""
    segments = {}
    for k0 in (0, 3_500, 403_500, 743_500):
        if k0 + steps <= len(records["table2"]):
            start = None if k0 == 0 else table2_expected[k0 - 1, 2:]
            segments[f"table2@{k0}"] = (records["table2"][k0:k0 + steps], start, table2_expected[k0:k0 + steps])
    random = records["random"]
    for i in range(min(4, len(random) // steps)):
        rec = random[i * steps:(i + 1) * steps]
        segments[f"random{i}"] = (rec, None, expected_outputs(design, rec))
    return segments


def run_avr(gen: Path, segments: dict, workdir: Path) -> tuple[bool, int, str]:
    """Build one AVR image per segment, run it under simavr, compare with the expected outputs."""
    vectors = 0
    for name, (rec, start_words, expected) in segments.items():
        inc = workdir / f"avr_{name.replace('@', '_at_')}"
        inc.mkdir(exist_ok=True)
        (inc / "pzc_vectors_avr.h").write_text(avr_vector_header(rec, start_words))
        elf = build_runner("avr-gcc", AVR_FLAGS, gen, inc / "pzc_runner_avr.elf", link=["-Wl,--gc-sections"], include=[inc],
                           sources=[ROOT / "firmware_c/targets/avr/pzc_runner_avr.c"])
        try:
            done = subprocess.run(["simavr", "-m", AVR_MCU, "-f", "16000000", str(elf)], capture_output=True, text=True,
                                  timeout=TIMEOUT_S)
            got = parse_avr_uart(done.stdout + done.stderr)
        except (subprocess.TimeoutExpired, ValueError) as err:
            return False, vectors, f"{name}: {err}"
        if not np.array_equal(got, expected.ravel()):
            return False, vectors, f"{name}: {first_difference(got, expected)}"
        vectors += len(rec)
    return True, vectors, ""


def eva_alarms(gen: Path, machdep: str) -> int | None:
    """Alarms of Frama-C EVA on firmware_c/eva/pzc_eva.c + the step (None: frama-c missing)."""
    if not shutil.which("frama-c"):
        return None
    done = subprocess.run(["frama-c", "-eva", "-eva-auto-loop-unroll", "128", "-machdep", machdep,
                           f"-cpp-extra-args=-I{ROOT / 'firmware_c'} -I{gen} -DPZC_SELECT_VOLATILE=",
                           str(ROOT / "firmware_c/eva/pzc_eva.c"), str(gen / "pzc_controller.c")],
                          capture_output=True, text=True)
    text = done.stdout + done.stderr
    for line in text.splitlines():
        if "alarms generated by the analysis" in line or "alarm generated by the analysis" in line:
            return int(line.split()[0])
    raise RuntimeError(f"frama-c gave no alarm summary ({machdep}):\n{text[-2000:]}")


def misra_findings(gen: Path) -> dict:
    """cppcheck's misra addon on the generated step and the runtime header, counted by rule."""
    if not shutil.which("cppcheck"):
        return {"count": None, "by_rule": {}}
    done = subprocess.run(["cppcheck", "--addon=misra", "--std=c99", "--quiet", f"-I{ROOT / 'firmware_c'}", f"-I{gen}",
                           str(gen / "pzc_controller.c")], capture_output=True, text=True)
    rules: dict[str, int] = {}
    for line in done.stderr.splitlines():
        if "misra-c2012-" in line:
            rule = line.split("misra-c2012-")[1].split("]")[0]
            rules[rule] = rules.get(rule, 0) + 1
    return {"count": sum(rules.values()), "by_rule": dict(sorted(rules.items(), key=lambda kv: -kv[1]))}


def run_fuzzer(gen: Path, out_dir: Path, seconds: int | None = None, *, runs: int | None = None, seed: int | None = None,
               corpus: Path | None = ROOT / "firmware_c/fuzz/corpus") -> dict:
    """libFuzzer (clang, ASan + UBSan, fatal) for `seconds` (-max_total_time) or for `runs` inputs
    (-runs; with a `seed`, the same run again: the harness's states are static and the build is
    not PIE, so no address varies), from a copy of `corpus` (None: empty). Returns execs, seconds
    (wall clock), execs_per_s, seed, finding, and on a finding problem and artifact."""
    if (seconds is None) == (runs is None):
        raise ValueError("run_fuzzer: give either seconds or runs")
    if not shutil.which("clang"):
        return {"execs": None, "problem": "clang is not installed"}
    out_dir.mkdir(parents=True, exist_ok=True)
    exe = out_dir / "pzc_fuzz"
    # -O2: about 1.7 times the executions per second of -O1 (firmware_c/README.md, Fuzzing). Not
    # strict: the harness is built by clang alone, and gcc's -Wtype-limits flags its range checks.
    fuzz_build = CBuild("clang", ("-g", "-O2", "-fno-pie", "-no-pie", "-fsanitize=fuzzer,address,undefined",
                                  "-fno-sanitize-recover=all"), (gen,), strict=False)
    try:
        fuzz_build.build([ROOT / "firmware_c/fuzz/pzc_fuzz.c", gen / "pzc_controller.c"], exe)
    except BuildError as err:
        return {"execs": None, "problem": str(err)[-2000:]}
    work = out_dir / "fuzz_corpus"
    shutil.rmtree(work, ignore_errors=True)
    if corpus is None:
        work.mkdir()
    else:
        shutil.copytree(corpus, work)
    limit = [f"-max_total_time={seconds}"] if runs is None else [f"-runs={runs}"]
    log = out_dir / "pzc_fuzz.log"
    started = time.monotonic()
    with log.open("w") as sink:
        done = subprocess.run([str(exe), *limit, *([f"-seed={seed}"] if seed is not None else []), "-print_final_stats=1",
                               f"-artifact_prefix={out_dir}/", str(work)], stdout=sink, stderr=subprocess.STDOUT)
    elapsed = time.monotonic() - started
    text = log.read_text(errors="replace")
    execs = re.findall(r"stat::number_of_executed_units: *(\d+)", text)
    used_seed = re.findall(r"INFO: Seed: (\d+)", text)
    artifact = re.findall(r"Test unit written to (\S+)", text)
    result = {"execs": int(execs[0]) if execs else None, "seconds": round(elapsed, 1),
              "execs_per_s": round(int(execs[0]) / elapsed) if execs else None,
              "seed": int(used_seed[0]) if used_seed else seed, **({"runs": runs} if runs is not None else {}),
              "finding": done.returncode != 0}
    if done.returncode != 0:  # the report from its first line on (the input's bytes follow it)
        first = re.search(r"^.*(runtime error:|ERROR:)", text, re.M)
        result.update(problem=text[first.start():][:2000] if first else text[-2000:], **({"artifact": artifact[0]} if artifact else {}))
    return result


def gain_draw(rng) -> dict:
    """A spec override with every SMC and PID gain drawn log-uniformly inside its tuning bounds."""

    sections: dict = {}
    for knob in (*SMC_KNOBS, *PID_KNOBS):
        sections.setdefault(knob.section, {})[knob.key] = float(np.exp(rng.uniform(np.log(knob.low), np.log(knob.high))))
    return sections


def fuzz_designs(out_dir: Path, seconds: int, log=print, draws: int = GAIN_DRAWS, seed: int = 0) -> dict:
    """The fuzzer on the design variants and on `draws` gain sets, `seconds` each. A draw the
    fixed-point design refuses (a range that does not fit, say) is outside the legal ranges:
    it is counted and replaced."""

    base = load_spec("default")
    model = identify_plant_record(base)
    designs = {}
    for name, override in DESIGN_VARIANTS.items():
        spec = base.replace(**override)  # a structural change: identify its own PI model
        designs[name] = design_from_spec(spec, identify_plant_record(spec))
    rng, refused, gains = np.random.default_rng(seed), 0, {}
    while len(gains) < draws and refused < 20 * draws:
        override = gain_draw(rng)
        try:
            designs[f"gains_{len(gains)}"] = design_from_spec(base.replace(**override), model)
            gains[f"gains_{len(gains)}"] = override
        except FixedPointError:
            refused += 1
    runs = {}
    for name, design in designs.items():
        work = out_dir / f"fuzz_{name}"
        generate(design, work / "gen")
        runs[name] = {**run_fuzzer(work / "gen", work, seconds), **({"spec": gains[name]} if name in gains else {})}
        log(f"  libFuzzer on design {name}: execs {runs[name]['execs']}, finding {runs[name].get('finding')}")
    if refused:
        log(f"  ({refused} gain draws refused by the fixed-point design and replaced)")
    return runs


def bare_metal_target(name: str, tools: list[str], compiler: str, flags: list[str], gen: Path, out_dir: Path, run, log) -> dict:
    """One simulated target's summary entry: run() -> (bit-exact, vectors, problem)."""
    missing = [t for t in tools if not shutil.which(t)]
    if missing:
        return {"bit_exact": False, "vectors": 0, "problem": f"not installed: {', '.join(missing)}"}
    ok, n, why = run()
    log(f"  {name} ({compiler} {' '.join(flags)}): {'bit-exact' if ok else 'FAILED ' + why} over {n} steps")
    return {"bit_exact": ok, "vectors": n, **sizes(compiler, flags, gen, out_dir),
            "toolchain": [tool_version(t) for t in tools], **({"problem": why} if why else {})}


def float32_streams(design: Design, records: dict, out_dir: Path, log=print) -> dict:
    """The float32 runner's vector files and the model's expected outputs, SMC and PID.

    Parameters
    ----------
    design : Design
        The typed design.
    records : dict
        Stream name -> Q-format records (make verify's table2 and random streams).
    out_dir : path
        Where the vector files go.
    log : callable
        Progress lines.

    Returns
    -------
    dict
        "<stream>-<law>" -> (vector file, law, expected int32 output words), as `run_target` takes.
    """
    streams = {}
    for name, rec in records.items():
        vec = write_vectors(Path(out_dir) / f"{name}_f32.vec", records_f32(design, rec))
        for law in ("smc", "pid"):
            log(f"  expected float32 outputs from the numpy model: {name}, {law} ({len(rec)} steps)")
            streams[f"{name}-{law}"] = (vec, law, expected_outputs_f32(design, rec, law))
    return streams


def float32_target(compiler: str, flags: list[str], gen: Path, out: Path, streams: dict, workdir: Path, prefix=(),
                   command=None, link=(), sources=(F32_RUNNER,), tools=()) -> dict:
    """One float32 target's summary entry: the runner built and run over every stream.

    Parameters
    ----------
    compiler : str
        The C compiler.
    flags : list of str
        Target and optimisation flags (the rule's -ffp-contract=off among them).
    gen : path
        The generated sources.
    out : path
        The runner to build.
    streams : dict
        `float32_streams`' result.
    workdir : path
        Where the outputs go.
    prefix : sequence of str
        An emulator to run a hosted runner under (qemu-user).
    command : callable, optional
        The command line of a run instead (`semihosted_m4`).
    link : sequence of str
        Link flags.
    sources : sequence of path
        The runner's own sources.
    tools : sequence of str
        Tools the target needs beyond the compiler (the entry says which are missing).

    Returns
    -------
    dict
        bit_exact, vectors (steps compared, over all streams and both laws), flavour, flags, the
        controller object's sizes (bytes), toolchain, and the first difference as problem.
    """
    missing = [t for t in (compiler, *tools) if not shutil.which(t)]
    if missing:
        return {"bit_exact": False, "vectors": 0, "flavour": "float32", "problem": f"not installed: {', '.join(missing)}"}
    try:
        runner = build_runner(compiler, flags, gen, out, sources=sources, link=link, controller=F32_CONTROLLER)
    except BuildError as err:
        return {"bit_exact": False, "vectors": 0, "flavour": "float32", "problem": str(err)[:2000]}
    ok, n, why = run_target(runner, streams, workdir, prefix=prefix, command=command)
    return {"bit_exact": ok, "vectors": n, "flavour": "float32", "flags": " ".join(flags),
            **sizes(compiler, flags, gen, workdir, F32_CONTROLLER), "toolchain": [tool_version(t) for t in (compiler, *tools)],
            **({"problem": why} if why else {})}


def float32_targets(design: Design, gen: Path, out_dir: Path, records: dict, log=print, host_opts=("-O0", "-O2", "-O3", "-Os"),
                    cross: bool = True, m4f: bool = True) -> tuple[dict, dict]:
    """The float32 flavour on every target, bit for bit against the numpy float32 model.

    Parameters
    ----------
    design : Design
        The typed design.
    gen : path
        The generated sources (pzc_controller_f32.c).
    out_dir : path
        Work folder.
    records : dict
        Stream name -> Q-format records.
    log : callable
        Progress lines.
    host_opts : tuple of str
        Optimisation levels of the host gcc and clang builds.
    cross : bool
        Also PowerPC 603e and 32-bit ARM under qemu-user.
    m4f : bool
        Also the Cortex-M4F hard-float build under qemu-system-arm.

    Returns
    -------
    tuple of dict
        (targets: name -> `float32_target` entry; without_the_rule: the FMA host build with
        contraction allowed, -ffp-contract=fast, against the same model, and what differs).
    """
    streams = float32_streams(design, records, out_dir, log)
    targets = {}

    def record(name, entry):
        targets[name] = entry
        log(f"  {name}: {'bit-exact' if entry['bit_exact'] else 'FAILED ' + entry.get('problem', '')} over {entry['vectors']} steps")

    builds = [(cc, [opt]) for cc in ("gcc", "clang") if shutil.which(cc) for opt in host_opts]
    builds += [(cc, ["-O2", *FMA_HOST]) for cc in ("gcc", "clang") if shutil.which(cc)]
    for cc, flags in builds:
        name = f"float32-host-x86_64-{cc}{''.join(flags).replace('-march=', '-')}"
        record(name, float32_target(cc, [*flags, *F32_RULE], gen, out_dir / f"runner_f32_{cc}{''.join(flags)}", streams, out_dir))
    if cross:
        for name, (cc, flags, prefix) in CROSS.items():
            record(f"float32-{name}", float32_target(cc, [*flags, *F32_RULE], gen, out_dir / f"runner_f32_{name}", streams, out_dir,
                                                     prefix=prefix, tools=(prefix[0],)))
    if m4f:
        record("float32-cortex-m4f-mps2-an386", float32_target(
            M4_CC, M4F_FLAGS, gen, out_dir / "runner_f32_cortex-m4f.elf", streams, out_dir, command=semihosted_m4,
            link=M4_LINK, sources=M4F_SOURCES, tools=("qemu-system-arm",)))
    without = {}
    if shutil.which("gcc"):
        flags = ["-O2", *FMA_HOST, "-ffp-contract=fast"]
        entry = float32_target("gcc", flags, gen, out_dir / "runner_f32_gcc_contracted", streams, out_dir)
        without = {"flags": " ".join(flags), "bit_exact": entry["bit_exact"], "vectors": entry["vectors"],
                   "problem": entry.get("problem", ""),
                   "why": "with contraction allowed gcc fuses a product and the sum it enters into one FMA "
                          "(vfmadd: one rounding instead of two), so the dots' bits depart from the model; "
                          "the rule (-ffp-contract=off) is what makes the float32 flavour bit-true"}
        log(f"  float32 without the rule (gcc {' '.join(flags)}): {'bit-exact' if entry['bit_exact'] else 'differs: ' + entry.get('problem', '')}")
    return targets, without


def verify(design: Design, gen: Path, out_dir: Path, random_steps: int = 200_000, log=print, fuzz_seconds: int = 60,
           fuzz_variants: bool = True) -> dict:
    out_dir.mkdir(parents=True, exist_ok=True)
    lib = out_dir / "libpzc_verify.so"
    CBuild("gcc", ("-O2",), (gen,)).build([gen / "pzc_controller.c", gen / "pzc_controller_f64.c"], lib, "shared")
    log("  vectors: table2 closed loop and random/extreme inputs")
    table2 = scenario_for_design(load_scenario("table2"), design)  # at the design's sample time and converters
    run = run_firmware_loop(table2, FirmwareController(design, "smc", "fixed", Firmware(lib)))
    records = {"table2": closed_loop_records(run, design), "random": random_extreme_records(design, random_steps, seed=6)}
    streams = {}
    for name, rec in records.items():
        vec = write_vectors(out_dir / f"{name}.vec", rec)
        log(f"  expected outputs from the bit-true model: {name} ({len(rec)} steps)")
        streams[name] = (vec, "smc", expected_outputs(design, rec))
    targets = {}
    builds = [(cc, opt) for cc in ("gcc", "clang") if shutil.which(cc) for opt in ("-O0", "-O2", "-O3", "-Os")]
    for cc, opt in builds:
        name = f"host-x86_64-{cc}{opt}"
        runner = build_runner(cc, [opt], gen, out_dir / f"runner_{cc}{opt}")
        ok, n, why = run_target(runner, streams, out_dir)
        targets[name] = {"bit_exact": ok, "vectors": n, **sizes(cc, [opt], gen, out_dir), "toolchain": [tool_version(cc)],
                         **({"problem": why} if why else {})}
        log(f"  {name}: {'bit-exact' if ok else 'FAILED ' + why} over {n} steps")
    for name, (cc, flags, prefix) in CROSS.items():
        if not (shutil.which(cc) and shutil.which(prefix[0])):
            targets[name] = {"bit_exact": False, "vectors": 0, "problem": f"{cc} or {prefix[0]} is not installed"}
            continue
        runner = build_runner(cc, flags, gen, out_dir / f"runner_{name}")
        ok, n, why = run_target(runner, streams, out_dir, prefix=prefix)
        targets[name] = {"bit_exact": ok, "vectors": n, **sizes(cc, flags, gen, out_dir),
                         "toolchain": [tool_version(cc), tool_version(prefix[0])], **({"problem": why} if why else {})}
        log(f"  {name}: {'bit-exact' if ok else 'FAILED ' + why} over {n} steps")
    constant = ["-O2", "-DPZC_CALIBRATION_CONSTANT"]  # the design's block folded in as constants
    ok, n, why = run_target(build_runner("gcc", constant, gen, out_dir / "runner_gcc_constant"), streams, out_dir)
    targets["host-x86_64-gcc-O2-calibration-constant"] = {
        "bit_exact": ok, "vectors": n, **sizes("gcc", constant, gen, out_dir), "toolchain": [tool_version("gcc")],
        **({"problem": why} if why else {})}
    log(f"  host-x86_64-gcc-O2-calibration-constant: {'bit-exact' if ok else 'FAILED ' + why} over {n} steps")
    m4_constant = [*M4_FLAGS, "-DPZC_CALIBRATION_CONSTANT"]
    targets["cortex-m4-mps2-an386-calibration-constant"] = bare_metal_target(
        "cortex-m4-mps2-an386-calibration-constant", [M4_CC, "qemu-system-arm"], M4_CC, m4_constant, gen, out_dir,
        lambda: run_target(build_runner(M4_CC, m4_constant, gen, out_dir / "runner_cortex-m4-constant.elf", link=M4_LINK,
                                        sources=M4_SOURCES), streams, out_dir, command=semihosted_m4), log)
    targets["cortex-m4-mps2-an386"] = bare_metal_target(
        "cortex-m4-mps2-an386", [M4_CC, "qemu-system-arm"], M4_CC, M4_FLAGS, gen, out_dir,
        lambda: run_target(build_runner(M4_CC, M4_FLAGS, gen, out_dir / "runner_cortex-m4.elf", link=M4_LINK,
                                        sources=M4_SOURCES), streams, out_dir, command=semihosted_m4), log)

    check = {}

    def armv7em():  # the primitive check first: a mismatch there fails the target
        ok, check["primitive_check_cases"], why = armv7em_primitive_check(out_dir)
        log(f"  pzc_fixed_armv7em.h primitive check under qemu: {check['primitive_check_cases']} cases, "
            f"{'no mismatch' if ok else 'FAILED'}")
        return run_target(build_runner(M4_CC, ARMV7EM_FLAGS, gen, out_dir / "runner_cortex-m4-armv7em.elf", link=M4_LINK,
                                       sources=M4_SOURCES), streams, out_dir, command=semihosted_m4) if ok else (False, 0, why)
    targets["cortex-m4-mps2-an386-armv7em"] = {**bare_metal_target(
        "cortex-m4-mps2-an386-armv7em", [M4_CC, "qemu-system-arm"], M4_CC, ARMV7EM_FLAGS, gen, out_dir, armv7em, log),
        "replaced_primitives": armv7em_replaced(), **check}
    targets[f"avr-{AVR_MCU}"] = bare_metal_target(
        f"avr-{AVR_MCU}", ["avr-gcc", "simavr"], "avr-gcc", AVR_FLAGS, gen, out_dir,
        lambda: run_avr(gen, avr_segments(design, records, streams["table2"][2]), out_dir), log)
    float32, float32_without_rule = float32_targets(design, gen, out_dir, records, log)
    targets.update(float32)
    sanitizer = {"built": False}
    san_flags = ["-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all"]
    try:
        runner = build_runner("gcc", san_flags, gen, out_dir / "runner_asan_ubsan")
        ok, n, why = run_target(runner, streams, out_dir, env={"ASAN_OPTIONS": "detect_leaks=1", "PATH": "/usr/bin:/bin"})
        sanitizer = {"built": True, "clean_and_bit_exact": ok, "vectors": n, **({"problem": why} if why else {})}
        log(f"  sanitizers (gcc {' '.join(san_flags)}): {'clean' if ok else 'FAILED ' + why}")
    except BuildError as err:
        sanitizer["problem"] = str(err)[:2000]
    eva = {md: eva_alarms(gen, md) for md in ("x86_64", "x86_16")}
    log(f"  Frama-C EVA alarms: {eva}")
    misra = misra_findings(gen)
    log(f"  cppcheck MISRA C:2012 findings: {misra['count']} {misra['by_rule']}")
    fuzz = run_fuzzer(gen, out_dir, fuzz_seconds) if fuzz_seconds > 0 else {"execs": 0, "skipped": True}
    log(f"  libFuzzer on the default design: {fuzz}")
    variants = fuzz_designs(out_dir, max(1, fuzz_seconds // 6), log) if fuzz_seconds > 0 and fuzz_variants else {}
    fuzz = {"default_design": fuzz, "other_designs": variants,
            "finding": bool(fuzz.get("finding")) or any(r.get("finding") for r in variants.values()),
            "execs": None if any(r.get("execs") is None for r in (fuzz, *variants.values()))
            else fuzz["execs"] + sum(r["execs"] for r in variants.values())}
    analysers = {t: tool_version(t) for t in ("frama-c", "cppcheck", "clang") if shutil.which(t)}
    summary = {"targets": targets, "sanitizers": sanitizer, "analysers": analysers,
               "eva_alarms": eva, "misra_findings": misra["count"], "misra_by_rule": misra["by_rule"],
               "fuzz_execs": fuzz["execs"], "fuzz": fuzz, "float32_without_the_rule": float32_without_rule}
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def failed_checks(summary: dict, fuzz_expected: bool = True) -> list[str]:
    """What in a summary falls short of the issue's targets (empty: all passed)."""
    failures = [f"{name}: {t.get('problem', 'not bit-exact')}" for name, t in summary["targets"].items() if not t["bit_exact"]]
    if not summary["sanitizers"].get("clean_and_bit_exact", False):
        failures.append(f"sanitizers: {summary['sanitizers'].get('problem', 'not run')}")
    failures += [f"EVA ({md}): " + ("frama-c is not installed" if n is None else f"{n} alarms")
                 for md, n in summary["eva_alarms"].items() if n != 0]
    if summary["misra_findings"] is None:
        failures.append("MISRA: cppcheck is not installed")
    if summary["fuzz"].get("finding") or (fuzz_expected and summary["fuzz_execs"] is None):
        problems = [r.get("problem", "") for r in (summary["fuzz"]["default_design"], *summary["fuzz"]["other_designs"].values())]
        failures.append(f"fuzzing: {' '.join(p for p in problems if p)[:1000] or 'no run'}")
    return failures


def main(argv=None, prog: str = "python -m sim.verification.verify") -> int:
    parser = argparse.ArgumentParser(prog=prog)
    parser.add_argument("--design", default=str(ROOT / "build" / "design.json"))
    parser.add_argument("--firmware", default=str(ROOT / "firmware_c" / "generated"), help="generated sources")
    parser.add_argument("-o", "--out", default=str(ROOT / "build" / "verify"))
    parser.add_argument("--random-steps", type=int, default=200_000)
    parser.add_argument("--fuzz-seconds", type=int, default=60)
    parser.add_argument("--no-fuzz-variants", action="store_true",
                        help="fuzz this design only, not the structural variants and gain draws of the default spec")
    args = parser.parse_args(argv)
    return run_cli(prog, lambda: _run(args))


def _run(args) -> int:
    summary = verify(read_design(args.design), Path(args.firmware), Path(args.out), args.random_steps,
                     fuzz_seconds=args.fuzz_seconds, fuzz_variants=not args.no_fuzz_variants)
    failures = failed_checks(summary, fuzz_expected=args.fuzz_seconds > 0)
    print(json.dumps({k: v["bit_exact"] for k, v in summary["targets"].items()}))
    for failure in failures:
        print(f"verify: FAILED: {failure}")
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
