"""Discrete full-order observer for position, velocity, acceleration and lumped disturbance.

Stage model (paper eq. 5 with u = k*w in newtons), augmented with a constant (random-walk)
disturbance state d that lumps P(t) and any model error:

    m x'' + b x' + k x = u - Fe + d,    d' = 0,    y = x (strain gauge)

    states s = [x, v, d],  known input w = u - Fe (N),  measured output y = x (m)

The model is discretised exactly under zero-order hold. The observer is the *current-estimator*
(filtered) form, which folds the newest measurement y(k) into the estimate used at sample k:

    predict:  s-(k) = Ad s^(k-1) + Bd w(k-1),      w(k-1) = u(k-1) - Fe(k-1)
    correct:  s^(k) = s-(k) + L (y(k) - C s-(k))
    outputs:  z(k)  = Cz s^(k) + Dz (u(k-1) - Fe(k)),   z = [x^, v^, a^, d^]

Why the current form: the controller computes u(k) from the estimates at sample k. The predictor
form x^(k|k-1) would ignore y(k) and add a full sample of delay (phase lag omega*Ts) inside the
loop for the same arithmetic. Its error obeys e(k) = (I - L C) Ad e(k-1) = A_e e(k-1).

a^ is the model acceleration at t_k with the actuator force still held from the previous sample
and the contact force as measured now, so that the paper's perturbation estimate
Pest(k) = m a^ + b v^ + k x^ + Fe(k) - u(k-1) is exactly d^. Treating Fe as held over a sample in
the prediction is an approximation (Fe is measured, not commanded); what it misses lands in d^.

Numerics: in SI units Ad spans 9 decades (2e-9 .. 1) and L 7-8 (L_x ~ 0.3, L_d up to ~3e7 N/m),
and a Lyapunov solve with Q = I is ill-conditioned (P spans 13 decades). Pole placement and both
Lyapunov solves use the per-sample coordinates xi = T s, T = diag(1, Ts, Ts^2/m) (all entries of
T Ad T^-1 are O(1)), and map back exactly. Every number here is computed in mpmath at
design.numerics.MP_DIGITS digits and rounded once to double: the discretisation (expm), the
placement (Ackermann's formula) and the report (eigenvalues, Lyapunov solves). BLAS and libm
routes gave results that differed by up to 100 ulps from one CPU to another, and the firmware's
constants must be the same on every machine (design/numerics.py).
"""
from __future__ import annotations

from dataclasses import dataclass

import mpmath
import numpy as np

from design.errors import DesignError
from design.numerics import MP_DIGITS, matmul
from design.typed import Observer as ObserverSection

# Above this, |s|*Ts of a pole is too close to the Nyquist rate (pi rad per sample) for the
# z = exp(s Ts) mapping to mean the continuous bandwidth it was asked for.
MAX_POLE_RAD_PER_SAMPLE = 1.5

PATTERNS = ("butterworth", "spread")
OUTPUTS = ("x", "v", "a", "d")


