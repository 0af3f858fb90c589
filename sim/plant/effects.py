"""The plant's realistic effects (issue 14), integrated per sample, exactly where the closed form allows.

Beside the nominal plant of `sim.plant.model` (which runs alone, bit for bit as before, when
every effect is off), the effects path adds:

- DAC delay d (0..2 samples): over sample k the amplifier is asked for u[k - n - 1] during the
  fraction f of the sample, then u[k - n] (n = floor d, f = d - n): the sample is split. Exact.
- Amplifier: the piezo voltage Vp lags the asked voltage, Vp' = sat_S(wa (Vin - Vp)), with the
  slew limit S = I/C. Over a held Vin that is a ramp at +-S, then an exponential (or either
  alone), in closed form. Vp is monotone on each such phase, so the PI truth's Hx(Vp) is
  piecewise linear in Vp, with breakpoints where a play operator starts to move or a dead zone
  begins; between them Hx(t) = alpha + beta Vp(t) is a constant plus a ramp or an exponential
  in time, and the sample is split there. Exact. (The Bouc-Wen truth is not piecewise linear
  in V: under a lagging or slewing amplifier its Hx is interpolated linearly between exact
  nodes `node_dv` apart, stroke_voltage_V/1000 = 0.1 V by default: not exact, about 1e-12 m
  against solve_ivp. With an ideal amplifier its held-voltage steps are exact.)
- Creep: z_j' = (Hx - z_j)/tau_j, in closed form for those inputs.
- Stage, second mode and position sensor form one linear system X' = A X + b_w w(t) + b_c c in
  X = [x, x', (q, q'), (s)], one matrix A per contact mode, diagonalised once (A = V L V^-1):
      m x'' + b x' + k x = k w + P - Fe
      q'' + 2 zeta wq q' + wq^2 q = g wq^2 w          (second mode, seen by sensor and load cell)
      s' = ws (x + q - s)                             (sensor lag)
      Fe = kc (x + q - gap) + bc (x' + q')  while x + q > gap
  w(t) = Hx + sum_j c_j z_j + e is a constant, a ramp and exponentials, so each modal
  coordinate is integrated exactly (variation of constants, written so that no coincidence of
  rates loses digits). Contact is found as before: a sign change of x + q - gap, or an extremum
  that crosses, on sub-intervals of at most 1/8 of the fastest oscillation's period; the
  crossing time by a safeguarded Newton search on the closed form.
- Disturbance force P(t) and the load cell's position (the gap), held per sample (arrays given
  by the caller; the contact damper acts on the end effector's velocity, the held gap has
  none); sensor drift e_s (T - T_ref), added to the sensor's output.

Numbers that are found rather than written down: contact crossing times and extrema (Newton,
to about 1e-16 s, as in the nominal kernel).
"""
from __future__ import annotations

import cmath
import math

import numpy as np
from numba import njit

from design.pi_operators import deadzone_superposition, play_update
from sim.plant.bouc_wen import _bw_advance
from sim.plant.borrowed import borrowed
from sim.plant.layout import (
    AX_BW_H,
    AX_CONTACT,
    AX_HX,
    AX_Q,
    AX_QD,
    AX_SENSOR,
    AX_U1,
    AX_U2,
    AX_VP,
    FAMILY_PI,
    FX_AMP_W,
    FX_BW_BETA,
    FX_BW_DV,
    FX_BW_GAMMA,
    FX_DELAY,
    FX_DIM,
    FX_DRIFT,
    FX_FAMILY,
    FX_IQ,
    FX_IS,
    FX_MODE_GAIN,
    FX_MODE_W,
    FX_MODE_ZETA,
    FX_SCAN,
    FX_SENSOR_W,
    FX_SLEW,
    MAX_SWITCHES,
    N_FX,
    P_B,
    P_BC,
    P_FORCE,
    P_H,
    P_K,
    P_KC,
    P_LOAD,
    P_M,
    P_TREF,
    _thermal_terms,
    interp_at,
)
from sim.plant.scenario import ScenarioError

HOLD, RAMP, EXP = 0, 1, 2            # amplifier phases over a held command
PLAY_TOL_V = 1e-10                   # a play engaging this close to a phase's end is not a breakpoint
CONTACT_TOL_M = 1e-19               # within this of the gap the mode of the last crossing stands
MAX_NODES = 4096                     # hysteresis nodes in one amplifier phase (Bouc-Wen: a 400 V move)


# ----------------------------------------------------------------------------- tables
def modal_tables(scenario, rest_q_gain: float):
    """The linear part (stage, second mode, sensor) of both contact modes, diagonalised.

    Parameters
    ----------
    scenario : Scenario
        Stage, load, [second_mode] and the sensor bandwidth.
    rest_q_gain : float
        The second mode's gain g (0: no mode states).

    Returns
    -------
    tuple
        (lam, vec, vinv, pw, pc, wgt, iq, i_s, scan): eigenvalues (2, d), eigenvectors and
        their inverse (2, d, d), the modal images of the w input and of the constant force input
        (2, d), the weight of each modal coordinate in X = sum wgt Re(v xi) (1 for a real
        eigenvalue, 2 for the first of a conjugate pair, 0 for its twin), the index of q and
        of s in X (-1 if absent), and the contact scan interval (s).
    """
    st, ld, sm, sc = scenario.stage, scenario.load, scenario.second_mode, scenario.signal_chain
    m, b, k = st.mass_kg, st.damping_Ns_per_m, st.stiffness_N_per_m
    has_q = rest_q_gain > 0.0
    ws = 2 * math.pi * sc.position_sensor_bandwidth_Hz
    iq = 2 if has_q else -1
    i_s = (4 if has_q else 2) if ws > 0 else -1
    d = 2 + 2 * has_q + (ws > 0)
    lam = np.zeros((2, d), complex)
    vec = np.zeros((2, d, d), complex)
    vinv = np.zeros((2, d, d), complex)
    pw = np.zeros((2, d), complex)
    pc = np.zeros((2, d), complex)
    wgt = np.zeros((2, d))
    fastest = 0.0
    for contact in (0, 1):
        kc, bc = (ld.stiffness_N_per_m, ld.damping_Ns_per_m) if contact else (0.0, 0.0)
        a = np.zeros((d, d))
        a[0, 1] = 1.0
        a[1, 0], a[1, 1] = -(k + kc) / m, -(b + bc) / m
        bw = np.zeros(d)
        bw[1] = k / m
        if has_q:
            wq, zeta = 2 * math.pi * sm.frequency_Hz, sm.damping_ratio
            a[1, iq], a[1, iq + 1] = -kc / m, -bc / m
            a[iq, iq + 1] = 1.0
            a[iq + 1, iq], a[iq + 1, iq + 1] = -wq * wq, -2 * zeta * wq
            bw[iq + 1] = rest_q_gain * wq * wq
        if i_s >= 0:
            a[i_s, 0], a[i_s, i_s] = ws, -ws
            if has_q:
                a[i_s, iq] = ws
        ev, v = np.linalg.eig(a)
        # A real A gives conjugate pairs: X is real, so the twin of each pair need not be computed.
        order = np.lexsort((-ev.imag, ev.real))
        ev, v = ev[order], v[:, order]
        wgt[contact] = np.where(ev.imag > 0, 2.0, np.where(ev.imag < 0, 0.0, 1.0))
        if np.linalg.cond(v) > 1e8:
            raise ScenarioError("the stage, the second mode and the sensor have (nearly) coinciding poles "
                                f"({'in' if contact else 'out of'} contact): the exact integrator cannot separate "
                                "them; move [stage] damping or [second_mode] / [signal_chain] bandwidths a little")
        vi = np.linalg.inv(v)
        lam[contact], vec[contact], vinv[contact] = ev, v, vi
        pw[contact] = vi @ bw
        pc[contact] = vi[:, 1] / m
        fastest = max(fastest, float(np.max(np.abs(ev.imag))))
    scan = math.pi / (4.0 * fastest) if fastest > 0 else 1e300  # 1/8 of the fastest period
    return lam, vec, vinv, pw, pc, wgt, iq, i_s, scan


