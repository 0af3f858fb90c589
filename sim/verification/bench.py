"""Benchmarks (make bench): results go to JSON files, never into timed unit tests.

plant.json: open-loop plant steps per second on the table2 scenario, for the compiled batch
run and for the per-sample API a closed-loop harness uses, and, in the same run, the same
plant stepped by solve_ivp once per sample (on a shorter stretch; the rate is per step).
closed_loop.json: the controllers in the loop, side by side, and the 75 s table2 run.
firmware.json: callgrind instructions per step against the play count, and the worst case:
instructions of every single step over the random and extreme stream, max / median; the
Cortex-M4 instructions per step (executed in Unicorn, sim/verification/m4_cost.py) beside the
x86-64 figures; the same for the frozen firmware_c/baseline/, and the goals as data; the
float32 flavour against the fixed one on the Cortex-M4F (hard float, `cortex_m4f_float32`) and
on x86-64 (callgrind, `x86_64_float32`), each pair built with the same compiler and -O2.
identification.json: wall time of `identify` with order selection (every candidate validated)
on the shipped 8,000-sample record and on the plant's 100,000-sample record, best of 3.
"""
from __future__ import annotations

import argparse
import json
import platform
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from codegen.build import FP_FLAGS, CBuild
from codegen.generate import generate
from design.errors import run_cli
from design.laws import SmcFloat
from design.pi_selection import identify_by_validation
from design.records import read_record
from design.pipeline import read_design
from design.spec import load_spec
from sim.loop.closed_loop import run_closed_loop
from sim.loop.fast_loop import run_firmware_loop
from sim.loop.firmware import Firmware, FirmwareController
from sim.loop.plant_design import design_from_spec
from sim.plant.identification import identify_plant_record, record_arrays
from sim.plant.ivp_reference import IvpPlant
from sim.plant.model import Plant
from sim.plant.scenario import load_scenario
from sim.plant.signals import excitation_voltage, sample_times
from sim.verification.bittrue import BitTrueController
from sim.verification.m4_cost import ARMV7EM, BASELINE, GENERATED, m4_report, m4_step_mean, m4f_report
from sim.verification.tools import require
from sim.verification.vectors import random_extreme_records, write_vectors
from sim.verification.verify import build_runner

# The build that folds the design's calibration block into the step as constants (pzc_controller.c).
CALIBRATION_CONSTANT = ("-DPZC_CALIBRATION_CONSTANT",)

def _rate(steps, fn, repeats=3):
    best = min(_timed(fn) for _ in range(repeats))
    return steps / best, best


def _timed(fn):
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def bench_plant(ivp_steps: int = 2000) -> dict:
    scenario = load_scenario("table2")
    volts = excitation_voltage(scenario, sample_times(scenario))
    plant = Plant(scenario)
    plant.run_voltages(volts[:100])  # compile outside the timing

    def batch():
        plant.reset()
        plant.run_voltages(volts)

    n_api = 100_000

    def per_sample():
        plant.reset()
        for v in volts[:n_api]:
            plant.apply_voltage(v)

    batch_rate, batch_s = _rate(len(volts), batch)
    api_rate, _ = _rate(n_api, per_sample)
    plant.reset()
    run = plant.run_voltages(volts[:ivp_steps])
    ivp = IvpPlant(scenario)
    ivp_rate, _ = _rate(ivp_steps, lambda: ivp.run(run["position"][0], 0.0, run["hysteresis"][1:], run["temperature"][:-1]), 1)
    return {
        "scenario": "table2", "steps": len(volts),
        "batch_steps_per_s": round(batch_rate), "batch_wall_s_for_75s_run": round(batch_s, 3),
        "per_sample_api_steps_per_s": round(api_rate),
        "solve_ivp_steps_per_s": round(ivp_rate, 1), "solve_ivp_steps_measured": ivp_steps,
        "speedup_batch_vs_solve_ivp": round(batch_rate / ivp_rate),
        "target_steps_per_s": 150_000,
        "machine": platform.machine(), "python": platform.python_version(),
    }


