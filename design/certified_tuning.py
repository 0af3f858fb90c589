"""Tuning a law under its certificate, on the linear loops alone.

The certificate (design/certify.py) asks for a disk margin alpha >= `min_disk_margin` at every
corner of the declared uncertainty. The gains tuned by simulation on the nominal plant and its
ensemble (sim/loop/tuning.py) hold on none of the corners with a damping of 0.1 x the nominal:
the law cancels the modelled damping b v^ and stiffness k x^ and rebuilds the target impedance
from the observer's estimates, so where the observer lags (a lightly damped first resonance, a
structural mode at 1.5-4 kHz behind a sample of delay) an over-estimated b or k feeds back
as negative damping or stiffness. The law's stage model is therefore a design choice here, not
the spec's stage: `tuned.model_*_factor` scale the m, b, k the law and its observer are built on.

The search (`tune_certified`):

- knobs: the observer bandwidth, the model's three factors, lambda, gamma (phi is kept: inside
  the boundary layer only lambda + gamma / phi acts, and a wide layer keeps the law linear), the
  target damping bb and the load-cell filter's corner; each searched on a log scale;
- objective: the nominal loop's sensitivity of the position to an input disturbance,
  |P S|, at 1, 2, 3, 5, 10 and 30 Hz, each weighted by 1/f (hysteresis residuals and creep fall
  off with frequency), root-mean-square (`low_frequency_sensitivity`);
- constraint: the smallest alpha over the corners (the resonance band on a coarser grid,
  `SEARCH_MODE_STEP_HZ`) at least `min_disk_margin + SEARCH_SLACK`, as a penalty;
- optimiser: scipy's Nelder-Mead, restarted from its last point, within an evaluation budget.

The PID's [pid] set is searched the same way (kp, ki, kd and the derivative filter), with the
same objective, constraint, optimiser and budget. The result is a spec section; `python -m sim design` then certifies it on the full grid. The
tuning uses LAPACK eigenvalues and solves, so its last digits may differ between machines: the
values it prints (6 significant digits) are inputs of a spec, and the certificate of the design
built from them is what is checked machine-independently (design/certify.py, numerics).
"""
from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from design.certify import (STABLE_RADIUS, _response, closed_loop_matrix, corner_plant, frequency_grid, law_controller,
                            plant_response)
from design.pipeline import law_sections
from design.spec import Spec
from design.uncertainty import Corner, corners

SEARCH_MODE_STEP_HZ = 500.0   # the resonance band's grid during the search (the certificate's is finer)
SEARCH_SLACK = 0.03           # alpha asked beyond min_disk_margin during the search, for the finer grid
UNSTABLE_SLOPE = 100.0        # the signed alpha's slope in the closed loop's spectral radius beyond 1
PENALTY = 50.0                # objective cost per unit of alpha short of the search's target
SENSITIVITY_HZ = (1.0, 2.0, 3.0, 5.0, 10.0, 30.0)
KNOBS = {  # per law: the spec section it tunes, and each key's search bounds (schema units)
    "smc": ("tuned", {"observer_bandwidth_Hz": (10.0, 1500.0), "model_mass_factor": (0.1, 10.0),
                      "model_damping_factor": (0.01, 10.0), "model_stiffness_factor": (0.1, 20.0),
                      "lambda_Ns_per_m": (1e-3, 1e3), "gamma_N": (1e-3, 1e4), "impedance_damping_Ns_per_m": (1.0, 1e5),
                      "force_filter_Hz": (5.0, 4000.0)}),
    "pid": ("pid", {"kp": (1e-3, 20.0), "ki_per_s": (0.1, 1e5), "kd_s": (1e-9, 1e-2), "derivative_filter_Hz": (5.0, 4000.0)}),
}
GAIN_SET = {"smc": {"gain_set": "tuned"}, "pid": {"pid_gain_set": "robust"}}


