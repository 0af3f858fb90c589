"""Campaign benchmark (make bench): build/bench/campaign.json. Not a test.

    python -m sim.experiments.campaign_bench --design build/design.json --library build/libpzc.so \\
        --out build/bench [--draws 8] [--duration 75]

First the floors (`bench_floors`): the firmware step alone in a C loop, the linear plant step
alone, their sum, and the compiled closed loop with every effect on and nominal against it. Then
three measurements on the same draws of sim/campaigns/robustness.toml with three controllers
(smc-fixed, pid-fixed and a second PID entry, `pid2=pid-fixed@DESIGN,LIBRARY`: the same
firmware standing for a second PID gain set, at the same cost per step), all with the
fixed-point firmware in the compiled loop, on 2 worker processes:

1. `python -m sim campaign` itself (`run_campaign`, an embedded LocalCluster) on those draws, from
   an empty output folder: its whole wall time, cluster start, numba compilation and figures included.
2. Side by side, the same runs as bare tasks (`campaign_run.run_row`): on a Dask LocalCluster
   and on a `concurrent.futures.ProcessPoolExecutor`, both alive at once with their two
   processes started and their loops compiled before the clock starts, in interleaved rounds
   (3 by default; an idle executor takes no CPU); the median round of each and their ratio,
   the aggregate closed-loop steps/s of each (best round), and Dask's overhead against the pool.
3. The wall time of a 256 draws x 3 controllers x 75 s campaign, estimated from (1) and (2): the
   measured short campaign's wall time, plus the remaining runs at the warm Dask rate of (2).

Beside (2), one round of the same runs with the plant effects off (`without_effects`): what the
orchestration and the firmware reach on the plant's nominal kernel, apart from the effects
kernel's own cost.

The machine is shared (other jobs may run on its cores); the load average before and after is
recorded beside the figures.
"""
from __future__ import annotations

import argparse
import json
import logging
import multiprocessing
import os
import math
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import psutil  # comes with distributed: CPU time of the executors' processes
from distributed import Client, LocalCluster, as_completed
from numba import njit

from codegen.build import CBuild
from design.errors import run_cli
from design.pipeline import read_design
from sim.experiments.campaign import parse_controllers, run_campaign
from sim.experiments.campaign_file import draw_scenario, load_campaign
from sim.experiments.campaign_run import FirmwarePlugin, install, run_row
from sim.experiments.loop_probe import loop_ns_per_step, without_effects
from sim.plant.model import Plant
from sim.verification.bench import bench_x86_fixed

WORKERS = 2
TARGET = {"draws": 256, "controllers": 3, "duration_s": 75.0}
# The frozen baseline of the nominal kernel: main before issue 27's compiled step body (git archive).
BASELINE_COMMIT = "be165062eb31c1b94372e1aec2104784420dd847"


