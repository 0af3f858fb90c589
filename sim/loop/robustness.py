"""Robustness report: both laws on the nominal plant, the tuning ensemble and the held-out plants.

Per plant and law: tracking RMS and max of x - xd (um, after the first 0.5 s), the tuning cost
J (sim/loop/tuning.py), and

- PID: gain and phase margins of its discrete loop on that plant's linear part
  (design/margins.py; python-control, cross-checked by the frequency sweep): the plant's m, b
  and k, and an actuator gain g = its stroke / the stroke the PI model was identified on,
  times (1 + thermal.stroke_per_K (T_max - T_ref)) at the run's hottest temperature. With the
  load cell on, the loop in contact (k + kc, b + bc) is computed too and the smaller margins
  of the two are reported (sim.loop.ensemble.linear_stages). The nominal plant's margins are given with the firmware's timing
  and with one more sample of computation delay.
- SMC: max |S| / phi (the sliding term acts as a switching term only where |S| > phi; below, it
  is a linear gain gamma / phi on S) and Theorem 1's condition gamma > |P~|, with

      P~(k) = Pest(k) - Pbar(k),
      Pbar(k) = m xbar'' + b xbar' + k xbar + Febar - u(k)      (the design's nominal m, b, k)

  Pbar(k) is the true perturbation of the nominal model averaged over the sample [t_k, t_k+1)
  in which the law applies u(k) - Pest(k): the mean acceleration and velocity over the sample
  are exact from the plant's states at its ends ((v(k+1) - v(k)) / Ts, (x(k+1) - x(k)) / Ts),
  x and the true contact force Fe are averaged by the trapezoid rule, and u(k) is the force the
  law asked of the actuator after its clamp (k times the clamped displacement). So P~ holds the
  observer's error, the load-cell filter's lag and the one-sample staleness of the estimate:
  everything the sliding term must dominate. The condition is checked against max |P~| after
  the first 0.5 s (the observer's start-up transient is left out, as in the cost).
"""
from __future__ import annotations

import math

import numpy as np

from design.laws import PidFloat, SmcFloat
from design.margins import LinearStage, pid_margins
from design.spec import Spec
from design.typed import typed_design
from sim.loop.closed_loop import metrics, run_closed_loop
from sim.loop.ensemble import HELD_OUT, TUNING_ENSEMBLE, describe, ensemble_scenarios, held_out_scenarios, linear_stages
from sim.loop.plant_design import design_from_spec
from sim.loop.tuning import INVALID_COST, SETTLE_S, member_pid_margins, pid_constraint_stages, run_cost
from sim.plant.scenario import Scenario


class TracedSmc(SmcFloat):
    """SmcFloat that also keeps, per sample, the force it asked of the actuator after the clamp."""

    def reset(self) -> None:
        """Reset the law (SmcFloat.reset) and empty the trace."""
        super().reset()
        self.u_applied: list[float] = []

    def step(self, pos_code: int, force_code: int, xd: float, vd: float, ad: float) -> int:
        """SmcFloat.step, recording k x_applied (N) in `u_applied`.

        Parameters
        ----------
        pos_code : int
            Position ADC code.
        force_code : int
            Force ADC code.
        xd : float
            Reference position (m).
        vd : float
            Reference velocity (m/s).
        ad : float
            Reference acceleration (m/s^2).

        Returns
        -------
        int
            DAC code to hold over the next sample.
        """
        code = super().step(pos_code, force_code, xd, vd, ad)
        self.u_applied.append(self.u_prev)
        return code


