"""Target verification (make verify): the firmware computes the bit-true model's integers on
every build and target that is available here, and runs clean under the sanitizers.

    python -m sim.verify --out build/verify [--random-steps N]

Two input streams go to vector files: the table2 closed-loop stream and a random and extreme
stream. The bit-true model's outputs are the expected ones; firmware_c/runner/pzc_runner.c,
built for each target, must reproduce them byte for byte. Results: build/verify/summary.json.

Checked: host builds (gcc and clang at -O0, -O2, -O3, -Os), PowerPC 603e and 32-bit ARM under
qemu-user, the AddressSanitizer/UBSan build, Frama-C EVA (x86_64 and x86_16), cppcheck's MISRA
addon and a bounded libFuzzer run. Cortex-M4 (qemu-system-arm) and AVR (simavr) are listed
under "not_run" until they are wired in.
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Wconversion", "-Wsign-conversion", "-Werror"]
NOT_RUN = ["cortex-m4 (qemu-system-arm mps2-an386)", "avr atmega328p (simavr)"]
# Linux user-mode cross targets: (compiler, flags, how to run a binary). binfmt_misc is not
# mounted here, so qemu is called explicitly.
CROSS = {
    "powerpc-603e-big-endian": ("powerpc-linux-gnu-gcc", ["-mcpu=603e", "-static", "-O2"], ["qemu-ppc-static", "-cpu", "603e"]),
    "arm-linux-gnueabihf": ("arm-linux-gnueabihf-gcc", ["-static", "-O2"], ["qemu-arm-static"]),
}


def expected_outputs(design: dict, records: np.ndarray, law: str = "smc") -> np.ndarray:
    """The runner's output file, as the bit-true model computes it (little-endian int32)."""
    from .bittrue import BitTruePid, BitTrueSmc

    model = (BitTrueSmc if law == "smc" else BitTruePid)(design["fixed_point"])
    rows = []
    for rec in records.tolist():
        code = model.step(*rec)
        words = model.words()
        rows.append([code, len(words), *words])
    return np.asarray(rows, dtype="<i4")


def build_runner(compiler: str, flags: list[str], gen: Path, out: Path) -> Path:
    cmd = [compiler, *STRICT, *flags, f"-I{ROOT / 'firmware_c'}", f"-I{gen}", "-o", str(out),
           str(ROOT / "firmware_c/runner/pzc_runner.c"), str(gen / "pzc_controller.c")]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0 or done.stderr:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{done.stderr}")
    return out


def sizes(compiler: str, flags: list[str], gen: Path, workdir: Path) -> dict:
    """text, data, bss of the controller object alone (size(1) in Berkeley format)."""
    obj = workdir / "pzc_controller.o"
    subprocess.run([compiler, *STRICT, *[f for f in flags if not f.startswith("-fsanitize")], "-c",
                    f"-I{ROOT / 'firmware_c'}", f"-I{gen}", "-o", str(obj), str(gen / "pzc_controller.c")], check=True)
    size_tool = compiler[:-3] + "size" if compiler.endswith("-gcc") else "size"  # the cross binutils' size
    text, data, bss = subprocess.run([size_tool, str(obj)], check=True, capture_output=True, text=True).stdout.splitlines()[1].split()[:3]
    return {"text": int(text), "data": int(data), "bss": int(bss)}


def run_target(runner: Path, streams: dict, workdir: Path, env=None, prefix=()) -> tuple[bool, int, str]:
    """Run every stream; (all bit-exact, vectors compared, first difference or sanitizer output)."""
    vectors = 0
    for name, (vec, law, expected) in streams.items():
        out = workdir / f"{runner.name}.{name}.out"
        done = subprocess.run([*prefix, str(runner), law, str(vec), str(out)], capture_output=True, text=True, env=env)
        if done.returncode != 0 or done.stderr:
            return False, vectors, f"{name}: exit {done.returncode}: {done.stderr[:2000]}"
        got = np.frombuffer(out.read_bytes(), dtype="<i4")
        if got.shape != expected.ravel().shape or not np.array_equal(got, expected.ravel()):
            width = expected.shape[1]
            rows = got.reshape(-1, width) if got.size % width == 0 else None
            first = int(np.argmax(np.any(rows != expected, axis=1))) if rows is not None and rows.shape == expected.shape else -1
            return False, vectors, f"{name}: output differs from the bit-true model (first step {first})"
        vectors += len(expected)
    return True, vectors, ""


