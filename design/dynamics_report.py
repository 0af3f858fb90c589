"""dynamics.json from a fitted model, and the spec fragment ([stage] and [uncertainty]) it gives.

Every number is rounded to `design.dynamics.SIGNIFICANT` significant digits (intervals and
ranges outwards), so a spec written from it does not depend on the fit's last bits. The
intervals are 95 % (the fit's covariance, `design.dynamics.fit_candidate`); the spec's ranges
are those intervals widened by `WIDEN` about the estimate (docs/dynamics.md).
"""
from __future__ import annotations

import math

import numpy as np

from design.dynamics import MIN_COHERENCE, SEARCH_POINTS, SIGNIFICANT, Z95, DynamicsError, Fit, Response, _unpack

WIDEN = 2.0  # the spec's [uncertainty] ranges: the 95 % intervals' half-widths times this
# dynamics.json's range names -> the spec's [uncertainty] keys (design/uncertainty.py)
SPEC_FACTOR_KEYS = {"mass_kg": "mass_factor", "damping_Ns_per_m": "damping_factor",
                    "stiffness_N_per_m": "stiffness_factor"}
SPEC_RANGE_KEYS = {"delay_samples": "dac_delay_samples", "resonance_Hz": "mode_frequency_Hz",
                   "resonance_max_gain": "mode_gain_max", "resonance_min_damping": "mode_damping_min",
                   "amplifier_bandwidth_Hz": "amplifier_bandwidth_Hz"}


def _round(x: float) -> float:
    return float(f"{x:.{SIGNIFICANT}g}")


def _down(x: float) -> float:
    if x == 0 or not math.isfinite(x):
        return float(x)
    step = 10.0 ** (math.floor(math.log10(abs(x))) - SIGNIFICANT + 1)
    return _round(math.floor(x / step) * step)


def _up(x: float) -> float:
    return -_down(-x)


def _interval(lo: float, hi: float) -> list[float]:
    return [_down(lo), _up(hi)]


def _log_interval(value: float, sd_log: float, factor: float = 1.0) -> list[float]:
    """value * exp(-+ factor z95 sd) of a parameter fitted by its logarithm."""
    return _interval(value * math.exp(-factor * Z95 * sd_log), value * math.exp(factor * Z95 * sd_log))


def _lin_interval(value: float, sd: float, factor: float = 1.0) -> list[float]:
    return _interval(value - factor * Z95 * sd, value + factor * Z95 * sd)


def parameters(fit: Fit) -> dict:
    """The fitted model's values and standard deviations, modes ordered first, then by frequency.

    Parameters
    ----------
    fit : Fit
        The chosen fit.

    Returns
    -------
    dict
        modes: list of (f Hz, sd of ln f, zeta, sd of ln zeta, gain, sd of gain, relative gain,
        its sd); tau and its sd (s); lag corner (Hz) and the sd of its logarithm, or None.
    """
    layout, theta, cov = fit.layout, fit.theta, fit.covariance
    w, zeta, gain, tau, wa = _unpack(theta, layout)
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    order = [0] + sorted(range(1, layout.modes), key=lambda i: w[i])
    modes = []
    for i in order:
        gi, g0 = 3 * i + 2, 2
        rel = gain[i] / gain[0]
        # delta method on gain_i / gain_0 (both scaled by gain_scale, which cancels)
        grad = np.zeros(len(theta))
        grad[gi] += 1.0 / theta[g0]
        grad[g0] += -theta[gi] / theta[g0] ** 2
        rel_sd = 0.0 if i == 0 else float(math.sqrt(max(grad @ cov @ grad, 0.0)))
        modes.append(dict(f=float(w[i] / (2 * math.pi)), f_sd=float(sd[3 * i]), zeta=float(zeta[i]), zeta_sd=float(sd[3 * i + 1]),
                          gain=float(gain[i]), gain_sd=float(sd[gi] * layout.gain_scale), rel=float(rel), rel_sd=rel_sd))
    n = layout.modes
    return dict(modes=modes, tau=float(tau), tau_sd=float(sd[3 * n] * layout.delay_scale),
                lag=None if wa is None else float(wa / (2 * math.pi)), lag_sd=float(sd[3 * n + 1]) if layout.lag else None,
                cov_first=cov[:2, :2])


