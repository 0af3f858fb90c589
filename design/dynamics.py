"""The stage's dynamics from a measured frequency response: modes, delay, a lag, and their uncertainty.

The model (docs/dynamics.md) is a sum of modes behind an optional first-order lag and a delay,

    P(s) = L(s) e^(-s tau) sum_i g_i w_i^2 / (s^2 + 2 zeta_i w_i s + w_i^2),   L(s) = wa / (s + wa),

seen either directly (a response measured by an analyser) or through the controller's
zero-order hold at a sample time Ts (a response estimated from a time record, whose input is
held per sample). The held model is exact: each pole p with residue r is discretised with the
modified z-transform for tau = (n + f) Ts,

    r (b0 + b1 z^-1) z^-n / (z - e^(p Ts)),   b0 = (e^(p (1-f) Ts) - 1) / p,   b1 = (e^(p Ts) - e^(p (1-f) Ts)) / p,

which is what the plant computes when the DAC takes its code f Ts late (docs/plant.md, 7.2).

The fit: vector fitting (Gustavsen and Semlyen 1999) of the response with the delay removed, on a
grid of delays, gives starting poles for each number of modes; scipy's `least_squares` then fits
the modal parameters, the delay and the lag to the coherence-weighted relative error. The number
of modes and the lag are chosen by the Bayesian information criterion (BIC). The parameter
covariance is the fit's (s^2 (J^T J)^-1); the intervals are 95 %.

This module does not feed design.json: dynamics.json and the spec fragment are rounded to
`SIGNIFICANT` digits, so what reaches a spec does not depend on the last bits of the fit.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import csd, welch

from design.errors import PzcError, RecordError
from design.records import read_record

MIN_COHERENCE = 0.5        # frequency points below this (squared) coherence are not fitted
EXCITED_DB = 60.0          # an input frequency within this of the input spectrum's peak is excited
MIN_POINTS = 20            # fewest fitted frequency points
MAX_MODES = 6              # largest number of modes tried
MAX_EXTRA_DAMPING = 0.3    # a mode beyond the first damped more than this is curve fitting, not structure
MAX_EVALUATIONS = 60       # least_squares evaluations per parameter
SEARCH_POINTS = 800        # the candidates are compared on at most this many frequency points
CREEP_BELOW = 3.0          # without a given band, points below the first mode / this are left to creep
MISSES = 2                 # modes are added until this many more in a row lower no valid BIC
MAX_SEGMENT = 8192         # longest Welch segment (samples): at most 4097 frequency points
MIN_AVERAGES = 8           # a record gives at least this many Welch segments (before overlap)
POINTS_BELOW_FIRST_MODE = 5  # fitted frequency points needed below the first mode
HANN_ENBW = 1.5            # Welch/Hann: neighbouring points share information; the covariance is widened by it
Z95 = 1.959964             # two-sided 95 % normal quantile
SIGNIFICANT = 4            # significant digits of every number written to dynamics.json and the spec


class DynamicsError(PzcError):
    """A response that cannot be identified: names the file and the problem."""


@dataclass(frozen=True)
class Response:
    """A frequency response H (output per input) at `frequency_Hz`.

    `coherence` is the squared coherence (None when unknown); `hold_s` is set when the response
    is of the held, sampled system (estimated from a time record), `sample_time_s` when the
    controller's sample time is known (it gives delay_samples); `averages` is the number of
    Welch segments behind the estimate.
    """
    frequency_Hz: np.ndarray
    H: np.ndarray
    coherence: np.ndarray | None
    hold_s: float | None
    sample_time_s: float | None
    averages: int | None
    source: str


@dataclass(frozen=True)
class Layout:
    """Where each parameter sits in the fit's vector: n modes (ln w, ln zeta, gain / scale), tau, [ln wa]."""
    modes: int
    lag: bool
    gain_scale: float
    delay_scale: float

    @property
    def size(self) -> int:
        """Number of parameters.

        Returns
        -------
        int
            3 per mode, the delay, and the lag's corner if there is one.
        """
        return 3 * self.modes + 1 + int(self.lag)