def effect_parameters(scenario, truth_kind: float, node_dv: float, beta: float, gamma: float, modal) -> np.ndarray:
    """The packed `fx` array of the effects kernel.

    Parameters
    ----------
    scenario : Scenario
        The [signal_chain] and [second_mode] keys.
    truth_kind : float
        FAMILY_PI or FAMILY_BOUC_WEN.
    node_dv : float
        Bouc-Wen node spacing under a lagging amplifier (V).
    beta, gamma : float
        Bouc-Wen shape (1/V); unused for the PI truth.
    modal : tuple
        `modal_tables`' result.

    Returns
    -------
    numpy.ndarray
        N_FX numbers in the FX_* layout (SI units, rad/s).
    """
    sc, sm = scenario.signal_chain, scenario.second_mode
    fx = np.zeros(N_FX)
    fx[FX_DELAY] = sc.dac_delay_samples
    fx[FX_AMP_W] = 2 * math.pi * sc.amplifier_bandwidth_Hz
    fx[FX_SLEW] = sc.amplifier_current_limit_mA * 1e-3 / (sc.piezo_capacitance_uF * 1e-6)
    fx[FX_SENSOR_W] = 2 * math.pi * sc.position_sensor_bandwidth_Hz
    fx[FX_DRIFT] = sc.position_drift_nm_per_K * 1e-9
    fx[FX_MODE_W], fx[FX_MODE_ZETA], fx[FX_MODE_GAIN] = 2 * math.pi * sm.frequency_Hz, sm.damping_ratio, sm.modal_gain
    fx[FX_FAMILY], fx[FX_BW_DV], fx[FX_BW_BETA], fx[FX_BW_GAMMA] = truth_kind, node_dv, beta, gamma
    fx[FX_IQ], fx[FX_IS], fx[FX_SCAN], fx[FX_DIM] = modal[6], modal[7], modal[8], modal[0].shape[1]
    return fx


def work_buffers(fx, n_play: int, n_deadzones: int, n_creep: int) -> tuple:
    """Scratch arrays of the effects kernel, made once per plant (no allocation per sample).

    Parameters
    ----------
    fx : numpy.ndarray
        `effect_parameters`' array.
    n_play, n_deadzones, n_creep : int
        Play operators, dead zones (with the linear one) and creep lags of the truth.

    Returns
    -------
    tuple of numpy.ndarray
        Play weights, node voltages and Hx, then X, X0, xi0, xi, segment inputs, creep terms.
    """
    n_nodes = MAX_NODES if fx[FX_FAMILY] != FAMILY_PI else 2 + n_play + n_deadzones * (n_play + 2)
    d = int(fx[FX_DIM])
    return (np.zeros(n_play), np.zeros(n_nodes), np.zeros(n_nodes), np.zeros(d), np.zeros(d), np.zeros(d, complex),
            np.zeros(d, complex), np.zeros(3 + n_creep), np.zeros((4, n_creep)))


