"""The design's certificate: both laws' linear loops at every corner of the declared uncertainty.

Inside its boundary layer (|S| < phi, where the tuned law lives: max |S|/phi < 0.001 on every
plant measured) the proposed law is linear, so its loop is certified as the PID's is:

    controller  the observer (design/observer.py's current estimator), the perturbation estimate
                d^, the load-cell filter, the sliding variable S and the law u with
                sat(S/phi) = S/phi (design/laws.py's SmcFloat.step, references zero, no clamp);
                or the PID (PidFloat.step, reference zero). Inputs y(k) and Fe(k), output x_cmd(k).
    plant       the linear chain of design/margins.py (`effects_ss`: amplifier lag, stage,
                second mode, sensor lag, fractional DAC delay behind the ZOH) plus whole samples
                of delay; in contact the stage's stiffness and damping are k + kc and b + bc,
                and the load cell measures Fe = kc x + bc x' (the stage's own motion).
    loop        broken at the plant input: L(z) = -K(z) P(z), closed by negative unity feedback.

At each corner (design/uncertainty.py) the certificate gives:

- `stable`: every eigenvalue of the closed loop's state matrix inside the unit circle, and its
  `decay_per_s` = -ln(max |eig|) / Ts (negative: the growth rate of an unstable loop).
- `alpha`: the symmetric disk margin (skew 0; Seiler, Packard and Gahinet, "An Introduction to
  Disk Margins", IEEE CSM 2020; python-control's `disk_margins` with skew = 0 evaluates the
  same "balanced" sensitivity): alpha = 1 / max_w |S - 1/2| = 2 / max_w |S - T|, S = 1/(1 + L),
  T = L/(1 + L); 0 when the closed loop is unstable. The loop stays stable for any gain factor in
  [(1 - alpha/2)/(1 + alpha/2), (1 + alpha/2)/(1 - alpha/2)] and phase within +-2 atan(alpha/2)
  at once.
- `gain_margin_dB`, `phase_margin_deg`: the smallest distance to the critical point over every
  crossing (a resonance gives several): |20 log10 |L|| where L crosses the negative real axis,
  |180 deg - |arg L|| where |L| = 1; inf when there is none.

Numerics: the matrix exponentials, solves and eigenvalues here are BLAS and LAPACK routes whose
last bits depend on the CPU (design/numerics.py). Nothing committed may depend on those bits,
so every figure is rounded before it enters design.json (alpha to 0.001, margins to 0.01 dB and
0.01 deg, the decay rate to 3 significant figures) and stability is a classification with a
margin (|eig| < 1 - 1e-9); the refusal compares the rounded alpha. The numeric-environment test
(tests/test_numeric_environments.py) designs the default stage under two environments and
requires design.json to be identical.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from design.certificate_text import LAW_NAMES
from design.errors import DesignError
from design.margins import LinearStage, effects_continuous, held_with_fraction
from design.numerics import exp
from design.uncertainty import Corner, corners

STABLE_RADIUS = 1.0 - 1e-9
GRID_POINTS = 1500
LOWEST_HZ = 0.1
LAWS = ("smc", "pid")


@dataclass(frozen=True)
class StateSpace:
    """A discrete linear system x(k+1) = A x(k) + B v(k), w(k) = C x(k) + D v(k) (SI units)."""
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


def _from_step(step, n_state: int, n_in: int) -> StateSpace:
    """The matrices of a linear step function (state, inputs) -> (new state, outputs), column by column."""
    cols = [step(np.eye(n_state)[i], np.zeros(n_in)) for i in range(n_state)]
    ins = [step(np.zeros(n_state), np.eye(n_in)[i]) for i in range(n_in)]
    a = np.array([c[0] for c in cols]).T.reshape(n_state, n_state)
    c = np.array([c[1] for c in cols]).T.reshape(-1, n_state)
    b = np.array([c[0] for c in ins]).T.reshape(n_state, n_in)
    d = np.array([c[1] for c in ins]).T.reshape(-1, n_in)
    return StateSpace(a, b, c, d)


def smc_controller(design: dict) -> StateSpace:
    """The proposed law inside its boundary layer as a linear system, [y (m), Fe (N)] -> x_cmd (m).

    State [x^, v^, d^ (the observer's estimate), Fe filtered, u(k-1), S], the step of
    design/laws.py's SmcFloat with zero references, no clamp and sat(S/phi) = S/phi.

    Parameters
    ----------
    design : dict
        The design (design.json's content): stage, impedance, smc, observer, sample_time_s.

    Returns
    -------
    StateSpace
        Six states; inputs y(k) (m) and Fe(k) (N); output x_cmd(k) = u(k) / k (m).
    """
    ts = design["sample_time_s"]
    st, imp, g, obs = design["stage"], design["impedance"], design["smc"], design["observer"]
    m, b, k = st["m"], st["b"], st["k"]
    mb, bb, kb = imp["mb"], imp["bb"], imp["kb"]
    ad, bd, gain = np.array(obs["Ad"]), np.array(obs["Bd"]), np.array(obs["L"])
    cz, dz = np.array(obs["Cz"]), np.array(obs["Dz"])
    alpha = exp(-2 * math.pi * g["force_filter_Hz"] * ts)
    slope = g["lambda"] + g["gamma"] / g["phi"]

    def step(state, inputs):
        s_hat, fe_f, u_prev, s = state[:3], state[3], state[4], state[5]
        y, fe = inputs
        fe_new = alpha * fe_f + (1 - alpha) * fe
        pred = ad.dot(s_hat) + bd * (u_prev - fe_f)
        s_new = pred + gain * (y - pred[0])
        x_hat, v_hat, a_hat, d_hat = cz.dot(s_new) + dz * (u_prev - fe_new)
        sliding = s + ts * (mb * a_hat + bb * v_hat + kb * x_hat + fe_new) / mb
        u = (b * v_hat + k * x_hat + fe_new - d_hat - (m / mb) * (bb * v_hat + kb * x_hat + fe_new) - slope * sliding)
        return np.array([*s_new, fe_new, u, sliding]), np.array([u / k])

    return _from_step(step, 6, 2)


def pid_controller(design: dict) -> StateSpace:
    """The PID as a linear system, [y (m), Fe (N)] -> x_cmd (m) (Fe unused).

    State [integral, filtered derivative, e(k-1)], the step of design/laws.py's PidFloat with a
    zero reference and no clamp.

    Parameters
    ----------
    design : dict
        The design: pid (kp, ki_per_s, kd_s, derivative_filter_Hz), sample_time_s.

    Returns
    -------
    StateSpace
        Three states; inputs y(k) (m) and Fe(k) (N); output x_cmd(k) (m).
    """
    ts, p = design["sample_time_s"], design["pid"]
    a = exp(-2 * math.pi * p["derivative_filter_Hz"] * ts)

    def step(state, inputs):
        integral, deriv, e_prev = state
        e = -inputs[0]
        deriv = a * deriv + (1 - a) * (e - e_prev) / ts
        integral = integral + ts * e
        return np.array([integral, deriv, e]), np.array([p["kp"] * e + p["ki_per_s"] * integral + p["kd_s"] * deriv])

    return _from_step(step, 3, 2)


def corner_stage(c: Corner) -> LinearStage:
    """The corner as design/margins.py's LinearStage (in contact: k + kc, b + bc, the force k g x_cmd kept).

    Parameters
    ----------
    c : Corner
        The corner plant.

    Returns
    -------
    LinearStage
        m (kg), b (N s/m), k (N/m), gain (m/m) and the effects.
    """
    k_total = c.k + c.kc
    return LinearStage(m=c.m, b=c.b + c.bc, k=k_total, gain=c.gain * c.k / k_total, dac_delay_samples=c.dac_delay_samples,
                       amplifier_bandwidth_Hz=c.amplifier_bandwidth_Hz, sensor_bandwidth_Hz=c.sensor_bandwidth_Hz,
                       mode_frequency_Hz=c.mode_frequency_Hz, mode_damping=c.mode_damping, mode_gain=c.mode_gain)


def corner_continuous(c: Corner) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The corner's continuous chain, x_cmd (m) -> [y (m), Fe (N)], as (A, B, C).

    design/margins.py's `effects_continuous` of `corner_stage` (in contact k + kc and b + bc on
    the stage), plus what the plant (sim/plant/effects.py) adds with a second mode in contact:
    the load cell presses on the end effector, x + q, so its spring and damper also act on the
    stage through q (-kc q - bc q'), and it measures Fe = kc (x + q) + bc (x' + q').

    Parameters
    ----------
    c : Corner
        The corner plant.

    Returns
    -------
    A, B, C : numpy.ndarray
        State [(a), x, x', (q, q'), (s)]; C's rows: the sensed position, the contact force.
    """
    stage = corner_stage(c)
    a, b, cy = effects_continuous(stage)
    ix = 1 if stage.amplifier_bandwidth_Hz > 0 else 0
    cf = np.zeros((1, a.shape[0]))
    cf[0, ix], cf[0, ix + 1] = c.kc, c.bc
    if c.mode_frequency_Hz and c.mode_gain:
        iq = ix + 2
        a[ix + 1, iq] -= c.kc / c.m
        a[ix + 1, iq + 1] -= c.bc / c.m
        cf[0, iq], cf[0, iq + 1] = c.kc, c.bc
    return a, b, np.vstack([cy, cf])


def _chain(c: Corner, ts: float):
    """The corner's chain sampled with the fractional DAC delay f, in modal form.

    With A = V diag(lam) V^-1 (distinct eigenvalues: amplifier, stage, mode, sensor), over one
    sample X(k+1) = Phi X(k) + G1 u(k-1) + G0 u(k) (as design/margins.py's `effects_ss`) with
    Phi = V diag(e^{lam Ts}) V^-1, G0 = V diag((e^{lam (1-f) Ts} - 1) / lam) V^-1 B and
    G1 = V diag(e^{lam (1-f) Ts} (e^{lam f Ts} - 1) / lam) V^-1 B. None when V is ill-conditioned
    (a repeated corner): the caller then takes matrix exponentials.
    """
    a, b, cc = corner_continuous(c)
    lam, v = np.linalg.eig(a)
    if np.linalg.cond(v) > 1e8 or np.any(np.abs(lam) == 0):
        return None
    frac = c.dac_delay_samples - math.floor(c.dac_delay_samples)
    vb = np.linalg.solve(v, b.astype(complex))[:, 0]
    late = np.exp(lam * (1 - frac) * ts)
    g0 = (late - 1) / lam * vb
    g1 = late * (np.exp(lam * frac * ts) - 1) / lam * vb
    return lam, v, cc @ v, g0, g1


def _sampled(c: Corner, ts: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Phi, G0, G1) of `_chain` by matrix exponentials, for a chain without the modal form."""
    a, b, _ = corner_continuous(c)
    return held_with_fraction(a, b, ts, c.dac_delay_samples - math.floor(c.dac_delay_samples))


def corner_plant(c: Corner, ts: float) -> StateSpace:
    """The corner's plant, x_cmd (m) -> [y (m), Fe (N)], its whole samples of delay included.

    Parameters
    ----------
    c : Corner
        The corner plant.
    ts : float
        Sample time (s).

    Returns
    -------
    StateSpace
        Strictly proper (D = 0): y(k) and Fe(k) read the state at t_k. State: the chain's
        (`corner_continuous`), u(k-1) (the fractional delay's), then a shift register of the
        whole samples of delay.
    """
    _, _, cc = corner_continuous(c)
    modal = _chain(c, ts)
    if modal is None:
        phi, g0, g1 = _sampled(c, ts)
    else:
        lam, v, _, m0, m1 = modal
        phi = (v @ np.diag(np.exp(lam * ts)) @ np.linalg.inv(v)).real
        g0, g1 = (v @ m0).real[:, None], (v @ m1).real[:, None]
    n0 = phi.shape[0]
    n = n0 + 1
    a = np.zeros((n, n))
    a[:n0, :n0], a[:n0, n0:] = phi, g1
    b = np.vstack([g0, [[1.0]]])
    cc = np.hstack([cc, np.zeros((2, 1))])
    whole = int(math.floor(c.dac_delay_samples))
    if whole:  # a shift register in front: u(k) reaches the chain `whole` samples later
        big = np.zeros((n + whole, n + whole))
        big[:n, :n], big[:n, n + whole - 1:n + whole] = a, b
        for i in range(1, whole):
            big[n + i, n + i - 1] = 1.0
        bb = np.zeros((n + whole, 1))
        bb[n, 0] = 1.0
        a, b, cc = big, bb, np.hstack([cc, np.zeros((2, whole))])
    return StateSpace(a, b, cc, np.zeros((2, 1)))


def plant_response(c: Corner, ts: float):
    """The corner plant's frequency response P(e^{j w Ts}), x_cmd -> [y, Fe].

    Parameters
    ----------
    c : Corner
        The corner plant.
    ts : float
        Sample time (s).

    Returns
    -------
    callable
        omega (rad/s, array) -> complex array (len(omega), 2, 1): from the modal form of
        `_chain` elementwise, or by a solve on `corner_plant` where that form is ill-conditioned.
    """
    modal = _chain(c, ts)
    whole = int(math.floor(c.dac_delay_samples))
    if modal is None:
        plant = corner_plant(c, ts)
        return lambda omega: _response(plant, np.exp(1j * np.asarray(omega, dtype=float) * ts))
    lam, _, rows, g0, g1 = modal  # rows: [C; Cf] V

    def response(omega):
        z = np.exp(1j * np.asarray(omega, dtype=float) * ts)
        inv = 1.0 / z
        modes = (g0[None, :] + g1[None, :] * inv[:, None]) / (z[:, None] - np.exp(lam * ts)[None, :])
        return ((modes @ rows.T) * (inv ** whole)[:, None])[:, :, None]

    return response


def closed_loop_matrix(plant: StateSpace, controller: StateSpace) -> np.ndarray:
    """The closed loop's state matrix, plant state then controller state.

    x_cmd(k) = Cc xc(k) + Dc Cp xp(k); xp(k+1) = Ap xp + Bp x_cmd; xc(k+1) = Ac xc + Bc Cp xp.

    Parameters
    ----------
    plant, controller : StateSpace
        The corner's plant and a law (`corner_plant`, `smc_controller` / `pid_controller`).

    Returns
    -------
    numpy.ndarray
        Square, plant states first.
    """
    ap, bp, cp = plant.A, plant.B, plant.C
    ac, bc, cc, dc = controller.A, controller.B, controller.C, controller.D
    top = np.hstack([ap + bp @ dc @ cp, bp @ cc])
    bottom = np.hstack([bc @ cp, ac])
    return np.vstack([top, bottom])


def _response(sys: StateSpace, z: np.ndarray) -> np.ndarray:
    """C (zI - A)^-1 B + D at each z, shape (len(z), outputs, inputs)."""
    n = sys.A.shape[0]
    solved = np.linalg.solve(z[:, None, None] * np.eye(n) - sys.A, np.broadcast_to(sys.B, (len(z), *sys.B.shape)))
    return sys.C @ solved + sys.D


def frequency_grid(ts: float, band_Hz=(), damping: float = 0.01) -> np.ndarray:
    """The frequencies every loop is evaluated at: a log grid to Nyquist, denser across a band.

    Parameters
    ----------
    ts : float
        Sample time (s).
    band_Hz : (float, float), optional
        A resonance band (Hz): from 0.8 x its low end to 1.2 x its high end (below Nyquist) the
        grid's ratio step is 1 + damping / 4, a quarter of a mode's half-power width.
    damping : float
        The band's smallest damping ratio.

    Returns
    -------
    numpy.ndarray
        Angular frequencies (rad/s), ascending, from LOWEST_HZ to just below Nyquist.
    """
    top = 0.5 / ts * (1 - 1e-9)
    parts = [np.geomspace(LOWEST_HZ, top, GRID_POINTS)]
    if band_Hz:
        low, high = 0.8 * band_Hz[0], min(1.2 * band_Hz[1], top)
        if low < high:
            parts.append(np.geomspace(low, high, int(math.log(high / low) / math.log1p(damping / 4)) + 2))
    return 2 * math.pi * np.unique(np.concatenate(parts))


class LawLoops:
    """One law's controller and its response on the frequency grid, for analysing many corners."""

    def __init__(self, controller: StateSpace, ts: float, omega: np.ndarray):
        self.controller, self.ts, self.omega = controller, ts, omega
        self.k_grid = self.controller_response(omega)

    def controller_response(self, omega) -> np.ndarray:
        """The law's frequency response.

        Parameters
        ----------
        omega : array_like
            Angular frequencies (rad/s).

        Returns
        -------
        numpy.ndarray
            K(e^{j w Ts}), complex, shape (len(omega), 1, 2): x_cmd (m) per y (m) and per Fe (N).
        """
        return _response(self.controller, np.exp(1j * np.asarray(omega, dtype=float) * self.ts))

    def analyse(self, corner: Corner) -> dict:
        """Stability, decay rate, disk margin and classical margins of the loop at one corner.

        Parameters
        ----------
        corner : Corner
            The corner plant.

        Returns
        -------
        dict
            stable (bool), decay_per_s (1/s; negative when unstable), alpha (1),
            gain_margin_dB (dB), phase_margin_deg (degrees), alpha_Hz (Hz: where |S - T|
            peaks); unrounded.
        """
        ts, omega = self.ts, self.omega
        plant = corner_plant(corner, ts)
        radius = float(np.max(np.abs(np.linalg.eigvals(closed_loop_matrix(plant, self.controller)))))
        stable = radius < STABLE_RADIUS
        p = plant_response(corner, ts)
        loop = lambda w: -(self.controller_response(w) @ p(w))[:, 0, 0]
        values = -(self.k_grid @ p(omega))[:, 0, 0]
        st = np.abs(1 - values) / np.abs(1 + values)  # |S - T|
        i = int(np.argmax(st))
        peak, w_peak = float(st[i]), float(omega[i])
        lo, hi = omega[max(i - 1, 0)], omega[min(i + 1, len(omega) - 1)]
        for _ in range(3):  # refine the peak between its grid neighbours
            fine = np.linspace(lo, hi, 33)
            lv = loop(fine)
            fs = np.abs(1 - lv) / np.abs(1 + lv)
            j = int(np.argmax(fs))
            if fs[j] > peak:
                peak, w_peak = float(fs[j]), float(fine[j])
            step = fine[1] - fine[0]
            lo, hi = max(fine[j] - step, omega[0]), min(fine[j] + step, omega[-1])
        gm = pm = math.inf
        mag = np.abs(values) - 1.0
        at = np.flatnonzero(np.diff(np.sign(mag)) != 0)
        if len(at):  # |L| = 1: the phase margin of each crossing
            lv = _crossings(loop, omega[at], omega[at + 1], lambda x: np.abs(x) - 1.0)
            pm = float(np.min(180.0 - np.abs(np.degrees(np.angle(lv)))))
        at = np.flatnonzero(np.diff(np.sign(values.imag)) != 0)
        if len(at):  # the real axis: a gain margin where L is negative there
            lv = _crossings(loop, omega[at], omega[at + 1], lambda x: x.imag)
            lv = lv[lv.real < 0]
            if len(lv):
                gm = float(np.min(np.abs(20 * np.log10(np.abs(lv)))))
        return {"stable": stable, "decay_per_s": -math.log(radius) / ts if radius > 0 else math.inf,
                "alpha": 2.0 / peak if stable else 0.0, "gain_margin_dB": gm, "phase_margin_deg": pm,
                "alpha_Hz": w_peak / (2 * math.pi)}


def _crossings(loop, lo: np.ndarray, hi: np.ndarray, f, rounds: int = 3) -> np.ndarray:
    """L at the zero of f(L(w)) in each bracket [lo, hi] (a sign change): three rounds of a
    17-point grid over every bracket at once, then the bracket's middle."""
    steps = np.linspace(0.0, 1.0, 17)
    for _ in range(rounds):
        w = lo[:, None] + (hi - lo)[:, None] * steps[None, :]
        vals = f(loop(w.ravel())).reshape(w.shape)
        change = np.diff(np.sign(vals), axis=1) != 0
        j = np.where(change.any(axis=1), np.argmax(change, axis=1), 0)
        rows = np.arange(len(lo))
        lo, hi = w[rows, j], w[rows, j + 1]
    return loop(0.5 * (lo + hi))


def _round(value: float, step: float) -> float:
    return value if math.isinf(value) else round(round(value / step) * step, 6)


def _sig3(value: float) -> float:
    return value if math.isinf(value) else float(f"{value:.3g}")


def rounded(result: dict) -> dict:
    """A loop's figures as the certificate holds them (module note, numerics).

    Parameters
    ----------
    result : dict
        `analyse`'s result.

    Returns
    -------
    dict
        alpha to 0.001, gain_margin_dB to 0.01 dB, phase_margin_deg to 0.01 deg, decay_per_s
        (1/s) to 3 significant figures, stable; inf margins as the string "inf" (JSON has none).
    """
    show = lambda v: "inf" if math.isinf(v) else v
    return {"alpha": _round(result["alpha"], 1e-3), "gain_margin_dB": show(_round(result["gain_margin_dB"], 1e-2)),
            "phase_margin_deg": show(_round(result["phase_margin_deg"], 1e-2)),
            "decay_per_s": show(_sig3(result["decay_per_s"])), "stable": bool(result["stable"])}


CONTROLLERS = {"smc": smc_controller, "pid": pid_controller}


def with_notch(controller: StateSpace, notch: dict) -> StateSpace:
    """A law followed by the design's notch on its command (design/laws.py's Notch, direct form I).

    Parameters
    ----------
    controller : StateSpace
        The law, one output: x_cmd (m).
    notch : dict
        design.json's `notch`: b (b0, b1, b2) and a (a1, a2), dimensionless.

    Returns
    -------
    StateSpace
        The law's states, then the notch's [x(k-1), x(k-2), y(k-1), y(k-2)]; the same inputs;
        output the notched command (m).
    """
    (b0, b1, b2), (a1, a2) = notch["b"], notch["a"]
    n = controller.A.shape[0]

    def step(state, inputs):
        law, (x1, x2, y1, y2) = state[:n], state[n:]
        x = float(controller.C.dot(law)[0] + controller.D.dot(inputs)[0])
        y = b0 * x + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2
        return np.array([*(controller.A.dot(law) + controller.B.dot(inputs)), x, x1, y, y1]), np.array([y])

    return _from_step(step, n + 4, controller.B.shape[1])


def law_controller(design: dict, law: str) -> StateSpace:
    """The linear law a certificate analyses: the law's controller, then the notch if the design has one.

    Parameters
    ----------
    design : dict
        The float design.
    law : str
        "smc" or "pid".

    Returns
    -------
    StateSpace
        Inputs y(k) (m) and Fe(k) (N); output the command x_cmd(k) (m).
    """
    controller = CONTROLLERS[law](design)
    return with_notch(controller, design["notch"]) if design.get("notch") else controller


def certify(design: dict, spec_stage, uncertainty, laws=LAWS, mode_step_Hz: float | None = None) -> dict:
    """Every corner's figures for each law: design.json's `certificate`.

    Parameters
    ----------
    design : dict
        The float design (`design.pipeline.build_design`'s content).
    spec_stage : object
        The spec's [stage] (mass_kg, damping_Ns_per_m, stiffness_N_per_m): the corners' nominal.
    uncertainty : design.uncertainty.Uncertainty
        The declared uncertainty.
    laws : sequence of str
        "smc" and/or "pid".
    mode_step_Hz : float, optional
        Grid step across the resonance band (Hz); the spec's if None.

    Returns
    -------
    dict
        min_disk_margin (1), corner_keys (the parameter names), corners (one list of
        parameters per corner, SI units, `Corner.to_dict`'s order), and per law: `certified`
        (alpha >= min_disk_margin at every corner), `rows` (one [alpha, gain_margin_dB,
        phase_margin_deg, decay_per_s, stable] per corner, rounded), `unstable_corners` and
        `worst` (the smallest alpha over every corner, the smallest GM and PM over the stable
        ones, each with its corner's index and name).
    """
    ts = design["sample_time_s"]
    plants = corners(spec_stage, uncertainty, mode_step_Hz)
    keys = list(Corner.__dataclass_fields__)
    out = {"min_disk_margin": uncertainty.min_disk_margin, "corner_keys": keys,
           "corners": [[getattr(c, key) for key in keys] for c in plants], "laws": {}}
    omega = frequency_grid(ts, uncertainty.mode_frequency_Hz if uncertainty.mode_gain_max else (),
                           uncertainty.mode_damping_min)
    for law in laws:
        loops = LawLoops(law_controller(design, law), ts, omega)
        rows = [rounded(loops.analyse(c)) for c in plants]
        worst = {}
        for figure in ("alpha", "gain_margin_dB", "phase_margin_deg"):
            # an unstable loop's crossings are no margins: GM and PM over the stable corners
            among = [j for j, r in enumerate(rows) if r["stable"] or figure == "alpha"]
            if not among:
                worst[figure] = {"value": 0.0, "corner": None, "name": "every corner is unstable"}
                continue
            values = {j: math.inf if rows[j][figure] == "inf" else rows[j][figure] for j in among}
            i = min(among, key=lambda j: values[j])
            worst[figure] = {"value": rows[i][figure], "corner": i, "name": plants[i].name}
        out["laws"][law] = {"certified": all(r["alpha"] >= uncertainty.min_disk_margin for r in rows),
                            "row_keys": ["alpha", "gain_margin_dB", "phase_margin_deg", "decay_per_s", "stable"],
                            "rows": [[r["alpha"], r["gain_margin_dB"], r["phase_margin_deg"], r["decay_per_s"], r["stable"]]
                                     for r in rows],
                            "unstable_corners": sum(not r["stable"] for r in rows), "worst": worst}
    return out


def check_certificate(certificate: dict) -> None:
    """Refuse a design with a corner below the required disk margin.

    Parameters
    ----------
    certificate : dict
        As `certify` returns it.

    Returns
    -------
    None
        Raises DesignError naming the law, the corner and the margin (and how many corners
        fall short) when any corner's alpha is below `min_disk_margin`.
    """
    need = certificate["min_disk_margin"]
    for law, result in certificate["laws"].items():
        alphas = [row[0] for row in result["rows"]]
        short = [i for i, a in enumerate(alphas) if a < need]
        if short:
            worst = result["worst"]["alpha"]
            unstable = " (the closed loop is unstable)" if worst["value"] == 0 else ""
            raise DesignError(
                f"the {LAW_NAMES[law]} is not certified: disk margin alpha = {worst['value']:.3f}{unstable}, below "
                f"uncertainty.min_disk_margin = {need:g}, at corner "
                f"{worst['corner']} ({worst['name']}); {len(short)} of {len(alphas)} corners fall short, "
                f"{result['unstable_corners']} of them unstable. "
                "Retune the law, narrow [uncertainty], or build anyway with --allow-uncertified")


def corner_of(certificate: dict, index: int) -> Corner:
    """The corner of a certificate's row, rebuilt.

    Parameters
    ----------
    certificate : dict
        As `certify` returns it.
    index : int
        The corner's index.

    Returns
    -------
    Corner
        Its parameters (SI units).
    """
    return Corner(**dict(zip(certificate["corner_keys"], certificate["corners"][index])))