# ----------------------------------------------------------------------------- reading
def read_frequency_response(path, sample_time_s: float | None = None) -> Response:
    """A measured frequency response CSV: `frequency_Hz`, then `re`,`im` or `magnitude_dB`,`phase_deg`.

    Parameters
    ----------
    path : str or Path
        CSV with a header row (`#` comment lines allowed); an optional `coherence` column holds
        the squared coherence (0..1).
    sample_time_s : float, optional
        The controller's sample time (s), for the delay in samples. The response is taken as the
        continuous plant's (an analyser's): one measured through a zero-order hold shows the
        hold's half sample in its delay.

    Returns
    -------
    Response
        H (complex, output per input), coherence or None.
    """
    path = Path(path)
    if not path.is_file():
        raise RecordError(f"{path}: no such frequency-response file")
    with path.open(newline="") as handle:
        rows = csv.reader(line for line in handle if line.strip() and not line.lstrip().startswith("#"))
        header = [name.strip() for name in next(rows, [])]
        body = list(rows)
    if "frequency_Hz" not in header:
        raise RecordError(f"{path}: no 'frequency_Hz' column; the file has {header}")
    if {"re", "im"} <= set(header):
        pair = ("re", "im")
    elif {"magnitude_dB", "phase_deg"} <= set(header):
        pair = ("magnitude_dB", "phase_deg")
    else:
        raise RecordError(f"{path}: needs columns 're','im' or 'magnitude_dB','phase_deg' beside 'frequency_Hz'; "
                          f"the file has {header}")
    names = ["frequency_Hz", *pair] + (["coherence"] if "coherence" in header else [])
    index = [header.index(n) for n in names]
    values = []
    for line_no, row in enumerate(body, start=2):
        try:
            values.append([float(row[i]) for i in index])
        except (ValueError, IndexError):
            raise RecordError(f"{path}: data row {line_no} is not numeric in {names}: {row}") from None
    data = np.array(values, dtype=float).reshape(-1, len(names))
    for col, name in enumerate(names):
        bad = ~np.isfinite(data[:, col])
        if bad.any():
            raise RecordError(f"{path}: column {name!r} has {int(bad.sum())} NaN or inf value(s) "
                              f"(first at data row {int(np.flatnonzero(bad)[0]) + 2})")
    freq = data[:, 0]
    if len(freq) < MIN_POINTS:
        raise RecordError(f"{path}: {len(freq)} frequency points, at least {MIN_POINTS} are needed")
    step = np.diff(freq)
    if np.any(step <= 0) or freq[0] <= 0:
        row = 0 if freq[0] <= 0 else int(np.flatnonzero(step <= 0)[0]) + 1
        raise RecordError(f"{path}: column 'frequency_Hz' must be positive and strictly increasing "
                          f"(data row {row + 2}: {freq[row]!r}{f' after {freq[row - 1]!r}' if row else ''})")
    if pair == ("re", "im"):
        H = data[:, 1] + 1j * data[:, 2]
    else:
        H = 10.0 ** (data[:, 1] / 20.0) * np.exp(1j * np.deg2rad(data[:, 2]))
    coherence = data[:, 3] if len(names) == 4 else None
    if coherence is not None and (coherence.min() < 0 or coherence.max() > 1):
        raise RecordError(f"{path}: column 'coherence' must lie in [0, 1] (squared coherence)")
    if np.any(np.abs(H) == 0):
        raise RecordError(f"{path}: the response is zero at {int(np.sum(np.abs(H) == 0))} frequency point(s)")
    return Response(freq, H, coherence, None, sample_time_s, None, str(path))