def _check_finite(name: str, value: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise DesignError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(value):
        raise DesignError(f"{name} must be a finite number, got {value!r}")
    return value


def _check_positive(name: str, value: float) -> float:
    value = _check_finite(name, value)
    if value <= 0.0:
        raise DesignError(f"{name} must be positive, got {value!r}")
    return value


def stage_model(m: float, b: float, k: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous augmented model (A, B, C) of states [x, v, d], input w = u - Fe, output x.

    Parameters
    ----------
    m : float
        Moving mass (kg).
    b : float
        Viscous damping (N s/m).
    k : float
        Stiffness (N/m).

    Returns
    -------
    tuple of numpy.ndarray
        A (3, 3), B (3,), C (3,): states x (m), v (m/s), d (N); input w (N); output x (m).
    """
    A = np.array([[0.0, 1.0, 0.0],
                  [-k / m, -b / m, 1.0 / m],
                  [0.0, 0.0, 0.0]])
    B = np.array([0.0, 1.0 / m, 0.0])
    C = np.array([1.0, 0.0, 0.0])
    return A, B, C


def discretise_zoh(A: np.ndarray, B: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: expm of the augmented [[A, B], [0, 0]] * Ts.

    Parameters
    ----------
    A : numpy.ndarray
        Continuous state matrix (n, n) (SI).
    B : numpy.ndarray
        Continuous input vector (n,) (SI).
    Ts : float
        Sample time (s).

    Returns
    -------
    tuple of numpy.ndarray
        Ad (n, n) and Bd (n,) of the sampled model.
    """
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A
    M[:n, n] = B
    with mpmath.workdps(MP_DIGITS):
        E = _to_float(mpmath.expm(_to_mp(M) * mpmath.mpf(float(Ts))))
    return E[:n, :n], E[:n, n]


def _to_mp(a) -> mpmath.matrix:
    """A float array (1-D as a column) as an mpmath matrix, exactly."""
    a = np.asarray(a, dtype=float)
    return mpmath.matrix(a.tolist() if a.ndim == 2 else [[v] for v in a.tolist()])


def _to_float(a: mpmath.matrix) -> np.ndarray:
    """An mpmath matrix as a float array, each entry rounded once."""
    return np.array([[float(a[i, j]) for j in range(a.cols)] for i in range(a.rows)])


def _place_current_mp(F: mpmath.matrix, H: list, z: list) -> mpmath.matrix:
    """Ackermann's formula for the gain L with eig(F - L H) = z (3 states, one output row H).

    L = p(F) O^-1 e_3, O = [H; H F; H F^2], p(s) = prod (s - z_i) (real coefficients: z holds
    conjugate pairs). Called inside a workdps context; returns the (3, 1) mpmath gain.
    """
    c2 = mpmath.re(-(z[0] + z[1] + z[2]))
    c1 = mpmath.re(z[0] * z[1] + z[0] * z[2] + z[1] * z[2])
    c0 = mpmath.re(-(z[0] * z[1] * z[2]))
    p_F = F ** 3 + c2 * F ** 2 + c1 * F + c0 * mpmath.eye(3)
    row = mpmath.matrix([list(H)])                        # (1, 3)
    rows = [row, row * F, row * F * F]
    O = mpmath.matrix([[r[0, j] for j in range(3)] for r in rows])
    return p_F * mpmath.lu_solve(O, mpmath.matrix([0, 0, 1]))


def _poles_mp(omega_o: float, Ts: float, pattern: str) -> list:
    """The discrete poles z = exp(s Ts) of `continuous_poles`, in mpmath (conjugates exact)."""
    w, ts = mpmath.mpf(float(omega_o)), mpmath.mpf(float(Ts))
    if pattern == "butterworth":
        pair = mpmath.exp(w * mpmath.mpc(-0.5, mpmath.sqrt(0.75)) * ts)
        return [mpmath.exp(-w * ts), pair, mpmath.conj(pair)]
    return [mpmath.exp(-w * mpmath.mpf(f) * ts) for f in ("0.8", "1", "1.25")]


def continuous_poles(omega_o: float, pattern: str = "butterworth") -> np.ndarray:
    """Three continuous observer poles of bandwidth omega_o (rad/s).

    butterworth: |s| = omega_o at angles 180 and 180 +- 60 deg (damping 0.5 on the pair).
    spread: real poles at omega_o * (0.8, 1, 1.25). A true triple pole is not offered:
    place_poles refuses multiplicity above rank(C) = 1, and a triple pole is a Jordan block
    whose computed eigenvalues scatter by ~eps^(1/3) ~ 6e-6, so placement could not be checked.

    Parameters
    ----------
    omega_o : float
        Observer bandwidth (rad/s).
    pattern : str
        Pole pattern: "butterworth" or "spread".

    Returns
    -------
    numpy.ndarray
        Three complex poles (rad/s).
    """
    if pattern == "butterworth":
        pair = omega_o * complex(-0.5, np.sqrt(0.75))
        return np.array([-omega_o, pair, pair.conjugate()])
    if pattern == "spread":
        return -omega_o * np.array([0.8, 1.0, 1.25]) + 0j
    raise DesignError(f"pattern must be one of {PATTERNS}, got {pattern!r}")


def _pairs(z: np.ndarray) -> list[list[float]]:
    """Complex numbers as JSON-friendly [re, im] pairs."""
    return [[float(c.real), float(c.imag)] for c in np.asarray(z, dtype=complex)]


@dataclass(frozen=True)
class ObserverDesign:
    """Design data; the arrays are exactly what one observer step multiplies by."""
    m: float
    b: float
    k: float
    Ts: float
    omega_o: float
    pattern: str
    poles_s: np.ndarray   # continuous poles asked for (rad/s)
    poles_z: np.ndarray   # their images z = exp(s Ts)
    Ad: np.ndarray        # (3, 3)
    Bd: np.ndarray        # (3,)
    C: np.ndarray         # (3,) measured output row
    L: np.ndarray         # (3,) current-estimator gain
    Cz: np.ndarray        # (4, 3) output map to [x^, v^, a^, d^]
    Dz: np.ndarray        # (4,) feedthrough of u(k-1) - Fe(k) (acceleration only)

    @property
    def scaling(self) -> np.ndarray:
        """Diagonal of T: per-sample coordinates xi = T s used for the numerics."""
        return np.array([1.0, self.Ts, self.Ts**2 / self.m])

    @property
    def error_matrix(self) -> np.ndarray:
        """A_e = (I - L C) Ad: estimation error e(k) = A_e e(k-1) + L n(k)."""
        return matmul(np.eye(3) - np.outer(self.L, self.C), self.Ad)

    def to_dict(self) -> dict:
        """JSON-ready design artefact (plain lists, SI units).

        Returns
        -------
        dict
            Model (m kg, b N s/m, k N/m, Ts s), bandwidth `omega_o` (rad/s), pattern, poles
            (rad/s, [re, im] pairs) and the matrices Ad, Bd, C, L, Cz, Dz (SI).
        """
        return {
            "form": "current",
            "states": ["x", "v", "d"],
            "outputs": list(OUTPUTS),
            "m": self.m, "b": self.b, "k": self.k, "Ts": self.Ts,
            "omega_o": self.omega_o, "pattern": self.pattern,
            "poles_s": _pairs(self.poles_s),
            "Ad": self.Ad.tolist(), "Bd": self.Bd.tolist(), "C": self.C.tolist(),
            "L": self.L.tolist(), "Cz": self.Cz.tolist(), "Dz": self.Dz.tolist(),
        }


def design_observer(m: float, b: float, k: float, Ts: float = 1e-4,
                    omega_o: float = 2 * np.pi * 300, pattern: str = "butterworth"
                    ) -> ObserverDesign:
    """Current-estimator gain by pole placement on the ZOH model, poles z = exp(s Ts).

    Parameters
    ----------
    m : float
        Moving mass (kg).
    b : float
        Viscous damping (N s/m), >= 0.
    k : float
        Stiffness (N/m).
    Ts : float
        Sample time (s).
    omega_o : float
        Observer bandwidth (rad/s).
    pattern : str
        Pole pattern: "butterworth" or "spread" (`continuous_poles`).

    Returns
    -------
    ObserverDesign
        The discrete model, the gain L and the output maps, SI units.
    """
    m = _check_positive("m", m)
    k = _check_positive("k", k)
    Ts = _check_positive("Ts", Ts)
    omega_o = _check_positive("omega_o", omega_o)
    b = _check_finite("b", b)
    if b < 0.0:
        raise DesignError(f"b must be non-negative, got {b!r}")
    poles_s = continuous_poles(omega_o, pattern)
    spread = float(np.max(np.abs(poles_s))) / omega_o   # fastest pole / omega_o
    if spread * omega_o * Ts > MAX_POLE_RAD_PER_SAMPLE:
        raise DesignError(
            f"omega_o = {omega_o:g} rad/s is too high for Ts = {Ts:g} s: the fastest pole is at "
            f"{spread * omega_o * Ts:.3g} rad/sample, above {MAX_POLE_RAD_PER_SAMPLE} "
            f"(Nyquist is pi); use omega_o <= {MAX_POLE_RAD_PER_SAMPLE / (spread * Ts):g} rad/s "
            f"or a shorter Ts")

    A, B, C = stage_model(m, b, k)
    Ad, Bd = discretise_zoh(A, B, Ts)
    with mpmath.workdps(MP_DIGITS):
        poles_mp = _poles_mp(omega_o, Ts, pattern)
        poles_z = np.array([complex(z) for z in poles_mp])

        # Current form: A_e = Ad - L (C Ad). Placed in per-sample coordinates xi = T s, where
        # T Ad T^-1 is O(1) (see module note); the scalings are exact in mpmath, L rounded once.
        t = [mpmath.mpf(1), mpmath.mpf(float(Ts)), mpmath.mpf(float(Ts)) ** 2 / mpmath.mpf(float(m))]
        Ad_mp = _to_mp(Ad)
        Ad_s = mpmath.matrix(3, 3)
        for i in range(3):
            for j in range(3):
                Ad_s[i, j] = t[i] * Ad_mp[i, j] / t[j]
        H_s = [Ad_s[0, j] for j in range(3)]               # C_s Ad_s, with C_s = C T^-1 = [1, 0, 0]
        gains = _place_current_mp(Ad_s, H_s, poles_mp)
        L = np.array([float(gains[i] / t[i]) for i in range(3)])

    # a^ = (w + d^ - b v^ - k x^) / m, with w = u(k-1) - Fe(k) passed through Dz.
    Cz = np.array([[1.0, 0.0, 0.0],
                   [0.0, 1.0, 0.0],
                   [-k / m, -b / m, 1.0 / m],
                   [0.0, 0.0, 1.0]])
    Dz = np.array([0.0, 0.0, 1.0 / m, 0.0])
    return ObserverDesign(m, b, k, Ts, omega_o, pattern, poles_s, poles_z,
                          Ad, Bd, C, L, Cz, Dz)


def _error_matrix_mp(design: ObserverDesign, scaled: bool) -> mpmath.matrix:
    """A_e = (I - L C) Ad from the design's doubles, exactly in mpmath; T A_e T^-1 if scaled."""
    ad, el = _to_mp(design.Ad), [mpmath.mpf(float(v)) for v in design.L]
    t = [mpmath.mpf(float(v)) for v in design.scaling] if scaled else [mpmath.mpf(1)] * 3
    a_e = mpmath.matrix(3, 3)
    for i in range(3):
        for j in range(3):
            a_e[i, j] = (ad[i, j] - el[i] * ad[0, j]) * t[i] / t[j]     # C = [1, 0, 0]
    return a_e


def _solve_stein(a: mpmath.matrix, q: mpmath.matrix) -> mpmath.matrix:
    """X with a X a^T - X + q = 0 (3 x 3), by the Kronecker form, in mpmath."""
    n = a.rows
    big = mpmath.matrix(n * n, n * n)
    for i in range(n):
        for j in range(n):
            for k in range(n):
                for l in range(n):
                    big[i * n + j, k * n + l] = a[i, k] * a[j, l] - (1 if (i, j) == (k, l) else 0)
    vec = mpmath.lu_solve(big, mpmath.matrix([-q[i, j] for i in range(n) for j in range(n)]))
    return mpmath.matrix([[vec[i * n + j] for j in range(n)] for i in range(n)])


def noise_gains(design: ObserverDesign) -> dict[str, float]:
    """Steady-state std of each estimate per unit-RMS white position noise.

    With only measurement noise n(k), e(k) = A_e e(k-1) + L n(k); its covariance solves
    S = A_e S A_e^T + L L^T, and the estimates' std are sqrt(diag(Cz S Cz^T)).
    Units per metre of noise: x^ m, v^ m/s, a^ m/s^2, d^ N. Solved in mpmath in per-sample
    coordinates (see module note).

    Parameters
    ----------
    design : ObserverDesign
        The observer.

    Returns
    -------
    dict of str to float
        Keys x, v, a, d: std of x^ (m), v^ (m/s), a^ (m/s^2), d^ (N) per metre RMS of noise.
    """
    with mpmath.workdps(MP_DIGITS):
        t = [mpmath.mpf(float(v)) for v in design.scaling]
        ls = [mpmath.mpf(float(v)) * t[i] for i, v in enumerate(design.L)]
        S_s = _solve_stein(_error_matrix_mp(design, scaled=True), mpmath.matrix([[a * b for b in ls] for a in ls]))
        cz = _to_mp(design.Cz)
        gains = {}
        for r, name in enumerate(OUTPUTS):
            row = [cz[r, i] / t[i] for i in range(3)]      # Cz T^-1: S = T^-1 S_s T^-T
            var = mpmath.fsum(row[i] * S_s[i, j] * row[j] for i in range(3) for j in range(3))
            gains[name] = float(mpmath.sqrt(var))
    return gains


def observer_report(design: ObserverDesign) -> dict:
    """Eigenvalues, Lyapunov certificate and noise gains, JSON-ready.

    All computed in mpmath from the design's doubles (module note): the eigenvalues are those
    of the A_e that the firmware's constants make, so the placement error is the one that
    rounding L to double leaves.

    Parameters
    ----------
    design : ObserverDesign
        The observer.

    Returns
    -------
    dict
        Placed eigenvalues and their magnitudes, placement error, continuous equivalent poles
        (rad/s), the Lyapunov certificate's extreme eigenvalues and residual, and `noise_gains`.
    """
    with mpmath.workdps(MP_DIGITS):
        eig = list(mpmath.eig(_error_matrix_mp(design, scaled=False), left=False, right=False))
        # Match each placed pole with its nearest computed eigenvalue.
        targets = [mpmath.mpc(complex(p)) for p in design.poles_z]
        placed = [min(eig, key=lambda e, p=p: abs(e - p)) for p in targets]
        # Certificate V(e) = xi^T P xi, xi = T e: A_e^T P A_e - P = -I in per-sample coordinates.
        Ae_s = _error_matrix_mp(design, scaled=True)
        P = _solve_stein(Ae_s.T, mpmath.eye(3))
        residual = Ae_s.T * P * Ae_s - P + mpmath.eye(3)
        eig_P = sorted(mpmath.eigsy(P, eigvals_only=True))
        ts = mpmath.mpf(float(design.Ts))
        report = {
            "form": "current",
            "omega_o": design.omega_o,
            "Ts": design.Ts,
            "pattern": design.pattern,
            "L": design.L.tolist(),
            "poles_s_target": _pairs(design.poles_s),
            "eigenvalues": _pairs([complex(z) for z in placed]),
            "eigenvalue_magnitudes": [float(abs(z)) for z in placed],
            "placement_error": float(max(abs(z - p) for z, p in zip(placed, targets))),
            "continuous_equivalent_poles": _pairs([complex(mpmath.log(z) / ts) for z in placed]),
            "lyapunov": {
                "coordinates": "xi = diag(1, Ts, Ts^2/m) e, Q = I",
                "min_eig_P": float(eig_P[0]),
                "max_eig_P": float(eig_P[-1]),
                "residual_norm": float(mpmath.mnorm(residual, "f")),
            },
        }
    report["noise_gain_per_m"] = noise_gains(design)
    return report


class ObserverFloat:
    """Float reference of one observer step: explicit matrix-vector products on plain arrays.

    Built from an ObserverDesign, from design.json's typed `observer` section
    (`design.typed.Observer`) or from its to_dict() artefact (so it runs off design.json).
    Per sample k call step(y(k), Fe(k), u(k-1)) and get [x^, v^, a^, d^]. The state is the
    estimate s^(k-1) and Fe(k-1), the contact force held with u(k-1) over the last interval.
    """

    def __init__(self, design: "ObserverDesign | ObserverSection | dict"):
        if isinstance(design, ObserverSection):
            ad, bd, el, cz, dz = design.Ad, design.Bd, design.L, design.Cz, design.Dz
        else:
            d = design.to_dict() if isinstance(design, ObserverDesign) else design
            ad, bd, el, cz, dz = d["Ad"], d["Bd"], d["L"], d["Cz"], d["Dz"]
        self.Ad = np.array(ad, dtype=float)   # (3, 3)
        self.Bd = np.array(bd, dtype=float)   # (3,)
        self.L = np.array(el, dtype=float)    # (3,)
        self.Cz = np.array(cz, dtype=float)   # (4, 3)
        self.Dz = np.array(dz, dtype=float)   # (4,)
        # Plain-float copies: a per-sample loop runs faster on Python floats than on 3-vectors.
        self._ad, self._bd, self._l = self.Ad.tolist(), self.Bd.tolist(), self.L.tolist()
        self._cz, self._dz = self.Cz.tolist(), self.Dz.tolist()
        self.reset()

    def reset(self, s0=(0.0, 0.0, 0.0), fe0: float = 0.0) -> None:
        """Set the estimate and the contact force held over the last interval.

        Parameters
        ----------
        s0 : sequence of float
            Estimate [x (m), v (m/s), d (N)].
        fe0 : float
            Contact force Fe(k-1) (N).
        """
        self.s = [float(v) for v in s0]
        self.fe_prev = float(fe0)

    def step(self, y: float, fe: float, u_prev: float) -> list[float]:
        """One observer sample: predict, correct with y(k), output the estimates.

        Parameters
        ----------
        y : float
            Measured position y(k) (m).
        fe : float
            Contact force Fe(k) (N).
        u_prev : float
            Actuator force u(k-1) held over the last interval (N).

        Returns
        -------
        list of float
            [x^ (m), v^ (m/s), a^ (m/s^2), d^ (N)].
        """
        w = u_prev - self.fe_prev
        s_pred = [sum(a * x for a, x in zip(row, self.s)) + b * w for row, b in zip(self._ad, self._bd)]  # ZOH prediction
        innov = y - s_pred[0]                                                  # C = [1, 0, 0]
        self.s = [p + gain * innov for p, gain in zip(s_pred, self._l)]        # current correction
        self.fe_prev = fe
        w_now = u_prev - fe
        return [sum(c * x for c, x in zip(row, self.s)) + dz * w_now for row, dz in zip(self._cz, self._dz)]