def perturbation_error(run: dict, u_applied, design) -> np.ndarray:
    """P~(k) = Pest(k) - Pbar(k) for k = 0 .. n-2 (module note).

    Parameters
    ----------
    run : dict
        An SMC closed-loop run (`run_closed_loop`), SI units.
    u_applied : sequence of float
        Force asked of the actuator per sample, after the clamp (N) (`TracedSmc.u_applied`).
    design : Design
        The design that ran (its nominal m, b, k and Ts).

    Returns
    -------
    numpy.ndarray
        P~ per sample (N), one shorter than the run.
    """
    design = typed_design(design)
    m, b, k, ts = design.stage.m, design.stage.b, design.stage.k, design.sample_time_s
    x, v, fe = run["position"], run["velocity"], run["contact_force"]
    u = np.asarray(u_applied, dtype=float)
    p_bar = (m * np.diff(v) / ts + b * np.diff(x) / ts + k * 0.5 * (x[1:] + x[:-1])
             + 0.5 * (fe[1:] + fe[:-1]) - u[:-1])
    return run["p_est"][:-1] - p_bar


def smc_robustness(run: dict, u_applied, design) -> dict:
    """Whether the sliding term acts, and Theorem 1's condition, on one SMC run.

    Parameters
    ----------
    run : dict
        An SMC closed-loop run, SI units.
    u_applied : sequence of float
        Force asked of the actuator per sample, after the clamp (N).
    design : Design
        The design that ran.

    Returns
    -------
    dict
        max_S_over_phi (whole run) and max_S_over_phi_settled (after SETTLE_S), outside_layer
        (fraction of samples after SETTLE_S with |S| > phi), gamma_N, p_error_max_N,
        p_error_p99_N and p_error_rms_N (|P~| after SETTLE_S, N), theorem1 (gamma > max |P~|)
        and gamma_over_p_error (gamma / max |P~|).
    """
    design = typed_design(design)
    phi, gamma = design.smc.phi, design.smc.gamma
    keep = run["time"] >= SETTLE_S
    ratio = np.abs(run["s"]) / phi
    p_err = np.abs(perturbation_error(run, u_applied, design))[keep[:-1]]
    p_max = float(np.max(p_err))
    return {
        "max_S_over_phi": float(np.max(ratio)),
        "max_S_over_phi_settled": float(np.max(ratio[keep])),
        "outside_layer": float(np.mean(ratio[keep] > 1.0)),
        "gamma_N": gamma,
        "p_error_max_N": p_max,
        "p_error_p99_N": float(np.percentile(p_err, 99)),
        "p_error_rms_N": float(np.sqrt(np.mean(p_err**2))),
        "theorem1": bool(gamma > p_max),
        "gamma_over_p_error": gamma / p_max if p_max > 0 else math.inf,
    }


def plant_pid_margins(design, scenario: Scenario, delay_samples: int = 0) -> dict:
    """The PID's margins on a scenario's linear plant: the smaller of free motion and contact.

    Parameters
    ----------
    design : Design
        The design (its PID gains and sample time).
    scenario : Scenario
        The plant.
    delay_samples : int
        Whole samples of computation delay beyond the ZOH's.

    Returns
    -------
    dict
        phase_margin_deg, gain_margin_dB (the smaller over the loops), closed_loop_stable (all
        loops), agree (both routes agree on every loop), and loops: loop name -> `pid_margins`.
    """
    design = typed_design(design)
    loops = {name: pid_margins(design.pid, stage, design.sample_time_s, delay_samples)
             for name, stage in linear_stages(scenario).items()}
    first = [m["control"] for m in loops.values()]
    return {"phase_margin_deg": min(m["phase_margin_deg"] for m in first),
            "gain_margin_dB": min(m["gain_margin_dB"] for m in first),
            "closed_loop_stable": all(m["closed_loop_stable"] for m in first),
            "agree": all(m["agree"] for m in loops.values()), "loops": loops}


def _figures(run: dict, design, law: str) -> dict:
    j = run_cost(run, design, law)
    m = metrics(run, design, SETTLE_S)
    return {"cost": j, "valid": j < INVALID_COST, "rms_um": m["rms_um"], "e_max_um": m["e_max_um"],
            "free_motion_rms_um": m["free_motion_rms_um"],
            "impedance_realisation_rms_um": m["impedance_realisation_rms_um"],
            "contact_fraction": m["contact_fraction"]}


