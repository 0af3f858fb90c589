"""The compiled closed loop's own CPU time per step, on campaign draws (for `campaign_bench`).

    python sim/experiments/loop_probe.py DESIGN LIBRARY DRAWS SECONDS {nominal,effects}

prints one JSON object: the CPU ns per step of each run (`sim.loop.fast_loop`'s compiled loop
call alone, time.thread_time, the best of two) on draws 0..DRAWS-1 of robustness.toml, each
with smc-fixed and pid-fixed, nominal (`without_effects`) or with every effect,
and the file `sim` was imported from. It uses only what both this tree and the frozen baseline
of `campaign_bench.BASELINE_COMMIT` have, so the bench runs it in each, side by side, with
PYTHONPATH naming the tree. Not a test.
"""
from __future__ import annotations

import json
import sys
import time

import sim
import sim.loop.fast_loop as fast_loop
from design.pipeline import read_design
from sim.experiments.campaign_file import draw_scenario, load_campaign
from sim.loop.firmware import Firmware, FirmwareController


def loop_ns_per_step(design_path: str, library: str, draws: int, seconds: float, mode: str) -> list[float]:
    """CPU ns per step of the compiled loop call alone, per run (draw-major, smc then pid).

    Parameters
    ----------
    design_path, library : str
        design.json and the firmware library.
    draws : int
        Draws of robustness.toml.
    seconds : float
        Plant time of each run (s).
    mode : str
        "nominal" (the effects off) or "effects".

    Returns
    -------
    list of float
        ns per step (CPU), the best of two runs of each.
    """
    timed: list[float] = []
    compile_loop = fast_loop._compile

    def timing(*args):  # the loop `run_firmware_loop` gets, wrapped to time its call alone
        loop = compile_loop(*args)

        def timed_loop(*loop_args):
            start = time.thread_time()
            done = loop(*loop_args)
            timed.append(time.thread_time() - start)
            return done
        return timed_loop

    fast_loop._compile = timing
    try:
        return _runs(design_path, library, draws, seconds, mode, timed)
    finally:
        fast_loop._compile = compile_loop


def _runs(design_path, library, draws, seconds, mode, timed):
    """`loop_ns_per_step`'s runs, with `timed` collecting each loop call's CPU time (s)."""
    campaign = load_campaign("robustness")
    design = read_design(design_path)
    fw = Firmware(library)
    result = []
    for i in range(draws):
        for law in ("smc", "pid"):
            scenario = draw_scenario(campaign, i, seconds)
            if mode == "nominal":
                scenario = without_effects(scenario)
            fast_loop.run_firmware_loop(scenario.replace(run={"duration_s": 0.01}), FirmwareController(design, law, "fixed", fw))
            best = float("inf")
            for _ in range(2):
                run = fast_loop.run_firmware_loop(scenario, FirmwareController(design, law, "fixed", fw),
                                                  stop_beyond_m=campaign.divergence_limit_um * 1e-6)
                best = min(best, timed[-1] / len(run["time"]) * 1e9)
            result.append(round(best, 1))
    return result


def without_effects(scenario):
    """The scenario with the plant effects of sim/plant/effects.py off (the nominal kernel runs it).

    Parameters
    ----------
    scenario : Scenario
        A campaign draw.

    Returns
    -------
    Scenario
        The same draw with no DAC delay, an ideal amplifier, no second mode, the PI hysteresis, a
        fixed load cell and no disturbance force (the campaign draws each of these).
    """
    return scenario.replace(signal_chain={"dac_delay_samples": 0.0, "amplifier_bandwidth_Hz": 0.0},
                            second_mode={"modal_gain": 0.0}, hysteresis={"family": "pi"}, load={"motion": "fixed"},
                            disturbance={"kind": "none"})


if __name__ == "__main__":
    design_arg, library_arg, draws_arg, seconds_arg, mode_arg = sys.argv[1:6]
    print(json.dumps({"ns_per_step": loop_ns_per_step(design_arg, library_arg, int(draws_arg), float(seconds_arg), mode_arg),
                      "sim": sim.__file__}))