def transition_tables(modal, fx, tau, h: float) -> tuple:
    """The linear part's exact transition over each of a sample's two pieces, precomputed.

    Between events (contact made or broken, a play operator engaging, a dead zone, the slew
    limit) the stage, second mode and sensor are one LTI system driven by w(t) = W0 + WE e^(mu t)
    + sum_j WH_j e^(-t/tau_j) and the constant force c (mu = -wa, the amplifier's lag). Over the
    fixed durations f h and (1 - f) h of the DAC delay's two pieces its solution is then
    X(D) = Phi X0 + G [W0, WE, c, WH_j]: one small matrix-vector product per piece instead of
    the modal exponentials. Phi and G are `_modal_at` of unit inputs, so they agree with the
    general path to rounding. Beside them, the tables of the cheap contact bound
    (`_stays_on_its_side`).

    Parameters
    ----------
    modal : tuple
        `modal_tables`' first six arrays (lam, vec, vinv, pw, pc, wgt).
    fx : numpy.ndarray
        `effect_parameters`' array (the delay, the amplifier's rate, the index of q).
    tau : numpy.ndarray
        Creep time constants (s).
    h : float
        Sample time (s).

    Returns
    -------
    tuple of numpy.ndarray
        phi (piece, contact, d, d), g (piece, contact, d, 3 + n_creep), e^(-D/tau_j) (piece,
        n_creep) and e^(mu D) (piece), the bound's complex pw/lam and pc/lam (contact, 2, d), its
        real weights (contact, 2, d) and the equilibrium's y per unit W0 and c (contact, 2).
    """
    lam, vec, vinv, pw, pc, wgt = modal[:6]
    d, nc = lam.shape[1], tau.shape[0]
    n = math.floor(fx[FX_DELAY])
    f = fx[FX_DELAY] - n
    durations = np.array([f * h, (1.0 - f) * h])  # as _step_fx splits the sample
    mu = -fx[FX_AMP_W]
    phi, g = np.zeros((2, 2, d, d)), np.zeros((2, 2, d, 3 + nc))
    xi, out = np.zeros(d, complex), np.zeros(d)
    for p, duration in enumerate(durations):
        for c in (0, 1):
            for r in range(d):
                _modal_at(duration, vinv[c][:, r].copy(), lam[c], vec[c], wgt[c], pw[c], pc[c], np.zeros(3 + nc), 0.0, tau, mu,
                          xi, out)
                phi[p, c, :, r] = out
            for col in range(3 + nc):  # the columns W0, WE, c, WH_j; in seg: W0, W1, WE, WH_j
                seg, force = np.zeros(3 + nc), 0.0
                if col == 2:
                    force = 1.0
                else:
                    seg[{0: 0, 1: 2}.get(col, col)] = 1.0
                _modal_at(duration, np.zeros(d, complex), lam[c], vec[c], wgt[c], pw[c], pc[c], seg, force, tau, mu, xi, out)
                g[p, c, :, col] = out
    e_tau, e_mu = _decays(durations, tau, mu)
    iq = int(fx[FX_IQ])
    cy = vec[:, 0, :] + (vec[:, iq, :] if iq >= 0 else 0.0)
    stable = np.all(lam.real[wgt > 0] <= 0.0)
    weight = np.where(wgt > 0, wgt * np.abs(cy), 0.0) if stable else np.where(wgt > 0, np.inf, 0.0)
    bound_c = np.stack([pw / lam, pc / lam], axis=1)
    bound_r = np.stack([weight, weight * np.abs(pw)], axis=1)
    y_eq = -np.stack([np.sum(wgt * (cy * pw / lam).real, axis=1), np.sum(wgt * (cy * pc / lam).real, axis=1)], axis=1)
    return phi, g, e_tau, e_mu, bound_c, bound_r, y_eq


def no_transition_tables() -> tuple:
    """`transition_tables`' shapes for a plant without effects (the effects kernel never runs).

    Returns
    -------
    tuple of numpy.ndarray
        Zeros of the same kinds and ranks.
    """
    return (np.zeros((2, 2, 2, 2)), np.zeros((2, 2, 2, 3)), np.zeros((2, 1)), np.zeros(2), np.zeros((2, 2, 2), complex),
            np.zeros((2, 2, 2)), np.zeros((2, 2)))


@njit(cache=True)
def _decays(durations, tau, mu):
    """e^(-D/tau_j) and e^(mu D) for each piece, by the same exp as `_advance_creep` (so bit for bit)."""
    e_tau = np.zeros((durations.shape[0], tau.shape[0]))
    e_mu = np.zeros(durations.shape[0])
    for p in range(durations.shape[0]):
        e_mu[p] = math.exp(mu * durations[p])
        for j in range(tau.shape[0]):
            e_tau[p, j] = math.exp(-durations[p] / tau[j])
    return e_tau, e_mu


# ----------------------------------------------------------------------------- exact integrals
@njit(cache=True)
def _phi1(z):
    """(e^z - 1)/z by its series, for |z| < 0.5 (to the last bit)."""
    s = 1.0 + 0.0j
    for n in range(16, 0, -1):
        s = 1.0 + z * s * (1.0 / (n + 1))  # a real factor: no complex division
    return s


@njit(cache=True)
def _ed(a, b, t, ea, eb):
    """(e^(a t) - e^(b t)) / (a - b), given ea = e^(a t) and eb = e^(b t) (`_modal_at` computes each
    exponential once): t e^(b t) at a = b, and no cancellation near it."""
    d = (a - b) * t
    if abs(d) < 0.5:
        return t * eb * _phi1(d)
    return (ea - eb) / (a - b)


@njit(cache=True)
def _ed2(a, t):
    """(e^(a t) - 1 - a t) / a^2 = integral of e^(a (t - s)) s ds over [0, t]."""
    z = a * t
    if abs(z) < 1.0:
        s = 1.0 + 0.0j
        for n in range(20, 0, -1):
            s = 1.0 + z * s * (1.0 / (n + 2))
        return 0.5 * t * t * s
    return (cmath.exp(z) - 1.0 - z) / (a * a)


# ----------------------------------------------------------------------------- one linear segment
@njit(cache=True)
def _prepare(seg, creep_c, z, cw, tau, h0, h1, he, mu, expansion):
    """Creep and w(t) of a segment whose Hx(t) = h0 + h1 t + he e^(mu t).

    z_j(t) = Zc + Zl t + Ze e^(mu t) + Zh e^(-t/tau_j) (creep_c rows 0..3), and
    w(t) = W0 + W1 t + WE e^(mu t) + sum_j WH_j e^(-t/tau_j) (seg[0..2], creep weights in seg[3:]).
    """
    csum = 0.0
    w0 = h0 + expansion
    we = he
    for j in range(tau.shape[0]):
        zc = h0 - h1 * tau[j]
        ze = he / (1.0 + mu * tau[j]) if he != 0.0 else 0.0
        creep_c[0, j], creep_c[1, j], creep_c[2, j], creep_c[3, j] = zc, h1, ze, z[j] - zc - ze
        csum += cw[j]
        w0 += cw[j] * zc
        we += cw[j] * ze
        seg[3 + j] = cw[j] * creep_c[3, j]
    seg[0], seg[1], seg[2] = w0, h1 * (1.0 + csum), we


@njit(cache=True)
def _w_at(seg, tau, mu, t):
    w = seg[0] + seg[1] * t + seg[2] * math.exp(mu * t)
    for j in range(tau.shape[0]):
        w += seg[3 + j] * math.exp(-t / tau[j])
    return w