@dataclass
class CornerSet:
    """The corner plants of a search, their frequency responses and state-space forms."""
    plants: list
    omega: np.ndarray
    responses: np.ndarray   # (corner, frequency, output): P(e^{j w Ts}) x_cmd -> [y, Fe]
    systems: list
    by_size: dict           # state count -> corner indices: the eigenvalue batches, one per size

    @classmethod
    def of(cls, spec: Spec, mode_step_Hz: float | None = SEARCH_MODE_STEP_HZ) -> "CornerSet":
        """The spec's corners, the resonance band on a grid of `mode_step_Hz` (Hz).

        Parameters
        ----------
        spec : Spec
            The design spec ([stage], [uncertainty], [sampling]).
        mode_step_Hz : float or None
            Grid step across the resonance band (Hz); the spec's own if None.

        Returns
        -------
        CornerSet
            The corners with their responses on design/certify.py's frequency grid.
        """
        u, ts = spec.uncertainty, spec.sampling.sample_time_s
        plants = corners(spec.stage, u, mode_step_Hz)
        omega = frequency_grid(ts, u.mode_frequency_Hz if u.mode_gain_max else (), u.mode_damping_min)
        responses = np.array([plant_response(c, ts)(omega)[:, :, 0] for c in plants])
        systems = [corner_plant(c, ts) for c in plants]
        by_size = defaultdict(list)
        for i, system in enumerate(systems):
            by_size[system.A.shape[0]].append(i)
        return cls(plants, omega, responses, systems, {n: np.array(members) for n, members in by_size.items()})

    def alphas(self, controller, ts: float, signed: bool = False) -> np.ndarray:
        """Each corner's disk margin alpha (0 where the closed loop is unstable).

        Parameters
        ----------
        controller : design.certify.StateSpace
            The law as a linear system, [y (m), Fe (N)] -> x_cmd (m).
        ts : float
            Sample time (s).
        signed : bool
            Where the loop is unstable, give -UNSTABLE_SLOPE x (largest |eigenvalue| - 1)
            instead of 0, so that a search can climb out of instability.

        Returns
        -------
        numpy.ndarray
            alpha per corner (dimensionless), unrounded.
        """
        k = _response(controller, np.exp(1j * self.omega * ts))[:, 0, :]
        loop = -(self.responses[:, :, 0] * k[None, :, 0] + self.responses[:, :, 1] * k[None, :, 1])
        alpha = 2.0 / np.max(np.abs(1 - loop) / np.abs(1 + loop), axis=1)
        for members in self.by_size.values():
            mats = np.array([closed_loop_matrix(self.systems[i], controller) for i in members])
            radius = np.max(np.abs(np.linalg.eigvals(mats)), axis=1)
            unstable = radius >= STABLE_RADIUS
            alpha[members[unstable]] = -UNSTABLE_SLOPE * (radius[unstable] - STABLE_RADIUS) if signed else 0.0
        return alpha


def nominal_corner(spec: Spec) -> Corner:
    """The spec's nominal plant as a corner: its stage, unit gain, free motion, no effects.

    Parameters
    ----------
    spec : Spec
        The design spec.

    Returns
    -------
    Corner
        m (kg), b (N s/m), k (N/m) of [stage]; every effect off.
    """
    st = spec.stage
    return Corner(m=st.mass_kg, b=st.damping_Ns_per_m, k=st.stiffness_N_per_m, gain=1.0, kc=0.0, bc=0.0,
                  dac_delay_samples=0.0, amplifier_bandwidth_Hz=0.0, sensor_bandwidth_Hz=0.0,
                  mode_frequency_Hz=0.0, mode_gain=0.0, mode_damping=spec.uncertainty.mode_damping_min)


def low_frequency_sensitivity(controller, spec: Spec) -> float:
    """The nominal loop's input-disturbance sensitivity: RMS over SENSITIVITY_HZ of |P S| / f.

    Parameters
    ----------
    controller : design.certify.StateSpace
        The law as a linear system.
    spec : Spec
        The design spec (its nominal stage and sample time).

    Returns
    -------
    float
        Metres of position per metre of input disturbance, each frequency weighted by 1 Hz / f.
    """
    ts = spec.sampling.sample_time_s
    hz = np.array(SENSITIVITY_HZ)
    omega = 2 * math.pi * hz
    p = plant_response(nominal_corner(spec), ts)(omega)[:, :, 0]
    k = _response(controller, np.exp(1j * omega * ts))[:, 0, :]
    loop = -(p[:, 0] * k[:, 0] + p[:, 1] * k[:, 1])
    return float(np.sqrt(np.mean((np.abs(p[:, 0] / (1 + loop)) / hz) ** 2)))


def tuned_values(spec: Spec, law: str = "smc") -> dict:
    """The spec's values of one law's knobs.

    Parameters
    ----------
    spec : Spec
        The design spec.
    law : str
        "smc" ([tuned]) or "pid" ([pid]).

    Returns
    -------
    dict
        Knob key (`KNOBS`) -> value, in the schema's units.
    """
    section, keys = KNOBS[law]
    return {key: getattr(getattr(spec, section), key) for key in keys}


def candidate(spec: Spec, values: dict, law: str = "smc") -> tuple[Spec, object]:
    """The spec with these values of a law's knobs, and the law's linear system built from it.

    Parameters
    ----------
    spec : Spec
        The design spec.
    values : dict
        Knob key -> value (schema units) of the law's section (`KNOBS`).
    law : str
        "smc" or "pid".

    Returns
    -------
    (Spec, design.certify.StateSpace)
        The changed spec (the law's tuned gain set chosen) and the law's linear system.
    """
    new = spec.replace(**{KNOBS[law][0]: values}, controller=GAIN_SET[law])
    return new, law_controller(law_sections(new), law)