def bench_closed_loop(design_path: str = "build/design.json", library: str = "build/libpzc.so", sample_s: float = 5.0) -> dict:
    """The 75 s table2 run with the C firmware in the loop (compiled loop), and steps/s of the
    C library, the bit-true model and the float reference measured side by side in one run."""


    design = read_design(design_path)
    fw = Firmware(library)
    table2 = load_scenario("table2")
    short = table2.replace(run={"duration_s": sample_s})
    run_firmware_loop(short.replace(run={"duration_s": 0.01}), FirmwareController(design, "smc", "fixed", fw))  # compile
    full_s = min(_timed(lambda: run_firmware_loop(table2, FirmwareController(design, "smc", "fixed", fw))) for _ in range(2))
    rates = {}
    for name, make in (("c_library_compiled_loop", lambda: None),
                       ("c_library_python_harness", lambda: FirmwareController(design, "smc", "fixed", fw)),
                       ("bit_true_model", lambda: BitTrueController(design, "smc")),
                       ("float_reference", lambda: SmcFloat(design))):
        if name == "c_library_compiled_loop":
            wall = _timed(lambda: run_firmware_loop(short, FirmwareController(design, "smc", "fixed", fw)))
        else:
            wall = _timed(lambda: run_closed_loop(short, make(), progress=False))
        rates[name] = round(short.steps / wall)
    return {"scenario": "table2", "steps": table2.steps, "wall_s_75s_run_c_firmware": round(full_s, 3),
            "target_wall_s": 10.0, "steps_per_s_side_by_side": rates, "side_by_side_steps": short.steps,
            "ratios_to_float": {k: round(v / rates["float_reference"], 2) for k, v in rates.items()}}


SHIPPED_RECORD = Path(__file__).resolve().parents[2] / "data/records/piezo_minor_loops_200Hz.csv"


def bench_identification(repeats: int = 3) -> dict:
    """Seconds `identify_by_validation` takes, default candidates, on two records (best of `repeats`)."""
    shipped = read_record(SHIPPED_RECORD, output_column="sensor_V")

    _, volts, position = record_arrays(load_scenario("identification"))
    rows = []
    for name, x, y, skip in (("shipped minor-loop record", shipped.input, shipped.output, None),
                             ("plant identification record", volts, position, 0)):
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            model = identify_by_validation(x, y, skip=skip)
            times.append(time.perf_counter() - start)
        rows.append({"record": name, "samples": int(len(x)), "seconds_best": min(times), "seconds_all": times,
                     "candidates": len(model.fit["selection"]["candidates"]),
                     "chosen": model.fit["selection"]["chosen"]})
    return {"rows": rows, "target_s_for_8000_samples": 15.0}


def main(argv=None, prog: str = "python -m sim.verification.bench") -> int:
    parser = argparse.ArgumentParser(prog=prog)
    parser.add_argument("-o", "--out", default="build/bench")
    args = parser.parse_args(argv)
    require(parser.prog, "valgrind", "arm-none-eabi-gcc")  # callgrind; the Cortex-M4 builds (with newlib)
    return run_cli(prog, lambda: _run(args))