@njit(cache=True)
def _modal_at(t, xi0, lam, vec, wgt, pw, pc, seg, c_force, tau, mu, xi, out):
    """X(t) (real, into out) from the modal initial values xi0 and the segment's inputs (xi: work)."""
    d = xi0.shape[0]
    nc = tau.shape[0]
    # Each exponential once: e^(lam_i t) serves all of mode i's terms; a real rate's e^(a t) is
    # cmath.exp's own result for a real argument (exp(a t) * cos 0, exp(a t) * sin 0), without the cos and sin.
    one = 1.0 + 0.0j
    e_mu = complex(math.exp(mu * t), 0.0) if seg[2] != 0.0 else one
    for i in range(d):
        if wgt[i] == 0.0:
            continue
        li = lam[i]
        e_li = cmath.exp(li * t)
        val = e_li * xi0[i] + (pw[i] * seg[0] + pc[i] * c_force) * _ed(li, 0.0, t, e_li, one)
        if seg[1] != 0.0:
            val += pw[i] * seg[1] * _ed2(li, t)
        if seg[2] != 0.0:
            val += pw[i] * seg[2] * _ed(mu, li, t, e_mu, e_li)
        for j in range(nc):
            if seg[3 + j] != 0.0:
                rate = -1.0 / tau[j]
                val += pw[i] * seg[3 + j] * _ed(rate, li, t, complex(math.exp(rate * t), 0.0), e_li)
        xi[i] = val
    for r in range(d):
        acc = 0.0
        for i in range(d):
            if wgt[i] != 0.0:
                acc += wgt[i] * (vec[r, i] * xi[i]).real
        out[r] = acc


@njit(cache=True)
def _y_dy(X, iq):
    if iq >= 0:
        return X[0] + X[iq], X[1] + X[iq + 1]
    return X[0], X[1]


@njit(cache=True)
def _ddy(X, w, contact, prm, fx, iq, c_force):
    """y'' = x'' + q'' from the equations of motion, at state X and actuator displacement w.

    c_force is the segment's constant force (P, and kc gap in contact).
    """
    m, k = prm[P_M], prm[P_K]
    y, dy = _y_dy(X, iq)
    acc = (k * w + c_force - prm[P_B] * X[1] - k * X[0]) / m
    if contact:
        acc -= (prm[P_KC] * y + prm[P_BC] * dy) / m
    if iq >= 0:
        wq = fx[FX_MODE_W]
        acc += -2.0 * fx[FX_MODE_ZETA] * wq * X[iq + 1] - wq * wq * X[iq] + fx[FX_MODE_GAIN] * wq * wq * w
    return acc


@njit(cache=True)
def _touch(t_lo, t_hi, f_lo_pos, xi0, lam, vec, wgt, pw, pc, seg, c_force, tau, mu, iq, gap, xi, X):
    """Time in [t_lo, t_hi] where y = gap (y - gap changes sign over it): safeguarded Newton."""
    t = 0.5 * (t_lo + t_hi)
    for _ in range(100):
        _modal_at(t, xi0, lam, vec, wgt, pw, pc, seg, c_force, tau, mu, xi, X)
        y, dy = _y_dy(X, iq)
        f = y - gap
        if (f > 0.0) == f_lo_pos:
            t_lo = t
        else:
            t_hi = t
        t_new = t - f / dy if dy != 0.0 else -1.0
        if not (t_lo < t_new < t_hi):
            t_new = 0.5 * (t_lo + t_hi)  # Newton left the bracket: bisect
        if abs(t_new - t) < 1e-16 or t_hi - t_lo < 1e-15:
            return t_new
        t = t_new
    return t


@njit(cache=True)
def _turn(t_lo, t_hi, dy_lo_pos, xi0, lam, vec, wgt, pw, pc, seg, c_force, tau, mu, iq, contact, prm, fx, xi, X):
    """Time in [t_lo, t_hi] where y' = 0 (y' changes sign over it): safeguarded Newton on y''."""
    t = 0.5 * (t_lo + t_hi)
    for _ in range(100):
        _modal_at(t, xi0, lam, vec, wgt, pw, pc, seg, c_force, tau, mu, xi, X)
        dy = _y_dy(X, iq)[1]
        if (dy > 0.0) == dy_lo_pos:
            t_lo = t
        else:
            t_hi = t
        ddy = _ddy(X, _w_at(seg, tau, mu, t), contact, prm, fx, iq, c_force)
        t_new = t - dy / ddy if ddy != 0.0 else -1.0
        if not (t_lo < t_new < t_hi):
            t_new = 0.5 * (t_lo + t_hi)
        if abs(t_new - t) < 1e-16 or t_hi - t_lo < 1e-15:
            return t_new
        t = t_new
    return t


@njit(cache=True)
def _first_switch(duration, inside, dy0, xi0, lam, vec, wgt, pw, pc, seg, c_force, tau, mu, iq, contact, prm, fx, gap, xi, X):
    """Earliest time in (0, duration) where the contact mode changes, or -1 with X = X(duration).

    dy0 is y' at the start. Returns (time, whether X holds X(duration)).
    """
    n_scan = max(1, math.ceil(duration / fx[FX_SCAN]))
    t_a, dy_a, in_a = 0.0, dy0, inside
    at_end = False
    for i in range(n_scan):
        t_b = duration if i == n_scan - 1 else duration * (i + 1) / n_scan
        _modal_at(t_b, xi0, lam, vec, wgt, pw, pc, seg, c_force, tau, mu, xi, X)
        at_end = i == n_scan - 1
        y_b, dy_b = _y_dy(X, iq)
        in_b = y_b > gap
        if in_b != in_a:
            return _touch(t_a, t_b, in_a, xi0, lam, vec, wgt, pw, pc, seg, c_force, tau, mu, iq, gap, xi, X), False
        if dy_a != 0.0 and (dy_a > 0.0) != (dy_b > 0.0):
            # An extremum inside: the stage may touch and leave (or leave and touch) within it.
            t_e = _turn(t_a, t_b, dy_a > 0.0, xi0, lam, vec, wgt, pw, pc, seg, c_force, tau, mu, iq, contact, prm, fx, xi, X)
            _modal_at(t_e, xi0, lam, vec, wgt, pw, pc, seg, c_force, tau, mu, xi, X)
            at_end = False
            if (_y_dy(X, iq)[0] > gap) != in_a:
                return _touch(t_a, t_e, in_a, xi0, lam, vec, wgt, pw, pc, seg, c_force, tau, mu, iq, gap, xi, X), False
        t_a, dy_a, in_a = t_b, dy_b, in_b
    return -1.0, at_end


@njit(cache=True)
def _gather(X0, state, aux, iq, i_s):
    """The linear chain's state vector from the stage state and the mode's and sensor's aux slots."""
    X0[0], X0[1] = state[0], state[1]
    if iq >= 0:
        X0[iq], X0[iq + 1] = aux[AX_Q], aux[AX_QD]
    if i_s >= 0:
        X0[i_s] = aux[AX_SENSOR]