def segment_samples(samples: int) -> int:
    """Welch segment length for a record: the longest power of two giving MIN_AVERAGES segments.

    Parameters
    ----------
    samples : int
        Samples in the record.

    Returns
    -------
    int
        Segment length (samples), at most MAX_SEGMENT, at least 16.
    """
    return int(max(16, min(MAX_SEGMENT, 2 ** math.floor(math.log2(max(samples // MIN_AVERAGES, 1))))))


def estimate_response(path, input_column: str, output_column: str, time_column: str,
                      segment: int | None = None) -> Response:
    """H1 estimate and squared coherence from a time record (scipy.signal csd and welch, Hann, 50 % overlap).

    Parameters
    ----------
    path : str or Path
        Record CSV (design.records columns).
    input_column, output_column, time_column : str
        Column names: input (V), output (m), time (s).
    segment : int, optional
        Welch segment length (samples); default `segment_samples`.

    Returns
    -------
    Response
        H = Pxy / Pxx of the held, sampled system at the frequencies the input excites (DC left
        out), its squared coherence, the sample time and the number of segments.
    """
    record = read_record(path, input_column, output_column, time_column)
    ts = record.sample_time
    if np.max(np.abs(np.diff(record.time) - ts)) > 1e-3 * ts:
        raise DynamicsError(f"{path}: column {time_column!r} is not uniformly sampled; a frequency response "
                            "needs one sample time")
    n = len(record.time)
    nper = segment or segment_samples(n)
    if nper > n:
        raise DynamicsError(f"{path}: a segment of {nper} samples is longer than the record ({n} samples)")
    kw = dict(fs=1.0 / ts, window="hann", nperseg=nper, noverlap=nper // 2, detrend="linear")
    freq, pxx = welch(record.input, **kw)
    _, pyy = welch(record.output, **kw)
    _, pxy = csd(record.input, record.output, **kw)
    freq, pxx, pyy, pxy = freq[1:], pxx[1:], pyy[1:], pxy[1:]
    excited = pxx >= pxx.max() * 10.0 ** (-EXCITED_DB / 10.0)
    if np.count_nonzero(excited) < MIN_POINTS:
        where = f"{freq[excited].min():.4g}-{freq[excited].max():.4g} Hz" if excited.any() else "none"
        raise DynamicsError(f"{path}: column {input_column!r} does not excite a band: its spectrum is within "
                            f"{EXCITED_DB:g} dB of its peak at {int(np.count_nonzero(excited))} frequencies ({where}), "
                            f"at least {MIN_POINTS} are needed; record a sweep or a multisine")
    averages = (n - nper) // (nper - nper // 2) + 1
    H = pxy[excited] / pxx[excited]
    coherence = np.clip(np.abs(pxy[excited]) ** 2 / (pxx[excited] * pyy[excited]), 0.0, 1.0)
    return Response(freq[excited], H, coherence, ts, ts, averages, str(path))


# ----------------------------------------------------------------------------- the model
def _unpack(theta, layout: Layout):
    n = layout.modes
    w = np.exp(theta[0:3 * n:3])
    zeta = np.exp(theta[1:3 * n:3])
    gain = theta[2:3 * n:3] * layout.gain_scale
    tau = theta[3 * n] * layout.delay_scale
    wa = math.exp(theta[3 * n + 1]) if layout.lag else None
    return w, zeta, gain, tau, wa


def poles_residues(w, zeta, gain, wa):
    """Poles and residues of the modal sum behind the lag: P(s) e^(s tau) = sum_j r_j / (s - p_j).

    Parameters
    ----------
    w, zeta, gain : numpy.ndarray
        Each mode's natural frequency (rad/s), damping ratio and static gain (output per input).
    wa : float or None
        The lag's corner (rad/s); None: no lag.

    Returns
    -------
    tuple of numpy.ndarray
        Poles (rad/s, complex) and residues (complex).
    """
    zeta = np.where(np.abs(zeta - 1.0) < 1e-6, 1.0 + 1e-6, zeta)  # a double pole has no partial fractions
    root = np.sqrt(zeta * zeta - 1.0 + 0j)
    p1, p2 = w * (-zeta + root), w * (-zeta - root)
    r1 = gain * w * w / (p1 - p2)
    poles, residues = np.concatenate([p1, p2]), np.concatenate([r1, -r1])
    if wa is not None:
        residues = residues * wa / (poles + wa)
        lag_residue = wa * np.sum(gain * w * w / (wa * wa - 2 * zeta * w * wa + w * w))
        poles, residues = np.append(poles, -wa), np.append(residues, lag_residue)
    return poles, residues


def model_response(freq_Hz, w, zeta, gain, tau, wa, sample_time_s):
    """The model's frequency response at `freq_Hz`, continuous or through the hold (module note).

    Parameters
    ----------
    freq_Hz : numpy.ndarray
        Frequencies (Hz).
    w, zeta, gain : numpy.ndarray
        Modes: natural frequency (rad/s), damping ratio, static gain (output per input).
    tau : float
        Delay (s), >= 0.
    wa : float or None
        Lag corner (rad/s); None: no lag.
    sample_time_s : float or None
        The hold's sample time (s); None: the continuous plant.

    Returns
    -------
    numpy.ndarray
        Complex response (output per input).
    """
    poles, residues = poles_residues(np.asarray(w), np.asarray(zeta), np.asarray(gain), wa)
    omega = 2 * np.pi * np.asarray(freq_Hz, dtype=float)
    if sample_time_s is None:
        terms = residues / (1j * omega[:, None] - poles)
        return terms.sum(axis=1) * np.exp(-1j * omega * tau)
    ts = sample_time_s
    whole = math.floor(tau / ts + 1e-12)
    frac = tau / ts - whole
    e_full, e_part = np.exp(poles * ts), np.exp(poles * (1.0 - frac) * ts)
    b0, b1 = (e_part - 1.0) / poles, (e_full - e_part) / poles
    z = np.exp(1j * omega * ts)[:, None]
    terms = residues * (b0 + b1 / z) / (z - e_full)
    return terms.sum(axis=1) * np.exp(-1j * omega * ts * whole)


# ----------------------------------------------------------------------------- vector fitting
def _vf_basis(s, poles):
    cols = []
    for a in poles:
        if a.imag == 0:
            cols.append(1.0 / (s - a.real))
        else:
            cols.append(1.0 / (s - a) + 1.0 / (s - a.conjugate()))
            cols.append(1j / (s - a) - 1j / (s - a.conjugate()))
    return np.column_stack(cols)


def _solve(matrix, rhs, weight):
    a = np.vstack([(matrix * weight[:, None]).real, (matrix * weight[:, None]).imag])
    b = np.concatenate([(rhs * weight).real, (rhs * weight).imag])
    return np.linalg.lstsq(a, b, rcond=None)[0], a, b


def vector_fit(s, data, weight, poles, iterations: int = 5):
    """Vector fitting of `data` at `s` by real-coefficient partial fractions, the poles relocated.

    Parameters
    ----------
    s : numpy.ndarray
        j omega (rad/s).
    data : numpy.ndarray
        Complex response to fit.
    weight : numpy.ndarray
        Real weight per point.
    poles : list of complex
        Starting poles: real ones, and one of each complex pair (positive imaginary part).
    iterations : int
        Pole relocations.

    Returns
    -------
    tuple
        (poles, residues of those poles, relative RMS residual of the last fit).
    """
    poles = list(poles)
    for _ in range(iterations):
        phi = _vf_basis(s, poles)
        k = phi.shape[1]
        x, _, _ = _solve(np.column_stack([phi, np.ones_like(s), -data[:, None] * phi]), data, weight)
        ct = x[k + 1:]
        a_mat, b_vec, col = np.zeros((k, k)), np.zeros(k), 0
        for a in poles:
            if a.imag == 0:
                a_mat[col, col], b_vec[col] = a.real, 1.0
                col += 1
            else:
                a_mat[col:col + 2, col:col + 2] = [[a.real, a.imag], [-a.imag, a.real]]
                b_vec[col] = 2.0
                col += 2
        new = np.linalg.eigvals(a_mat - np.outer(b_vec, ct))
        new = np.where(new.real > 0, -new.real + 1j * new.imag, new)  # unstable poles are flipped
        new = np.where(new.real == 0, -1e-3 * np.abs(new) - 1e-9 + 1j * new.imag, new)
        poles = [complex(p) for p in new if p.imag >= 0]
        poles = [p if abs(p.imag) > 1e-9 * abs(p) else complex(p.real, 0.0) for p in poles]
    phi = _vf_basis(s, poles)
    x, a, b = _solve(np.column_stack([phi, np.ones_like(s)]), data, weight)
    residues, col = [], 0
    for p in poles:
        if p.imag == 0:
            residues.append(complex(x[col]))
            col += 1
        else:
            residues.append(complex(x[col], x[col + 1]))
            col += 2
    misfit = float(np.sqrt(np.mean((a @ x - b) ** 2) / np.mean(b ** 2)))
    return poles, residues, misfit


def _delay_free(response: Response, tau: float):
    """The response with the delay (and the hold, approximately) taken out: a rational target."""
    omega = 2 * np.pi * response.frequency_Hz
    g = response.H * np.exp(1j * omega * tau)
    if response.hold_s is not None:
        ts = response.hold_s
        g = g * (1j * omega * ts) / (1.0 - np.exp(-1j * omega * ts))
    return g


# ----------------------------------------------------------------------------- the fit
@dataclass(frozen=True)
class Fit:
    """One candidate model fitted: its layout, parameters, covariance and figures."""
    layout: Layout
    theta: np.ndarray
    covariance: np.ndarray
    relative_rms: float
    bic: float
    points: int


def _weights(response: Response, mask):
    if response.coherence is None:
        return np.ones(np.count_nonzero(mask))
    c = np.clip(response.coherence[mask], 0.0, 0.9999)
    return np.sqrt(c / (1.0 - c))


def _residual(theta, layout, response, mask, weight):
    w, zeta, gain, tau, wa = _unpack(theta, layout)
    h = response.H[mask]
    err = (model_response(response.frequency_Hz[mask], w, zeta, gain, tau, wa, response.hold_s) - h) / np.abs(h)
    err = err * weight
    return np.concatenate([err.real, err.imag])


def _scales(response: Response, mask) -> tuple[float, float]:
    freq = response.frequency_Hz[mask]
    return float(np.abs(response.H[mask][0])), response.hold_s or 1.0 / freq[-1]


def _vf_start(response: Response, mask, weight, modes: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Starting parameters without and with the lag: vector fitting on a grid of delays.

    Each delay of the grid is taken out of the response (`_delay_free`), the rest fitted with
    `modes` pole pairs and one real pole; the delay of least misfit wins. Its pole pairs, by
    static gain, is the first mode (the two slowest real poles make an overdamped one when there
    is no pair), the tallest lightly damped pairs above it the others, its fastest real pole the
    lag. None when vector fitting finds fewer modes.
    """
    freq = response.frequency_Hz[mask]
    pick = np.unique(np.geomspace(1, len(freq), min(len(freq), 400)).astype(int) - 1)  # log-spaced subset
    s = 2j * np.pi * freq[pick]
    f_lo, f_hi = freq[0], freq[-1]
    ts = response.hold_s
    span = max(20 * ts if ts else 0.0, 10.0 / f_hi)
    start = [complex(-2 * np.pi * f / 100, 2 * np.pi * f) for f in np.geomspace(3 * f_lo, f_hi, modes)]
    start.append(complex(-2 * np.pi * f_hi, 0.0))
    best = None
    for tau in np.arange(0.0, span, 1.0 / (8 * f_hi)):
        target = _delay_free(response, tau)[mask][pick]
        poles, residues, misfit = vector_fit(s, target, weight[pick] / np.abs(target), start, 6)
        if best is None or misfit < best[0]:
            best = (misfit, tau, poles, residues)
    _, tau, poles, residues = best
    gain_scale, delay_scale = _scales(response, mask)
    pairs = [(abs(p), -p.real / abs(p), -2 * p.imag * r.imag / abs(p) ** 2) for p, r in zip(poles, residues) if p.imag != 0]
    reals = sorted(-p.real for p in poles if p.imag == 0)
    if pairs:  # the first mode carries the static gain
        first = max(pairs, key=lambda m: abs(m[2]))
    elif len(reals) >= 2:  # an overdamped first mode: its two slowest real poles
        a1, a2 = reals[:2]
        reals = reals[2:]
        first = (math.sqrt(a1 * a2), (a1 + a2) / (2 * math.sqrt(a1 * a2)), gain_scale)
    else:
        return None
    # Further modes: lightly damped pole pairs above the first and inside the band, tallest peaks first.
    extra = [m for m in pairs if m is not first and first[0] < m[0] < 2 * np.pi * f_hi and m[1] <= MAX_EXTRA_DAMPING]
    extra = sorted(extra, key=lambda m: -abs(m[2]) / m[1])[:modes - 1]
    if len(extra) < modes - 1:
        return None
    theta = []
    for w, zeta, gain in [first, *sorted(extra)]:
        theta += [math.log(w), math.log(min(max(zeta, 2e-4), 4.0)), gain / gain_scale]
    theta.append(tau / delay_scale)
    corner = max(reals) if reals and 2 * np.pi * f_lo < max(reals) < 2 * np.pi * 50 * f_hi else 2 * np.pi * 5 * f_hi
    return np.array(theta), np.append(theta, math.log(corner))


def _with_new_mode(theta, layout: Layout, response: Response, mask, weight) -> np.ndarray:
    """Parameters plus a lightly damped mode where their weighted misfit peaks above the first mode."""
    w, zeta, gain, tau, wa = _unpack(theta, layout)
    freq, h = response.frequency_Hz[mask], response.H[mask]
    misfit = h - model_response(freq, w, zeta, gain, tau, wa, response.hold_s)
    score = np.convolve(np.abs(misfit) / np.abs(h) * weight, np.ones(5) / 5, mode="same")
    score[freq <= 1.2 * w[0] / (2 * np.pi)] = 0.0
    for other in w[1:] / (2 * np.pi):
        score[np.abs(freq / other - 1.0) < 0.03] = 0.0
    peak = int(np.argmax(score))
    zeta_new = 0.02
    lagged = 1.0 if wa is None else wa / (2j * np.pi * freq[peak] + wa)
    bare = _delay_free(response, tau)[mask][peak] / h[peak] * misfit[peak] / lagged
    gain_new = float(np.real(2j * zeta_new * bare))
    n = layout.modes
    return np.concatenate([theta[:3 * n], [math.log(2 * np.pi * freq[peak]), math.log(zeta_new),
                                           gain_new / layout.gain_scale], theta[3 * n:]])


def _bounds(layout: Layout, f_lo, f_hi, ts):
    lo, hi = [], []
    top = 0.5 / ts if ts else 4 * f_hi
    for _ in range(layout.modes):
        lo += [math.log(2 * np.pi * f_lo / 10), math.log(1e-4), -np.inf]
        hi += [math.log(2 * np.pi * top), math.log(5.0), np.inf]
    lo.append(0.0)
    hi.append(np.inf)
    if layout.lag:
        lo.append(math.log(2 * np.pi * f_lo))
        hi.append(math.log(2 * np.pi * 100 * f_hi))
    return np.array(lo), np.array(hi)


def fit_candidate(response: Response, mask, layout: Layout, theta0) -> Fit:
    """Fit one model (a number of modes, with or without the lag) by scipy's least_squares.

    Parameters
    ----------
    response : Response
        The measured response.
    mask : numpy.ndarray of bool
        The frequency points fitted.
    layout : Layout
        The model: number of modes, the lag, the parameters' scales.
    theta0 : numpy.ndarray
        Starting parameters (`Layout`'s order).

    Returns
    -------
    Fit
        Parameters, covariance (s^2 (J^T J)^-1, widened by HANN_ENBW for a Welch estimate),
        relative RMS error over the fitted points and the BIC.
    """
    freq = response.frequency_Hz[mask]
    weight = _weights(response, mask)
    lo, hi = _bounds(layout, freq[0], freq[-1], response.hold_s)
    inside = 1e-9 * np.maximum(np.abs(np.where(np.isfinite(lo), lo, 0.0)), 1.0)
    theta0 = np.clip(theta0, lo + inside, hi - inside)
    result = least_squares(_residual, theta0, bounds=(lo, hi), args=(layout, response, mask, weight),
                           x_scale="jac", max_nfev=MAX_EVALUATIONS * layout.size)
    theta = result.x
    n_res, p = len(result.fun), layout.size
    rss = float(result.fun @ result.fun)
    _, sv, vt = np.linalg.svd(result.jac, full_matrices=False)
    keep = sv > sv[0] * 1e-10
    jtj_inv = (vt[keep].T / sv[keep] ** 2) @ vt[keep]
    covariance = jtj_inv * rss / max(n_res - p, 1) * (HANN_ENBW if response.averages else 1.0)
    w, zeta, gain, tau, wa = _unpack(theta, layout)
    h = response.H[mask]
    rel = np.abs(model_response(freq, w, zeta, gain, tau, wa, response.hold_s) - h) / np.abs(h)
    bic = n_res * math.log(rss / n_res) + p * math.log(n_res)
    return Fit(layout, theta, covariance, float(np.sqrt(np.mean(rel ** 2))), bic, int(np.count_nonzero(mask)))


def rejection(fit: Fit, response: Response, mask) -> str | None:
    """Why a fitted candidate is not a structural model, or None.

    The first mode is the lowest; every other mode lies above it and inside the fitted band, is
    lightly damped (zeta <= MAX_EXTRA_DAMPING) and has a frequency known to 10 % (95 %).

    Parameters
    ----------
    fit : Fit
        The candidate.
    response : Response
        The measured response.
    mask : numpy.ndarray of bool
        The fitted points.

    Returns
    -------
    str or None
        The reason, or None for a valid candidate.
    """
    w, zeta, _, _, _ = _unpack(fit.theta, fit.layout)
    f = w / (2 * np.pi)
    top = response.frequency_Hz[mask][-1]
    sd = np.sqrt(np.maximum(np.diag(fit.covariance), 0.0))
    for i in range(1, len(f)):
        if f[i] <= f[0]:
            return f"mode {i + 1} ({f[i]:.4g} Hz) below the first ({f[0]:.4g} Hz)"
        if f[i] > top:
            return f"mode {i + 1} ({f[i]:.4g} Hz) above the fitted band ({top:.4g} Hz)"
        if zeta[i] > MAX_EXTRA_DAMPING:
            return f"mode {i + 1} ({f[i]:.4g} Hz) damped {zeta[i]:.3g} > {MAX_EXTRA_DAMPING}: not a structural mode"
        if Z95 * sd[3 * i] > 0.1:
            return f"mode {i + 1} ({f[i]:.4g} Hz) not identifiable: its frequency is known to +-{100 * Z95 * sd[3 * i]:.3g} %"
    return None


def fitted_points(response: Response, band_Hz=None) -> np.ndarray:
    """The frequency points fitted: coherence at least MIN_COHERENCE, inside `band_Hz` if given.

    Parameters
    ----------
    response : Response
        The measured response.
    band_Hz : tuple of float, optional
        (low, high) frequency limits (Hz).

    Returns
    -------
    numpy.ndarray of bool
        One flag per frequency point.
    """
    mask = np.ones(len(response.frequency_Hz), dtype=bool)
    if band_Hz is not None:
        mask &= (response.frequency_Hz >= band_Hz[0]) & (response.frequency_Hz <= band_Hz[1])
    if response.coherence is not None:
        high = response.coherence >= MIN_COHERENCE
        if not np.any(high & mask):
            raise DynamicsError(f"{response.source}: no frequency point has a squared coherence above {MIN_COHERENCE}"
                                f"{' in the band' if band_Hz else ''} (largest {float(response.coherence[mask].max()):.3g}): "
                                "the output does not follow the input; more amplitude, a longer record, or less noise")
        mask &= high
    if np.count_nonzero(mask) < MIN_POINTS:
        raise DynamicsError(f"{response.source}: {int(np.count_nonzero(mask))} frequency points to fit (coherence >= "
                            f"{MIN_COHERENCE}), at least {MIN_POINTS} are needed: the record is too short for the lowest "
                            "mode, or the band too narrow")
    return mask


def identify_dynamics(response: Response, band_Hz=None, max_modes: int = MAX_MODES):
    """Fit 1..max_modes modes, each with and without the lag, and choose the valid one of least BIC.

    Each number of modes starts from vector fitting (`_vf_start`), and from the previous fit
    and its start with one more mode where they miss most (`_with_new_mode`), the best kept; modes are added
    until max_modes, or until MISSES more modes in a row lower no valid candidate's BIC. Without
    `band_Hz`, the chosen model is fitted from a third of its first mode up (creep). The candidates are compared on every k-th point (at most SEARCH_POINTS); the chosen one is
    fitted again on all of them.

    Parameters
    ----------
    response : Response
        The measured response.
    band_Hz : tuple of float, optional
        Frequency limits of the fit (Hz).
    max_modes : int
        Largest number of modes tried.

    Returns
    -------
    tuple
        (the chosen Fit, [(each candidate Fit, its rejection reason or None)] in the order tried,
        the mask of the points the chosen fit used).
    """
    full = fitted_points(response, band_Hz)
    # The candidates are compared on at most SEARCH_POINTS of the points; the chosen one is fitted on all.
    index = np.flatnonzero(full)
    mask = np.zeros_like(full)
    mask[index[::-(-len(index) // SEARCH_POINTS)]] = True
    weight = _weights(response, mask)
    gain_scale, delay_scale = _scales(response, mask)
    tried, best_bic, misses, previous = [], math.inf, 0, ()
    for n in range(1, max_modes + 1):
        if misses >= MISSES:
            break
        layouts = (Layout(n, False, gain_scale, delay_scale), Layout(n, True, gain_scale, delay_scale))
        vf = _vf_start(response, mask, weight, n)
        starts = [[], []]
        for i, last in enumerate(previous):  # one more mode where the last fit, and its start, miss most
            fit, start = last
            starts[i] += [_with_new_mode(fit.theta, fit.layout, response, mask, weight),
                          _with_new_mode(start, fit.layout, response, mask, weight)]
        if vf is not None:
            starts[0].append(vf[0])
            starts[1].append(vf[1])
        if not starts[0]:
            misses += 1
            continue
        previous = []
        for layout, ts in zip(layouts, starts):
            fits = [(fit_candidate(response, mask, layout, t), t) for t in ts]
            previous.append(min(fits, key=lambda ft: ft[0].bic))
        pair = [(c, rejection(c, response, mask)) for c, _ in previous]
        tried += pair
        valid = [c.bic for c, why in pair if why is None]
        if valid and min(valid) < best_bic:
            best_bic, misses = min(valid), 0
        else:
            misses += 1
    if not any(why is None for _, why in tried):
        reason = tried[0][1] if tried else "no mode found in the response"
        raise DynamicsError(f"{response.source}: no model fits: {reason}")
    chosen = min((c for c, why in tried if why is None), key=lambda c: c.bic)
    first_hz = float(np.exp(chosen.theta[0]) / (2 * np.pi))
    mask = full
    if band_Hz is None:
        # Creep (the actuator's slow drift) lifts the lowest frequencies, and the model has no term
        # for it: the chosen model is fitted from a third of its first mode up.
        mask = full & (response.frequency_Hz >= first_hz / CREEP_BELOW)
    chosen = fit_candidate(response, mask, chosen.layout, chosen.theta)
    first_hz = float(np.exp(chosen.theta[0]) / (2 * np.pi))
    freq = response.frequency_Hz[mask]
    below = int(np.count_nonzero(freq < first_hz))
    if below < POINTS_BELOW_FIRST_MODE:
        raise DynamicsError(f"{response.source}: too short for the lowest mode: its first mode (about {first_hz:.3g} Hz) "
                            f"has {below} fitted frequency points below it, at least {POINTS_BELOW_FIRST_MODE} are needed "
                            f"(points from {freq[0]:.3g} Hz); record longer, with the sweep starting below the first mode")
    return chosen, tried, mask
