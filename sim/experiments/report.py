"""The main job: the paper's Table 2 and figures with the generated firmware in the loop.

    python -m sim report --design build/design.json --library build/libpzc.so --out build/report

Runs table2 and fig11 with four controllers (proposed law and PID, each as fixed-point C
firmware and as the float reference), all on the same plant with the same noise seeds, and
writes table2.json, report.md and the figures into the output folder. Table 2 also gets the
other two firmware flavours in the loop, double and float32 (`FLAVOUR_RUNS`), beside fixed.
"""
from __future__ import annotations

import json
import time
from collections.abc import Mapping
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from design.laws import PidFloat, SmcFloat
from design.pipeline import read_design
from design.typed import Design, typed_design
from sim.experiments.impedance_yield import designed_yield, yield_residual
from sim.experiments.model_error import feedforward_error, feedforward_text
from sim.experiments.report_figures import READING, openloop_report_figures, report_figures
from sim.experiments.robustness_section import claim_statement, read_summary, robustness_markdown
from sim.loop.closed_loop import check_design_scenario, metrics, run_closed_loop
from sim.loop.fast_loop import run_firmware_loop
from sim.loop.firmware import Firmware, FirmwareController
from sim.plant.scenario import load_scenario
from sim.verification.bittrue import BitTrueSmc, from_q
from sim.verification.vectors import closed_loop_records

PAPER = {"pid": {"e_max_um": 3.1, "rms_um": 1.76}, "proposed": {"e_max_um": 1.5, "rms_um": 0.35}}
CONTROLLERS = {"proposed_fixed": ("smc", "fixed"), "proposed_float": ("smc", "float"),
               "pid_fixed": ("pid", "fixed"), "pid_float": ("pid", "float")}
# Table 2's firmware flavours beside fixed: the double and float32 C steps in the loop (table2 only;
# key -> (law, FirmwareController flavour)).
FLAVOUR_RUNS = {"proposed_double": ("smc", "double"), "proposed_float32": ("smc", "float"),
                "pid_double": ("pid", "double"), "pid_float32": ("pid", "float")}
FLAVOUR_METRICS = ("e_max_um", "rms_um", "free_motion_rms_um", "impedance_realisation_rms_um", "peak_contact_force_N")
SIGNALS_KEPT = ("time", "xd", "position", "contact_force", "temperature", "volts", "u", "s", "p_est", "dac_code")


def run_one(design: Design, library: str, scenario_name: str, key: str) -> tuple[str, str, dict, dict, float]:
    """One closed-loop run; returns (scenario, controller, metrics, signals, wall seconds).

    `design` is the typed `Design`.
    """
    design = typed_design(design)
    law, flavour = {**CONTROLLERS, **FLAVOUR_RUNS}[key]
    scenario = load_scenario(scenario_name)
    start = time.perf_counter()
    if key in FLAVOUR_RUNS or flavour == "fixed":  # the C firmware: fixed, double or float32
        run = run_firmware_loop(scenario, FirmwareController(design, law, flavour, Firmware(library)))
    else:
        controller = SmcFloat(design) if law == "smc" else PidFloat(design)
        run = run_closed_loop(scenario, controller, progress=False)
    wall = time.perf_counter() - start
    return scenario_name, key, metrics(run, design), {k: run[k] for k in SIGNALS_KEPT}, wall


def shadow_difference(design: Design, library: str, scenario_name: str, steps: int = 200_000) -> dict:
    """max |u_fixed - u_float| with the float law fed the fixed loop's inputs and state each step.

    `design` is the typed `Design`.
    """
    design = typed_design(design, fixed_point_required=True)
    scenario = load_scenario(scenario_name).replace(run={"duration_s": steps * design.sample_time_s})
    run = run_firmware_loop(scenario, FirmwareController(design, "smc", "fixed", Firmware(library)))
    records = closed_loop_records(run, design)
    fp = design.fixed_point
    fixed, ref = BitTrueSmc(fp), SmcFloat(design)
    f = fp.formats
    worst = 0.0
    for k, (pos, force, xd_q, vd_q, ad_q) in enumerate(records.tolist()):
        if k > 0:
            sync_float_state(ref, fixed, f)
        fixed.step(pos, force, xd_q, vd_q, ad_q)
        ref.step(pos, force, run["xd"][k], run["vd"][k], run["ad"][k])
        worst = max(worst, abs(from_q(fixed.u, f["force"]) - ref.u))
    return {"steps": len(records), "max_abs_u_difference_N": worst,
            "bound_N": fp.quantisation["u_N"]}