@njit(cache=True)
def _scatter(X, state, aux, iq, i_s):
    """`_gather` backwards: the chain's state vector into the stage state and the aux slots."""
    state[0], state[1] = X[0], X[1]
    if iq >= 0:
        aux[AX_Q], aux[AX_QD] = X[iq], X[iq + 1]
    if i_s >= 0:
        aux[AX_SENSOR] = X[i_s]


@njit(cache=True)
def _advance_creep(z, creep_c, tau, mu, t):
    for j in range(tau.shape[0]):
        z[j] = creep_c[0, j] + creep_c[1, j] * t + creep_c[2, j] * math.exp(mu * t) + creep_c[3, j] * math.exp(-t / tau[j])


@njit(cache=True)
def _segment_fx(state, aux, creep_z, prm, fx, tau, cw, modal, work, duration, h0, h1, he, mu, expansion, c_base, gap):
    """Integrate `duration` with Hx(t) = h0 + h1 t + he e^(mu t), switching contact as it happens."""
    lam, vec, vinv, pw, pc, wgt = modal[0], modal[1], modal[2], modal[3], modal[4], modal[5]
    X, X0, xi0, xi, seg, creep_c = work
    d = X.shape[0]
    iq, i_s = int(fx[FX_IQ]), int(fx[FX_IS])
    load = prm[P_LOAD] > 0.0
    remaining = duration
    switches = 0
    while remaining > 0.0:
        contact = int(aux[AX_CONTACT]) if load else 0
        _gather(X0, state, aux, iq, i_s)
        for i in range(d):
            if wgt[contact, i] == 0.0:
                continue
            acc = 0.0 + 0.0j
            for r in range(d):
                acc += vinv[contact, i, r] * X0[r]
            xi0[i] = acc
        _prepare(seg, creep_c, creep_z, cw, tau, h0, h1, he, mu, expansion)
        c_force = c_base + prm[P_KC] * gap if contact else c_base
        t_switch, at_end = -1.0, False
        # The scan only where the cheap bound cannot rule a switch out: where it can, the scan would
        # find none, and X(remaining) below is its last point, so the result is the same.
        if load and switches < MAX_SWITCHES and not _stays_on_its_side(
                X0, vinv[contact], modal[10][contact], modal[11][contact], modal[12][contact], seg, c_force, remaining, d,
                contact, gap):
            t_switch, at_end = _first_switch(remaining, contact == 1, _y_dy(X0, iq)[1], xi0, lam[contact], vec[contact],
                                             wgt[contact], pw[contact], pc[contact], seg, c_force, tau, mu, iq, contact,
                                             prm, fx, gap, xi, X)
        step = remaining if (t_switch <= 0.0 or t_switch >= remaining) else t_switch
        if not (at_end and step == remaining):
            _modal_at(step, xi0, lam[contact], vec[contact], wgt[contact], pw[contact], pc[contact], seg, c_force, tau, mu,
                      xi, X)
        _advance_creep(creep_z, creep_c, tau, mu, step)
        if step < remaining:
            switches += 1
            dy = _y_dy(X, iq)[1]
            X[0] = gap - X[iq] if iq >= 0 else gap  # on the boundary; the direction picks the next mode
            aux[AX_CONTACT] = 1.0 if dy > 0.0 else 0.0
            h0 += h1 * step
            he *= math.exp(mu * step)
        _scatter(X, state, aux, iq, i_s)
        remaining -= step


@njit(cache=True)
def _stays_on_its_side(X0, vinv, bound_c, bound_r, y_eq, seg, c_force, duration, d, contact, gap):
    """Whether y = x + q stays on its side of the gap all through the piece (then no contact search).

    In modal coordinates about the equilibrium of the constant inputs (W0, c), eta_i(t) =
    e^(lam_i t) eta_i(0) + the response to r(t) = w(t) - W0, |r| <= |W1| D + |WE| + sum_j |WH_j|
    over the piece; with Re lam_i <= 0,
    |eta_i(t)| <= |eta_i(0)| + |pw_i| t max|r|. So |y(t) - y_eq| <= sum_i wgt_i |cy_i| (|eta_i(0)|
    + |pw_i| D max|r|), cy_i the eigenvector's x + q. A generous relative margin covers rounding.
    """
    r_max = abs(seg[2]) + abs(seg[1]) * duration  # the ramp W1 t of an amplifier slewing (0 over a piece)
    for j in range(3, seg.shape[0]):
        r_max += abs(seg[j])
    centre = y_eq[0] * seg[0] + y_eq[1] * c_force
    spread = 0.0
    for i in range(d):
        a = bound_r[0, i]
        if a == 0.0:
            continue
        eta = bound_c[0, i] * seg[0] + bound_c[1, i] * c_force
        for r in range(d):
            eta += vinv[i, r] * X0[r]
        spread += a * abs(eta) + bound_r[1, i] * duration * r_max
    spread += 1e-9 * (abs(centre) + spread) + 1e-18
    if contact:
        return centre - spread > gap
    return centre + spread < gap


@njit(cache=True, inline="always")
def _segment_piece(state, aux, creep_z, prm, fx, tau, cw, modal, work, piece, duration, h0, he, mu, expansion, c_base, gap):
    """`_segment_fx` over a whole piece (Hx = h0 + he e^(mu t), mu = -wa or he = 0) by the precomputed
    transition, unless the contact bound cannot rule out a switch inside it (then `_segment_fx`)."""
    phi, g, e_tau, e_mu = modal[6][piece], modal[7][piece], modal[8][piece], modal[9][piece]
    X, X0, seg, creep_c = work[0], work[1], work[4], work[5]
    d = X.shape[0]
    iq, i_s = int(fx[FX_IQ]), int(fx[FX_IS])
    load = prm[P_LOAD] > 0.0
    contact = int(aux[AX_CONTACT]) if load else 0
    _gather(X0, state, aux, iq, i_s)
    _prepare(seg, creep_c, creep_z, cw, tau, h0, 0.0, he, mu, expansion)
    c_force = c_base + prm[P_KC] * gap if contact else c_base
    if load and not _stays_on_its_side(X0, modal[2][contact], modal[10][contact], modal[11][contact], modal[12][contact], seg,
                                       c_force, duration, d, contact, gap):
        _segment_fx(state, aux, creep_z, prm, fx, tau, cw, modal, work, duration, h0, 0.0, he, mu, expansion, c_base, gap)
        return
    p, gc = phi[contact], g[contact]
    nc = tau.shape[0]
    for r in range(d):
        acc = gc[r, 0] * seg[0] + gc[r, 1] * seg[2] + gc[r, 2] * c_force
        for j in range(nc):
            acc += gc[r, 3 + j] * seg[3 + j]
        for c in range(d):
            acc += p[r, c] * X0[c]
        X[r] = acc
    for j in range(nc):  # _advance_creep with the piece's exponentials (no ramp here)
        creep_z[j] = creep_c[0, j] + creep_c[1, j] * duration + creep_c[2, j] * e_mu + creep_c[3, j] * e_tau[j]
    _scatter(X, state, aux, iq, i_s)