def dynamics_json(fit: Fit, candidates, response: Response, mask, widen: float = WIDEN) -> dict:
    """dynamics.json's content: the modes, delay, lag, fit figures, selection and uncertainty.

    Parameters
    ----------
    fit : Fit
        The chosen fit.
    candidates : list of (Fit, str or None)
        Every candidate tried and why it was rejected (None: valid).
    response : Response
        The response fitted.
    mask : numpy.ndarray of bool
        The fitted points.
    widen : float
        Factor on the 95 % half-widths for the `[uncertainty]` ranges.

    Returns
    -------
    dict
        JSON-ready, every number rounded to SIGNIFICANT digits.
    """
    p = parameters(fit)
    ts = response.sample_time_s
    freq = response.frequency_Hz[mask]
    modes = [dict(frequency_Hz=_round(m["f"]), damping_ratio=_round(m["zeta"]), gain=_round(m["gain"]),
                  relative_gain=_round(m["rel"])) for m in p["modes"]]
    intervals = [dict(frequency_Hz=_log_interval(m["f"], m["f_sd"]), damping_ratio=_log_interval(m["zeta"], m["zeta_sd"]),
                      gain=_lin_interval(m["gain"], m["gain_sd"]), relative_gain=_lin_interval(m["rel"], m["rel_sd"]))
                 for m in p["modes"]]
    uncertainty = {"confidence": 0.95, "method": "least-squares covariance s^2 (J^T J)^-1"
                   + (", widened by the Hann window's 1.5-bin bandwidth" if response.averages else ""),
                   "modes": intervals, "delay_s": _lin_interval(p["tau"], p["tau_sd"])}
    if p["lag"] is not None:
        uncertainty["lag_Hz"] = _log_interval(p["lag"], p["lag_sd"])
    out = {
        "source": response.source,
        "response": "estimated from a time record (H1, Welch)" if response.averages else "measured frequency response",
        "sample_time_s": ts,
        "hold_s": response.hold_s,
        "modes": modes,
        "delay_s": _round(p["tau"]),
        "delay_samples": _round(p["tau"] / ts) if ts else None,
        "lag_Hz": None if p["lag"] is None else _round(p["lag"]),
        "fit": {"relative_rms": _round(fit.relative_rms), "band_Hz": [_round(freq[0]), _round(freq[-1])],
                "points": fit.points, "min_coherence": MIN_COHERENCE if response.coherence is not None else None,
                "median_coherence": None if response.coherence is None else _round(float(np.median(response.coherence[mask]))),
                "averages": response.averages},
        "selection": {"criterion": f"BIC (n ln(RSS/n) + p ln n) over the valid candidates, on at most {SEARCH_POINTS} of the points",
                      "chosen": {"modes": fit.layout.modes, "lag": fit.layout.lag},
                      "candidates": [{"modes": c.layout.modes, "lag": c.layout.lag, "bic": _round(c.bic),
                                      "relative_rms": _round(c.relative_rms), "rejected": why} for c, why in candidates]},
        "uncertainty": uncertainty,
        "spec_ranges": spec_ranges(p, ts, widen),
    }
    return out


def spec_ranges(p: dict, ts: float | None, widen: float = WIDEN) -> dict:
    """The `[uncertainty]` ranges the identified model supports, the 95 % intervals widened by `widen`.

    Parameters
    ----------
    p : dict
        `parameters(fit)`.
    ts : float or None
        Controller sample time (s): delay_samples is given only with one.
    widen : float
        Factor on the 95 % half-widths.

    Returns
    -------
    dict
        widen, and delay_samples [lo, hi], resonance_Hz [lo, hi], resonance_max_gain,
        resonance_min_damping (over the modes beyond the first; absent with one mode),
        amplifier_bandwidth_Hz [lo, hi] (the lag; absent without one).
    """
    out: dict = {"widen": widen}
    if ts:
        lo, hi = p["tau"] - widen * Z95 * p["tau_sd"], p["tau"] + widen * Z95 * p["tau_sd"]
        out["delay_samples"] = _interval(max(lo, 0.0) / ts, hi / ts)
    extra = p["modes"][1:]
    if extra:
        bands = [_log_interval(m["f"], m["f_sd"], widen) for m in extra]
        out["resonance_Hz"] = [min(b[0] for b in bands), max(b[1] for b in bands)]
        out["resonance_max_gain"] = _up(max(abs(m["rel"]) + widen * Z95 * m["rel_sd"] for m in extra))
        out["resonance_min_damping"] = _down(min(m["zeta"] * math.exp(-widen * Z95 * m["zeta_sd"]) for m in extra))
    if p["lag"] is not None:
        out["amplifier_bandwidth_Hz"] = _log_interval(p["lag"], p["lag_sd"], widen)
    return out


