"""Fitting a modified PI model of given orders to a record (Kuhnen's equation-error form).

With fixed play thresholds r_i = i/n on the normalised input and fixed inverse-dead-zone
thresholds +-k/(m+1) on the normalised output, H(u) + c = S^-1(ytil) is linear in the weights,
so the fit is a convex quadratic programme with simple bounds (the invertibility conditions).

The record's initial state. The model's plays start at rest (design.pi_model); a measured record
usually starts somewhere in its history instead. Three ways are offered, and the model's `fit`
says which was used (`initial_state`):

- "rest": the record starts at rest at its first input (the plant's own records, and any record
  whose input and output hold still at its start: `starts_at_rest`);
- "warm-up": the leading samples until the input has been at both its maximum and its minimum
  are run but neither fitted nor scored. After them every play state is fixed by the input
  alone (all thresholds are below half the input's range), so nothing needs estimating;
- "estimated": the actuator is taken to have come to the first input from a turning point u_p
  of an earlier, larger excursion; u_p is estimated with the weights, by the fit's objective
  over the whole record, which is then fitted and scored from its first sample.

The default is rest for a record that starts at rest (no prehistory is invented for it), else
the warm-up if it is short (WARMUP_LIMIT of the record), else the estimate.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

import mpmath
import numpy as np

from design.errors import DataError, ModelError
from design.numerics import MP_DIGITS, gram, least_squares, matmul
from design.pi_model import PIModel, invert_deadzone
from design.pi_operators import deadzone, play_response

MIN_SLOPE = 1e-3  # margin for the strict inequalities W_i > 0 in the fit (normalised units)
WARMUP_LIMIT = 0.05  # longest warm-up left out, as a fraction of the record (see initial_state)
RIDGE = 1e-10  # relative Tikhonov weight: harmless, but makes the QP strictly convex
SOLVERS = ("casadi", "scipy")
INITIAL_STATES = ("rest", "warm-up", "estimated")
TURNING_POINTS = np.linspace(-2.0, 2.0, 81)  # candidate u_p (normalised input; the range is 2)
REST_FRACTION = 0.01  # a record whose input and output hold still this long at its start is at rest
REST_BAND = 0.02  # "holds still": within this fraction of the column's range of its first value
MIN_FOLLOWING = 0.5  # least |correlation| between input and output of an identifiable record


class Normalisation(NamedTuple):
    """u = (x - x0) / xs and ytil = (y - y0) / ys, in the record's units."""

    x0: float
    xs: float
    y0: float
    ys: float


@dataclass(frozen=True)
class InitialState:
    """How the record's unknown initial state is handled (see the module docstring).

    `skip` leading samples are neither fitted nor scored; `turning_point` is u_p in normalised
    input units ("estimated" only).
    """

    method: str
    skip: int = 0
    turning_point: float | None = None

    def play_state(self, r) -> np.ndarray:
        """Play states before the first sample, for thresholds `r` (normalised units).

        Parameters
        ----------
        r : array_like
            Play thresholds (normalised input units).

        Returns
        -------
        numpy.ndarray
            Zero (rest) for "rest" and "warm-up"; for "estimated", the states left by an
            excursion to u_p from beyond it: u_p - r after a maximum above 0, u_p + r after a
            minimum below (the first sample then moves them on).
        """
        r = np.asarray(r, dtype=float)
        if self.method != "estimated":
            return np.zeros(r.size)
        up = float(self.turning_point)
        return up - r if up >= 0.0 else up + r

    def to_dict(self, norm: Normalisation) -> dict:
        """JSON form, with the turning point in the record's input units too.

        Parameters
        ----------
        norm : Normalisation
            The fit's normalisation.

        Returns
        -------
        dict
            `method`, `skipped` and, if estimated, `turning_point_normalised` and
            `turning_point_input` (the record's input unit).
        """
        out = {"method": self.method, "skipped": int(self.skip)}
        if self.method == "estimated":
            out["turning_point_normalised"] = float(self.turning_point)
            out["turning_point_input"] = float(norm.x0 + norm.xs * self.turning_point)
        return out


# ----------------------------------------------------------------------------- checking a record