# ----------------------------------------------------------------------------- hysteresis along a path
@njit(cache=True)
def _pi_y(z, wts):
    y = 0.0
    for i in range(z.shape[0]):
        y += wts[i] * z[i]
    return y


@njit(cache=True)
def _hx_now(play_z, wts, dz_d, dz_s, aux, fx, bw_d, vp):
    if fx[FX_FAMILY] == FAMILY_PI:
        return deadzone_superposition(_pi_y(play_z, wts), dz_d, dz_s)
    return bw_d * vp - aux[AX_BW_H]


@njit(cache=True)
def _jump(play_z, play_r, aux, fx, bw_d, bw_alpha, v0, v1):
    """Move the hysteresis state with the piezo voltage from v0 to v1 (monotone)."""
    if fx[FX_FAMILY] == FAMILY_PI:
        play_update(play_z, play_r, v1)
    else:
        aux[AX_BW_H] = _bw_advance(aux[AX_BW_H], v0, v1, bw_d, bw_alpha, fx[FX_BW_BETA], fx[FX_BW_GAMMA])


@njit(cache=True)
def _linear_stretch(play_z, play_r, wts, dz_d, dz_s, aux, fx, bw_d, bw_alpha, va, vb):
    """Whether `_nodes` from va to vb gives one stretch (its two ends), without making them.

    Returns (whether, Hx at vb, the Bouc-Wen state at vb). PI: no play operator starts to move
    and no dead-zone threshold is crossed strictly inside; Bouc-Wen: the move spans one node.
    The same arithmetic as `_nodes`, so the same Hx to the bit.
    """
    if fx[FX_FAMILY] != FAMILY_PI:
        if math.ceil(abs(vb - va) / fx[FX_BW_DV]) > 1:
            return False, 0.0, 0.0
        h = _bw_advance(aux[AX_BW_H], va, vb, bw_d, bw_alpha, fx[FX_BW_BETA], fx[FX_BW_GAMMA])
        return True, bw_d * vb - h, h
    sigma = 1.0 if vb > va else -1.0
    y_prev = 0.0
    y_next = 0.0
    for i in range(play_z.shape[0]):
        v = play_z[i] + sigma * play_r[i]
        if sigma * (v - va) > PLAY_TOL_V and sigma * (vb - v) > PLAY_TOL_V:
            return False, 0.0, 0.0
        y_prev += wts[i] * play_z[i]
        y_next += wts[i] * max(vb - play_r[i], min(vb + play_r[i], play_z[i]))  # play_update's rule
    lo_y, hi_y = min(y_prev, y_next), max(y_prev, y_next)
    for j in range(dz_d.shape[0]):
        if dz_d[j] != 0.0 and lo_y < dz_d[j] < hi_y:
            return False, 0.0, 0.0
    return True, deadzone_superposition(y_next, dz_d, dz_s), 0.0


@njit(cache=True)
def _nodes(play_z, play_r, wts, dz_d, dz_s, aux, fx, bw_d, bw_alpha, va, vb, nv, nh):
    """Voltages from va to vb (monotone) between which Hx is linear in V, and Hx there.

    PI: where a play operator starts to move, or the play superposition meets a dead-zone
    threshold (exact). Bouc-Wen: equal steps of at most fx[FX_BW_DV] (interpolation nodes).
    Leaves the hysteresis state unchanged; returns the node count (both ends included).
    """
    sigma = 1.0 if vb > va else -1.0
    if fx[FX_FAMILY] != FAMILY_PI:
        n = min(MAX_NODES - 1, max(1, math.ceil(abs(vb - va) / fx[FX_BW_DV])))
        h = aux[AX_BW_H]
        v = va
        for i in range(n + 1):
            u = vb if i == n else va + (vb - va) * i / n
            h = _bw_advance(h, v, u, bw_d, bw_alpha, fx[FX_BW_BETA], fx[FX_BW_GAMMA])
            v = u
            nv[i], nh[i] = u, bw_d * u - h
        return n + 1
    # Play breakpoints, in the direction of motion.
    bp = np.empty(play_z.shape[0])
    nb = 0
    for i in range(play_z.shape[0]):
        v = play_z[i] + sigma * play_r[i]
        if sigma * (v - va) > PLAY_TOL_V and sigma * (vb - v) > PLAY_TOL_V:
            j = nb
            while j > 0 and sigma * (bp[j - 1] - v) > 0.0:  # insertion sort
                bp[j] = bp[j - 1]
                j -= 1
            bp[j] = v
            nb += 1
    z = play_z.copy()
    n = 0
    v_prev, y_prev = va, _pi_y(z, wts)
    nv[0], nh[0] = va, deadzone_superposition(y_prev, dz_d, dz_s)
    for i in range(nb + 1):
        v_next = bp[i] if i < nb else vb
        play_update(z, play_r, v_next)
        y_next = _pi_y(z, wts)
        # Dead-zone thresholds crossed on this stretch, where y is linear in V.
        lo_y, hi_y = min(y_prev, y_next), max(y_prev, y_next)
        first = n + 1
        for j in range(dz_d.shape[0]):
            dj = dz_d[j]
            if dj != 0.0 and lo_y < dj < hi_y:
                v_cross = v_prev + (dj - y_prev) / (y_next - y_prev) * (v_next - v_prev)
                k = n + 1
                while k > first and sigma * (nv[k - 1] - v_cross) > 0.0:
                    nv[k], nh[k] = nv[k - 1], nh[k - 1]
                    k -= 1
                nv[k], nh[k] = v_cross, deadzone_superposition(dj, dz_d, dz_s)
                n += 1
        n += 1
        nv[n], nh[n] = v_next, deadzone_superposition(y_next, dz_d, dz_s)
        v_prev, y_prev = v_next, y_next
    return n + 1


