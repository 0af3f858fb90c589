"""Truth recovery of `python -m design identify-dynamics` on random plants (issue 28's figures).

    OPENBLAS_NUM_THREADS=1 python -m sim.experiments.dynamics_truth --plants 20 --workers 2 -o build/dynamics_truth

Each plant is the `sweep` scenario with a second mode at 1.5-4 kHz (damping 0.01-0.05, modal
gain 0.01-0.05), 0-1 sample of DAC delay and an amplifier corner at 1-10 kHz (log-uniform),
2 nm of sensor noise, its own noise seed. Its sweep record is identified as a user's would be,
and the estimates are compared with the scenario's values: the first mode is the stage's
(sqrt(k/m), b / (2 sqrt(k m))), the second its [second_mode], the delay its DAC delay. The
errors' p95 and max, and on how many plants every true value lies inside the 95 % intervals
(and inside the widened spec ranges), go to summary.json and summary.md.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from design.dynamics import estimate_response, identify_dynamics
from design.dynamics_report import dynamics_json
from design.records import write_record
from sim.plant.identification import record_arrays
from sim.plant.scenario import Scenario, load_scenario

SEED = 28


def draw_plants(count: int, seed: int = SEED) -> list[dict]:
    """The random plants' effect keys, from one seeded generator.

    Parameters
    ----------
    count : int
        Number of plants.
    seed : int
        Generator seed.

    Returns
    -------
    list of dict
        Per plant: second_mode and signal_chain keys, and the run seed.
    """
    rng = np.random.default_rng(seed)
    plants = []
    for i in range(count):
        plants.append({"second_mode": {"frequency_Hz": float(rng.uniform(1500.0, 4000.0)),
                                       "damping_ratio": float(rng.uniform(0.01, 0.05)),
                                       "modal_gain": float(rng.uniform(0.01, 0.05))},
                       "signal_chain": {"dac_delay_samples": float(rng.uniform(0.0, 1.0)),
                                        "amplifier_bandwidth_Hz": float(math.exp(rng.uniform(math.log(1e3), math.log(1e4)))),
                                        "position_noise_nm": 2.0},
                       "run": {"seed": 100 + i}})
    return plants


def truth(scenario: Scenario) -> dict:
    """The values identification should find in a plant's scenario.

    Parameters
    ----------
    scenario : Scenario
        The plant.

    Returns
    -------
    dict
        f1 (Hz), zeta1, f2 (Hz), zeta2, g2 (relative gain), delay (samples), lag (Hz).
    """
    st, sm, sc = scenario.stage, scenario.second_mode, scenario.signal_chain
    return {"f1": math.sqrt(st.stiffness_N_per_m / st.mass_kg) / (2 * math.pi),
            "zeta1": st.damping_Ns_per_m / (2 * math.sqrt(st.stiffness_N_per_m * st.mass_kg)),
            "f2": sm.frequency_Hz, "zeta2": sm.damping_ratio, "g2": sm.modal_gain,
            "delay": sc.dac_delay_samples, "lag": sc.amplifier_bandwidth_Hz}


def _inside(value, interval) -> bool:
    return interval[0] <= value <= interval[1]


def one_plant(keys: dict, out_dir: str) -> dict:
    """Record one plant's sweep, identify it, and compare with its truth.

    Parameters
    ----------
    keys : dict
        The plant (`draw_plants`).
    out_dir : str
        Folder for its record.

    Returns
    -------
    dict
        record (its path), truth, estimates, errors (relative; delay in samples), inside (95 % intervals),
        inside_ranges (widened spec ranges) and the identification's CPU time (s).
    """
    scenario = load_scenario("sweep").replace(**keys)
    path = Path(out_dir) / f"sweep_{keys['run']['seed']}.csv"
    write_record(path, *record_arrays(scenario))
    start = time.process_time()
    response = estimate_response(path, "input_V", "displacement_m", "time_s")
    fit, candidates, mask = identify_dynamics(response)
    dyn = dynamics_json(fit, candidates, response, mask)
    seconds = time.process_time() - start
    t = truth(scenario)
    ts = scenario.run.sample_time_s
    modes, iv = dyn["modes"], dyn["uncertainty"]["modes"]
    est = {"f1": modes[0]["frequency_Hz"], "zeta1": modes[0]["damping_ratio"], "delay": dyn["delay_s"] / ts,
           "modes": len(modes), "lag": dyn["lag_Hz"]}
    intervals = {"f1": iv[0]["frequency_Hz"], "zeta1": iv[0]["damping_ratio"],
                 "delay": [x / ts for x in dyn["uncertainty"]["delay_s"]]}
    ranges = dyn["spec_ranges"]
    if len(modes) > 1:
        second = min(range(1, len(modes)), key=lambda i: abs(modes[i]["frequency_Hz"] - t["f2"]))
        est.update(f2=modes[second]["frequency_Hz"], zeta2=modes[second]["damping_ratio"], g2=modes[second]["relative_gain"])
        intervals.update(f2=iv[second]["frequency_Hz"], zeta2=iv[second]["damping_ratio"], g2=iv[second]["relative_gain"])
    errors = {k: (abs(est[k] - t[k]) if k == "delay" else abs(est[k] / t[k] - 1.0)) if k in est else math.inf
              for k in ("f1", "zeta1", "f2", "zeta2", "g2", "delay")}
    inside = all(k in intervals and _inside(t[k], intervals[k]) for k in ("f1", "zeta1", "f2", "zeta2", "g2", "delay"))
    inside_ranges = ("resonance_Hz" in ranges and _inside(t["f2"], ranges["resonance_Hz"])
                     and t["g2"] <= ranges["resonance_max_gain"] and t["zeta2"] >= ranges["resonance_min_damping"]
                     and _inside(t["delay"], ranges["delay_samples"]))
    return {"record": str(path), "truth": t, "estimate": est, "intervals": intervals, "errors": errors, "inside": inside,
            "inside_ranges": inside_ranges, "fit": dyn["fit"], "cpu_s": seconds}


def summary(rows: list[dict]) -> dict:
    """The errors' p95 and max over the plants, and the coverage counts.

    Parameters
    ----------
    rows : list of dict
        `one_plant` results.

    Returns
    -------
    dict
        Per error key: p95 and max; plants; inside; inside_ranges; cpu_s max.
    """
    out = {"plants": len(rows), "inside_intervals": sum(r["inside"] for r in rows),
           "inside_ranges": sum(r["inside_ranges"] for r in rows), "cpu_s_max": max(r["cpu_s"] for r in rows)}
    for key in ("f1", "zeta1", "f2", "zeta2", "g2", "delay"):
        values = np.array([r["errors"][key] for r in rows])
        out[key] = {"p95": float(np.percentile(values, 95)), "max": float(values.max())}
    return out


def markdown(s: dict) -> str:
    """summary.md: the table of the issue's must-show figures.

    Parameters
    ----------
    s : dict
        `summary`.

    Returns
    -------
    str
        Markdown.
    """
    names = {"f1": ("first-mode frequency", "%", 2.0), "zeta1": ("first-mode damping", "%", 2.0),
             "f2": ("second-mode frequency", "%", 1.0), "zeta2": ("second-mode damping", "%", 20.0),
             "g2": ("second-mode gain", "%", 10.0), "delay": ("delay", "samples", 0.1)}
    lines = [f"{s['plants']} plants; truth inside the 95 % intervals on {s['inside_intervals']}, inside the widened "
             f"spec ranges on {s['inside_ranges']}; identification CPU time at most {s['cpu_s_max']:.2f} s", "",
             "| error | p95 | max | goal |", "|---|---|---|---|"]
    for key, (label, unit, goal) in names.items():
        scale = 100.0 if unit == "%" else 1.0
        lines.append(f"| {label} ({unit}) | {scale * s[key]['p95']:.3g} | {scale * s[key]['max']:.3g} | {goal:g} |")
    return "\n".join(lines) + "\n"


def main(argv=None, prog: str = "python -m sim.experiments.dynamics_truth") -> int:
    """Run the truth recovery and write summary.json, summary.md and rows.json.

    Parameters
    ----------
    argv : list of str, optional
        --plants N, --workers N, -o DIR.
    prog : str
        The program's name in usage lines ("piezo-fw dynamics-truth" from sim/cli.py).

    Returns
    -------
    int
        0.
    """
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument("--plants", type=int, default=20, help="number of random plants (default 20)")
    parser.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    parser.add_argument("-o", "--out", required=True, help="output folder")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plants = draw_plants(args.plants)
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(one_plant, plants, [str(out)] * len(plants)))
    s = summary(rows)
    (out / "rows.json").write_text(json.dumps(rows, indent=2) + "\n")
    (out / "summary.json").write_text(json.dumps(s, indent=2) + "\n")
    (out / "summary.md").write_text(markdown(s))
    print(markdown(s), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