def eva_alarms(gen: Path, machdep: str) -> int | None:
    """Alarms of Frama-C EVA on firmware_c/eva/pzc_eva.c + the step (None: frama-c missing)."""
    if not shutil.which("frama-c"):
        return None
    done = subprocess.run(["frama-c", "-eva", "-eva-auto-loop-unroll", "128", "-machdep", machdep,
                           f"-cpp-extra-args=-I{ROOT / 'firmware_c'} -I{gen}",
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


def run_fuzzer(gen: Path, out_dir: Path, seconds: int) -> dict:
    """libFuzzer (clang, ASan + UBSan, fatal) over the committed corpus for `seconds`."""
    if not shutil.which("clang"):
        return {"execs": None, "problem": "clang is not installed"}
    exe = out_dir / "pzc_fuzz"
    build = subprocess.run(["clang", "-g", "-O1", "-fsanitize=fuzzer,address,undefined", "-fno-sanitize-recover=all",
                            f"-I{ROOT / 'firmware_c'}", f"-I{gen}", "-o", str(exe),
                            str(ROOT / "firmware_c/fuzz/pzc_fuzz.c"), str(gen / "pzc_controller.c")], capture_output=True, text=True)
    if build.returncode != 0:
        return {"execs": None, "problem": build.stderr[-2000:]}
    corpus = out_dir / "fuzz_corpus"
    shutil.rmtree(corpus, ignore_errors=True)
    shutil.copytree(ROOT / "firmware_c/fuzz/corpus", corpus)
    done = subprocess.run([str(exe), f"-max_total_time={seconds}", "-print_final_stats=1", f"-artifact_prefix={out_dir}/",
                           str(corpus)], capture_output=True, text=True)
    execs = [int(line.split(":")[-1]) for line in done.stderr.splitlines() if "number_of_executed_units" in line]
    return {"execs": execs[0] if execs else None, "seconds": seconds, "finding": done.returncode != 0,
            **({"problem": done.stderr[-2000:]} if done.returncode != 0 else {})}


def verify(design: dict, gen: Path, out_dir: Path, random_steps: int = 200_000, log=print, fuzz_seconds: int = 60) -> dict:
    from .fast_loop import run_firmware_loop
    from .firmware import Firmware, FirmwareController
    from .scenario import load_scenario
    from .vectors import closed_loop_records, random_extreme_records, write_vectors

    out_dir.mkdir(parents=True, exist_ok=True)
    lib = out_dir / "libpzc_verify.so"
    subprocess.run(["gcc", *STRICT, "-O2", "-fPIC", "-shared", f"-I{ROOT / 'firmware_c'}", f"-I{gen}", "-o", str(lib),
                    str(gen / "pzc_controller.c"), str(gen / "pzc_controller_f64.c")], check=True)
    log("  vectors: table2 closed loop and random/extreme inputs")
    run = run_firmware_loop(load_scenario("table2"), FirmwareController(design, "smc", "fixed", Firmware(lib)))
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
        targets[name] = {"bit_exact": ok, "vectors": n, **sizes(cc, [opt], gen, out_dir), **({"problem": why} if why else {})}
        log(f"  {name}: {'bit-exact' if ok else 'FAILED ' + why} over {n} steps")
    for name, (cc, flags, prefix) in CROSS.items():
        if not (shutil.which(cc) and shutil.which(prefix[0])):
            targets[name] = {"bit_exact": False, "vectors": 0, "problem": f"{cc} or {prefix[0]} is not installed"}
            continue
        runner = build_runner(cc, flags, gen, out_dir / f"runner_{name}")
        ok, n, why = run_target(runner, streams, out_dir, prefix=prefix)
        targets[name] = {"bit_exact": ok, "vectors": n, **sizes(cc, flags, gen, out_dir), **({"problem": why} if why else {})}
        log(f"  {name}: {'bit-exact' if ok else 'FAILED ' + why} over {n} steps")
    sanitizer = {"built": False}
    san_flags = ["-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all"]
    try:
        runner = build_runner("gcc", san_flags, gen, out_dir / "runner_asan_ubsan")
        ok, n, why = run_target(runner, streams, out_dir, env={"ASAN_OPTIONS": "detect_leaks=1", "PATH": "/usr/bin:/bin"})
        sanitizer = {"built": True, "clean_and_bit_exact": ok, "vectors": n, **({"problem": why} if why else {})}
        log(f"  sanitizers (gcc {' '.join(san_flags)}): {'clean' if ok else 'FAILED ' + why}")
    except RuntimeError as err:
        sanitizer["problem"] = str(err)[:2000]
    eva = {md: eva_alarms(gen, md) for md in ("x86_64", "x86_16")}
    log(f"  Frama-C EVA alarms: {eva}")
    misra = misra_findings(gen)
    log(f"  cppcheck MISRA C:2012 findings: {misra['count']} {misra['by_rule']}")
    fuzz = run_fuzzer(gen, out_dir, fuzz_seconds) if fuzz_seconds > 0 else {"execs": 0, "skipped": True}
    log(f"  libFuzzer: {fuzz}")
    summary = {"targets": targets, "sanitizers": sanitizer, "not_run": NOT_RUN,
               "eva_alarms": eva, "misra_findings": misra["count"], "misra_by_rule": misra["by_rule"],
               "fuzz_execs": fuzz.get("execs"), "fuzz": fuzz}
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def main(argv=None) -> int:
    from design.pipeline import read_design

    parser = argparse.ArgumentParser(prog="python -m sim.verify")
    parser.add_argument("--design", default=str(ROOT / "build" / "design.json"))
    parser.add_argument("--firmware", default=str(ROOT / "firmware_c" / "generated"), help="generated sources")
    parser.add_argument("--out", default=str(ROOT / "build" / "verify"))
    parser.add_argument("--random-steps", type=int, default=200_000)
    parser.add_argument("--fuzz-seconds", type=int, default=60)
    args = parser.parse_args(argv)
    summary = verify(read_design(args.design), Path(args.firmware), Path(args.out), args.random_steps,
                     fuzz_seconds=args.fuzz_seconds)
    ok = (all(t["bit_exact"] for t in summary["targets"].values())
          and summary["sanitizers"].get("clean_and_bit_exact", False)
          and all(v == 0 for v in summary["eva_alarms"].values()) and not summary["fuzz"].get("finding"))
    print(json.dumps({k: v["bit_exact"] for k, v in summary["targets"].items()}))
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