@njit(cache=True, inline="always")
def _phase(state, play_z, creep_z, aux, prm, fx, tables, modal, work, cw, wts, bw_d, bw_alpha, kind, duration, va, vb, vin,
           expansion, c_base, gap, nv, nh, piece):
    """One amplifier phase: HOLD (Vp constant), RAMP (at +-S) or EXP (towards vin) from va to vb.

    `piece` (0 or 1) says that the phase is the whole of that piece of the sample, so that its
    precomputed transition applies where Hx stays linear in Vp (-1: it is not).
    """
    play_r, dz_d, dz_s, tau = tables[0], tables[2], tables[3], tables[4]
    if kind == HOLD or vb == va:
        hx = _hx_now(play_z, wts, dz_d, dz_s, aux, fx, bw_d, va)
        if piece >= 0:
            _segment_piece(state, aux, creep_z, prm, fx, tau, cw, modal, work, piece, duration, hx, 0.0, 0.0, expansion, c_base,
                           gap)
        else:
            _segment_fx(state, aux, creep_z, prm, fx, tau, cw, modal, work, duration, hx, 0.0, 0.0, 0.0, expansion, c_base, gap)
        return
    if piece >= 0 and kind == EXP:
        linear, h_end, bw_h_end = _linear_stretch(play_z, play_r, wts, dz_d, dz_s, aux, fx, bw_d, bw_alpha, va, vb)
        if linear:  # as the general path below with its one segment, by the precomputed transition
            h_start = _hx_now(play_z, wts, dz_d, dz_s, aux, fx, bw_d, va)
            dv = vb - va
            beta = (h_end - h_start) / dv if abs(dv) > 1e-13 else 0.0
            _segment_piece(state, aux, creep_z, prm, fx, tau, cw, modal, work, piece, duration, h_start - beta * (va - vin),
                           beta * (va - vin), -fx[FX_AMP_W], expansion, c_base, gap)
            if fx[FX_FAMILY] == FAMILY_PI:
                play_update(play_z, play_r, vb)
            else:
                aux[AX_BW_H] = bw_h_end
            return
    n = _nodes(play_z, play_r, wts, dz_d, dz_s, aux, fx, bw_d, bw_alpha, va, vb, nv, nh)
    sigma = 1.0 if vb > va else -1.0
    wa, slew = fx[FX_AMP_W], fx[FX_SLEW]
    t_prev = 0.0
    for i in range(n - 1):
        if i == n - 2:
            t_next = duration
        elif kind == RAMP:
            t_next = sigma * (nv[i + 1] - va) / slew
        else:
            t_next = math.log((va - vin) / (nv[i + 1] - vin)) / wa
        dv = nv[i + 1] - nv[i]
        beta = (nh[i + 1] - nh[i]) / dv if abs(dv) > 1e-13 else 0.0
        if kind == RAMP:
            h0, h1, he, mu = nh[i], beta * sigma * slew, 0.0, 0.0
        else:
            h0, h1, he, mu = nh[i] - beta * (nv[i] - vin), 0.0, beta * (nv[i] - vin), -wa
        if t_next > t_prev:
            _segment_fx(state, aux, creep_z, prm, fx, tau, cw, modal, work, t_next - t_prev, h0, h1, he, mu, expansion, c_base, gap)
        t_prev = t_next
    _jump(play_z, play_r, aux, fx, bw_d, bw_alpha, va, vb)


@njit(cache=True, inline="always")
def _piece(state, play_z, creep_z, aux, prm, fx, tables, modal, work, cw, wts, bw_d, bw_alpha, duration, vin,
           expansion, c_base, gap, nv, nh, piece):
    """Piece `piece` (0: the fraction f of the DAC delay, 1: the rest) of a sample, over which the
    amplifier is asked for the constant voltage vin."""
    wa, slew = fx[FX_AMP_W], fx[FX_SLEW]
    play_r = tables[0]
    vp = aux[AX_VP]
    if wa == 0.0 and slew == 0.0:  # ideal amplifier: the voltage steps
        if vin != vp:
            _jump(play_z, play_r, aux, fx, bw_d, bw_alpha, vp, vin)
            aux[AX_VP] = vin
        _phase(state, play_z, creep_z, aux, prm, fx, tables, modal, work, cw, wts, bw_d, bw_alpha, HOLD, duration, vin, vin, vin,
               expansion, c_base, gap, nv, nh, piece)
        return
    left = duration
    while left > 0.0:
        vp = aux[AX_VP]
        if vp == vin:
            _phase(state, play_z, creep_z, aux, prm, fx, tables, modal, work, cw, wts, bw_d, bw_alpha, HOLD, left, vp, vp, vin,
                   expansion, c_base, gap, nv, nh, piece)
            return
        sigma = 1.0 if vin > vp else -1.0
        far = abs(vin - vp)
        if slew > 0.0 and (wa == 0.0 or far * wa > slew * (1.0 + 1e-12)):
            # Current-limited: a ramp at the slew rate until the linear lag takes over (or vin is reached).
            t_ramp = (far - (slew / wa if wa > 0.0 else 0.0)) / slew
            if t_ramp >= left:
                vb = vp + sigma * slew * left
                _phase(state, play_z, creep_z, aux, prm, fx, tables, modal, work, cw, wts, bw_d, bw_alpha, RAMP, left, vp, vb, vin,
                       expansion, c_base, gap, nv, nh, -1)
                aux[AX_VP] = vb
                return
            vb = vin - sigma * slew / wa if wa > 0.0 else vin
            _phase(state, play_z, creep_z, aux, prm, fx, tables, modal, work, cw, wts, bw_d, bw_alpha, RAMP, t_ramp, vp, vb, vin,
                   expansion, c_base, gap, nv, nh, -1)
            aux[AX_VP] = vb
            left -= t_ramp
            piece = -1  # what is left is shorter than the piece: its transition is not the precomputed one
        else:
            decay = modal[9][piece] if piece >= 0 else math.exp(-wa * left)  # the same exp, precomputed
            vb = vin + (vp - vin) * decay
            _phase(state, play_z, creep_z, aux, prm, fx, tables, modal, work, cw, wts, bw_d, bw_alpha, EXP, left, vp, vb, vin,
                   expansion, c_base, gap, nv, nh, piece)
            aux[AX_VP] = vb
            return