def tune_certified(spec: Spec, law: str = "smc", evaluations: int = 600, restarts: int = 3, log=print) -> dict:
    """A law's values of least low-frequency sensitivity whose disk margin holds at every corner.

    Parameters
    ----------
    spec : Spec
        The design spec; the law's values in it are the start, its [uncertainty] the corners.
    law : str
        "smc" (the [tuned] set) or "pid" (the [pid] set).
    evaluations : int
        Budget of objective evaluations (each about a second: one law, about 1300 corners).
    restarts : int
        Nelder-Mead runs, each from the last one's point, sharing the budget.
    log : callable
        Progress lines (str).

    Returns
    -------
    dict
        values (the best feasible values, or the least infeasible if none was), feasible (bool),
        alpha (the smallest over the search's corners), sensitivity (m/m, see
        `low_frequency_sensitivity`), start (the start's alpha and sensitivity), evaluations.
    """
    ts, need = spec.sampling.sample_time_s, spec.uncertainty.min_disk_margin + SEARCH_SLACK
    search = CornerSet.of(spec)
    start, bounds = tuned_values(spec, law), KNOBS[law][1]
    x0 = np.log([start[key] for key in bounds])
    lo, hi = (np.log([bounds[key][i] for key in bounds]) for i in (0, 1))
    best = {"values": start, "feasible": False, "alpha": -1.0, "sensitivity": math.inf}
    count = [0]

    def figures(x):
        values = dict(zip(bounds, (float(v) for v in np.exp(np.clip(x, lo, hi)))))
        _, controller = candidate(spec, values, law)
        alphas = search.alphas(controller, ts, signed=True)  # the mean pulls every corner, the minimum the worst
        return values, float(np.min(alphas)), float(np.mean(np.minimum(alphas, need))), low_frequency_sensitivity(controller, spec)

    def objective(x):
        count[0] += 1
        values, alpha, mean_alpha, sens = figures(x)
        if alpha >= need and sens < best["sensitivity"]:
            best.update(values=values, feasible=True, alpha=alpha, sensitivity=sens)
        elif not best["feasible"] and alpha > best["alpha"]:
            best.update(values=values, alpha=alpha, sensitivity=sens)
        if count[0] % 50 == 0:
            log(f"  {count[0]} evaluations: best alpha {max(best['alpha'], 0.0):.3f}, sensitivity {best['sensitivity']:.4g}"
                f"{'' if best['feasible'] else ' (none feasible yet)'}")
        return (math.log(sens) + PENALTY * (max(0.0, need - alpha) + need - mean_alpha)
                + 10.0 * float(np.sum(np.abs(x - np.clip(x, lo, hi)))))

    _, alpha0, _, sens0 = figures(x0)
    alpha0 = max(alpha0, 0.0)  # a signed alpha below 0 is an unstable loop: its disk margin is 0
    log(f"start: alpha {alpha0:.3f} over {len(search.plants)} corners (need {need:.3f}), sensitivity {sens0:.4g}")
    x = x0
    for _ in range(restarts):
        x = minimize(objective, x, method="Nelder-Mead",
                     options={"maxfev": max(evaluations // restarts, 1), "xatol": 1e-3, "fatol": 1e-5}).x
    return {**best, "alpha": max(best["alpha"], 0.0), "start": {"alpha": alpha0, "sensitivity": sens0},
            "evaluations": count[0]}


def tuned_toml(result: dict, spec: Spec, law: str = "smc") -> str:
    """The law's section for a spec file, with a comment that says how it was obtained.

    Parameters
    ----------
    result : dict
        `tune_certified`'s result.
    spec : Spec
        The spec it was tuned from (the SMC's phi is kept from it).
    law : str
        "smc" or "pid".

    Returns
    -------
    str
        TOML text.
    """
    section = KNOBS[law][0]
    lines = [f"# python -m design tune-certified --law {law}: {result['evaluations']} evaluations; smallest alpha "
             f"{result['alpha']:.3f} over the search's corners (resonance band every {SEARCH_MODE_STEP_HZ:g} Hz), "
             f"low-frequency sensitivity {result['sensitivity']:.4g} (start: alpha {result['start']['alpha']:.3f}, "
             f"{result['start']['sensitivity']:.4g})", f"[{section}]"]
    lines += [f"{key} = {value:.6g}" for key, value in result["values"].items()]
    if law == "smc":
        lines.append(f"phi_m_per_s = {spec.tuned.phi_m_per_s:.6g}")
    return "\n".join(lines) + "\n"