def _run(args) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    identification = bench_identification()
    (out / "identification.json").write_text(json.dumps(identification, indent=2) + "\n")
    print(json.dumps(identification, indent=2))
    result = bench_plant()
    (out / "plant.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    loop = bench_closed_loop()
    (out / "closed_loop.json").write_text(json.dumps(loop, indent=2) + "\n")
    print(json.dumps(loop, indent=2))
    firmware = bench_firmware()
    firmware["worst_case"] = bench_worst_case()
    print(json.dumps(firmware["worst_case"], indent=2))
    firmware.update(bench_side_by_side(slope=firmware["slope_instr_per_play_operator"], worst_case=firmware["worst_case"]))
    print(json.dumps(firmware["against_goals"], indent=2))
    (out / "firmware.json").write_text(json.dumps(firmware, indent=2) + "\n")
    print(json.dumps(firmware["default_design"], indent=2))
    return 0



def _callgrind_per_step(binary, args, function: str, steps: int, workdir) -> float:
    """Instructions per call of `function`, counted by callgrind over `steps` steps."""

    out = Path(workdir) / f"cg.{function}.{args[0]}.{args[1]}.out"
    subprocess.run(["valgrind", "--tool=callgrind", f"--toggle-collect={function}", f"--callgrind-out-file={out}",
                    str(binary), *args, str(steps)], check=True, capture_output=True)
    for line in out.read_text().splitlines():
        if line.startswith("totals:") or line.startswith("summary:"):
            return int(line.split()[1]) / steps
    raise RuntimeError(f"no totals in {out}")


def bench_x86_fixed(gen: Path = GENERATED, steps: int = 2000, defines: tuple = ()) -> dict:
    """Callgrind instructions per step of the fixed-point SMC and PID in `gen` (gcc -O2).

    Parameters
    ----------
    gen : path
        Folder of pzc_controller.c (firmware_c/generated or firmware_c/baseline).
    steps : int
        Steps of pzc_bench.c's triangle stream.
    defines : tuple of str
        More compiler flags (e.g. CALIBRATION_CONSTANT).

    Returns
    -------
    dict
        smc_fixed_instr_per_step, pid_fixed_instr_per_step (instructions, the mean per step).
    """
    root = Path(__file__).resolve().parents[2]
    with tempfile.TemporaryDirectory() as tmp:
        exe = CBuild("gcc", ("-O2", "-DPZC_BENCH_FIXED_ONLY", *defines), (gen,)).build(
            [root / "firmware_c/runner/pzc_bench.c", Path(gen) / "pzc_controller.c"], Path(tmp) / "pzc_bench")
        return {"compiler": " ".join(("gcc -O2", *defines)), "steps_counted": steps, "stream": "firmware_c/runner/pzc_bench.c's triangle",
                "smc_fixed_instr_per_step": _callgrind_per_step(exe, ["smc", "fixed"], "pzc_smc_step", steps, tmp),
                "pid_fixed_instr_per_step": _callgrind_per_step(exe, ["pid", "fixed"], "pzc_pid_step", steps, tmp)}


def bench_x86_float32(gen: Path = GENERATED, steps: int = 2000) -> dict:
    """Callgrind instructions per step of the float32 and the fixed-point SMC and PID (gcc -O2).

    Parameters
    ----------
    gen : path
        Folder of pzc_controller.c and pzc_controller_f32.c.
    steps : int
        Steps of pzc_bench.c's triangle stream.

    Returns
    -------
    dict
        smc_/pid_ fixed and float32 instructions per step (the mean per step), the flags.
    """
    root = Path(__file__).resolve().parents[2]
    flags = ("-O2", *FP_FLAGS, "-DPZC_BENCH_F32")
    with tempfile.TemporaryDirectory() as tmp:
        exe = CBuild("gcc", flags, (gen,)).build([root / "firmware_c/runner/pzc_bench.c", Path(gen) / "pzc_controller.c",
                                                  Path(gen) / "pzc_controller_f64.c", Path(gen) / "pzc_controller_f32.c"],
                                                 Path(tmp) / "pzc_bench")
        return {"compiler": f"gcc {' '.join(flags[:2])} (x86-64 baseline: SSE2, no FMA)", "steps_counted": steps,
                "stream": "firmware_c/runner/pzc_bench.c's triangle",
                **{f"{law}_{name}_instr_per_step": _callgrind_per_step(exe, [law, arg], f"{prefix}_{law}_step", steps, tmp)
                   for law in ("smc", "pid") for name, arg, prefix in (("fixed", "fixed", "pzc"), ("float32", "float", "pzc_f32"))}}


GOALS = {"x86_smc_fixed_instr_per_step": 300, "m4_smc_fixed_instr_per_step": 350, "m4_input_to_dac": 200,
         "m4_slope_per_play": 8, "max_over_median": 1.05, "pid_fixed_x86": 150}


def bench_side_by_side(design_path: str = "build/design.json", slope: dict | None = None, worst_case: dict | None = None,
                       log=print) -> dict:
    """The current and the baseline firmware, x86-64 (callgrind) and Cortex-M4 (Unicorn), and the goals.

    Parameters
    ----------
    design_path : str
        design.json of the current firmware (firmware_c/generated).
    slope : dict, optional
        bench_firmware's slope_instr_per_play_operator, for the goal on the M4 slope.
    worst_case : dict, optional
        bench_worst_case's result, for the x86 max / median.
    log : callable
        Progress lines.

    Returns
    -------
    dict
        "x86_64", "cortex_m4" and "cortex_m4_armv7em" (with pzc_fixed_armv7em.h) of the current
        firmware, "cortex_m4f_float32" (`m4f_report`: fixed and float32 on the hard-float M4F)
        and "x86_64_float32" (`bench_x86_float32`), "calibration_constant" (x86-64 and Cortex-M4
        built with CALIBRATION_CONSTANT: the design's block folded in), "baseline" with the first two,
        "goals" (instructions per step, instructions per play operator, ratios) and
        "against_goals": each goal beside the figure it is about.
    """
    design = read_design(design_path)
    current = {"x86_64": bench_x86_fixed(GENERATED), "cortex_m4": m4_report(design, GENERATED, log=log),
               "cortex_m4_armv7em": m4_report(design, GENERATED, flavours=("fixed",), log=log, defines=ARMV7EM),
               "cortex_m4f_float32": m4f_report(design, GENERATED, log=log), "x86_64_float32": bench_x86_float32(GENERATED),
               "calibration_constant": {
                   "x86_64": bench_x86_fixed(GENERATED, defines=CALIBRATION_CONSTANT),
                   "cortex_m4": m4_report(design, GENERATED, flavours=("fixed",), log=log, defines=CALIBRATION_CONSTANT)}}
    baseline = {"sources": "firmware_c/baseline (the fixed-point step as of commit 5b839fd)",
                "x86_64": bench_x86_fixed(BASELINE),
                "cortex_m4": m4_report(design, BASELINE, flavours=("fixed",), reference="host", log=log)}
    m4, dsp = current["cortex_m4"]["headline"], current["cortex_m4_armv7em"]["headline"]
    measured = {"x86_smc_fixed_instr_per_step": current["x86_64"]["smc_fixed_instr_per_step"],
                "m4_smc_fixed_instr_per_step": {"portable": m4["smc_fixed_instr_per_step"],
                                                "armv7em": dsp["smc_fixed_instr_per_step"]},
                "m4_input_to_dac": {"portable": m4["input_to_dac_instr"], "armv7em": dsp["input_to_dac_instr"]},
                "m4_slope_per_play": (slope or {}).get("m4_smc_fixed_instr_per_step"),
                "max_over_median": {"cortex_m4": m4["smc_fixed_max_over_median"],
                                    "x86_64": (worst_case or {}).get("max_over_median")},
                "pid_fixed_x86": current["x86_64"]["pid_fixed_instr_per_step"]}
    return {**current, "baseline": baseline, "goals": GOALS,
            "against_goals": {k: {"goal": GOALS[k], "measured": measured[k]} for k in GOALS}}


def _text_bytes(obj) -> int:
    lines = subprocess.run(["size", str(obj)], check=True, capture_output=True, text=True).stdout.splitlines()
    return int(lines[1].split()[0])


def bench_firmware(play_counts=(5, 10, 20, 50, 100), steps: int = 2000, log=print) -> dict:
    """Callgrind instructions per step, fixed and double flavours, against the play count; and
    the fixed SMC step's Cortex-M4 instructions (-O2, Unicorn) on the same stream."""
    root = Path(__file__).resolve().parents[2]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n_play in play_counts:
            spec = load_spec("default").replace(hysteresis_model={"orders": "fixed", "play_operators": n_play})
            design = design_from_spec(spec, identify_plant_record(spec))
            gen = Path(tmp) / f"gen{n_play}"
            generate(design, gen)
            exe = gen / "pzc_bench"
            builder = CBuild("gcc", ("-O2",), (gen,))
            builder.build([root / "firmware_c/runner/pzc_bench.c", gen / "pzc_controller.c", gen / "pzc_controller_f64.c"], exe)
            obj = builder.build([gen / "pzc_controller.c"], gen / "pzc_controller.o", "object")
            sizes = subprocess.run([str(exe), "smc", "fixed", "1"], check=True, capture_output=True, text=True).stdout.split()
            row = {
                "play_operators": n_play,
                "smc_fixed_instr_per_step": _callgrind_per_step(exe, ["smc", "fixed"], "pzc_smc_step", steps, tmp),
                "smc_double_instr_per_step": _callgrind_per_step(exe, ["smc", "double"], "pzc_f64_smc_step", steps, tmp),
                "pid_fixed_instr_per_step": _callgrind_per_step(exe, ["pid", "fixed"], "pzc_pid_step", steps, tmp),
                "smc_state_bytes_fixed": int(sizes[1]), "smc_state_bytes_double": int(sizes[2]),
                "text_bytes_fixed_both_laws": _text_bytes(obj),
                "m4_smc_fixed_instr_per_step": m4_step_mean(gen, steps),  # Cortex-M4 -O2, the same stream
            }
            log(f"  firmware, {n_play} plays: {row['smc_fixed_instr_per_step']:.0f} instr/step (fixed), "
                f"{row['smc_double_instr_per_step']:.0f} (double), {row['m4_smc_fixed_instr_per_step']:.0f} (fixed, Cortex-M4)")
            rows.append(row)
    plays = np.array([r["play_operators"] for r in rows], dtype=float)
    slope = {key: float(np.polyfit(plays, [r[key] for r in rows], 1)[0])
             for key in ("smc_fixed_instr_per_step", "smc_double_instr_per_step", "m4_smc_fixed_instr_per_step")}
    default = next(r for r in rows if r["play_operators"] == 10)
    return {"compiler": "gcc -O2", "steps_counted": steps, "rows": rows, "slope_instr_per_play_operator": slope,
            "default_design": default, "target_instr_per_step": 400}


def bench_worst_case(design_path: str = "build/design.json", gen: str = "firmware_c/generated", steps: int = 20_000,
                     seed: int = 6) -> dict:
    """Instructions of each step of pzc_smc_step over the random and extreme stream (the first
    `steps` of make verify's), counted by callgrind: a profile is dumped after every call and
    only the step's own instructions are collected, so each dump holds one step."""



    records = random_extreme_records(read_design(design_path), steps, seed=seed)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        runner = build_runner("gcc", ["-O2"], Path(gen), work / "pzc_runner")
        vec = write_vectors(work / "random.vec", records)
        (work / "cg").mkdir()
        subprocess.run(["valgrind", "--tool=callgrind", "--toggle-collect=pzc_smc_step", "--dump-after=pzc_smc_step",
                        "--dump-instr=no", f"--callgrind-out-file={work / 'cg' / 'step'}", str(runner), "smc", str(vec),
                        str(work / "random.out")], check=True, capture_output=True)
        per_step = []
        for k in range(1, steps + 1):
            with open(work / "cg" / f"step.{k}") as dump:
                per_step.append(next(int(line.split()[1]) for line in dump if line.startswith("summary:")))
    counts = np.array(per_step)
    median = float(np.median(counts))
    return {"compiler": "gcc -O2", "stream": f"random and extreme, seed {seed}", "steps": steps,
            "min": int(counts.min()), "median": median, "p99": float(np.percentile(counts, 99)), "max": int(counts.max()),
            "max_over_median": round(float(counts.max()) / median, 4), "target_max_over_median": 1.2,
            "worst_step": int(np.argmax(counts))}


if __name__ == "__main__":
    raise SystemExit(main())