def input_reversals(x, tolerance: float = 0.02) -> np.ndarray:
    """Indices where the input turns, after moving back by more than `tolerance` of its range.

    Parameters
    ----------
    x : array_like
        Input sequence.
    tolerance : float
        Least return movement counted as a reversal, as a fraction of the input's range
        (so that noise on a plateau does not count).

    Returns
    -------
    numpy.ndarray
        Sample indices of the turning points (the extremum before each reversal), ascending.
    """
    x = np.asarray(x, dtype=float)
    band = tolerance * float(np.ptp(x))
    turns, extremum, direction = [], 0, 0
    for k in range(1, len(x)):
        if direction == 0:  # until the input has left its start by more than the band
            if abs(x[k] - x[0]) > band:
                direction, extremum = (1 if x[k] > x[0] else -1), k
        elif direction * (x[k] - x[extremum]) > 0:
            extremum = k
        elif direction * (x[extremum] - x[k]) > band:
            turns.append(extremum)
            direction, extremum = -direction, k
    return np.asarray(turns, dtype=int)


def check_data(x, y, n_unknowns: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Raise DataError for a record that cannot be identified; return float arrays.

    Parameters
    ----------
    x : array_like
        Input sequence (V, or the record's input unit).
    y : array_like
        Output sequence, same length (m, or the record's output unit).
    n_unknowns : int
        Parameters to be fitted; at least 10 samples are needed for each.

    Returns
    -------
    tuple of numpy.ndarray
        (x, y) as float arrays.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.ndim != 1 or y.ndim != 1 or x.shape != y.shape:
        raise DataError(f"input and output must be 1-D and of equal length, got {x.shape} and {y.shape}")
    needed = max(10, 10 * n_unknowns)
    if len(x) < needed:
        raise DataError(f"{len(x)} samples, at least {needed} are needed for {n_unknowns} parameters")
    for name, a in (("input", x), ("output", y)):
        bad = int(np.count_nonzero(~np.isfinite(a)))
        if bad:
            raise DataError(f"{name} has {bad} NaN or inf value(s)", name)
        if np.ptp(a) <= 1e-12 * np.max(np.abs(a)):  # relative: outputs may be in metres
            raise DataError(f"{name} is constant ({a[0]:.6g}): nothing to identify", name)
    if input_reversals(x).size == 0:
        raise DataError("the input never reverses: a hysteresis model needs an input that goes "
                        "up and down (a record of loops, not a ramp or a step)", "input")
    following = abs(float(np.corrcoef(x, y)[0, 1]))
    if following < MIN_FOLLOWING:
        raise DataError(f"the output does not follow the input (|correlation| {following:.2f} < "
                        f"{MIN_FOLLOWING}): wrong column, or a sensor that was not connected?", "output")
    return x, y


def warmup_samples(x) -> int:
    """Samples until the input has reached both its record maximum and minimum.

    From then on every play state (thresholds up to half the input range) is independent of the
    unknown state the actuator was in before the record.

    Parameters
    ----------
    x : array_like
        Input sequence.

    Returns
    -------
    int
        Number of samples, up to and including the later of the first maximum and minimum.
    """
    x = np.asarray(x)
    return int(max(np.argmax(x), np.argmin(x))) + 1


def starts_at_rest(x, y) -> bool:
    """Whether a record starts at rest: input and output hold their first values for a while.

    Both stay within REST_BAND of their range of their first sample for at least REST_FRACTION
    of the record (and 10 samples) before either moves. Such a record is fitted from rest: an
    estimated turning point would be a prehistory the record gives no evidence of.

    Parameters
    ----------
    x, y : array_like
        Input and output sequences (any units).

    Returns
    -------
    bool
        True if both columns hold still at the start.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    lead = max(10, int(np.ceil(REST_FRACTION * len(x))))
    if len(x) <= lead:
        return False
    return all(float(np.max(np.abs(c[:lead] - c[0]))) <= REST_BAND * float(np.ptp(c)) for c in (x, y))


def default_skip(x) -> int:
    """Leading samples to leave out of a fit or check: the warm-up, if it is short.

    Parameters
    ----------
    x : array_like
        Input sequence.

    Returns
    -------
    int
        `warmup_samples(x)`, or 0 if that exceeds WARMUP_LIMIT of the record.
    """
    k = warmup_samples(x)
    return k if k <= WARMUP_LIMIT * len(x) else 0


def normalisation(x, y) -> Normalisation:
    """The fit's normalisation: u = 0 at the first input, u and ytil spanning [-1, 1].

    Parameters
    ----------
    x, y : numpy.ndarray
        Input and output sequences.

    Returns
    -------
    Normalisation
        Offsets and scales; ys is negative for an output that falls as the input rises.
    """
    sign = 1.0 if np.cov(x, y)[0, 1] >= 0 else -1.0
    return Normalisation(float(x[0]), float(np.ptp(x) / 2), float((y.max() + y.min()) / 2),
                         float(sign * np.ptp(y) / 2))


# ----------------------------------------------------------------------------- the fit problem


@dataclass(frozen=True)
class FitProblem:
    """min_theta mean((A theta - b)^2) + ridge |theta|^2 + smoothing |D theta - e|^2, theta >= lower.

    theta = [W_0..W_{n-1}, c, P_1..P_m, Q_1..Q_m]: cumulative play weights W (the loading-curve
    slopes), the play offset c, and the cumulative slopes P, Q of the inverse dead zone above and
    below zero (its central slope is normalised to 1). In these coordinates the invertibility
    constraints are simple bounds. D theta - e stacks the changes of the play weights from one
    threshold to the next (w_{i+1} - w_i, i >= 1: smoothness over the thresholds) and the dead-zone
    weights (P_k - P_{k-1}, P_0 = 1: distance from no dead zone). `smoothing` is relative to the
    mean diagonal of A^T A / N, as is the tiny `ridge` that keeps the problem strictly convex.
    """

    A: np.ndarray
    b: np.ndarray
    lower: np.ndarray
    n_play: int
    n_deadzone: int
    ridge: float
    smoothing: float = 0.0

    def penalty_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """(D, e) of the smoothing term, in theta's coordinates.

        Returns
        -------
        tuple of numpy.ndarray
            D, (rows, len(theta)), and e, (rows,).
        """
        n, m = self.n_play, self.n_deadzone
        dim = n + 1 + 2 * m
        rows, e = [], []
        for i in range(1, n - 1):  # w_{i+1} - w_i = W_{i+1} - 2 W_i + W_{i-1}
            row = np.zeros(dim)
            row[i - 1:i + 2] = (1.0, -2.0, 1.0)
            rows.append(row), e.append(0.0)
        for side in range(2):
            start = n + 1 + side * m
            for k in range(m):
                row = np.zeros(dim)
                row[start + k] = 1.0
                if k:
                    row[start + k - 1] = -1.0
                rows.append(row), e.append(0.0 if k else 1.0)
        return np.asarray(rows).reshape(-1, dim), np.asarray(e)

    def normal_equations(self) -> tuple[np.ndarray, np.ndarray]:
        """(H, g) with objective = theta^T H theta + 2 g^T theta + const.

        Returns
        -------
        tuple of numpy.ndarray
            H, (dim, dim), and g, (dim,).
        """
        N, dim = self.A.shape
        AtA, Atb = gram(self.A, self.b)   # not BLAS: the fit's ill-conditioning magnifies its last bits
        H = AtA / N + self.ridge * np.eye(dim)
        g = -Atb / N
        if self.smoothing:
            D, e = self.penalty_rows()
            H = H + self.smoothing * matmul(D.T, D)
            g = g - self.smoothing * matmul(D.T, e)
        return H, g

    def objective(self, theta) -> float:
        """The fit's objective at theta.

        Parameters
        ----------
        theta : numpy.ndarray
            [W_0..W_{n-1}, c, P_1..P_m, Q_1..Q_m] (normalised units).

        Returns
        -------
        float
            The objective (normalised output units squared).
        """
        value = float(np.mean((matmul(self.A, theta) - self.b) ** 2) + self.ridge * matmul(theta, theta))
        if self.smoothing:
            D, e = self.penalty_rows()
            value += self.smoothing * float(np.sum((matmul(D, theta) - e) ** 2))
        return value


def _cumulative_features(F: np.ndarray) -> np.ndarray:
    """Features for cumulative weights: sum_i w_i F_i = sum_i W_i (F_i - F_{i+1})."""
    return F - np.concatenate([F[:, 1:], np.zeros((F.shape[0], 1))], axis=1)


def check_orders(n_play, n_deadzone) -> tuple[int, int]:
    """Raise ModelError unless n_play >= 1 and n_deadzone >= 0 are integers.

    Parameters
    ----------
    n_play, n_deadzone : int
        Play operators; dead zones on each side of zero.

    Returns
    -------
    tuple of int
        (n_play, n_deadzone).
    """
    if int(n_play) != n_play or n_play < 1:
        raise ModelError(f"n_play must be an integer >= 1, got {n_play}")
    if int(n_deadzone) != n_deadzone or n_deadzone < 0:
        raise ModelError(f"n_deadzone must be an integer >= 0, got {n_deadzone}")
    return int(n_play), int(n_deadzone)


def play_features(u, n_play: int, state: InitialState) -> np.ndarray:
    """Play states over the whole normalised input, thresholds i/n, from the initial state.

    Parameters
    ----------
    u : numpy.ndarray
        Normalised input sequence.
    n_play : int
        Play operators.
    state : InitialState
        Gives the states before the first sample.

    Returns
    -------
    numpy.ndarray
        (len(u), n_play) play states (normalised units).
    """
    r = np.arange(n_play) / n_play
    return play_response(np.ascontiguousarray(u), r, state.play_state(r))


def regressors(Z, yt, n_deadzone: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, b, lower) of the fit for every sample, from the play states Z.

    Parameters
    ----------
    Z : numpy.ndarray
        Play states (`play_features`), (N, n).
    yt : numpy.ndarray
        Normalised output, (N,).
    n_deadzone : int
        Dead zones on each side.

    Returns
    -------
    tuple of numpy.ndarray
        A (N, n + 1 + 2m), b (N,) and the lower bounds of theta.
    """
    n, m = Z.shape[1], int(n_deadzone)
    dk = np.arange(1, m + 1) / (m + 1)
    upper = np.maximum(yt[:, None] - dk, 0.0)  # S^-1 features above zero ...
    lower = np.minimum(yt[:, None] + dk, 0.0)  # ... and below
    # Terms with the fixed central slope 1 of S^-1 go to the right-hand side.
    b = np.clip(yt, -dk[0], dk[0]) if m else yt
    A = np.hstack([_cumulative_features(Z), np.ones((len(yt), 1)),
                   -_cumulative_features(upper), -_cumulative_features(lower)])
    bounds = np.concatenate([np.full(n, MIN_SLOPE), [-np.inf], np.full(2 * m, MIN_SLOPE)])
    return A, b, bounds


def model_from_theta(theta, n_play: int, n_deadzone: int, norm: Normalisation) -> PIModel:
    """The PI model whose fit coordinates are theta (see FitProblem).

    Parameters
    ----------
    theta : numpy.ndarray
        Fit coordinates.
    n_play, n_deadzone : int
        The orders.
    norm : Normalisation
        The record's normalisation.

    Returns
    -------
    PIModel
        Record input to record output, `fit` empty.
    """
    n, m = n_play, n_deadzone
    W, c = theta[:n], theta[n]
    w = np.diff(np.concatenate([[0.0], W]))
    # Inverse dead zone from its cumulative slopes; the model carries the forward one.
    p = np.diff(np.concatenate([[1.0], theta[n + 1:n + 1 + m]]))
    q = np.diff(np.concatenate([[1.0], theta[n + 1 + m:]]))
    dk = np.arange(1, m + 1) / (m + 1)
    d, s = invert_deadzone(np.concatenate([-dk[::-1], [0.0], dk]), np.concatenate([q[::-1], [1.0], p]))
    return PIModel(np.arange(n) / n, w, d, s, c, norm.x0, norm.xs, norm.y0, norm.ys)


def predict(Z, theta, n_deadzone: int, norm: Normalisation) -> np.ndarray:
    """Forward output of the model theta over precomputed play states (no PIModel built).

    Parameters
    ----------
    Z : numpy.ndarray
        Play states (`play_features`), (N, n).
    theta : numpy.ndarray
        Fit coordinates.
    n_deadzone : int
        Dead zones on each side.
    norm : Normalisation
        The record's normalisation.

    Returns
    -------
    numpy.ndarray
        Output (the record's unit), (N,).
    """
    model = model_from_theta(theta, Z.shape[1], n_deadzone, norm)
    v = matmul(Z, model.w) + model.play_offset
    return norm.y0 + norm.ys * deadzone(v, model.d, model.s)


def fit_problem(record_input, record_output, n_play: int, n_deadzone: int, skip: int | None = None,
                *, smoothing: float = 0.0, initial_state: str | None = None):
    """Normalise a record and build the convex fit problem.

    Parameters
    ----------
    record_input : array_like
        Input sequence (V, or the record's input unit).
    record_output : array_like
        Output sequence, same length (m, or the record's output unit).
    n_play : int
        Play operators (>= 1).
    n_deadzone : int
        Dead zones on each side of zero (>= 0).
    skip : int, optional
        Leading samples left out of the fit (a warm-up of that length; 0 means the record starts
        at rest). If None, `initial_state` decides.
    smoothing : float
        Relative weight of the smoothing term (FitProblem), >= 0.
    initial_state : str or InitialState, optional
        One of INITIAL_STATES; if None (and skip is None), the warm-up if it is short, else
        "estimated".

    Returns
    -------
    tuple
        (FitProblem, Normalisation, InitialState).
    """
    n, m = check_orders(n_play, n_deadzone)
    x, y = check_data(record_input, record_output, n + 1 + 2 * m)
    norm = normalisation(x, y)
    u, yt = (x - norm.x0) / norm.xs, (y - norm.y0) / norm.ys
    state = choose_initial_state(u, yt, skip, initial_state)
    A, b, bounds = regressors(play_features(u, n, state), yt, m)
    if not 0 <= state.skip <= len(x) - 10 * A.shape[1]:
        raise DataError(f"skip = {state.skip} leaves too few samples of {len(x)}")
    A, b = A[state.skip:], b[state.skip:]
    if not (np.isfinite(smoothing) and smoothing >= 0):
        raise ModelError(f"smoothing must be a finite number >= 0, got {smoothing}")
    return FitProblem(A, b, bounds, n, m, RIDGE * float(np.mean(A**2)), float(smoothing)), norm, state


def choose_initial_state(u, yt, skip: int | None = None, method: str | None = None) -> InitialState:
    """The record's initial state (module docstring), on the normalised record.

    Parameters
    ----------
    u, yt : numpy.ndarray
        Normalised input and output.
    skip : int, optional
        An explicit warm-up length (0: rest); overrides `method`.
    method : str or InitialState, optional
        One of INITIAL_STATES, or None for the default rule (module docstring); an
        InitialState is returned as it is (a refit keeps the state its selection used).

    Returns
    -------
    InitialState
        The method, the samples skipped and, if estimated, the turning point.
    """
    if isinstance(method, InitialState):
        return method
    if skip is not None:
        return InitialState("rest" if int(skip) == 0 else "warm-up", int(skip))
    if method is None:
        warmup = warmup_samples(u)
        if starts_at_rest(u, yt):
            method = "rest"
        else:
            method = "warm-up" if warmup <= WARMUP_LIMIT * len(u) else "estimated"
    if method == "rest":
        return InitialState("rest")
    if method == "warm-up":
        return InitialState("warm-up", warmup_samples(u))
    if method != "estimated":
        raise ModelError(f"initial_state must be one of {INITIAL_STATES}, got {method!r}")
    return estimate_turning_point(u, yt)


def estimate_turning_point(u, yt, n_play: int = 10) -> InitialState:
    """The turning point u_p that best explains the record from its first sample.

    A plays-only least-squares fit (n_play plays) is made for each u_p on TURNING_POINTS and
    for rest; the lowest mean squared error wins. The orders chosen later reuse this state: it
    belongs to the record, not to the model.

    Parameters
    ----------
    u, yt : numpy.ndarray
        Normalised input and output.
    n_play : int
        Plays of the reference fit.

    Returns
    -------
    InitialState
        "estimated" with the turning point, or "rest" if rest explains the record best.
    """
    best, best_cost = InitialState("rest"), np.inf
    for state in [InitialState("rest")] + [InitialState("estimated", 0, float(up)) for up in TURNING_POINTS]:
        A, b, _ = regressors(play_features(u, n_play, state), yt, 0)
        theta = least_squares(A, b)
        cost = float(np.mean((matmul(A, theta) - b) ** 2))
        if cost < best_cost:
            best, best_cost = state, cost
    return best


# ----------------------------------------------------------------------------------- solving

_QP_SOLVERS: dict[int, object] = {}  # casadi qrqp solvers by problem size (dense, so reusable)


def solve_normal(H, g, lower, solver: str = "casadi") -> np.ndarray:
    """min theta^T H theta + 2 g^T theta subject to theta >= lower.

    Parameters
    ----------
    H : numpy.ndarray
        Positive definite (dim, dim).
    g : numpy.ndarray
        (dim,).
    lower : numpy.ndarray
        Lower bounds (-inf allowed).
    solver : str
        "casadi" (qrqp) or "scipy" (BVLS on the Cholesky factor).

    Returns
    -------
    numpy.ndarray
        theta, on or above `lower`.
    """
    dim = H.shape[0]
    if solver == "casadi":
        import casadi

        scale = float(np.mean(np.diag(H)))  # same minimiser; qrqp's singularity test is absolute
        if dim not in _QP_SOLVERS:
            qp = {"h": casadi.Sparsity.dense(dim, dim), "a": casadi.Sparsity(0, dim)}
            opts = {"print_iter": False, "print_header": False, "print_info": False, "error_on_fail": True}
            _QP_SOLVERS[dim] = casadi.conic(f"pi_fit_{dim}", "qrqp", qp, opts)
        qpsol = _QP_SOLVERS[dim]
        try:
            theta = np.array(qpsol(h=H / scale, g=g / scale, lbx=lower, ubx=np.full(dim, np.inf))["x"]).ravel()
        except RuntimeError as exc:  # reported as a data problem: the record does not fit the model
            raise DataError(f"the casadi fit failed ({qpsol.stats()['return_status']}); "
                            "try fewer play operators or dead zones") from exc
        return np.maximum(theta, lower)  # active bounds exactly on the bound
    if solver == "scipy":
        from scipy.optimize import lsq_linear

        L = np.linalg.cholesky(H)  # theta^T H theta + 2 g^T theta = |L^T theta - c|^2 - |c|^2
        c = np.linalg.solve(L, -g)
        res = lsq_linear(L.T, c, bounds=(lower, np.inf), method="bvls", tol=1e-12)
        if not res.success:
            raise DataError(f"the scipy fit failed ({res.message}); try fewer play operators or dead zones")
        return res.x
    raise ModelError(f"solver must be one of {SOLVERS}, got {solver!r}")


def polish(H, g, lower, theta) -> np.ndarray:
    """The minimiser on `theta`'s active set, solved in mpmath: the same on every machine.

    The fit is ill-conditioned: a solver's last-bit differences (another CPU, another build)
    move the weights by about 1e-9. With the bounds that `theta` sits on held, the free unknowns
    solve H_ff t_f = -(g_f + H_fa lower_a) exactly at design.numerics.MP_DIGITS digits, rounded
    once, which depends on H, g and the active set alone.

    Parameters
    ----------
    H, g, lower : numpy.ndarray
        As for `solve_normal`.
    theta : numpy.ndarray
        A solver's minimiser, its active bounds exactly on `lower` (`solve_normal`).

    Returns
    -------
    numpy.ndarray
        The polished theta; `theta` itself if the stationary point would leave the bounds
        (the active set was not the solution's).
    """
    free = np.flatnonzero(theta != lower)
    active = np.flatnonzero(theta == lower)
    if not len(free):
        return theta
    with mpmath.workdps(MP_DIGITS):
        rhs = [-(mpmath.mpf(float(g[i])) + mpmath.fsum(mpmath.mpf(float(H[i, j])) * mpmath.mpf(float(lower[j])) for j in active))
               for i in free]
        solution = mpmath.lu_solve(mpmath.matrix(H[np.ix_(free, free)].tolist()), mpmath.matrix(rhs))
        polished = theta.copy()
        polished[free] = [float(v) for v in solution]
    return polished if np.all(polished[free] >= lower[free]) else theta


def solve(problem: FitProblem, solver: str = "casadi") -> np.ndarray:
    """Solve the bound-constrained least squares with casadi (QP) or scipy (BVLS).

    Parameters
    ----------
    problem : FitProblem
        The fit (`fit_problem`).
    solver : str
        "casadi" or "scipy" (`solve_normal`).

    Returns
    -------
    numpy.ndarray
        theta, on or above `problem.lower`.
    """
    H, g = problem.normal_equations()
    return solve_normal(H, g, problem.lower, solver)


def prediction_error(model: PIModel, x, y, skip: int = 0, play_state=None) -> dict:
    """Forward-prediction errors in % of the record's output range (max - min).

    Parameters
    ----------
    model : PIModel
        The model, run over `x` from `play_state` (rest if None).
    x : array_like
        Input sequence (V, or the model's input unit).
    y : array_like
        Measured output, same length (m, or the model's output unit).
    skip : int
        Leading samples left out of `rms_pct` and `max_pct`.
    play_state : array_like, optional
        Play states before the first sample (`PIModel.forward`).

    Returns
    -------
    dict
        `rms_pct`, `max_pct` (% of the output range, after `skip`), `samples`, `skipped`,
        `rms_pct_all`, `max_pct_all` over the whole record, and `range`, the output's range
        (the record's output unit).
    """
    y = np.asarray(y, dtype=float)
    err = 100.0 * (model.forward(x, play_state) - y) / np.ptp(y)
    part = err[skip:]
    return {
        "rms_pct": float(np.sqrt(np.mean(part**2))),
        "max_pct": float(np.max(np.abs(part))),
        "samples": int(len(part)),
        "skipped": int(skip),
        "rms_pct_all": float(np.sqrt(np.mean(err**2))),
        "max_pct_all": float(np.max(np.abs(err))),
        "range": float(np.ptp(y)),
    }


def record_prediction(model: PIModel, x, y) -> dict:
    """A model's prediction error on another record, its initial state handled as in a fit.

    The warm-up is left out if it is short; otherwise the turning point of the record's
    history is estimated from its first samples (the model's weights are not touched).

    Parameters
    ----------
    model : PIModel
        The model.
    x, y : array_like
        The record's input and output (the model's units).

    Returns
    -------
    dict
        `prediction_error`'s figures and `initial_state` (InitialState.to_dict).
    """
    x, y = check_data(x, y)
    skip = default_skip(x)
    state = InitialState("warm-up", skip) if skip else _model_turning_point(model, x, y)
    errors = prediction_error(model, x, y, state.skip, state.play_state(model.r))
    norm = Normalisation(model.input_offset, model.input_scale, model.output_offset, model.output_scale)
    errors["initial_state"] = state.to_dict(norm)
    return errors


def _model_turning_point(model: PIModel, x, y) -> InitialState:
    """Rest or the turning point, whichever the fixed model predicts the record best from."""
    states = [InitialState("rest")] + [InitialState("estimated", 0, float(up)) for up in TURNING_POINTS]
    costs = [np.mean((model.forward(x, s.play_state(model.r)) - y) ** 2) for s in states]
    return states[int(np.argmin(costs))]


def identify(record_input, record_output, n_play: int = 10, n_deadzone: int = 3, *,
             solver: str = "casadi", skip: int | None = None, smoothing: float = 0.0,
             initial_state: str | None = None) -> PIModel:
    """Fit a modified PI model of given orders to a record (all samples, no subsampling).

    The returned model's `fit` holds the forward-prediction errors ("rms_pct", "max_pct" on the
    scored samples, "..._all" over the whole record), the objective and the initial state.

    Parameters
    ----------
    record_input : array_like
        Input sequence (V, or the record's input unit).
    record_output : array_like
        Output sequence, same length (m, or the record's output unit).
    n_play : int
        Play operators (>= 1).
    n_deadzone : int
        Dead zones on each side of zero (>= 0).
    solver : str
        "casadi" or "scipy" (`solve_normal`).
    skip : int, optional
        Leading samples left out of the fit (0: the record starts at rest).
    smoothing : float
        Relative weight of the smoothing term (FitProblem).
    initial_state : str or InitialState, optional
        One of INITIAL_STATES (`fit_problem`).

    Returns
    -------
    PIModel
        Record input to record output (V to m for the plant's records), with `fit` filled in.
    """
    problem, norm, state = fit_problem(record_input, record_output, n_play, n_deadzone, skip,
                                       smoothing=smoothing, initial_state=initial_state)
    H, g = problem.normal_equations()
    theta = polish(H, g, problem.lower, solve_normal(H, g, problem.lower, solver))
    model = model_from_theta(theta, problem.n_play, problem.n_deadzone, norm)
    x, y = np.asarray(record_input, dtype=float), np.asarray(record_output, dtype=float)
    fit = prediction_error(model, x, y, state.skip, state.play_state(model.r))
    fit.update(objective=problem.objective(theta), solver=solver, n_play=problem.n_play,
               n_deadzone=problem.n_deadzone, smoothing=problem.smoothing,
               initial_state=state.to_dict(norm))
    return replace(model, fit=fit)