def sync_float_state(ref, fixed, f: Mapping[str, int]) -> None:
    """Give the float SMC the fixed SMC's state (exact: every word is a dyadic rational)."""
    words = fixed.words()
    first, x, v, d, fe, u_prev, s = words[:7]  # then u, xp, vp, dp (the float predicts for itself)
    q = lambda value, klass: value * 2.0 ** -f[klass]  # noqa: E731
    ref.first = bool(first)
    ref.observer.s = [q(x, "position"), q(v, "velocity"), q(d, "force")]
    ref.observer.fe_prev = q(fe, "force")  # the force held over the interval
    ref.fe = q(fe, "force")
    ref.u_prev = q(u_prev, "force")
    ref.s = q(s, "sliding")
    ref.compensator.z = [q(z, "normalised") for z in words[11:]]


def build_report(design_path: str, library: str, out_dir: str, workers: int = 2, log=print,
                 campaign_dir: str | None = None) -> dict:
    """Run table2 and fig11 with the four controllers, and the open-loop experiments of Figs. 3-6;
    write table2.json, report.md and the figures.

    Parameters
    ----------
    design_path : str
        design.json.
    library : str
        Firmware library (build/libpzc.so) for the fixed-point runs.
    out_dir : str
        Output folder; made if missing.
    workers : int
        Processes running the closed loops.
    log : callable
        Takes each progress line (str); `print` by default.
    campaign_dir : str, optional
        A campaign's output folder (python -m sim campaign); its summary becomes the report's
        robustness section.

    Returns
    -------
    dict
        table2.json's content: e_max_um and rms_um per controller (um), the paper's figures,
        the proposed law's designed yield beside them (`designed_yield`, um, and `yield_residual`
        per proposed run), wall times (s), every run's metrics, fixed against float (relative
        RMS; the one-step u difference and its bound, N), the feedforward's error (um) and the
        open-loop figures' summary (`openloop`: creep in um and %, loops in um and %, N).
    """
    design = read_design(design_path)
    for name in ("table2", "fig11"):  # before any run: a design made for another Ts or other converters stops here
        check_design_scenario(design, load_scenario(name))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(s, key) for s in ("table2", "fig11") for key in CONTROLLERS] + [("table2", key) for key in FLAVOUR_RUNS]
    results: dict[str, dict] = {"table2": {}, "fig11": {}}
    flavour_results: dict[str, dict] = {}
    signals: dict[tuple[str, str], dict] = {}
    walls = {}
    start = time.perf_counter()
    log(f"running {len(jobs)} closed loops (75 s at 10 kHz each) on {workers} processes ...")
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(run_one, design, library, s, key) for s, key in jobs]
        log("  meanwhile, the open-loop experiments of Figs. 3-6 ...")
        openloop_figures, openloop = openloop_report_figures(out, log=lambda line: None)
        for done, future in enumerate(futures, start=1):
            scenario, key, m, sig, wall = future.result()
            if key in FLAVOUR_RUNS:  # Table 2's flavour columns only: not in the figures or the yield
                flavour_results[key] = m
            else:
                results[scenario][key] = m
                signals[(scenario, key)] = sig
            walls[f"{scenario}/{key}"] = round(wall, 2)
            log(f"  [{done}/{len(jobs)}] {scenario:6s} {key:15s} e_max {m['e_max_um']:.3f} um, "
                f"RMS {m['rms_um']:.3f} um  ({wall:.1f} s)")
    log("  fixed-point against float, state synchronised each step ...")
    shadow = shadow_difference(design, library, "table2")
    log("  the feedforward's model error, at three temperatures ...")
    feedforward = feedforward_error(design.pi_model)
    table2 = {key: {k: results["table2"][key][k] for k in ("e_max_um", "rms_um")} for key in CONTROLLERS}
    summary = {
        **table2,
        **yield_summary(design, results["table2"], {key: signals[("table2", key)] for key in CONTROLLERS}),
        "paper": PAPER,
        "steps": int(len(signals[("table2", "proposed_fixed")]["time"])),
        "wall_s": round(time.perf_counter() - start, 1),
        "wall_s_per_run": walls,
        "beyond_table2": {s: results[s] for s in results},
        "fixed_minus_float": {
            "rms_um_relative": results["table2"]["proposed_fixed"]["rms_um"] / results["table2"]["proposed_float"]["rms_um"] - 1,
            "pid_rms_um_relative": results["table2"]["pid_fixed"]["rms_um"] / results["table2"]["pid_float"]["rms_um"] - 1,
            **shadow,
        },
        "feedforward": feedforward,
        "openloop": openloop,
        "firmware_flavours": flavour_summary(results["table2"], flavour_results),
    }
    (out / "table2.json").write_text(json.dumps(summary, indent=2) + "\n")
    figures = openloop_figures + report_figures(design, signals, out)
    markdown = report_markdown(design, summary, figures)
    if campaign_dir is not None:
        campaign = read_summary(campaign_dir)
        summary["robustness"] = {"campaign_dir": str(campaign_dir), "statement": claim_statement(campaign)}
        markdown += "\n" + "\n".join(robustness_markdown(campaign, campaign_dir, out)) + "\n"
        (out / "table2.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "report.md").write_text(markdown)
    log(table2_text(summary))
    log(feedforward_text(feedforward))
    if campaign_dir is not None:
        log(summary["robustness"]["statement"])
    return summary


def flavour_summary(table2: Mapping[str, dict], flavour_results: Mapping[str, dict]) -> dict:
    """Table 2 per firmware flavour: fixed, double and float32 C in the loop, and float32 against double.

    Parameters
    ----------
    table2 : mapping
        Controller key -> the table2 run's `metrics` (the fixed runs: proposed_fixed, pid_fixed).
    flavour_results : mapping
        `FLAVOUR_RUNS` key -> the table2 run's `metrics` (um, N).

    Returns
    -------
    dict
        Per law ("proposed", "pid"): per flavour ("fixed", "double", "float32") the
        `FLAVOUR_METRICS` (um, N), and "float32_vs_double": each metric's relative difference
        float32 / double - 1 (0 where both are 0).
    """
    out = {}
    for law in ("proposed", "pid"):
        rows = {"fixed": table2[f"{law}_fixed"], "double": flavour_results[f"{law}_double"],
                "float32": flavour_results[f"{law}_float32"]}
        rows = {flavour: {k: m[k] for k in FLAVOUR_METRICS} for flavour, m in rows.items()}
        rel = {k: (rows["float32"][k] / rows["double"][k] - 1 if rows["double"][k] else 0.0) for k in FLAVOUR_METRICS}
        out[law] = {**rows, "float32_vs_double": rel}
    return out


def yield_summary(design: Design, measured: Mapping[str, dict], signals: Mapping[str, dict]) -> dict:
    """table2.json's designed-yield entries: the prediction beside the proposed rows, and each
    proposed run against it.

    Parameters
    ----------
    design : Design
        The design that ran.
    measured : mapping
        Controller key -> the table2 run's `metrics` (um; settle_s in s); the keys that start
        with "proposed" are compared.
    signals : mapping
        Controller key -> the table2 run's kept signals (time in s, position and xd in m).

    Returns
    -------
    dict
        proposed_yield_predicted (`designed_yield` over the table2 reference, in the measured
        runs' window: e_max_um, rms_um in um) and proposed_against_yield (per proposed run,
        `yield_residual`, um).
    """
    scenario = load_scenario("table2")
    proposed = [key for key in measured if key.startswith("proposed")]
    return {"proposed_yield_predicted": designed_yield(scenario, design, measured[proposed[0]]["settle_s"]),
            "proposed_against_yield": {key: yield_residual(signals[key], measured[key], scenario, design) for key in proposed}}


def table2_text(summary: dict) -> str:
    """Table 2 as text: measured e_max and RMS (um) per controller beside the paper's, and under
    the proposed rows the designed yield's prediction (`designed_yield`), when the summary has it.

    Parameters
    ----------
    summary : dict
        `build_report`'s summary (table2.json's content).

    Returns
    -------
    str
        The table, one row per line.
    """
    rows = [("PID, fixed-point C", "pid_fixed", "pid"), ("PID, float", "pid_float", "pid"),
            ("Proposed, fixed-point C", "proposed_fixed", "proposed"), ("Proposed, float", "proposed_float", "proposed")]
    lines = ["Table 2 (table2 scenario, 75 s; errors in um)",
             f"{'controller':30s} {'e_max':>8s} {'RMS':>8s}   {'paper e_max':>11s} {'paper RMS':>9s}"]
    for label, key, paper in rows:
        m, p = summary[key], summary["paper"][paper]
        lines.append(f"{label:30s} {m['e_max_um']:8.3f} {m['rms_um']:8.3f}   {p['e_max_um']:11.2f} {p['rms_um']:9.2f}")
    for law, label in (("pid", "PID"), ("proposed", "Proposed")):
        for flavour, name in (("double", "double C"), ("float32", "float32 C")):
            m = summary.get("firmware_flavours", {}).get(law, {}).get(flavour)
            if m:
                p = summary["paper"][law]
                lines.append(f"{label + ', ' + name:30s} {m['e_max_um']:8.3f} {m['rms_um']:8.3f}   "
                             f"{p['e_max_um']:11.2f} {p['rms_um']:9.2f}")
    y = summary.get("proposed_yield_predicted")
    if y:
        lines.append(f"{'Proposed, designed yield only':30s} {y['e_max_um']:8.3f} {y['rms_um']:8.3f}   "
                     f"{'(predicted)':>11s}")
        lines.append(f"  designed yield: {y['formula']}; kc {y['kc_N_per_m']:.4g} N/m, kb {y['kb_N_per_m']:.4g} N/m, "
                     f"gap {y['gap_um']:g} um")
    return "\n".join(lines)


def report_markdown(design: Design, summary: dict, figures: list[tuple[Path, str]]) -> str:
    """report.md: Table 2 with the designed yield, what the paper leaves open, the feedforward's
    error, the runs beyond Table 2, fixed against float, the design, and the figures.

    Parameters
    ----------
    design : Design
        The design that ran (fixed point required).
    summary : dict
        `build_report`'s summary (table2.json's content).
    figures : list of (Path, str)
        Each figure (beside report.md) and its caption (markdown).

    Returns
    -------
    str
        The markdown text.
    """
    design = typed_design(design, fixed_point_required=True)
    fp, obs, imp, smc = design.fixed_point, design.observer, design.impedance, design.smc
    fit = design.pi_model.get("fit") or {}
    beyond = summary["beyond_table2"]
    y, fixed = summary["proposed_yield_predicted"], summary["proposed_fixed"]
    against = summary["proposed_against_yield"]["proposed_fixed"]
    lines = ["# piezo-fw report", "", "Generated by `make run` (`python -m sim report`).", "",
             "## Table 2", "", "```", table2_text(summary), "```", "",
             f"Errors are x - xd over the whole run after {y['settle_s']:g} s, on the plant's true position.", "",
             "How to read it. The proposed law is an impedance controller: in contact it yields by design.",
             f"Against the load cell (kc {y['kc_N_per_m']:.4g} N/m behind a gap at {y['gap_um']:g} um) the target "
             f"stiffness kb {y['kb_N_per_m']:.4g} N/m asks for",
             f"{y['formula']}, and the row \"designed yield only\" is that",
             "deflection alone along the table2 reference, over the same window with the same definitions: "
             f"e_max {y['e_max_um']:.3f} um, RMS {y['rms_um']:.3f} um,",
             f"against {fixed['e_max_um']:.3f} um and {fixed['rms_um']:.3f} um measured with the fixed-point firmware "
             f"({against['e_max_minus_predicted_um']:+.4f} um and {against['rms_minus_predicted_um']:+.4f} um).",
             "So the proposed rows measure the designed yield, not a control error: a law that tracked xd exactly in",
             "contact would not be realising its target impedance. The law's own error against its designed yield,",
             f"x - xd - yield, has RMS {against['residual_rms_um']:.4f} um and max {against['residual_max_um']:.3f} um "
             "(it bounds both differences above);",
             "its free-motion RMS and its impedance-realisation error (the dynamic target, not the quasi-static one)",
             "are under Beyond Table 2. The PID tracks through the same inverse-PI feedforward, pushing the",
             f"load cell about twice as hard; its gain set here is {design.pid.gain_set!r} (the robust one is a slow PI:",
             "an unmodelled second mode leaves it no derivative; docs/robustness.md), and on this plant it gives",
             f"e_max {summary['pid_fixed']['e_max_um']:.3f} um, RMS {summary['pid_fixed']['rms_um']:.3f} um. The paper's PID "
             "figures are not",
             "reproduced. Both laws were tuned by the same optimiser, cost and budget (sim/loop/tuning.py), run on the",
             "same plant with the same noise seeds.", "",
             "## What the paper leaves open", "",
             "Where the paper gives no value, the scenario files hold this project's reading of it; the figure",
             "captions below say so too.", "",
             f"| figure | the paper says | {READING} |", "|---|---|---|"]
    lines += [f"| {where} | {paper} | {ours} |" for where, paper, ours in paper_readings(y["settle_s"])]
    lines += ["", "The plant's own numbers (stroke, loop width, creep, thermal coefficients, noise) are this project's",
              "model of a stage (the scenario schema, docs/scenario-schema.md), not the paper's measurements.", "",
             "## The feedforward's expected error", "", "```", feedforward_text(summary["feedforward"]), "```", "",
             "The validation error is the identification's k-fold prediction error on blocks it was not",
             "fitted to; the records at other temperatures were never fitted. The feedback corrects what",
             "the feedforward misses; these figures say how much it has to.", "",
             "## Beyond Table 2", "",
             "| scenario | controller | free-motion RMS (um) | impedance-realisation RMS (um) | peak contact force (N) | contact fraction |",
             "|---|---|---|---|---|---|"]
    for scenario, rows in beyond.items():
        for key, m in rows.items():
            lines.append(f"| {scenario} | {key} | {m['free_motion_rms_um']:.4f} | {m['impedance_realisation_rms_um']:.4f} | "
                         f"{m['peak_contact_force_N']:.3f} | {m['contact_fraction']:.3f} |")
    fm = summary["fixed_minus_float"]
    lines += ["", "## Fixed point against float", "",
              f"- Tracking RMS, fixed / float - 1: proposed {fm['rms_um_relative']:+.3%}, PID {fm['pid_rms_um_relative']:+.3%}.",
              f"- One-step |u_fixed - u_float| (float law given the fixed state each step, {fm['steps']} steps of table2): "
              f"max {fm['max_abs_u_difference_N']:.3g} N, computed bound {fm['bound_N']:.3g} N.",
              f"- Expected quantisation error (design): u {fp.quantisation['u_N']:.3g} N, voltage "
              f"{fp.quantisation['voltage_V']:.3g} V, DAC code {fp.quantisation['code']}.", "",
              "## Design summary", "",
              f"- PI model: {fit.get('n_play')} play operators, {fit.get('n_deadzone')} dead zones per side; fit RMS "
              f"{fit.get('rms_pct', float('nan')):.3f} % of range, max {fit.get('max_pct', float('nan')):.3f} %; "
              f"validation RMS {fit.get('validation_rms_pct', float('nan')):.3f} %, max "
              f"{fit.get('validation_max_pct', float('nan')):.3f} %. "
              f"Orders: {(fit.get('selection') or {}).get('reason', 'fixed')}.",
              f"- Inverse table: r' = {np.round(design.pi_model['inverse']['play']['r'], 4).tolist()}, "
              f"w' = {np.round(design.pi_model['inverse']['play']['w'], 4).tolist()}.",
              f"- Observer: bandwidth {obs.bandwidth_Hz:.1f} Hz, eigenvalues "
              f"{[complex(round(a, 5), round(b, 5)) for a, b in obs.report['eigenvalues']]}, Lyapunov min eig P "
              f"{obs.report['lyapunov']['min_eig_P']:.3g}.",
              f"- Target impedance: mb {imp.mb} kg, bb {imp.bb:.4g} N s/m, kb {imp.kb:.4g} N/m: "
              f"{imp.natural_frequency_Hz:.1f} Hz, damping ratio {imp.damping_ratio:.3f} "
              f"(Table 1's bb = {imp.table1.bb} gives {imp.table1.damping_ratio:.4f}).",
              f"- SMC gains ({smc.gain_set}): lambda {smc.lambda_:.4g}, gamma {smc.gamma:.4g} N, phi {smc.phi:.4g} m/s, "
              f"load-cell filter {smc.force_filter_Hz:.4g} Hz. PID: {design.pid.to_dict()}.",
              f"- Q formats ({fp.word_bits}-bit words; fractional bits per class): {dict(fp.formats)}.", "",
              "## Figures", ""]
    for path, caption in figures:
        lines += [f"![{path.stem}]({path.name})", "", f"*{caption}*", ""]
    return "\n".join(lines)


def paper_readings(settle_s: float = 0.5) -> list[tuple[str, str, str]]:
    """The values the paper leaves open, and this project's reading of each, from the scenarios.

    Parameters
    ----------
    settle_s : float
        Start of Table 2's window (s), as `metrics` used it.

    Returns
    -------
    list of (str, str, str)
        Figure, what the paper says, the value used here (units in the text).
    """
    creep, hyst, load, t2, f11 = (load_scenario(n) for n in ("creep", "hysteresis_temperature", "load", "table2", "fig11"))
    ce, he, le = creep.excitation, hyst.excitation, load.excitation
    temp, ref, ld = t2.temperature, t2.reference, t2.load
    kcs = ", ".join(f"{kc / 1e3:g}" for kc in load.openloop.load_stiffnesses_N_per_m)
    return [
        ("Fig. 3", "\"a step voltage\", no height", f"a {ce.offset_V:g} -> {ce.offset_V + ce.amplitude_V:g} V step"),
        ("Fig. 3", "creep \"considerably amplified\" as temperature rises; no temperatures in the text",
         " and ".join(f"{t:g}" for t in creep.openloop.temperatures_C) + " degC (Fig. 4's pair)"),
        ("Fig. 3", "monitored \"for about four minutes\"", f"{creep.run.duration_s - ce.step_time_s:g} s after the step"),
        ("Fig. 4", "\"a sine voltage of 60 of amplitude\": no unit, offset or frequency",
         f"{he.offset_V - he.amplitude_V:g}-{he.offset_V + he.amplitude_V:g} V at {he.frequency_Hz:g} Hz"),
        ("Figs. 5-6", "the load changes according to Fig. 6; no values, no mechanism",
         f"a load cell behind a gap at {load.load.gap_um:g} um, stiffness {kcs} kN/m (the load levels), damping "
         f"{load.load.damping_Ns_per_m:g} N s/m, and without load"),
        ("Figs. 5-6", "no excitation given",
         f"a {le.offset_V - le.amplitude_V:g}-{le.offset_V + le.amplitude_V:g} V sine at {le.frequency_Hz:g} Hz, "
         f"{'/'.join(f'{v:g}' for v in sorted(set(load.temperature.values_C)))} degC"),
        ("Fig. 8", " -> ".join(f"{v:g}" for v in temp.values_C) + f" degC in {temp.times_s[-1]:g} s; no time for the peak",
         "piecewise linear, turning at " + ", ".join(f"{t:g} s" for t in temp.times_s[1:-1])),
        ("Fig. 9", "\"a space between the piezo stage and the load cell\"",
         f"gap {ld.gap_um:g} um, stiffness {ld.stiffness_N_per_m / 1e3:g} kN/m, damping {ld.damping_Ns_per_m:g} N s/m"),
        ("Figs. 10a-b, Table 2", "\"the reference signal\": no amplitude or frequency",
         f"a {ref.frequency_Hz:g} Hz sine from {ref.offset_um - ref.amplitude_um:g} to {ref.offset_um + ref.amplitude_um:g} um"),
        ("Fig. 11", "\"a higher frequency reference signal\"", f"{f11.reference.frequency_Hz:g} Hz, otherwise as table2"),
        ("Table 2", "e_max and RMS \"measured\"; no window, sample rate or definition",
         f"x - xd on the true position after {settle_s:g} s of the {t2.run.duration_s:g} s run, sampled at "
         f"{1e-3 / t2.run.sample_time_s:g} kHz"),
    ]