def robustness_report(spec: Spec, pi_model, scenarios=None) -> dict:
    """Both laws of a spec on each plant: tracking, cost, PID margins, SMC sliding and Theorem 1.

    Parameters
    ----------
    spec : Spec
        The design spec (its selected gain sets).
    pi_model : PIModel
        Hysteresis model.
    scenarios : sequence of (str, Scenario), optional
        The plants; the ensemble (`ensemble_scenarios`) then the held-out plants if None.

    Returns
    -------
    dict
        gains (the design's smc and pid sections), nominal_margins (delay -> `pid_margins` on
        the spec's nominal stage), corner_margins (the PID on the effects' corner loops: how
        many, how many stable, smallest PM in degrees and GM in dB), plants (name -> {description, smc: figures and
        `smc_robustness`, pid: figures and `plant_pid_margins`}). Figures: cost (J), valid,
        rms_um, e_max_um, free_motion_rms_um, impedance_realisation_rms_um (um),
        contact_fraction.
    """
    scenarios = list(scenarios) if scenarios is not None else ensemble_scenarios() + held_out_scenarios()
    design = design_from_spec(spec, pi_model, fixed_point=False)
    nominal_stage = LinearStage(spec.stage.mass_kg, spec.stage.damping_Ns_per_m, spec.stage.stiffness_N_per_m)
    report = {"gains": {"smc": design.smc.to_dict(), "pid": design.pid.to_dict(),
                        "impedance_bb": design.impedance.bb, "observer_bandwidth_Hz": design.observer.bandwidth_Hz},
              "nominal_margins": {d: pid_margins(design.pid, nominal_stage, design.sample_time_s, d) for d in (0, 1)},
              "plants": {}}
    corners = [stage for stage in pid_constraint_stages(ensemble_scenarios()) if stage.has_effects]
    at_corners = member_pid_margins(spec, corners)
    report["corner_margins"] = {"loops": len(corners), "stable": sum(bool(m.closed_loop_stable) for m in at_corners),
                                "phase_margin_deg": min(m.phase_margin_deg for m in at_corners),
                                "gain_margin_dB": min(m.gain_margin_dB for m in at_corners)}
    overrides = {**{f"member {i}": o for i, o in enumerate(TUNING_ENSEMBLE, 1)},
                 **{f"held out {i}": o for i, o in enumerate(HELD_OUT, 1)}}
    for name, scenario in scenarios:
        smc = TracedSmc(design)
        run = run_closed_loop(scenario, smc, progress=False)
        smc_part = {**_figures(run, design, "smc"), **smc_robustness(run, smc.u_applied, design)}
        run = run_closed_loop(scenario, PidFloat(design), progress=False)
        pid_part = {**_figures(run, design, "pid"), "margins": plant_pid_margins(design, scenario)}
        report["plants"][name] = {"description": describe(overrides[name]) if name in overrides else "nominal",
                                  "smc": smc_part, "pid": pid_part}
    return report


def _num(value: float, digits: int = 3) -> str:
    return "inf" if math.isinf(value) else f"{value:.{digits}g}"