def bench_campaign(design: str, library: str, out: str | Path, draws: int = 4, duration_s: float = 75.0,
                   rounds: int = 3, floor_draws: int = 4, log=print) -> dict:
    """Run the three measurements; write campaign.json.

    Parameters
    ----------
    design : str
        design.json.
    library : str
        The firmware library (build/libpzc.so).
    out : str or Path
        Folder for campaign.json (and the measured campaign's folder, campaign_run/).
    draws : int
        Draws of the measured campaign and of the side-by-side runs.
    duration_s : float
        Run length (s).
    rounds : int
        Side-by-side rounds of each executor, interleaved; the medians (and the best) of each are compared.
    floor_draws : int
        Draws of the floors' closed loops (`bench_floors`).
    log : callable
        Takes each progress line (str).

    Returns
    -------
    dict
        campaign.json's content: the floors and the closed loops against them, steps/s (aggregate, both executors), wall times (s), Dask's
        overhead (relative and per task, ms), the estimate for 256 x 3 x 75 s and its basis.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    controllers = f"smc-fixed,pid-fixed,pid2=pid-fixed@{design},{library}"
    load_before = os.getloadavg()
    log("0/3 the floors: the firmware step and the linear plant step alone, and the closed loops against them ...")
    floors = bench_floors(design, library, floor_draws, log=log)
    log(f"   the nominal closed loop against the frozen baseline ({BASELINE_COMMIT[:7]}), side by side ...")
    nominal = bench_nominal_baseline(design, library, floor_draws)
    campaign_dir = out / "campaign_run"
    shutil.rmtree(campaign_dir, ignore_errors=True)
    log(f"1/3 python -m sim campaign robustness: {draws} draws x 3 controllers x {duration_s:g} s on {WORKERS} workers ...")
    start = time.perf_counter()
    summary = run_campaign("robustness", design, library, controllers, campaign_dir, draws=draws, duration_s=duration_s,
                           workers=WORKERS, progress=False, log=lambda line: None)
    campaign_wall = time.perf_counter() - start

    campaign = load_campaign("robustness")
    specs, payload = parse_controllers(controllers, design, library)
    tasks = [(i, s, draw_scenario(campaign, i, duration_s), campaign.divergence_limit_um) for i in range(draws) for s in specs]
    warm = tuple(specs[:2])  # one spec per law compiles every loop of the one library
    log(f"2/3 the same {len(tasks)} runs as bare tasks, on Dask and on a process pool ...")
    dask, pool = _side_by_side(tasks, payload, warm, rounds)
    same = _strip(dask.pop("rows")) == _strip(pool.pop("rows"))
    runs = len(tasks)
    steps = sum(task[2].steps for task in tasks)
    for result in (dask, pool):
        result["steps_per_s"] = round(steps / result["tasks_wall_s"])
        result["runs_per_s"] = round(runs / result["tasks_wall_s"], 3)
    log("   and the same runs with the plant effects off (delay, amplifier, second mode, Bouc-Wen) ...")
    plain_dask, plain_pool = _side_by_side([(i, s, without_effects(sc), lim) for i, s, sc, lim in tasks], payload, warm, 1)
    effects_off = {"dask_steps_per_s": round(steps / plain_dask["tasks_wall_s"]),
                   "process_pool_steps_per_s": round(steps / plain_pool["tasks_wall_s"]),
                   "note": ("the same draws with signal_chain.dac_delay_samples = 0, amplifier_bandwidth_Hz = 0, "
                            "second_mode.modal_gain = 0 and hysteresis.family = pi: the plant's nominal kernel "
                            "(sim/plant/model.py) instead of the effects kernel (sim/plant/effects.py); one round")}
    target_runs = TARGET["draws"] * TARGET["controllers"]
    fixed = campaign_wall - dask["tasks_wall_s"]  # cluster start, compilation, draw files, summary, figures
    per_run = dask["tasks_wall_s"] / runs * (TARGET["duration_s"] / duration_s)  # warm, linear in steps
    estimate = fixed + target_runs * per_run
    result = {
        "what": "Monte Carlo campaign on Dask distributed: fixed-point firmware in the compiled loop, 2 worker processes",
        "machine": {"cpus": os.cpu_count(), "load_average_before": [round(x, 2) for x in load_before],
                    "load_average_after": [round(x, 2) for x in os.getloadavg()]},
        "draws": draws, "controllers": [s.name for s in specs], "duration_s": duration_s, "runs": runs, "steps": steps,
        "workers": WORKERS,
        "campaign_command": {"wall_s": round(campaign_wall, 2), "runs": runs,
                             "failed": sum(c["failed"] for c in summary["per_controller"].values()),
                             "aggregate_steps_per_s": round(steps / campaign_wall),
                             "note": "whole command from an empty folder: cluster start, compilation, journal, figures"},
        "floors": floors,
        "nominal_against_baseline": nominal,
        "campaign_cost_per_step": summary.get("cost_per_step"),
        "dask": dask,
        "process_pool": pool,
        "rows_identical_dask_and_pool": same,
        "effects_off": effects_off,
        "dask_overhead": {
            "median_wall_s": {"dask": dask["median_round_s"], "process_pool": pool["median_round_s"]},
            "median_wall_ratio": round(dask["median_round_s"] / pool["median_round_s"], 4),
            "wall_relative": round(dask["tasks_wall_s"] / pool["tasks_wall_s"] - 1, 4),
            "wall_ms_per_task": round((dask["tasks_wall_s"] - pool["tasks_wall_s"]) / runs * 1e3, 2),
            "cpu_relative": round(min(dask["cpu_s"]) / min(pool["cpu_s"]) - 1, 4),
            "cpu_ms_per_task_beyond_the_runs": {"dask": min(dask["overhead_cpu_ms_per_task"]),
                                                "process_pool": min(pool["overhead_cpu_ms_per_task"])},
            "startup_s": round(dask["startup_s"] - pool["startup_s"], 2),
            "note": ("median_wall_ratio: Dask's median round over the pool's, the rounds interleaved; "
                     "wall_relative: best round of each; cpu: every process of the executor (scheduler, client, nannies, "
                     "workers / the pool's feeder and processes), best round; beyond the runs: that CPU time minus "
                     "the runs' own (time.thread_time of the thread that ran each), per task")},
        "estimate_256_draws_x_3_controllers_x_75_s": {
            "wall_s": round(estimate), "wall_min": round(estimate / 60, 1),
            "fixed_s": round(fixed, 2), "wall_s_per_run": round(per_run, 4),
            "basis": (f"measured on the {draws}-draw x 3-controller campaign at {duration_s:g} s: its fixed costs "
                      f"(the command's wall time in 1 minus the warm Dask wall time of the same runs in 2: "
                      f"{fixed:.1f} s of cluster start, compilation, draw files, summary and figures), plus "
                      f"{target_runs} runs at the warm Dask rate of 2 ({per_run:.3f} s of wall time per run on "
                      f"{WORKERS} workers" + ("" if duration_s == TARGET["duration_s"] else ", scaled to 75 s by steps")
                      + ")")},
    }
    result["must_show"] = must_show(result, summary)
    (out / "campaign.json").write_text(json.dumps(result, indent=2) + "\n")
    log(f"3/3 {steps / dask['tasks_wall_s']:,.0f} closed-loop steps/s on {WORKERS} workers (Dask), "
        f"{steps / pool['tasks_wall_s']:,.0f} (process pool): Dask overhead {result['dask_overhead']['wall_relative']:+.1%} "
        f"wall, {result['dask_overhead']['cpu_relative']:+.1%} CPU; "
        f"256 x 3 x 75 s estimated at {estimate / 60:.1f} min -> {out / 'campaign.json'}")
    return result


def must_show(result: dict, summary: dict) -> dict:
    """Issue 27's must-show figures, each beside its target, from this bench run.

    Parameters
    ----------
    result : dict
        campaign.json's other sections.
    summary : dict
        The measured campaign's summary.json.

    Returns
    -------
    dict
        Per figure: its value, the target and whether it is met.
    """
    effects = result["floors"]["closed_loop"]["effects_on"]
    aggregate = max(result["dask"]["steps_per_s"], result["process_pool"]["steps_per_s"])
    cost = summary.get("cost_per_step") or {}
    estimate = result["estimate_256_draws_x_3_controllers_x_75_s"]["wall_min"]
    ratio = result["dask_overhead"]["median_wall_ratio"]
    nominal = result["nominal_against_baseline"].get("speedup")
    return {
        "effects_aggregate_steps_per_s_on_2_workers": {"value": aggregate, "target": ">= 1000000", "met": aggregate >= 1e6,
                                                       "note": "the campaign's runs as bare tasks, the better executor's best round"},
        "effects_loop_steps_per_cpu_s_per_core": {"value": effects["steps_per_cpu_s"], "target": ">= 500000",
                                                  "met": effects["steps_per_cpu_s"] >= 5e5},
        "effects_loop_ratio_to_floor": {"value": effects["ratio_to_floor"], "target": "<= 2", "met": effects["ratio_to_floor"] <= 2},
        "nominal_speedup_over_baseline": {"value": nominal, "target": ">= 2", "met": bool(nominal and nominal >= 2)},
        "cost_per_step_max_over_median": {"value": cost.get("max_over_median"), "target": "<= 2",
                                          "met": bool(cost.get("max_over_median") and cost["max_over_median"] <= 2)},
        "dask_over_process_pool_median_wall": {"value": ratio, "target": "<= 1.10", "met": ratio <= 1.10},
        "estimate_256_draws_x_3_controllers_x_75_s_min": {"value": estimate, "target": "<= 10", "met": estimate <= 10},
    }


def bench_nominal_baseline(design: str, library: str, draws: int = 4, seconds: float = 5.0, rounds: int = 2) -> dict:
    """The nominal closed loop of this tree against the frozen baseline's (`BASELINE_COMMIT`), side by side.

    Both trees run `sim/experiments/loop_probe.py` (this tree's file, with PYTHONPATH naming the
    tree), in alternating rounds so that load from other jobs falls on both alike; per run the
    best round counts. The baseline is `git archive`d into a temporary folder; its numba cache
    starts empty, and the probe's warm-up run compiles it before anything is timed.

    Parameters
    ----------
    design, library : str
        design.json and the firmware library.
    draws : int
        Draws of robustness.toml (each with smc and pid).
    seconds : float
        Plant time of each run (s).
    rounds : int
        Alternating rounds of each tree.

    Returns
    -------
    dict
        Per tree the ns per step of each run and their median, and the speedup (baseline / this
        tree); or an `error` if the baseline cannot be archived (a clone without its history).
    """
    root = Path(__file__).resolve().parents[2]
    probe = root / "sim" / "experiments" / "loop_probe.py"
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "-C", str(root), "archive", BASELINE_COMMIT], capture_output=True)
        if archive.returncode:
            return {"error": f"git archive {BASELINE_COMMIT} failed: {archive.stderr.decode().strip()}"}
        subprocess.run(["tar", "-x", "-C", tmp], input=archive.stdout, check=True)
        trees = {"baseline": Path(tmp), "this_tree": root}
        runs: dict = {name: [] for name in trees}
        for _ in range(rounds):
            for name, tree in trees.items():
                out = subprocess.run([sys.executable, str(probe), str(Path(design).resolve()), str(Path(library).resolve()),
                                      str(draws), str(seconds), "nominal"], cwd=tree, check=True, capture_output=True,
                                     text=True, env={**os.environ, "PYTHONPATH": str(tree)})
                answer = json.loads(out.stdout.strip().splitlines()[-1])
                if not Path(answer["sim"]).resolve().is_relative_to(tree.resolve()):
                    raise RuntimeError(f"the probe of {name} imported sim from {answer['sim']}")
                runs[name].append(answer["ns_per_step"])
    best = {name: [min(r[i] for r in rounds_of) for i in range(len(rounds_of[0]))] for name, rounds_of in runs.items()}
    medians = {name: float(np.median(v)) for name, v in best.items()}
    return {"commit": BASELINE_COMMIT, "draws": draws, "seconds": seconds, "rounds": rounds,
            "ns_per_step": best, "median_ns_per_step": {k: round(v, 1) for k, v in medians.items()},
            "speedup": round(medians["baseline"] / medians["this_tree"], 2),
            "note": ("the compiled loop call alone (loop_probe.py), CPU time, nominal draws (without_effects), smc-fixed "
                     "and pid-fixed; the two trees in alternating rounds, the best round of each run")}


# ----------------------------------------------------------------------------- floors
FLOOR_STEPS = 2_000_000   # firmware steps in the C loop, and linear plant steps
FLOOR_SECONDS = 5.0       # run length of each closed loop measured against the floor


def bench_floors(design: str, library: str, draws: int = 4, seconds: float = FLOOR_SECONDS, log=print) -> dict:
    """What a closed-loop step cannot go below, and the closed loops against it, in one process.

    - the firmware step alone: firmware_c/runner/pzc_bench.c (gcc -O2) in a C loop, ns per step
      (CPU time of FLOOR_STEPS steps less that of none), and callgrind's instructions per step;
    - the linear plant step alone: the precomputed transitions of a campaign draw's two pieces
      (sim.plant.effects.transition_tables), a matrix-vector product each, and the creep lags, ns;
    - the floor, their sum; and the compiled closed loop (`run_firmware_loop`) on `draws` draws
      of robustness.toml with every effect on, and the same draws nominal (`without_effects`),
      each law: the median CPU ns per step, steps per CPU second, and its ratio to the floor.

    Parameters
    ----------
    design, library : str
        design.json and the firmware library.
    draws : int
        Campaign draws measured (each with smc and pid).
    seconds : float
        Plant time of each closed-loop run (s).
    log : callable
        Progress lines.

    Returns
    -------
    dict
        firmware, linear_plant, floor_ns_per_step, closed_loop (effects_on, nominal), the ratios.
    """
    root = Path(__file__).resolve().parents[2]
    gen = root / "firmware_c" / "generated"
    firmware = {}
    with tempfile.TemporaryDirectory() as tmp:
        exe = CBuild("gcc", ("-O2", "-DPZC_BENCH_FIXED_ONLY"), (gen,)).build(
            [root / "firmware_c/runner/pzc_bench.c", gen / "pzc_controller.c"], Path(tmp) / "pzc_bench")
        for law in ("smc", "pid"):
            firmware[f"{law}_fixed_ns_per_step"] = round(_c_ns_per_step(exe, law), 1)
    counted = bench_x86_fixed(gen)
    firmware.update({k: round(v, 1) for k, v in counted.items() if k.endswith("instr_per_step")})
    firmware["how"] = f"{FLOOR_STEPS} steps of pzc_bench.c (gcc -O2), CPU time less that of 0 steps; callgrind over 2000"
    campaign = load_campaign("robustness")
    plant = Plant(draw_scenario(campaign, 0, 0.01))
    linear = round(_linear_ns_per_step(plant), 1)
    fw_ns = float(np.mean([firmware["smc_fixed_ns_per_step"], firmware["pid_fixed_ns_per_step"]]))
    floor = fw_ns + linear
    log(f"   floor: firmware {fw_ns:.0f} ns + linear plant {linear:.0f} ns = {floor:.0f} ns per step")
    closed = {}
    for label in ("effects_on", "nominal"):
        per_step = loop_ns_per_step(design, library, draws, seconds, "effects" if label == "effects_on" else "nominal")
        median = float(np.median(per_step))
        closed[label] = {"runs": len(per_step), "median_ns_per_step": round(median, 1),
                         "steps_per_cpu_s": round(1e9 / median), "max_over_median": round(max(per_step) / median, 3),
                         "ratio_to_floor": round(median / floor, 2), "ns_per_step": per_step}
        log(f"   closed loop, {label}: {1e9 / median:,.0f} steps per CPU s, {median / floor:.1f} x the floor")
    return {"firmware": firmware,
            "linear_plant": {"ns_per_step": linear, "how": ("the two pieces' precomputed transitions of draw 0 (d = "
                                                            f"{plant._modal[6].shape[-1]}), {FLOOR_STEPS} steps, CPU time")},
            "floor_ns_per_step": round(floor, 1), "closed_loop": closed,
            "note": (f"CPU time (time.thread_time) of the compiled loop call alone (sim/experiments/loop_probe.py: the "
                     f"plant's and the controller's set-up left out), best of two, {draws} draws x smc/pid x {seconds:g} s "
                     "of robustness.toml; nominal: the same draws through without_effects")}


def _c_ns_per_step(exe, law: str) -> float:
    """CPU ns per step of pzc_bench.c: FLOOR_STEPS steps less 0 steps (process start), best of 3."""
    def cpu(n):
        before = os.times()
        subprocess.run([str(exe), law, "fixed", str(n)], check=True, capture_output=True)
        after = os.times()
        return after.children_user + after.children_system - before.children_user - before.children_system
    return min(cpu(FLOOR_STEPS) - cpu(0) for _ in range(3)) / FLOOR_STEPS * 1e9


def _linear_ns_per_step(plant) -> float:
    """CPU ns per step of the linear part alone over both pieces (no hysteresis, no contact search)."""
    phi, g, e_tau = plant._modal[6], plant._modal[7], plant._modal[8]
    x = np.zeros(phi.shape[-1])
    x[0] = 1e-5
    creep = np.zeros(e_tau.shape[1])
    _linear_steps(100, phi, g, e_tau, x, creep)
    best = math.inf
    for _ in range(3):
        start = time.thread_time()
        _linear_steps(FLOOR_STEPS, phi, g, e_tau, x, creep)
        best = min(best, time.thread_time() - start)
    return best / FLOOR_STEPS * 1e9


@njit(cache=True)
def _linear_steps(n, phi, g, e_tau, x, creep):
    d, nc = x.shape[0], creep.shape[0]
    y = np.empty(d)
    for k in range(n):
        w = 1e-5 * (1.0 + 1e-3 * (k % 7))
        for piece in range(2):
            for r in range(d):
                acc = g[piece, 0, r, 0] * w + g[piece, 0, r, 1] * 1e-7 + g[piece, 0, r, 2] * 0.1
                for j in range(nc):
                    acc += g[piece, 0, r, 3 + j] * creep[j]
                for c in range(d):
                    acc += phi[piece, 0, r, c] * x[c]
                y[r] = acc
            for r in range(d):
                x[r] = y[r]
            for j in range(nc):
                creep[j] = w + (creep[j] - w) * e_tau[piece, j]
    return x[0]


def _side_by_side(tasks, payload, warm, rounds: int) -> tuple[dict, dict]:
    """The runs as bare tasks on a Dask LocalCluster and on a process pool, both started and warmed
    first, then in alternating rounds (Dask, pool, Dask, pool, ...), so that load from other jobs
    that comes and goes falls on both alike. Per round: the wall time, the CPU time of every process
    of the executor (this process, with Dask's scheduler and client or the pool's feeder, and its
    worker processes) and the CPU time of the runs themselves; CPU time hardly depends on other jobs."""
    results = {"dask": {"rounds_s": [], "cpu_s": [], "task_cpu_s": []},
               "process_pool": {"rounds_s": [], "cpu_s": [], "task_cpu_s": []}}
    start = time.perf_counter()
    context = multiprocessing.get_context("spawn")  # as Dask starts its workers
    with LocalCluster(n_workers=WORKERS, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.CRITICAL) as cluster, Client(cluster) as client, \
            ProcessPoolExecutor(WORKERS, mp_context=context, initializer=install, initargs=(payload, warm)) as pool:
        client.register_plugin(FirmwarePlugin(payload, warm), name="pzc-campaign-bench")  # returns once set up
        results["dask"]["startup_s"] = round(time.perf_counter() - start, 2)
        start = time.perf_counter()
        seen = set()
        while len(seen) < WORKERS:  # both pool processes started and warmed
            seen.update(f.result() for f in [pool.submit(_pid_after, 0.2) for _ in range(WORKERS)])
        results["process_pool"]["startup_s"] = round(time.perf_counter() - start, 2)
        me = psutil.Process()
        pool_pids = set(seen)
        for _ in range(rounds):
            for name, result in results.items():
                procs = [me] + [c for c in me.children(recursive=True) if (c.pid in pool_pids) == (name == "process_pool")]
                before, start = _cpu(procs), time.perf_counter()
                if name == "dask":
                    futures = [client.submit(run_row, *task, pure=False) for task in tasks]
                    rows = [future.result() for future in as_completed(futures)]
                    del futures
                else:
                    rows = list(pool.map(run_row, *zip(*tasks)))
                wall, cpu = time.perf_counter() - start, _cpu(procs) - before
                result["rows"] = rows
                result["rounds_s"].append(round(wall, 3))
                result["cpu_s"].append(round(cpu, 3))
                result["task_cpu_s"].append(round(sum(r["cpu_s"] for r in rows), 3))
    for result in results.values():
        best = int(np.argmin(result["rounds_s"]))
        result["tasks_wall_s"] = result["rounds_s"][best]
        result["median_round_s"] = round(float(np.median(result["rounds_s"])), 3)
        result["overhead_cpu_ms_per_task"] = [round((c - t) / len(tasks) * 1e3, 2) for c, t in
                                             zip(result["cpu_s"], result["task_cpu_s"])]
    return results["dask"], results["process_pool"]


def _cpu(procs) -> float:
    total = 0.0
    for proc in procs:
        try:
            times = proc.cpu_times()
            total += times.user + times.system
        except psutil.NoSuchProcess:
            pass
    return total


def _pid_after(seconds: float) -> int:
    time.sleep(seconds)
    return os.getpid()


def _strip(rows):
    return sorted((tuple((k, v) for k, v in row.items() if k not in ("wall_s", "cpu_s", "worker")) for row in rows),
                  key=lambda r: (r[0][1], r[1][1]))


def main(argv=None, prog: str = "python -m sim.experiments.campaign_bench") -> int:
    """Run the benchmark from the command line.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default: sys.argv[1:]).

    Returns
    -------
    int
        0.
    """
    parser = argparse.ArgumentParser(prog=prog)
    parser.add_argument("--design", default="build/design.json")
    parser.add_argument("--library", default="build/libpzc.so")
    parser.add_argument("-o", "--out", default="build/bench")
    parser.add_argument("--draws", type=int, default=4)
    parser.add_argument("--duration", type=float, default=75.0)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--floor-draws", type=int, default=4)
    args = parser.parse_args(argv)
    return run_cli(prog, lambda: _run(args))


def _run(args) -> int:
    bench_campaign(args.design, args.library, args.out, args.draws, args.duration, args.rounds, args.floor_draws)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