# ----------------------------------------------------------------------------- one sample
@njit(cache=True)
def _step_fx(state, play_z, creep_z, aux, prm, fx, tables, bw_tables, modal, buffers, cw, volts, temp, force, gap):
    """One sample with the effects: DAC delay, amplifier, hysteresis, creep, stage, mode, sensor.

    `volts` is the amplifier voltage asked for at this sampling instant; `force` the disturbance
    and `gap` the load cell's position held over the sample; `buffers` is `work_buffers`'
    scratch space. Returns Hx at the sample's end.

    `_piece`, `_phase` and `_segment_piece` are inlined into it (numba's inline="always"): a call
    that takes the plant's tuples pushes some 300 words of array fields, so the common sample is
    one compiled body, and only the general paths (`_segment_fx`, `_nodes`) remain calls.
    """
    _, shape, dz_d, dz_s, tau, t_grid, a_tab, b_tab = tables
    wts, nv, nh = buffers[0], buffers[1], buffers[2]
    work = buffers[3:]
    expansion = _thermal_terms(prm, tau, temp, cw)
    bw_d = bw_alpha = 0.0
    if fx[FX_FAMILY] == FAMILY_PI:
        a = interp_at(temp, t_grid, a_tab)
        b = interp_at(temp, t_grid, b_tab)
        wts[0] = a
        for i in range(1, play_z.shape[0]):
            wts[i] = b * shape[i]
    else:
        bw_d = interp_at(temp, bw_tables[0], bw_tables[1])
        bw_alpha = interp_at(temp, bw_tables[0], bw_tables[2])
    c_base = prm[P_FORCE] + force
    # The contact mode at the sample's start (the gap may have moved); kept on the boundary itself.
    y = state[0] + aux[AX_Q] if fx[FX_IQ] >= 0 else state[0]
    if prm[P_LOAD] > 0.0 and abs(y - gap) > CONTACT_TOL_M:
        aux[AX_CONTACT] = 1.0 if y > gap else 0.0
    h = prm[P_H]
    delay = fx[FX_DELAY]
    n = math.floor(delay)
    f = delay - n
    held = (volts, aux[AX_U1], aux[AX_U2], aux[AX_U2])
    if f > 0.0:
        _piece(state, play_z, creep_z, aux, prm, fx, tables, modal, work, cw, wts, bw_d, bw_alpha, f * h, held[n + 1],
               expansion, c_base, gap, nv, nh, 0)
    _piece(state, play_z, creep_z, aux, prm, fx, tables, modal, work, cw, wts, bw_d, bw_alpha, (1.0 - f) * h, held[n],
           expansion, c_base, gap, nv, nh, 1)
    aux[AX_U2], aux[AX_U1] = aux[AX_U1], volts
    hx = _hx_now(play_z, wts, dz_d, dz_s, aux, fx, bw_d, aux[AX_VP])
    aux[AX_HX] = hx
    return hx


@njit(cache=True)
def _outputs_fx(state, aux, prm, fx, temp, gap):
    """(position, velocity, contact force, sensor output) the load cell and sensor see now.

    Position is the end effector's, x + q; the sensor output is its lagged value (or itself)
    plus the drift at `temp`, before the sensor's noise and ADC.
    """
    iq = fx[FX_IQ] >= 0
    y = state[0] + aux[AX_Q] if iq else state[0]
    dy = state[1] + aux[AX_QD] if iq else state[1]
    fe = prm[P_KC] * (y - gap) + prm[P_BC] * dy if prm[P_LOAD] > 0.0 and y > gap else 0.0
    sensed = aux[AX_SENSOR] if fx[FX_IS] >= 0 else y
    return y, dy, fe, sensed + fx[FX_DRIFT] * (temp - prm[P_TREF])


@njit(cache=True)
def _run_fx(state, play_z, creep_z, aux, prm, fx, tables, bw_tables, modal, buffers, cw, volts, temps, forces, gaps, out):
    """Open loop over a voltage sequence; out[k] = (y, y', Fe, Hx, sensor, Vp) at the start of sample k+1.

    Fe and the sensor output at the new instant use that instant's gap and temperature
    (gaps[k+1], temps[k+1]).
    """
    state, play_z, creep_z, aux, prm, fx, cw = (borrowed(state), borrowed(play_z), borrowed(creep_z), borrowed(aux),
                                                borrowed(prm), borrowed(fx), borrowed(cw))
    tables, bw_tables, modal, buffers = borrowed_tables(tables, bw_tables, modal, buffers)
    for n in range(volts.shape[0]):
        hx = _step_fx(state, play_z, creep_z, aux, prm, fx, tables, bw_tables, modal, buffers, cw, volts[n], temps[n], forces[n],
                      gaps[n])
        y, dy, fe, sensed = _outputs_fx(state, aux, prm, fx, temps[n + 1], gaps[n + 1])
        out[n, 0], out[n, 1], out[n, 2], out[n, 3], out[n, 4], out[n, 5] = y, dy, fe, hx, sensed, aux[AX_VP]


@njit(cache=True)
def borrowed_tables(tables, bw_tables, modal, buffers):
    """The plant's tuples of arrays (`Plant._tables`, `_bw_tables`, `_modal`, `_buffers`) as borrowed
    views (`sim.plant.borrowed`): passed down `_step_fx`'s call chain every sample with no
    reference counting. Made once per run, by a caller that holds the tuples themselves.

    Parameters
    ----------
    tables, bw_tables, modal, buffers : tuple of numpy.ndarray
        The plant's tuples (8, 3, 13 and 9 arrays).

    Returns
    -------
    tuple
        The four tuples, member for member, each array borrowed.
    """
    b = borrowed
    t, w, m, f = tables, bw_tables, modal, buffers
    return ((b(t[0]), b(t[1]), b(t[2]), b(t[3]), b(t[4]), b(t[5]), b(t[6]), b(t[7])), (b(w[0]), b(w[1]), b(w[2])),
            (b(m[0]), b(m[1]), b(m[2]), b(m[3]), b(m[4]), b(m[5]), b(m[6]), b(m[7]), b(m[8]), b(m[9]), b(m[10]), b(m[11]),
             b(m[12])),
            (b(f[0]), b(f[1]), b(f[2]), b(f[3]), b(f[4]), b(f[5]), b(f[6]), b(f[7]), b(f[8])))
