"""Tests of the discrete disturbance observer (design/observer.py)."""
import json

import numpy as np
import pytest
from scipy.signal import cont2discrete

from design.observer import ObserverFloat, design_observer, observer_report

M, B, K = 2.17, 1078.0, 3e5          # paper Table 1
TS = 1e-4
BANDWIDTHS = [2 * np.pi * 300, 2 * np.pi * 1000]
CASES = [(w, p) for w in BANDWIDTHS for p in ("butterworth", "spread")]


@pytest.mark.parametrize("omega_o, pattern", CASES)
def test_eigenvalues_placed_and_lyapunov_certificate(omega_o, pattern):
    design = design_observer(M, B, K, TS, omega_o, pattern)
    report = observer_report(design)

    # Independent eigenvalue solve, matched to the targets by sorting.
    eig = np.sort_complex(np.linalg.eigvals(design.error_matrix))
    target = np.sort_complex(np.exp(design.poles_s * TS))
    assert np.max(np.abs(eig - target)) < 1e-9
    assert np.all(np.abs(eig) < 1.0)
    assert all(r < 1.0 for r in report["eigenvalue_magnitudes"])
    s_eq = np.array([complex(*p) for p in report["continuous_equivalent_poles"]])
    assert np.allclose(np.sort_complex(s_eq), np.sort_complex(design.poles_s), rtol=1e-9)

    lyap = report["lyapunov"]
    assert lyap["min_eig_P"] > 0.0
    assert lyap["residual_norm"] < 1e-9 * max(1.0, lyap["max_eig_P"])


def test_zoh_matches_cont2discrete():
    design = design_observer(M, B, K, TS)
    A = np.array([[0, 1, 0], [-K / M, -B / M, 1 / M], [0, 0, 0]])
    Bc = np.array([[0], [1 / M], [0]])
    Ad, Bd, *_ = cont2discrete((A, Bc, np.eye(3), np.zeros((3, 1))), TS, method="zoh")
    assert np.allclose(design.Ad, Ad, rtol=1e-12, atol=1e-15)
    assert np.allclose(design.Bd, Bd.ravel(), rtol=1e-12, atol=1e-18)


def _plant_zoh():
    """Two-state stage [x, v] discretised by scipy, independently of design_observer."""
    A = np.array([[0, 1], [-K / M, -B / M]])
    Bc = np.array([[0], [1 / M]])
    Ad, Bd, *_ = cont2discrete((A, Bc, np.eye(2), np.zeros((2, 1))), TS, method="zoh")
    return Ad, Bd.ravel()


@pytest.mark.parametrize("omega_o", BANDWIDTHS)
def test_noise_free_estimates_converge(omega_o):
    """Sinusoidal u and Fe, step in P, plant started off the observer's initial guess.

    The plant is exactly the ZOH model, so the error evolves autonomously, e(k) = A_e e(k-1):
    the sinusoids must not disturb it and the step must die out like |z|max^n. 300 samples
    after the step |z|max^300 < 1e-12 (|z|max = 0.91 at 300 Hz), so a tolerance of 1e-6 of each
    signal's peak leaves room for rounding, while a wrong gain or model, or a timing slip
    (Fe(k) in place of Fe(k-1) in the prediction: 3e-6 of the peak in x^, 8e-3 in d^),
    fails it.
    """
    design = design_observer(M, B, K, TS, omega_o)
    obs = ObserverFloat(json.loads(json.dumps(design.to_dict())))   # runs off the artefact
    Ad, Bd = _plant_zoh()

    n, k_step = 600, 200
    t = np.arange(n) * TS
    u = 1.5 + 3.0 * np.sin(2 * np.pi * 50 * t)        # actuator force, N
    fe = 0.5 * np.sin(2 * np.pi * 20 * t + 0.3)         # measured contact force, N
    p = np.where(np.arange(n) >= k_step, 0.8, 0.0)      # disturbance over [k, k+1), N

    xv = np.array([2e-6, 0.0])                          # observer starts at zero: wrong
    est, true = np.empty((n, 4)), np.empty((n, 4))
    u_prev = 0.0
    for i in range(n):
        est[i] = obs.step(xv[0], fe[i], u_prev)
        # Truth defined as a^ is: actuator force held from k-1, contact force measured now.
        acc = (u_prev - fe[i] + p[i] - B * xv[1] - K * xv[0]) / M
        true[i] = [xv[0], xv[1], acc, p[i]]
        # Paper's Pest(k) = m a^ + b v^ + k x^ + Fe(k) - u(k-1) is exactly d^.
        pest = M * est[i, 2] + B * est[i, 1] + K * est[i, 0] + fe[i] - u_prev
        assert pest == pytest.approx(est[i, 3], abs=1e-9)
        xv = Ad @ xv + Bd * (u[i] - fe[i] + p[i])
        u_prev = u[i]

    err = np.abs(est - true)
    scale = np.max(np.abs(true), axis=0)
    # The test has teeth: right after the step the disturbance estimate is badly off.
    assert err[k_step + 1, 3] > 0.05
    assert np.all(err[-100:] < 1e-6 * scale), (err[-100:].max(axis=0), scale)


@pytest.mark.parametrize("omega_o", BANDWIDTHS)
def test_noise_gains_match_monte_carlo(omega_o):
    """Std of each estimate under seeded unit white position noise vs. the Lyapunov formula.

    200k samples against error correlation times of ~10-50 samples give a sampling error of
    about 1 % in each std, so 5 % is a firm but fair bound.
    """
    design = design_observer(M, B, K, TS, omega_o)
    gains = observer_report(design)["noise_gain_per_m"]
    obs = ObserverFloat(design)
    noise = np.random.default_rng(20240601).standard_normal(200_000)
    out = np.array([obs.step(n_k, 0.0, 0.0) for n_k in noise])[2000:]   # drop the transient
    for i, name in enumerate(("x", "v", "a", "d")):
        assert np.std(out[:, i]) == pytest.approx(gains[name], rel=0.05), name


GOOD = dict(m=M, b=B, k=K, Ts=TS, omega_o=2 * np.pi * 300)


@pytest.mark.parametrize("name, value, match", [
    ("m", 0.0, "m must be positive"),
    ("m", -2.0, "m must be positive"),
    ("k", 0.0, "k must be positive"),
    ("Ts", 0.0, "Ts must be positive"),
    ("Ts", -1e-4, "Ts must be positive"),
    ("omega_o", 0.0, "omega_o must be positive"),
    ("omega_o", -100.0, "omega_o must be positive"),
    ("b", -1.0, "b must be non-negative"),
    ("m", float("nan"), "m must be a finite number"),
    ("b", float("inf"), "b must be a finite number"),
    ("Ts", float("nan"), "Ts must be a finite number"),
    ("omega_o", float("inf"), "omega_o must be a finite number"),
    ("k", "stiff", "k must be a number"),
    ("omega_o", 2 * np.pi * 5000, "omega_o .* too high"),
    ("pattern", "binomial", "pattern must be one of"),
])
def test_bad_inputs_rejected(name, value, match):
    with pytest.raises(ValueError, match=match):
        design_observer(**{**GOOD, name: value})


def test_nyquist_guard_boundary():
    design_observer(**{**GOOD, "omega_o": 1.49 / TS})               # just inside: accepted
    with pytest.raises(ValueError, match="omega_o"):
        design_observer(**{**GOOD, "omega_o": 1.49 / TS, "pattern": "spread"})  # 1.25x faster