def report_markdown(reports: dict) -> str:
    """Markdown tables comparing gain sets, one table per law, a row per plant.

    Parameters
    ----------
    reports : dict
        Label (e.g. "old", "new") -> `robustness_report` result, all on the same plants.

    Returns
    -------
    str
        Markdown: the gains and nominal PID margins of each label, then the SMC table (tracking
        RMS / max in um, its own errors: free-motion and impedance-realisation RMS in um, J,
        max |S|/phi, gamma and max |P~| in N, Theorem 1) and the PID table
        (tracking RMS / max in um, J, phase margin in degrees / gain margin in dB on the
        plant's linear loop).
    """
    labels = list(reports)
    plants = list(next(iter(reports.values()))["plants"])
    lines = ["## Gains", ""]
    for label in labels:
        r = reports[label]
        g, p = r["gains"]["smc"], r["gains"]["pid"]
        lines.append(f"- {label}: SMC bb {r['gains']['impedance_bb']:.4g} N s/m, lambda {g['lambda']:.4g} N s/m, "
                     f"gamma {g['gamma']:.4g} N, phi {g['phi']:.4g} m/s, observer {r['gains']['observer_bandwidth_Hz']:.4g} Hz, "
                     f"force filter {g['force_filter_Hz']:.4g} Hz; PID ({p.get('gain_set', '?')}) kp {p['kp']:.4g}, "
                     f"ki {p['ki_per_s']:.4g} 1/s, kd {p['kd_s']:.4g} s, filter {p['derivative_filter_Hz']:.4g} Hz")
        for delay, m in r["nominal_margins"].items():
            c, w = m["control"], m["sweep"]
            lines.append(f"  - PID nominal loop, {delay} extra sample(s) of delay: PM {c['phase_margin_deg']:.2f} deg "
                         f"(sweep {w['phase_margin_deg']:.2f}) at {c['gain_crossover_Hz']:.1f} Hz, GM "
                         f"{c['gain_margin_dB']:.2f} dB (sweep {w['gain_margin_dB']:.2f}) at {c['phase_crossover_Hz']:.1f} Hz, "
                         f"closed loop {'stable' if c['closed_loop_stable'] else 'UNSTABLE'}")
        if "corner_margins" in r:
            cm = r["corner_margins"]
            lines.append(f"  - PID at the plant effects' corners (sim/loop/tuning.py, pid_constraint_stages: a sample of "
                         f"DAC delay, amplifier 1 or 10 kHz, on every ensemble plant; the second mode 1.5-4 kHz, gain "
                         f"0.05, damping 0.01, on the nominal stage): stable on {cm['stable']} of {cm['loops']} loops, "
                         f"smallest PM {cm['phase_margin_deg']:.1f} deg, GM {cm['gain_margin_dB']:.1f} dB")
    lines += ["", "## SMC", "",
              "| plant | " + " | ".join(f"{lab}: rms / max um | {lab}: free / realisation rms um | {lab}: J | "
                                        f"{lab}: max S/phi | {lab}: gamma vs max P~ N" for lab in labels) + " |",
              "|---|" + "---|---|---|---|---|" * len(labels)]
    for plant in plants:
        cells = []
        for label in labels:
            f = reports[label]["plants"][plant]["smc"]
            track = f"{f['rms_um']:.3f} / {f['e_max_um']:.3f}" if f["valid"] else "unstable"
            th1 = f"{_num(f['gamma_N'])} {'>' if f['theorem1'] else '<'} {_num(f['p_error_max_N'])} ({'holds' if f['theorem1'] else 'fails'})"
            own = f"{f['free_motion_rms_um']:.4f} / {f['impedance_realisation_rms_um']:.4f}"
            cells += [track, own, _num(f["cost"], 4), _num(f["max_S_over_phi"]), th1]
        lines.append(f"| {plant} ({reports[labels[0]]['plants'][plant]['description']}) | " + " | ".join(cells) + " |")
    lines += ["", "## PID", "",
              "| plant | " + " | ".join(f"{lab}: rms / max um | {lab}: J | {lab}: PM deg / GM dB" for lab in labels) + " |",
              "|---|" + "---|---|---|" * len(labels)]
    for plant in plants:
        cells = []
        for label in labels:
            f = reports[label]["plants"][plant]["pid"]
            m = f["margins"]
            track = f"{f['rms_um']:.3f} / {f['e_max_um']:.3f}" if f["valid"] else "unstable"
            margin = (f"{m['phase_margin_deg']:.1f} / {m['gain_margin_dB']:.1f}" if m["closed_loop_stable"]
                      else f"unstable ({m['phase_margin_deg']:.1f} / {m['gain_margin_dB']:.1f})")
            cells += [track, _num(f["cost"], 4), margin]
        lines.append(f"| {plant} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
