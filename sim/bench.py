"""Benchmarks (make bench): results go to JSON files, never into timed unit tests.

plant.json: open-loop plant steps per second on the table2 scenario, for the compiled batch
run and for the per-sample API a closed-loop harness uses, and, in the same run, the same
plant stepped by solve_ivp once per sample (on a shorter stretch; the rate is per step).
"""
from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from .ivp_reference import IvpPlant
from .plant import Plant
from .scenario import load_scenario
from .signals import excitation_voltage, sample_times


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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sim.bench")
    parser.add_argument("--out", default="build/bench")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    result = bench_plant()
    (out / "plant.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
