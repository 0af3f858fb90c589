"""Tuning both laws with the same optimiser, the same cost and the same budget (DESIGN 3.5).

Cost, on the nominal plant (sim/plant/scenarios/tuning.toml, the float reference controller in the
loop), after the first 0.5 s:

    J = rms(x - xd) / 1 nm  +  EFFORT_WEIGHT * rms(dac(k) - dac(k-1)) / 1 LSB

The first term is tracking; the second charges control chatter (noise pushed into the
actuator), so neither law can buy tracking with a noisy command. A run that goes unstable or
sits on the voltage limits costs INVALID_COST.

Optimiser: scipy's bounded Powell in log-parameter space, started from the spec's values,
stopped after the same number of cost evaluations for both laws.
SMC searches bb, lambda, gamma, phi and the observer bandwidth (mb and kb stay as asked);
PID searches kp, ki, kd and the derivative-filter corner.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from design.errors import PzcError
from design.laws import PidFloat, SmcFloat
from design.spec import Spec
from sim.loop.closed_loop import run_closed_loop
from sim.loop.plant_design import design_from_spec
from sim.plant.scenario import load_scenario

EFFORT_WEIGHT = 0.2
INVALID_COST = 1e6
SETTLE_S = 0.5


@dataclass(frozen=True)
class Knob:
    section: str
    key: str
    low: float
    high: float


SMC_KNOBS = (
    Knob("tuned", "impedance_damping_Ns_per_m", 5.0, 600.0),
    Knob("tuned", "lambda_Ns_per_m", 0.01, 1e4),
    Knob("tuned", "gamma_N", 1.0, 1e4),
    Knob("tuned", "phi_m_per_s", 1e-5, 1.0),
    Knob("tuned", "observer_bandwidth_Hz", 50.0, 1500.0),
    Knob("tuned", "force_filter_Hz", 20.0, 1900.0),
)
PID_KNOBS = (
    Knob("pid", "kp", 0.01, 20.0),
    Knob("pid", "ki_per_s", 1.0, 1e5),
    Knob("pid", "kd_s", 1e-7, 1e-2),
    Knob("pid", "derivative_filter_Hz", 50.0, 1900.0),
)


def cost(run: dict) -> float:
    keep = run["time"] >= SETTLE_S
    err = (run["position"] - run["xd"])[keep]
    if not np.all(np.isfinite(err)) or np.max(np.abs(err)) > 20e-6:
        return INVALID_COST
    chatter = np.diff(run["dac_code"][keep].astype(float))
    return float(np.sqrt(np.mean(err**2)) / 1e-9 + EFFORT_WEIGHT * np.sqrt(np.mean(chatter**2)))


def _spec_with(spec: Spec, knobs, values) -> Spec:
    sections: dict[str, dict] = {}
    for knob, value in zip(knobs, values):
        sections.setdefault(knob.section, {})[knob.key] = float(value)
    return spec.replace(**sections)


def evaluate(spec: Spec, pi_model, law: str, scenario) -> float:
    design = design_from_spec(spec, pi_model)
    controller = SmcFloat(design) if law == "smc" else PidFloat(design)
    return cost(run_closed_loop(scenario, controller, progress=False))


def tune(spec: Spec, pi_model, law: str, max_evaluations: int = 60, scenario=None, log=print) -> dict:
    """Tune one law ("smc" or "pid"); returns the best values found and the cost history.

    Parameters
    ----------
    spec : Spec
        Starting values and everything not tuned; the tuned gain set is used.
    pi_model : PIModel or None
        Hysteresis model; identified from the plant's record if None.
    law : str
        "smc" or "pid".
    max_evaluations : int
        Budget of cost evaluations (closed-loop runs).
    scenario : Scenario, optional
        The run the cost is measured on; the "tuning" scenario if None.
    log : callable
        Takes a line (str) per evaluation; `print` by default.

    Returns
    -------
    dict
        law, values ("section.key" -> value, in the spec key's unit), cost and start_cost
        (dimensionless, see the module note), evaluations and cost_definition.
    """
    knobs = SMC_KNOBS if law == "smc" else PID_KNOBS
    spec = spec.replace(controller={"gain_set": "tuned"})
    scenario = scenario or load_scenario("tuning")
    lows = np.log([k.low for k in knobs])
    highs = np.log([k.high for k in knobs])
    start = np.log([max(getattr(getattr(spec, k.section), k.key), k.low) for k in knobs])
    start = np.minimum(start, highs)
    history: list[tuple[list[float], float]] = []

    def objective(theta):
        if len(history) >= max_evaluations:
            return history[-1][1] + INVALID_COST  # budget spent: steer Powell to stop
        values = np.exp(np.clip(theta, lows, highs))
        try:
            j = evaluate(_spec_with(spec, knobs, values), pi_model, law, scenario)
        except PzcError:  # e.g. an observer bandwidth the design refuses
            j = INVALID_COST
        history.append((values.tolist(), j))
        log(f"  {law} eval {len(history):3d}/{max_evaluations}: cost {j:10.3f}  " +
            " ".join(f"{k.key}={v:.4g}" for k, v in zip(knobs, values)))
        return j

    minimize(objective, start, method="Powell", bounds=list(zip(lows, highs)),
             options={"maxfev": max_evaluations, "xtol": 1e-3, "ftol": 1e-4})
    valid = [h for h in history if h[1] < INVALID_COST]
    best_values, best_cost = min(valid or history, key=lambda h: h[1])
    return {
        "law": law,
        "values": {f"{k.section}.{k.key}": v for k, v in zip(knobs, best_values)},
        "cost": best_cost,
        "start_cost": history[0][1],
        "evaluations": len(history),
        "cost_definition": f"rms(e)/1nm + {EFFORT_WEIGHT} * rms(diff(dac_code)) after {SETTLE_S} s on {scenario.run.name}",
    }


def tuned_spec_toml(base_name: str, results: list[dict]) -> str:
    """A spec file extending `base_name` with the tuned values."""
    lines = ["# Tuned by `python -m sim tune` (same cost and budget for both laws).",
             f'extends = "{base_name}"', ""]
    sections: dict[str, list[str]] = {}
    for result in results:
        lines.append(f"# {result['law']}: cost {result['start_cost']:.3f} -> {result['cost']:.3f} "
                     f"in {result['evaluations']} evaluations; {result['cost_definition']}")
        for dotted, value in result["values"].items():
            section, key = dotted.split(".")
            sections.setdefault(section, []).append(f"{key} = {value:.6g}")
    for section, entries in sections.items():
        lines += ["", f"[{section}]", *entries]
    return "\n".join(lines) + "\n"

