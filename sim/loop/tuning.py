"""Tuning both laws with the same optimiser, the same cost and the same budget (docs/laws.md, 3).

Cost of one run (the float reference controller in the loop), after the first 0.5 s:

    J = rms(e_own) / 1 nm  +  EFFORT_WEIGHT * rms(dac(k) - dac(k-1)) / 1 LSB

e_own is the law's own error: for the PID x - xd (it is asked to track); for the SMC x - xd
minus the deflection its target impedance mb x~'' + bb x~' + kb x~ = -Fe prescribes for the
measured contact force (docs/laws.md, 2.2: in contact it is asked to yield). In free motion both are
x - xd. The second term charges control chatter (noise pushed into the actuator), so neither
law can buy tracking with a noisy command. A run that goes unstable (|x - xd| above 20 um, or
not finite) is invalid and costs INVALID_COST times (1 + the fraction of its samples beyond
that), so that among unstable candidates the less unstable one costs less.

Ensemble cost (`ensemble_cost`): the mean of J over the nominal tuning scenario and the eight
perturbed plants of sim/loop/ensemble.py. A candidate is valid only if every plant's run is:
one invalid plant adds at least INVALID_COST / 9 to the mean, far above any valid candidate's
cost, and the search picks its best among valid candidates only. Why the mean with every plant
required valid, and not the worst case: stability on every plant is a hard requirement, but
the performance of the single worst plant is the wrong objective for Powell's line searches.
It is non-smooth (the arg max jumps between plants) and is set by the hardest plant alone (the
one whose hysteresis and temperature the inverse PI model matches worst, where no gain helps),
so the search would stop improving the other eight. The worst plant's cost is reported beside
the mean.

The PID has two more requirements, on its linear loop (design/margins.py):

- phase margin >= 45 degrees and gain margin >= 6 dB on the nominal discrete loop, with the
  firmware's timing and with one more sample of computation delay. A candidate that misses it
  is refused before any run: it costs INVALID_COST times (2 + its shortfall), above any
  candidate that ran, so the line searches still see which way is feasible.
- on each plant of the ensemble, a stable loop with phase margin >= 30 degrees and gain margin
  >= 6 dB (free motion and, with the load cell, in contact: sim.loop.ensemble.linear_stages),
  also at the plant effects' worst corners of the robustness campaign: a sample of DAC delay
  with the amplifier's corner at 1 or 10 kHz on every plant, and the unmodelled second mode
  (1.5-4 kHz, modal gain 0.05, damping 0.01) on the nominal stage (`pid_constraint_stages`).
  The runs themselves have no effects (they would cost 3-5 times more); the corners are
  checked on the linear loop only (design/margins.py, `loop_margins_with_effects`).
  Without it the search settles on a PID that a plant with a tenth of the damping rings with
  (phase margin about 1 degree): valid in a 1.5 s run, unstable on the held-out plant of that
  damping. It is an exterior penalty, MEMBER_MARGIN_PENALTY times the relative shortfall added
  to the cost (a refusal here would leave Powell's coordinate searches stuck on the boundary:
  the integral gain can only grow once the derivative gain has, which no single coordinate
  sees), and a candidate with any shortfall is never picked as the best.

The SMC has no linear loop to check; its certificate, Theorem 1's gamma > |P~|, is reported
per plant by sim/loop/robustness.py.

Optimiser: scipy's bounded Powell in log-parameter space, started from the spec's values (a PID
start that misses the nominal margins is first scaled down, kp, ki and kd together, to the
largest factor that meets them; no run is spent on that). When Powell converges with budget left, it is
restarted from the best point; both laws are offered the same number of cost evaluations (an
evaluation is one call of the objective: an ensemble of runs, or one refused candidate).
SMC searches bb, lambda, gamma, phi, the observer bandwidth and the force filter (mb and kb stay
as asked); PID searches kp, ki, kd and the derivative-filter corner. The tuning runs the float
design, the float reference, but a candidate must also have a fixed-point design (its formats
from the worst-case ranges, without the simulated ones): one the firmware's formats cannot hold
(e.g. a derivative gain whose worst-case command overflows the position class) is refused.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from design.errors import PzcError, ScenarioError
from design.laws import PidFloat, SmcFloat
from design.margins import (MIN_GAIN_MARGIN_DB, MIN_PHASE_MARGIN_DEG, LinearStage, loop_margins,
                            loop_margins_with_effects, pid_loop)
from design.spec import Spec
from design.typed import typed_design
from sim.loop.closed_loop import run_closed_loop, target_impedance_deflection
from sim.loop.ensemble import TUNING_ENSEMBLE, effect_corners, ensemble_scenarios, linear_stages, on_stage
from sim.loop.plant_design import design_from_spec
from sim.plant.scenario import load_scenario
from sim.plant.stage import describe_stage, stage_scenario

EFFORT_WEIGHT = 0.2
INVALID_COST = 1e6
SETTLE_S = 0.5
MAX_ERROR_M = 20e-6
MARGIN_DELAYS = (0, 1)  # samples of computation delay the PID's nominal margins are required at
MEMBER_MIN_PHASE_MARGIN_DEG = 30.0  # the PID's margins required on every ensemble plant's linear loop
MEMBER_MIN_GAIN_MARGIN_DB = 6.0
MEMBER_MARGIN_PENALTY = 1000.0  # cost per unit of relative shortfall of the ensemble plants' margins
BOUND_SLACK = 1.01      # a value within 1 % of a search bound is reported as on it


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
KNOBS = {"smc": SMC_KNOBS, "pid": PID_KNOBS}


def cost(run: dict, target_deflection: np.ndarray | None = None) -> float:
    """The tuning cost of one closed-loop run (module note).

    Parameters
    ----------
    run : dict
        A closed-loop run (`run_closed_loop`), SI units.
    target_deflection : numpy.ndarray, optional
        x~ the law is asked to realise, per sample (m): the SMC's target-impedance deflection;
        None (zero) for a law asked to track.

    Returns
    -------
    float
        J (dimensionless: nm of own-error RMS plus EFFORT_WEIGHT per DAC LSB of RMS code
        step); at least INVALID_COST for an unstable run.
    """
    keep = run["time"] >= SETTLE_S
    err = (run["position"] - run["xd"])[keep]
    bad = ~np.isfinite(err) | (np.abs(np.nan_to_num(err, nan=np.inf)) > MAX_ERROR_M)
    if bad.any():
        return INVALID_COST * (1.0 + float(np.mean(bad)))
    if target_deflection is not None:
        err = err - target_deflection[keep]
    chatter = np.diff(run["dac_code"][keep].astype(float))
    return float(np.sqrt(np.mean(err**2)) / 1e-9 + EFFORT_WEIGHT * np.sqrt(np.mean(chatter**2)))


def law_controller(design, law: str):
    """The float reference controller of one law.

    Parameters
    ----------
    design : Design
        A design (float part suffices).
    law : str
        "smc" or "pid".

    Returns
    -------
    SmcFloat or PidFloat
        The controller.
    """
    return SmcFloat(design) if law == "smc" else PidFloat(design)


def run_cost(run: dict, design, law: str) -> float:
    """J of one run of `law`, with the SMC's own error taken against its target impedance.

    Parameters
    ----------
    run : dict
        A closed-loop run (`run_closed_loop`), SI units.
    design : Design
        The design that ran (its impedance mb, bb, kb for the SMC).
    law : str
        "smc" or "pid".

    Returns
    -------
    float
        J, see `cost`.
    """
    deflection = None
    if law == "smc":
        imp = typed_design(design).impedance
        deflection = target_impedance_deflection(run, imp.mb, imp.bb, imp.kb)
    return cost(run, deflection)


def ensemble_cost(spec: Spec, pi_model, law: str, scenarios) -> dict:
    """Mean cost of one law's design over a list of scenarios (module note).

    Parameters
    ----------
    spec : Spec
        The design spec; the law's gain set in it is used.
    pi_model : PIModel
        Hysteresis model.
    law : str
        "smc" or "pid".
    scenarios : sequence of (str, Scenario)
        Named scenarios (`sim.loop.ensemble.ensemble_scenarios`).

    Returns
    -------
    dict
        cost (the mean J), worst (the largest J), members (name -> J), all dimensionless, and
        invalid (the number of invalid runs; the candidate is valid only if it is 0).

    Raises
    ------
    PzcError
        The design refuses the spec (e.g. DesignError: no fixed-point format holds a signal's
        worst-case range).
    """
    # The fixed-point design from the worst case alone (no simulated ranges): a candidate whose
    # signals the firmware's formats cannot hold is refused here (DesignError), as `tune` counts it.
    design = design_from_spec(spec.replace(fixed_point={"simulation_s": 0.0}), pi_model)
    members = {}
    for name, scenario in scenarios:
        members[name] = run_cost(run_closed_loop(scenario, law_controller(design, law), progress=False), design, law)
    values = list(members.values())
    return {"cost": float(np.mean(values)), "worst": float(max(values)), "members": members,
            "invalid": sum(v >= INVALID_COST for v in values)}


def nominal_pid_margins(spec: Spec, delays=MARGIN_DELAYS) -> dict:
    """The spec's PID margins on its nominal stage, by python-control, at each delay.

    Parameters
    ----------
    spec : Spec
        The design spec: its stage (kg, N s/m, N/m), sample time (s) and selected PID gains.
    delays : sequence of int
        Samples of computation delay beyond the ZOH's.

    Returns
    -------
    dict
        delay (int) -> `design.margins.Margins`.
    """
    stage = LinearStage(spec.stage.mass_kg, spec.stage.damping_Ns_per_m, spec.stage.stiffness_N_per_m)
    return {d: loop_margins(pid_loop(spec.pid_gains, stage, spec.sampling.sample_time_s, d)) for d in delays}


def member_pid_margins(spec: Spec, stages) -> list:
    """The spec's PID margins on each given linear plant, by python-control, with the firmware's timing.

    Parameters
    ----------
    spec : Spec
        The design spec: its sample time (s) and selected PID gains.
    stages : sequence of LinearStage
        The plants' linear parts (`sim.loop.ensemble.linear_stages`).

    Returns
    -------
    list of design.margins.Margins
        One per stage, in order.
    """
    ts = spec.sampling.sample_time_s
    return [loop_margins_with_effects(spec.pid_gains, stage, ts) if stage.has_effects
            else loop_margins(pid_loop(spec.pid_gains, stage, ts, 0)) for stage in stages]


def pid_constraint_stages(scenarios, uncertainty=None) -> list:
    """The linear plants the PID's margins are required on while it is tuned.

    Each scenario's linear loops (free and in contact), as they are and at the plant effects'
    worst corners (a sample of DAC delay with either amplifier corner); and on the first
    (nominal) scenario's free stage, the second mode's corners too (`sim.loop.ensemble.effect_corners`).

    Parameters
    ----------
    scenarios : sequence of (str, Scenario)
        The tuning scenarios, the nominal one first.
    uncertainty : design.uncertainty.Uncertainty, optional
        The declared uncertainty the effects' corners come from; the schema's defaults if None.

    Returns
    -------
    list of LinearStage
    """
    stages = []
    for i, (_, scenario) in enumerate(scenarios):
        for name, stage in linear_stages(scenario).items():
            stages += [stage] + effect_corners(stage, with_mode=(i == 0 and name == "free"), uncertainty=uncertainty)
    return stages


def margin_shortfall(margins: dict, member_margins=()) -> float:
    """How far a set of margins is from the PID's requirement (0 when it is met).

    Parameters
    ----------
    margins : dict
        delay -> `design.margins.Margins` on the nominal loop (`nominal_pid_margins`); required
        PM >= MIN_PHASE_MARGIN_DEG, GM >= MIN_GAIN_MARGIN_DB.
    member_margins : sequence of design.margins.Margins
        Margins on the ensemble plants' loops (`member_pid_margins`); required
        PM >= MEMBER_MIN_PHASE_MARGIN_DEG, GM >= MEMBER_MIN_GAIN_MARGIN_DB.

    Returns
    -------
    float
        Sum of the relative shortfalls (required PM - PM) / required PM and (required GM - GM)
        / required GM where positive, plus 1 per unstable closed loop (dimensionless).
    """
    total = 0.0
    required = [(m, MIN_PHASE_MARGIN_DEG, MIN_GAIN_MARGIN_DB) for m in margins.values()]
    required += [(m, MEMBER_MIN_PHASE_MARGIN_DEG, MEMBER_MIN_GAIN_MARGIN_DB) for m in member_margins]
    for m, pm, gm in required:
        total += max(0.0, (pm - m.phase_margin_deg) / pm)
        total += max(0.0, (gm - m.gain_margin_dB) / gm)
        total += 0.0 if m.closed_loop_stable else 1.0
    return float(total)


def pid_shortfall(spec: Spec, stages=()) -> tuple[float, float]:
    """`margin_shortfall` of the spec's PID: on the nominal loop, and on the given plants' loops.

    Parameters
    ----------
    spec : Spec
        The design spec (stage, sample time, selected PID gains).
    stages : sequence of LinearStage
        The ensemble plants' linear parts.

    Returns
    -------
    tuple of float
        (nominal, plants) shortfalls; 0 where the requirement is met (dimensionless).
    """
    return (margin_shortfall(nominal_pid_margins(spec)),
            margin_shortfall({}, member_pid_margins(spec, stages)))


def _spec_with(spec: Spec, knobs, values) -> Spec:
    sections: dict[str, dict] = {}
    for knob, value in zip(knobs, values):
        sections.setdefault(knob.section, {})[knob.key] = float(value)
    return spec.replace(**sections)


def _feasible_pid_start(spec: Spec, values: np.ndarray, knobs, log) -> np.ndarray:
    """Scale kp, ki and kd together down to the largest factor whose nominal margins hold (bisection)."""
    names = [k.key for k in knobs]
    gains = [names.index(n) for n in ("kp", "ki_per_s", "kd_s")]

    def scaled(factor):
        v = values.copy()
        v[gains] = np.maximum(v[gains] * factor, [knobs[i].low for i in gains])
        return v

    if margin_shortfall(nominal_pid_margins(_spec_with(spec, knobs, values))) == 0.0:
        return values
    low, high = 0.0, 1.0
    for _ in range(30):
        mid = 0.5 * (low + high)
        ok = margin_shortfall(nominal_pid_margins(_spec_with(spec, knobs, scaled(mid)))) == 0.0
        low, high = (mid, high) if ok else (low, mid)
    if low == 0.0:
        return values
    log(f"  pid start misses the margins: kp, ki, kd scaled by {low:.4g} to meet them")
    return scaled(low)


def at_bounds(values: dict, law: str) -> dict:
    """The tuned values that sit on a search bound.

    Parameters
    ----------
    values : dict
        "section.key" -> value, as `tune` returns them.
    law : str
        "smc" or "pid".

    Returns
    -------
    dict
        "section.key" -> "low" or "high", for each value within 1 % of a bound.
    """
    found = {}
    for k in KNOBS[law]:
        v = values[f"{k.section}.{k.key}"]
        if v <= k.low * BOUND_SLACK:
            found[f"{k.section}.{k.key}"] = "low"
        elif v >= k.high / BOUND_SLACK:
            found[f"{k.section}.{k.key}"] = "high"
    return found


def tune(spec: Spec, pi_model, law: str, max_evaluations: int = 60, scenarios=None, log=print) -> dict:
    """Tune one law ("smc" or "pid"); returns the best values found and the cost history.

    Parameters
    ----------
    spec : Spec
        Starting values and everything not tuned; the tuned SMC set and the robust PID set are
        used.
    pi_model : PIModel
        Hysteresis model.
    law : str
        "smc" or "pid".
    max_evaluations : int
        Budget of cost evaluations (calls of the objective: a closed-loop run of every
        scenario, or a refused candidate).
    scenarios : sequence of (str, Scenario), optional
        The runs the cost is averaged over; the nominal "tuning" scenario on the spec's stage
        alone if None (`tuning_scenarios` for the ensemble).
    log : callable
        Takes a line (str) per evaluation; `print` by default.

    Returns
    -------
    dict
        law, values ("section.key" -> value, in the spec key's unit), cost, worst and members
        (the best candidate's mean, largest and per-scenario J), valid (whether any candidate
        was valid on every scenario) and invalid (the best's invalid runs), start_cost, budget,
        evaluations, runs (evaluations that ran the scenarios), refused (evaluations refused
        by the margin constraint or the design), at_bounds, scenarios (names), margins (PID:
        delay -> margins of the best, as dicts) and cost_definition. Costs are dimensionless.
    """
    knobs = KNOBS[law]
    spec, pinned = stage_start(spec)
    own = "gain_set" if law == "smc" else "pid_gain_set"  # each law pins only its own set
    pinned = {section: {k: v for k, v in keys.items() if section != "controller" or k == own}
              for section, keys in pinned.items() if law == "smc" or section == "controller"}
    pinned = {section: keys for section, keys in pinned.items() if keys}
    spec = spec.replace(controller={"gain_set": "tuned", "pid_gain_set": "robust"})
    scenarios = list(scenarios) if scenarios is not None else [("nominal", stage_scenario(spec, load_scenario("tuning")))]
    lows = np.log([k.low for k in knobs])
    highs = np.log([k.high for k in knobs])
    start_values = np.array([min(max(getattr(getattr(spec, k.section), k.key), k.low), k.high) for k in knobs])
    stages = pid_constraint_stages(scenarios) if law == "pid" else []
    if law == "pid":
        start_values = _feasible_pid_start(spec, start_values, knobs, log)
    history: list[dict] = []
    seen: dict[tuple, float] = {}  # a point asked again (a restart's start) costs no evaluation

    def objective(theta):
        values = np.exp(np.clip(theta, lows, highs))
        if tuple(values) in seen:
            return seen[tuple(values)]
        if len(history) >= max_evaluations:
            return history[-1]["cost"] + INVALID_COST  # budget spent: steer Powell to stop
        entry = {"values": values.tolist(), "cost": INVALID_COST, "worst": INVALID_COST, "members": {}, "ran": False,
                 "invalid": len(scenarios)}
        try:
            candidate = _spec_with(spec, knobs, values)
            shortfall, plants_shortfall = pid_shortfall(candidate, stages) if law == "pid" else (0.0, 0.0)
            if shortfall > 0.0:
                entry["cost"] = entry["worst"] = INVALID_COST * (2.0 + shortfall)  # above any candidate that ran
            else:
                entry.update(ensemble_cost(candidate, pi_model, law, scenarios), ran=True)
                entry["cost"] += MEMBER_MARGIN_PENALTY * plants_shortfall
                entry["margin_shortfall"] = plants_shortfall
        except ScenarioError:  # the spec's sample time or converters are not the scenarios': no candidate can run
            raise
        except PzcError:  # e.g. an observer bandwidth the design refuses
            pass
        history.append(entry)
        seen[tuple(values)] = entry["cost"]
        note = "" if entry["ran"] else "  (refused)"
        note += f"  ({entry['invalid']} invalid)" if entry["ran"] and entry["invalid"] else ""
        note += f"  (margin shortfall {entry['margin_shortfall']:.3g})" if entry.get("margin_shortfall") else ""
        log(f"  {law} eval {len(history):3d}/{max_evaluations}: cost {entry['cost']:10.3f} worst {entry['worst']:10.3f}  "
            + " ".join(f"{k.key}={v:.4g}" for k, v in zip(knobs, values)) + note)
        return entry["cost"]

    theta = np.log(start_values)
    best_cost = np.inf
    while len(history) < max_evaluations:
        minimize(objective, theta, method="Powell", bounds=list(zip(lows, highs)),
                 options={"maxfev": max_evaluations - len(history), "xtol": 1e-3, "ftol": 1e-4})
        best = min(history, key=lambda h: h["cost"])
        if best["cost"] >= best_cost:  # a whole restart found nothing better: stop
            break
        best_cost, theta = best["cost"], np.log(best["values"])
    valid = [h for h in history if h["ran"] and h["invalid"] == 0 and not h.get("margin_shortfall")]
    best = min(valid or history, key=lambda h: h["cost"])
    values = {f"{k.section}.{k.key}": v for k, v in zip(knobs, best["values"])}
    result = {
        "law": law,
        "values": values,
        "cost": best["cost"],
        "worst": best["worst"],
        "members": best["members"],
        "valid": bool(valid),
        "invalid": best["invalid"],
        "start_cost": history[0]["cost"],
        "budget": max_evaluations,
        "evaluations": len(history),
        "runs": sum(h["ran"] for h in history),
        "refused": sum(not h["ran"] for h in history),
        "at_bounds": at_bounds(values, law),
        "scenarios": [name for name, _ in scenarios],
        "pinned": pinned,
        "cost_definition": (f"mean over {len(scenarios)} scenario(s) of rms(e_own)/1nm + {EFFORT_WEIGHT} * "
                            f"rms(diff(dac_code)) after {SETTLE_S} s (sim/loop/tuning.py)"),
    }
    if law == "pid":
        best_spec = _spec_with(spec, knobs, best["values"])
        result["margins"] = {d: m.to_dict() for d, m in nominal_pid_margins(best_spec).items()}
        members = member_pid_margins(best_spec, stages)
        result["member_margins"] = {"phase_margin_deg": min(m.phase_margin_deg for m in members),
                                    "gain_margin_dB": min(m.gain_margin_dB for m in members),
                                    "closed_loop_stable": all(m.closed_loop_stable for m in members)}
    return result


def tune_both(spec: Spec, pi_model, max_evaluations: int, ensemble: bool = True, log=print,
              laws=("smc", "pid")) -> list[dict]:
    """Tune the SMC and the PID with the same cost, optimiser and budget.

    Parameters
    ----------
    spec : Spec
        Starting values (see `tune`).
    pi_model : PIModel
        Hysteresis model.
    max_evaluations : int
        Budget of cost evaluations, the same for each law.
    ensemble : bool
        Average the cost over the ensemble on the spec's stage (`tuning_scenarios`); the
        nominal "tuning" scenario on the spec's stage alone if False.
    log : callable
        Takes a line (str) per evaluation.
    laws : sequence of str
        The laws to tune, each with the same budget: both by default.

    Returns
    -------
    list of dict
        `tune`'s result per law, in the order of `laws`.
    """
    scenarios = tuning_scenarios(spec, ensemble)
    log(f"tune: on {describe_stage(spec, load_scenario('tuning'))}"
        + (f", and the {len(scenarios) - 1} perturbed plants of sim/loop/ensemble.py as factors of it" if ensemble else ""))
    return [tune(spec, pi_model, law, max_evaluations, scenarios, log) for law in laws]


def tuning_scenarios(spec: Spec, ensemble: bool = True) -> list:
    """The scenarios tuning averages its cost over, on the spec's stage.

    Parameters
    ----------
    spec : Spec
        The design spec ([stage], [actuator], [sensors]: `sim.plant.stage.stage_scenario`).
    ensemble : bool
        The nominal tuning scenario and the ensemble's members (their perturbations as factors
        of the spec's stage, `sim.loop.ensemble.on_stage`); the nominal one alone if False.

    Returns
    -------
    list of (str, Scenario)
        ("nominal", ...) first, then ("member 1", ...), ...
    """
    nominal = stage_scenario(spec, load_scenario("tuning"))
    if not ensemble:
        return [("nominal", nominal)]
    return ensemble_scenarios(on_stage(TUNING_ENSEMBLE, nominal), nominal=nominal)


def stage_start(spec: Spec) -> tuple[Spec, dict]:
    """The spec with its "stage" gain sets (design/scaling.py) written into [impedance], [tuned] and [pid].

    Tuning moves the [tuned] and [pid] values; a spec that asks for the stage's gains starts
    from them, and the tuned spec must then select the tuned sets and keep the stage's mb and kb.

    Parameters
    ----------
    spec : Spec
        The spec to tune.

    Returns
    -------
    tuple of (Spec, dict)
        The spec to start from, and the sections ("section" -> {key: value}) the tuned spec
        must state besides the tuned values (empty if neither set is "stage").
    """
    derived, pinned = spec.stage_gains, {}
    if spec.controller.gain_set == "stage":
        imp, smc = derived["impedance"], derived["smc"]
        pinned["impedance"] = {"mass_kg": imp["mb"], "stiffness_N_per_m": imp["kb"]}
        spec = spec.replace(impedance=pinned["impedance"], tuned={
            "impedance_damping_Ns_per_m": imp["bb"], "lambda_Ns_per_m": smc["lambda"], "gamma_N": smc["gamma"],
            "phi_m_per_s": smc["phi"], "observer_bandwidth_Hz": derived["observer_bandwidth_Hz"],
            "force_filter_Hz": smc["force_filter_Hz"]})
        pinned.setdefault("controller", {})["gain_set"] = "tuned"
    if spec.controller.pid_gain_set == "stage":
        spec = spec.replace(pid=derived["pid"])
        pinned.setdefault("controller", {})["pid_gain_set"] = "robust"
    return spec, pinned


def tuned_spec_toml(base_name: str, results: list[dict]) -> str:
    """A spec file extending `base_name` with the tuned values.

    Parameters
    ----------
    base_name : str
        The spec the file extends (path relative to the file, or a name).
    results : list of dict
        `tune` results.

    Returns
    -------
    str
        TOML text: `extends`, a comment per law (costs, budget, bounds hit, PID margins) and
        the tuned sections.
    """
    lines = ["# Tuned by `python -m sim tune` (same cost, optimiser and budget for both laws).",
             f'extends = "{base_name}"', ""]
    sections: dict[str, list[str]] = {}
    for result in results:
        lines.append(f"# {result['law']}: cost {result['start_cost']:.3f} -> {result['cost']:.3f} (worst scenario "
                     f"{result['worst']:.3f}) in {result['evaluations']} of {result['budget']} evaluations "
                     f"({result['runs']} ran, {result['refused']} refused); {result['cost_definition']}")
        if result["at_bounds"]:
            lines.append(f"#   on a search bound: {result['at_bounds']}")
        for delay, m in result.get("margins", {}).items():
            lines.append(f"#   nominal loop, {delay} sample(s) of computation delay: phase margin "
                         f"{m['phase_margin_deg']:.1f} deg, gain margin {m['gain_margin_dB']:.2f} dB")
        if "member_margins" in result:
            m = result["member_margins"]
            lines.append(f"#   smallest over the scenarios' loops: phase margin {m['phase_margin_deg']:.1f} deg, "
                         f"gain margin {m['gain_margin_dB']:.2f} dB")
        for section, keys in result.get("pinned", {}).items():  # a "stage" start: select the tuned sets
            for key, value in keys.items():
                entry = f'{key} = "{value}"' if isinstance(value, str) else f"{key} = {value:.6g}"
                if entry not in sections.setdefault(section, []):
                    sections[section].append(entry)
        for dotted, value in result["values"].items():
            section, key = dotted.split(".")
            sections.setdefault(section, []).append(f"{key} = {value:.6g}")
    for section, entries in sections.items():
        lines += ["", f"[{section}]", *entries]
    return "\n".join(lines) + "\n"