def stage_from_first_mode(p: dict, stiffness_N_per_m: float | None = None, mass_kg: float | None = None,
                          widen: float = WIDEN) -> dict:
    """m, b and k from the first mode and one of them, with ranges (the intervals widened by `widen`).

    k / m = w1^2 and b / m = 2 zeta1 w1: given k, m = k / w1^2 and b = 2 zeta1 k / w1; given m,
    k = m w1^2 and b = 2 zeta1 m w1. The ranges come from the covariance of (ln w1, ln zeta1).

    Parameters
    ----------
    p : dict
        `parameters(fit)`.
    stiffness_N_per_m : float, optional
        k (N/m), from a datasheet.
    mass_kg : float, optional
        m (kg); exactly one of the two.
    widen : float
        Factor on the 95 % half-widths.

    Returns
    -------
    dict
        mass_kg, damping_Ns_per_m, stiffness_N_per_m (values), and each as [lo, hi] under
        `ranges`.
    """
    if (stiffness_N_per_m is None) == (mass_kg is None):
        raise DynamicsError("give exactly one of the stiffness (--stiffness-N-per-m) and the mass (--mass-kg)")
    first = p["modes"][0]
    w1, zeta1 = 2 * math.pi * first["f"], first["zeta"]
    c = p["cov_first"]  # of (ln w1, ln zeta1)
    if stiffness_N_per_m is not None:
        k = stiffness_N_per_m
        m, b = k / w1 ** 2, 2 * zeta1 * k / w1
        grads = {"mass_kg": (-2.0, 0.0), "damping_Ns_per_m": (-1.0, 1.0), "stiffness_N_per_m": (0.0, 0.0)}
    else:
        m = mass_kg
        k, b = m * w1 ** 2, 2 * zeta1 * m * w1
        grads = {"mass_kg": (0.0, 0.0), "damping_Ns_per_m": (1.0, 1.0), "stiffness_N_per_m": (2.0, 0.0)}
    values = {"mass_kg": m, "damping_Ns_per_m": b, "stiffness_N_per_m": k}
    ranges = {}
    for key, g in grads.items():
        g = np.array(g)
        ranges[key] = _log_interval(values[key], float(math.sqrt(max(g @ c @ g, 0.0))), widen)
    return {**{k_: _round(v) for k_, v in values.items()}, "ranges": ranges}


def spec_fragment(dynamics: dict, stage: dict, source: str) -> str:
    """The spec fragment: [stage] (m, b, k) and [uncertainty] (their ranges and the dynamics' ranges).

    Parameters
    ----------
    dynamics : dict
        dynamics.json's content (`dynamics_json`).
    stage : dict
        `stage_from_first_mode`.
    source : str
        Where the numbers come from (named in the comment).

    Returns
    -------
    str
        TOML text.
    """
    ranges = dynamics["spec_ranges"]
    lines = [f"# From python -m design identify-dynamics {source}: the first mode gives m, b and k (one of them given);",
             f"# [uncertainty] holds the 95 % intervals widened {ranges['widen']:g} times (docs/dynamics.md).",
             "[stage]"]
    lines += [f"{key} = {stage[key]!r}" for key in ("mass_kg", "damping_Ns_per_m", "stiffness_N_per_m")]
    lines += ["", "[uncertainty]"]
    for key, factor_key in SPEC_FACTOR_KEYS.items():  # the spec declares m, b and k as factors of [stage]
        lo, hi = stage["ranges"][key]
        lines.append(f"{factor_key} = {_interval(lo / stage[key], hi / stage[key])!r}")
    for key, spec_key in SPEC_RANGE_KEYS.items():
        if key in ranges:
            lines.append(f"{spec_key} = {ranges[key]!r}")
    return "\n".join(lines) + "\n"


def model_of(dynamics: dict):
    """The model written in dynamics.json, as arguments of `design.dynamics.model_response`.

    Parameters
    ----------
    dynamics : dict
        dynamics.json's content.

    Returns
    -------
    tuple
        (w rad/s, zeta, gain, tau s, wa rad/s or None, the hold's sample time s or None).
    """
    modes = dynamics["modes"]
    w = np.array([2 * math.pi * m["frequency_Hz"] for m in modes])
    zeta = np.array([m["damping_ratio"] for m in modes])
    gain = np.array([m["gain"] for m in modes])
    wa = None if dynamics["lag_Hz"] is None else 2 * math.pi * dynamics["lag_Hz"]
    return w, zeta, gain, dynamics["delay_s"], wa, dynamics["hold_s"]

