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
so place_poles places only to ~1e-8 and a Lyapunov solve with Q = I is ill-conditioned
(rcond ~ 1e-26, P spanning 13 decades).
Pole placement and both Lyapunov solves therefore use the per-sample coordinates
xi = T s, T = diag(1, Ts, Ts^2/m) (all entries of T Ad T^-1 are O(1)), and map back exactly.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm, solve_discrete_lyapunov
from scipy.signal import place_poles

from design.errors import DesignError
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
    E = expm(M * Ts)
    return E[:n, :n], E[:n, n]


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
        return (np.eye(3) - np.outer(self.L, self.C)) @ self.Ad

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
    # place_poles wants conjugate pairs bit-exact, so map the upper half-plane and mirror it.
    upper = np.exp(np.where(poles_s.imag < 0, poles_s.conj(), poles_s) * Ts)
    poles_z = np.where(poles_s.imag < 0, upper.conj(), upper)

    # Current form: A_e = Ad - L (C Ad), the dual of state feedback on (Ad^T, (C Ad)^T).
    # Placed in per-sample coordinates xi = T s, where T Ad T^-1 is O(1) (see module note).
    T = np.diag([1.0, Ts, Ts**2 / m])
    Ti = np.diag(1.0 / np.diag(T))
    Ad_s = T @ Ad @ Ti
    C_s = C @ Ti
    L_s = place_poles(Ad_s.T, (C_s @ Ad_s)[:, None], poles_z).gain_matrix.ravel()
    L = Ti @ L_s

    # a^ = (w + d^ - b v^ - k x^) / m, with w = u(k-1) - Fe(k) passed through Dz.
    Cz = np.array([[1.0, 0.0, 0.0],
                   [0.0, 1.0, 0.0],
                   [-k / m, -b / m, 1.0 / m],
                   [0.0, 0.0, 1.0]])
    Dz = np.array([0.0, 0.0, 1.0 / m, 0.0])
    return ObserverDesign(m, b, k, Ts, omega_o, pattern, poles_s, poles_z,
                          Ad, Bd, C, L, Cz, Dz)


def _scaled_error_matrix(design: ObserverDesign) -> np.ndarray:
    """T A_e T^-1: the error matrix in per-sample coordinates xi = T e (well scaled)."""
    t = design.scaling
    return design.error_matrix * t[:, None] / t[None, :]


def noise_gains(design: ObserverDesign) -> dict[str, float]:
    """Steady-state std of each estimate per unit-RMS white position noise.

    With only measurement noise n(k), e(k) = A_e e(k-1) + L n(k); its covariance solves
    S = A_e S A_e^T + L L^T, and the estimates' std are sqrt(diag(Cz S Cz^T)).
    Units per metre of noise: x^ m, v^ m/s, a^ m/s^2, d^ N.

    Parameters
    ----------
    design : ObserverDesign
        The observer.

    Returns
    -------
    dict of str to float
        Keys x, v, a, d: std of x^ (m), v^ (m/s), a^ (m/s^2), d^ (N) per metre RMS of noise.
    """
    t = design.scaling
    Ls = design.L * t
    S = solve_discrete_lyapunov(_scaled_error_matrix(design), np.outer(Ls, Ls)) / np.outer(t, t)
    var = np.einsum("ij,jk,ik->i", design.Cz, S, design.Cz)
    return {name: float(np.sqrt(v)) for name, v in zip(OUTPUTS, var)}


def observer_report(design: ObserverDesign) -> dict:
    """Eigenvalues, Lyapunov certificate and noise gains, JSON-ready.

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
    eig = np.linalg.eigvals(design.error_matrix)
    # Match each placed pole with its nearest computed eigenvalue.
    placed = np.array([eig[np.argmin(np.abs(eig - p))] for p in design.poles_z])

    # Certificate V(e) = xi^T P xi, xi = T e: A_e^T P A_e - P = -I in per-sample coordinates
    # (solve_discrete_lyapunov(a, q) solves a X a^T - X + q = 0, hence the transpose).
    Ae_s = _scaled_error_matrix(design)
    P = solve_discrete_lyapunov(Ae_s.T, np.eye(3))
    residual = Ae_s.T @ P @ Ae_s - P + np.eye(3)
    eig_P = np.linalg.eigvalsh(0.5 * (P + P.T))   # P is symmetric up to rounding
    return {
        "form": "current",
        "omega_o": design.omega_o,
        "Ts": design.Ts,
        "pattern": design.pattern,
        "L": design.L.tolist(),
        "poles_s_target": _pairs(design.poles_s),
        "eigenvalues": _pairs(placed),
        "eigenvalue_magnitudes": [float(abs(z)) for z in placed],
        "placement_error": float(np.max(np.abs(placed - design.poles_z))),
        "continuous_equivalent_poles": _pairs(np.log(placed) / design.Ts),
        "lyapunov": {
            "coordinates": "xi = diag(1, Ts, Ts^2/m) e, Q = I",
            "min_eig_P": float(eig_P[0]),
            "max_eig_P": float(eig_P[-1]),
            "residual_norm": float(np.linalg.norm(residual)),
        },
        "noise_gain_per_m": noise_gains(design),
    }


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
